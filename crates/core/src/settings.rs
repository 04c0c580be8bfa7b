//! How to run a scene: the run settings, the steppers' table and the defaults.
//!
//! A leaf: the settings are plain data that a scene file stores (`[run]`), that Python passes
//! in, and that [`crate::run::simulate`] dispatches on. What depends on the scene (the
//! automatic step) lives in `run::step_size`.

use crate::error::{require_non_negative, require_positive, Error, Result};
use serde::{Deserialize, Serialize};

/// Default relative tolerance of event-driven runs when none is given.
pub const DEFAULT_RTOL: f64 = 1e-9;

/// The smallest `rtol` a run accepts: 100 ulps of 1 (2.2e-14), the floor scipy's `solve_ivp`
/// clips to. A state in f64 carries 16 digits; an error target below a few ulps of it is
/// below the rounding of one step, so no step size meets it and the steps shrink without end.
pub const RTOL_MIN: f64 = 100.0 * f64::EPSILON;

/// The step budget of an event-driven run when `max_steps` is not set: 10⁸ steps. The paper's
/// example takes 10³–10⁴ at the default tolerance, and a 256-sphere bed at rtol = 1e-9 well
/// under 10⁶; a run that needs 10⁸ has a step size that collapsed.
pub const DEFAULT_MAX_STEPS: u64 = 100_000_000;

/// The steppers by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum StepperKind {
    /// Classical Runge–Kutta 4.
    #[default]
    Rk4,
    /// Velocity Verlet.
    Verlet,
    /// Yoshida 4th-order symplectic composition.
    Yoshida4,
    /// Dormand–Prince 5(4), adaptive; always event-driven.
    Dopri5,
    /// Dormand–Prince 8(5,3) (DOP853), adaptive; always event-driven.
    Dop853,
}

/// What a stepper is, whatever implements it: the one table its name, order and cost are
/// read from. The implementations declare their kind (`Stepper::KIND`, `Tableau::kind`), so
/// nothing here depends on them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepperTraits {
    /// Name used in settings, scene files, the CLI and Python.
    pub name: &'static str,
    /// Order of accuracy on smooth problems.
    pub order: u32,
    /// Whether the method is symplectic (bounded energy error over long runs).
    pub symplectic: bool,
    /// Force evaluations per step, used to compare costs.
    pub evaluations_per_step: u32,
    /// Whether the stepper controls its step size from an embedded error estimate (these
    /// always run event-driven).
    pub adaptive: bool,
}

impl StepperKind {
    /// Every stepper, in documentation order.
    pub const ALL: [StepperKind; 5] = [
        StepperKind::Rk4,
        StepperKind::Verlet,
        StepperKind::Yoshida4,
        StepperKind::Dopri5,
        StepperKind::Dop853,
    ];

    /// The stepper's row of the table.
    pub const fn traits(self) -> StepperTraits {
        const fn row(
            name: &'static str,
            order: u32,
            symplectic: bool,
            evaluations_per_step: u32,
            adaptive: bool,
        ) -> StepperTraits {
            StepperTraits {
                name,
                order,
                symplectic,
                evaluations_per_step,
                adaptive,
            }
        }
        match self {
            StepperKind::Rk4 => row("rk4", 4, false, 4, false),
            StepperKind::Verlet => row("verlet", 2, true, 1, false),
            StepperKind::Yoshida4 => row("yoshida4", 4, true, 3, false),
            StepperKind::Dopri5 => row("dopri5", 5, false, 6, true),
            StepperKind::Dop853 => row("dop853", 8, false, 12, true),
        }
    }

    /// The stepper's name.
    pub const fn name(self) -> &'static str {
        self.traits().name
    }

    /// Order of accuracy.
    pub const fn order(self) -> u32 {
        self.traits().order
    }

    /// Whether the stepper is symplectic.
    pub const fn symplectic(self) -> bool {
        self.traits().symplectic
    }

    /// Force evaluations per step, used to compare costs.
    pub const fn evaluations_per_step(self) -> u32 {
        self.traits().evaluations_per_step
    }

    /// Whether the stepper controls its step size from an embedded error estimate (these
    /// always run event-driven).
    pub const fn adaptive(self) -> bool {
        self.traits().adaptive
    }
}

impl std::str::FromStr for StepperKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        StepperKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                Error::invalid(
                    "stepper",
                    format!("{s:?}"),
                    format!(
                        "must be one of {}",
                        StepperKind::ALL.map(|k| k.name()).join(", ")
                    ),
                )
            })
    }
}

impl std::fmt::Display for StepperKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

// Melting watch.
/// What a run does when a particle's temperature passes its material's melting curve
/// (`docs/MODEL.md` §Melting). The model itself melts nothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum OnMelt {
    /// Note each particle the first time it passes T_m, in the summary (Python: a warning).
    #[default]
    Warn,
    /// Stop the run with [`Error::Melted`] at the first particle that passes T_m.
    Stop,
    /// Watch nothing: no homologous temperature is tracked.
    Ignore,
}

impl OnMelt {
    /// The setting's name in scene files and Python.
    pub const fn name(self) -> &'static str {
        match self {
            OnMelt::Warn => "warn",
            OnMelt::Stop => "stop",
            OnMelt::Ignore => "ignore",
        }
    }

    fn is_default(&self) -> bool {
        *self == OnMelt::Warn
    }

    /// A setting that may be given as null (an unset optional in the bindings' generic path):
    /// the default.
    fn or_default<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        Ok(Option::<OnMelt>::deserialize(d)?.unwrap_or_default())
    }
}

