//! Symplectic steppers: velocity Verlet and compositions of it.
//!
//! One kick–drift–kick sub-step of size h:
//!
//! ```text
//! p ← p + h/2 F(c, U)
//! c ← c + h p/m,   U ← U_s(V(c))  (U moved along its isentrope dU = -P dV)
//! p ← p + h/2 F(c, U)
//! ```
//!
//! Because U follows the isentrope, the potential Σ U_s(V_k(c)) is a function of positions
//! alone and the scheme is the Störmer–Verlet map of a separable Hamiltonian: symplectic,
//! time-reversible, energy error bounded. Compositions with the triple-jump weights raise the
//! order to 4 (Yoshida 1990) while keeping those properties.
//!
//! With a bulk viscosity the flow is split as D(h/2) ∘ Φ_h ∘ D(h/2), Φ the conservative
//! scheme above and D the dissipative sub-flow ([`Model::dissipate`]), which conserves
//! kinetic plus internal energy to round-off. The scheme is then no longer symplectic (the
//! flow is not Hamiltonian); it stays time-symmetric in its conservative part.

use super::{Stepper, StepperKind};
use crate::error::Result;
use crate::friction::{tangential_pass, wall_tangential_power, PassInput, PassOutput};
use crate::model::{Eval, IsentropeCache, Model};
use crate::state::State;

/// Buffers shared by the kick–drift–kick kernel.
struct Kdk {
    v_old: Vec<f64>,
    /// The cold curve at each particle's last volume, for the next drift.
    cold: IsentropeCache,
    scratch: Eval,
    /// The tangential pass's buffers ([`crate::friction::Work`]).
    friction: crate::friction::Work,
    /// The pistons' forces or impulses.
    piston_buf: Vec<nalgebra::Vector3<f64>>,
    /// Whether the tangential law runs as its own flow outside the sub-steps
    /// ([`Kdk::tangential_flow`]; Yoshida4): the sub-steps then carry the normal forces only.
    tangential_outside: bool,
    /// Heat conduction: true when the exchange runs inside each sub-step, after the drift
    /// (Verlet), false when it runs as half-flows outside the composition (Yoshida4, whose
    /// middle sub-step runs backwards in time).
    conduct_in_substep: bool,
}

impl Kdk {
    fn new(model: &Model, conduct_in_substep: bool) -> Self {
        Kdk {
            v_old: model.props.rest_volume.clone(),
            cold: IsentropeCache::default(),
            scratch: Eval::new(&model.props),
            friction: crate::friction::Work::default(),
            piston_buf: Vec::new(),
            tangential_outside: false,
            conduct_in_substep,
        }
    }

    /// Renumbers the buffers that carry over between steps: new particle k is old `order[k]`.
    fn relabel(&mut self, order: &[u32]) {
        self.v_old = crate::state::permuted(&self.v_old, order);
        self.cold.permute(order);
    }

    /// The dissipative half-flow D(h) of the splitting D(h/2) ∘ Φ_h ∘ D(h/2) (with it the
    /// heat exchange over h, when it runs outside the sub-steps), then forces refreshed for
    /// the changed U (a no-op for conservative scenes).
    fn dissipate(
        &mut self,
        model: &mut Model,
        st: &mut State,
        ev: &mut Eval,
        t: f64,
        h: f64,
    ) -> Result<()> {
        let (dissipated, piston_dke) = model.dissipate(
            &st.position,
            &mut st.momentum,
            &mut st.internal_energy,
            h,
            ev,
            &mut self.scratch,
            &mut st.pistons,
        );
        // Pistons: what the viscous reaction took from a piston's kinetic energy
        // went into the particles' heat: work the piston did on them.
        if dissipated && !st.pistons.is_empty() {
            st.wall_work -= piston_dke;
            model.place_pistons(&st.pistons);
        }
        let conducted = !self.conduct_in_substep && conduct(model, st, ev, h, t)?;
        if dissipated || conducted {
            model.pressures(&st.internal_energy, t, ev)?;
            model.forces(&st.position, &st.momentum, false, ev);
            if !self.tangential_outside {
                add_tangential(st, ev);
            }
        }
        Ok(())
    }

