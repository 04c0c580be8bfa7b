//! The right-hand side over a fixed contact set: smooth inside a segment (the compression
//! branch wherever a contact is active), so every stepper keeps its order there.

use super::contacts::ContactSet;
use crate::contact::pair_volume_change;
use crate::error::Result;
use crate::model::{Eval, Fault, Model};
use crate::state::State;
use nalgebra::Vector3;

/// Time derivative of the state.
#[derive(Clone)]
pub(super) struct Deriv {
    pub(super) dx: Vec<Vector3<f64>>,
    pub(super) dp: Vec<Vector3<f64>>,
    pub(super) du: Vec<f64>,
}

impl Deriv {
    pub(super) fn zeros(n: usize) -> Self {
        Deriv {
            dx: vec![Vector3::zeros(); n],
            dp: vec![Vector3::zeros(); n],
            du: vec![0.0; n],
        }
    }
    pub(super) fn set_from(&mut self, model: &Model, st: &State, ev: &Eval) {
        for i in 0..st.len() {
            self.dx[i] = st.momentum[i] * model.props.inv_mass[i];
            self.dp[i] = ev.force[i];
            self.du[i] = -(ev.pressure[i] + ev.viscous[i]) * ev.volume_rate[i];
        }
    }
}

/// The evaluator over a fixed contact set.
pub(super) struct SetRhs<'m> {
    pub(super) model: &'m Model,
    /// Whether forces include the viscous pressure (Runge–Kutta) or leave it to a separate
    /// dissipative sub-flow (symplectic steppers).
    pub(super) viscous_force: bool,
}

impl SetRhs<'_> {
    /// Volumes, pressures (compression branch wherever a contact is active), forces and
    /// volume rates of `st` with the contacts in `set`.
    pub(super) fn eval(
        &self,
        set: &ContactSet,
        st: &State,
        time: f64,
        ev: &mut Eval,
    ) -> Result<()> {
        self.volumes(set, st, ev);
        self.finish(set, st, time, ev)
    }

    /// Volumes of `st` with the contacts in `set`.
    pub(super) fn volumes(&self, set: &ContactSet, st: &State, ev: &mut Eval) {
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
    pub(super) fn finish(
        &self,
        set: &ContactSet,
        st: &State,
        time: f64,
        ev: &mut Eval,
    ) -> Result<()> {
        let m = self.model;
        let p = &m.props;
        let n = st.len();
        ev.force.fill(Vector3::zeros());
        let mut in_contact = 0;
        // A fault stops the evaluation at its particle and is reported through the model's
        // one mapping from faults to errors, as the fixed-step passes report theirs.
        let fault = |i: usize, f: Fault, ev: &Eval| m.pressure_fault(Some((i, f)), time, ev);
        for i in 0..n {
            let e = st.internal_energy[i] / p.rest_volume[i];
            let eos = m.eos_of(i);
            ev.pressure[i] = if ev.contacts[i] == 0 {
                eos.gamma0 * e
            } else {
                in_contact += 1;
                let v = ev.volume[i];
                if !v.is_finite() {
                    return fault(i, Fault::NonFiniteVolume(v), ev);
                }
                if v <= 0.0 {
                    return fault(i, Fault::Collapse(v), ev);
                }
                let mu = p.rest_volume[i] / v - 1.0;
                if mu > m.mu_max_of(i) {
                    return fault(i, Fault::EosRange { mu }, ev);
                }
                eos.pressure_compression(mu, e)
            };
            if !ev.pressure[i].is_finite() {
                return fault(i, Fault::NonFinitePressure(ev.pressure[i]), ev);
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
    pub(super) fn pair_forces(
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
    pub(super) fn dissipate(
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
    pub(super) fn rates(&self, set: &ContactSet, st: &State, ev: &mut Eval) {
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