/// How to run a scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSettings {
    /// The time stepper.
    pub stepper: StepperKind,
    /// Step size [s]; `None` picks one from the scene ([`auto_dt`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// End time [s].
    pub t_end: f64,
    /// Record a frame every this many steps (the first and last state are always recorded).
    pub record_every: u64,
    /// Stop with [`Error::EnergyDrift`] when |E - E0|/E0 exceeds this. `None` disables it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub energy_tolerance: Option<f64>,
    /// Locate contact onsets, separations and pressure peaks and land steps on them; drift
    /// contact-free intervals in one exact step (`docs/MODEL.md` §Events). Always on for the
    /// adaptive steppers.
    pub events: bool,
    /// Relative tolerance: the error target of the adaptive steppers, and with `dt = None` the
    /// target from which event-driven fixed-step steppers pick their step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rtol: Option<f64>,
    /// Threads of the model's pair-loop passes: `None` takes `RAYON_NUM_THREADS` if set, else
    /// one per logical CPU. Results are bitwise the same for any count (`model.rs`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,
    /// The step budget. An event-driven run that reaches it stops with
    /// [`Error::StepBudget`]; `None` is [`DEFAULT_MAX_STEPS`] there. A fixed-step run whose
    /// t_end/dt is over it is refused before its first step; `None` sets no limit there.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<u64>,
    /// Write a checkpoint to this path at the end of a fixed-step run, when it is interrupted,
    /// and every `checkpoint_every` steps; `crate::run::resume` continues from it bit for
    /// bit (`docs/CHECKPOINTS.md`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<String>,
    /// Steps between two checkpoints (with `checkpoint`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub checkpoint_every: Option<u64>,
    /// What a particle passing its melting temperature does to the run (the melting
    /// watch); left out of scene files at its default.
    #[serde(
        skip_serializing_if = "OnMelt::is_default",
        deserialize_with = "OnMelt::or_default"
    )]
    pub on_melt: OnMelt,
}

/// The most threads a run accepts. A pass is handed to every thread of the pool; past the
/// machine's cores (and 256 is more than any machine this runs on has per process) threads
/// only wait for each other: 1000 threads on 2 cores took over 60 s where 2 took 1 s.
pub const MAX_THREADS: usize = 256;

/// Default energy tolerance: far above any converged run, far below a visibly wrong one.
pub const DEFAULT_ENERGY_TOLERANCE: f64 = 1e-3;

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            stepper: StepperKind::Rk4,
            dt: None,
            t_end: 25e-6,
            record_every: 10,
            energy_tolerance: Some(DEFAULT_ENERGY_TOLERANCE),
            events: false,
            rtol: None,
            threads: None,
            max_steps: None,
            checkpoint: None,
            checkpoint_every: None,
            on_melt: OnMelt::Warn,
        }
    }
}

impl RunSettings {
    /// Checks every field, naming the offending one.
    pub fn validate(&self) -> Result<()> {
        if let Some(dt) = self.dt {
            require_positive("dt", dt)?;
        }
        require_non_negative("t_end", self.t_end)?;
        if self.record_every == 0 {
            return Err(Error::invalid("record_every", 0, "must be >= 1"));
        }
        if let Some(tol) = self.energy_tolerance {
            require_positive("energy_tolerance", tol)?;
        }
        if self.threads == Some(0) {
            return Err(Error::invalid("threads", 0, "must be >= 1"));
        }
        if let Some(t) = self.threads {
            if t > MAX_THREADS {
                return Err(Error::invalid(
                    "threads",
                    t,
                    format!(
                        "must be at most {MAX_THREADS}: the pair passes hand every pass to every \
                         thread, so threads beyond the cores only wait on each other (the \
                         results are the same for any count)"
                    ),
                ));
            }
        }
        if self.max_steps == Some(0) {
            return Err(Error::invalid("max_steps", 0, "must be >= 1"));
        }
        self.validate_checkpoint()?;
        if let Some(rtol) = self.rtol {
            if !(rtol.is_finite() && rtol > 0.0 && rtol < 1.0) {
                return Err(Error::invalid("rtol", rtol, "must be finite and in (0, 1)"));
            }
            if rtol < RTOL_MIN {
                return Err(Error::invalid(
                    "rtol",
                    rtol,
                    format!(
                        "is below {RTOL_MIN:e} (100 ulps of 1): an f64 state cannot be stepped \
                         that accurately, so the step size would shrink without end"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The checkpoint fields: a non-empty path, a cadence only with a path, and a fixed-step
    /// run.
    fn validate_checkpoint(&self) -> Result<()> {
        if self.checkpoint_every == Some(0) {
            return Err(Error::invalid("checkpoint_every", 0, "must be >= 1"));
        }
        match &self.checkpoint {
            None => {
                if let Some(every) = self.checkpoint_every {
                    return Err(Error::invalid(
                        "checkpoint_every",
                        every,
                        "needs checkpoint, the path to write them to",
                    ));
                }
            }
            Some(path) if path.is_empty() => {
                return Err(Error::invalid("checkpoint", "\"\"", "must be a file path"));
            }
            Some(path) => {
                if self.event_driven() {
                    return Err(Error::invalid(
                        "checkpoint",
                        path.as_str(),
                        "checkpoints are written by fixed-step runs (rk4, verlet, yoshida4 \
                         with events = false)",
                    ));
                }
            }
        }
        Ok(())
    }

    /// Whether the run is event-driven: asked for, an adaptive stepper, or a tolerance with
    /// no fixed step (the cheapest way to meet a tolerance is always event-driven).
    pub fn event_driven(&self) -> bool {
        self.events || self.stepper.adaptive() || (self.rtol.is_some() && self.dt.is_none())
    }
}