    /// One kick–drift–kick of size `h` from time `t_from`; a failure in it is reported at
    /// time `t_report`. `ev` holds forces at the current state. Moving walls are
    /// put where they are at the drift's end, and their work is the trapezoid of the power
    /// at both ends.
    fn substep(
        &mut self,
        model: &mut Model,
        st: &mut State,
        ev: &mut Eval,
        (t_from, t_report): (f64, f64),
        h: f64,
    ) -> Result<()> {
        let half = 0.5 * h;
        let moving = model.has_moving_walls();
        // The tangential law inside the sub-step, unless it runs as its own flow.
        let inside = st.rotation.is_some() && !self.tangential_outside;
        let spring_power = |model: &Model, st: &State| {
            if inside {
                wall_spring_power(model, st)
            } else {
                0.0
            }
        };
        let power0 = if moving {
            let p = model.wall_power(&st.position, ev, false) + spring_power(model, st);
            model.move_walls(t_from + h);
            p
        } else {
            0.0
        };
        let piston_work = if model.has_pistons() {
            self.piston_kick_drift(model, st, (t_from, h))
        } else {
            0.0
        };
        if let Some(r) = st.rotation.as_deref_mut().filter(|_| inside) {
            r.kick(half);
        }
        // The volumes before the drift; the volume pass overwrites every entry of `ev.volume`.
        std::mem::swap(&mut self.v_old, &mut ev.volume);
        // The forces are the drift's input; the volume pass does not touch them.
        let force = std::mem::take(&mut ev.force);
        let (x, p) = (&mut st.position, &mut st.momentum);
        let drifted = model.drift_volumes(x, p, &force, half, h, t_report, ev);
        ev.force = force;
        drifted?;
        let conducting = self.conduct_in_substep && model.conduction().is_some();
        if inside || conducting {
            // The exchange and the tangential pass read the pressures and heat U; the normal
            // forces follow, once, at the heated U.
            let q_in_records = model.isentrope_pressures(
                &st.position,
                &self.v_old,
                &mut self.cold,
                &mut st.internal_energy,
                t_report,
                ev,
            )?;
            let heated = conducting && conduct(model, st, ev, h, t_report)?;
            if heated {
                model.pressures(&st.internal_energy, t_report, ev)?;
            }
            let q_in_records = q_in_records && !heated;
            if inside {
                tangential(
                    model,
                    st,
                    ev,
                    (h, t_report),
                    q_in_records,
                    &mut self.friction,
                )?;
            } else {
                model.forces_after_isentrope(&st.position, &st.momentum, q_in_records, ev);
            }
        } else {
            model.isentrope_forces(
                &st.position,
                &st.momentum,
                &self.v_old,
                &mut self.cold,
                &mut st.internal_energy,
                t_report,
                ev,
            )?;
        }
        if moving {
            let power1 = model.wall_power(&st.position, ev, false) + spring_power(model, st);
            st.wall_work += (power0 + power1) * half;
        }
        if model.has_pistons() {
            self.piston_kick(model, st, t_from + h, half, piston_work);
        }
        model.kick(&mut st.momentum, &ev.force, half);
        if let Some(r) = st.rotation.as_deref_mut().filter(|_| inside) {
            r.kick(half);
        }
        Ok(())
    }

