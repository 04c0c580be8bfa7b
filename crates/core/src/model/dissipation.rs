//! The optional bulk viscosity (`docs/MODEL.md` §Dissipation): its pressures, the forces
//! with it, and the symplectic steppers' dissipative sub-flow.

use super::{Eval, Model};
use crate::material::Dissipation;
use crate::state::Properties;
use nalgebra::Vector3;

impl Model {
    /// Whether any material has a bulk viscosity.
    pub fn dissipative(&self) -> bool {
        self.dissipation.iter().any(|d| d.is_some())
    }

    /// The bulk viscosity of particle `i`'s material.
    #[inline]
    pub fn dissipation_of(&self, i: usize) -> Option<&Dissipation> {
        self.dissipation[self.props.material[i] as usize].as_ref()
    }

    /// Pass 3 with the optional dissipation (paper eq. 5's non-conservative f(t)): forces from
    /// P + q, where q is the bulk-viscous pressure of each particle in compression
    /// (`docs/MODEL.md` §Dissipation). Conservative scenes go straight to [`Model::forces`];
    /// dissipative ones need the volume rates first, so they run the force pass twice.
    pub fn dynamics(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &[Vector3<f64>],
        with_rate: bool,
        ev: &mut Eval,
    ) {
        if !self.dissipative() {
            self.forces(pos, mom, with_rate, ev);
            return;
        }
        self.forces(pos, mom, true, ev);
        self.viscous_pressures(ev);
        self.total_pressure.clear();
        self.total_pressure
            .extend(ev.pressure.iter().zip(&ev.viscous).map(|(p, q)| p + q));
        std::mem::swap(&mut ev.pressure, &mut self.total_pressure);
        self.forces(pos, mom, true, ev);
        std::mem::swap(&mut ev.pressure, &mut self.total_pressure);
    }

    /// The viscous pressures q of every particle from the volumes, contacts and volume rates
    /// in `ev`, written to `ev.viscous`.
    pub fn viscous_pressures(&self, ev: &mut Eval) {
        let p = &self.props;
        for i in 0..p.len() {
            ev.viscous[i] = match self.dissipation_of(i) {
                Some(d) if ev.contacts[i] > 0 => {
                    let v = ev.volume[i];
                    // Cold-curve sound speed at the current compression.
                    let c = self.eos_of(i).sound_speed(p.rest_volume[i] / v - 1.0, 0.0);
                    d.pressure(p.mass[i] / v, p.radius[i], c, ev.volume_rate[i] / v)
                }
                _ => 0.0,
            };
        }
    }

    /// The dissipative sub-flow D(h) of the symplectic steppers' splitting
    /// D(h/2) ∘ Φ_h ∘ D(h/2) (`docs/MODEL.md` §Dissipation): p ← p + h F_q with F_q the
    /// force of the viscous pressures alone, and the kinetic energy this removes handed to the
    /// particles as heat in proportion to their dissipation rates -q V'. Kinetic plus internal
    /// energy is conserved to round-off by construction. `ev` must hold volumes, pressures and
    /// contacts at `pos`; `scratch` is a work buffer. Returns whether anything dissipated, and
    /// the pistons' change of kinetic energy (each piston is kicked by the viscous reaction).
    #[allow(clippy::too_many_arguments)]
    pub fn dissipate(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &mut [Vector3<f64>],
        u: &mut [f64],
        h: f64,
        ev: &mut Eval,
        scratch: &mut Eval,
        pistons: &mut [crate::scene::PistonState],
    ) -> (bool, f64) {
        if !self.dissipative() || ev.particles_in_contact == 0 {
            ev.viscous.fill(0.0);
            return (false, 0.0);
        }
        scratch.volume.clone_from(&ev.volume);
        scratch.pressure.clone_from(&ev.pressure);
        scratch.contacts.clone_from(&ev.contacts);
        scratch.particles_in_contact = ev.particles_in_contact;
        self.forces(pos, mom, true, scratch);
        self.viscous_pressures(scratch);
        ev.viscous.clone_from(&scratch.viscous);
        let rates = std::mem::take(&mut scratch.volume_rate);
        scratch.pressure.clone_from(&scratch.viscous);
        self.forces(pos, mom, false, scratch);
        // Pistons: the viscous reaction kicks each piston too, and its change of
        // kinetic energy is part of the heat, so that K + U + Σ ½ M u² is conserved.
        let mut piston_dke = 0.0;
        let mut kicked = Vec::new();
        if !pistons.is_empty() {
            let mut r = Vec::new();
            self.piston_viscous(pos, &ev.viscous, &mut r);
            for ((s, r), m) in pistons.iter().zip(&r).zip(self.piston_masses()) {
                let u = s.velocity + r * (h / m);
                piston_dke += 0.5 * m * (u.norm_squared() - s.velocity.norm_squared());
                kicked.push(u);
            }
        }
        let done = apply_dissipation_with(
            &self.props,
            mom,
            u,
            h,
            (&scratch.force, &ev.viscous, &rates),
            piston_dke,
        );
        scratch.volume_rate = rates;
        if done && !pistons.is_empty() {
            for (s, u) in pistons.iter_mut().zip(kicked) {
                s.velocity = u;
            }
            return (true, piston_dke);
        }
        (done, 0.0)
    }
}

/// The energy-conserving update of a dissipative sub-step: p ← p + h F_q, and the change of
/// kinetic energy returned as heat, shared in proportion to each particle's dissipation rate
/// w_i = max(-q_i V'_i, 0). Returns false when nothing dissipates.
pub(crate) fn apply_dissipation(
    props: &Properties,
    mom: &mut [Vector3<f64>],
    u: &mut [f64],
    h: f64,
    f_q: &[Vector3<f64>],
    q: &[f64],
    rate: &[f64],
) -> bool {
    apply_dissipation_with(props, mom, u, h, (f_q, q, rate), 0.0)
}

/// [`apply_dissipation`] with `extra_dke`, a change of kinetic energy outside the particles
/// (the pistons') that the heat pays for as well.
fn apply_dissipation_with(
    props: &Properties,
    mom: &mut [Vector3<f64>],
    u: &mut [f64],
    h: f64,
    (f_q, q, rate): (&[Vector3<f64>], &[f64], &[f64]),
    extra_dke: f64,
) -> bool {
    let w_sum: f64 = q.iter().zip(rate).map(|(q, r)| (-q * r).max(0.0)).sum();
    if w_sum <= 0.0 {
        return false;
    }
    let mut dke = extra_dke;
    for i in 0..mom.len() {
        if f_q[i] != Vector3::zeros() {
            let p_new = mom[i] + f_q[i] * h;
            dke += 0.5 * (p_new.norm_squared() - mom[i].norm_squared()) * props.inv_mass[i];
            mom[i] = p_new;
        }
    }
    for i in 0..u.len() {
        let w = (-q[i] * rate[i]).max(0.0);
        if w > 0.0 {
            u[i] -= dke * w / w_sum;
        }
    }
    true
}
