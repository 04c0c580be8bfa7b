//! Particle state (what the steppers advance) and constant per-particle properties, as
//! structure-of-arrays so that every pass streams through contiguous memory.

use crate::eos::MieGruneisen;
use crate::rotation::Rotation;
use crate::scene::{rest_volume, Scene};
use nalgebra::Vector3;

/// The canonical state: positions c, momenta p and internal energies U.
#[derive(Debug, PartialEq)]
pub struct State {
    /// Centre positions c [m].
    pub position: Vec<Vector3<f64>>,
    /// Linear momenta p [kg m/s].
    pub momentum: Vec<Vector3<f64>>,
    /// Internal energies U [J], zero in the reference state.
    pub internal_energy: Vec<f64>,
    /// Spins, orientations and tangential springs: `None` in a scene without friction or
    /// spin, which then carries and costs nothing of them.
    pub rotation: Option<Box<Rotation>>,
    // Moving walls.
    /// Work done on the particles by the moving walls since t = 0 [J] (0 with fixed walls):
    /// the energy budget is E − W_wall = E0.
    pub wall_work: f64,
    /// Each piston's displacement and velocity, in wall order (empty without pistons).
    pub pistons: Vec<crate::scene::PistonState>,
    /// Heat conduction: the heat each wall has taken from the particles since t = 0 [J], in
    /// wall order (empty without conduction). It is counted in `wall_work` too (with the
    /// opposite sign), so that E − W_wall = E0 stays the budget.
    pub wall_heat: Vec<f64>,
}

impl Clone for State {
    fn clone(&self) -> Self {
        State {
            position: self.position.clone(),
            momentum: self.momentum.clone(),
            internal_energy: self.internal_energy.clone(),
            rotation: self.rotation.clone(),
            wall_work: self.wall_work,
            pistons: self.pistons.clone(),
            wall_heat: self.wall_heat.clone(),
        }
    }

    /// Field by field, so that a copy into a state of the same size allocates nothing (the
    /// derived `clone_from` allocates every array anew).
    fn clone_from(&mut self, src: &Self) {
        self.position.clone_from(&src.position);
        self.momentum.clone_from(&src.momentum);
        self.internal_energy.clone_from(&src.internal_energy);
        self.rotation.clone_from(&src.rotation);
        self.wall_work = src.wall_work;
        self.pistons.clone_from(&src.pistons);
        self.wall_heat.clone_from(&src.wall_heat);
    }
}

/// Per-particle constants derived from the scene.
#[derive(Debug, Clone)]
pub struct Properties {
    /// Radius r [m].
    pub radius: Vec<f64>,
    /// Mass m = rho0 V0 [kg].
    pub mass: Vec<f64>,
    /// 1/m [1/kg].
    pub inv_mass: Vec<f64>,
    /// Rest volume V0 = 4/3 π r³ [m³].
    pub rest_volume: Vec<f64>,
    /// Index into the scene's materials.
    pub material: Vec<u32>,
    /// Reference temperature T0 [K].
    pub t0: Vec<f64>,
    /// Specific heat of each particle's material [J/(kg K)], copied for the temperature pass.
    pub specific_heat: Vec<f64>,
    /// EOS of each material (indexed by `material`), for derived outputs such as entropy.
    pub material_eos: Vec<MieGruneisen>,
    /// The scene's uniform gravity g [m/s²], `None` without: the kicks add m g,
    /// and the energy has the potential −Σ m g·c.
    pub gravity: Option<Vector3<f64>>,
    /// The pistons' masses M [kg] in wall order (empty without pistons).
    pub piston_mass: Vec<f64>,
}

impl Properties {
    /// Derives the constants of every particle in `scene`.
    pub fn from_scene(scene: &Scene) -> Properties {
        let n = scene.len();
        let mats = scene.materials();
        let rest: Vec<f64> = scene.radii().iter().map(|&r| rest_volume(r)).collect();
        let mass: Vec<f64> = (0..n)
            .map(|i| mats[scene.material_indices()[i] as usize].density * rest[i])
            .collect();
        Properties {
            radius: scene.radii().to_vec(),
            inv_mass: mass.iter().map(|m| 1.0 / m).collect(),
            mass,
            rest_volume: rest,
            material: scene.material_indices().to_vec(),
            t0: scene.temperatures().to_vec(),
            specific_heat: scene
                .material_indices()
                .iter()
                .map(|&m| mats[m as usize].specific_heat)
                .collect(),
            material_eos: mats.iter().map(|m| m.eos()).collect(),
            gravity: scene.gravity(),
            piston_mass: scene.pistons().iter().map(|(_, p)| p.mass).collect(),
        }
    }

    /// The force on particle `i` with contact force `f`: f + m g with gravity, else `f`
    /// itself (the same bits as without the field).
    #[inline(always)]
    pub fn with_gravity(&self, i: usize, f: Vector3<f64>) -> Vector3<f64> {
        match self.gravity {
            None => f,
            Some(g) => f + g * self.mass[i],
        }
    }

