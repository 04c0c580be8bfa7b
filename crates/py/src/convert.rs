//! Conversions between Python values and the core's types, with errors that name the field.

use crate::errors::scene_error;
use numpy::ndarray::ArrayViewD;
use numpy::{AllowTypeChange, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList};

/// SceneError for values that Python or numpy would silently turn into a float although they
/// are not real numbers: bools (True would be a radius of 1 m) and numpy arrays or scalars of
/// bool, complex (the imaginary part would be dropped with a warning), string or object dtype.
fn check_real(py: Python<'_>, obj: &Bound<'_, PyAny>, field: &str) -> PyResult<()> {
    // A Python float or int is real: no `dtype` to look up (a failed attribute lookup raises
    // and clears an AttributeError, the larger part of a keyword's cost in
    // `RunSettings.replace`).
    if obj.is_exact_instance_of::<pyo3::types::PyFloat>()
        || obj.is_exact_instance_of::<pyo3::types::PyInt>()
    {
        return Ok(());
    }
    if obj.is_instance_of::<PyBool>() {
        return Err(scene_error(
            py,
            field,
            obj.repr()?,
            "must be a number, not a bool",
        ));
    }
    if let Ok(dtype) = obj.getattr("dtype") {
        if let Ok(kind) = dtype.getattr("kind").and_then(|k| k.extract::<String>()) {
            if !matches!(kind.as_str(), "i" | "u" | "f") {
                return Err(scene_error(
                    py,
                    &format!("{field}.dtype"),
                    dtype.str()?,
                    "must be an integer or floating-point type",
                ));
            }
        }
    }
    Ok(())
}

/// A 3-vector from any sequence of three numbers (tuple, list, numpy array).
pub fn vec3(py: Python<'_>, obj: &Bound<'_, PyAny>, field: &str) -> PyResult<[f64; 3]> {
    check_real(py, obj, field)?;
    let not_a_sequence = || {
        PyTypeError::new_err(format!(
            "{field}: expected a sequence of 3 numbers, got {}",
            type_name(obj)
        ))
    };
    let v: Vec<f64> = if obj.getattr("dtype").is_ok() {
        obj.extract().map_err(|_| not_a_sequence())?
    } else {
        // Element by element, so that a bool or a numpy complex inside a list is caught too.
        let items: Vec<Bound<'_, PyAny>> = obj.extract().map_err(|_| not_a_sequence())?;
        items
            .iter()
            .enumerate()
            .map(|(k, x)| float(x, &format!("{field}[{k}]")))
            .collect::<PyResult<_>>()?
    };
    <[f64; 3]>::try_from(v.as_slice()).map_err(|_| {
        scene_error(
            py,
            field,
            format!("{v:?}"),
            &format!("must have 3 components, not {}", v.len()),
        )
    })
}

pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// A float argument that names its field when it is not a number.
pub fn float(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<f64> {
    if let Ok(f) = obj.cast_exact::<pyo3::types::PyFloat>() {
        return Ok(f.value());
    }
    if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(PyTypeError::new_err(format!(
            "{field}: expected a number, got str {}",
            obj.repr()?
        )));
    }
    check_real(obj.py(), obj, field)?;
    obj.extract::<f64>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{field}: expected a number, got {}",
            type_name(obj)
        ))
    })
}

/// An array-like of float64 with its shape checked against `expect` (`None` = any length).
fn array<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    field: &str,
    expect: &[Option<usize>],
) -> PyResult<PyArrayLikeDyn<'py, f64, AllowTypeChange>> {
    // Through numpy.asarray first, so that the dtype of a list (of bools, complex numbers,
    // strings, None) is checked like an array's before anything is cast to float.
    let as_array = py
        .import("numpy")?
        .call_method1("asarray", (obj,))
        .map_err(|_| {
            PyTypeError::new_err(format!(
                "{field}: expected an array of numbers, got {}",
                type_name(obj)
            ))
        })?;
    check_real(py, &as_array, field)?;
    let a: PyArrayLikeDyn<'py, f64, AllowTypeChange> = as_array.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{field}: expected an array of numbers, got {}",
            type_name(obj)
        ))
    })?;
    let shape = a.shape().to_vec();
    let ok = shape.len() == expect.len()
        && shape
            .iter()
            .zip(expect)
            .all(|(s, e)| e.is_none_or(|e| *s == e));
    if !ok {
        let want: Vec<String> = expect
            .iter()
            .map(|e| e.map_or("N".to_string(), |e| e.to_string()))
            .collect();
        let got: Vec<String> = shape.iter().map(|s| s.to_string()).collect();
        return Err(scene_error(
            py,
            &format!("{field}.shape"),
            tuple_str(&got),
            &format!("must be {}", tuple_str(&want)),
        ));
    }
    Ok(a)
}

/// Python's tuple notation: (3,), (N, 3).
fn tuple_str(items: &[String]) -> String {
    match items {
        [one] => format!("({one},)"),
        _ => format!("({})", items.join(", ")),
    }
}

/// An (N, 3) array of vectors.
pub fn vectors(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    field: &str,
    n: Option<usize>,
) -> PyResult<Vec<[f64; 3]>> {
    let a = array(py, obj, field, &[n, Some(3)])?;
    let v: ArrayViewD<'_, f64> = a.as_array();
    Ok(v.outer_iter().map(|row| [row[0], row[1], row[2]]).collect())
}

/// N per-particle numbers: an (N,) array or one number for all.
pub fn per_particle(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    field: &str,
    n: usize,
) -> PyResult<Vec<f64>> {
    check_real(py, obj, field)?;
    if let Ok(x) = obj.extract::<f64>() {
        return Ok(vec![x; n]);
    }
    let a = array(py, obj, field, &[Some(n)])?;
    Ok(a.as_array().iter().copied().collect())
}

/// A JSON value as the equivalent Python object (dict, list, float, int, str, None).
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(x) => {
            if let Some(i) = x.as_u64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(i) = x.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else {
                x.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| json_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// Any serialisable core value (a summary, settings) as a Python dict or value.
pub fn to_py<'py, T: serde::Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let v = serde_json::to_value(value)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    json_to_py(py, &v)
}
