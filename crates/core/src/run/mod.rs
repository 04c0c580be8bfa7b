//! Runs a scene: [`simulate`] picks the loop once from the settings, and the loops step.
//!
//! * `step_size`: the automatic fixed step and the step count.
//! * `book`: the bookkeeping both loops share (set-up, the overlap check, the first frame,
//!   progress and interrupts, the tracker and the energy guard, the record cadence, the
//!   summary).
//! * `numbering`: the fixed-step loop's renumbering of the particles, and the way back.
//! * `resolution`: whether the coordinates resolve the contacts and the steps.
//! * `fixed`: the fixed-step loop (RK4, Verlet, Yoshida4) in batches on the model's pool.
//! * `events`: the event-driven loop (every stepper; the adaptive ones always).
//! * `checkpoint`: the state of a fixed-step run in a file, and [`resume`] from it.

mod book;
mod checkpoint;
pub mod events;
mod fixed;
mod numbering;
mod resolution;
mod start;
mod step_size;

pub use checkpoint::Checkpoint;
pub use step_size::{auto_dt, auto_dt_for, precompressed_divisor, AUTO_DT_STEPS_PER_CONTACT};

// The run's vocabulary, importable from here as from its own modules.
pub use crate::observe::{Energy, Frame, NoObserver, Observer, Recorder, Summary, Tee};
pub use crate::settings::{RunSettings, DEFAULT_ENERGY_TOLERANCE};

use crate::error::{Error, Result};
use crate::model::Model;
use crate::scene::{Scene, WallMotion};
use crate::settings::StepperKind;
use crate::stepper::{Rk4, Verlet, Yoshida4};

/// The loop a run takes, decided once from its settings. Each loop is monomorphised for its
/// stepper, and no stepper reaches a loop that cannot run it.
enum Plan {
    /// `run::events`: every stepper, event-driven.
    Events,
    /// `run::fixed` with RK4.
    FixedRk4,
    /// `run::fixed` with velocity Verlet.
    FixedVerlet,
    /// `run::fixed` with Yoshida4.
    FixedYoshida4,
}

impl Plan {
    fn of(settings: &RunSettings) -> Plan {
        if settings.event_driven() {
            return Plan::Events;
        }
        match settings.stepper {
            StepperKind::Rk4 => Plan::FixedRk4,
            StepperKind::Verlet => Plan::FixedVerlet,
            StepperKind::Yoshida4 => Plan::FixedYoshida4,
            // Adaptive steppers are event-driven (`RunSettings::event_driven`).
            StepperKind::Dopri5 | StepperKind::Dop853 => Plan::Events,
        }
    }
}

/// Runs `scene` with `settings`, handing recorded frames to `observer`.
pub fn simulate(
    scene: &Scene,
    settings: &RunSettings,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    simulate_with(scene, settings, Model::new(scene), observer)
}

/// Like [`simulate`] with a prepared model (e.g. one with a cell-list search), built for
/// `scene` and still in its numbering (not [`Model::relabel`]led): anything else is an
/// [`Error::Invalid`] naming the field `model`.
pub fn simulate_with(
    scene: &Scene,
    settings: &RunSettings,
    model: Model,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let outcome = (|| {
        settings.validate()?;
        check_model(scene, &model)?;
        run_plan(scene, settings, model, fixed::Start::Scene, observer)
    })();
    finish(observer, outcome)
}

/// Continues the run that wrote `checkpoint` ([`Checkpoint::read`]) up to `settings.t_end`,
/// bit for bit: the frames, the final state and the summary are those of one run from the
/// start (its first frame is the checkpoint's state). `settings` are the run's own
/// (`checkpoint.settings`) with any changes: the stepper and dt must stay, the end time,
/// record cadence, tolerance, threads and checkpoint path may change.
pub fn resume(
    checkpoint: &Checkpoint,
    settings: &RunSettings,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let outcome = (|| {
        settings.validate()?;
        if settings.event_driven() {
            return Err(Error::invalid(
                "events",
                "true",
                "a checkpoint resumes at a fixed step (events = false, no rtol without dt)",
            ));
        }
        let scene = &checkpoint.scene;
        let start = fixed::Start::Checkpoint(checkpoint);
        run_plan(scene, settings, Model::new(scene), start, observer)
    })();
    finish(observer, outcome)
}

/// Tells the observer how the run ended, and gives the run's outcome (its own error first).
fn finish(observer: &mut dyn Observer, outcome: Result<Summary>) -> Result<Summary> {
    let fin = observer.finish(outcome.as_ref());
    let summary = outcome?;
    fin?;
    Ok(summary)
}

