//! Classical RK4 on the full state (c, p, U): the paper's integrator.

use super::{Stepper, StepperKind};
use crate::error::Result;
use crate::model::{Eval, Model};
use crate::state::State;
use nalgebra::Vector3;

// RK4 with friction and spin.
mod spin;

/// Classical 4th-order Runge–Kutta. Four evaluations per step; a step that starts and ends
/// without any contact is taken as one exact ballistic drift instead (a parabola under
/// gravity). Gravity enters the right-hand side as p' = F + m g.
pub struct Rk4 {
    stage: State,
    stage_b: State,
    ev_stage: Eval,
    acc_x: Vec<Vector3<f64>>,
    acc_p: Vec<Vector3<f64>>,
    acc_u: Vec<f64>,
    /// Heat conduction: the weighted sum of the stages' heat rates into each wall.
    acc_wall: Vec<f64>,
    /// The frictional step's buffers, made at its first step (RK4 with friction).
    spin: Option<Box<spin::Spin>>,
    /// Pistons: their state at the step's start, the stage's, the weighted sums
    /// of (u', x') and the stage's forces.
    pistons: PistonStages,
}

/// The RK4 stages of the pistons: each piston's (x, u) is two more components of
/// the state, x' = u and u' = (F(t) + M g + R)/M.
#[derive(Default)]
struct PistonStages {
    base: Vec<crate::scene::PistonState>,
    stage: Vec<crate::scene::PistonState>,
    acc: Vec<crate::scene::PistonState>,
    force: Vec<Vector3<f64>>,
}

impl PistonStages {
    /// Starts a step from `st`'s pistons.
    fn start(&mut self, pistons: &[crate::scene::PistonState]) {
        self.base.clear();
        self.base.extend_from_slice(pistons);
        self.stage.clear();
        self.acc.clear();
        self.acc.resize(pistons.len(), Default::default());
    }

    /// The stage's derivative from the forces of the last `Model::wall_power` at time `t` and
    /// the stage's velocities (the walls placed there), weighted by `w` into the sums; then
    /// the next stage, base + h k, placed. Returns the pistons' power into the particles.
    fn stage(&mut self, model: &mut Model, t: f64, (h, w): (f64, f64)) -> f64 {
        let power = model.piston_forces(t, &mut self.force);
        let pistons = &self.base;
        let current = if self.stage.is_empty() {
            pistons
        } else {
            &self.stage
        };
        let mut next = Vec::with_capacity(pistons.len());
        for (k, m) in model.piston_masses().enumerate() {
            let (du, dx) = (self.force[k] / m, current[k].velocity);
            self.acc[k].velocity += du * w;
            self.acc[k].displacement += dx * w;
            next.push(crate::scene::PistonState {
                displacement: pistons[k].displacement + dx * h,
                velocity: pistons[k].velocity + du * h,
            });
        }
        self.stage = next;
        model.place_pistons(&self.stage);
        power
    }

    /// The step's end: base + dt/6 Σ w k, into `out`, placed.
    fn finish(&mut self, model: &mut Model, dt: f64, out: &mut [crate::scene::PistonState]) {
        for ((o, b), a) in out.iter_mut().zip(&self.base).zip(&self.acc) {
            o.displacement = b.displacement + a.displacement * (dt / 6.0);
            o.velocity = b.velocity + a.velocity * (dt / 6.0);
        }
        self.stage.clear();
        model.place_pistons(out);
    }
}

impl Rk4 {
    /// stage = base + h * k(ev, stage_prev), and accumulate w * k into the sums.
    #[allow(clippy::too_many_arguments)]
    fn stage_from(
        model: &Model,
        base: &State,
        kstate: &State,
        ev: &Eval,
        h: f64,
        w: f64,
        out: &mut State,
        acc_x: &mut [Vector3<f64>],
        acc_p: &mut [Vector3<f64>],
        acc_u: &mut [f64],
    ) {
        let inv_m = &model.props.inv_mass;
        for i in 0..base.len() {
            let dx = kstate.momentum[i] * inv_m[i];
            let dp = model.props.with_gravity(i, ev.force[i]);
            let du = with_heat(-(ev.pressure[i] + ev.viscous[i]) * ev.volume_rate[i], ev, i);
            out.position[i] = base.position[i] + dx * h;
            out.momentum[i] = base.momentum[i] + dp * h;
            out.internal_energy[i] = base.internal_energy[i] + du * h;
            acc_x[i] += dx * w;
            acc_p[i] += dp * w;
            acc_u[i] += du * w;
        }
    }
}

