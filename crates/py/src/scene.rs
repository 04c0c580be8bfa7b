//! `thermodem.Scene`: materials, particles, walls and the default run settings.

use crate::convert::{per_particle, vec3, vectors};
use crate::errors::to_pyerr;
use crate::material::PyMaterial;
use crate::settings::PyRunSettings;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyRange, PyString, PyTuple};
use std::path::PathBuf;
use thermodem_core::scene::DEFAULT_TEMPERATURE;
use thermodem_core::{Error, Material, Scene};

/// A scene: particles (spheres), walls and default run settings. SI units throughout.
#[pyclass(module = "thermodem", name = "Scene", eq)]
#[derive(Clone, PartialEq)]
pub struct PyScene {
    pub inner: Scene,
}

/// A material given as a `Material` or by library name.
pub(crate) fn material_arg(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    field: &str,
) -> PyResult<Material> {
    if let Ok(m) = obj.cast::<PyMaterial>() {
        return Ok(m.get().inner.clone());
    }
    if let Ok(s) = obj.cast::<PyString>() {
        // `to_cow`, not `to_str`: the limited API (abi3) before 3.10 has no borrowed UTF-8 view.
        let name = s.to_cow()?;
        return Material::named(&name).map_err(|e| match e {
            Error::UnknownMaterial { name, known } => to_pyerr(
                py,
                Error::invalid(
                    field,
                    format!("{name:?}"),
                    format!("unknown material (nearest library names: {known})"),
                ),
            ),
            other => to_pyerr(py, other),
        });
    }
    Err(PyTypeError::new_err(format!(
        "{field}: expected a thermodem.Material or a material name, got {}",
        crate::convert::type_name(obj)
    )))
}

fn to_array2(rows: impl ExactSizeIterator<Item = [f64; 3]>) -> Array2<f64> {
    let n = rows.len();
    let flat: Vec<f64> = rows.flat_map(|r| r.into_iter()).collect();
    Array2::from_shape_vec((n, 3), flat).expect("n rows of 3")
}

#[pymethods]
impl PyScene {
    /// An empty scene with the default run settings.
    #[new]
    fn new() -> Self {
        PyScene {
            inner: Scene::new(),
        }
    }

    /// The paper's example (Son et al., Table I): two 4340-steel spheres, r = 2 cm, centres
    /// 4.5 cm apart, meeting at ±250 m/s; RK4 at dt = 1 ns for 25 μs, a frame every 10 steps.
    #[staticmethod]
    fn paper() -> Self {
        PyScene {
            inner: Scene::paper(),
        }
    }

