//! Event-driven integration: contact onsets, separations and pressure peaks are located by
//! root finding and steps land on them; contact-free intervals are one exact drift.
//!
//! `docs/MODEL.md` §Events. Between events the set of active contacts is fixed, and the
//! right-hand side is evaluated over that set with the analytic (compression-branch) formulas,
//! so it is C^∞ inside a segment: the kink (or jump) of the force at d = r_i + r_j is never
//! stepped over, and every stepper keeps its order. Three kinds of event:
//!
//! * onset of an inactive pair (gap g = d - r_i - r_j, or h - r for a wall, crosses 0 downward);
//! * separation of an active pair (g crosses 0 upward);
//! * a pressure peak of a particle (its volume rate V' crosses 0 upward): landing there makes
//!   the tracked peak pressure, density and temperature exact, not sampled.
//!
//! A step whose end state shows a sign change is retaken from its start with the step size
//! found by Illinois (modified regula falsi) on h ↦ g(step(y0, h)); the retaken steps use the
//! same formula, so the landing state is a genuine step of the method. With no contact
//! anywhere, the earliest onset is predicted exactly (a quadratic in time per pair, linear per
//! wall) and the particles drift straight to it.
//!
//! The gap checks run over all pairs: O(N²) per step. Event-driven runs are meant for
//! accuracy-critical scenes of up to a few hundred particles; large beds use the fixed-step
//! steppers with the cell list.

use crate::contact::pair_volume_change;
use crate::error::{Error, Result};
use crate::model::{Eval, Model};
use crate::neighbours::{CellList, NeighbourSearch};
use crate::observe::{Observer, Summary};
use crate::run::book::Book;
use crate::run::numbering::Relabelling;
use crate::scene::Scene;
use crate::settings::StepperKind;
use crate::settings::{RunSettings, DEFAULT_RTOL};
use crate::state::State;
use crate::stepper::tableau::{ErrorEstimate, Tableau, DOP853, DOPRI5, RK4};
use crate::stepper::yoshida4_weights;
use nalgebra::Vector3;

/// Active contacts: pairs (i < j) and (particle, wall) couples.
#[derive(Debug, Clone, Default, PartialEq)]
struct ContactSet {
    pairs: Vec<(u32, u32)>,
    walls: Vec<(u32, u32)>,
}

impl ContactSet {
    fn is_empty(&self) -> bool {
        self.pairs.is_empty() && self.walls.is_empty()
    }
    fn toggle(&mut self, e: EventKind) {
        match e {
            EventKind::Pair(i, j) => toggle(&mut self.pairs, (i, j)),
            EventKind::Wall(i, w) => toggle(&mut self.walls, (i, w)),
            EventKind::Peak(_) => {}
        }
    }
}

