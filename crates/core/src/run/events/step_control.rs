//! Step control of the event-driven loop: the step a contact episode starts with, the
//! adaptive steppers' accept/reject loop, and the guard against Zeno sequences of tiny steps.

use super::contacts::{ContactSet, EventKind};
use super::integrator::{Integrator, Method};
use crate::error::{Error, Result};
use crate::model::{Eval, Model};
use crate::settings::{RunSettings, StepperKind};
use crate::state::State;

/// Shortest linearised contact half-period π r/(3c) among particles in contact (or all).
pub(super) fn contact_time(model: &Model, ev: &Eval) -> f64 {
    let p = &model.props;
    let mut tc = f64::INFINITY;
    for i in 0..p.len() {
        if ev.contacts[i] > 0 || ev.particles_in_contact == 0 {
            tc = tc.min(std::f64::consts::PI * p.radius[i] / (3.0 * model.eos_of(i).c0));
        }
    }
    tc
}

/// The step per contact episode of a fixed-step method from a tolerance:
/// h = t_c · rtol^(1/p) · C_p, with C_p calibrated on the paper's example so that the final
/// velocities' relative error is about rtol (`docs/MODEL.md` §Events).
pub(super) fn fixed_step_for(kind: StepperKind, rtol: f64, tc: f64) -> f64 {
    let (p, c) = match kind {
        StepperKind::Verlet => (2.0, 0.9),
        StepperKind::Yoshida4 => (4.0, 1.1),
        _ => (4.0, 1.9),
    };
    tc * c * rtol.powf(1.0 / p)
}

/// Accepted adaptive steps in a row, each after a failed trial, at which the trial's error is
/// taken to be the solution's (see `run_events`). Each such step covers a fraction of the
/// remaining distance to the failure, so 64 of them leave it at round-off distance.
pub(super) const ADAPTIVE_FAILING_STREAK: u32 = 64;

/// A step that an event cuts to less than this fraction of the step tried is a *tiny* step.
pub(super) const ZENO_FRACTION: f64 = 1e-9;

/// Tiny steps in a row after which the couples they switched are held in their state for one
/// full step. A couple at zero gap whose contact pushes it apart while its neighbours push it
/// together (a sliding mode: dense beds past the stability limit) is switched on and off at
/// instants a few ulps apart forever; a legitimate event lands that close to the step start
/// with probability ~1e-9, so 64 of them in a row never happen otherwise. Holding the couples
/// for one step costs a first-order error at them, as a fixed step has, and guarantees that
/// every 65 steps advance by at least one full step.
pub(super) const ZENO_STREAK: u32 = 64;

/// The step a contact episode starts with: `dt` when given (it fixes the step of any
/// method), else from the tolerance and the shortest contact time in the scene's contacts.
pub(super) fn episode_step(
    settings: &RunSettings,
    adaptive: bool,
    rtol: f64,
    model: &Model,
    ev: &Eval,
) -> f64 {
    let tc = contact_time(model, ev);
    match settings.dt {
        Some(dt) => dt,
        None if adaptive => tc * 0.1 * rtol.powf(1.0 / settings.stepper.order() as f64),
        None => fixed_step_for(settings.stepper, rtol, tc),
    }
}

/// The step-size control of a contact step.
pub(super) struct StepControl {
    /// Whether the step size follows the error estimate: an adaptive stepper with no `dt`
    /// (a given dt runs the embedded pairs without error control, which is how their order
    /// is measured).
    pub(super) adaptive: bool,
    rtol: f64,
    /// Accepted adaptive steps in a row that each followed a failed trial.
    failing_streak: u32,
}

impl StepControl {
    pub(super) fn new(settings: &RunSettings, rtol: f64) -> StepControl {
        StepControl {
            adaptive: settings.stepper.adaptive() && settings.dt.is_none(),
            rtol,
            failing_streak: 0,
        }
    }

