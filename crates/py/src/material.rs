//! `thermodem.Material`: EOS coefficients and heat capacity, SI units.

use crate::convert::{float, to_py};
use crate::errors::{scene_error, to_pyerr};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString, PyTuple};
use thermodem_core::Material;

/// A material: Steinberg's Mie–Grüneisen coefficients and the specific heat, in SI units.
#[pyclass(module = "thermodem", name = "Material", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyMaterial {
    pub inner: Material,
}

const FIELDS: [&str; 10] = [
    "name",
    "density",
    "sound_speed",
    "gamma0",
    "b",
    "s1",
    "s2",
    "s3",
    "specific_heat",
    "source",
];

fn set_field(m: &mut Material, key: &str, v: &Bound<'_, PyAny>) -> PyResult<()> {
    let name = |v: &Bound<'_, PyAny>, field: &str| -> PyResult<String> {
        v.cast::<PyString>()
            .map(|s| s.to_string())
            .map_err(|_| PyTypeError::new_err(format!("material {field}: expected a str")))
    };
    match key {
        "name" => m.name = name(v, "name")?,
        "density" => m.density = float(v, "density")?,
        "sound_speed" => m.sound_speed = float(v, "sound_speed")?,
        "gamma0" => m.gamma0 = float(v, "gamma0")?,
        "b" => m.b = float(v, "b")?,
        "s1" => m.s1 = float(v, "s1")?,
        "s2" => m.s2 = float(v, "s2")?,
        "s3" => m.s3 = float(v, "s3")?,
        "specific_heat" => m.specific_heat = float(v, "specific_heat")?,
        "source" => {
            m.source = if v.is_none() {
                None
            } else {
                Some(name(v, "source")?)
            }
        }
        other => {
            return Err(PyTypeError::new_err(format!(
                "Material has no field {other:?} (fields: {})",
                FIELDS.join(", ")
            )))
        }
    }
    Ok(())
}

#[pymethods]
impl PyMaterial {
    /// A material from its coefficients; every number is checked and a bad one is named.
    #[new]
    #[pyo3(signature = (*, name, density, sound_speed, gamma0, b, s1, s2 = 0.0, s3 = 0.0, specific_heat, source = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        name: String,
        density: f64,
        sound_speed: f64,
        gamma0: f64,
        b: f64,
        s1: f64,
        s2: f64,
        s3: f64,
        specific_heat: f64,
        source: Option<String>,
    ) -> PyResult<Self> {
        // Through serde, so that fields the core adds with a default need no change here.
        let fields = serde_json::json!({
            "name": name,
            "density": density,
            "sound_speed": sound_speed,
            "gamma0": gamma0,
            "b": b,
            "s1": s1,
            "s2": s2,
            "s3": s3,
            "specific_heat": specific_heat,
            "source": source,
        });
        let m: Material = serde_json::from_value(fields).map_err(|e| {
            // NaN and infinities have no JSON form: name the first such field.
            let bad = [
                ("density", density),
                ("sound_speed", sound_speed),
                ("gamma0", gamma0),
                ("b", b),
                ("s1", s1),
                ("s2", s2),
                ("s3", s3),
                ("specific_heat", specific_heat),
            ]
            .into_iter()
            .find(|(_, v)| !v.is_finite());
            match bad {
                Some((f, v)) => {
                    scene_error(py, &format!("material {name:?}: {f}"), v, "must be finite")
                }
                None => scene_error(py, "material", format!("{name:?}"), &e.to_string()),
            }
        })?;
        m.validate().map_err(|e| to_pyerr(py, e))?;
        Ok(PyMaterial { inner: m })
    }

    /// A material of the shipped library by name (see `thermodem.materials()`).
    #[staticmethod]
    fn named(py: Python<'_>, name: &str) -> PyResult<Self> {
        Material::named(name)
            .map(|inner| PyMaterial { inner })
            .map_err(|e| to_pyerr(py, e))
    }

    /// A copy with some fields changed, checked like the constructor.
    #[pyo3(signature = (**changes))]
    fn replace(&self, py: Python<'_>, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut m = self.inner.clone();
        if let Some(ch) = changes {
            for (k, v) in ch.iter() {
                set_field(&mut m, &k.extract::<String>()?, &v)?;
            }
        }
        m.validate().map_err(|e| to_pyerr(py, e))?;
        Ok(PyMaterial { inner: m })
    }

    /// The fields as a dict (the constructor's keywords).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let d = to_py(py, &self.inner)?;
        if !d.contains("source")? {
            d.set_item("source", py.None())?;
        }
        Ok(d)
    }

    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }
    /// Reference density rho0 [kg/m³].
    #[getter]
    fn density(&self) -> f64 {
        self.inner.density
    }
    /// Bulk sound speed c_s0 [m/s].
    #[getter]
    fn sound_speed(&self) -> f64 {
        self.inner.sound_speed
    }
    /// Grüneisen gamma γ0 [-].
    #[getter]
    fn gamma0(&self) -> f64 {
        self.inner.gamma0
    }
    /// Volume coefficient of gamma b [-].
    #[getter]
    fn b(&self) -> f64 {
        self.inner.b
    }
    /// Hugoniot slope S1 [-].
    #[getter]
    fn s1(&self) -> f64 {
        self.inner.s1
    }
    /// Hugoniot slope S2 [-].
    #[getter]
    fn s2(&self) -> f64 {
        self.inner.s2
    }
    /// Hugoniot slope S3 [-].
    #[getter]
    fn s3(&self) -> f64 {
        self.inner.s3
    }
    /// Specific heat c_p [J/(kg K)].
    #[getter]
    fn specific_heat(&self) -> f64 {
        self.inner.specific_heat
    }
    /// Where the numbers come from.
    #[getter]
    fn source(&self) -> Option<&str> {
        self.inner.source.as_deref()
    }
    /// Bulk modulus rho0 c² [Pa].
    #[getter]
    fn bulk_modulus(&self) -> f64 {
        self.inner.eos().bulk_modulus()
    }
    /// Largest compression mu = rho/rho0 - 1 at which the EOS is physical [-].
    #[getter]
    fn mu_max(&self) -> f64 {
        self.inner.eos().mu_max()
    }

    fn __repr__(&self) -> String {
        let m = &self.inner;
        format!(
            "Material(name={:?}, density={:?}, sound_speed={:?}, gamma0={:?}, b={:?}, s1={:?}, s2={:?}, s3={:?}, specific_heat={:?})",
            m.name, m.density, m.sound_speed, m.gamma0, m.b, m.s1, m.s2, m.s3, m.specific_heat
        )
    }

    /// Pickle support: `Material(**to_dict())`.
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyAny>)> {
        Ok((PyTuple::empty(py), self.to_dict(py)?))
    }
}
