//! The scene file: TOML, SI units, unknown keys and wrong types rejected by name.

use super::{Scene, DEFAULT_TEMPERATURE};
use crate::error::{Error, Result};
use crate::material::Material;
use crate::settings::RunSettings;
use serde::{Deserialize, Deserializer, Serialize};

/// A 3-vector from a TOML array of exactly three numbers: serde's fixed-size arrays take the
/// first three of a longer one and drop the rest unseen.
fn vec3<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<[f64; 3], D::Error> {
    let v: Vec<f64> = Vec::deserialize(d)?;
    <[f64; 3]>::try_from(v.as_slice())
        .map_err(|_| serde::de::Error::invalid_length(v.len(), &"an array of 3 numbers [x, y, z]"))
}

/// The on-disk form of a scene.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SceneFile {
    #[serde(default)]
    pub(super) allow_initial_overlap: bool,
    #[serde(default)]
    pub(super) run: RunSettings,
    /// Periodic boundaries: `periodic = { x = [lo, hi], y = [lo, hi] }`.
    #[serde(default, skip_serializing_if = "PeriodicEntry::is_none")]
    pub(super) periodic: PeriodicEntry,
    /// Inline material definitions; particles may also name library materials.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(super) materials: Vec<Material>,
    #[serde(default)]
    pub(super) particles: Vec<ParticleEntry>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(super) walls: Vec<WallEntry>,
    /// Coulomb coefficients per material pair, in place of the default combination.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(super) pair_friction: Vec<PairFrictionEntry>,
    /// Scene-wide fields: gravity, the initial state.
    #[serde(default, skip_serializing_if = "SceneSection::is_empty")]
    pub(super) scene: SceneSection,
}

/// `[[pair_friction]] materials = ["a", "b"], friction = μ`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PairFrictionEntry {
    pub(super) materials: [String; 2],
    pub(super) friction: f64,
}

/// The `[scene]` table.
#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SceneSection {
    /// Uniform gravity g [m/s²].
    #[serde(
        default,
        deserialize_with = "opt_vec3",
        skip_serializing_if = "Option::is_none"
    )]
    pub(super) gravity: Option<[f64; 3]>,
    /// `"cold"` (the default) or `"isentrope"` ([`super::InitialState`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) initial_state: Option<String>,
    /// Heat conduction through contacts (off by default).
    #[serde(default, skip_serializing_if = "is_false")]
    pub(super) conduction: bool,
}

fn is_false(b: &bool) -> bool {
    !*b
}

impl SceneSection {
    fn is_empty(&self) -> bool {
        self.gravity.is_none() && self.initial_state.is_none() && !self.conduction
    }
}

fn opt_vec3<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<Option<[f64; 3]>, D::Error> {
    vec3(d).map(Some)
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ParticleEntry {
    #[serde(deserialize_with = "vec3")]
    pub(super) position: [f64; 3],
    #[serde(default, deserialize_with = "vec3")]
    pub(super) velocity: [f64; 3],
    pub(super) radius: f64,
    pub(super) material: String,
    #[serde(default = "default_temperature")]
    pub(super) temperature: f64,
    /// Initial angular velocity [rad/s].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) angular_velocity: Option<[f64; 3]>,
}

fn default_temperature() -> f64 {
    DEFAULT_TEMPERATURE
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct WallEntry {
    #[serde(deserialize_with = "vec3")]
    pub(super) point: [f64; 3],
    #[serde(deserialize_with = "vec3")]
    pub(super) normal: [f64; 3],
    /// Coulomb friction coefficient (0, frictionless, by default).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub(super) friction: f64,
    /// A fixed temperature [K]: heat flows between the wall and the spheres touching it
    /// (adiabatic without).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) temperature: Option<f64>,
    /// The wall's thermal conductivity [W/(m K)] (with a temperature; inf, the default, is
    /// an isothermal wall).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) conductivity: Option<f64>,
    // Moving walls.
    /// A constant velocity [m/s].
    #[serde(
        default,
        deserialize_with = "opt_vec3",
        skip_serializing_if = "Option::is_none"
    )]
    pub(super) velocity: Option<[f64; 3]>,
    /// A piecewise-linear velocity history [[t, vx, vy, vz], ...].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) velocity_history: Option<Vec<[f64; 4]>>,
    // Pistons.
    /// A piston's mass [kg] (with it the wall is a piston).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) mass: Option<f64>,
    /// A piston's constant external force [N] (0 by default).
    #[serde(
        default,
        deserialize_with = "opt_vec3",
        skip_serializing_if = "Option::is_none"
    )]
    pub(super) force: Option<[f64; 3]>,
    /// A piston's piecewise-linear force history [[t, Fx, Fy, Fz], ...].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) force_history: Option<Vec<[f64; 4]>>,
}

impl WallEntry {
    /// Makes wall `k` of `s` a piston when the entry has a mass, force or force history.
    fn piston(&self, s: &mut Scene, k: usize) -> Result<()> {
        let given = |x: bool, name: &'static str| if x { Some(name) } else { None };
        let Some(mass) = self.mass else {
            if let Some(name) = given(self.force.is_some(), "force")
                .or(given(self.force_history.is_some(), "force_history"))
            {
                return Err(Error::invalid(
                    format!("walls[{k}].mass"),
                    "missing",
                    format!("a wall with a {name} is a piston and needs a mass [kg]"),
                ));
            }
            return Ok(());
        };
        if let Some(name) = given(self.velocity.is_some(), "velocity")
            .or(given(self.velocity_history.is_some(), "velocity_history"))
        {
            return Err(Error::invalid(
                format!("walls[{k}].{name}"),
                "with a mass",
                "a piston moves under its force: give a velocity or a mass and force, not both",
            ));
        }
        match (self.force, &self.force_history) {
            (Some(_), Some(_)) => Err(Error::invalid(
                format!("walls[{k}].force"),
                "both",
                "give force or force_history, not both",
            )),
            (f, None) => s.set_wall_piston(k, mass, f.unwrap_or([0.0; 3])),
            (None, Some(h)) => s.set_wall_piston_history(k, mass, h),
        }
    }
}