fn toggle(v: &mut Vec<(u32, u32)>, x: (u32, u32)) {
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
struct Candidates {
    cells: Option<CellList>,
    n: usize,
}

impl Candidates {
    fn new(radius: &[f64]) -> Self {
        let n = radius.len();
        let cells =
            (n >= crate::neighbours::BRUTE_FORCE_BELOW).then(|| CellList::for_radii(radius));
        Candidates { cells, n }
    }
    /// Brings the cell list up to date for `pos`.
    fn refresh(&mut self, pos: &[Vector3<f64>], radius: &[f64]) {
        if let Some(c) = &mut self.cells {
            c.update(pos, radius, false);
        }
    }
    /// Calls `f(i, j)` for every candidate pair, i < j.
    fn for_each_pair(&self, mut f: impl FnMut(usize, usize)) {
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
    fn max_drift(&self, v_max: f64) -> f64 {
        match &self.cells {
            Some(c) if v_max > 0.0 => 0.25 * c.skin() / v_max,
            _ => f64::INFINITY,
        }
    }
}

/// What an event is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum EventKind {
    Pair(u32, u32),
    Wall(u32, u32),
    Peak(u32),
}

/// The time-stepping method inside contact segments.
enum Method {
    Rk(&'static Tableau),
    Symplectic(Vec<f64>),
}

/// Time derivative of the state.
#[derive(Clone)]
struct Deriv {
    dx: Vec<Vector3<f64>>,
    dp: Vec<Vector3<f64>>,
    du: Vec<f64>,
}

impl Deriv {
    fn zeros(n: usize) -> Self {
        Deriv {
            dx: vec![Vector3::zeros(); n],
            dp: vec![Vector3::zeros(); n],
            du: vec![0.0; n],
        }
    }
    fn set_from(&mut self, model: &Model, st: &State, ev: &Eval) {
        for i in 0..st.len() {
            self.dx[i] = st.momentum[i] * model.props.inv_mass[i];
            self.dp[i] = ev.force[i];
            self.du[i] = -(ev.pressure[i] + ev.viscous[i]) * ev.volume_rate[i];
        }
    }
}

/// The evaluator over a fixed contact set.
struct SetRhs<'m> {
    model: &'m Model,
    /// Whether forces include the viscous pressure (Runge–Kutta) or leave it to a separate
    /// dissipative sub-flow (symplectic steppers).
    viscous_force: bool,
}

impl SetRhs<'_> {
    /// Volumes, pressures (compression branch wherever a contact is active), forces and
    /// volume rates of `st` with the contacts in `set`.
    fn eval(&self, set: &ContactSet, st: &State, time: f64, ev: &mut Eval) -> Result<()> {
        self.volumes(set, st, ev);
        self.finish(set, st, time, ev)
    }

    /// Volumes of `st` with the contacts in `set`.
    fn volumes(&self, set: &ContactSet, st: &State, ev: &mut Eval) {
        let p = &self.model.props;
        ev.volume.copy_from_slice(&p.rest_volume);
        ev.contacts.fill(0);
        for &(i, j) in &set.pairs {
            let (i, j) = (i as usize, j as usize);
            let r_sum = p.radius[i] + p.radius[j];
            let d = (st.position[i] - st.position[j]).norm();
            ev.volume[i] += pair_volume_change(p.rest_volume[i], r_sum, d).0;
            ev.volume[j] += pair_volume_change(p.rest_volume[j], r_sum, d).0;
            ev.contacts[i] += 1;
            ev.contacts[j] += 1;
        }
        let walls = self.model.walls();
        for &(i, w) in &set.walls {
            let i = i as usize;
            let h = walls[w as usize].distance(&st.position[i]);
            ev.volume[i] += pair_volume_change(p.rest_volume[i], p.radius[i], h).0;
            ev.contacts[i] += 1;
        }
    }

    /// Pressures, forces and volume rates from the volumes already in `ev`.
    fn finish(&self, set: &ContactSet, st: &State, time: f64, ev: &mut Eval) -> Result<()> {
        let m = self.model;
        let p = &m.props;
        let n = st.len();
        ev.force.fill(Vector3::zeros());
        let mut in_contact = 0;
        for i in 0..n {
            let e = st.internal_energy[i] / p.rest_volume[i];
            let eos = m.eos_of(i);
            ev.pressure[i] = if ev.contacts[i] == 0 {
                eos.gamma0 * e
            } else {
                in_contact += 1;
                let v = ev.volume[i];
                if !v.is_finite() {
                    return Err(Error::NonFinite {
                        particle: i,
                        time,
                        quantity: "volume",
                        value: v,
                    });
                }
                if v <= 0.0 {
                    return Err(Error::VolumeCollapse {
                        particle: i,
                        time,
                        volume: v,
                    });
                }
                let mu = p.rest_volume[i] / v - 1.0;
                if mu > m.mu_max_of(i) {
                    return Err(Error::EosRange {
                        particle: i,
                        time,
                        density: p.mass[i] / v,
                        mu,
                        mu_max: m.mu_max_of(i),
                        material: m.material_name_of(i).to_string(),
                    });
                }
                eos.pressure_compression(mu, e)
            };
            if !ev.pressure[i].is_finite() {
                return Err(Error::NonFinite {
                    particle: i,
                    time,
                    quantity: "pressure",
                    value: ev.pressure[i],
                });
            }
        }
        ev.particles_in_contact = in_contact;
        self.rates(set, st, ev);
        // Optional bulk viscosity: q from the volume rates, acting in compression only.
        m.viscous_pressures(ev);
        let mut force = std::mem::take(&mut ev.force);
        if self.viscous_force && m.dissipative() {
            self.pair_forces(set, st, |i| ev.pressure[i] + ev.viscous[i], &mut force);
        } else {
            self.pair_forces(set, st, |i| ev.pressure[i], &mut force);
        }
        ev.force = force;
        Ok(())
    }

    /// Forces of the contacts in `set` from per-particle pressures `pr`, added to `force`.
    fn pair_forces(
        &self,
        set: &ContactSet,
        st: &State,
        pr: impl Fn(usize) -> f64,
        force: &mut [Vector3<f64>],
    ) {
        let p = &self.model.props;
        let walls = self.model.walls();
        for &(i, j) in &set.pairs {
            let (i, j) = (i as usize, j as usize);
            let r_sum = p.radius[i] + p.radius[j];
            let dx = st.position[i] - st.position[j];
            let d = dx.norm();
            let nrm = dx / d;
            let ai = pair_volume_change(p.rest_volume[i], r_sum, d).1;
            let aj = pair_volume_change(p.rest_volume[j], r_sum, d).1;
            let f = nrm * (pr(i) * ai + pr(j) * aj);
            force[i] += f;
            force[j] -= f;
        }
        for &(i, w) in &set.walls {
            let i = i as usize;
            let wall = &walls[w as usize];
            let h = wall.distance(&st.position[i]);
            let a = pair_volume_change(p.rest_volume[i], p.radius[i], h).1;
            force[i] += wall.normal.into_inner() * (pr(i) * a);
        }
    }

    /// The dissipative sub-flow D(h) over the contacts in `set` (see `Model::dissipate`);
    /// `ev` holds the evaluation at `st` and is refreshed afterwards.
    fn dissipate(
        &self,
        set: &ContactSet,
        st: &mut State,
        time: f64,
        h: f64,
        ev: &mut Eval,
        f_q: &mut Vec<Vector3<f64>>,
    ) -> Result<()> {
        let m = self.model;
        if !m.dissipative() || ev.particles_in_contact == 0 {
            return Ok(());
        }
        f_q.clear();
        f_q.resize(st.len(), Vector3::zeros());
        self.pair_forces(set, st, |i| ev.viscous[i], f_q);
        if crate::model::apply_dissipation(
            &m.props,
            &mut st.momentum,
            &mut st.internal_energy,
            h,
            f_q,
            &ev.viscous,
            &ev.volume_rate,
        ) {
            self.finish(set, st, time, ev)?;
        }
        Ok(())
    }

    /// Volume rates V' of `st` with the contacts in `set`.
    fn rates(&self, set: &ContactSet, st: &State, ev: &mut Eval) {
        let p = &self.model.props;
        ev.volume_rate.fill(0.0);
        for &(i, j) in &set.pairs {
            let (i, j) = (i as usize, j as usize);
            let r_sum = p.radius[i] + p.radius[j];
            let dx = st.position[i] - st.position[j];
            let d = dx.norm();
            let closing =
                (dx / d).dot(&(st.momentum[i] * p.inv_mass[i] - st.momentum[j] * p.inv_mass[j]));
            ev.volume_rate[i] += pair_volume_change(p.rest_volume[i], r_sum, d).1 * closing;
            ev.volume_rate[j] += pair_volume_change(p.rest_volume[j], r_sum, d).1 * closing;
        }
        let walls = self.model.walls();
        for &(i, w) in &set.walls {
            let i = i as usize;
            let wall = &walls[w as usize];
            let a = pair_volume_change(
                p.rest_volume[i],
                p.radius[i],
                wall.distance(&st.position[i]),
            )
            .1;
            ev.volume_rate[i] += a * wall.normal.dot(&(st.momentum[i] * p.inv_mass[i]));
        }
    }
}

