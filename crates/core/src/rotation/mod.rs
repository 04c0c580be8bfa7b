//! The rotational part of the state: each sphere's angular velocity and orientation, and each
//! frictional contact's tangential spring (`docs/MODEL.md` §Friction). It exists only in runs
//! of scenes with friction or spin ([`State::rotation`](crate::state::State) is `None`
//! otherwise), so a frictionless scene carries none of it.

mod springs;

pub(crate) use springs::{key, pair_key, pair_of, Layout};
pub use springs::{Map as SpringMap, PairMap, Springs};

use crate::scene::Scene;
use nalgebra::{UnitQuaternion, Vector3};

/// `v` renumbered by `order`: entry k of the result is `v[order[k]]`.
fn permuted<T: Copy>(v: &[T], order: &[u32]) -> Vec<T> {
    order.iter().map(|&i| v[i as usize]).collect()
}

/// What a tangential pass reports for the energy budget.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TangentialEnergy {
    /// Σ ½ k_t |ξ|² over the contacts [J].
    pub stored: f64,
    /// Heat made by slip in the pass [J].
    pub heat: f64,
}

/// Rotation and tangential springs of every particle and contact.
#[derive(Debug, Clone, PartialEq)]
pub struct Rotation {
    /// Angular velocity ω [rad/s].
    pub angular_velocity: Vec<Vector3<f64>>,
    /// Orientation (body to world), a unit quaternion, the identity at t = 0.
    pub orientation: Vec<UnitQuaternion<f64>>,
    /// Moment of inertia I = 2/5 m r² of each (solid) sphere [kg m²].
    pub inertia: Vec<f64>,
    /// 1/I [1/(kg m²)].
    pub inv_inertia: Vec<f64>,
    /// Torque at the current state [N m] (the stepper's kick input).
    pub torque: Vec<Vector3<f64>>,
    /// Tangential force at the current state [N] (with the normal force of the stored
    /// spring energy): the part of the total force the frictionless passes do not compute.
    pub force: Vec<Vector3<f64>>,
    /// The contacts' springs.
    pub springs: Springs,
    /// Σ ½ k_t |ξ|² at the current state [J].
    pub stored: f64,
    /// Heat made by slip since t = 0 [J].
    pub heat: f64,
}

impl Rotation {
    /// The initial rotation of `scene`: its spins, identity orientations, no springs.
    pub fn from_scene(scene: &Scene) -> Rotation {
        let n = scene.len();
        let w = scene.angular_velocities();
        let inertia: Vec<f64> = (0..n)
            .map(|i| 0.4 * scene.mass(i) * scene.radii()[i] * scene.radii()[i])
            .collect();
        Rotation {
            angular_velocity: (0..n)
                .map(|i| w.get(i).copied().unwrap_or_else(Vector3::zeros))
                .collect(),
            orientation: vec![UnitQuaternion::identity(); n],
            inv_inertia: inertia.iter().map(|i| 1.0 / i).collect(),
            inertia,
            torque: vec![Vector3::zeros(); n],
            force: vec![Vector3::zeros(); n],
            springs: Springs::default(),
            stored: 0.0,
            heat: 0.0,
        }
    }

    /// Renumbers the particles: new particle k is old particle `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        self.angular_velocity = permuted(&self.angular_velocity, order);
        self.orientation = permuted(&self.orientation, order);
        self.inertia = permuted(&self.inertia, order);
        self.inv_inertia = permuted(&self.inv_inertia, order);
        self.torque = permuted(&self.torque, order);
        self.force = permuted(&self.force, order);
        self.springs.permute(order);
    }

    /// ω ← ω + h τ/I.
    pub fn kick(&mut self, h: f64) {
        for i in 0..self.angular_velocity.len() {
            self.angular_velocity[i] += self.torque[i] * (h * self.inv_inertia[i]);
        }
    }

    /// The drift of the orientations through the angle ω h: q ← exp(h ω/2) q, exact for a
    /// constant ω.
    pub fn rotate(&mut self, h: f64) {
        for (q, w) in self.orientation.iter_mut().zip(&self.angular_velocity) {
            if *w != Vector3::zeros() {
                *q = UnitQuaternion::from_scaled_axis(w * h) * *q;
            }
        }
    }

    /// Σ I ω [kg m²/s], the spin part of the angular momentum.
    pub fn spin_momentum(&self) -> Vector3<f64> {
        self.angular_velocity
            .iter()
            .zip(&self.inertia)
            .map(|(w, i)| w * *i)
            .sum()
    }
}
