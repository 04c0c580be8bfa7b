//! Classical RK4 on the full state (c, p, U): the paper's integrator.

use super::{Stepper, StepperKind};
use crate::error::Result;
use crate::model::{Eval, Model};
use crate::state::State;
use nalgebra::Vector3;

/// Classical 4th-order Runge–Kutta. Four evaluations per step; a step that starts and ends
/// without any contact is taken as one exact ballistic drift instead.
pub struct Rk4 {
    stage: State,
    stage_b: State,
    ev_stage: Eval,
    acc_x: Vec<Vector3<f64>>,
    acc_p: Vec<Vector3<f64>>,
    acc_u: Vec<f64>,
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
            let dp = ev.force[i];
            let du = -(ev.pressure[i] + ev.viscous[i]) * ev.volume_rate[i];
            out.position[i] = base.position[i] + dx * h;
            out.momentum[i] = base.momentum[i] + dp * h;
            out.internal_energy[i] = base.internal_energy[i] + du * h;
            acc_x[i] += dx * w;
            acc_p[i] += dp * w;
            acc_u[i] += du * w;
        }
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
        let n = st.len();
        let inv_m = &model.props.inv_mass;
        // Skip what the scene doesn't need: contact-free at both ends means a straight drift.
        if ev.particles_in_contact == 0 {
            for i in 0..n {
                self.stage.position[i] = st.position[i] + st.momentum[i] * (inv_m[i] * dt);
            }
            model.volumes(&self.stage.position, t + dt, &mut self.ev_stage)?;
            if self.ev_stage.particles_in_contact == 0 {
                std::mem::swap(&mut st.position, &mut self.stage.position);
                model.pressures(&st.internal_energy, t + dt, &mut self.ev_stage)?;
                model.dynamics(&st.position, &st.momentum, true, &mut self.ev_stage);
                std::mem::swap(ev, &mut self.ev_stage);
                return Ok(());
            }
        }
        let Rk4 {
            stage: a,
            stage_b: b,
            ev_stage,
            acc_x,
            acc_p,
            acc_u,
        } = self;
        acc_x.fill(Vector3::zeros());
        acc_p.fill(Vector3::zeros());
        acc_u.fill(0.0);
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
        Self::stage_from(model, st, b, ev_stage, dt, 2.0, a, acc_x, acc_p, acc_u);
        model.evaluate(
            &a.position,
            &a.momentum,
            &a.internal_energy,
            t + dt,
            true,
            ev_stage,
        )?;
        let inv_m = &model.props.inv_mass;
        for i in 0..n {
            acc_x[i] += a.momentum[i] * inv_m[i];
            acc_p[i] += ev_stage.force[i];
            acc_u[i] += -(ev_stage.pressure[i] + ev_stage.viscous[i]) * ev_stage.volume_rate[i];
        }
        let h = dt / 6.0;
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