/// Gap of a pair or wall couple at state `st` (negative = overlapping).
fn gap(model: &Model, st: &State, e: EventKind, ev: &Eval) -> f64 {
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
fn is_active(set: &ContactSet, e: EventKind) -> bool {
    match e {
        EventKind::Pair(i, j) => set.pairs.binary_search(&(i, j)).is_ok(),
        EventKind::Wall(i, w) => set.walls.binary_search(&(i, w)).is_ok(),
        EventKind::Peak(_) => false,
    }
}

/// Whether the gap of couple `e` is shrinking at `st`.
fn closing(model: &Model, st: &State, e: EventKind) -> bool {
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

/// Buffers and method of the event-driven loop.
struct Integrator<'m> {
    rhs: SetRhs<'m>,
    method: Method,
    k: Vec<Deriv>,
    k_new: Deriv,
    stage: State,
    ev_stage: Eval,
    v_old: Vec<f64>,
    f_q: Vec<Vector3<f64>>,
    evaluations: u64,
    /// Reference scales of the error norm: radius, momentum and energy per particle.
    scale_x: Vec<f64>,
    scale_p: Vec<f64>,
    scale_u: Vec<f64>,
    rtol: f64,
}

impl Integrator<'_> {
    /// One step of size h from (y0, ev0) into (y1, ev1). Returns the error norm (0 for
    /// fixed-step methods).
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        set: &ContactSet,
        y0: &State,
        ev0: &Eval,
        t: f64,
        h: f64,
        y1: &mut State,
        ev1: &mut Eval,
    ) -> Result<f64> {
        let n = y0.len();
        match &self.method {
            Method::Rk(tab) => {
                self.k[0].set_from(self.rhs.model, y0, ev0);
                for s in 1..tab.c.len() {
                    let row = tab.a[s];
                    for i in 0..n {
                        let (mut dx, mut dp, mut du) = (Vector3::zeros(), Vector3::zeros(), 0.0);
                        for (j, &a) in row.iter().enumerate().take(s) {
                            if a != 0.0 {
                                dx += self.k[j].dx[i] * a;
                                dp += self.k[j].dp[i] * a;
                                du += self.k[j].du[i] * a;
                            }
                        }
                        self.stage.position[i] = y0.position[i] + dx * h;
                        self.stage.momentum[i] = y0.momentum[i] + dp * h;
                        self.stage.internal_energy[i] = y0.internal_energy[i] + du * h;
                    }
                    self.rhs
                        .eval(set, &self.stage, t + tab.c[s] * h, &mut self.ev_stage)?;
                    self.evaluations += 1;
                    self.k[s].set_from(self.rhs.model, &self.stage, &self.ev_stage);
                }
                for i in 0..n {
                    let (mut dx, mut dp, mut du) = (Vector3::zeros(), Vector3::zeros(), 0.0);
                    for (j, &b) in tab.b.iter().enumerate() {
                        dx += self.k[j].dx[i] * b;
                        dp += self.k[j].dp[i] * b;
                        du += self.k[j].du[i] * b;
                    }
                    y1.position[i] = y0.position[i] + dx * h;
                    y1.momentum[i] = y0.momentum[i] + dp * h;
                    y1.internal_energy[i] = y0.internal_energy[i] + du * h;
                }
                self.rhs.eval(set, y1, t + h, ev1)?;
                self.evaluations += 1;
                Ok(match tab.error {
                    ErrorEstimate::None => 0.0,
                    ErrorEstimate::Embedded(e) => {
                        self.k_new.set_from(self.rhs.model, y1, ev1);
                        self.error_norm(y0, y1, h, |c, i| {
                            let s = tab.b.len();
                            let mut acc = c.pick(&self.k_new, i) * e[s];
                            for (j, &ej) in e.iter().enumerate().take(s) {
                                acc += c.pick(&self.k[j], i) * ej;
                            }
                            acc
                        })
                    }
                    ErrorEstimate::Dop853 { e5, e3 } => {
                        self.k_new.set_from(self.rhs.model, y1, ev1);
                        let s = tab.b.len();
                        let comb = |w: &[f64], c: Comp, i: usize| {
                            let mut acc = c.pick(&self.k_new, i) * w[s];
                            for (j, &wj) in w.iter().enumerate().take(s) {
                                acc += c.pick(&self.k[j], i) * wj;
                            }
                            acc
                        };
                        let e5n = self.error_norm(y0, y1, 1.0, |c, i| comb(e5, c, i));
                        let e3n = self.error_norm(y0, y1, 1.0, |c, i| comb(e3, c, i));
                        if e5n == 0.0 && e3n == 0.0 {
                            0.0
                        } else {
                            // Hairer: err = |h| err5² / sqrt(err5² + 0.01 err3²) (RMS norms).
                            h.abs() * e5n * e5n / (e5n * e5n + 0.01 * e3n * e3n).sqrt()
                        }
                    }
                })
            }
            Method::Symplectic(weights) => {
                y1.clone_from(y0);
                ev1.clone_from(ev0);
                // Splitting D(h/2) ∘ Φ_h ∘ D(h/2) with the dissipative sub-flow outside the
                // composition (a no-op for conservative scenes).
                self.rhs
                    .dissipate(set, y1, t, 0.5 * h, ev1, &mut self.f_q)?;
                let mut tt = t;
                let p = &self.rhs.model.props;
                for &w in weights {
                    let sub = w * h;
                    for i in 0..n {
                        y1.momentum[i] += ev1.force[i] * (0.5 * sub);
                        y1.position[i] += y1.momentum[i] * (p.inv_mass[i] * sub);
                    }
                    self.v_old.copy_from_slice(&ev1.volume);
                    // Volumes at the drifted positions, then U along the isentrope.
                    self.rhs.volumes(set, y1, ev1);
                    self.rhs
                        .model
                        .advance_isentropic(&self.v_old, ev1, &mut y1.internal_energy);
                    // Failures are reported inside [t, t + h]: the triple jump's middle
                    // sub-step runs backwards, so tt + sub can lie before t (negative times
                    // in error messages at t = 0).
                    self.rhs.finish(set, y1, (tt + sub).clamp(t, t + h), ev1)?;
                    self.evaluations += 1;
                    for i in 0..n {
                        y1.momentum[i] += ev1.force[i] * (0.5 * sub);
                    }
                    tt += sub;
                }
                // Volume rates (for peak detection) at the final momenta.
                self.rhs.rates(set, y1, ev1);
                if self.rhs.model.dissipative() {
                    self.rhs.model.viscous_pressures(ev1);
                    self.rhs
                        .dissipate(set, y1, t + h, 0.5 * h, ev1, &mut self.f_q)?;
                }
                Ok(0.0)
            }
        }
    }

    /// RMS norm of the error estimate `err(c, i)` (times h) over all components, each scaled
    /// by rtol times its reference size.
    fn error_norm(&self, y0: &State, y1: &State, h: f64, err: impl Fn(Comp, usize) -> f64) -> f64 {
        let n = y0.len();
        let mut sum = 0.0;
        for i in 0..n {
            for c in 0..3 {
                let ex = err(Comp::X(c), i) * h / (self.rtol * self.scale_x[i]);
                let sp = self.rtol
                    * (self.scale_p[i] + y0.momentum[i][c].abs().max(y1.momentum[i][c].abs()));
                let ep = err(Comp::P(c), i) * h / sp;
                sum += ex * ex + ep * ep;
            }
            let su = self.rtol
                * (self.scale_u[i] + y0.internal_energy[i].abs().max(y1.internal_energy[i].abs()));
            let eu = err(Comp::U, i) * h / su;
            sum += eu * eu;
        }
        (sum / (7 * n) as f64).sqrt()
    }
}