    /// The tangential flow T(h) of Yoshida4's splitting T(h/2) ∘ Y(h) ∘ T(h/2)
    /// (`docs/MODEL.md` §Friction, "Steppers"): with the positions held, a kick–drift–kick
    /// of the tangential subsystem alone. When the positions `moved` since the springs'
    /// forces were found, the springs are first turned into the current tangent planes and
    /// held to the current Coulomb limits (a pass of step 0, whose heat is the spring energy
    /// the cap takes), so that every kick's forces and torques belong to the positions it
    /// acts at. Then p and ω are kicked by h/2 with the springs' forces and torques, the
    /// orientations turn through ω h, the springs move by h v_t (v_t at the held positions)
    /// and are held to the Coulomb limit, whose heat goes into U, and p and ω are kicked by
    /// h/2 with the new springs' forces. Heat refreshes the pressures and normal forces. The
    /// slider's dissipation so runs forwards in time only; within Y the springs stand
    /// still. A moving wall's work through its springs is the trapezoid of their power at
    /// both ends.
    fn tangential_flow(
        &mut self,
        model: &mut Model,
        st: &mut State,
        ev: &mut Eval,
        (t, h): (f64, f64),
        moved: bool,
    ) -> Result<()> {
        let Some(rot) = st.rotation.as_deref_mut() else {
            return Ok(());
        };
        let half = 0.5 * h;
        let Some(friction) = model.friction() else {
            // Spin without friction: no torque can arise.
            rot.rotate(h);
            return Ok(());
        };
        let kick = |p: &mut [nalgebra::Vector3<f64>], rot: &mut crate::rotation::Rotation| {
            for (p, f) in p.iter_mut().zip(&rot.force) {
                *p += f * half;
            }
            rot.kick(half);
        };
        let mut heat = if moved {
            held_pass(model, friction, st, ev, 0.0, &mut self.friction)
        } else {
            0.0
        };
        let rot = st.rotation.as_deref_mut().expect("a rotating state");
        kick(&mut st.momentum, rot);
        rot.rotate(h);
        let moving = model.has_moving_walls();
        let power = |rot: &crate::rotation::Rotation| {
            wall_tangential_power(friction, &rot.springs, model.walls(), &model.props)
        };
        let power0 = if moving { power(rot) } else { 0.0 };
        heat += held_pass(model, friction, st, ev, h, &mut self.friction);
        let rot = st.rotation.as_deref_mut().expect("a rotating state");
        if moving {
            st.wall_work += (power0 + power(rot)) * half;
        }
        kick(&mut st.momentum, rot);
        if heat > 0.0 {
            model.pressures(&st.internal_energy, t, ev)?;
            model.forces(&st.position, &st.momentum, false, ev);
        }
        Ok(())
    }
}

/// The tangential pass of [`Kdk::tangential_flow`] at the held positions, advancing the
/// springs by `h`: the rotation's forces, torques, stored energy and heat are updated, the
/// heat is added to U. Returns the heat [J].
fn held_pass(
    model: &Model,
    friction: &crate::friction::Friction,
    st: &mut State,
    ev: &Eval,
    h: f64,
    work: &mut crate::friction::Work,
) -> f64 {
    spring_pass(model, friction, st, ev, (h, false), work)
}

/// One tangential pass over the contacts at the current positions, advancing the springs by
/// `h` (`mid_drift`: the positions have just drifted, the sub-step's case, rather than being
/// held): the rotation's forces, torques, stored energy and heat are updated and the heat is
/// added to U. Returns the heat [J].
fn spring_pass(
    model: &Model,
    friction: &crate::friction::Friction,
    st: &mut State,
    ev: &Eval,
    (h, mid_drift): (f64, bool),
    work: &mut crate::friction::Work,
) -> f64 {
    let rot = st.rotation.as_deref_mut().expect("a rotating state");
    let input = PassInput {
        position: &st.position,
        momentum: &st.momentum,
        angular_velocity: &rot.angular_velocity,
        pressure: &ev.pressure,
        viscous: &ev.viscous,
        lists: model.search().lists(),
        builds: model.search().builds(),
        walls: model.walls(),
        props: &model.props,
        geom: model.pair_geometry(&st.position),
        pool: model.pool(),
        periodic: model.periodic(),
        mid_drift,
    };
    let out = PassOutput {
        force: &mut rot.force,
        torque: &mut rot.torque,
        work,
    };
    let e = tangential_pass(
        friction,
        &mut rot.springs,
        &input,
        Some(h),
        &mut st.internal_energy,
        out,
    );
    rot.stored = e.stored;
    rot.heat += e.heat;
    e.heat
}