    /// Renumbers the particles: new particle k is old particle `order[k]`.
    pub(crate) fn permute(&mut self, order: &[u32]) {
        self.radius = permuted(&self.radius, order);
        self.mass = permuted(&self.mass, order);
        self.inv_mass = permuted(&self.inv_mass, order);
        self.rest_volume = permuted(&self.rest_volume, order);
        self.material = permuted(&self.material, order);
        self.t0 = permuted(&self.t0, order);
        self.specific_heat = permuted(&self.specific_heat, order);
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.radius.len()
    }
    /// True for an empty scene.
    pub fn is_empty(&self) -> bool {
        self.radius.is_empty()
    }
    /// Entropy of particle `i` relative to its reference state [J/K], at volume `v` and
    /// internal energy `u`: S = m c_p ln(1 + σ/(m c_p T0)), with σ the EOS's entropy
    /// coordinate (constant on isentropes, `MieGruneisen::entropy_coordinate`) and the
    /// constant heat capacity m c_p of the model's temperature law. Zero for every reversible
    /// history; it grows only through dissipation.
    pub fn entropy(&self, i: usize, v: f64, u: f64) -> f64 {
        let eos = &self.material_eos[self.material[i] as usize];
        let sigma = eos.entropy_coordinate(self.rest_volume[i], v, u);
        let c = self.mass[i] * self.specific_heat[i];
        c * (sigma / (c * self.t0[i])).ln_1p()
    }

    /// The internal energy [J] of particle `i` at volume `v` on the isentrope through its
    /// reference state, U_s0(V) (`MieGruneisen::reference_isentrope`): the energy that a
    /// reversible compression from (V0, U = 0) stores.
    pub fn isentrope_energy(&self, i: usize, v: f64) -> f64 {
        let eos = &self.material_eos[self.material[i] as usize];
        let v0 = self.rest_volume[i];
        eos.reference_isentrope(v0, v0 / v - 1.0)
    }

    /// The temperature [K] on the scale of the entropy [`Properties::entropy`] defines,
    /// T_s = θ(μ) (T0 + σ/(m c_p)) with dS = dQ/T_s: the EOS's own temperature, which grows
    /// as θ along an isentrope. A state with T_s ≤ 0 lies below absolute zero, where the
    /// entropy is undefined.
    pub fn entropy_temperature(&self, i: usize, v: f64, u: f64) -> f64 {
        let eos = &self.material_eos[self.material[i] as usize];
        let v0 = self.rest_volume[i];
        let mu = v0 / v - 1.0;
        let sigma = eos.entropy_coordinate(v0, v, u);
        eos.theta(mu) * (self.t0[i] + sigma / (self.mass[i] * self.specific_heat[i]))
    }

    /// Temperature T = T0 + U/(c_p m) (paper eq. 8).
    #[inline]
    pub fn temperature(&self, i: usize, u: f64) -> f64 {
        self.t0[i] + u / (self.specific_heat[i] * self.mass[i])
    }
}

impl State {
    /// The initial state of `scene`: U = 0 everywhere.
    pub fn from_scene(scene: &Scene, props: &Properties) -> State {
        State {
            position: scene.positions().to_vec(),
            momentum: scene
                .velocities()
                .iter()
                .zip(&props.mass)
                .map(|(v, m)| v * *m)
                .collect(),
            internal_energy: vec![0.0; scene.len()],
            rotation: None,
            wall_work: 0.0,
            pistons: vec![Default::default(); scene.pistons().len()],
            wall_heat: if scene.conduction() {
                vec![0.0; scene.walls().len()]
            } else {
                Vec::new()
            },
        }
    }

    /// A state of `n` particles at the origin, at rest, with U = 0 (a buffer).
    pub fn zeros(n: usize) -> State {
        State {
            position: vec![Vector3::zeros(); n],
            momentum: vec![Vector3::zeros(); n],
            internal_energy: vec![0.0; n],
            rotation: None,
            wall_work: 0.0,
            pistons: Vec::new(),
            wall_heat: Vec::new(),
        }
    }

    /// Renumbers the particles: new particle k is old particle `order[k]`
    /// ([`crate::model::Model::relabel`]).
    pub fn permute(&mut self, order: &[u32]) {
        self.position = permuted(&self.position, order);
        self.momentum = permuted(&self.momentum, order);
        self.internal_energy = permuted(&self.internal_energy, order);
        if let Some(r) = &mut self.rotation {
            r.permute(order);
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.position.len()
    }
    /// True for an empty state.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
}

/// `v` renumbered by `order`: entry k of the result is `v[order[k]]`.
pub(crate) fn permuted<T: Copy>(v: &[T], order: &[u32]) -> Vec<T> {
    debug_assert_eq!(v.len(), order.len());
    order.iter().map(|&i| v[i as usize]).collect()
}
