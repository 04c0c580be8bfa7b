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
    /// With moving walls: the walls' points when the candidates were found, and how far a
    /// wall may move along its normal from there before they must be found again (the
    /// reach was widened by as much).
    found_at: Vec<Vector3<f64>>,
    margin: f64,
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
    pub(super) fn find(
        &mut self,
        walls: &[Wall],
        moving: bool,
        search: &dyn NeighbourSearch,
        radius: &[f64],
    ) {
        self.slots.clear();
        self.walls.clear();
        self.build = None;
        self.found_at.clear();
        let (Some(bound), Some(x_build)) = (search.displacement_bound(), search.built_at()) else {
            return;
        };
        // With `moving` walls the reach grows by `margin`, which the walls may then move
        // before the candidates are found again (`current`).
        let (bound, margin) = if moving {
            (2.0 * bound, bound)
        } else {
            (bound, 0.0)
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
        if moving {
            self.found_at = walls.iter().map(|w| w.point).collect();
            self.margin = margin;
        }
    }

    /// Whether the candidates were found for the search's current lists (and the walls have
    /// not moved past the margin since).
    pub(super) fn current(&self, search: &dyn NeighbourSearch, walls: &[Wall]) -> bool {
        self.build == Some(search.builds())
            && (self.found_at.is_empty()
                || walls
                    .iter()
                    .zip(&self.found_at)
                    .all(|(w, p0)| (w.point - p0).dot(&w.normal).abs() <= self.margin))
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

// Moving walls and the walls' forces.

/// The force each wall feels from the particles at positions `pos` with pressures
/// `pressure` (plus `viscous` when given), into `out` (one per wall): R_w = −Σ_k q_k
/// (dΔV_k/dh)/V0_k n_w with q = (P + q_visc) V0, the reaction to the wall's push on the
/// spheres that touch it. Summed over the particles in their order, so that the result is
/// a function of the state alone. Every sphere tests every wall (for frames, and for the
/// power of moving walls).
pub fn wall_reactions(
    walls: &[Wall],
    pos: &[Vector3<f64>],
    props: &crate::state::Properties,
    pressure: &[f64],
    viscous: Option<&[f64]>,
    out: &mut Vec<Vector3<f64>>,
) {
    out.clear();
    out.resize(walls.len(), Vector3::zeros());
    for (i, x) in pos.iter().enumerate() {
        let r = props.radius[i];
        for (w, wall) in walls.iter().enumerate() {
            let h = wall.distance(x);
            if h < r {
                let p = pressure[i] + viscous.map_or(0.0, |v| v[i]);
                let a = crate::contact::wall_volume_change(1.0, r, h).1;
                out[w] -= wall.normal.into_inner() * (p * props.rest_volume[i] * a);
            }
        }
    }
}

impl super::Model {
    /// Whether any wall moves.
    #[inline]
    pub fn has_moving_walls(&self) -> bool {
        !self.wall_motion.is_empty()
    }

    /// Puts the moving walls where they are at time `t` (point and velocity); a no-op when
    /// every wall is fixed.
    pub fn move_walls(&mut self, t: f64) {
        for (w, m) in self.wall_motion.iter().enumerate() {
            if let Some(m) = m.as_ref().filter(|m| m.piston().is_none()) {
                self.walls[w].point = self.wall_points0[w] + m.displacement(t);
                self.walls[w].velocity = m.velocity(t);
            }
        }
    }

    /// The power the prescribed walls put into the particles, Σ_w F_w·v_w with F_w = −R_w
    /// the walls' push ([`wall_reactions`]), at positions `pos` and the pressures in `ev`
    /// (plus its viscous ones with `viscous`), the walls where [`Model::move_walls`] put
    /// them. 0 when every wall is fixed. The reactions stay for [`Model::piston_forces`];
    /// the pistons' own power is not in the sum.
    pub fn wall_power(&mut self, pos: &[Vector3<f64>], ev: &super::Eval, viscous: bool) -> f64 {
        if !self.has_moving_walls() {
            return 0.0;
        }
        let mut r = std::mem::take(&mut self.wall_reaction);
        let visc = (viscous && self.dissipative()).then_some(&ev.viscous[..]);
        wall_reactions(&self.walls, pos, &self.props, &ev.pressure, visc, &mut r);
        let piston = |w: usize| self.pistons.iter().any(|&(k, _)| k == w);
        let p = self
            .walls
            .iter()
            .zip(&r)
            .enumerate()
            .map(|(k, (w, f))| if piston(k) { 0.0 } else { -f.dot(&w.velocity) })
            .sum();
        self.wall_reaction = r;
        p
    }
}

// Pistons.
impl super::Model {
    /// Whether any wall is a piston.
    #[inline]
    pub fn has_pistons(&self) -> bool {
        !self.pistons.is_empty()
    }

    /// The pistons' masses [kg], in wall order.
    pub fn piston_masses(&self) -> impl Iterator<Item = f64> + '_ {
        self.pistons.iter().map(|(_, p)| p.mass)
    }

    /// Puts each piston wall where `pistons` says: its point displaced from the scene's, its
    /// velocity the piston's.
    pub fn place_pistons(&mut self, pistons: &[crate::scene::PistonState]) {
        for (&(w, _), s) in self.pistons.iter().zip(pistons) {
            self.walls[w].point = self.wall_points0[w] + s.displacement;
            self.walls[w].velocity = s.velocity;
        }
    }

    /// The force on each piston at time `t` with the reactions of the last
    /// [`Model::wall_power`], F(t) + M g + R, into `out`; returns the power the pistons put
    /// into the particles, Σ −R·u at the pistons' placed velocities.
    pub fn piston_forces(&self, t: f64, out: &mut Vec<Vector3<f64>>) -> f64 {
        out.clear();
        let g = self.props.gravity.unwrap_or_else(Vector3::zeros);
        let mut power = 0.0;
        for (w, p) in &self.pistons {
            let r = self.wall_reaction[*w];
            out.push(p.force(t) + g * p.mass + r);
            power -= r.dot(&self.walls[*w].velocity);
        }
        power
    }

    /// ∫ (F + M g) dt over [t0, t1] for each piston, into `out`.
    pub fn piston_impulses(&self, t0: f64, t1: f64, out: &mut Vec<Vector3<f64>>) {
        out.clear();
        let g = self.props.gravity.unwrap_or_else(Vector3::zeros);
        for (_, p) in &self.pistons {
            out.push((p.impulse(t1) - p.impulse(t0)) + g * (p.mass * (t1 - t0)));
        }
    }

    /// The viscous reactions on each piston at positions `pos` with the viscous pressures
    /// `q`, into `out` (for the dissipative sub-flow).
    pub(super) fn piston_viscous(
        &self,
        pos: &[Vector3<f64>],
        q: &[f64],
        out: &mut Vec<Vector3<f64>>,
    ) {
        let mut r = Vec::new();
        wall_reactions(&self.walls, pos, &self.props, q, None, &mut r);
        out.clear();
        out.extend(self.pistons.iter().map(|&(w, _)| r[w]));
    }
}
