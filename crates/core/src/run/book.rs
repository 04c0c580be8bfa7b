//! The bookkeeping both run loops share, written once: the initial state and its overlap
//! check, the tracker and the first frame, progress and interrupts, the per-step tracking
//! with the energy guard, the record cadence and the summary.
//!
//! A loop owns the stepping; everything a user sees of a run (frames, the energy stop,
//! Ctrl-C, the summary) goes through a [`Book`], so both loops show it alike.

use super::numbering::Relabelling;
use crate::contact::Wall;
use crate::error::{Error, Result};
use crate::model::{wall_reactions, Eval, Model};
use crate::observe::{
    check_step_length, energy_drift, Energy, Frame, MeltWatch, Observer, Summary, Tracker,
};
use crate::scene::Scene;
use crate::settings::RunSettings;
use crate::state::{Properties, State};
use std::sync::Arc;

/// A run's books. `Send`, so that the fixed-step loop can take it into a batch of steps on
/// the model's pool; the observer, which need not be, is passed in on the calling thread.
pub(super) struct Book<'s> {
    settings: &'s RunSettings,
    /// The constants in the scene's numbering, which frames and the summary are given in.
    scene_props: Arc<Properties>,
    /// The particles' numbering while stepping (the scene's, unless the loop renumbers).
    pub(super) numbering: Relabelling,
    tracker: Tracker,
    has_walls: bool,
    /// Whether a recorded temperature below 0 K stops the run ([`check_temperatures`]): not
    /// for a scene that may start compressed, whose U = 0 start lies below the reference
    /// isentrope, so that its U goes negative as it expands.
    check_temperature: bool,
    /// The melting watch, `None` when nothing is watched: then it costs nothing.
    melt: Option<MeltWatch>,
    /// The scene's materials without a melting curve (for the summary).
    melt_unwatched: Vec<String>,
    clock: std::time::Instant,
    /// Periodic boundaries: the box the frames wrap the positions into.
    periodic: crate::periodic::Periodic,
    /// Largest |wall force| in a recorded frame so far.
    peak_wall_force: f64,
    /// Heat conduction: the lowest temperature T0 + U/(m c_p) of any particle so far, tracked
    /// only in a scene that conducts (`None` otherwise).
    pub(super) min_temperature: Option<f64>,
}

impl<'s> Book<'s> {
    /// The initial state of `scene` for `model` (in the scene's numbering) and an empty
    /// evaluation.
    pub(super) fn initial_state(scene: &Scene, model: &Model) -> (State, Eval) {
        let mut st = State::from_scene(scene, &model.props);
        if model.friction().is_some() {
            st.rotation = Some(Box::new(crate::rotation::Rotation::from_scene(scene)));
        }
        (st, Eval::new(&model.props))
    }

    /// The overlap error of a crowded scene that does not allow overlaps, before any
    /// neighbour list is built: a pile of coincident particles would make the lists, and the
    /// time to build them, grow as N² (`neighbours::crowded_pair`, O(N log N)).
    pub(super) fn check_crowding(scene: &Scene) -> Result<()> {
        if scene.allow_initial_overlap || scene.len() < crate::neighbours::BRUTE_FORCE_BELOW {
            return Ok(());
        }
        match crate::neighbours::crowded_pair(scene.positions(), scene.radii()) {
            Some(pair) => scene.check_overlaps(std::iter::once(pair)),
            None => Ok(()),
        }
    }

    /// The outcome of the first evaluation, after the initial-overlap check: an overlap the
    /// scene does not allow is reported as such, even when it is deep enough to break the
    /// EOS first (the evaluation would otherwise report `EosRange` at t = 0). `pairs` must
    /// hold every pair that can touch.
    pub(super) fn check_initial_overlaps(
        scene: &Scene,
        first: Result<()>,
        in_contact: bool,
        pairs: impl Iterator<Item = (usize, usize)>,
    ) -> Result<()> {
        if !scene.allow_initial_overlap && (first.is_err() || in_contact) {
            scene.check_overlaps(pairs)?;
        }
        first
    }

