//! RK4 with friction and spin: the classical tableau on (c, p, U, ω, ξ), the tangential law in
//! its rate form ([`crate::friction::rate`]): p' = F_n + F_t + m g, ω' = τ/I,
//! U' = −(P + q) V' + heat rate, ξ' = the spring rate of each touching contact. The springs
//! are part of the stage state. At the step's end each spring is turned into its tangent plane
//! and held to the Coulomb limit ([`crate::friction::rate::project`]; the spring energy that
//! loses is heat, so the budget stays exact), and the orientations turn through the step's
//! mean spin, the tableau's weights applied to the stages' ω.

use super::Rk4;
use crate::error::Result;
use crate::friction::rate::{project, rate_pass, KeyedSprings, Rates};
use crate::friction::{Friction, PassInput};
use crate::model::{Eval, Model};
use crate::rotation::Rotation;
use crate::state::State;
use nalgebra::{UnitQuaternion, Vector3};

/// The buffers of the frictional step.
#[derive(Default)]
pub(super) struct Spin {
    /// The tangential law (a copy of the model's, taken at the first step).
    friction: Option<Friction>,
    base: KeyedSprings,
    stage: KeyedSprings,
    acc: KeyedSprings,
    rates: Rates,
    /// ω of the current stage.
    w_stage: Vec<Vector3<f64>>,
    /// Σ weight · dω/dt over the stages.
    acc_dw: Vec<Vector3<f64>>,
    /// Σ weight · ω over the stages (the orientation's drift).
    acc_w: Vec<Vector3<f64>>,
}

/// The pass input at a state.
fn input<'a>(
    model: &'a Model,
    x: &'a [Vector3<f64>],
    p: &'a [Vector3<f64>],
    w: &'a [Vector3<f64>],
    ev: &'a Eval,
) -> PassInput<'a> {
    PassInput {
        position: x,
        momentum: p,
        angular_velocity: w,
        pressure: &ev.pressure,
        viscous: &ev.viscous,
        lists: model.search().lists(),
        builds: model.search().builds(),
        walls: model.walls(),
        props: &model.props,
        // The rate form visits every list entry itself; it needs no contact geometry.
        geom: &[],
        pool: model.pool(),
        periodic: model.periodic(),
        mid_drift: true,
    }
}

impl Rk4 {
    /// One step of a scene with rotation (`st.rotation` is set).
    pub(super) fn step_spin(
        &mut self,
        model: &mut Model,
        st: &mut State,
        ev: &mut Eval,
        t: f64,
        dt: f64,
    ) -> Result<()> {
        let spin = self.spin.get_or_insert_with(Box::default);
        if spin.friction.is_none() {
            spin.friction = model.friction().cloned();
        }
        let Some(friction) = spin.friction.clone() else {
            // Spin without friction: no torque can arise, ω is constant.
            let mut rot = st.rotation.take();
            let out = <Self as crate::stepper::Stepper>::step(self, model, st, ev, t, dt);
            if let Some(r) = &mut rot {
                r.rotate(dt);
            }
            st.rotation = rot;
            return out;
        };
        let mut rot = st.rotation.take().expect("a spinning state");
        let out = self.spin_stages(model, st, &mut rot, ev, &friction, t, dt);
        st.rotation = Some(rot);
        out
    }

