//! The near filter: which slots may touch something before the filter is run again.
//!
//! In a sparse scene most neighbour-list entries are pairs apart by more than the few steps'
//! travel that separate two list builds' checks. The filter marks a slot *near* when one of
//! its row's pairs has a gap below `margin` (d < (r_i + r_j + margin)(1 + 1e-12)) or when it
//! is a wall candidate. A pair's gap shrinks by at most the sum of both partners'
//! displacements, so while every particle has moved less than margin/2 since the filter no
//! pair of a slot that is not near can touch: its volume is V0, its contacts 0, its force 0,
//! its U unchanged, and the symplectic passes skip it (same bits). The displacement is
//! bounded by the sum over the drifts of each drift's largest step, which the drift measures
//! as it moves the particles; the filter runs again once that sum reaches margin/2, at every
//! list build, and after any pass that did not use it. The margin is set at each filter to
//! the travel of [`FILTER_STEPS`] drifts at the current largest step (at most the skin): a
//! scene at rest filters once. When most slots are near (a bed, a dense gas) the passes run
//! whole until the next list build, so the filter costs one scan per build there.

use super::walls::WallCandidates;
use crate::neighbours::NeighbourLists;
use crate::parallel::chunks as par;

/// Drifts a filter lasts at the largest step of the drift it runs in.
const FILTER_STEPS: f64 = 16.0;

/// Relative slack of the filter's test, far above the rounding of d² and of the sums.
const SLACK: f64 = 1e-12;

/// The filter's state (`docs/PERFORMANCE.md` §Sparse contacts).
#[derive(Debug, Default)]
pub(super) struct Near {
    /// Per slot: 1 when near.
    pub(super) flags: Vec<u8>,
    /// The gap below which a pair made its slots near at the filter [m].
    margin: f64,
    /// An upper bound of every particle's displacement since the filter [m].
    travelled: f64,
    /// The list build the flags were found for (`None`: no valid flags).
    build: Option<u64>,
    /// The last volume pass used the flags (the force and isentrope passes after it may).
    pub(super) live: bool,
    /// Volume passes since the filter (0 in the filter's own pass).
    pub(super) passes: u64,
    /// The list build at which the filter found most slots near: whole passes until the next.
    dense_build: Option<u64>,
}

/// What a volume pass does with the filter.
pub(super) enum Plan {
    /// Every slot, as without the filter.
    Whole,
    /// Filter with this margin first, then the near slots.
    Filter(f64),
    /// The near slots of the current flags.
    Reuse,
}

impl Near {
    /// A pass that runs every slot: the flags no longer hold.
    pub(super) fn forget(&mut self) {
        self.build = None;
        self.live = false;
    }

    /// Forgets the dense verdict too (a restored or renumbered search).
    pub(super) fn reset(&mut self) {
        self.forget();
        self.dense_build = None;
    }

    /// Whether the drift should measure its largest step for the filter.
    pub(super) fn wants_steps(&self, builds: u64) -> bool {
        self.dense_build != Some(builds)
    }

    /// The plan of a volume pass with the search at `builds` builds and the skin `skin`,
    /// after a drift whose largest squared step was `step2` (`None`: not measured).
    pub(super) fn plan(&mut self, step2: Option<f64>, builds: u64, skin: f64) -> Plan {
        let Some(step2) = step2 else {
            self.forget();
            return Plan::Whole;
        };
        if self.dense_build == Some(builds) {
            self.forget();
            return Plan::Whole;
        }
        let step = step2.sqrt();
        self.travelled += step;
        let expired = self.travelled > 0.0 && self.travelled * (1.0 + SLACK) >= 0.5 * self.margin;
        if self.build != Some(builds) || expired {
            return Plan::Filter((2.0 * FILTER_STEPS * step).min(skin));
        }
        self.passes += 1;
        self.live = true;
        Plan::Reuse
    }

    /// Records a filter's outcome: `count` of `n` slots near at `margin`. Returns whether
    /// the pass goes on with the flags (false: most slots are near, whole passes).
    pub(super) fn filtered(&mut self, count: usize, n: usize, builds: u64, margin: f64) -> bool {
        if 4 * count > 3 * n {
            self.dense_build = Some(builds);
            self.forget();
            return false;
        }
        self.build = Some(builds);
        self.margin = margin;
        self.travelled = 0.0;
        self.passes = 0;
        self.live = true;
        true
    }

    pub(super) fn heap_bytes(&self) -> usize {
        self.flags.capacity()
    }
}

/// The maximal runs of near slots in `flags`, as ranges of indices into it.
pub(super) fn runs(flags: &[u8]) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
    let mut m = 0;
    std::iter::from_fn(move || {
        let a = m + flags[m..].iter().position(|&f| f != 0)?;
        let b = a + flags[a..]
            .iter()
            .position(|&f| f == 0)
            .unwrap_or(flags.len() - a);
        m = b;
        Some(a..b)
    })
}

/// The filter's scan: flags of every slot at the packed records `xr` (`[x, y, z, r]`), and
/// the pair geometry of the slots that are not near zeroed (their rows are skipped, and a
/// pair out of contact has g = 0). Returns the number of near slots.
pub(super) fn scan(
    par: bool,
    lists: &NeighbourLists,
    xr: &[[f64; 4]],
    candidates: &WallCandidates,
    has_walls: bool,
    margin: f64,
    (flags, geom): (&mut Vec<u8>, &mut [f64]),
) -> usize {
    let n = lists.len();
    flags.resize(n, 0);
    let mut unit = vec![(); n];
    let start = &lists.start;
    let f = |o: usize, fl: &mut [u8], _: &mut [()], g: &mut [f64]| {
        let e0 = start[o] as usize;
        let mut walls = candidates.cursor_at(o);
        let mut count = 0;
        for (m, flag) in fl.iter_mut().enumerate() {
            let k = o + m;
            let [xi, yi, zi, ri] = xr[k];
            let wall = has_walls && walls.walls_of(k) != 0;
            let near = wall
                || lists.of_slot(k).iter().any(|&l| {
                    let [xj, yj, zj, rj] = xr[l as usize];
                    let (dx, dy, dz) = (xi - xj, yi - yj, zi - zj);
                    let lim = (ri + rj + margin) * (1.0 + SLACK);
                    dx * dx + dy * dy + dz * dz < lim * lim
                });
            *flag = u8::from(near);
            if near {
                count += 1;
            } else {
                let e = start[k] as usize - e0..start[k + 1] as usize - e0;
                g[e].fill(0.0);
            }
        }
        count
    };
    par::chunks_csr(par, start, &mut flags[..], &mut unit, geom, &f, &|a, b| {
        a + b
    })
}

#[cfg(test)]
mod tests {
    use super::runs;

    #[test]
    fn runs_are_the_maximal_ranges_of_near_slots() {
        let got: Vec<_> = runs(&[0, 1, 1, 0, 0, 1, 0, 1]).collect();
        assert_eq!(got, vec![1..3, 5..6, 7..8]);
        assert_eq!(runs(&[0, 0]).count(), 0);
        assert_eq!(runs(&[1, 1]).collect::<Vec<_>>(), vec![0..2]);
        assert_eq!(runs(&[]).count(), 0);
    }
}
