//! The exception hierarchy and the mapping from the core's [`Error`] onto it.
//!
//! ```text
//! ThermodemError(Exception)
//! ├── SceneError(ThermodemError, ValueError)         bad input: scene, material, settings, files
//! ├── NumericalError(ThermodemError, RuntimeError)   a run that went unstable
//! │   └── EosRangeError(NumericalError)              compression past the EOS's range
//! ├── FileError(ThermodemError, OSError)             reading or writing a file failed
//! └── MeltError(ThermodemError, RuntimeError)        a particle melted (on_melt = "stop")
//! ```
//! An interrupted run raises `KeyboardInterrupt` (or whatever the SIGINT handler raised).
//!
//! The classes need two bases each, which `create_exception!` cannot express, so they are
//! defined once in a few lines of Python ([`CLASSES`]) and kept in a [`PyOnceLock`].

use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyModule, PyType};
use thermodem_core::{Error, ErrorKind};

/// The exception classes of the module.
pub struct Exceptions {
    pub base: Py<PyType>,
    pub scene: Py<PyType>,
    pub numerical: Py<PyType>,
    pub eos_range: Py<PyType>,
    pub file: Py<PyType>,
    pub melt: Py<PyType>,
    pub melt_warning: Py<PyType>,
}

static EXCEPTIONS: PyOnceLock<Exceptions> = PyOnceLock::new();

/// The hierarchy, in Python: multiple bases and `FileError.__str__` are plain Python there.
const CLASSES: &std::ffi::CStr = cr#"
class ThermodemError(Exception):
    """Base class of every error thermodem raises."""


class SceneError(ThermodemError, ValueError):
    """Bad input: a scene, material, run setting or scene file. The message names the field
    and the value; `field` and `value` hold them when the error is about one field."""


class NumericalError(ThermodemError, RuntimeError):
    """A run that went unstable: a non-finite value, an energy error past the tolerance, or a
    step that would move a particle by more than its radius. `particle`, `time` and
    `quantity` say where, when and what."""


class EosRangeError(NumericalError):
    """Compression past the equation of state's physical range (or a contact volume
    compressed to zero)."""


class FileError(ThermodemError, OSError):
    """Reading or writing a file failed: FileError(errno, strerror, filename)."""

    def __str__(self):
        if self.errno is None and self.strerror is not None and self.filename is not None:
            return f"{self.filename}: {self.strerror}"
        return super().__str__()


class MeltError(ThermodemError, RuntimeError):
    """A particle's temperature passed its material's melting curve in a run with
    on_melt = "stop". `particle`, `time`, `temperature` and `melting_temperature` [K] say
    which, when and how far."""


class MeltWarning(UserWarning):
    """A particle's temperature passed its material's melting curve (on_melt = "warn"):
    the model melts nothing, so its solid EOS no longer describes that particle."""


for _c in (ThermodemError, SceneError, NumericalError, EosRangeError, FileError, MeltError,
           MeltWarning):
    _c.__module__ = "thermodem"
"#;

/// The exception classes, created on first use.
pub fn exceptions(py: Python<'_>) -> PyResult<&Exceptions> {
    EXCEPTIONS.get_or_try_init(py, || {
        let m = PyModule::from_code(py, CLASSES, c"thermodem/_errors.py", c"thermodem._errors")?;
        let get =
            |n: &str| -> PyResult<Py<PyType>> { Ok(m.getattr(n)?.cast_into::<PyType>()?.unbind()) };
        Ok(Exceptions {
            base: get("ThermodemError")?,
            scene: get("SceneError")?,
            numerical: get("NumericalError")?,
            eos_range: get("EosRangeError")?,
            file: get("FileError")?,
            melt: get("MeltError")?,
            melt_warning: get("MeltWarning")?,
        })
    })
}

/// Splits an `std::io::Error` message "No such file (os error 2)" into (errno, text).
fn split_errno(message: &str) -> (Option<i32>, &str) {
    if let Some(open) = message.rfind(" (os error ") {
        let tail = &message[open + " (os error ".len()..];
        if let Some(num) = tail.strip_suffix(')') {
            if let Ok(n) = num.parse() {
                return (Some(n), &message[..open]);
            }
        }
    }
    (None, message)
}

