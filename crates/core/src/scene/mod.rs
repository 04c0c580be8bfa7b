//! A scene: materials, particles, walls and the default run settings, as data.
//!
//! Scenes are built in code (`Scene::new` + `add_*`) or read from TOML
//! (`Scene::from_toml_str`), and written back with `Scene::to_toml_string`. The file form is
//! in `file` (README §Scene files); unknown keys are errors that name the key. `builders`
//! makes the many-particle scenes (beds, chains, gases) from a few SI arguments.

use crate::contact::Wall;
use crate::error::{echo_f64, echo_str, require_finite, require_positive, Error, Result};
use crate::material::Material;
use crate::periodic::Periodic;
use crate::settings::RunSettings;
use file::{PairFrictionEntry, ParticleEntry, SceneFile, WallEntry};
use nalgebra::{Unit, Vector3};

pub mod builders;
mod file;
mod friction;
mod initial;
mod motion;
mod thermal;

pub use initial::InitialState;
pub(crate) use motion::pistons_of;
pub use motion::{Piston, PistonState, WallMotion};
pub use thermal::WallBath;

/// A fully validated scene. Particle data are held as structure-of-arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    materials: Vec<Material>,
    pub(crate) position: Vec<Vector3<f64>>,
    pub(crate) velocity: Vec<Vector3<f64>>,
    pub(crate) radius: Vec<f64>,
    pub(crate) material: Vec<u32>,
    pub(crate) temperature: Vec<f64>,
    walls: Vec<Wall>,
    /// Initial angular velocities [rad/s]: empty when every particle starts without spin.
    pub(crate) angular_velocity: Vec<Vector3<f64>>,
    /// Coulomb coefficient of each wall: empty when every wall is frictionless.
    pub(crate) wall_friction: Vec<f64>,
    /// Coulomb coefficients given per material pair (indices into `materials`).
    pub(crate) pair_friction: Vec<(u32, u32, f64)>,
    /// Periodic boundaries: the periodic axes and their intervals (none by default).
    pub(crate) periodic: Periodic,
    /// Permit particles to overlap at t = 0 (start pre-compressed).
    pub allow_initial_overlap: bool,
    // Gravity and moving walls.
    /// Uniform body force per unit mass g [m/s²]: `None` without gravity.
    pub(crate) gravity: Option<Vector3<f64>>,
    /// Motion of each wall: empty when every wall is fixed.
    pub(crate) wall_motion: Vec<Option<WallMotion>>,
    /// The particles' internal energy at t = 0.
    pub(crate) initial_state: InitialState,
    /// Heat conduction through contacts (`docs/MODEL.md` §Conduction): off by default.
    pub(crate) conduction: bool,
    /// Each wall's bath: empty when every wall is adiabatic.
    pub(crate) wall_bath: Vec<Option<WallBath>>,
    /// Default run settings stored with the scene (overridable per run).
    pub run: RunSettings,
}

/// Default reference temperature T0 [K] of a particle when none is given (25 °C).
pub const DEFAULT_TEMPERATURE: f64 = 298.15;

impl Default for Scene {
    fn default() -> Self {
        Self::new()
    }
}

impl Scene {
    /// An empty scene.
    pub fn new() -> Self {
        Scene {
            materials: Vec::new(),
            position: Vec::new(),
            velocity: Vec::new(),
            radius: Vec::new(),
            material: Vec::new(),
            temperature: Vec::new(),
            walls: Vec::new(),
            angular_velocity: Vec::new(),
            wall_friction: Vec::new(),
            pair_friction: Vec::new(),
            periodic: Periodic::default(),
            allow_initial_overlap: false,
            gravity: None,
            wall_motion: Vec::new(),
            initial_state: InitialState::Cold,
            conduction: false,
            wall_bath: Vec::new(),
            run: RunSettings::default(),
        }
    }

    /// The paper's example (Son et al., Table I): two 4340-steel spheres, r = 2 cm, centres
    /// 4.5 cm apart, meeting at ±250 m/s; RK4 at dt = 1 ns for 25 μs.
    pub fn paper() -> Self {
        let mut s = Scene::new();
        let steel = Material::steel_4340();
        let r = 0.02;
        for (x, v) in [(-0.0225, 250.0), (0.0225, -250.0)] {
            s.add_particle([x, 0.0, 0.0], [v, 0.0, 0.0], r, &steel, DEFAULT_TEMPERATURE)
                .expect("the paper's scene is valid");
        }
        s.run = RunSettings {
            dt: Some(1e-9),
            t_end: 25e-6,
            record_every: 10,
            ..RunSettings::default()
        };
        s
    }