/// One scalar component of a particle's derivative.
#[derive(Clone, Copy)]
enum Comp {
    X(usize),
    P(usize),
    U,
}

impl Comp {
    #[inline]
    fn pick(self, k: &Deriv, i: usize) -> f64 {
        match self {
            Comp::X(c) => k.dx[i][c],
            Comp::P(c) => k.dp[i][c],
            Comp::U => k.du[i],
        }
    }
}

/// Pairs and walls in contact geometrically (gap < 0) at `st`.
fn geometric_set(model: &Model, cand: &Candidates, st: &State) -> ContactSet {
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
fn detect(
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
fn earliest_onset(model: &Model, cand: &Candidates, st: &State, hits: &mut Vec<EventKind>) -> f64 {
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

/// Shortest linearised contact half-period π r/(3c) among particles in contact (or all).
fn contact_time(model: &Model, ev: &Eval) -> f64 {
    let p = &model.props;
    let mut tc = f64::INFINITY;
    for i in 0..p.len() {
        if ev.contacts[i] > 0 || ev.particles_in_contact == 0 {
            tc = tc.min(std::f64::consts::PI * p.radius[i] / (3.0 * model.eos_of(i).c0));
        }
    }
    tc
}

/// The step per contact episode of a fixed-step method from a tolerance:
/// h = t_c · rtol^(1/p) · C_p, with C_p calibrated on the paper's example so that the final
/// velocities' relative error is about rtol (`docs/MODEL.md` §Events).
fn fixed_step_for(kind: StepperKind, rtol: f64, tc: f64) -> f64 {
    let (p, c) = match kind {
        StepperKind::Verlet => (2.0, 0.9),
        StepperKind::Yoshida4 => (4.0, 1.1),
        _ => (4.0, 1.9),
    };
    tc * c * rtol.powf(1.0 / p)
}

/// Accepted adaptive steps in a row, each after a failed trial, at which the trial's error is
/// taken to be the solution's (see `run_events`). Each such step covers a fraction of the
/// remaining distance to the failure, so 64 of them leave it at round-off distance.
const ADAPTIVE_FAILING_STREAK: u32 = 64;

/// A step that an event cuts to less than this fraction of the step tried is a *tiny* step.
const ZENO_FRACTION: f64 = 1e-9;

/// Tiny steps in a row after which the couples they switched are held in their state for one
/// full step. A couple at zero gap whose contact pushes it apart while its neighbours push it
/// together (a sliding mode: dense beds past the stability limit) is switched on and off at
/// instants a few ulps apart forever; a legitimate event lands that close to the step start
/// with probability ~1e-9, so 64 of them in a row never happen otherwise. Holding the couples
/// for one step costs a first-order error at them, as a fixed step has, and guarantees that
/// every 65 steps advance by at least one full step.
const ZENO_STREAK: u32 = 64;

/// Runs `scene` event-driven. Called by [`crate::run::simulate`].
pub fn run_events(
    scene: &Scene,
    settings: &RunSettings,
    model: Model,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let n = scene.len();
    let props = model.props.clone();
    let rtol = settings.rtol.unwrap_or(DEFAULT_RTOL);
    let method = match settings.stepper {
        StepperKind::Rk4 => Method::Rk(&RK4),
        StepperKind::Dopri5 => Method::Rk(&DOPRI5),
        StepperKind::Dop853 => Method::Rk(&DOP853),
        StepperKind::Verlet => Method::Symplectic(vec![1.0]),
        StepperKind::Yoshida4 => Method::Symplectic(yoshida4_weights().to_vec()),
    };
    // A given dt fixes the step of any method (the embedded pairs then run without error
    // control, which is how their order is measured).
    let adaptive = settings.stepper.adaptive() && settings.dt.is_none();
    let v_ref = scene
        .velocities()
        .iter()
        .map(|v| v.norm())
        .fold(1.0, f64::max);
    let stages = match &method {
        Method::Rk(t) => t.c.len(),
        Method::Symplectic(_) => 0,
    };
    let mut it = Integrator {
        rhs: SetRhs {
            model: &model,
            viscous_force: !matches!(method, Method::Symplectic(_)),
        },
        method,
        k: vec![Deriv::zeros(n); stages.max(1)],
        k_new: Deriv::zeros(n),
        stage: State::zeros(n),
        ev_stage: Eval::new(&props),
        v_old: props.rest_volume.clone(),
        f_q: Vec::new(),
        evaluations: 0,
        scale_x: props.radius.clone(),
        scale_p: props.mass.iter().map(|m| m * v_ref).collect(),
        scale_u: props.mass.iter().map(|m| m * v_ref * v_ref).collect(),
        rtol,
    };

    let (mut st, mut ev) = Book::initial_state(scene, &model);
    let mut cand = Candidates::new(&props.radius);
    cand.refresh(&st.position, &props.radius);
    let mut set = geometric_set(&model, &cand, &st);
    let first = it.rhs.eval(&set, &st, 0.0, &mut ev);
    let mut pairs = Vec::new();
    if !set.is_empty() {
        cand.for_each_pair(|i, j| pairs.push((i, j)));
    }
    Book::check_initial_overlaps(scene, first, !set.is_empty(), pairs.into_iter())?;
    let numbering = Relabelling::new(&props);
    let mut book = Book::open(
        settings,
        scene,
        props.clone(),
        numbering,
        (&st, &ev),
        observer,
    )?;

    let t_end = settings.t_end;
    let mut t = 0.0;
    let mut steps = 0u64;
    let mut h_prop = f64::NAN;
    // The step just taken (reported by an energy-error stop) and the largest step taken in
    // contact (the summary's dt): `h_prop` is NaN between contact episodes.
    let mut h_step = 0.0;
    let mut h_contact_max = 0.0f64;
    let mut y1 = State::zeros(n);
    let mut ev1 = Eval::new(&props);
    let mut events: Vec<(EventKind, f64)> = Vec::new();
    let mut at_start: Vec<EventKind> = Vec::new();
    // Accepted adaptive steps in a row that each followed a failed trial.
    let mut failing_streak = 0u32;
    // Couples switched at the start of the current step (cleared whenever t advances).
    let mut switched_at_t: Vec<EventKind> = Vec::new();
    let mut hits: Vec<EventKind> = Vec::new();
    // The Zeno guard (see `ZENO_STREAK`): tiny steps in a row, the couples they switched, and
    // the couples held in their state for the current step.
    let mut zeno_streak = 0u32;
    let mut zeno_events: Vec<EventKind> = Vec::new();
    let mut held: Vec<EventKind> = Vec::new();
    let max_steps: u64 = 1 << 40;
    while t < t_end {
        book.poll(observer, steps, t)?;
        if steps > max_steps {
            return Err(Error::invalid(
                "rtol",
                rtol,
                "the step size collapsed: more than 2^40 steps",
            ));
        }
        if set.is_empty() {
            // Free flight: one exact drift to the next onset (or the end), cut where the
            // candidate list would go stale.
            cand.refresh(&st.position, &props.radius);
            let tau = earliest_onset(&model, &cand, &st, &mut hits);
            let v_max = (0..n)
                .map(|i| (st.momentum[i] * props.inv_mass[i]).norm())
                .fold(0.0, f64::max);
            let cut = cand.max_drift(v_max);
            let (tau, hit) = if cut < tau { (cut, false) } else { (tau, true) };
            let t_next = if t + tau < t_end { t + tau } else { t_end };
            let dt = t_next - t;
            h_step = dt;
            for i in 0..n {
                st.position[i] += st.momentum[i] * (props.inv_mass[i] * dt);
            }
            t = t_next;
            if t < t_end && hit {
                for &e in &hits {
                    set.toggle(e);
                }
            }
            it.rhs.eval(&set, &st, t, &mut ev)?;
            h_prop = f64::NAN;
        } else {
            if h_prop.is_nan() {
                let tc = contact_time(&model, &ev);
                h_prop = match settings.dt {
                    Some(dt) => dt,
                    None if adaptive => tc * 0.1 * rtol.powf(1.0 / settings.stepper.order() as f64),
                    None => fixed_step_for(settings.stepper, rtol, tc),
                };
            }
            let mut h = h_prop.min(t_end - t);
            // Adaptive: retry until the error norm is below 1. A trial step that fails (a
            // stage past the EOS's range, a non-finite value) or whose error estimate is not
            // finite is rejected like a too-large one; if the step then collapses, the run
            // stops with the trial's error.
            let mut trial_failure: Option<Error> = None;
            loop {
                let trial = it.step(&set, &st, &ev, t, h, &mut y1, &mut ev1);
                if !adaptive {
                    trial?;
                    break;
                }
                let err = match trial {
                    Ok(e) if e.is_finite() && y1.internal_energy.iter().all(|u| u.is_finite()) => e,
                    Ok(_) => f64::INFINITY,
                    Err(e) => {
                        trial_failure = Some(e);
                        f64::INFINITY
                    }
                };
                let q = match &it.method {
                    Method::Rk(tab) => tab.estimator_order as f64,
                    Method::Symplectic(_) => 1.0,
                };
                let fac = if err == 0.0 {
                    5.0
                } else if err.is_finite() {
                    (0.9 * err.powf(-1.0 / (q + 1.0))).clamp(0.2, 5.0)
                } else {
                    0.2
                };
                if err <= 1.0 {
                    h_prop = h * fac;
                    break;
                }
                h *= fac.min(0.9);
                if h < 1e-6 * f64::EPSILON * t_end.max(1e-30) {
                    return Err(trial_failure.unwrap_or_else(|| {
                        Error::invalid("rtol", rtol, format!("step size underflow at t = {t:e} s"))
                    }));
                }
            }
            // A trajectory that itself runs into a failure (compression reaching the EOS's
            // range) is approached by ever shorter accepted steps, each after a failed trial:
            // a Zeno sequence that never ends. Many in a row mean the failure is the
            // solution's, not the step's: stop with it.
            if adaptive {
                match trial_failure {
                    Some(e) => {
                        failing_streak += 1;
                        if failing_streak >= ADAPTIVE_FAILING_STREAK {
                            return Err(e);
                        }
                    }
                    None => failing_streak = 0,
                }
            }
            cand.refresh(&y1.position, &props.radius);
            detect(
                &model,
                &cand,
                &set,
                &st,
                &ev,
                &y1,
                &ev1,
                true,
                &mut events,
                &mut at_start,
            );
            // A couple switched here already would only be switched back: a pair touching
            // at exactly zero gap that its contact pushes apart while its neighbours push it
            // together (dense pre-compressed beds) flipped on and off at the same t forever.
            // It keeps its state for this step instead.
            at_start.retain(|e| !switched_at_t.contains(e));
            if !held.is_empty() {
                at_start.retain(|e| !held.contains(e));
                events.retain(|(e, _)| !held.contains(e));
            }
            if !at_start.is_empty() {
                // A couple whose state was already past its event at the step start: switch it
                // there and redo the step.
                for &e in &at_start {
                    set.toggle(e);
                }
                switched_at_t.extend_from_slice(&at_start);
                it.rhs.eval(&set, &st, t, &mut ev)?;
                continue;
            }
            switched_at_t.clear();
            let h_tried = h;
            if !events.is_empty() {
                h = locate(
                    &mut it,
                    &model,
                    &cand,
                    &set,
                    &st,
                    &ev,
                    t,
                    h,
                    &mut events,
                    &mut y1,
                    &mut ev1,
                )?;
                for &(e, _) in &events {
                    set.toggle(e);
                }
                if events.iter().any(|(e, _)| !matches!(e, EventKind::Peak(_))) {
                    h_prop = f64::NAN;
                }
                if h < ZENO_FRACTION * h_tried {
                    // Once couples are held, every couple that still cuts the step to a tiny
                    // one joins them at once, until a step of normal length is taken.
                    if held.is_empty() {
                        zeno_streak += 1;
                        zeno_events.extend(events.iter().map(|&(e, _)| e));
                        if zeno_streak >= ZENO_STREAK {
                            held = std::mem::take(&mut zeno_events);
                            zeno_streak = 0;
                        }
                    } else {
                        held.extend(events.iter().map(|&(e, _)| e));
                    }
                    held.sort_unstable();
                    held.dedup();
                } else {
                    zeno_streak = 0;
                    zeno_events.clear();
                    held.clear();
                }
            } else {
                zeno_streak = 0;
                zeno_events.clear();
                held.clear();
            }
            h_step = h;
            h_contact_max = h_contact_max.max(h);
            t = if t + h >= t_end { t_end } else { t + h };
            std::mem::swap(&mut st, &mut y1);
            if set.is_empty() || !events.is_empty() {
                it.rhs.eval(&set, &st, t, &mut ev1)?;
            }
            std::mem::swap(&mut ev, &mut ev1);
        }
        steps += 1;
        let e = book.track(&model, t, (&st, &ev), h_step, None)?;
        book.record(observer, steps, t, (&st, &ev), e, t >= t_end)?;
    }
    let evaluations = it.evaluations;
    let dt = match settings.dt {
        Some(dt) => dt,
        None if h_contact_max > 0.0 => h_contact_max,
        None => h_step,
    };
    let search = if cand.cells.is_some() {
        "cell-list (event-driven)"
    } else {
        "all-pairs (event-driven)"
    };
    Ok(book.close((&st, &ev), dt, steps, evaluations, search))
}

/// Finds the step size that lands on the earliest event of `events` (Illinois on the event
/// function of the retaken step), leaves in `events` the events that happen there and in
/// (y1, ev1) the landing state, and returns the step size.
#[allow(clippy::too_many_arguments)]
fn locate(
    it: &mut Integrator<'_>,
    model: &Model,
    cand: &Candidates,
    set: &ContactSet,
    y0: &State,
    ev0: &Eval,
    t: f64,
    h: f64,
    events: &mut Vec<(EventKind, f64)>,
    y1: &mut State,
    ev1: &mut Eval,
) -> Result<f64> {
    let mut h_hi = h;
    let mut restarted = false;
    let mut scratch_events = Vec::new();
    let mut scratch_start = Vec::new();
    loop {
        let &(e, _) = events
            .iter()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("non-empty");
        let g0 = gap(model, y0, e, ev0);
        // An active couple starts on the contact side even when its gap at its onset is a
        // round-off positive (see `detect`).
        let g0 = if is_active(set, e) { g0.min(0.0) } else { g0 };
        // Bracket [lo, hi] with sign(g(lo)) = sign(g0), sign(g(hi)) opposite.
        let (mut lo, mut hi) = (0.0, h_hi);
        let (mut glo, mut ghi) = (g0, {
            it.step(set, y0, ev0, t, hi, y1, ev1)?;
            gap(model, y1, e, ev1)
        });
        let mut side = 0i8;
        for _ in 0..100 {
            if hi - lo <= 4.0 * f64::EPSILON * (t + hi).abs().max(hi) {
                break;
            }
            let mut x = (lo * ghi - hi * glo) / (ghi - glo);
            if !(x > lo && x < hi) {
                x = 0.5 * (lo + hi);
            }
            it.step(set, y0, ev0, t, x, y1, ev1)?;
            let gx = gap(model, y1, e, ev1);
            if gx == 0.0 {
                hi = x;
                break;
            }
            if (gx > 0.0) == (glo > 0.0) {
                lo = x;
                glo = gx;
                if side == -1 {
                    ghi *= 0.5;
                }
                side = -1;
            } else {
                hi = x;
                ghi = gx;
                if side == 1 {
                    glo *= 0.5;
                }
                side = 1;
            }
        }
        // Land on the far side of the root, so the event has happened in the landing state.
        it.step(set, y0, ev0, t, hi, y1, ev1)?;
        detect(
            model,
            cand,
            set,
            y0,
            ev0,
            y1,
            ev1,
            true,
            &mut scratch_events,
            &mut scratch_start,
        );
        // Other events that also flipped within [0, hi]: if one is (numerically) at the same
        // time as e, it happens together with e; otherwise it is earlier and is located next.
        // After a restart that could not move the landing point (the bracket is at the
        // resolution of t), every flipped event happens there together: without this, two
        // events each "earlier" than the other at the same landing (pressure peaks of two
        // symmetric particles, V' at round-off level) restarted each other forever.
        let same_landing = restarted && hi >= h_hi;
        let mut earlier = false;
        scratch_events.retain(|&(f, _)| {
            if f == e || same_landing {
                return true;
            }
            let gf = gap(model, y1, f, ev1).abs();
            let scale = match f {
                EventKind::Peak(i) => 1e-9 * ev0.volume_rate[i as usize].abs().max(1e-30),
                _ => 1e-12 * model.props.radius.iter().cloned().fold(0.0, f64::max),
            };
            if gf <= scale {
                true
            } else {
                earlier = true;
                false
            }
        });
        if !earlier || hi <= 0.0 {
            if !scratch_events.iter().any(|&(f, _)| f == e) {
                scratch_events.push((e, 1.0));
            }
            events.clear();
            events.extend(scratch_events.iter().copied());
            return Ok(hi);
        }
        // Restart with the earlier events inside [0, hi].
        restarted = true;
        h_hi = hi;
        detect(
            model,
            cand,
            set,
            y0,
            ev0,
            y1,
            ev1,
            true,
            events,
            &mut scratch_start,
        );
        events.retain(|&(f, _)| f != e);
    }
}