/// The periodic axes of a scene file, each `[lo, hi]`.
#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PeriodicEntry {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) x: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) y: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) z: Option<[f64; 2]>,
}

impl PeriodicEntry {
    fn is_none(&self) -> bool {
        self.x.is_none() && self.y.is_none() && self.z.is_none()
    }
    pub(super) fn of(p: &crate::periodic::Periodic) -> PeriodicEntry {
        let ax = |a: usize| p.axes[a].map(|(lo, hi)| [lo, hi]);
        PeriodicEntry {
            x: ax(0),
            y: ax(1),
            z: ax(2),
        }
    }
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl SceneFile {
    pub(super) fn into_scene(self) -> Result<Scene> {
        let mut s = Scene::new();
        s.allow_initial_overlap = self.allow_initial_overlap;
        self.run.validate()?;
        s.run = self.run;
        let mut inline: Vec<Material> = Vec::new();
        let library = crate::material::library();
        for (k, m) in self.materials.into_iter().enumerate() {
            m.validate().map_err(|e| match e {
                Error::Invalid {
                    field,
                    value,
                    reason,
                } => Error::Invalid {
                    field: format!("materials[{k}].{field}"),
                    value,
                    reason,
                },
                other => other,
            })?;
            let field = format!("materials[{k}].name");
            if let Some(j) = inline.iter().position(|x| x.name == m.name) {
                return Err(Error::invalid(
                    field,
                    format!("{:?}", m.name),
                    format!("materials[{j}] has this name already: each material needs its own"),
                ));
            }
            if library.iter().any(|x| x.name == m.name && x != &m) {
                return Err(Error::invalid(
                    field,
                    format!("{:?}", m.name),
                    "is the name of a library material with other values: give the inline one \
                     another name (particles name the library's by its name, with no \
                     [[materials]] entry)",
                ));
            }
            inline.push(m);
        }
        for (i, p) in self.particles.into_iter().enumerate() {
            let m = match inline.iter().find(|m| m.name == p.material) {
                Some(m) => m.clone(),
                None => Material::named(&p.material).map_err(|e| match e {
                    Error::UnknownMaterial { name, known } => Error::UnknownMaterial {
                        name: format!("particles[{i}].material = {name}"),
                        known: format!(
                            "{known}{}",
                            inline
                                .iter()
                                .map(|m| format!(", {}", m.name))
                                .collect::<String>()
                        ),
                    },
                    other => other,
                })?,
            };
            s.add_particle(p.position, p.velocity, p.radius, &m, p.temperature)?;
            if let Some(w) = p.angular_velocity {
                s.set_angular_velocity(i, w)?;
            }
        }
        for w in self.walls {
            let k = s.add_wall(w.point, w.normal)?;
            if w.friction != 0.0 {
                s.set_wall_friction(k, w.friction)?;
            }
            match (w.velocity, &w.velocity_history) {
                (Some(_), Some(_)) => {
                    return Err(Error::invalid(
                        format!("walls[{k}].velocity"),
                        "both",
                        "give velocity or velocity_history, not both",
                    ))
                }
                (Some(v), None) => s.set_wall_velocity(k, v)?,
                (None, Some(h)) => s.set_wall_velocity_history(k, h)?,
                (None, None) => {}
            }
            w.piston(&mut s, k)?;
            match (w.temperature, w.conductivity) {
                (Some(t), k_w) => s.set_wall_temperature(k, t, k_w.unwrap_or(f64::INFINITY))?,
                (None, Some(_)) => {
                    return Err(Error::invalid(
                        format!("walls[{k}].temperature"),
                        "missing",
                        "a wall with a conductivity needs a temperature [K]",
                    ))
                }
                (None, None) => {}
            }
        }
        if let Some(g) = self.scene.gravity {
            s.set_gravity(g)?;
        }
        s.set_conduction(self.scene.conduction);
        if let Some(name) = &self.scene.initial_state {
            s.set_initial_state(super::InitialState::from_name(name)?);
        }
        for (k, pf) in self.pair_friction.into_iter().enumerate() {
            let find = |name: &str| -> Result<Material> {
                if let Some(m) = s.materials().iter().chain(&inline).find(|m| m.name == name) {
                    return Ok(m.clone());
                }
                Material::named(name).map_err(|e| match e {
                    Error::UnknownMaterial { name, known } => Error::UnknownMaterial {
                        name: format!("pair_friction[{k}].materials = {name}"),
                        known,
                    },
                    other => other,
                })
            };
            let (a, b) = (find(&pf.materials[0])?, find(&pf.materials[1])?);
            s.set_pair_friction(&a, &b, pf.friction)
                .map_err(|e| match e {
                    Error::Invalid { value, reason, .. } => Error::Invalid {
                        field: format!("pair_friction[{k}].friction"),
                        value,
                        reason,
                    },
                    other => other,
                })?;
        }
        for (a, b) in [self.periodic.x, self.periodic.y, self.periodic.z]
            .into_iter()
            .enumerate()
        {
            if let Some([lo, hi]) = b {
                s.set_periodic(a, lo, hi)?;
            }
        }
        s.check_periodic()?;
        Ok(s)
    }
}