impl Rk4 {
    /// The step from `st`, contact-free, as one exact drift when it ends contact-free too:
    /// returns whether it did (then `st` and `ev` hold the step's end).
    fn free_flight(
        &mut self,
        model: &mut Model,
        st: &mut State,
        ev: &mut Eval,
        t: f64,
        dt: f64,
    ) -> Result<bool> {
        let (n, inv_m) = (st.len(), &model.props.inv_mass);
        // Under gravity the flight is a parabola: c + v dt + g dt²/2, p + m g dt.
        let gravity = model.props.gravity;
        for i in 0..n {
            self.stage.position[i] = match gravity {
                None => st.position[i] + st.momentum[i] * (inv_m[i] * dt),
                Some(g) => st.position[i] + st.momentum[i] * (inv_m[i] * dt) + g * (0.5 * dt * dt),
            };
        }
        model.volumes(&self.stage.position, t + dt, &mut self.ev_stage)?;
        if self.ev_stage.particles_in_contact != 0 {
            return Ok(false);
        }
        std::mem::swap(&mut st.position, &mut self.stage.position);
        if let Some(g) = gravity {
            for (p, m) in st.momentum.iter_mut().zip(&model.props.mass) {
                *p += g * (m * dt);
            }
        }
        model.pressures(&st.internal_energy, t + dt, &mut self.ev_stage)?;
        model.dynamics(&st.position, &st.momentum, true, &mut self.ev_stage);
        // Out of contact nothing conducts.
        self.ev_stage.heat.fill(0.0);
        self.ev_stage.wall_heat.fill(0.0);
        std::mem::swap(ev, &mut self.ev_stage);
        Ok(true)
    }
}

impl Stepper for Rk4 {
    const KIND: StepperKind = StepperKind::Rk4;

    fn new(model: &Model) -> Self {
        let n = model.props.len();
        Rk4 {
            stage: State::zeros(n),
            stage_b: State::zeros(n),
            ev_stage: Eval::new(&model.props),
            acc_x: vec![Vector3::zeros(); n],
            acc_p: vec![Vector3::zeros(); n],
            acc_u: vec![0.0; n],
            acc_wall: Vec::new(),
            spin: None,
            pistons: PistonStages::default(),
        }
    }

    fn needs_volume_rate() -> bool {
        true
    }

