//! Materials: EOS coefficients plus heat capacity, as serde data.
//!
//! The library ships as `data/materials.toml`, compiled into the crate, one entry per material
//! with a cited source for every number.

use crate::eos::MieGruneisen;
use crate::error::{echo_f64, require_non_negative, require_positive, Error, Result};
use serde::{Deserialize, Serialize};

/// A material: the Mie–Grüneisen coefficients and the specific heat, in SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Unique name, e.g. `"steel-4340"`.
    pub name: String,
    /// Reference density rho0 [kg/m³].
    pub density: f64,
    /// Bulk sound speed c_s0 [m/s].
    pub sound_speed: f64,
    /// Grüneisen gamma γ0 [-].
    pub gamma0: f64,
    /// Volume coefficient of gamma b [-].
    pub b: f64,
    /// Hugoniot slope coefficients [-].
    pub s1: f64,
    #[serde(default)]
    pub s2: f64,
    #[serde(default)]
    pub s3: f64,
    /// Specific heat c_p [J/(kg K)], used for T = T0 + U/(c_p m) (paper eq. 8).
    pub specific_heat: f64,
    /// Where the numbers come from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// Optional bulk viscosity acting in compression only (`docs/MODEL.md` §Dissipation).
    /// Off (`None`) by default: the paper's model is conservative.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dissipation: Option<Dissipation>,
}

/// Von Neumann–Richtmyer bulk viscosity, linear plus quadratic in the volumetric strain rate
/// ε̇ = V'/V, acting only in compression (ε̇ < 0):
///
/// ```text
/// q = ρ L (quadratic · L ε̇² − linear · c_s ε̇),   L = r (the particle radius)
/// ```
///
/// (von Neumann & Richtmyer, J. Appl. Phys. 21, 232 (1950); the linear term after Landshoff,
/// LA-1930 (1955); LS-DYNA's defaults are quadratic = 1.5, linear = 0.06.) Its work −q V' goes
/// into U, so kinetic plus internal energy is still an invariant, while the entropy
/// coordinate σ (`MieGruneisen::entropy_coordinate`) can only grow.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dissipation {
    /// Coefficient of the linear term [-].
    #[serde(default)]
    pub linear: f64,
    /// Coefficient of the quadratic term [-].
    #[serde(default)]
    pub quadratic: f64,
}

impl Dissipation {
    /// The viscous pressure q [Pa] of a particle of density `rho`, length `l`, sound speed
    /// `c` whose volumetric strain rate is `rate` = V'/V [1/s]. Zero in expansion.
    #[inline]
    pub fn pressure(&self, rho: f64, l: f64, c: f64, rate: f64) -> f64 {
        if rate >= 0.0 {
            0.0
        } else {
            rho * l * (self.quadratic * l * rate * rate - self.linear * c * rate)
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Library {
    material: Vec<Material>,
}

const LIBRARY_TOML: &str = include_str!("../data/materials.toml");

/// Every material in the shipped library, in file order.
pub fn library() -> Vec<Material> {
    // The library is compiled in and covered by tests, so parsing cannot fail at run time.
    let lib: Library = toml::from_str(LIBRARY_TOML).expect("shipped materials.toml is valid");
    lib.material
}

/// Names of the shipped materials.
pub fn names() -> Vec<String> {
    library().into_iter().map(|m| m.name).collect()
}

impl Material {
    /// Looks a material up in the shipped library.
    pub fn named(name: &str) -> Result<Material> {
        let lib = library();
        lib.iter()
            .find(|m| m.name == name)
            .cloned()
            .ok_or_else(|| Error::UnknownMaterial {
                name: crate::error::echo_str(name),
                known: lib
                    .iter()
                    .map(|m| m.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The paper's 4340 steel (Table I, with c_s0 = 4578 m/s).
    pub fn steel_4340() -> Material {
        Material::named("steel-4340").expect("steel-4340 is in the shipped library")
    }

    /// Checks every coefficient, naming the offending field.
    pub fn validate(&self) -> Result<()> {
        let f = |field: &str| format!("material {:?}: {field}", self.name);
        if self.name.trim().is_empty() {
            return Err(Error::invalid("material.name", "\"\"", "must not be empty"));
        }
        require_positive(f("density"), self.density)?;
        require_positive(f("sound_speed"), self.sound_speed)?;
        require_positive(f("specific_heat"), self.specific_heat)?;
        // Each factor can be finite and positive while rho0 c² overflows to inf or underflows
        // to 0 (a flat cold curve, mu_max = 0): name both factors.
        let k = self.eos().bulk_modulus();
        if !(k.is_normal() && k > 0.0) {
            return Err(Error::invalid(
                f("(density, sound_speed)"),
                format!("({}, {})", echo_f64(self.density), echo_f64(self.sound_speed)),
                format!("the bulk modulus density * sound_speed^2 = {k:e} Pa is outside the floating-point range"),
            ));
        }
        require_non_negative(f("gamma0"), self.gamma0)?;
        for (name, v) in [
            ("b", self.b),
            ("s1", self.s1),
            ("s2", self.s2),
            ("s3", self.s3),
        ] {
            if !v.is_finite() {
                return Err(Error::invalid(f(name), v, "must be finite"));
            }
        }
        if let Some(d) = &self.dissipation {
            require_non_negative(f("dissipation.linear"), d.linear)?;
            require_non_negative(f("dissipation.quadratic"), d.quadratic)?;
        }
        let mu_max = self.eos().mu_max();
        if mu_max < 1e-3 {
            // The range depends on all five cold-curve coefficients together (a large gamma0
            // ends it as surely as a large s1), so all five are named with their values.
            return Err(Error::invalid(
                f("(gamma0, b, s1, s2, s3)"),
                format!(
                    "({})",
                    [self.gamma0, self.b, self.s1, self.s2, self.s3]
                        .map(echo_f64)
                        .join(", ")
                ),
                format!("the cold curve has no physical compression range (mu_max = {mu_max:e})"),
            ));
        }
        Ok(())
    }

    /// The material's equation of state.
    pub fn eos(&self) -> MieGruneisen {
        MieGruneisen {
            rho0: self.density,
            c0: self.sound_speed,
            gamma0: self.gamma0,
            b: self.b,
            s1: self.s1,
            s2: self.s2,
            s3: self.s3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn library_parses_and_validates() {
        let lib = library();
        assert!(!lib.is_empty());
        for m in &lib {
            m.validate().unwrap();
            assert!(m.source.is_some(), "{} has no source", m.name);
        }
    }

    #[test]
    fn steel_bulk_modulus_is_steels() {
        // rho0 c² ≈ 164 GPa: the bulk modulus of steel (the paper's 457.8 m/s would give 1.6 GPa).
        let k = Material::steel_4340().eos().bulk_modulus();
        assert!((k / 1e9 - 163.7).abs() < 0.1, "K = {k}");
    }

    #[test]
    fn unknown_material_names_it() {
        let e = Material::named("unobtainium").unwrap_err();
        assert!(e.to_string().contains("unobtainium"));
        assert!(e.to_string().contains("steel-4340"));
    }
}
