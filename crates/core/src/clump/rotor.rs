//! The symplectic rigid-body step (`docs/MODEL.md` §Clumps): Verlet's kick and drift for the
//! centre of mass, and for the rotation the kick of the angular momentum by the torque and
//! the free rotor of Dullweber, Leimkuhler & McLachlan, "Symplectic splitting methods for
//! rigid body molecular dynamics", J. Chem. Phys. 107, 5840 (1997).
//!
//! The free rotor H = Σ π_k²/(2 I_k) (π the angular momentum in the body frame) is split into
//! its three terms. The flow of one term, for a time t, is a rotation about body axis k by
//! θ = t π_k/I_k: the orientation turns by θ, q ← q exp(θ e_k/2), and π turns by −θ, so that
//! the world angular momentum L = q π is unchanged. Each flow is exact, symplectic and maps
//! unit quaternions to unit quaternions; the symmetric composition
//! R1(h/2) R2(h/2) R3(h) R2(h/2) R1(h/2) is second order and time-reversible.

use nalgebra::{Unit, UnitQuaternion, Vector3};

/// One clump's dynamic state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// Centre of mass [m].
    pub position: Vector3<f64>,
    /// Linear momentum P [kg m/s].
    pub momentum: Vector3<f64>,
    /// Orientation q, body frame to world.
    pub orientation: UnitQuaternion<f64>,
    /// Angular momentum π in the body frame [kg m²/s].
    pub angular_momentum: Vector3<f64>,
}

impl RigidBody {
    /// Angular velocity in the world [rad/s] for principal moments `moments`.
    pub fn angular_velocity(&self, moments: Vector3<f64>) -> Vector3<f64> {
        self.orientation * self.angular_momentum.component_div(&moments)
    }

    /// Angular momentum in the world, L = q π [kg m²/s].
    pub fn world_angular_momentum(&self) -> Vector3<f64> {
        self.orientation * self.angular_momentum
    }

    /// Kinetic energy P²/(2M) + Σ π_k²/(2 I_k) [J].
    pub fn kinetic_energy(&self, mass: f64, moments: Vector3<f64>) -> f64 {
        let rot: f64 = (0..3)
            .map(|k| self.angular_momentum[k] * self.angular_momentum[k] / moments[k])
            .sum();
        0.5 * (self.momentum.norm_squared() / mass + rot)
    }

    /// The kick by force `force` and world torque `torque` for a time h: P ← P + h F,
    /// π ← π + h q⁻¹τ.
    pub fn kick(&mut self, force: Vector3<f64>, torque: Vector3<f64>, h: f64) {
        self.momentum += force * h;
        self.angular_momentum += self.orientation.inverse() * (torque * h);
    }

    /// The drift for a time h: the centre moves by h P/M and the rotation is the free
    /// rotor's step [`free_rotor`].
    pub fn drift(&mut self, mass: f64, moments: Vector3<f64>, h: f64) {
        self.position += self.momentum * (h / mass);
        free_rotor(self, moments, h);
    }
}

/// The free rotor's step of length h, R1(h/2) R2(h/2) R3(h) R2(h/2) R1(h/2), for principal
/// moments `moments`. The quaternion is renormalised after the step, which moves it only by
/// the round-off the five products left.
pub fn free_rotor(body: &mut RigidBody, moments: Vector3<f64>, h: f64) {
    let half = 0.5 * h;
    for (axis, t) in [(0, half), (1, half), (2, h), (1, half), (0, half)] {
        let theta = t * body.angular_momentum[axis] / moments[axis];
        let e = Unit::new_unchecked(Vector3::ith(axis, 1.0));
        body.orientation *= UnitQuaternion::from_axis_angle(&e, theta);
        body.angular_momentum = UnitQuaternion::from_axis_angle(&e, -theta) * body.angular_momentum;
    }
    body.orientation.renormalize_fast();
}