    /// One step over `set` from (st, ev) at `t` into (y1, ev1), of size `h` for a fixed-step
    /// method. An adaptive one retries until the error norm is below 1, sets `h_prop` to the
    /// next step it proposes, and returns the step it took.
    ///
    /// A trial step that fails (a stage past the EOS's range, a non-finite value) or whose
    /// error estimate is not finite is rejected like a too-large one; if the step then
    /// collapses, the run stops with the trial's error.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn step(
        &mut self,
        it: &mut Integrator<'_>,
        set: &ContactSet,
        (st, ev): (&State, &Eval),
        t: f64,
        t_end: f64,
        mut h: f64,
        h_prop: &mut f64,
        (y1, ev1): (&mut State, &mut Eval),
    ) -> Result<f64> {
        let mut trial_failure: Option<Error> = None;
        loop {
            let trial = it.step(set, st, ev, t, h, y1, ev1);
            if !self.adaptive {
                trial?;
                break;
            }
            let err = match trial {
                Ok(e) if e.is_finite() && y1.internal_energy.iter().all(|u| u.is_finite()) => e,
                Ok(_) => f64::INFINITY,
                Err(e) => {
                    trial_failure = Some(e);
                    f64::INFINITY
                }
            };
            let q = match &it.method {
                Method::Rk(tab) => tab.estimator_order as f64,
                Method::Symplectic(_) => 1.0,
            };
            let fac = if err == 0.0 {
                5.0
            } else if err.is_finite() {
                (0.9 * err.powf(-1.0 / (q + 1.0))).clamp(0.2, 5.0)
            } else {
                0.2
            };
            if err <= 1.0 {
                *h_prop = h * fac;
                break;
            }
            h *= fac.min(0.9);
            if h < 1e-6 * f64::EPSILON * t_end.max(1e-30) {
                return Err(trial_failure.unwrap_or_else(|| {
                    Error::invalid(
                        "rtol",
                        self.rtol,
                        format!("step size underflow at t = {t:e} s"),
                    )
                }));
            }
        }
        // A trajectory that itself runs into a failure (compression reaching the EOS's
        // range) is approached by ever shorter accepted steps, each after a failed trial:
        // a Zeno sequence that never ends. Many in a row mean the failure is the
        // solution's, not the step's: stop with it.
        if self.adaptive {
            match trial_failure {
                Some(e) => {
                    self.failing_streak += 1;
                    if self.failing_streak >= ADAPTIVE_FAILING_STREAK {
                        return Err(e);
                    }
                }
                None => self.failing_streak = 0,
            }
        }
        Ok(h)
    }
}

/// The guard against Zeno sequences (see [`ZENO_STREAK`]): tiny steps in a row, the couples
/// they switched, and the couples held in their state for the current step.
#[derive(Debug, Default)]
pub(super) struct ZenoGuard {
    streak: u32,
    switched: Vec<EventKind>,
    held: Vec<EventKind>,
}

impl ZenoGuard {
    /// Leaves the held couples out of a step's events.
    pub(super) fn drop_held(
        &self,
        at_start: &mut Vec<EventKind>,
        events: &mut Vec<(EventKind, f64)>,
    ) {
        if !self.held.is_empty() {
            at_start.retain(|e| !self.held.contains(e));
            events.retain(|(e, _)| !self.held.contains(e));
        }
    }

    /// After a step that `events` cut from `h_tried` to `h` (none: a full step).
    pub(super) fn after_step(&mut self, events: &[(EventKind, f64)], h: f64, h_tried: f64) {
        if events.is_empty() || h >= ZENO_FRACTION * h_tried {
            self.streak = 0;
            self.switched.clear();
            self.held.clear();
            return;
        }
        // Once couples are held, every couple that still cuts the step to a tiny one joins
        // them at once, until a step of normal length is taken.
        if self.held.is_empty() {
            self.streak += 1;
            self.switched.extend(events.iter().map(|&(e, _)| e));
            if self.streak >= ZENO_STREAK {
                self.held = std::mem::take(&mut self.switched);
                self.streak = 0;
            }
        } else {
            self.held.extend(events.iter().map(|&(e, _)| e));
        }
        self.held.sort_unstable();
        self.held.dedup();
    }
}
