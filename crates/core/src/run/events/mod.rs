//! Event-driven integration: contact onsets, separations and pressure peaks are located by
//! root finding and steps land on them; contact-free intervals are one exact drift.
//!
//! `docs/MODEL.md` §Events. Between events the set of active contacts is fixed, and the
//! right-hand side is evaluated over that set with the analytic (compression-branch) formulas,
//! so it is C^∞ inside a segment: the kink (or jump) of the force at d = r_i + r_j is never
//! stepped over, and every stepper keeps its order. Three kinds of event:
//!
//! * onset of an inactive pair (gap g = d - r_i - r_j, or h - r for a wall, crosses 0 downward);
//! * separation of an active pair (g crosses 0 upward);
//! * a pressure peak of a particle (its volume rate V' crosses 0 upward): landing there makes
//!   the tracked peak pressure, density and temperature exact, not sampled.
//!
//! A step whose end state shows a sign change is retaken from its start with the step size
//! found by Illinois (modified regula falsi) on h ↦ g(step(y0, h)); the retaken steps use the
//! same formula, so the landing state is a genuine step of the method. With no contact
//! anywhere, the earliest onset is predicted exactly (a quadratic in time per pair, linear per
//! wall) and the particles drift straight to it.
//!
//! The gaps are watched over candidate pairs ([`contacts::Candidates`]): every pair below
//! [`crate::neighbours::BRUTE_FORCE_BELOW`] particles, else the pairs of a cell list with a
//! skin. Every step still shares one step size across the scene, so event-driven runs suit
//! accuracy-critical scenes of up to a few thousand particles; large beds use the fixed-step
//! steppers.
//!
//! * `contacts`: the active set, the candidates, the events and their gap functions;
//! * `rhs`: the right-hand side over a fixed contact set;
//! * `integrator`: the Runge–Kutta tableaus and symplectic compositions inside a segment;
//! * `locate`: the root finding that lands a step on an event;
//! * `step_control`: the episode's first step, adaptive accept/reject, the Zeno guard.

mod contacts;
mod dense;
mod integrator;
mod locate;
mod rhs;
mod step_control;

use crate::settings::DEFAULT_MAX_STEPS;
pub use crate::settings::DEFAULT_RTOL;

use crate::error::{Error, Result};
use crate::model::{Eval, Model};
use crate::observe::{Observer, Summary};
use crate::run::book::Book;
use crate::run::numbering::Relabelling;
use crate::scene::Scene;
use crate::settings::RunSettings;
use crate::state::State;
use contacts::{detect, earliest_onset, geometric_set, Candidates, ContactSet, EventKind};
use integrator::Integrator;
use locate::locate;
use step_control::{episode_step, StepControl, ZenoGuard};

/// Runs `scene` event-driven. Called by [`crate::run::simulate`].
pub fn run_events(
    scene: &Scene,
    settings: &RunSettings,
    model: Model,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    crate::run::resolution::check_resolution(scene, None, settings.t_end)?;
    Book::check_crowding(scene)?;
    let props = std::sync::Arc::new(model.props.clone());
    let rtol = settings.rtol.unwrap_or(DEFAULT_RTOL);
    let it = Integrator::new(&model, settings, scene, rtol);
    let (mut st, mut ev) = Book::initial_state(scene, &model);
    let mut cand = Candidates::new(&props.radius);
    cand.refresh(&st.position, &props.radius);
    let set = geometric_set(&model, &cand, &st);
    let first = it.rhs.eval(&set, &st, 0.0, &mut ev);
    let mut pairs = Vec::new();
    if !set.is_empty() {
        cand.for_each_pair(|i, j| pairs.push((i, j)));
    }
    Book::check_initial_overlaps(scene, first, !set.is_empty(), pairs.into_iter())?;
    if crate::run::start::start_energies(scene, &props, &mut st, &ev) {
        it.rhs.eval(&set, &st, 0.0, &mut ev)?;
    }
    crate::run::start::check_start(&props, &st, &ev)?;
    let numbering = Relabelling::new(&props);
    let walls = model.walls().to_vec();
    let mut book = Book::open(
        settings,
        scene,
        props,
        numbering,
        (&st, &ev),
        &walls,
        observer,
    )?;
    let mut run = Segments::new(
        &model,
        it,
        cand,
        set,
        st,
        ev,
        StepControl::new(settings, rtol),
    );
    let t_end = settings.t_end;
    let mut steps = 0u64;
    let budget = settings.max_steps.unwrap_or(DEFAULT_MAX_STEPS);
    while run.t < t_end {
        book.poll_at(observer, steps, run.t, t_end)?;
        if steps >= budget {
            return Err(Error::StepBudget {
                time: run.t,
                t_end,
                budget,
                dt: run.h_step,
            });
        }
        if run.set.is_empty() {
            run.drift(t_end)?;
        } else if !run.contact_step(settings, t_end)? {
            continue;
        }
        steps += 1;
        let e = book.track(&model, run.t, (&run.st, &run.ev), run.h_step, None)?;
        book.record(
            observer,
            &walls,
            steps,
            run.t,
            (&run.st, &run.ev),
            e,
            run.t >= t_end,
        )?;
    }
    let dt = match settings.dt {
        Some(dt) => dt,
        None if run.h_contact_max > 0.0 => run.h_contact_max,
        None => run.h_step,
    };
    let search = if run.cand.cells.is_some() {
        "cell-list (event-driven)"
    } else {
        "all-pairs (event-driven)"
    };
    let evaluations = run.it.evaluations;
    Ok(book.close((&run.st, &run.ev), dt, steps, evaluations, search))
}

