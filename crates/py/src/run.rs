//! Running a scene from Python: the GIL is released while stepping, Ctrl-C and the progress
//! callback are served from [`PyObserver::interrupted`], and the recorded frames come back as
//! numpy arrays that take over the recorder's buffers without copying.

use crate::convert::to_py;
use crate::errors::to_pyerr;
use crate::scene::PyScene;
use crate::settings::PyRunSettings;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::time::{Duration, Instant};
use thermodem_core::{simulate, Checkpoint, Frame, Observer, Recorder, Result as CoreResult, Tee};

/// How often the stepping thread re-attaches to Python to check for signals and report
/// progress.
const ATTACH_EVERY: Duration = Duration::from_millis(50);
/// Target interval between clock reads; the step stride between reads adapts to it so that
/// a cheap step does not pay for `Instant::now()`.
const CLOCK_EVERY: Duration = Duration::from_millis(1);
const MAX_STRIDE: u32 = 1 << 20;

/// Records frames in memory and polls Python for Ctrl-C (and progress) while detached.
struct PyObserver {
    rec: Recorder,
    progress: Option<Py<PyAny>>,
    total_steps: u64,
    /// Steps taken so far, as the run loop reports them ([`Observer::progress`]).
    steps_done: u64,
    countdown: u32,
    stride: u32,
    last_clock: Instant,
    last_attach: Instant,
    /// The Python exception that stopped the run (KeyboardInterrupt, or one raised by the
    /// progress callback); it is re-raised as is.
    error: Option<PyErr>,
}

impl PyObserver {
    fn new(progress: Option<Py<PyAny>>, total_steps: u64) -> Self {
        let now = Instant::now();
        PyObserver {
            rec: Recorder::default(),
            progress,
            total_steps,
            steps_done: 0,
            countdown: 1,
            stride: 1,
            last_clock: now,
            last_attach: now,
            error: None,
        }
    }

    /// Attaches to Python: runs pending signal handlers and reports progress.
    fn poll_python(&mut self) -> bool {
        let done = self.steps_done;
        let total = self.total_steps;
        let progress = &self.progress;
        let outcome = Python::attach(|py| -> PyResult<()> {
            py.check_signals()?;
            if let Some(cb) = progress {
                cb.call1(py, (done, total))?;
            }
            Ok(())
        });
        match outcome {
            Ok(()) => false,
            Err(e) => {
                self.error = Some(e);
                true
            }
        }
    }
}

impl Observer for PyObserver {
    fn frame(&mut self, frame: &Frame<'_>) -> CoreResult<()> {
        self.rec.frame(frame)
    }

    fn progress(&mut self, steps_done: u64) {
        self.steps_done = steps_done;
    }

    fn progress_in_time(&mut self, steps_done: u64, time: f64, t_end: f64) {
        // An event-driven run's step count is not known in advance: the total shown is the
        // steps so far extrapolated over the simulated time left, at this run's own rate.
        self.steps_done = steps_done;
        if time > 0.0 && t_end > time && steps_done > 0 {
            let est = (steps_done as f64 * (t_end / time)).ceil();
            self.total_steps = if est.is_finite() && est < u64::MAX as f64 {
                (est as u64).max(steps_done + 1)
            } else {
                u64::MAX
            };
        } else {
            self.total_steps = self.total_steps.max(steps_done + 1);
        }
    }

    fn interrupted(&mut self) -> bool {
        // Called before each batch of steps (once per step in event-driven runs): look at the
        // clock only every `stride` calls.
        self.countdown -= 1;
        if self.countdown > 0 {
            return false;
        }
        let now = Instant::now();
        let since = now - self.last_clock;
        if since < CLOCK_EVERY / 2 {
            self.stride = (self.stride * 2).min(MAX_STRIDE);
        } else if since > CLOCK_EVERY * 2 {
            self.stride = (self.stride / 2).max(1);
        }
        self.countdown = self.stride;
        self.last_clock = now;
        if now - self.last_attach >= ATTACH_EVERY {
            self.last_attach = now;
            return self.poll_python();
        }
        false
    }
}

