//! The fixed-step loop: RK4, velocity Verlet and Yoshida4 at one step size, in batches of
//! steps on the model's thread pool.

use super::book::Book;
use super::checkpoint::{Checkpoint, Writer};
use super::numbering::Relabelling;
use super::step_size::{fixed_steps, step_count};
use crate::error::{Error, Result};
use crate::model::{Eval, Model};
use crate::observe::{check_step_length, Energy, Observer, Summary, Tracker};
use crate::scene::Scene;
use crate::settings::RunSettings;
use crate::state::State;
use crate::stepper::Stepper;

/// The loop steps at most this long between two calls of [`Observer::interrupted`] (and
/// between recorded frames it steps in batches of this length).
const BATCH_TIME: std::time::Duration = std::time::Duration::from_millis(20);

/// Where a fixed-step run starts.
#[derive(Clone, Copy)]
pub(super) enum Start<'c> {
    /// The scene's initial state, at t = 0.
    Scene,
    /// A checkpoint's state, at its step and time (`run::resume`).
    Checkpoint(&'c Checkpoint),
}

/// Runs `scene` at a fixed step with stepper `S`, from `start`.
pub(super) fn run<S: Stepper + Send>(
    scene: &Scene,
    settings: &RunSettings,
    mut model: Model,
    start: Start,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let (dt, n_steps) = match start {
        Start::Scene => fixed_steps(settings, scene)?,
        Start::Checkpoint(c) => resumed_steps(c, settings)?,
    };
    let t_end = settings.t_end;
    super::resolution::check_resolution(scene, Some(dt), t_end)?;
    model.set_threads(settings.threads)?;
    let (mut st, mut ev, mut book, (mut k, mut t)) = match start {
        Start::Scene => begin::<S>(scene, settings, &mut model, dt, observer)?,
        Start::Checkpoint(c) => resume_at(c, scene, settings, &mut model, observer)?,
    };
    let mut stepper = S::new(&model);
    let checkpoints = Writer::of(scene, settings, dt);
    let pool = model.pool().clone();
    let record_every = settings.record_every;
    // Steps between two looks at the batch's clock: every step for scenes whose steps may be
    // slow (a 10⁶-sphere step takes ~0.1 s, and a batch must end within ~20 ms of its last
    // step), every 16 for small ones, whose steps take well under a microsecond.
    let clock_stride: u64 = if st.len() >= 256 { 1 } else { 16 };
    while k < n_steps {
        if let Err(e) = book.poll(observer, k, t) {
            // An interrupted run keeps its state at this step boundary to resume from.
            if let Some(w) = &checkpoints {
                let original = book.numbering.original.as_deref();
                w.write((k, t), original, (&st, &ev), model.search(), book.tracked())?;
            }
            return Err(e);
        }
        // The steps up to the next recorded frame (or checkpoint), or [`BATCH_TIME`] of them,
        // in one go on the model's pool (`parallel::in_pool`): the stepping thread hands the
        // passes to the pool's threads once per batch rather than once per pass. Observers
        // are called between batches, on the calling thread.
        let mut until = (k / record_every + 1)
            .saturating_mul(record_every)
            .min(n_steps);
        if let Some(due) = checkpoints.as_ref().and_then(|w| w.next_due(k)) {
            until = until.min(due);
        }
        let (st_ref, ev_ref, model_ref) = (&mut st, &mut ev, &mut model);
        let (stepper_ref, book_ref) = (&mut stepper, &mut book);
        let batch = crate::parallel::in_pool(&pool, || -> Result<(u64, f64, Energy)> {
            let started = std::time::Instant::now();
            let (mut k, mut t) = (k, t);
            loop {
                k += 1;
                let t_next = if k == n_steps { t_end } else { k as f64 * dt };
                stepper_ref.step(model_ref, st_ref, ev_ref, t, t_next - t)?;
                t = t_next;
                if S::RELABELS {
                    if let Some(order) = model_ref.relabel() {
                        book_ref.renumber(&order, st_ref, ev_ref);
                        stepper_ref.relabel(&order);
                    }
                }
                let next = (k < n_steps).then_some(dt);
                let e = book_ref.track(model_ref, t, (st_ref, ev_ref), dt, next)?;
                if k == until || (k % clock_stride == 0 && started.elapsed() >= BATCH_TIME) {
                    return Ok((k, t, e));
                }
            }
        });
        let (k_done, t_done, e) = batch.map_err(|err| book.numbering.error(err))?;
        (k, t) = (k_done, t_done);
        book.record(observer, model.walls(), k, t, (&st, &ev), e, k == n_steps)?;
        if let Some(w) = checkpoints.as_ref().filter(|w| w.due(k, n_steps)) {
            let original = book.numbering.original.as_deref();
            w.write((k, t), original, (&st, &ev), model.search(), book.tracked())?;
        }
    }
    let evaluations = n_steps * settings.stepper.evaluations_per_step() as u64;
    Ok(book.close((&st, &ev), dt, n_steps, evaluations, model.search_name()))
}

