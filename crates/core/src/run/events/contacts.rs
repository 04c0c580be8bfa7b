//! Contacts of the event-driven loop: the active set, the candidate pairs watched, the
//! events, and the gap functions whose roots are the events.

use crate::model::{Eval, Model};
use crate::neighbours::{CellList, NeighbourSearch};
use crate::state::State;
use nalgebra::Vector3;

/// Active contacts: pairs (i < j) and (particle, wall) couples.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct ContactSet {
    pub(super) pairs: Vec<(u32, u32)>,
    pub(super) walls: Vec<(u32, u32)>,
}

impl ContactSet {
    pub(super) fn is_empty(&self) -> bool {
        self.pairs.is_empty() && self.walls.is_empty()
    }
    pub(super) fn toggle(&mut self, e: EventKind) {
        match e {
            EventKind::Pair(i, j) => toggle(&mut self.pairs, (i, j)),
            EventKind::Wall(i, w) => toggle(&mut self.walls, (i, w)),
            EventKind::Peak(_) => {}
        }
    }
}

pub(super) fn toggle(v: &mut Vec<(u32, u32)>, x: (u32, u32)) {
    match v.binary_search(&x) {
        Ok(k) => {
            v.remove(k);
        }
        Err(k) => v.insert(k, x),
    }
}

/// The pairs whose gaps an event-driven run watches: every pair for small scenes, else the
/// pairs of a cell list with a Verlet skin ([`CellList`]). The list holds every pair within
/// r_i + r_j + skin of its build positions and is refreshed (rebuilt when a particle has moved
/// half the skin) before each check; free-flight drifts are cut so that no particle moves
/// more than a quarter of the skin in one, so no pair outside the list can touch unseen.
pub(super) struct Candidates {
    pub(super) cells: Option<CellList>,
    n: usize,
}

impl Candidates {
    pub(super) fn new(radius: &[f64]) -> Self {
        let n = radius.len();
        let cells =
            (n >= crate::neighbours::BRUTE_FORCE_BELOW).then(|| CellList::for_radii(radius));
        Candidates { cells, n }
    }
    /// Brings the cell list up to date for `pos`.
    pub(super) fn refresh(&mut self, pos: &[Vector3<f64>], radius: &[f64]) {
        if let Some(c) = &mut self.cells {
            c.update(pos, radius, false);
        }
    }
    /// Calls `f(i, j)` for every candidate pair, i < j.
    pub(super) fn for_each_pair(&self, mut f: impl FnMut(usize, usize)) {
        match &self.cells {
            None => {
                for i in 0..self.n {
                    for j in i + 1..self.n {
                        f(i, j);
                    }
                }
            }
            Some(c) => c.lists().pairs().for_each(|(i, j)| f(i, j)),
        }
    }
    /// The longest free drift [s] that keeps the list valid, for particle speeds up to `v_max`.
    pub(super) fn max_drift(&self, v_max: f64) -> f64 {
        match &self.cells {
            Some(c) if v_max > 0.0 => 0.25 * c.skin() / v_max,
            _ => f64::INFINITY,
        }
    }
}

/// What an event is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum EventKind {
    Pair(u32, u32),
    Wall(u32, u32),
    Peak(u32),
}

/// Gap of a pair or wall couple at state `st` (negative = overlapping).
pub(super) fn gap(model: &Model, st: &State, e: EventKind, ev: &Eval) -> f64 {
    let p = &model.props;
    match e {
        EventKind::Pair(i, j) => {
            let (i, j) = (i as usize, j as usize);
            (st.position[i] - st.position[j]).norm() - p.radius[i] - p.radius[j]
        }
        EventKind::Wall(i, w) => {
            model.walls()[w as usize].distance(&st.position[i as usize]) - p.radius[i as usize]
        }
        EventKind::Peak(i) => ev.volume_rate[i as usize],
    }
}

/// Whether couple `e` is in `set`.
pub(super) fn is_active(set: &ContactSet, e: EventKind) -> bool {
    match e {
        EventKind::Pair(i, j) => set.pairs.binary_search(&(i, j)).is_ok(),
        EventKind::Wall(i, w) => set.walls.binary_search(&(i, w)).is_ok(),
        EventKind::Peak(_) => false,
    }
}

/// Whether the gap of couple `e` is shrinking at `st`.
pub(super) fn closing(model: &Model, st: &State, e: EventKind) -> bool {
    let p = &model.props;
    match e {
        EventKind::Pair(i, j) => {
            let (i, j) = (i as usize, j as usize);
            let dv = st.momentum[i] * p.inv_mass[i] - st.momentum[j] * p.inv_mass[j];
            (st.position[i] - st.position[j]).dot(&dv) < 0.0
        }
        EventKind::Wall(i, w) => {
            model.walls()[w as usize]
                .normal
                .dot(&st.momentum[i as usize])
                < 0.0
        }
        EventKind::Peak(_) => false,
    }
}