/// Converts a core error to the Python exception of its kind, with the details as attributes.
pub fn to_pyerr(py: Python<'_>, e: Error) -> PyErr {
    match build(py, &e) {
        Ok(err) => err,
        Err(failed) => failed,
    }
}

fn build(py: Python<'_>, e: &Error) -> PyResult<PyErr> {
    let ex = exceptions(py)?;
    let msg = e.to_string();
    let ty = match e.kind() {
        ErrorKind::Scene => &ex.scene,
        ErrorKind::EosRange => &ex.eos_range,
        ErrorKind::Numerical => &ex.numerical,
        ErrorKind::Interrupted => return Ok(PyKeyboardInterrupt::new_err(msg)),
        ErrorKind::Melt => &ex.melt,
        ErrorKind::Io => {
            // OSError(errno, strerror, filename): `errno` and `filename` as Python's own.
            if let Error::Io { path, message } = e {
                let (errno, text) = split_errno(message);
                let obj = ex.file.bind(py).call1((errno, text, path))?;
                return Ok(PyErr::from_value(obj));
            }
            &ex.file
        }
    };
    let obj = ty.bind(py).call1((msg,))?;
    match e {
        Error::Invalid { field, value, .. } => {
            obj.setattr("field", field)?;
            obj.setattr("value", value)?;
        }
        Error::UnknownMaterial { name, .. } => {
            obj.setattr("field", "material")?;
            obj.setattr("value", name)?;
        }
        Error::EosRange {
            particle,
            time,
            density,
            ..
        } => {
            obj.setattr("particle", particle)?;
            obj.setattr("time", time)?;
            obj.setattr("density", density)?;
            obj.setattr("quantity", "density")?;
        }
        Error::VolumeCollapse { particle, time, .. } => {
            obj.setattr("particle", particle)?;
            obj.setattr("time", time)?;
            obj.setattr("quantity", "volume")?;
        }
        Error::NonFinite {
            particle,
            time,
            quantity,
            ..
        } => {
            obj.setattr("particle", particle)?;
            obj.setattr("time", time)?;
            obj.setattr("quantity", quantity)?;
        }
        // Every NumericalError names the particle, the time and the quantity at fault.
        Error::EnergyDrift { particle, time, .. } => {
            obj.setattr("particle", particle)?;
            obj.setattr("time", time)?;
            obj.setattr("quantity", "energy")?;
        }
        Error::StepTooLong { particle, time, .. } => {
            obj.setattr("particle", particle)?;
            obj.setattr("time", time)?;
            obj.setattr("quantity", "displacement")?;
        }
        Error::HeatCapacityTooSmall {
            particle,
            time,
            quantity,
            ..
        } => {
            obj.setattr("particle", particle)?;
            obj.setattr("time", time)?;
            obj.setattr("quantity", quantity)?;
        }
        Error::Melted {
            particle,
            time,
            temperature,
            melting_temperature,
            ..
        } => {
            obj.setattr("particle", particle)?;
            obj.setattr("time", time)?;
            obj.setattr("quantity", "temperature")?;
            obj.setattr("temperature", temperature)?;
            obj.setattr("melting_temperature", melting_temperature)?;
        }
        // A SceneError: the field to change, and the particle whose start is refused.
        Error::BelowAbsoluteZero { particle, .. } => {
            obj.setattr("field", "scene.initial_state")?;
            obj.setattr("value", "cold")?;
            obj.setattr("particle", particle)?;
        }
        Error::StepBudget { time, .. } => {
            obj.setattr("particle", py.None())?;
            obj.setattr("time", time)?;
            obj.setattr("quantity", "max_steps")?;
        }
        _ => {}
    }
    Ok(PyErr::from_value(obj))
}

/// A [`SceneError`](Exceptions::scene) about `field` = `value`, raised by the bindings' own checks.
pub fn scene_error(
    py: Python<'_>,
    field: &str,
    value: impl std::fmt::Display,
    reason: &str,
) -> PyErr {
    // Echoed as the core echoes values: a long float in shortest round-trip form, long text
    // capped (`thermodem_core::error::Echo`).
    let shown = value.to_string();
    let shown = match shown.parse::<f64>() {
        Ok(x) if shown.len() > 24 => thermodem_core::error::echo_f64(x),
        _ => shown,
    };
    to_pyerr(py, Error::invalid(field, shown, reason))
}