/// A fresh run's start: the initial state and its checks, the numbering the steps run in,
/// and the books opened at step 0.
fn begin<'s, S: Stepper>(
    scene: &Scene,
    settings: &'s RunSettings,
    model: &mut Model,
    dt: f64,
    observer: &mut dyn Observer,
) -> Result<(State, Eval, Book<'s>, (u64, f64))> {
    Book::check_crowding(scene)?;
    let scene_props = std::sync::Arc::new(model.props.clone());
    let (mut st, mut ev) = Book::initial_state(scene, model);
    let first = model.evaluate(
        &st.position,
        &st.momentum,
        &st.internal_energy,
        0.0,
        S::needs_volume_rate(),
        &mut ev,
    );
    // The neighbour lists hold every pair that can touch: no O(N²) scan.
    let pairs = model.search().lists().pairs();
    Book::check_initial_overlaps(scene, first, ev.particles_in_contact > 0, pairs)?;
    if super::start::start_energies(scene, &model.props, &mut st, &ev) {
        let with_rate = S::needs_volume_rate();
        model.evaluate(
            &st.position,
            &st.momentum,
            &st.internal_energy,
            0.0,
            with_rate,
            &mut ev,
        )?;
    }
    super::start::check_start(&model.props, &st, &ev)?;
    // The numbering the steps run in (`Relabelling`), from the start, so that the tracked
    // sums run in one order from the first step on; frames, errors and the summary are given
    // in the scene's.
    let mut numbering = Relabelling::new(&scene_props);
    if S::RELABELS {
        if let Some(order) = model.relabel() {
            st.permute(&order);
            ev.permute(&order);
            numbering.permute(&order);
        }
    }
    let has_walls = !scene.walls().is_empty();
    check_step_length(&st, &numbering.props, has_walls, 0.0, dt).map_err(|e| numbering.error(e))?;
    let book = Book::open(
        settings,
        scene,
        scene_props,
        numbering,
        (&st, &ev),
        model.walls(),
        observer,
    )?;
    Ok((st, ev, book, (0, 0.0)))
}

/// A resumed run's start: the checkpoint's state, numbering, neighbour lists and tracking,
/// and the books opened at its step.
fn resume_at<'s>(
    c: &Checkpoint,
    scene: &Scene,
    settings: &'s RunSettings,
    model: &mut Model,
    observer: &mut dyn Observer,
) -> Result<(State, Eval, Book<'s>, (u64, f64))> {
    let scene_props = std::sync::Arc::new(model.props.clone());
    model
        .resume(c.original.as_deref(), c.search.clone())
        .map_err(|why| Error::Io {
            path: settings.checkpoint.clone().unwrap_or_default(),
            message: why,
        })?;
    let numbering = Relabelling {
        original: c.original.clone(),
        props: std::sync::Arc::new(model.props.clone()),
    };
    let (st, ev) = (c.state.clone(), c.eval.clone());
    let tracker = Tracker::restored(&st, &numbering.props, &ev, &|name| c.tracked(name))?;
    // Moving walls where they are at the checkpoint's time.
    model.move_walls(c.time);
    model.place_pistons(&st.pistons);
    let peak_wall_force = c.tracked("book.peak_wall_force")?;
    let mut book = Book::resume(
        settings,
        scene,
        scene_props,
        numbering,
        (tracker, c.melt.clone(), peak_wall_force),
        (&st, &ev),
        (c.step, c.time),
        model.walls(),
        observer,
    )?;
    if book.min_temperature.is_some() {
        book.min_temperature = Some(c.tracked("book.min_temperature")?);
    }
    Ok((st, ev, book, (c.step, c.time)))
}

/// The step and step count of a run resumed from `c` with `settings`: the checkpoint's
/// step (a `dt` of the settings must be it), and t_end after the checkpoint's time.
fn resumed_steps(c: &Checkpoint, settings: &RunSettings) -> Result<(f64, u64)> {
    let dt = c.dt();
    if let Some(asked) = settings.dt.filter(|&h| h != dt) {
        return Err(Error::invalid(
            "dt",
            asked,
            format!("a run resumed from a checkpoint steps at its dt = {dt:e} s"),
        ));
    }
    if settings.stepper != c.settings.stepper {
        return Err(Error::invalid(
            "stepper",
            settings.stepper.to_string(),
            format!(
                "the checkpoint was written by a {} run, which a resumed run continues",
                c.settings.stepper
            ),
        ));
    }
    if settings.t_end <= c.time {
        return Err(Error::invalid(
            "t_end",
            settings.t_end,
            format!("must be after the checkpoint's time {:e} s", c.time),
        ));
    }
    let n_steps = step_count(dt, settings.t_end)?.max(c.step + 1);
    if let Some(budget) = settings.max_steps.filter(|&b| n_steps > b) {
        return Err(Error::invalid(
            "max_steps",
            budget,
            format!("t_end/dt = {n_steps} steps at dt = {dt:e} s is over this budget"),
        ));
    }
    Ok((dt, n_steps))
}
