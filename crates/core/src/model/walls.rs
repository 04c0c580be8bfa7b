//! The wall candidates: which slots may touch which walls before the next list build.

use crate::contact::Wall;
use crate::neighbours::NeighbourSearch;
use nalgebra::Vector3;

/// The slots that may touch a wall before the next list build, and which walls
/// (`docs/PERFORMANCE.md` §Design, "Walls near the spheres"). While the lists are current,
/// every particle is within the search's displacement bound δ of where it was at the build
/// (half the cell list's skin), and a wall's distance h changes by no more than the particle
/// moves, so slot k can touch wall w (h < r_k) only if h_w < r_k + δ at the build. The
/// passes run the wall test for those alone: for any other it finds no contact and adds
/// nothing, so skipping it changes no value. In a bed in a box only the outer layer is a
/// candidate (4.9 % of the spheres at 10⁶).
#[derive(Debug, Default)]
pub(super) struct WallCandidates {
    /// Candidate slots, increasing.
    slots: Vec<u32>,
    /// Per candidate slot, bit w set when wall w is a candidate.
    walls: Vec<u64>,
    /// The search's build these were found for; `None` when every slot tests every wall (a
    /// search without a displacement bound, more walls than bits, or not yet found).
    build: Option<u64>,
}

/// Whether a sphere of radius `r` whose centre was at `x_build` may touch `wall` once it
/// has moved up to `bound` from there: h < r + bound at the build, with margins for rounding.
/// The computed h = (x − p)·n is off by a few ulps of Σ |x_i − p_i| |n_i| (which grows with
/// the distance from the wall's point along a tilted wall), at the build and again when the
/// passes test the contact; the displacement test by a few ulps of `bound`. 64 ε of the first
/// and 1e-9 of r + bound cover both many times over. A NaN position may touch every wall.
pub(super) fn may_touch(wall: &Wall, x_build: &Vector3<f64>, r: f64, bound: f64) -> bool {
    let scale = (x_build - wall.point).abs().dot(&wall.normal.abs());
    let reach = (r + bound) * (1.0 + 1e-9) + 64.0 * f64::EPSILON * (scale + r + bound);
    let h = wall.distance(x_build);
    h < reach || h.is_nan()
}

/// Every wall, as a mask (for up to 64 walls).
const ALL_WALLS: u64 = u64::MAX;

impl WallCandidates {
    /// Finds the candidates for the search's current lists, from the positions it built them
    /// at, or marks every slot as one. `radius` is in the model's numbering.
    pub(super) fn find(&mut self, walls: &[Wall], search: &dyn NeighbourSearch, radius: &[f64]) {
        self.slots.clear();
        self.walls.clear();
        self.build = None;
        let (Some(bound), Some(x_build)) = (search.displacement_bound(), search.built_at()) else {
            return;
        };
        let order = &search.lists().order;
        if walls.len() > 64 || !bound.is_finite() || x_build.len() != order.len() {
            return;
        }
        for (k, &i) in order.iter().enumerate() {
            let (x, r) = (&x_build[i as usize], radius[i as usize]);
            let mask = walls.iter().enumerate().fold(0u64, |m, (w, wall)| {
                if may_touch(wall, x, r, bound) {
                    m | 1 << w
                } else {
                    m
                }
            });
            if mask != 0 {
                self.slots.push(k as u32);
                self.walls.push(mask);
            }
        }
        self.build = Some(search.builds());
    }

    /// Whether the candidates were found for the search's current lists.
    pub(super) fn current(&self, search: &dyn NeighbourSearch) -> bool {
        self.build == Some(search.builds())
    }

    /// A cursor over the candidates from slot `o` on.
    pub(super) fn cursor_at(&self, o: usize) -> WallCursor<'_> {
        let all = self.build.is_none();
        WallCursor {
            all,
            next: if all {
                o
            } else {
                self.slots.partition_point(|&k| (k as usize) < o)
            },
            c: self,
        }
    }

    pub(super) fn heap_bytes(&self) -> usize {
        4 * self.slots.capacity() + 8 * self.walls.capacity()
    }
}

/// Walks the candidates of [`WallCandidates`] in increasing slot order.
pub(super) struct WallCursor<'a> {
    /// Every slot is a candidate for every wall.
    all: bool,
    /// The next candidate's index in `c` (with `all`: the next slot).
    next: usize,
    c: &'a WallCandidates,
}

impl WallCursor<'_> {
    /// The walls slot `k` must test; slots must be asked for in increasing order.
    #[inline]
    pub(super) fn walls_of(&mut self, k: usize) -> u64 {
        if self.all {
            return ALL_WALLS;
        }
        match self.c.slots.get(self.next) {
            Some(&s) if s as usize == k => {
                self.next += 1;
                self.c.walls[self.next - 1]
            }
            _ => 0,
        }
    }

    /// The next candidate slot below `end` and its walls.
    #[inline]
    pub(super) fn next_below(&mut self, end: usize) -> Option<(usize, u64)> {
        let (k, mask) = if self.all {
            (self.next, ALL_WALLS)
        } else {
            let &k = self.c.slots.get(self.next)?;
            (k as usize, self.c.walls[self.next])
        };
        if k >= end {
            return None;
        }
        self.next += 1;
        Some((k, mask))
    }
}

/// The walls of `mask` ([`ALL_WALLS`]: every wall, however many) that a sphere of radius `r`
/// at `x` touches, with its centre's distance h < r from each, in increasing wall index.
#[inline]
pub(super) fn walls_touched<'a>(
    walls: &'a [Wall],
    mask: u64,
    x: &'a Vector3<f64>,
    r: f64,
) -> impl Iterator<Item = (&'a Wall, f64)> + 'a {
    walls
        .iter()
        .enumerate()
        .filter(move |&(w, _)| mask == ALL_WALLS || (w < 64 && (mask >> w) & 1 != 0))
        .map(move |(_, wall)| (wall, wall.distance(x)))
        .filter(move |&(_, h)| h < r)
}