    /// Reads a scene file (TOML). Unknown keys and wrong types are errors naming the key.
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        Scene::from_toml_file(&path)
            .map(|inner| PyScene { inner })
            .map_err(|e| to_pyerr(py, e))
    }

    /// Parses a scene from TOML text.
    #[staticmethod]
    fn from_toml_str(py: Python<'_>, text: &str) -> PyResult<Self> {
        Scene::from_toml_str(text)
            .map(|inner| PyScene { inner })
            .map_err(|e| to_pyerr(py, e))
    }

    /// The scene as TOML text; also written to `path` when one is given.
    #[pyo3(signature = (path = None))]
    fn to_toml(&self, py: Python<'_>, path: Option<PathBuf>) -> PyResult<String> {
        let text = self.inner.to_toml_string();
        if let Some(p) = path {
            std::fs::write(&p, &text).map_err(|e| {
                to_pyerr(
                    py,
                    Error::Io {
                        path: p.display().to_string(),
                        message: e.to_string(),
                    },
                )
            })?;
        }
        Ok(text)
    }

    /// Adds one sphere; returns its index. `temperature` is its reference temperature T0 [K].
    #[pyo3(signature = (position, velocity, radius, material, temperature = None))]
    fn add_particle(
        &mut self,
        py: Python<'_>,
        position: &Bound<'_, PyAny>,
        velocity: &Bound<'_, PyAny>,
        radius: &Bound<'_, PyAny>,
        material: &Bound<'_, PyAny>,
        temperature: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<usize> {
        let i = self.inner.len();
        let f = |name: &str| format!("particles[{i}].{name}");
        let pos = vec3(py, position, &f("position"))?;
        let vel = vec3(py, velocity, &f("velocity"))?;
        let r = crate::convert::float(radius, &f("radius"))?;
        let t = match temperature {
            Some(t) => crate::convert::float(t, &f("temperature"))?,
            None => DEFAULT_TEMPERATURE,
        };
        let m = material_arg(py, material, &f("material"))?;
        self.inner
            .add_particle(pos, vel, r, &m, t)
            .map_err(|e| to_pyerr(py, e))
    }

    /// Adds N spheres of one material from arrays: positions (N, 3) [m], velocities (N, 3)
    /// [m/s] (default at rest), radii (N,) or one radius [m], temperatures (N,) or one [K].
    /// All or none are added; returns the range of the new indices.
    #[pyo3(signature = (positions, velocities = None, *, radii, material, temperatures = None))]
    fn add_particles<'py>(
        &mut self,
        py: Python<'py>,
        positions: &Bound<'py, PyAny>,
        velocities: Option<&Bound<'py, PyAny>>,
        radii: &Bound<'py, PyAny>,
        material: &Bound<'py, PyAny>,
        temperatures: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyRange>> {
        let pos = vectors(py, positions, "positions", None)?;
        let n = pos.len();
        let vel = match velocities {
            Some(v) => vectors(py, v, "velocities", Some(n))?,
            None => vec![[0.0; 3]; n],
        };
        let r = per_particle(py, radii, "radii", n)?;
        let t = match temperatures {
            Some(t) => per_particle(py, t, "temperatures", n)?,
            None => vec![DEFAULT_TEMPERATURE; n],
        };
        let m = material_arg(py, material, "material")?;
        let start = self.inner.len();
        let mut s = self.inner.clone();
        for k in 0..n {
            s.add_particle(pos[k], vel[k], r[k], &m, t[k])
                .map_err(|e| to_pyerr(py, e))?;
        }
        self.inner = s;
        PyRange::new(py, start as isize, (start + n) as isize)
    }

    /// Adds a rigid planar wall through `point` with inward `normal` (any non-zero length).
    fn add_wall(
        &mut self,
        py: Python<'_>,
        point: &Bound<'_, PyAny>,
        normal: &Bound<'_, PyAny>,
    ) -> PyResult<usize> {
        let k = self.inner.walls().len();
        let p = vec3(py, point, &format!("walls[{k}].point"))?;
        let n = vec3(py, normal, &format!("walls[{k}].normal"))?;
        self.inner.add_wall(p, n).map_err(|e| to_pyerr(py, e))
    }

    /// Sets the initial angular velocity ω [rad/s] of particle `i`.
    fn set_angular_velocity(
        &mut self,
        py: Python<'_>,
        i: usize,
        omega: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let w = vec3(py, omega, &format!("particles[{i}].angular_velocity"))?;
        self.inner
            .set_angular_velocity(i, w)
            .map_err(|e| to_pyerr(py, e))
    }

    /// Sets the Coulomb friction coefficient of wall `w` (0, frictionless, by default).
    fn set_wall_friction(&mut self, py: Python<'_>, w: usize, friction: f64) -> PyResult<()> {
        self.inner
            .set_wall_friction(w, friction)
            .map_err(|e| to_pyerr(py, e))
    }

    /// Switches heat conduction through contacts on or off (`docs/MODEL.md` §Conduction).
    fn set_conduction(&mut self, on: bool) {
        self.inner.set_conduction(on);
    }

    /// Whether heat flows through the contacts.
    #[getter]
    fn conduction(&self) -> bool {
        self.inner.conduction()
    }

    /// Holds wall `w` at `temperature` [K] with thermal conductivity `conductivity`
    /// [W/(m K)] (inf, the default: an isothermal wall). A wall without one is adiabatic.
    #[pyo3(signature = (w, temperature, conductivity = f64::INFINITY))]
    fn set_wall_temperature(
        &mut self,
        py: Python<'_>,
        w: usize,
        temperature: f64,
        conductivity: f64,
    ) -> PyResult<()> {
        self.inner
            .set_wall_temperature(w, temperature, conductivity)
            .map_err(|e| to_pyerr(py, e))
    }

    // Gravity and moving walls.
    /// Sets a uniform gravity g [m/s²] (`[0, 0, 0]` removes it).
    fn set_gravity(&mut self, py: Python<'_>, g: &Bound<'_, PyAny>) -> PyResult<()> {
        let g = vec3(py, g, "scene.gravity")?;
        self.inner.set_gravity(g).map_err(|e| to_pyerr(py, e))
    }

    /// The gravity g [m/s²], or None.
    #[getter]
    fn gravity(&self) -> Option<(f64, f64, f64)> {
        self.inner.gravity().map(|g| (g.x, g.y, g.z))
    }

    /// Sets the particles' internal energy at t = 0: "cold" (U = 0, the default) or
    /// "isentrope" (a pre-compressed particle starts on its reference isentrope).
    fn set_initial_state(&mut self, py: Python<'_>, state: &str) -> PyResult<()> {
        let state =
            thermodem_core::scene::InitialState::from_name(state).map_err(|e| to_pyerr(py, e))?;
        self.inner.set_initial_state(state);
        Ok(())
    }

    /// The particles' internal energy at t = 0: "cold" or "isentrope".
    #[getter]
    fn initial_state(&self) -> &'static str {
        self.inner.initial_state().name()
    }

    /// Moves wall `w` at a constant velocity [m/s].
    fn set_wall_velocity(
        &mut self,
        py: Python<'_>,
        w: usize,
        velocity: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let v = vec3(py, velocity, &format!("walls[{w}].velocity"))?;
        self.inner
            .set_wall_velocity(w, v)
            .map_err(|e| to_pyerr(py, e))
    }

    /// Moves wall `w` with a piecewise-linear velocity history, rows [t, vx, vy, vz] with
    /// increasing t.
    fn set_wall_velocity_history(
        &mut self,
        py: Python<'_>,
        w: usize,
        history: Vec<[f64; 4]>,
    ) -> PyResult<()> {
        self.inner
            .set_wall_velocity_history(w, &history)
            .map_err(|e| to_pyerr(py, e))
    }

    // Pistons.
    /// Makes wall `w` a piston of mass `mass` [kg] under a constant external force `force`
    /// [N] (plus the scene's gravity), starting at rest.
    fn set_wall_piston(
        &mut self,
        py: Python<'_>,
        w: usize,
        mass: f64,
        force: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let f = vec3(py, force, &format!("walls[{w}].force"))?;
        self.inner
            .set_wall_piston(w, mass, f)
            .map_err(|e| to_pyerr(py, e))
    }

    /// Makes wall `w` a piston of mass `mass` [kg] under a piecewise-linear force history,
    /// rows [t, Fx, Fy, Fz] with increasing t.
    fn set_wall_piston_history(
        &mut self,
        py: Python<'_>,
        w: usize,
        mass: f64,
        history: Vec<[f64; 4]>,
    ) -> PyResult<()> {
        self.inner
            .set_wall_piston_history(w, mass, &history)
            .map_err(|e| to_pyerr(py, e))
    }

    /// Sets the Coulomb coefficient between two materials, in place of the smaller of their
    /// own coefficients.
    fn set_pair_friction(
        &mut self,
        py: Python<'_>,
        a: &PyMaterial,
        b: &PyMaterial,
        friction: f64,
    ) -> PyResult<()> {
        self.inner
            .set_pair_friction(&a.inner, &b.inner, friction)
            .map_err(|e| to_pyerr(py, e))
    }

    // Periodic boundaries.
    /// Makes `axis` (0, 1, 2 or "x", "y", "z") periodic over [lo, hi).
    fn set_periodic(
        &mut self,
        py: Python<'_>,
        axis: &Bound<'_, PyAny>,
        lo: f64,
        hi: f64,
    ) -> PyResult<()> {
        let a = match axis.extract::<String>() {
            Ok(name) => thermodem_core::periodic::Periodic::axis_of("periodic.axis", &name),
            Err(_) => Ok(axis.extract::<usize>().map_err(|_| {
                to_pyerr(
                    py,
                    thermodem_core::Error::invalid(
                        "periodic.axis",
                        axis.to_string(),
                        "must be 0, 1, 2 or \"x\", \"y\", \"z\"",
                    ),
                )
            })?),
        }
        .map_err(|e| to_pyerr(py, e))?;
        self.inner
            .set_periodic(a, lo, hi)
            .map_err(|e| to_pyerr(py, e))
    }

    /// The periodic axes: {"x": (lo, hi), ...}, empty when none is periodic.
    #[getter]
    fn periodic<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let d = pyo3::types::PyDict::new(py);
        for (a, b) in self.inner.periodic().axes.iter().enumerate() {
            if let Some(b) = b {
                d.set_item(thermodem_core::periodic::AXES[a], *b)?;
            }
        }
        Ok(d)
    }

    /// Adds the six walls of the axis-aligned box [lo, hi], normals pointing inwards.
    fn add_box(
        &mut self,
        py: Python<'_>,
        lo: &Bound<'_, PyAny>,
        hi: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let lo = vec3(py, lo, "box.lo")?;
        let hi = vec3(py, hi, "box.hi")?;
        let mut s = self.inner.clone();
        s.add_box(lo, hi).map_err(|e| to_pyerr(py, e))?;
        self.inner = s;
        Ok(())
    }

    /// The step `simulate(scene, dt=None)` takes: t_c/2000 with t_c = π r/(3 c) the shortest
    /// linearised contact half-period, and no particle moving more than 1e-4 r per step.
    fn auto_dt(&self) -> f64 {
        thermodem_core::auto_dt(&self.inner)
    }

    /// A copy of the scene.
    fn copy(&self) -> Self {
        self.clone()
    }
    fn __copy__(&self) -> Self {
        self.clone()
    }
    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }
    /// Pickle support: the scene travels as its TOML text.
    fn __getstate__(&self) -> String {
        self.inner.to_toml_string()
    }
    fn __setstate__(&mut self, py: Python<'_>, state: &str) -> PyResult<()> {
        self.inner = Scene::from_toml_str(state).map_err(|e| to_pyerr(py, e))?;
        Ok(())
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        let names: Vec<&str> = self
            .inner
            .materials()
            .iter()
            .map(|m| m.name.as_str())
            .collect();
        format!(
            "Scene({} particles, {} walls, materials {:?}, stepper={}, dt={}, t_end={:e})",
            self.inner.len(),
            self.inner.walls().len(),
            names,
            self.inner.run.stepper,
            self.inner
                .run
                .dt
                .map_or("auto".to_string(), |d| format!("{d:e}")),
            self.inner.run.t_end
        )
    }

    /// Number of particles.
    #[getter]
    fn n_particles(&self) -> usize {
        self.inner.len()
    }
    /// Initial positions, (N, 3) [m] (a copy).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_array2(self.inner.positions().iter().map(|v| [v.x, v.y, v.z])).into_pyarray(py)
    }
    /// Initial velocities, (N, 3) [m/s] (a copy).
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        to_array2(self.inner.velocities().iter().map(|v| [v.x, v.y, v.z])).into_pyarray(py)
    }
    /// Radii, (N,) [m].
    #[getter]
    fn radii<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.inner.radii().to_vec()).into_pyarray(py)
    }
    /// Reference temperatures T0, (N,) [K].
    #[getter]
    fn temperatures<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.inner.temperatures().to_vec()).into_pyarray(py)
    }
    /// Masses rho0 V0, (N,) [kg].
    #[getter]
    fn masses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let m: Vec<f64> = (0..self.inner.len()).map(|i| self.inner.mass(i)).collect();
        Array1::from(m).into_pyarray(py)
    }
    /// Index into `materials` of each particle, (N,).
    #[getter]
    fn material_indices<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        Array1::from(self.inner.material_indices().to_vec()).into_pyarray(py)
    }
    /// The materials the particles use.
    #[getter]
    fn materials(&self) -> Vec<PyMaterial> {
        self.inner
            .materials()
            .iter()
            .map(|m| PyMaterial { inner: m.clone() })
            .collect()
    }
    /// The walls as (point, unit inward normal) pairs.
    #[getter]
    fn walls<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyTuple>>> {
        self.inner
            .walls()
            .iter()
            .map(|w| {
                let p = (w.point.x, w.point.y, w.point.z);
                let n = (w.normal.x, w.normal.y, w.normal.z);
                PyTuple::new(py, [p, n])
            })
            .collect()
    }
    /// Whether particles may overlap at t = 0 (start pre-compressed).
    #[getter]
    fn allow_initial_overlap(&self) -> bool {
        self.inner.allow_initial_overlap
    }
    #[setter]
    fn set_allow_initial_overlap(&mut self, v: bool) {
        self.inner.allow_initial_overlap = v;
    }
    /// The run settings stored with the scene; `simulate`'s keywords override them.
    #[getter]
    fn run(&self) -> PyRunSettings {
        PyRunSettings {
            inner: self.inner.run.clone(),
        }
    }
    #[setter]
    fn set_run(&mut self, settings: &Bound<'_, PyAny>) -> PyResult<()> {
        let s = settings.cast::<PyRunSettings>().map_err(|_| {
            PyTypeError::new_err(format!(
                "run: expected a thermodem.RunSettings, got {}",
                crate::convert::type_name(settings)
            ))
        })?;
        self.inner.run = s.get().inner.clone();
        Ok(())
    }
}