/// Pairs and walls in contact geometrically (gap < 0) at `st`.
pub(super) fn geometric_set(model: &Model, cand: &Candidates, st: &State) -> ContactSet {
    let p = &model.props;
    let mut set = ContactSet::default();
    cand.for_each_pair(|i, j| {
        if (st.position[i] - st.position[j]).norm() < p.radius[i] + p.radius[j] {
            set.pairs.push((i as u32, j as u32));
        }
    });
    set.pairs.sort_unstable();
    for i in 0..st.len() {
        for (w, wall) in model.walls().iter().enumerate() {
            if wall.distance(&st.position[i]) < p.radius[i] {
                set.walls.push((i as u32, w as u32));
            }
        }
    }
    set
}

/// Events whose function changed sign between (y0, ev0) and (y1, ev1), with a linear
/// estimate of where in the step (0..1) each happened. Returns also couples that must be
/// toggled at y0 already (a sign that was wrong at the start of the step).
#[allow(clippy::too_many_arguments)]
pub(super) fn detect(
    model: &Model,
    cand: &Candidates,
    set: &ContactSet,
    y0: &State,
    ev0: &Eval,
    y1: &State,
    ev1: &Eval,
    peaks: bool,
    out: &mut Vec<(EventKind, f64)>,
    at_start: &mut Vec<EventKind>,
) {
    out.clear();
    at_start.clear();
    let n = y0.len();
    let mut consider = |e: EventKind, active: bool| {
        let g0 = gap(model, y0, e, ev0);
        let g1 = gap(model, y1, e, ev1);
        if active && g1 > 0.0 {
            // An active couple that is still closing at the step start has just been
            // switched on (its gap there is zero up to round-off, of either sign), so a step
            // that ends past its separation stepped over the whole contact: a separation
            // inside the step, not before it. Toggling it off at the start instead made the
            // free flight switch it straight back on at the same instant, forever (a dt
            // longer than the contact hung the run).
            if g0 < 0.0 || closing(model, y0, e) {
                let g0 = g0.min(0.0);
                out.push((e, g0 / (g0 - g1)));
            } else {
                at_start.push(e);
            }
        } else if !active && g1 < 0.0 {
            if g0 > 0.0 {
                out.push((e, g0 / (g0 - g1)));
            } else {
                at_start.push(e);
            }
        }
    };
    cand.for_each_pair(|i, j| {
        let e = EventKind::Pair(i as u32, j as u32);
        consider(e, set.pairs.binary_search(&(i as u32, j as u32)).is_ok());
    });
    for i in 0..n {
        for w in 0..model.walls().len() {
            let e = EventKind::Wall(i as u32, w as u32);
            consider(e, set.walls.binary_search(&(i as u32, w as u32)).is_ok());
        }
    }
    if peaks {
        for i in 0..n {
            if ev1.contacts[i] > 0 && ev0.contacts[i] > 0 {
                let (r0, r1) = (ev0.volume_rate[i], ev1.volume_rate[i]);
                // Compression (V' < 0) turning into expansion: the volume minimum, P maximum.
                if r0 < 0.0 && r1 >= 0.0 {
                    out.push((EventKind::Peak(i as u32), r0 / (r0 - r1)));
                }
            }
        }
    }
}

/// Earliest predicted onset in free flight: time from now, and the couples that touch then.
pub(super) fn earliest_onset(
    model: &Model,
    cand: &Candidates,
    st: &State,
    hits: &mut Vec<EventKind>,
) -> f64 {
    let p = &model.props;
    let n = st.len();
    let mut best = f64::INFINITY;
    hits.clear();
    let mut offer = |tau: f64, e: EventKind, hits: &mut Vec<EventKind>| {
        if tau < best * (1.0 - 1e-12) {
            best = tau;
            hits.clear();
            hits.push(e);
        } else if tau <= best * (1.0 + 1e-12) {
            hits.push(e);
        }
    };
    let vel = |i: usize| st.momentum[i] * p.inv_mass[i];
    cand.for_each_pair(|i, j| {
        let dx = st.position[i] - st.position[j];
        let dv = vel(i) - vel(j);
        let r = p.radius[i] + p.radius[j];
        let b = dx.dot(&dv);
        if b >= 0.0 {
            return; // separating
        }
        let a = dv.norm_squared();
        let c = dx.norm_squared() - r * r;
        let disc = b * b - a * c;
        if disc < 0.0 {
            return; // misses
        }
        // Smaller root of a τ² + 2bτ + c = 0, in the cancellation-free form.
        let tau = (c / (-b + disc.sqrt())).max(0.0);
        offer(tau, EventKind::Pair(i as u32, j as u32), hits);
    });
    for i in 0..n {
        let vi = vel(i);
        for (w, wall) in model.walls().iter().enumerate() {
            let vn = wall.normal.dot(&vi);
            if vn < 0.0 {
                let tau = ((wall.distance(&st.position[i]) - p.radius[i]) / -vn).max(0.0);
                offer(tau, EventKind::Wall(i as u32, w as u32), hits);
            }
        }
    }
    best
}
