//! Rotation and tangential friction: a Mindlin–Deresiewicz spring–slider per contact with a
//! Coulomb limit, whose slip turns into the particles' internal energy (`docs/MODEL.md`
//! §Friction).
//!
//! Each contact (a pair of spheres, or a sphere and a wall) keeps a tangential spring ξ, the
//! relative tangential displacement of its two contact points since onset:
//!
//! ```text
//! k_n = (3/(r_i + r_j))² (K_i V0_i + K_j V0_j)   the model's normal stiffness at onset
//!                                                 (a wall: (3/r)² K V0)
//! a   = k_n / (2 E*)                              the Hertzian contact radius of that stiffness
//!                                                 (`contact::contact_radius`)
//! k_t = 8 G* a = (4 G*/E*) k_n                    Mindlin's tangential stiffness
//! 1/G* = (2 − ν_i)/G_i + (2 − ν_j)/G_j,  1/E* = (1 − ν_i²)/E_i + (1 − ν_j²)/E_j,  E = 2G(1 + ν)
//! F_t = −k_t ξ on i,  |F_t| ≤ μ F_n               (Coulomb; F_n the pair's normal force)
//! E_t = ½ k_t |ξ|²                                (stored: part of the conserved energy)
//! ```
//!
//! The contact radius is the model's own: its normal force compresses the spheres' whole
//! volumes, so its stiffness near onset, k_n ≈ 3π r K for two equal spheres, is orders of
//! magnitude above that of a Hertzian contact as wide as the undeformed spheres' intersection
//! circle (`docs/MODEL.md` §Friction has the figures). A k_t of that circle's radius would
//! leave the tangential spring as much softer than the normal one, and no oblique impact would ever slide; a = k_n/(2E*) keeps
//! Hertz–Mindlin's ratio k_t/k_n = 4G*/E* = 2(1 − ν)/(2 − ν) (equal materials), which is what
//! the impact regimes of Maw, Barber and Fawcett depend on. k_t is constant over a contact,
//! so the stored energy ½ k_t |ξ|² is a potential of ξ alone. Torques act at the contact
//! point, where the model's shrunk spheres touch (lever arms r_i' = r_i d/(r_i + r_j) and
//! d − r_i'), so every pair's forces and torques conserve angular momentum. When the spring
//! passes the Coulomb limit it is shortened to it (the return map), and the spring energy it
//! loses, ½ k_t (|ξ|² − |ξ_c|²) ≥ 0, goes half into each sphere's U (all of it into the
//! sphere at a wall): kinetic + rotational + internal + stored tangential energy stays an
//! invariant.
//!
//! The module is only built into a run whose scene has a non-zero friction coefficient or an
//! initial spin ([`Friction::of_scene`] returns `None` otherwise): a frictionless scene runs
//! the engine's normal path, bit for bit.

mod gather;
mod lanes;
mod pass;
// RK4 with friction: the tangential law in rate form.
pub mod rate;

use crate::error::{Error, Result};
use crate::scene::Scene;
use nalgebra::Vector3;

/// The constants of the tangential law and of rotation.
#[derive(Debug, Clone)]
pub struct Friction {
    /// Coulomb coefficient of each material pair, `n_mat × n_mat`, row-major.
    mu: Vec<f64>,
    n_mat: usize,
    /// (2 − ν)/G of each material [1/Pa] (its share of 1/G*); NaN where G or ν is absent,
    /// which [`Friction::of_scene`] only allows for a material that takes part in no
    /// frictional contact.
    compliance: Vec<f64>,
    /// (1 − ν²)/E of each material [1/Pa] (its share of 1/E*), E = 2G(1 + ν); NaN likewise.
    normal_compliance: Vec<f64>,
    /// Reference bulk modulus K0 = ρ0 c0² of each material [Pa].
    bulk_modulus: Vec<f64>,
    /// [`Friction::stiffness_ratio`] of each material pair (`n_mat × n_mat`) and of each
    /// material against a wall, computed once.
    ratio: Vec<f64>,
    wall_ratio: Vec<f64>,
    /// Coulomb coefficient of each wall against any sphere.
    wall_mu: Vec<f64>,
}

/// How a pair's coefficient is made from the two materials' when the scene gives none for the
/// pair: the smaller of the two (the weaker surface governs, as in Yade's `FrictPhys`).
pub fn combined_friction(mu_a: f64, mu_b: f64) -> f64 {
    mu_a.min(mu_b)
}