    #[allow(clippy::too_many_arguments)]
    fn spin_stages(
        &mut self,
        model: &mut Model,
        st: &mut State,
        rot: &mut Rotation,
        ev: &mut Eval,
        friction: &Friction,
        t: f64,
        dt: f64,
    ) -> Result<()> {
        let n = st.len();
        let Rk4 {
            stage: a,
            ev_stage,
            acc_x,
            acc_p,
            acc_u,
            acc_wall,
            spin,
            ..
        } = self;
        let spin = spin.as_deref_mut().expect("set by step_spin");
        let Spin {
            base,
            stage,
            acc,
            rates,
            w_stage,
            acc_dw,
            acc_w,
            ..
        } = spin;
        rot.springs.keyed_pairs(&mut base.pairs);
        base.walls.clone_from(&rot.springs.walls);
        acc.clear();
        acc_x.fill(Vector3::zeros());
        acc_p.fill(Vector3::zeros());
        acc_u.fill(0.0);
        acc_dw.clear();
        acc_dw.resize(n, Vector3::zeros());
        acc_w.clear();
        acc_w.resize(n, Vector3::zeros());
        w_stage.clone_from(&rot.angular_velocity);
        let moving = model.has_moving_walls();
        let mut power = [0.0; 4];
        let mut heat = 0.0;
        // k1 at the step's start.
        rate_pass(
            friction,
            base,
            &input(model, &st.position, &st.momentum, w_stage, ev),
            rates,
        );
        if moving {
            power[0] = model.wall_power(&st.position, ev, true) + rates.wall_power;
        }
        let weights = [1.0, 2.0, 2.0, 1.0];
        let offsets = [0.5, 0.5, 1.0];
        for s in 0..4 {
            let w = weights[s];
            // The rates in `ev_stage`/`rates` were evaluated at stage s (at `st` for s = 0,
            // whose normal evaluation is `ev`); the state there is `a` (st for s = 0).
            let kev: &Eval = if s == 0 { &*ev } else { &*ev_stage };
            let h = offsets.get(s).map(|c| c * dt);
            for i in 0..n {
                let k_p = if s == 0 {
                    st.momentum[i]
                } else {
                    a.momentum[i]
                };
                let dx = k_p * model.props.inv_mass[i];
                let dp = model.props.with_gravity(i, kev.force[i]) + rates.force[i];
                let du = -(kev.pressure[i] + kev.viscous[i]) * kev.volume_rate[i] + rates.heat[i];
                let du = super::with_heat(du, kev, i);
                let dw = rates.torque[i] * rot.inv_inertia[i];
                acc_x[i] += dx * w;
                acc_p[i] += dp * w;
                acc_u[i] += du * w;
                acc_dw[i] += dw * w;
                acc_w[i] += w_stage[i] * w;
                // The next stage's state, in place: entry i of `a` is read above first.
                if let Some(h) = h {
                    a.position[i] = st.position[i] + dx * h;
                    a.momentum[i] = st.momentum[i] + dp * h;
                    a.internal_energy[i] = st.internal_energy[i] + du * h;
                    w_stage[i] = rot.angular_velocity[i] + dw * h;
                }
            }
            heat += rates.heat_rate * w;
            super::wall_heat_rates(acc_wall, kev, w, s == 0);
            acc.accumulate(&rates.springs, w);
            let Some(h) = h else { break };
            stage.set_stage(base, &rates.springs, h);
            let t_stage = t + offsets[s] * dt;
            if moving {
                model.move_walls(t_stage);
            }
            model.evaluate(
                &a.position,
                &a.momentum,
                &a.internal_energy,
                t_stage,
                true,
                ev_stage,
            )?;
            rate_pass(
                friction,
                stage,
                &input(model, &a.position, &a.momentum, w_stage, ev_stage),
                rates,
            );
            if moving {
                power[s + 1] = model.wall_power(&a.position, ev_stage, true) + rates.wall_power;
            }
        }
        if moving {
            st.wall_work += (power[0] + 2.0 * (power[1] + power[2]) + power[3]) * (dt / 6.0);
        }
        let h = dt / 6.0;
        super::take_wall_heat(st, acc_wall, h);
        for i in 0..n {
            st.position[i] += acc_x[i] * h;
            st.momentum[i] += acc_p[i] * h;
            st.internal_energy[i] += acc_u[i] * h;
            rot.angular_velocity[i] += acc_dw[i] * h;
            let turn = acc_w[i] * h;
            if turn != Vector3::zeros() {
                rot.orientation[i] = UnitQuaternion::from_scaled_axis(turn) * rot.orientation[i];
            }
        }
        rot.heat += heat * h;
        stage.set_stage(base, acc, h);
        finish(model, st, rot, ev, friction, stage, rates, t + dt)
    }
}

/// The end of a frictional step, the new (c, p, U, ω) in `st` and `rot` and the new springs in
/// `stage`: the evaluation there, the springs turned into their tangent planes and held to
/// the Coulomb limit (the energy that loses is heat, then the evaluation is redone for the new
/// U), stored back in the state, and the tangential forces, torques and stored energy of the
/// new state.
#[allow(clippy::too_many_arguments)]
fn finish(
    model: &mut Model,
    st: &mut State,
    rot: &mut Rotation,
    ev: &mut Eval,
    friction: &Friction,
    stage: &mut KeyedSprings,
    rates: &mut Rates,
    t: f64,
) -> Result<()> {
    model.evaluate(&st.position, &st.momentum, &st.internal_energy, t, true, ev)?;
    let released = project(
        friction,
        stage,
        &input(model, &st.position, &st.momentum, &rot.angular_velocity, ev),
        &mut st.internal_energy,
    );
    if released > 0.0 {
        rot.heat += released;
        model.evaluate(&st.position, &st.momentum, &st.internal_energy, t, true, ev)?;
    }
    let (lists, builds) = (model.search().lists(), model.search().builds());
    rot.springs.set_keyed(
        &stage.pairs,
        &stage.walls,
        (builds, lists.list.len()),
        || crate::friction::spring_layout(lists, builds, model.periodic()),
    );
    // The tangential forces, torques and stored energy of the new state.
    rate_pass(
        friction,
        stage,
        &input(model, &st.position, &st.momentum, &rot.angular_velocity, ev),
        rates,
    );
    rot.force.clone_from(&rates.force);
    rot.torque.clone_from(&rates.torque);
    rot.stored = rates.stored;
    Ok(())
}