    /// The books of a run of `scene` with its tracker, melting watch and largest wall force
    /// so far, before their first frame ([`Book::open`], [`Book::resume`]).
    fn with(
        settings: &'s RunSettings,
        scene: &Scene,
        scene_props: Arc<Properties>,
        numbering: Relabelling,
        tracker: Tracker,
        melt: Option<MeltWatch>,
        peak_wall_force: f64,
    ) -> Book<'s> {
        let melt_unwatched = if settings.on_melt == crate::settings::OnMelt::Ignore {
            Vec::new()
        } else {
            MeltWatch::unwatched(scene.materials())
        };
        Book {
            settings,
            scene_props,
            numbering,
            tracker,
            has_walls: !scene.walls().is_empty(),
            check_temperature: !scene.allow_initial_overlap,
            melt,
            melt_unwatched,
            clock: std::time::Instant::now(),
            periodic: *scene.periodic(),
            peak_wall_force,
            min_temperature: scene.conduction().then_some(f64::INFINITY),
        }
    }

    /// The lowest temperature so far, with the state `st` (a no-op without conduction).
    fn note_min_temperature(&mut self, st: &State) {
        if let Some(m) = &mut self.min_temperature {
            let props = &self.numbering.props;
            for (i, &u) in st.internal_energy.iter().enumerate() {
                *m = m.min(props.temperature(i, u));
            }
        }
    }

    /// Opens the books at the initial state `(st, ev)`, in the numbering `numbering`: the
    /// tracker starts there, the observer gets the first frame, and the clock starts.
    pub(super) fn open(
        settings: &'s RunSettings,
        scene: &Scene,
        scene_props: Arc<Properties>,
        numbering: Relabelling,
        (st, ev): (&State, &Eval),
        walls: &[Wall],
        observer: &mut dyn Observer,
    ) -> Result<Book<'s>> {
        let mut tracker = Tracker::new(st, &numbering.props, ev);
        let e = tracker.observe(0.0, st, ev, &numbering.props);
        let mut melt = MeltWatch::new(scene.materials(), &numbering.props, settings.on_melt);
        if let Some(w) = &mut melt {
            let original = &numbering.original;
            let scene_index = |k: usize| original.as_ref().map_or(k, |o| o[k] as usize);
            w.observe(0.0, (st, ev), &numbering.props, scene_index)
                .map_err(|err| numbering.error(err))?;
        }
        let mut book = Book::with(settings, scene, scene_props, numbering, tracker, melt, 0.0);
        book.note_min_temperature(st);
        book.frame(observer, walls, 0, 0.0, st, ev, e)?;
        Ok(Book {
            clock: std::time::Instant::now(),
            ..book
        })
    }

    /// Opens the books of a run resumed from a checkpoint at step `step`, time `time`, in
    /// the state `(st, ev)` whose tracking so far is `tracker`: the observer gets that state
    /// as its first frame.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn resume(
        settings: &'s RunSettings,
        scene: &Scene,
        scene_props: Arc<Properties>,
        numbering: Relabelling,
        (tracker, melt_state, peak_wall_force): (
            Tracker,
            Option<super::checkpoint::MeltState>,
            f64,
        ),
        (st, ev): (&State, &Eval),
        (step, time): (u64, f64),
        walls: &[Wall],
        observer: &mut dyn Observer,
    ) -> Result<Book<'s>> {
        let e = tracker.last_energy();
        let mut melt = MeltWatch::new(scene.materials(), &numbering.props, settings.on_melt);
        if let (Some(w), Some(m)) = (&mut melt, melt_state) {
            w.restore(m.melted, m.max_homologous, m.events);
        }
        let mut book = Book::with(
            settings,
            scene,
            scene_props,
            numbering,
            tracker,
            melt,
            peak_wall_force,
        );
        book.frame(observer, walls, step, time, st, ev, e)?;
        Ok(book)
    }

    /// The tracker's scalars and the melting watch's state, for a checkpoint.
    pub(super) fn tracked(&self) -> super::checkpoint::Tracked<'_> {
        let mut scalars = self.tracker.scalars();
        scalars.push(("book.peak_wall_force", self.peak_wall_force));
        if let Some(m) = self.min_temperature {
            scalars.push(("book.min_temperature", m));
        }
        (scalars, self.melt.as_ref().map(|w| w.state()))
    }

    /// Reports progress and stops with [`Error::Interrupted`] when the observer asks.
    pub(super) fn poll(&self, observer: &mut dyn Observer, steps: u64, time: f64) -> Result<()> {
        observer.progress(steps);
        if observer.interrupted() {
            return Err(Error::Interrupted { time, steps });
        }
        Ok(())
    }

    /// [`Book::poll`] for a loop whose step count is not known in advance: progress is
    /// reported with the time reached ([`Observer::progress_in_time`]).
    pub(super) fn poll_at(
        &self,
        observer: &mut dyn Observer,
        steps: u64,
        time: f64,
        t_end: f64,
    ) -> Result<()> {
        observer.progress_in_time(steps, time, t_end);
        if observer.interrupted() {
            return Err(Error::Interrupted { time, steps });
        }
        Ok(())
    }

    /// Tracks the state after a step that ended at `t` (`dt` the step taken): the state is
    /// finite, the peaks, contact times and errors, the energy guard, and with
    /// `next = Some(dt)` the length of the next step ([`check_step_length`]), all in one
    /// sweep over the particles ([`Tracker::observe_step`]). Errors come in that order.
    pub(super) fn track(
        &mut self,
        model: &Model,
        t: f64,
        (st, ev): (&State, &Eval),
        dt: f64,
        next: Option<f64>,
    ) -> Result<Energy> {
        let props = &self.numbering.props;
        let next = next.map(|h| (self.has_walls, h));
        let (e, too_long) = self
            .tracker
            .observe_step(model.pool(), t, st, ev, props, next)?;
        if let Some(tol) = self.settings.energy_tolerance {
            if e.relative_error > tol {
                return Err(energy_drift(ev, t, e.relative_error, tol, dt));
            }
        }
        if let (true, Some((has_walls, h))) = (too_long, next) {
            check_step_length(st, props, has_walls, t, h)?;
        }
        if let Some(w) = &mut self.melt {
            let original = &self.numbering.original;
            let scene_index = |k: usize| original.as_ref().map_or(k, |o| o[k] as usize);
            w.observe(t, (st, ev), props, scene_index)?;
        }
        self.note_min_temperature(st);
        Ok(e)
    }

    /// Hands the state after step `step` to the observer when a frame is due: every
    /// `record_every` steps, and at the `last` step.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn record(
        &mut self,
        observer: &mut dyn Observer,
        walls: &[Wall],
        step: u64,
        time: f64,
        (st, ev): (&State, &Eval),
        energy: Energy,
        last: bool,
    ) -> Result<()> {
        if step.is_multiple_of(self.settings.record_every) || last {
            self.frame(observer, walls, step, time, st, ev, energy)?;
        }
        Ok(())
    }

    /// One frame, in the scene's numbering, with the force each of `walls` feels.
    #[allow(clippy::too_many_arguments)]
    fn frame(
        &mut self,
        observer: &mut dyn Observer,
        walls: &[Wall],
        step: u64,
        time: f64,
        st: &State,
        ev: &Eval,
        energy: Energy,
    ) -> Result<()> {
        let (state, eval) = self.numbering.scene_order(st, ev);
        // Only for a run whose energy is still accurate: T < 0 then comes from a heat
        // capacity too small for the run's error in U. A run past its stability limit
        // (energy error ≥ the default tolerance) reaches negative U by its own fault, and
        // its own guards name that.
        if self.check_temperature
            && energy.relative_error < crate::settings::DEFAULT_ENERGY_TOLERANCE
        {
            check_temperatures(&state, &self.scene_props, time)?;
        }
        let mut wall_force = Vec::new();
        if !walls.is_empty() {
            wall_reactions(
                walls,
                &state.position,
                &self.scene_props,
                &eval.pressure,
                Some(&eval.viscous),
                &mut wall_force,
            );
            for f in &wall_force {
                self.peak_wall_force = self.peak_wall_force.max(f.norm());
            }
        }
        observer.frame(&Frame {
            step,
            time,
            state: &state,
            eval: &eval,
            props: &self.scene_props,
            energy,
            periodic: self.periodic,
            walls,
            wall_force: &wall_force,
        })
    }

    /// Follows a renumbering of the particles: new particle k is old particle `order[k]`.
    /// `st` and `ev` are renumbered with the books, so that the tracked errors keep their
    /// origin ([`Tracker`]'s `ErrorBase`).
    pub(super) fn renumber(&mut self, order: &[u32], st: &mut State, ev: &mut Eval) {
        let before = Tracker::sums(st, &self.numbering.props);
        st.permute(order);
        ev.permute(order);
        self.numbering.permute(order);
        self.tracker
            .permute(order, before, st, &self.numbering.props);
        if let Some(w) = &mut self.melt {
            w.permute(order);
        }
    }

    /// Closes the books: the summary of a run that took `steps` steps (`dt` the step it
    /// reports) and `evaluations` right-hand sides, ending in `(st, ev)`.
    pub(super) fn close(
        self,
        (st, ev): (&State, &Eval),
        dt: f64,
        steps: u64,
        evaluations: u64,
        search: &str,
    ) -> Summary {
        let wall_time = self.clock.elapsed().as_secs_f64();
        let (st, _) = self.numbering.scene_order(st, ev);
        let (max_homologous, melted) = match self.melt {
            Some(w) => {
                let (h, events) = w.finish();
                (Some(h), events)
            }
            None => (None, Vec::new()),
        };
        let peak_wall_force = self.peak_wall_force;
        let min_temperature = self.min_temperature;
        let summary = self.tracker.into_summary(
            self.settings,
            dt,
            steps,
            evaluations,
            &st,
            &self.scene_props,
            wall_time,
            search,
        );
        Summary {
            max_homologous_temperature: max_homologous,
            melted,
            melt_unwatched: self.melt_unwatched,
            peak_wall_force,
            conduction: crate::observe::ConductionSummary {
                min_temperature,
                heat_flow: st.wall_heat.clone(),
                heat_to_walls: st.wall_heat.iter().sum(),
            },
            ..summary
        }
    }
}

/// Stops a run whose recorded temperature T0 + U/(m c_p) is below 0 K: no output holds one
/// (nor the NaN entropy it comes with). From a start at rest on the reference state, U stays
/// at or above the reference isentrope's, which is ≥ 0, up to the run's error in U; T < 0 then
/// means that m c_p T0 is below that error, a specific heat far below any solid's
/// (`Error::HeatCapacityTooSmall`).
pub(super) fn check_temperatures(st: &State, props: &Properties, time: f64) -> Result<()> {
    for (i, &u) in st.internal_energy.iter().enumerate() {
        let temp = props.temperature(i, u);
        if temp < 0.0 {
            let heat = props.specific_heat[i] * props.mass[i];
            return Err(Error::HeatCapacityTooSmall {
                particle: i,
                time,
                quantity: "temperature",
                value: temp,
                heat_capacity: heat,
                internal_energy: u,
                reserve: heat * props.t0[i],
            });
        }
    }
    Ok(())
}
