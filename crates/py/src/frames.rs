//! Recorded frames as numpy arrays: the arrays of the dict that `run` returns and that
//! `read_mcap` returns for a logged run, so the two read back alike.

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use thermodem_core::Recorder;

/// Puts the recorded frames into `d` as numpy arrays that take over the recorder's buffers.
pub(crate) fn frames_into(py: Python<'_>, d: &Bound<'_, PyDict>, rec: Recorder) -> PyResult<()> {
    let (t, n) = (rec.frames(), rec.n);
    let shape_err = |e: numpy::ndarray::ShapeError| {
        pyo3::exceptions::PyRuntimeError::new_err(format!("recorder arrays: {e}"))
    };
    let vec3 = |v: Vec<f64>| Array3::from_shape_vec((t, n, 3), v).map_err(shape_err);
    let per = |v: Vec<f64>| Array2::from_shape_vec((t, n), v).map_err(shape_err);
    d.set_item("time", Array1::from(rec.time).into_pyarray(py))?;
    let steps: Vec<i64> = rec.step.iter().map(|&s| s as i64).collect();
    d.set_item("step", Array1::from(steps).into_pyarray(py))?;
    d.set_item("position", vec3(rec.position)?.into_pyarray(py))?;
    d.set_item("velocity", vec3(rec.velocity)?.into_pyarray(py))?;
    d.set_item("density", per(rec.density)?.into_pyarray(py))?;
    d.set_item("pressure", per(rec.pressure)?.into_pyarray(py))?;
    d.set_item(
        "internal_energy",
        per(rec.internal_energy)?.into_pyarray(py),
    )?;
    d.set_item("temperature", per(rec.temperature)?.into_pyarray(py))?;
    // Entropy relative to the reference state [J/K] (zero without dissipation).
    d.set_item("entropy", per(rec.entropy)?.into_pyarray(py))?;
    d.set_item(
        "kinetic_energy",
        Array1::from(rec.kinetic_energy).into_pyarray(py),
    )?;
    d.set_item(
        "internal_energy_total",
        Array1::from(rec.internal_energy_total).into_pyarray(py),
    )?;
    d.set_item(
        "total_energy",
        Array1::from(rec.total_energy).into_pyarray(py),
    )?;
    // Periodic boundaries: the image counters, only for a periodic run.
    if !rec.image.is_empty() {
        let image = Array3::from_shape_vec((t, n, 3), rec.image).map_err(shape_err)?;
        d.set_item("image", image.into_pyarray(py))?;
    }
    // Walls: the force each wall feels and its position, (T, n_walls, 3); the
    // potential energy and the walls' work, (T,).
    let walls = |v: Vec<f64>| Array3::from_shape_vec((t, rec.n_walls, 3), v).map_err(shape_err);
    d.set_item("wall_force", walls(rec.wall_force)?.into_pyarray(py))?;
    d.set_item("wall_position", walls(rec.wall_position)?.into_pyarray(py))?;
    for (name, v) in [
        ("potential_energy", rec.potential_energy),
        ("wall_work", rec.wall_work),
    ] {
        let v = if v.len() == t { v } else { vec![0.0; t] };
        d.set_item(name, Array1::from(v).into_pyarray(py))?;
    }
    // Rotation, only for a run that has it (`thermodem.Run` fills in zeros otherwise); a
    // log read back has ω and orientations (`/particles`) without the energies.
    if !rec.angular_velocity.is_empty() {
        let quat = Array3::from_shape_vec((t, n, 4), rec.orientation).map_err(shape_err)?;
        d.set_item(
            "angular_velocity",
            vec3(rec.angular_velocity)?.into_pyarray(py),
        )?;
        d.set_item("orientation", quat.into_pyarray(py))?;
    }
    if !rec.rotational_energy.is_empty() {
        for (name, v) in [
            ("rotational_energy", rec.rotational_energy),
            ("tangential_energy", rec.tangential_energy),
            ("frictional_heat", rec.frictional_heat),
        ] {
            d.set_item(name, Array1::from(v).into_pyarray(py))?;
        }
    }
    Ok(())
}

/// The recorded frames of a run from `run` or `resume`, made numpy arrays (`frames_into`)
/// when `get` first asks for one: `thermodem.Run` asks when an array is first used, so that a
/// call whose arrays are never read does not pay for them.
#[pyclass(module = "thermodem._core", name = "_Frames")]
pub(crate) struct PyFrames {
    rec: Option<Recorder>,
    arrays: Option<Py<PyDict>>,
}

impl PyFrames {
    pub(crate) fn new(rec: Recorder) -> Self {
        PyFrames {
            rec: Some(rec),
            arrays: None,
        }
    }
}

#[pymethods]
impl PyFrames {
    /// The array `name` (a key of the dict `read_mcap` returns), or None when the run has
    /// none of that name.
    fn get<'py>(&mut self, py: Python<'py>, name: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
        if self.arrays.is_none() {
            let d = PyDict::new(py);
            frames_into(py, &d, self.rec.take().unwrap_or_default())?;
            self.arrays = Some(d.unbind());
        }
        let d = self.arrays.as_ref().expect("made above").bind(py);
        d.get_item(name)
    }
}
