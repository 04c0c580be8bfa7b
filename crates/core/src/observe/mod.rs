//! What a run shows while it steps: observers and frames, the per-step tracker behind the
//! summary, the energy sums and the checks of a state between steps.
//!
//! Peaks, contact times and the energy error are tracked at every step, whatever is recorded
//! ([`Tracker`]); full frames are handed to an [`Observer`] only every `record_every` steps
//! (plus the first and the last state). Both run loops (`crate::run`) use these alike.

mod energy;
mod guards;
mod melt;
mod recorder;
mod summary;
mod tracker;

pub use energy::Energy;
pub(crate) use guards::{check_step_length, energy_drift};
pub use melt::MeltEvent;
pub(crate) use melt::MeltWatch;
pub use recorder::Recorder;
pub use summary::{ConductionSummary, Summary};
pub(crate) use tracker::Tracker;

use crate::error::{Error, Result};
use crate::model::Eval;
use crate::state::{Properties, State};
use nalgebra::Vector3;

/// One recorded state, handed to observers by reference (nothing is copied unless kept).
pub struct Frame<'a> {
    /// Step index (0 for the initial state).
    pub step: u64,
    /// Simulation time [s].
    pub time: f64,
    /// The state.
    pub state: &'a State,
    /// Volumes and pressures at the state.
    pub eval: &'a Eval,
    /// Per-particle constants.
    pub props: &'a Properties,
    /// Energy totals.
    pub energy: Energy,
    /// Periodic boundaries: the scene's box. `state.position` holds the
    /// unwrapped positions; [`Frame::wrapped`] gives them in the box with their image.
    pub periodic: crate::periodic::Periodic,
    // Walls' forces and positions.
    /// The walls where they are at `time`.
    pub walls: &'a [crate::contact::Wall],
    /// The force each wall feels from the particles [N] ([`crate::model::wall_reactions`]).
    pub wall_force: &'a [Vector3<f64>],
}

impl Frame<'_> {
    /// Position of particle `i` wrapped into the periodic box, and its image counter (the
    /// whole boxes crossed): position = wrapped + image · L (`periodic::Periodic::wrap`).
    #[inline]
    pub fn wrapped(&self, i: usize) -> (Vector3<f64>, [i64; 3]) {
        self.periodic.wrap(&self.state.position[i])
    }
    /// Velocity of particle `i` [m/s].
    #[inline]
    pub fn velocity(&self, i: usize) -> Vector3<f64> {
        self.state.momentum[i] * self.props.inv_mass[i]
    }
    /// Density of particle `i` [kg/m³].
    #[inline]
    pub fn density(&self, i: usize) -> f64 {
        self.props.mass[i] / self.eval.volume[i]
    }
    /// Temperature of particle `i` [K].
    #[inline]
    pub fn temperature(&self, i: usize) -> f64 {
        self.props.temperature(i, self.state.internal_energy[i])
    }
    /// Entropy of particle `i` relative to its reference state [J/K]
    /// ([`Properties::entropy`]).
    #[inline]
    pub fn entropy(&self, i: usize) -> f64 {
        // From the density as recorded (not the volume), so that a log, which stores
        // densities, reproduces the value bit for bit.
        let v = self.props.mass[i] / self.density(i);
        self.props.entropy(i, v, self.state.internal_energy[i])
    }
}

/// Receives recorded frames; implemented by the in-memory [`Recorder`], the MCAP logger and
/// the Python bindings.
pub trait Observer {
    /// Called for each recorded frame.
    fn frame(&mut self, frame: &Frame<'_>) -> Result<()>;
    /// Polled before each batch of steps (a batch ends at a recorded frame or at the first
    /// step that ends 20 ms or more after the batch began; the event-driven runs poll once per
    /// step); returning true stops
    /// the run with [`Error::Interrupted`]. Implementations should rate-limit any expensive
    /// check.
    fn interrupted(&mut self) -> bool {
        false
    }
    /// Called right before each [`Observer::interrupted`] poll with the number of steps taken
    /// so far (for progress displays: polls are not one per step).
    fn progress(&mut self, _steps_done: u64) {}
    /// The event-driven loop's progress report, in place of [`Observer::progress`]: its step
    /// count is not known in advance, so it also gives the simulated `time` reached of
    /// `t_end`. The default passes the steps on to [`Observer::progress`].
    fn progress_in_time(&mut self, steps_done: u64, _time: f64, _t_end: f64) {
        self.progress(steps_done);
    }
    /// Called once at the end, with the summary or the error that stopped the run.
    fn finish(&mut self, _outcome: std::result::Result<&Summary, &Error>) -> Result<()> {
        Ok(())
    }
}

/// An observer that ignores everything.
pub struct NoObserver;
impl Observer for NoObserver {
    fn frame(&mut self, _frame: &Frame<'_>) -> Result<()> {
        Ok(())
    }
}

/// Sends every call to two observers.
pub struct Tee<'a>(pub &'a mut dyn Observer, pub &'a mut dyn Observer);
impl Observer for Tee<'_> {
    fn frame(&mut self, frame: &Frame<'_>) -> Result<()> {
        self.0.frame(frame)?;
        self.1.frame(frame)
    }
    fn interrupted(&mut self) -> bool {
        self.0.interrupted() || self.1.interrupted()
    }
    fn progress(&mut self, steps_done: u64) {
        self.0.progress(steps_done);
        self.1.progress(steps_done);
    }
    fn progress_in_time(&mut self, steps_done: u64, time: f64, t_end: f64) {
        self.0.progress_in_time(steps_done, time, t_end);
        self.1.progress_in_time(steps_done, time, t_end);
    }
    fn finish(&mut self, outcome: std::result::Result<&Summary, &Error>) -> Result<()> {
        let a = self.0.finish(outcome);
        let b = self.1.finish(outcome);
        a.and(b)
    }
}
