//! The buffers of one evaluation of the right-hand side ([`Eval`]) and the symplectic
//! steppers' cold-curve cache ([`IsentropeCache`]).

use crate::simd::isentrope::CachedCold;
use crate::state::{permuted, Properties};
use nalgebra::Vector3;

/// Results of one evaluation of the right-hand side, reused across steps (no allocation;
/// `clone_from` copies into the existing buffers).
#[derive(Debug, Default)]
pub struct Eval {
    /// Current (contact) volume V [m³].
    pub volume: Vec<f64>,
    /// EOS pressure P [Pa].
    pub pressure: Vec<f64>,
    /// Force p' [N].
    pub force: Vec<Vector3<f64>>,
    /// Volume rate V' [m³/s], from the last force pass that computed rates (`Model::forces`
    /// with `with_rate`: RK4, the event stepper); a pass without rates leaves it as it was,
    /// so in a symplectic run, whose passes have none, it stays at its initial zeros.
    pub volume_rate: Vec<f64>,
    /// Number of contacts (particles and walls) of each particle.
    pub contacts: Vec<u32>,
    /// Number of particles with at least one contact.
    pub particles_in_contact: usize,
    /// Viscous pressure q [Pa] of the optional dissipation (zero when off or in expansion).
    pub viscous: Vec<f64>,
    /// Heat conduction: the heat rate into each particle [W] of the last evaluation with rates
    /// (RK4's right-hand side); empty without conduction or in a symplectic run.
    pub heat: Vec<f64>,
    /// The heat rate into each wall [W] beside `heat` (empty likewise).
    pub wall_heat: Vec<f64>,
}

impl Clone for Eval {
    fn clone(&self) -> Self {
        let mut copy = Eval::default();
        copy.clone_from(self);
        copy
    }

    /// Field by field, so that a copy into buffers of the right size allocates nothing (the
    /// derived `clone_from` allocates every buffer anew: the event-driven symplectic step
    /// copies its start state once per step).
    fn clone_from(&mut self, src: &Self) {
        self.volume.clone_from(&src.volume);
        self.pressure.clone_from(&src.pressure);
        self.force.clone_from(&src.force);
        self.volume_rate.clone_from(&src.volume_rate);
        self.contacts.clone_from(&src.contacts);
        self.particles_in_contact = src.particles_in_contact;
        self.viscous.clone_from(&src.viscous);
        self.heat.clone_from(&src.heat);
        self.wall_heat.clone_from(&src.wall_heat);
    }
}

impl Eval {
    /// Buffers for `n` particles, in the contact-free reference state.
    pub fn new(props: &Properties) -> Eval {
        let n = props.len();
        Eval {
            volume: props.rest_volume.clone(),
            pressure: vec![0.0; n],
            force: vec![Vector3::zeros(); n],
            volume_rate: vec![0.0; n],
            contacts: vec![0; n],
            particles_in_contact: 0,
            viscous: vec![0.0; n],
            heat: Vec::new(),
            wall_heat: Vec::new(),
        }
    }

    /// Renumbers the particles: new particle k is old particle `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        self.volume = permuted(&self.volume, order);
        self.pressure = permuted(&self.pressure, order);
        self.force = permuted(&self.force, order);
        self.volume_rate = permuted(&self.volume_rate, order);
        self.contacts = permuted(&self.contacts, order);
        self.viscous = permuted(&self.viscous, order);
        if !self.heat.is_empty() {
            self.heat = permuted(&self.heat, order);
        }
    }

    /// Heap memory held by the buffers [bytes].
    pub fn heap_bytes(&self) -> usize {
        8 * (self.volume.capacity()
            + self.pressure.capacity()
            + self.volume_rate.capacity()
            + self.viscous.capacity()
            + self.heat.capacity()
            + self.wall_heat.capacity())
            + 24 * self.force.capacity()
            + 4 * self.contacts.capacity()
    }
}

/// Per particle, for [`Model::advance_isentropic_pressures`]: the volume of the last
/// cold-curve evaluation and its result (the next step's start) as [V, mu, P_c, dP_c/dmu],
/// and 1/V0. 40 B per particle, owned by the symplectic steppers.
#[derive(Debug, Clone, Default)]
pub struct IsentropeCache {
    pub(super) cold: Vec<CachedCold>,
    pub(super) inv_v0: Vec<f64>,
}

impl IsentropeCache {
    /// Renumbers the particles: new particle k is old particle `order[k]`.
    pub(crate) fn permute(&mut self, order: &[u32]) {
        if self.cold.len() == order.len() {
            self.cold = permuted(&self.cold, order);
            self.inv_v0 = permuted(&self.inv_v0, order);
        }
    }

    /// Heap memory [bytes].
    pub fn heap_bytes(&self) -> usize {
        32 * self.cold.capacity() + 8 * self.inv_v0.capacity()
    }
}