/// The event-driven loop's state between steps: the state, the active contacts, the
/// candidates, the step sizes and the guards.
struct Segments<'m> {
    model: &'m Model,
    it: Integrator<'m>,
    cand: Candidates,
    set: ContactSet,
    st: State,
    ev: Eval,
    /// The trial state of a contact step.
    y1: State,
    ev1: Eval,
    t: f64,
    /// The step proposed for the next contact step: NaN between contact episodes.
    h_prop: f64,
    /// The step just taken (reported by an energy-error stop).
    h_step: f64,
    /// The largest step taken in contact (the summary's dt).
    h_contact_max: f64,
    events: Vec<(EventKind, f64)>,
    at_start: Vec<EventKind>,
    /// Couples switched at the start of the current step (cleared whenever t advances).
    switched_at_t: Vec<EventKind>,
    hits: Vec<EventKind>,
    control: StepControl,
    zeno: ZenoGuard,
}

impl<'m> Segments<'m> {
    fn new(
        model: &'m Model,
        it: Integrator<'m>,
        cand: Candidates,
        set: ContactSet,
        st: State,
        ev: Eval,
        control: StepControl,
    ) -> Self {
        let n = st.len();
        Segments {
            model,
            it,
            cand,
            set,
            y1: State::zeros(n),
            ev1: Eval::new(&model.props),
            st,
            ev,
            t: 0.0,
            h_prop: f64::NAN,
            h_step: 0.0,
            h_contact_max: 0.0,
            events: Vec::new(),
            at_start: Vec::new(),
            switched_at_t: Vec::new(),
            hits: Vec::new(),
            control,
            zeno: ZenoGuard::default(),
        }
    }

    /// Free flight: one exact drift to the next onset (or the end), cut where the candidate
    /// list would go stale.
    fn drift(&mut self, t_end: f64) -> Result<()> {
        let props = &self.model.props;
        let st = &mut self.st;
        self.cand.refresh(&st.position, &props.radius);
        let tau = earliest_onset(self.model, &self.cand, st, &mut self.hits);
        let v_max = (0..st.len())
            .map(|i| (st.momentum[i] * props.inv_mass[i]).norm())
            .fold(0.0, f64::max);
        let cut = self.cand.max_drift(v_max);
        let (tau, hit) = if cut < tau { (cut, false) } else { (tau, true) };
        let t_next = if self.t + tau < t_end {
            self.t + tau
        } else {
            t_end
        };
        let dt = t_next - self.t;
        self.h_step = dt;
        for i in 0..st.len() {
            st.position[i] += st.momentum[i] * (props.inv_mass[i] * dt);
        }
        self.t = t_next;
        if self.t < t_end && hit {
            for &e in &self.hits {
                self.set.toggle(e);
            }
        }
        self.it.rhs.eval(&self.set, st, self.t, &mut self.ev)?;
        self.h_prop = f64::NAN;
        Ok(())
    }

    /// One step in contact, landing on the earliest event inside it. Returns `false` when
    /// couples already past their event at the step start were switched there instead, and
    /// the step is to be redone.
    fn contact_step(&mut self, settings: &RunSettings, t_end: f64) -> Result<bool> {
        let (model, t) = (self.model, self.t);
        if self.h_prop.is_nan() {
            let rtol = self.it.rtol;
            self.h_prop = episode_step(settings, self.control.adaptive, rtol, model, &self.ev);
        }
        let h_try = self.h_prop.min(t_end - t);
        let mut h = self.control.step(
            &mut self.it,
            &self.set,
            (&self.st, &self.ev),
            t,
            t_end,
            h_try,
            &mut self.h_prop,
            (&mut self.y1, &mut self.ev1),
        )?;
        self.cand.refresh(&self.y1.position, &model.props.radius);
        detect(
            model,
            &self.cand,
            &self.set,
            &self.st,
            &self.ev,
            &self.y1,
            &self.ev1,
            true,
            &mut self.events,
            &mut self.at_start,
        );
        // A couple switched here already would only be switched back: a pair touching at
        // exactly zero gap that its contact pushes apart while its neighbours push it
        // together (dense pre-compressed beds) flipped on and off at the same t forever. It
        // keeps its state for this step instead.
        let switched = &self.switched_at_t;
        self.at_start.retain(|e| !switched.contains(e));
        self.zeno.drop_held(&mut self.at_start, &mut self.events);
        if !self.at_start.is_empty() {
            // A couple whose state was already past its event at the step start: switch it
            // there and redo the step.
            for &e in &self.at_start {
                self.set.toggle(e);
            }
            self.switched_at_t.extend_from_slice(&self.at_start);
            self.it.rhs.eval(&self.set, &self.st, t, &mut self.ev)?;
            return Ok(false);
        }
        self.switched_at_t.clear();
        let h_tried = h;
        if !self.events.is_empty() {
            h = locate(
                &mut self.it,
                model,
                &self.cand,
                &self.set,
                &self.st,
                &self.ev,
                t,
                h,
                &mut self.events,
                &mut self.y1,
                &mut self.ev1,
            )?;
            for &(e, _) in &self.events {
                self.set.toggle(e);
            }
            if self
                .events
                .iter()
                .any(|(e, _)| !matches!(e, EventKind::Peak(_)))
            {
                self.h_prop = f64::NAN;
            }
        }
        self.zeno.after_step(&self.events, h, h_tried);
        self.h_step = h;
        self.h_contact_max = self.h_contact_max.max(h);
        self.t = if t + h >= t_end { t_end } else { t + h };
        std::mem::swap(&mut self.st, &mut self.y1);
        if self.set.is_empty() || !self.events.is_empty() {
            self.it
                .rhs
                .eval(&self.set, &self.st, self.t, &mut self.ev1)?;
        }
        std::mem::swap(&mut self.ev, &mut self.ev1);
        Ok(true)
    }
}
