//! `thermodem.RunSettings`: how to run a scene, as one immutable value.
//!
//! `thermodem.simulate(scene, **keywords)` starts from the scene's stored settings and applies
//! its keywords through [`PyRunSettings::replace`]. A new setting of the core is exposed by one
//! arm in [`apply`], one getter, and one keyword in the Python `simulate` signature.

use crate::convert::{float, to_py, type_name};
use crate::errors::{scene_error, to_pyerr};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyInt, PyTuple};
use thermodem_core::{RunSettings, StepperKind};

/// Names accepted by [`apply`], in documentation order.
pub const KEYS: [&str; 5] = ["stepper", "dt", "t_end", "record_every", "energy_tolerance"];

/// Run settings: stepper, step size, end time, recording interval, energy tolerance (SI units).
#[pyclass(module = "thermodem", name = "RunSettings", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyRunSettings {
    pub inner: RunSettings,
}

fn optional_float(v: &Bound<'_, PyAny>, field: &str) -> PyResult<Option<f64>> {
    if v.is_none() {
        Ok(None)
    } else {
        float(v, field).map(Some)
    }
}

/// Applies keyword changes to `s` and validates the result, naming the offending setting.
pub fn apply(
    py: Python<'_>,
    s: &mut RunSettings,
    changes: Option<&Bound<'_, PyDict>>,
) -> PyResult<()> {
    if let Some(ch) = changes {
        for (k, v) in ch.iter() {
            let key: String = k.extract()?;
            match key.as_str() {
                "stepper" => {
                    let name: String = v.extract().map_err(|_| {
                        PyTypeError::new_err(format!(
                            "stepper: expected a str, got {}",
                            type_name(&v)
                        ))
                    })?;
                    s.stepper = name.parse::<StepperKind>().map_err(|e| to_pyerr(py, e))?;
                }
                "dt" => s.dt = optional_float(&v, "dt")?,
                "t_end" => s.t_end = float(&v, "t_end")?,
                "record_every" => {
                    if !v.is_instance_of::<PyInt>() {
                        return Err(PyTypeError::new_err(format!(
                            "record_every: expected an int, got {}",
                            type_name(&v)
                        )));
                    }
                    let n: i128 = v.extract()?;
                    if !(1..=u64::MAX as i128).contains(&n) {
                        return Err(scene_error(py, "record_every", n, "must be >= 1"));
                    }
                    s.record_every = n as u64;
                }
                "energy_tolerance" => s.energy_tolerance = optional_float(&v, "energy_tolerance")?,
                other => {
                    return Err(PyTypeError::new_err(format!(
                        "unknown run setting {other:?} (settings: {})",
                        KEYS.join(", ")
                    )))
                }
            }
        }
    }
    s.validate().map_err(|e| to_pyerr(py, e))
}

#[pymethods]
impl PyRunSettings {
    /// Settings from keywords (`stepper`, `dt`, `t_end`, `record_every`, `energy_tolerance`);
    /// the rest take the core's defaults.
    #[new]
    #[pyo3(signature = (**settings))]
    fn new(py: Python<'_>, settings: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut inner = RunSettings::default();
        apply(py, &mut inner, settings)?;
        Ok(PyRunSettings { inner })
    }

    /// A copy with the given settings changed (`dt=None` selects the automatic step).
    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut inner = self.inner.clone();
        apply(py, &mut inner, changes)?;
        Ok(PyRunSettings { inner })
    }

    /// The time stepper's name (see `thermodem.steppers()`).
    #[getter]
    fn stepper(&self) -> &'static str {
        self.inner.stepper.name()
    }
    /// Step size [s]; None = chosen from the scene (`thermodem.auto_dt`).
    #[getter]
    fn dt(&self) -> Option<f64> {
        self.inner.dt
    }
    /// End time [s].
    #[getter]
    fn t_end(&self) -> f64 {
        self.inner.t_end
    }
    /// A frame is recorded every this many steps, plus the first and the last state.
    #[getter]
    fn record_every(&self) -> u64 {
        self.inner.record_every
    }
    /// A run stops with NumericalError when |E - E0|/E0 exceeds this; None disables the check.
    #[getter]
    fn energy_tolerance(&self) -> Option<f64> {
        self.inner.energy_tolerance
    }

    /// The settings as a dict (the constructor's keywords).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = to_py(py, &self.inner)?.cast_into::<PyDict>()?;
        // The file form omits unset optionals; the dict names every setting.
        for k in ["dt", "energy_tolerance"] {
            if !d.contains(k)? {
                d.set_item(k, py.None())?;
            }
        }
        Ok(d)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let d = self.to_dict(py)?;
        let mut parts = Vec::new();
        for k in KEYS {
            if let Some(v) = d.get_item(k)? {
                parts.push(format!("{k}={}", v.repr()?));
            }
        }
        Ok(format!("RunSettings({})", parts.join(", ")))
    }

    /// Pickle support: `RunSettings(**to_dict())`.
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        Ok((PyTuple::empty(py), self.to_dict(py)?))
    }
}
