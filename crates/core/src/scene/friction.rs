//! The scene's rotation and friction data: initial spins, per-wall and per-material-pair
//! Coulomb coefficients (the materials' own coefficients, shear moduli and Poisson's ratios
//! are in [`Material`]).

use super::Scene;
use crate::error::{require_finite, require_non_negative, Error, Result};
use crate::material::Material;
use nalgebra::Vector3;

impl Scene {
    /// Sets the initial angular velocity ω [rad/s] of particle `i`.
    pub fn set_angular_velocity(&mut self, i: usize, omega: [f64; 3]) -> Result<()> {
        if i >= self.len() {
            return Err(Error::invalid(
                "particle",
                i,
                format!("the scene has {} particles", self.len()),
            ));
        }
        for (k, c) in omega.iter().enumerate() {
            require_finite(format!("particles[{i}].angular_velocity[{k}]"), *c)?;
        }
        if self.angular_velocity.len() < self.len() {
            self.angular_velocity.resize(self.len(), Vector3::zeros());
        }
        self.angular_velocity[i] = Vector3::from(omega);
        Ok(())
    }

    /// Sets the Coulomb coefficient μ of wall `w` (0, frictionless, by default).
    pub fn set_wall_friction(&mut self, w: usize, mu: f64) -> Result<()> {
        if w >= self.walls.len() {
            return Err(Error::invalid(
                "wall",
                w,
                format!("the scene has {} walls", self.walls.len()),
            ));
        }
        require_non_negative(format!("walls[{w}].friction"), mu)?;
        self.wall_friction.resize(self.walls.len(), 0.0);
        self.wall_friction[w] = mu;
        Ok(())
    }

    /// Sets the Coulomb coefficient between materials `a` and `b` (either order), in place of
    /// the default made from the two materials' own ([`crate::friction::combined_friction`]).
    /// Both materials are added to the scene if they are not in it yet.
    pub fn set_pair_friction(&mut self, a: &Material, b: &Material, mu: f64) -> Result<()> {
        require_non_negative(format!("friction[{}, {}]", a.name, b.name), mu)?;
        let (ia, ib) = (self.add_material(a)?, self.add_material(b)?);
        self.pair_friction
            .retain(|&(x, y, _)| !((x, y) == (ia, ib) || (x, y) == (ib, ia)));
        self.pair_friction.push((ia, ib, mu));
        Ok(())
    }

    /// The initial angular velocities [rad/s] (empty when no particle spins).
    pub fn angular_velocities(&self) -> &[Vector3<f64>] {
        &self.angular_velocity
    }

    /// The Coulomb coefficient of wall `w`.
    pub fn wall_friction(&self, w: usize) -> f64 {
        self.wall_friction.get(w).copied().unwrap_or(0.0)
    }

    /// The coefficients given per material pair, as (material index, material index, μ).
    pub fn pair_frictions(&self) -> &[(u32, u32, f64)] {
        &self.pair_friction
    }
}