    fn step(
        &mut self,
        model: &mut Model,
        st: &mut State,
        ev: &mut Eval,
        t: f64,
        dt: f64,
    ) -> Result<()> {
        if st.rotation.is_some() {
            return self.step_spin(model, st, ev, t, dt);
        }
        let n = st.len();
        // Moving walls: the walls are put where they are at each stage's time,
        // and their work W' = Σ F_w·v_w is integrated with the same weights.
        let moving = model.has_moving_walls();
        let pistons = model.has_pistons();
        let mut power = [0.0; 4];
        if moving {
            power[0] = model.wall_power(&st.position, ev, true);
            model.move_walls(t + dt);
        }
        if pistons {
            self.pistons.start(&st.pistons);
            power[0] += self.pistons.stage(model, t, (0.5 * dt, 1.0));
        }
        // Skip what the scene doesn't need: contact-free at both ends means a straight drift
        // (not with pistons, whose flight follows their force).
        if ev.particles_in_contact == 0 && !pistons && self.free_flight(model, st, ev, t, dt)? {
            return Ok(());
        }
        let Rk4 {
            stage: a,
            stage_b: b,
            ev_stage,
            acc_x,
            acc_p,
            acc_u,
            acc_wall,
            pistons: piston_stages,
            ..
        } = self;
        acc_x.fill(Vector3::zeros());
        acc_p.fill(Vector3::zeros());
        acc_u.fill(0.0);
        wall_heat_rates(acc_wall, ev, 1.0, true);
        if moving {
            model.move_walls(t + 0.5 * dt);
        }
        // k1 (ev, at st) -> stage a = st + dt/2 k1; k2 there -> stage b; k3 there -> a; k4.
        Self::stage_from(model, st, st, ev, 0.5 * dt, 1.0, a, acc_x, acc_p, acc_u);
        model.evaluate(
            &a.position,
            &a.momentum,
            &a.internal_energy,
            t + 0.5 * dt,
            true,
            ev_stage,
        )?;
        wall_heat_rates(acc_wall, ev_stage, 2.0, false);
        if moving {
            power[1] = model.wall_power(&a.position, ev_stage, true);
        }
        if pistons {
            power[1] += piston_stages.stage(model, t + 0.5 * dt, (0.5 * dt, 2.0));
        }
        Self::stage_from(
            model,
            st,
            a,
            ev_stage,
            0.5 * dt,
            2.0,
            b,
            acc_x,
            acc_p,
            acc_u,
        );
        model.evaluate(
            &b.position,
            &b.momentum,
            &b.internal_energy,
            t + 0.5 * dt,
            true,
            ev_stage,
        )?;
        wall_heat_rates(acc_wall, ev_stage, 2.0, false);
        if moving {
            power[2] = model.wall_power(&b.position, ev_stage, true);
            model.move_walls(t + dt);
        }
        if pistons {
            power[2] += piston_stages.stage(model, t + 0.5 * dt, (dt, 2.0));
        }
        Self::stage_from(model, st, b, ev_stage, dt, 2.0, a, acc_x, acc_p, acc_u);
        model.evaluate(
            &a.position,
            &a.momentum,
            &a.internal_energy,
            t + dt,
            true,
            ev_stage,
        )?;
        wall_heat_rates(acc_wall, ev_stage, 1.0, false);
        if moving {
            power[3] = model.wall_power(&a.position, ev_stage, true);
            if pistons {
                power[3] += piston_stages.stage(model, t + dt, (0.0, 1.0));
                piston_stages.finish(model, dt, &mut st.pistons);
            }
            st.wall_work += (power[0] + 2.0 * (power[1] + power[2]) + power[3]) * (dt / 6.0);
        }
        let inv_m = &model.props.inv_mass;
        for i in 0..n {
            acc_x[i] += a.momentum[i] * inv_m[i];
            acc_p[i] += model.props.with_gravity(i, ev_stage.force[i]);
            let du = -(ev_stage.pressure[i] + ev_stage.viscous[i]) * ev_stage.volume_rate[i];
            acc_u[i] += with_heat(du, ev_stage, i);
        }
        let h = dt / 6.0;
        take_wall_heat(st, acc_wall, h);
        for i in 0..n {
            st.position[i] += acc_x[i] * h;
            st.momentum[i] += acc_p[i] * h;
            st.internal_energy[i] += acc_u[i] * h;
        }
        model.evaluate(
            &st.position,
            &st.momentum,
            &st.internal_energy,
            t + dt,
            true,
            ev,
        )
    }
}

/// U' = −(P + q) V' plus the conducted heat rate in `ev` (none without conduction, whose
/// `heat` is empty: the same bits as without the term).
#[inline(always)]
pub(super) fn with_heat(du: f64, ev: &Eval, i: usize) -> f64 {
    if ev.heat.is_empty() {
        du
    } else {
        du + ev.heat[i]
    }
}

/// Adds the stage weight `w` times the walls' heat rates in `ev` to `acc` (emptied first at
/// the step's first stage, `first`); nothing without conduction.
pub(super) fn wall_heat_rates(acc: &mut Vec<f64>, ev: &Eval, w: f64, first: bool) {
    if first {
        acc.clear();
        acc.resize(ev.wall_heat.len(), 0.0);
    }
    for (a, r) in acc.iter_mut().zip(&ev.wall_heat) {
        *a += r * w;
    }
}

/// The step's heat into each wall, `h` = dt/6 times the weighted rates: added to the walls'
/// totals and taken off the walls' work on the particles.
pub(super) fn take_wall_heat(st: &mut State, acc: &[f64], h: f64) {
    for (q, a) in st.wall_heat.iter_mut().zip(acc) {
        *q += a * h;
        st.wall_work -= a * h;
    }
}