    /// Registers a material (or finds an identical one) and returns its index.
    pub fn add_material(&mut self, m: &Material) -> Result<u32> {
        if let Some(i) = self.materials.iter().position(|x| x.name == m.name) {
            // The scene's copy was validated when it was added, so an equal material is
            // valid: validate once per scene, not once per particle (`mu_max` bisects).
            if &self.materials[i] != m {
                m.validate()?;
                return Err(Error::invalid(
                    "material.name",
                    format!("{:?}", m.name),
                    "a different material with this name is already in the scene",
                ));
            }
            return Ok(i as u32);
        }
        m.validate()?;
        self.materials.push(m.clone());
        Ok((self.materials.len() - 1) as u32)
    }

    /// Adds one particle; returns its index. `temperature` is its reference temperature T0 [K].
    pub fn add_particle(
        &mut self,
        position: [f64; 3],
        velocity: [f64; 3],
        radius: f64,
        material: &Material,
        temperature: f64,
    ) -> Result<usize> {
        let i = self.radius.len();
        for (k, c) in position.iter().enumerate() {
            require_finite(format!("particles[{i}].position[{k}]"), *c)?;
        }
        for (k, c) in velocity.iter().enumerate() {
            require_finite(format!("particles[{i}].velocity[{k}]"), *c)?;
        }
        require_positive(format!("particles[{i}].radius"), radius)?;
        require_positive(format!("particles[{i}].temperature"), temperature)?;
        // A finite positive radius can still give a rest volume, mass or heat capacity that
        // underflows to 0 or overflows to inf (r below ~1e-103 m or above ~1e102 m), and
        // every pass divides by them.
        let v0 = rest_volume(radius);
        let mass = material.density * v0;
        let heat = mass * material.specific_heat;
        if !(v0.is_normal() && mass.is_normal() && heat.is_normal()) {
            let mat = format!("material {:?}", material.name);
            let (field, value) = if !v0.is_normal() {
                (format!("particles[{i}].radius"), echo_f64(radius))
            } else if !mass.is_normal() {
                (
                    format!("(particles[{i}].radius, {mat}: density)"),
                    format!("({}, {})", echo_f64(radius), echo_f64(material.density)),
                )
            } else {
                (
                    format!("(particles[{i}].radius, {mat}: density, specific_heat)"),
                    format!(
                        "({}, {}, {})",
                        echo_f64(radius),
                        echo_f64(material.density),
                        echo_f64(material.specific_heat)
                    ),
                )
            };
            return Err(Error::invalid(
                field,
                value,
                format!(
                    "together give a rest volume {v0:e} m^3, mass {mass:e} kg and heat capacity {heat:e} J/K outside the floating-point range"
                ),
            ));
        }
        let m = self.add_material(material)?;
        self.position.push(Vector3::from(position));
        self.velocity.push(Vector3::from(velocity));
        self.radius.push(radius);
        self.material.push(m);
        self.temperature.push(temperature);
        Ok(i)
    }

    /// Adds a rigid planar wall through `point` with inward `normal` (need not be unit length).
    pub fn add_wall(&mut self, point: [f64; 3], normal: [f64; 3]) -> Result<usize> {
        let k = self.walls.len();
        for (c, v) in point.iter().enumerate() {
            require_finite(format!("walls[{k}].point[{c}]"), *v)?;
        }
        for (c, v) in normal.iter().enumerate() {
            require_finite(format!("walls[{k}].normal[{c}]"), *v)?;
        }
        // Scale by the largest component before normalising: |n| itself overflows for
        // components near 1e155 and underflows to 0 for subnormal ones, and either would
        // reject (or, for an overflow, turn into NaN) a perfectly good direction.
        let n = Vector3::from(normal);
        let scale = n.amax();
        if scale == 0.0 {
            return Err(Error::invalid(
                format!("walls[{k}].normal"),
                format!("{normal:?}"),
                "must be a non-zero vector",
            ));
        }
        self.walls.push(Wall {
            point: Vector3::from(point),
            normal: Unit::new_normalize(n / scale),
            velocity: Vector3::zeros(),
        });
        if !self.wall_bath.is_empty() {
            self.wall_bath.push(None);
        }
        Ok(k)
    }