impl Friction {
    /// The tangential law of `scene`, or `None` when no contact can carry a tangential force
    /// and no particle spins (every coefficient zero, every ω zero): such a scene runs the
    /// frictionless path. A material that takes part in a frictional contact must give its
    /// shear modulus and Poisson's ratio (a SceneError names the material and the field).
    pub fn of_scene(scene: &Scene) -> Result<Option<Friction>> {
        let mats = scene.materials();
        let n_mat = mats.len();
        let mut mu = vec![0.0; n_mat * n_mat];
        for a in 0..n_mat {
            for b in 0..n_mat {
                mu[a * n_mat + b] = combined_friction(mats[a].friction, mats[b].friction);
            }
        }
        for &(a, b, m) in scene.pair_frictions() {
            mu[a as usize * n_mat + b as usize] = m;
            mu[b as usize * n_mat + a as usize] = m;
        }
        let wall_mu: Vec<f64> = (0..scene.walls().len())
            .map(|w| scene.wall_friction(w))
            .collect();
        let frictional = mu.iter().chain(&wall_mu).any(|&m| m > 0.0);
        let spinning = scene
            .angular_velocities()
            .iter()
            .any(|w| *w != Vector3::zeros());
        if !frictional && !spinning {
            return Ok(None);
        }
        let mut compliance = vec![f64::NAN; n_mat];
        let mut normal_compliance = vec![f64::NAN; n_mat];
        for (k, m) in mats.iter().enumerate() {
            let touches_friction =
                (0..n_mat).any(|b| mu[k * n_mat + b] > 0.0) || wall_mu.iter().any(|&w| w > 0.0);
            match (m.shear_modulus, m.poisson_ratio) {
                (Some(g), Some(nu)) => {
                    compliance[k] = (2.0 - nu) / g;
                    normal_compliance[k] = crate::contact::normal_compliance(g, nu);
                }
                (None, _) if touches_friction => {
                    return Err(Error::invalid(
                        format!("material '{}' shear_modulus", m.name),
                        "None",
                        "a frictional contact needs the shear modulus G0 [Pa] of its materials",
                    ))
                }
                (_, None) if touches_friction => {
                    return Err(Error::invalid(
                        format!("material '{}' poisson_ratio", m.name),
                        "None",
                        "a frictional contact needs the Poisson's ratio of its materials",
                    ))
                }
                _ => {}
            }
        }
        let mut f = Friction {
            mu,
            n_mat,
            compliance,
            normal_compliance,
            bulk_modulus: mats.iter().map(|m| m.eos().bulk_modulus()).collect(),
            ratio: Vec::new(),
            wall_ratio: Vec::new(),
            wall_mu,
        };
        let n = n_mat as u32;
        f.ratio = (0..n)
            .flat_map(|a| (0..n).map(move |b| (a, b)))
            .map(|(a, b)| f.stiffness_ratio(a, Some(b)))
            .collect();
        f.wall_ratio = (0..n).map(|a| f.stiffness_ratio(a, None)).collect();
        Ok(Some(f))
    }

    /// The Coulomb coefficient between materials `a` and `b`.
    #[inline]
    pub fn pair_mu(&self, a: u32, b: u32) -> f64 {
        self.mu[a as usize * self.n_mat + b as usize]
    }

    /// Mindlin's ratio k_t/k_n = 4 G*/E* of materials `a` and `b`; `b = None` for a rigid
    /// wall, whose compliance terms are 0.
    #[inline]
    pub fn stiffness_ratio(&self, a: u32, b: Option<u32>) -> f64 {
        let (a, b) = (a as usize, b.map(|b| b as usize));
        let shear = self.compliance[a] + b.map_or(0.0, |b| self.compliance[b]);
        let normal = self.normal_compliance[a] + b.map_or(0.0, |b| self.normal_compliance[b]);
        4.0 * normal / shear
    }

    /// [`Friction::stiffness_ratio`] of materials `a` and `b`, from the table.
    #[inline]
    pub fn pair_ratio(&self, a: u32, b: u32) -> f64 {
        self.ratio[a as usize * self.n_mat + b as usize]
    }

    /// [`Friction::stiffness_ratio`] of material `a` against a wall, from the table.
    #[inline]
    pub fn wall_ratio(&self, a: u32) -> f64 {
        self.wall_ratio[a as usize]
    }

    /// The reference bulk modulus K0 = ρ0 c0² of material `a` [Pa].
    #[inline]
    pub fn bulk_modulus(&self, a: u32) -> f64 {
        self.bulk_modulus[a as usize]
    }

    /// The Coulomb coefficient of wall `w`.
    #[inline]
    pub fn wall_mu(&self, w: usize) -> f64 {
        self.wall_mu[w]
    }
}

pub use gather::Work;
pub(crate) use pass::spring_layout;
pub use pass::{tangential_pass, wall_tangential_power, PassInput, PassOutput};

#[cfg(test)]
mod bed_tests;
#[cfg(test)]
mod periodic_tests;
#[cfg(test)]
mod rk4_tests;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod wall_tests;
#[cfg(test)]
mod yoshida_tests;