/// A run's summary as the run returns it: converted to a dict (`to_dict`) only when
/// `Run.summary()` first asks for it, so that a short run does not pay for the conversion.
#[pyclass(module = "thermodem._core", name = "_Summary", frozen)]
pub struct PySummary {
    inner: thermodem_core::Summary,
}

#[pymethods]
impl PySummary {
    /// The summary as a new dict (the fields of the core's `Summary`, SI units).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.inner)
    }
    /// Whether a particle passed its melting temperature (the run's `MeltWarning`).
    #[getter]
    fn melted(&self) -> bool {
        !self.inner.melted.is_empty()
    }
}

/// The number of steps a run will take, for the progress display only. An event-driven
/// run's is not known in advance: its first estimate is t_end over the fixed step (which its
/// contact-free drifts undercut and its root finding exceeds), and it is re-estimated as the
/// run goes ([`PyObserver::progress_in_time`]).
fn estimate_steps(scene: &thermodem_core::Scene, s: &thermodem_core::RunSettings) -> u64 {
    let dt = s.step_size(scene);
    let r = s.t_end / dt;
    if r.is_finite() && r >= 0.0 {
        (r - 1e-9 * r.max(1.0)).ceil().max(0.0) as u64
    } else {
        0
    }
}

/// Runs `scene` (with `settings`, default the scene's own) and returns the recorded frames as
/// numpy arrays plus the summary, in a dict. The GIL is released while stepping.
///
/// `progress(steps_done, steps_total)` is called before the first step, about every 50 ms
/// while stepping, and after the last step.
///
/// `log=PATH` also streams the run to an MCAP file (`docs/LOG_FORMAT.md`), created before
/// stepping starts; `log_channels` picks its channels (default: all).
#[pyfunction]
#[pyo3(signature = (scene, settings = None, progress = None, log = None, log_channels = None))]
pub fn run<'py>(
    py: Python<'py>,
    scene: PyRef<'py, PyScene>,
    settings: Option<PyRef<'py, PyRunSettings>>,
    progress: Option<Py<PyAny>>,
    log: Option<String>,
    log_channels: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let settings = match settings {
        Some(s) => s.inner.clone(),
        None => scene.inner.run.clone(),
    };
    run_from(
        py,
        &scene.inner,
        None,
        settings,
        progress,
        (log, log_channels),
    )
}

/// Continues the run that wrote the checkpoint at `path` (`thermodem_core::resume`), with
/// `settings` (default: the checkpoint's own) changed by `changes` (as
/// `RunSettings.replace`), and returns what [`run`] returns: the frames from the
/// checkpoint's state on, the summary of the whole run, the settings, and the scene.
#[pyfunction]
#[pyo3(signature = (path, settings = None, progress = None, log = None, log_channels = None, changes = None))]
pub fn resume<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    settings: Option<PyRef<'py, PyRunSettings>>,
    progress: Option<Py<PyAny>>,
    log: Option<String>,
    log_channels: Option<Vec<String>>,
    changes: Option<Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let c = py
        .detach(|| Checkpoint::read(&path))
        .map_err(|e| to_pyerr(py, e))?;
    let mut settings = match settings {
        Some(s) => s.inner.clone(),
        None => c.settings.clone(),
    };
    crate::settings::apply(py, &mut settings, changes.as_ref())?;
    let d = run_from(
        py,
        &c.scene,
        Some(&c),
        settings,
        progress,
        (log, log_channels),
    )?;
    d.set_item(
        "scene",
        PyScene {
            inner: c.scene.clone(),
        },
    )?;
    Ok(d)
}

