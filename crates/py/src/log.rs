//! MCAP run logs from Python: the logger that `run(..., log=PATH)` tees in, and the reader
//! (`read_mcap`) and summary (`inspect_mcap`) behind `thermodem.read_mcap` and
//! `thermodem inspect`. File layout: `docs/LOG_FORMAT.md`.

use crate::convert::json_to_py;
use crate::errors::to_pyerr;
use crate::settings::PyRunSettings;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::collections::BTreeMap;
use thermodem_core::log::{self, Channels, LogOptions, McapLogger};
use thermodem_core::{Error, RunSettings, Scene};

/// Creates the logger of a run (the file is created and its header written here, before any
/// stepping). `channels`: names among `particles`, `energy`, `scene`; `None` is all of them.
pub fn create_logger(
    py: Python<'_>,
    path: &str,
    scene: &Scene,
    settings: &RunSettings,
    channels: Option<Vec<String>>,
) -> PyResult<McapLogger> {
    let mut options = LogOptions::default();
    if let Some(names) = channels {
        options.channels = Channels::parse(&names).map_err(|e| to_pyerr(py, e))?;
    }
    McapLogger::create(path, scene, settings, &options).map_err(|e| to_pyerr(py, e))
}

/// A metadata record (every value JSON text) as a dict of Python values.
fn record<'py>(py: Python<'py>, m: &BTreeMap<String, String>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in m {
        let value: serde_json::Value =
            serde_json::from_str(v).unwrap_or_else(|_| serde_json::Value::String(v.clone()));
        d.set_item(k, json_to_py(py, &value)?)?;
    }
    Ok(d)
}

fn records<'py>(
    py: Python<'py>,
    m: &BTreeMap<String, BTreeMap<String, String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, r) in m {
        d.set_item(name, record(py, r)?)?;
    }
    Ok(d)
}

/// Where a log cut short ends, as a dict ("at", "file_size", "frames", "reason",
/// "warning"), or `None`.
fn truncation<'py>(
    py: Python<'py>,
    path: &str,
    t: &Option<log::Truncation>,
) -> PyResult<Bound<'py, PyAny>> {
    let Some(t) = t else {
        return Ok(py.None().into_bound(py));
    };
    let d = PyDict::new(py);
    d.set_item("at", t.at)?;
    d.set_item("file_size", t.file_size)?;
    d.set_item("frames", t.frames)?;
    d.set_item("reason", &t.reason)?;
    d.set_item("warning", t.warning(path))?;
    Ok(d.into_any())
}

fn bad_file(py: Python<'_>, path: &str, what: String) -> PyErr {
    to_pyerr(
        py,
        Error::Io {
            path: path.to_string(),
            message: what,
        },
    )
}

/// Reads a run log into the dict `run` returns (the recorded arrays, "summary" — `None` when
/// the run stopped early — and "settings"), plus "scene_toml", "metadata" (every metadata
/// record), "error" (the error record or `None`), "relative_error", "library" and
/// "message_counts", "truncated" (where a file cut short ends, else `None`). The GIL is
/// released while reading.
#[pyfunction]
pub fn read_mcap<'py>(py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyDict>> {
    let got = py.detach(|| log::read(path));
    let got = got.map_err(|e| to_pyerr(py, e))?;
    let settings: RunSettings = match got.metadata.get("run").and_then(|r| r.get("settings")) {
        Some(text) => serde_json::from_str(text)
            .map_err(|e| bad_file(py, path, format!("run.settings: {e}")))?,
        None => return Err(bad_file(py, path, "no `run` metadata record".into())),
    };
    let scene_toml = got
        .scene_toml
        .clone()
        .ok_or_else(|| bad_file(py, path, "no scene.toml attachment".into()))?;
    let d = PyDict::new(py);
    crate::frames::frames_into(py, &d, got.recorder)?;
    d.set_item(
        "summary",
        match &got.summary {
            Some(s) => crate::convert::to_py(py, s)?,
            None => py.None().into_bound(py),
        },
    )?;
    d.set_item("settings", PyRunSettings { inner: settings })?;
    d.set_item("scene_toml", scene_toml)?;
    d.set_item("metadata", records(py, &got.metadata)?)?;
    d.set_item(
        "error",
        match got.metadata.get("error") {
            Some(e) => record(py, e)?.into_any(),
            None => py.None().into_bound(py),
        },
    )?;
    d.set_item("relative_error", got.relative_error.into_pyarray(py))?;
    d.set_item("library", got.library)?;
    d.set_item("message_counts", got.message_counts)?;
    d.set_item("truncated", truncation(py, path, &got.truncated)?)?;
    Ok(d)
}

/// The header, channels (with message counts), attachments and metadata of a run log, read
/// from its summary section without decoding any message.
#[pyfunction]
pub fn inspect_mcap<'py>(py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyDict>> {
    let info = py.detach(|| log::inspect(path));
    let info = info.map_err(|e| to_pyerr(py, e))?;
    let d = PyDict::new(py);
    d.set_item("library", &info.library)?;
    d.set_item("profile", &info.profile)?;
    d.set_item("file_size", info.file_size)?;
    d.set_item("message_count", info.message_count)?;
    d.set_item("chunk_count", info.chunk_count)?;
    d.set_item("log_time_range", info.log_time_range)?;
    let channels = PyList::empty(py);
    for c in &info.channels {
        let x = PyDict::new(py);
        x.set_item("topic", &c.topic)?;
        x.set_item("message_encoding", &c.message_encoding)?;
        x.set_item("schema_name", &c.schema_name)?;
        x.set_item("schema_encoding", &c.schema_encoding)?;
        x.set_item("message_count", c.message_count)?;
        channels.append(x)?;
    }
    d.set_item("channels", channels)?;
    d.set_item("attachments", info.attachments.clone())?;
    d.set_item("metadata", records(py, &info.metadata)?)?;
    d.set_item("truncated", truncation(py, path, &info.truncated)?)?;
    d.set_item(
        "summary",
        match &info.summary {
            Some(s) => crate::convert::to_py(py, s)?,
            None => py.None().into_bound(py),
        },
    )?;
    Ok(d)
}

/// Rewrites a log cut short (or damaged) as a closed one (`thermodem recover IN OUT`): a dict
/// of "frames", "messages" (per topic), "metadata" (names), "truncated" (where the input
/// ends, `None` if it was closed), "bytes" (the output's size). The GIL is released.
#[pyfunction]
pub fn recover_mcap<'py>(
    py: Python<'py>,
    input: &str,
    output: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let r = py.detach(|| log::recover(input, output));
    let r = r.map_err(|e| to_pyerr(py, e))?;
    let d = PyDict::new(py);
    d.set_item("frames", r.frames)?;
    d.set_item("messages", r.messages)?;
    d.set_item("metadata", r.metadata)?;
    d.set_item("truncated", truncation(py, input, &r.truncated)?)?;
    d.set_item("bytes", r.bytes)?;
    Ok(d)
}
