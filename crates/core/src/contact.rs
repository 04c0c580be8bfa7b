//! Contact geometry: how a contact changes a sphere's volume.
//!
//! A sphere in contact has its radius shrunk so that the contact partners' radii add up to
//! their centre distance (`docs/MODEL.md` §Contact density):
//!
//! * pair (i, j) at distance d < r_i + r_j: the overlap is split in proportion to radius,
//!   r_i' = r_i d/(r_i + r_j), so ΔV_i = V0_i [(d/(r_i + r_j))³ - 1];
//! * wall at distance h < r from the centre: r' = h, ΔV = V0 [(h/r)³ - 1];
//! * several contacts: the volume changes add, V_i = V0_i + Σ ΔV_i.
//!
//! For the paper's equal spheres this is ρ = ρ0 (2r/d)³.

use nalgebra::{Unit, Vector3};
use serde::{Deserialize, Serialize};

/// Volume change ΔV and its derivative dΔV/dd of a sphere with rest volume `v0`, for a contact
/// whose partners' radii sum to `r_sum`, at centre distance `d` (< r_sum).
#[inline]
pub fn pair_volume_change(v0: f64, r_sum: f64, d: f64) -> (f64, f64) {
    let s = d / r_sum;
    (v0 * (s * s * s - 1.0), 3.0 * v0 * s * s / r_sum)
}

/// Volume change ΔV and dΔV/dh of a sphere of radius `r`, rest volume `v0`, whose centre is at
/// signed distance `h` (< r) from a wall.
#[inline]
pub fn wall_volume_change(v0: f64, r: f64, h: f64) -> (f64, f64) {
    pair_volume_change(v0, r, h)
}

/// The model's normal stiffness of a contact at onset [N/m], k_n = (3/(r_i + r_j))²
/// (K_i V0_i + K_j V0_j), from `inv_r_sum` = 1/(r_i + r_j) and `kv` = Σ K V0 over the
/// contact's spheres (K = ρ0 c0² the reference bulk modulus; a rigid wall adds nothing and
/// takes 1/r): the slope dF/dδ of the pair force (P_i dΔV_i/dd + P_j dΔV_j/dd) at δ = 0.
#[inline]
pub fn onset_stiffness(inv_r_sum: f64, kv: f64) -> f64 {
    let g0 = 3.0 * inv_r_sum;
    g0 * g0 * kv
}

/// A material's share (1 − ν²)/E of the contact compliance 1/E* [1/Pa], with
/// E = 2G(1 + ν) from the shear modulus `g` and Poisson's ratio `nu`.
#[inline]
pub fn normal_compliance(g: f64, nu: f64) -> f64 {
    (1.0 - nu * nu) / (2.0 * g * (1.0 + nu))
}

/// The contact radius [m] of the model's contact geometry: a = k_n/(2E*), the radius of the
/// Hertzian contact whose normal stiffness 2E* a is the model's k_n ([`onset_stiffness`]),
/// with `inv_e_star` = 1/E* = Σ (1 − ν²)/E over the contact's spheres
/// ([`normal_compliance`]; a rigid wall adds nothing). Constant over a contact. The
/// tangential law (`friction`, k_t = 8G* a) and the contact conductance (`conduction`,
/// H = 4a/(1/k_i + 1/k_j)) are made from it (`docs/MODEL.md` §Friction, §Conduction).
#[inline]
pub fn contact_radius(k_n: f64, inv_e_star: f64) -> f64 {
    0.5 * k_n * inv_e_star
}

/// A rigid half-space boundary. Particles live on the side the normal points to.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// Any point on the plane [m].
    pub point: Vector3<f64>,
    /// Unit normal, pointing into the domain.
    pub normal: Unit<Vector3<f64>>,
    /// Velocity of the plane at the current time [m/s]: zero for a fixed wall (moving walls:
    /// the scene's `WallMotion` gives it over time).
    #[serde(default)]
    pub velocity: Vector3<f64>,
}

impl Wall {
    /// Signed distance of `x` from the plane, positive on the domain side.
    #[inline]
    pub fn distance(&self, x: &Vector3<f64>) -> f64 {
        (x - self.point).dot(&self.normal)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_spheres_reproduce_paper_density() {
        // rho = rho0 (2r/d)^3  <=>  V = V0 (d/2r)^3.
        let (r, v0, d) = (0.02, 1.0, 0.039);
        let (dv, _) = pair_volume_change(v0, 2.0 * r, d);
        let rho_ratio = v0 / (v0 + dv);
        assert!((rho_ratio - (2.0 * r / d).powi(3)).abs() < 1e-14);
    }

    #[test]
    fn derivative_matches_finite_difference() {
        let (v0, rs, d) = (2.0, 0.05, 0.047);
        let h = 1e-8;
        let fd =
            (pair_volume_change(v0, rs, d + h).0 - pair_volume_change(v0, rs, d - h).0) / (2.0 * h);
        assert!((fd - pair_volume_change(v0, rs, d).1).abs() < 1e-6 * fd);
    }
}