/// Runs the loop the settings pick, from `start`.
fn run_plan(
    scene: &Scene,
    settings: &RunSettings,
    mut model: Model,
    start: fixed::Start,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let plan = Plan::of(settings);
    let friction = crate::friction::Friction::of_scene(scene)?;
    if friction.is_some() && matches!(plan, Plan::Events) {
        let what = if settings.event_driven() {
            format!("{} with events", settings.stepper)
        } else {
            settings.stepper.to_string()
        };
        return Err(Error::invalid(
            "run.stepper",
            what,
            "a scene with friction or spin runs with rk4, verlet or yoshida4 at a fixed \
             step (events = false): the tangential springs are carried by those steppers \
             only",
        ));
    }
    check_periodic(scene, &model, settings)?;
    model.set_friction(friction);
    let conduction = crate::conduction::Conduction::of_scene(scene)?;
    if conduction.is_some() && matches!(plan, Plan::Events) {
        return Err(Error::invalid(
            "run.stepper",
            settings.stepper.to_string(),
            "a scene with heat conduction (conduction = true) runs with rk4, verlet or \
             yoshida4 at a fixed step (events = false)",
        ));
    }
    model.set_conduction(conduction);
    check_motion(scene, settings, &plan)?;
    match plan {
        Plan::Events => events::run_events(scene, settings, model, observer),
        Plan::FixedRk4 => fixed::run::<Rk4>(scene, settings, model, start, observer),
        Plan::FixedVerlet => fixed::run::<Verlet>(scene, settings, model, start, observer),
        Plan::FixedYoshida4 => fixed::run::<Yoshida4>(scene, settings, model, start, observer),
    }
}

// Periodic boundaries.
/// The scene's periodic box against its particles and walls ([`Scene::check_periodic`]),
/// and what runs with one: the fixed-step loops (with or without friction) on a search that
/// takes the box. The event-driven loop's contact set follows pairs by the particles' own
/// positions, without images: it is refused, naming `periodic`.
fn check_periodic(scene: &Scene, model: &Model, settings: &RunSettings) -> Result<()> {
    if scene.periodic().is_none() {
        return Ok(());
    }
    scene.check_periodic()?;
    let what = || {
        let p = scene.periodic();
        (0..3)
            .filter_map(|a| {
                p.axes[a].map(|(lo, hi)| format!("{} = [{lo:e}, {hi:e}]", crate::periodic::AXES[a]))
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    if settings.event_driven() {
        return Err(Error::invalid(
            "periodic",
            what(),
            format!(
                "a periodic scene runs at a fixed step (events = false, stepper rk4, verlet \
                 or yoshida4): the event-driven loop ({}) does not take periodic images",
                settings.stepper
            ),
        ));
    }
    if model.periodic_refused() {
        return Err(Error::invalid(
            "model",
            model.search_name(),
            "this neighbour search does not take a periodic box: build the model with \
             Model::new or a CellList",
        ));
    }
    Ok(())
}

/// Gravity and moving walls run at a fixed step: the event-driven loop drifts
/// free flight in straight lines to onsets found against fixed walls.
fn check_motion(scene: &Scene, settings: &RunSettings, plan: &Plan) -> Result<()> {
    // A piston moves under the normal reaction only (`docs/MODEL.md` §Pistons): a tangential
    // force on it would have no body to act on, and its work would leave the budget.
    let piston = |w: usize| matches!(scene.wall_motion(w), Some(WallMotion::Piston(_)));
    if let Some(w) = (0..scene.walls().len()).find(|&w| piston(w) && scene.wall_friction(w) > 0.0) {
        return Err(Error::invalid(
            format!("walls[{w}].friction"),
            scene.wall_friction(w),
            "a piston wall is frictionless (it moves under the normal reaction only); \
             give the friction to a wall with a prescribed velocity",
        ));
    }
    if matches!(plan, Plan::Events) {
        let what = format!("{} with events", settings.stepper);
        let reason = "runs at a fixed step (events = false, stepper rk4, verlet or yoshida4): \
                      the event-driven loop drifts free flight in straight lines between \
                      fixed walls";
        if let Some(g) = scene.gravity() {
            return Err(Error::invalid(
                "scene.gravity",
                format!("{:?} ({what})", [g.x, g.y, g.z]),
                format!("a scene with gravity {reason}"),
            ));
        }
        if let Some(w) = (0..scene.walls().len()).find(|&w| scene.wall_motion(w).is_some()) {
            return Err(Error::invalid(
                format!("walls[{w}].velocity"),
                what,
                format!("a scene with a moving wall {reason}"),
            ));
        }
    }
    Ok(())
}

/// The scene has particles, and the model was built for it and is in its numbering.
fn check_model(scene: &Scene, model: &Model) -> Result<()> {
    if scene.is_empty() {
        return Err(Error::invalid(
            "particles",
            "[]",
            "the scene has no particles",
        ));
    }
    if model.props.len() != scene.len() {
        return Err(Error::invalid(
            "model",
            format!("{} particles", model.props.len()),
            format!("was built for another scene: this one has {}", scene.len()),
        ));
    }
    if model.is_renumbered() {
        return Err(Error::invalid(
            "model",
            "renumbered",
            "Model::relabel has renumbered its particles: simulate_with needs one in the \
             scene's numbering (build a new Model)",
        ));
    }
    Ok(())
}
