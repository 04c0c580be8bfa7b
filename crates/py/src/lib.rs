//! `thermodem._core`: the Python extension module of thermodem.
//!
//! The public Python API lives in `python/thermodem/__init__.py`, which re-exports these
//! classes and wraps [`run::run`] as `thermodem.simulate`. Type stubs: `python/thermodem/_core.pyi`
//! (a test checks that every public name here is in the stubs and vice versa).

mod convert;
mod errors;
mod frames;
mod log;
mod material;
mod run;
mod scene;
mod scenes;
mod settings;

use pyo3::prelude::*;

/// Every Rust allocation of the extension goes through mimalloc (see `Cargo.toml`). Python's
/// own objects keep CPython's allocator; numpy arrays made from Rust vectors are freed by Rust,
/// through this same allocator.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Names of the time steppers `simulate` accepts.
#[pyfunction]
fn steppers() -> Vec<&'static str> {
    thermodem_core::StepperKind::ALL
        .iter()
        .map(|k| k.name())
        .collect()
}

/// Names of the materials in the shipped library.
#[pyfunction]
fn materials() -> Vec<String> {
    thermodem_core::material::names()
}

/// The automatic step size of `scene` [s] (what a fixed-step `simulate(scene, dt=None)`
/// uses); with a `stepper`, that stepper's (smaller for Verlet and Yoshida4 on a scene that
/// may start compressed: `docs/STABILITY.md`).
#[pyfunction]
#[pyo3(signature = (scene, stepper=None))]
fn auto_dt(
    py: Python<'_>,
    scene: PyRef<'_, scene::PyScene>,
    stepper: Option<&str>,
) -> PyResult<f64> {
    Ok(match stepper {
        None => thermodem_core::auto_dt(&scene.inner),
        Some(name) => {
            let kind = name
                .parse::<thermodem_core::StepperKind>()
                .map_err(|e| errors::to_pyerr(py, e))?;
            thermodem_core::auto_dt_for(&scene.inner, kind)
        }
    })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let ex = errors::exceptions(py)?;
    m.add("ThermodemError", ex.base.clone_ref(py))?;
    m.add("SceneError", ex.scene.clone_ref(py))?;
    m.add("NumericalError", ex.numerical.clone_ref(py))?;
    m.add("EosRangeError", ex.eos_range.clone_ref(py))?;
    m.add("FileError", ex.file.clone_ref(py))?;
    m.add("MeltError", ex.melt.clone_ref(py))?;
    m.add("MeltWarning", ex.melt_warning.clone_ref(py))?;
    m.add_class::<material::PyMaterial>()?;
    m.add_class::<scene::PyScene>()?;
    m.add_class::<settings::PyRunSettings>()?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(run::resume, m)?)?;
    m.add_function(wrap_pyfunction!(run::read_checkpoint, m)?)?;
    m.add_function(wrap_pyfunction!(log::read_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(log::inspect_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(log::recover_mcap, m)?)?;
    m.add_function(wrap_pyfunction!(steppers, m)?)?;
    m.add_function(wrap_pyfunction!(materials, m)?)?;
    m.add_function(wrap_pyfunction!(auto_dt, m)?)?;
    m.add_function(wrap_pyfunction!(run::homologous_temperature, m)?)?;
    m.add_function(wrap_pyfunction!(scenes::fcc_bed, m)?)?;
    m.add_function(wrap_pyfunction!(scenes::projectile_into_bed, m)?)?;
    m.add_function(wrap_pyfunction!(scenes::chain, m)?)?;
    m.add_function(wrap_pyfunction!(scenes::granular_gas, m)?)?;
    m.add_function(wrap_pyfunction!(scenes::scene_defaults, m)?)?;
    m.add(
        "DEFAULT_TEMPERATURE",
        thermodem_core::scene::DEFAULT_TEMPERATURE,
    )?;
    m.add("__version__", thermodem_core::VERSION)?;
    Ok(())
}