// Pistons: each piston is one more body of the Hamiltonian, kicked and drifted
// with the particles (`docs/MODEL.md` §Pistons).
impl Kdk {
    /// The piston half of the opening kick and the drift over [t, t + h], with the reactions
    /// of the [`Model::wall_power`] just taken at the sub-step's start; the pistons are placed
    /// at the drift's end. Returns the work of the external forces in the drift, ∫(F + M g)
    /// dt · u (exactly F·Δx for a constant force), less the pistons' kinetic energy now.
    fn piston_kick_drift(&mut self, model: &mut Model, st: &mut State, (t, h): (f64, f64)) -> f64 {
        let mut f = std::mem::take(&mut self.piston_buf);
        model.piston_forces(t, &mut f);
        let mut work = 0.0;
        for ((s, f), m) in st.pistons.iter_mut().zip(&f).zip(model.piston_masses()) {
            work += 0.5 * m * s.velocity.norm_squared();
            s.velocity += f * (0.5 * h / m);
        }
        model.piston_impulses(t, t + h, &mut f);
        for (s, j) in st.pistons.iter_mut().zip(&f) {
            s.displacement += s.velocity * h;
            work += j.dot(&s.velocity);
        }
        model.place_pistons(&st.pistons);
        self.piston_buf = f;
        work
    }

    /// The piston half of the closing kick at time `t`, with the reactions of the
    /// [`Model::wall_power`] just taken at the drift's end; adds the work the pistons did on
    /// the particles in the sub-step to `st.wall_work`: the external forces' work less the
    /// pistons' gain in kinetic energy (`work` from [`Kdk::piston_kick_drift`]).
    fn piston_kick(&mut self, model: &mut Model, st: &mut State, t: f64, half: f64, work: f64) {
        let mut f = std::mem::take(&mut self.piston_buf);
        model.piston_forces(t, &mut f);
        let mut kinetic = 0.0;
        for ((s, f), m) in st.pistons.iter_mut().zip(&f).zip(model.piston_masses()) {
            s.velocity += f * (half / m);
            kinetic += 0.5 * m * s.velocity.norm_squared();
        }
        st.wall_work += work - kinetic;
        model.place_pistons(&st.pistons);
        self.piston_buf = f;
    }
}

/// The frictional part of a sub-step, after the drift and the isentrope step's pressures at
/// the new positions (`docs/MODEL.md` §Friction): the orientations turn by ω h, the springs
/// move by the contact points' relative tangential displacement h v_t and are held to the
/// Coulomb limit, whose heat goes into U (then the pressures are refreshed for the new U);
/// then the normal forces (`q_in_records` from [`Model::isentrope_pressures`]), to which the
/// tangential forces are added for the closing kick.
fn tangential(
    model: &mut Model,
    st: &mut State,
    ev: &mut Eval,
    (h, t): (f64, f64),
    q_in_records: bool,
    work: &mut crate::friction::Work,
) -> Result<()> {
    let Some(rot) = st.rotation.as_deref_mut() else {
        return Ok(());
    };
    rot.rotate(h);
    let heat = match model.friction() {
        Some(friction) => spring_pass(model, friction, st, ev, (h, true), work),
        None => 0.0,
    };
    let heated = heat > 0.0;
    if heated {
        model.pressures(&st.internal_energy, t, ev)?;
    }
    model.forces_after_isentrope(&st.position, &st.momentum, q_in_records && !heated, ev);
    add_tangential(st, ev);
    Ok(())
}

/// The heat exchange over `h` at the current positions ([`Model::conduct`]); whether any heat
/// moved (the pressures in `ev` are then stale). Nothing without conduction.
fn conduct(model: &mut Model, st: &mut State, ev: &mut Eval, h: f64, t: f64) -> Result<bool> {
    let State {
        position,
        internal_energy,
        wall_heat,
        wall_work,
        ..
    } = st;
    model.conduct(position, internal_energy, (wall_heat, wall_work), h, t, ev)
}

