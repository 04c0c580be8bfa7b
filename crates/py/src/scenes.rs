//! Thin bindings of the core's ready-made scenes (`thermodem_core::scenes`). The public Python
//! API is `python/thermodem/scenes.py`, which spells out the defaults; here every argument is
//! optional and `None` means the core's `Default`, so the two cannot disagree silently
//! (`scene_defaults` returns the core's defaults, and a test compares them).
//!
//! Numbers are SI. A wrong Python type is a `TypeError` (as everywhere in the bindings); a
//! value out of range, a bool or a negative count is a `SceneError` naming the argument.

use crate::convert::{float, type_name};
use crate::errors::{scene_error, to_pyerr};
use crate::material::PyMaterial;
use crate::scene::{material_arg, PyScene};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyString};
use thermodem_core::error::require_positive;
use thermodem_core::scene::InitialState;
use thermodem_core::scenes::{Chain, FccBed, GranularGas, ProjectileIntoBed};
use thermodem_core::{Material, Result as CoreResult, Scene};

/// An integer >= `min` (Python int or anything with `__index__`); bools are SceneErrors.
fn count(py: Python<'_>, obj: &Bound<'_, PyAny>, field: &str, min: u64) -> PyResult<u64> {
    if obj.is_instance_of::<PyBool>() {
        return Err(scene_error(
            py,
            field,
            obj.repr()?,
            "must be an integer, not a bool",
        ));
    }
    // `__index__` first: under the limited API (abi3) pyo3 extracts an i128 through
    // `PyLong_AsUnsignedLongLongMask`, which on CPython 3.9 still truncates a float (with a
    // DeprecationWarning) instead of refusing it.
    if !obj.hasattr("__index__")? {
        return Err(PyTypeError::new_err(format!(
            "{field}: expected an integer, got {}",
            type_name(obj)
        )));
    }
    let v: i128 = match obj.extract() {
        Ok(v) => v,
        // An integer beyond i128 (it has __index__ but does not fit).
        Err(_) => return Err(scene_error(py, field, obj.repr()?, "is out of range")),
    };
    if v < i128::from(min) {
        return Err(scene_error(py, field, v, &format!("must be >= {min}")));
    }
    u64::try_from(v).map_err(|_| scene_error(py, field, v, "must be below 2**64"))
}

/// A count that must fit a `usize`.
fn size(py: Python<'_>, obj: &Bound<'_, PyAny>, field: &str, min: u64) -> PyResult<usize> {
    let v = count(py, obj, field, min)?;
    usize::try_from(v).map_err(|_| scene_error(py, field, v, "is too large"))
}

/// Three counts (cells along x, y, z).
fn cells(py: Python<'_>, obj: &Bound<'_, PyAny>, field: &str) -> PyResult<[usize; 3]> {
    if obj.is_instance_of::<PyString>() {
        return Err(PyTypeError::new_err(format!(
            "{field}: expected a sequence of 3 integers, got str"
        )));
    }
    let items: Vec<Bound<'_, PyAny>> = obj.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{field}: expected a sequence of 3 integers, got {}",
            type_name(obj)
        ))
    })?;
    if items.len() != 3 {
        return Err(scene_error(
            py,
            field,
            obj.repr()?,
            &format!("must have 3 components, not {}", items.len()),
        ));
    }
    let mut out = [0usize; 3];
    for (k, x) in items.iter().enumerate() {
        out[k] = size(py, x, &format!("{field}[{k}]"), 1)?;
    }
    Ok(out)
}