/// What a checkpoint holds, in the scene's numbering: `scene`, `settings`, `step`, `time`,
/// `position` (N, 3), `momentum` (N, 3) and `internal_energy` (N).
#[pyfunction]
pub fn read_checkpoint(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Bound<'_, PyDict>> {
    let c = py
        .detach(|| Checkpoint::read(&path))
        .map_err(|e| to_pyerr(py, e))?;
    let d = PyDict::new(py);
    let rows = |v: Vec<nalgebra::Vector3<f64>>| -> Vec<[f64; 3]> {
        v.into_iter().map(Into::into).collect()
    };
    d.set_item("step", c.step)?;
    d.set_item("time", c.time)?;
    d.set_item("position", rows(c.positions()))?;
    d.set_item("momentum", rows(c.momenta()))?;
    d.set_item("internal_energy", c.internal_energies())?;
    d.set_item(
        "settings",
        PyRunSettings {
            inner: c.settings.clone(),
        },
    )?;
    d.set_item("scene", PyScene { inner: c.scene })?;
    Ok(d)
}

/// The body of [`run`] and [`resume`]: runs `scene` from its start or from `checkpoint`.
fn run_from<'py>(
    py: Python<'py>,
    core_scene: &thermodem_core::Scene,
    checkpoint: Option<&Checkpoint>,
    settings: thermodem_core::RunSettings,
    progress: Option<Py<PyAny>>,
    (log, log_channels): (Option<String>, Option<Vec<String>>),
) -> PyResult<Bound<'py, PyDict>> {
    let total = match checkpoint {
        Some(c) => estimate_steps(
            core_scene,
            &thermodem_core::RunSettings {
                dt: c.settings.dt,
                ..settings.clone()
            },
        ),
        None => estimate_steps(core_scene, &settings),
    };
    if let Some(cb) = &progress {
        cb.call1(py, (checkpoint.map_or(0, |c| c.step), total))?;
    }
    let mut logger = match &log {
        Some(path) => Some(crate::log::create_logger(
            py,
            path,
            core_scene,
            &settings,
            log_channels,
        )?),
        None => None,
    };
    let mut obs = PyObserver::new(progress, total);
    let go = |o: &mut dyn Observer| match checkpoint {
        Some(c) => thermodem_core::resume(c, &settings, o),
        None => simulate(core_scene, &settings, o),
    };
    let outcome = py.detach(|| match logger.as_mut() {
        Some(l) => go(&mut Tee(&mut obs, l)),
        None => go(&mut obs),
    });
    let summary = match outcome {
        Ok(s) => s,
        Err(e) => {
            return Err(match obs.error.take() {
                Some(pyerr) => pyerr,
                None => to_pyerr(py, e),
            })
        }
    };
    if let Some(cb) = &obs.progress {
        cb.call1(py, (summary.steps, summary.steps))?;
    }
    let rec = std::mem::take(&mut obs.rec);
    let d = PyDict::new(py);
    // The arrays are made when `thermodem.Run` first uses one.
    d.set_item("frames", crate::frames::PyFrames::new(rec))?;
    d.set_item("summary", PySummary { inner: summary })?;
    d.set_item("settings", PyRunSettings { inner: settings })?;
    Ok(d)
}

// Melting watch.
/// T/T_m(ρ) of recorded frames: `density` and `temperature` are (T, N) arrays of a run of
/// `scene`; each particle's melting temperature is its material's Steinberg curve at its
/// density. NaN for particles whose material has no melting curve.
#[pyfunction]
pub fn homologous_temperature<'py>(
    py: Python<'py>,
    scene: PyRef<'py, PyScene>,
    density: numpy::PyReadonlyArray2<'py, f64>,
    temperature: numpy::PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    use numpy::IntoPyArray;
    let (rho, temp) = (density.as_array(), temperature.as_array());
    let n = scene.inner.len();
    if rho.shape() != temp.shape() || rho.ncols() != n {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "density {:?} and temperature {:?} must both be (T, {n}) arrays",
            rho.shape(),
            temp.shape()
        )));
    }
    let curves: Vec<_> = scene
        .inner
        .materials()
        .iter()
        .map(|m| m.melting_curve().ok())
        .collect();
    let mats = scene.inner.material_indices();
    let mut out = numpy::ndarray::Array2::<f64>::zeros(rho.raw_dim());
    for ((k, i), h) in out.indexed_iter_mut() {
        *h = match &curves[mats[i] as usize] {
            Some(c) => temp[(k, i)] / c.at(rho[(k, i)]),
            None => f64::NAN,
        };
    }
    Ok(out.into_pyarray(py))
}