/// The power of the wall springs' tangential forces at moving walls
/// ([`wall_tangential_power`]); 0 without friction.
pub(super) fn wall_spring_power(model: &Model, st: &State) -> f64 {
    match (model.friction(), &st.rotation) {
        (Some(f), Some(rot)) => wall_tangential_power(f, &rot.springs, model.walls(), &model.props),
        _ => 0.0,
    }
}

/// Adds the tangential forces of the current state to the normal ones in `ev`.
fn add_tangential(st: &State, ev: &mut Eval) {
    if let Some(r) = &st.rotation {
        for (f, t) in ev.force.iter_mut().zip(&r.force) {
            *f += t;
        }
    }
}

/// Velocity Verlet (Störmer–Verlet, kick–drift–kick): 2nd order, one evaluation per step.
pub struct Verlet {
    kdk: Kdk,
}

impl Stepper for Verlet {
    const KIND: StepperKind = StepperKind::Verlet;
    fn new(model: &Model) -> Self {
        Verlet {
            kdk: Kdk::new(model, true),
        }
    }
    fn needs_volume_rate() -> bool {
        false
    }
    const RELABELS: bool = true;
    fn relabel(&mut self, order: &[u32]) {
        self.kdk.relabel(order);
    }
    fn step(
        &mut self,
        model: &mut Model,
        st: &mut State,
        ev: &mut Eval,
        t: f64,
        dt: f64,
    ) -> Result<()> {
        self.kdk.dissipate(model, st, ev, t, 0.5 * dt)?;
        self.kdk.substep(model, st, ev, (t, t + dt), dt)?;
        self.kdk.dissipate(model, st, ev, t + dt, 0.5 * dt)
    }
}

/// Yoshida's 4th-order triple jump: Verlet sub-steps of w1 h, w0 h, w1 h with
/// w1 = 1/(2 - 2^(1/3)), w0 = 1 - 2 w1. Three evaluations per step.
pub struct Yoshida4 {
    kdk: Kdk,
}

/// Triple-jump weights (w1, w0, w1).
pub fn yoshida4_weights() -> [f64; 3] {
    let w1 = 1.0 / (2.0 - 2f64.cbrt());
    [w1, 1.0 - 2.0 * w1, w1]
}

impl Stepper for Yoshida4 {
    const KIND: StepperKind = StepperKind::Yoshida4;
    fn new(model: &Model) -> Self {
        let mut kdk = Kdk::new(model, false);
        kdk.tangential_outside = true;
        Yoshida4 { kdk }
    }
    fn needs_volume_rate() -> bool {
        false
    }
    const RELABELS: bool = true;
    fn relabel(&mut self, order: &[u32]) {
        self.kdk.relabel(order);
    }
    fn step(
        &mut self,
        model: &mut Model,
        st: &mut State,
        ev: &mut Eval,
        t: f64,
        dt: f64,
    ) -> Result<()> {
        // Dissipation and the tangential law (whose slider dissipates) outside the
        // composition, so that no dissipative sub-flow runs backwards in time.
        self.kdk.dissipate(model, st, ev, t, 0.5 * dt)?;
        self.kdk
            .tangential_flow(model, st, ev, (t, 0.5 * dt), false)?;
        // A failing sub-step reports the step's end time: the middle one runs backwards, so
        // its own end lies before t (negative times in error messages at t = 0).
        let mut t_from = t;
        for w in yoshida4_weights() {
            self.kdk.substep(model, st, ev, (t_from, t + dt), w * dt)?;
            t_from += w * dt;
        }
        self.kdk
            .tangential_flow(model, st, ev, (t + dt, 0.5 * dt), true)?;
        self.kdk.dissipate(model, st, ev, t + dt, 0.5 * dt)
    }
}