fn bool_arg(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<bool> {
    obj.cast::<PyBool>().map(|b| b.is_true()).map_err(|_| {
        PyTypeError::new_err(format!("{field}: expected a bool, got {}", type_name(obj)))
    })
}

/// A temperature argument: checked here so that the error names `temperature`, not the
/// first particle's.
fn temperature(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    let t = float(obj, "temperature")?;
    require_positive("temperature", t).map_err(|e| to_pyerr(py, e))
}

fn material(py: Python<'_>, obj: &Bound<'_, PyAny>, field: &str) -> PyResult<Material> {
    material_arg(py, obj, field)
}

/// `*slot = parse(arg)` when the argument was given (None keeps the core's default).
fn set<T>(
    slot: &mut T,
    arg: Option<&Bound<'_, PyAny>>,
    parse: impl FnOnce(&Bound<'_, PyAny>) -> PyResult<T>,
) -> PyResult<()> {
    if let Some(x) = arg {
        *slot = parse(x)?;
    }
    Ok(())
}

/// Builds without the GIL (a big bed or gas takes a while) and wraps the result.
fn finish(py: Python<'_>, build: impl FnOnce() -> CoreResult<Scene> + Send) -> PyResult<PyScene> {
    py.detach(build)
        .map(|inner| PyScene { inner })
        .map_err(|e| to_pyerr(py, e))
}

/// A face-centred cubic bed of equal spheres (`thermodem.scenes.fcc_bed`).
#[pyfunction]
#[pyo3(signature = (*, cells = None, radius = None, overlap = None, walls = None, material = None, temperature = None, initial_state = None))]
#[allow(clippy::too_many_arguments)]
pub fn fcc_bed(
    py: Python<'_>,
    cells: Option<&Bound<'_, PyAny>>,
    radius: Option<&Bound<'_, PyAny>>,
    overlap: Option<&Bound<'_, PyAny>>,
    walls: Option<&Bound<'_, PyAny>>,
    material: Option<&Bound<'_, PyAny>>,
    temperature: Option<&Bound<'_, PyAny>>,
    initial_state: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyScene> {
    let mut p = FccBed::default();
    set(&mut p.cells, cells, |c| self::cells(py, c, "cells"))?;
    set(&mut p.radius, radius, |x| float(x, "radius"))?;
    set(&mut p.overlap, overlap, |x| float(x, "overlap"))?;
    set(&mut p.walls, walls, |x| bool_arg(x, "walls"))?;
    set(&mut p.material, material, |m| {
        self::material(py, m, "material")
    })?;
    set(&mut p.temperature, temperature, |t| {
        self::temperature(py, t)
    })?;
    // The scene's initial state, not a field of the Rust builder: a Rust user sets it on
    // the built scene (`Scene::set_initial_state`).
    let mut start = InitialState::Cold;
    set(&mut start, initial_state, |x| {
        let name = x.cast::<PyString>().map_err(|_| {
            let got = type_name(x);
            PyTypeError::new_err(format!("initial_state: expected a str, got {got}"))
        })?;
        InitialState::from_name(&name.to_cow()?).map_err(|e| to_pyerr(py, e))
    })?;
    finish(py, move || {
        let mut s = p.build()?;
        s.set_initial_state(start);
        Ok(s)
    })
}

/// A sphere fired down into an fcc bed (`thermodem.scenes.projectile_into_bed`).
#[pyfunction]
#[pyo3(signature = (*, bed_cells = None, radius = None, projectile_radius = None, speed = None, gap = None, walls = None, material = None, projectile_material = None, temperature = None))]
#[allow(clippy::too_many_arguments)]
pub fn projectile_into_bed(
    py: Python<'_>,
    bed_cells: Option<&Bound<'_, PyAny>>,
    radius: Option<&Bound<'_, PyAny>>,
    projectile_radius: Option<&Bound<'_, PyAny>>,
    speed: Option<&Bound<'_, PyAny>>,
    gap: Option<&Bound<'_, PyAny>>,
    walls: Option<&Bound<'_, PyAny>>,
    material: Option<&Bound<'_, PyAny>>,
    projectile_material: Option<&Bound<'_, PyAny>>,
    temperature: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyScene> {
    let mut p = ProjectileIntoBed::default();
    set(&mut p.bed_cells, bed_cells, |c| cells(py, c, "bed_cells"))?;
    set(&mut p.radius, radius, |x| float(x, "radius"))?;
    set(&mut p.projectile_radius, projectile_radius, |x| {
        float(x, "projectile_radius")
    })?;
    set(&mut p.speed, speed, |x| float(x, "speed"))?;
    set(&mut p.gap, gap, |x| float(x, "gap"))?;
    set(&mut p.walls, walls, |x| bool_arg(x, "walls"))?;
    set(&mut p.material, material, |m| {
        self::material(py, m, "material")
    })?;
    set(&mut p.projectile_material, projectile_material, |m| {
        self::material(py, m, "projectile_material")
    })?;
    set(&mut p.temperature, temperature, |t| {
        self::temperature(py, t)
    })?;
    finish(py, move || {
        // The bed's own checks name "cells"; say which argument it came from.
        p.build().map_err(|e| rename(e, &[("cells", "bed_cells")]))
    })
}

/// Renames the field of an `Invalid` error (a builder that delegates to another).
fn rename(e: thermodem_core::Error, map: &[(&str, &str)]) -> thermodem_core::Error {
    match e {
        thermodem_core::Error::Invalid {
            field,
            value,
            reason,
        } => {
            let field = map
                .iter()
                .find_map(|(from, to)| {
                    field
                        .strip_prefix(from)
                        .filter(|rest| rest.is_empty() || rest.starts_with('['))
                        .map(|rest| format!("{to}{rest}"))
                })
                .unwrap_or(field);
            thermodem_core::Error::Invalid {
                field,
                value,
                reason,
            }
        }
        other => other,
    }
}

/// Newton's cradle (`thermodem.scenes.chain`).
#[pyfunction]
#[pyo3(signature = (*, n = None, radius = None, speed = None, gap = None, material = None, temperature = None))]
pub fn chain(
    py: Python<'_>,
    n: Option<&Bound<'_, PyAny>>,
    radius: Option<&Bound<'_, PyAny>>,
    speed: Option<&Bound<'_, PyAny>>,
    gap: Option<&Bound<'_, PyAny>>,
    material: Option<&Bound<'_, PyAny>>,
    temperature: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyScene> {
    let mut p = Chain::default();
    set(&mut p.n, n, |x| size(py, x, "n", 2))?;
    set(&mut p.radius, radius, |x| float(x, "radius"))?;
    set(&mut p.speed, speed, |x| float(x, "speed"))?;
    set(&mut p.gap, gap, |x| float(x, "gap"))?;
    set(&mut p.material, material, |m| {
        self::material(py, m, "material")
    })?;
    set(&mut p.temperature, temperature, |t| {
        self::temperature(py, t)
    })?;
    finish(py, move || p.build())
}

/// A granular gas in a box (`thermodem.scenes.granular_gas`).
#[pyfunction]
#[pyo3(signature = (*, n = None, radius_min = None, radius_max = None, volume_fraction = None, rms_speed = None, seed = None, material = None, temperature = None))]
#[allow(clippy::too_many_arguments)]
pub fn granular_gas(
    py: Python<'_>,
    n: Option<&Bound<'_, PyAny>>,
    radius_min: Option<&Bound<'_, PyAny>>,
    radius_max: Option<&Bound<'_, PyAny>>,
    volume_fraction: Option<&Bound<'_, PyAny>>,
    rms_speed: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    material: Option<&Bound<'_, PyAny>>,
    temperature: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyScene> {
    let mut p = GranularGas::default();
    set(&mut p.n, n, |x| size(py, x, "n", 1))?;
    set(&mut p.radius_min, radius_min, |x| float(x, "radius_min"))?;
    set(&mut p.radius_max, radius_max, |x| float(x, "radius_max"))?;
    set(&mut p.volume_fraction, volume_fraction, |x| {
        float(x, "volume_fraction")
    })?;
    set(&mut p.rms_speed, rms_speed, |x| float(x, "rms_speed"))?;
    set(&mut p.seed, seed, |x| count(py, x, "seed", 0))?;
    set(&mut p.material, material, |m| {
        self::material(py, m, "material")
    })?;
    set(&mut p.temperature, temperature, |t| {
        self::temperature(py, t)
    })?;
    finish(py, move || p.build())
}

/// The core's default arguments of scene `name` ("fcc_bed", "projectile_into_bed", "chain",
/// "granular_gas"), as a dict of Python values (materials as `Material`).
#[pyfunction]
pub fn scene_defaults<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let mat = |m: &Material| PyMaterial { inner: m.clone() };
    match name {
        "fcc_bed" => {
            let p = FccBed::default();
            d.set_item("cells", p.cells.to_vec())?;
            d.set_item("radius", p.radius)?;
            d.set_item("overlap", p.overlap)?;
            d.set_item("walls", p.walls)?;
            d.set_item("material", mat(&p.material))?;
            d.set_item("temperature", p.temperature)?;
            d.set_item("initial_state", InitialState::Cold.name())?;
        }
        "projectile_into_bed" => {
            let p = ProjectileIntoBed::default();
            d.set_item("bed_cells", p.bed_cells.to_vec())?;
            d.set_item("radius", p.radius)?;
            d.set_item("projectile_radius", p.projectile_radius)?;
            d.set_item("speed", p.speed)?;
            d.set_item("gap", p.gap)?;
            d.set_item("walls", p.walls)?;
            d.set_item("material", mat(&p.material))?;
            d.set_item("projectile_material", mat(&p.projectile_material))?;
            d.set_item("temperature", p.temperature)?;
        }
        "chain" => {
            let p = Chain::default();
            d.set_item("n", p.n)?;
            d.set_item("radius", p.radius)?;
            d.set_item("speed", p.speed)?;
            d.set_item("gap", p.gap)?;
            d.set_item("material", mat(&p.material))?;
            d.set_item("temperature", p.temperature)?;
        }
        "granular_gas" => {
            let p = GranularGas::default();
            d.set_item("n", p.n)?;
            d.set_item("radius_min", p.radius_min)?;
            d.set_item("radius_max", p.radius_max)?;
            d.set_item("volume_fraction", p.volume_fraction)?;
            d.set_item("rms_speed", p.rms_speed)?;
            d.set_item("seed", p.seed)?;
            d.set_item("material", mat(&p.material))?;
            d.set_item("temperature", p.temperature)?;
        }
        other => {
            return Err(scene_error(
                py,
                "name",
                format!("{other:?}"),
                "unknown scene (known: fcc_bed, projectile_into_bed, chain, granular_gas)",
            ))
        }
    }
    Ok(d)
}