    /// Adds the six walls of an axis-aligned box `[lo, hi]`, normals pointing inwards.
    pub fn add_box(&mut self, lo: [f64; 3], hi: [f64; 3]) -> Result<()> {
        for a in 0..3 {
            if !(lo[a].is_finite() && hi[a].is_finite() && hi[a] > lo[a]) {
                return Err(Error::invalid(
                    format!("box.hi[{a}]"),
                    hi[a],
                    format!("must be finite and > box.lo[{a}] = {}", lo[a]),
                ));
            }
        }
        for a in 0..3 {
            let mut n = [0.0; 3];
            n[a] = 1.0;
            self.add_wall(lo, n)?;
            n[a] = -1.0;
            self.add_wall(hi, n)?;
        }
        Ok(())
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.radius.len()
    }
    /// True when the scene has no particles.
    pub fn is_empty(&self) -> bool {
        self.radius.is_empty()
    }
    /// Materials referenced by the particles.
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }
    /// The walls.
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }
    /// Initial positions [m].
    pub fn positions(&self) -> &[Vector3<f64>] {
        &self.position
    }
    /// Initial velocities [m/s].
    pub fn velocities(&self) -> &[Vector3<f64>] {
        &self.velocity
    }
    /// Radii [m].
    pub fn radii(&self) -> &[f64] {
        &self.radius
    }
    /// Reference temperatures T0 [K].
    pub fn temperatures(&self) -> &[f64] {
        &self.temperature
    }
    /// Material index of each particle (into [`Scene::materials`]).
    pub fn material_indices(&self) -> &[u32] {
        &self.material
    }
    /// Mass of particle i [kg]: rho0 V0.
    pub fn mass(&self, i: usize) -> f64 {
        self.materials[self.material[i] as usize].density * rest_volume(self.radius[i])
    }

    /// Checks the initial configuration: overlaps between particles and with walls.
    /// Brute force over pairs for small scenes; the neighbour search does it for large ones.
    pub fn check_overlaps(&self, pairs: impl Iterator<Item = (usize, usize)>) -> Result<()> {
        if self.allow_initial_overlap {
            return Ok(());
        }
        for (i, j) in pairs {
            let d = self
                .periodic
                .min_image(&(self.position[i] - self.position[j]))
                .norm();
            let o = self.radius[i] + self.radius[j] - d;
            if o > 0.0 {
                return Err(Error::InitialOverlap {
                    what: format!("particles {i} and {j}"),
                    overlap: o,
                });
            }
        }
        for (k, w) in self.walls.iter().enumerate() {
            for i in 0..self.len() {
                let o = self.radius[i] - w.distance(&self.position[i]);
                if o > 0.0 {
                    return Err(Error::InitialOverlap {
                        what: format!("particle {i} and wall {k}"),
                        overlap: o,
                    });
                }
            }
        }
        Ok(())
    }

    // Periodic boundaries.
    /// Makes axis `axis` (0, 1, 2 for x, y, z) periodic over [lo, hi): particles leaving
    /// through hi come back through lo, and pairs interact across the faces by the minimum
    /// image. Walls may close the other axes. Checked here: the bounds (`periodic.<axis>`);
    /// checked again at run time, with every particle and wall in place:
    /// [`Scene::check_periodic`].
    pub fn set_periodic(&mut self, axis: usize, lo: f64, hi: f64) -> Result<()> {
        self.periodic.set(axis, lo, hi)
    }
    /// The periodic box (no axis periodic by default).
    pub fn periodic(&self) -> &Periodic {
        &self.periodic
    }
    /// The periodic box against the particles and walls ([`Periodic::check`]): a box of at
    /// least two neighbour cells, every particle inside it, every wall perpendicular to the
    /// periodic axes.
    pub fn check_periodic(&self) -> Result<()> {
        if self.periodic.is_none() {
            return Ok(());
        }
        let r_max = self.radius.iter().copied().fold(0.0, f64::max);
        let normals = self.walls.iter().map(|w| w.normal.into_inner());
        self.periodic.check(&self.position, r_max, normals)
    }

    /// Parses a scene from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Scene> {
        let file: SceneFile = toml::from_str(text).map_err(|e| {
            // The parser quotes the offending line: a line of megabytes is cut.
            let lines: Vec<String> = e.to_string().lines().map(echo_str).collect();
            Error::SceneFile(lines.join("\n"))
        })?;
        file.into_scene()
    }

    /// Reads a scene file.
    pub fn from_toml_file(path: &std::path::Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Scene::from_toml_str(&text).map_err(|e| match e {
            Error::SceneFile(m) => Error::SceneFile(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// Serialises the scene to TOML; `from_toml_str` reads it back to an equal scene.
    pub fn to_toml_string(&self) -> String {
        let lib = crate::material::library();
        let file = SceneFile {
            allow_initial_overlap: self.allow_initial_overlap,
            run: self.run.clone(),
            periodic: file::PeriodicEntry::of(&self.periodic),
            materials: self
                .materials
                .iter()
                .filter(|m| !lib.contains(m))
                .cloned()
                .collect(),
            particles: (0..self.len())
                .map(|i| ParticleEntry {
                    position: self.position[i].into(),
                    velocity: self.velocity[i].into(),
                    radius: self.radius[i],
                    material: self.materials[self.material[i] as usize].name.clone(),
                    temperature: self.temperature[i],
                    angular_velocity: self
                        .angular_velocity
                        .get(i)
                        .filter(|w| **w != Vector3::zeros())
                        .map(|w| (*w).into()),
                })
                .collect(),
            walls: self
                .walls
                .iter()
                .enumerate()
                .map(|(k, w)| {
                    let (velocity, velocity_history) = match self.wall_motion(k) {
                        None | Some(WallMotion::Piston(_)) => (None, None),
                        Some(WallMotion::Velocity(v)) => (Some((*v).into()), None),
                        Some(m) => (None, Some(m.knots())),
                    };
                    // Pistons.
                    let piston = self.wall_motion(k).and_then(|m| m.piston());
                    let (force, force_history) = match piston {
                        None => (None, None),
                        Some(p) if p.constant_force() => {
                            let f = p.force_knots()[0];
                            (Some([f[1], f[2], f[3]]), None)
                        }
                        Some(p) => (None, Some(p.force_knots())),
                    };
                    WallEntry {
                        point: w.point.into(),
                        normal: w.normal.into_inner().into(),
                        friction: self.wall_friction(k),
                        temperature: self.wall_bath(k).map(|b| b.temperature),
                        conductivity: self.wall_bath(k).map(|b| b.conductivity),
                        velocity,
                        velocity_history,
                        mass: piston.map(|p| p.mass),
                        force,
                        force_history,
                    }
                })
                .collect(),
            pair_friction: self
                .pair_friction
                .iter()
                .map(|&(a, b, mu)| PairFrictionEntry {
                    materials: [a, b].map(|m| self.materials[m as usize].name.clone()),
                    friction: mu,
                })
                .collect(),
            scene: file::SceneSection {
                gravity: self.gravity.map(|g| g.into()),
                initial_state: (self.initial_state != InitialState::Cold)
                    .then(|| self.initial_state.name().to_string()),
                conduction: self.conduction,
            },
        };
        toml::to_string(&file).expect("a validated scene always serialises")
    }
}

/// Rest volume of a sphere, 4/3 π r³.
#[inline]
pub fn rest_volume(r: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r * r * r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_round_trip() {
        let mut s = Scene::paper();
        s.add_wall([0.0, 0.0, -1.0], [0.0, 0.0, 2.0]).unwrap();
        let text = s.to_toml_string();
        assert!(!text.contains("gravity") && !text.contains("velocity_history"));
        assert_eq!(s, Scene::from_toml_str(&text).unwrap());
        s.set_gravity([0.0, 0.0, -9.81]).unwrap();
        s.add_wall([0.0, 0.0, 1.0], [0.0, 0.0, -1.0]).unwrap();
        s.add_wall([0.0, 1.0, 0.0], [0.0, -1.0, 0.0]).unwrap();
        s.set_wall_velocity(1, [0.0, 0.0, -0.5]).unwrap();
        s.set_wall_velocity_history(2, &[[0.0, 0.0, 0.0, 0.0], [1e-6, 0.0, -1.0, 0.0]])
            .unwrap();
        let text = s.to_toml_string();
        let back = Scene::from_toml_str(&text).unwrap();
        assert_eq!(s, back);
    }

    #[test]
    fn unknown_key_is_named() {
        let e = Scene::from_toml_str(
            "[[particles]]\nposition=[0,0,0]\nradius=1.0\nmaterial='steel-4340'\nradis=2\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("radis"), "{e}");
    }

    #[test]
    fn bad_radius_is_named() {
        let e = Scene::from_toml_str(
            "[[particles]]\nposition=[0,0,0]\nradius=-1.0\nmaterial='steel-4340'\n",
        )
        .unwrap_err();
        assert!(e.to_string().contains("particles[0].radius"), "{e}");
    }
}
