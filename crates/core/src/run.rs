//! The run loop: settings, the per-step tracker, observers (recording, logging) and
//! [`simulate`].
//!
//! Peaks, contact times and the energy error are tracked at every step, whatever is recorded;
//! full frames are handed to observers only every `record_every` steps (plus the first and
//! the last state).

use crate::error::{require_non_negative, require_positive, Error, Result};
use crate::model::{Eval, Model};
use crate::scene::Scene;
use crate::state::{Properties, State};
use crate::stepper::{Rk4, Stepper, StepperKind, Verlet, Yoshida4};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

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
}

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
        if let Some(rtol) = self.rtol {
            if !(rtol.is_finite() && rtol > 0.0 && rtol < 1.0) {
                return Err(Error::invalid("rtol", rtol, "must be finite and in (0, 1)"));
            }
        }
        Ok(())
    }

    /// Whether the run is event-driven: asked for, an adaptive stepper, or a tolerance with
    /// no fixed step (the cheapest way to meet a tolerance is always event-driven).
    pub fn event_driven(&self) -> bool {
        self.events || self.stepper.adaptive() || (self.rtol.is_some() && self.dt.is_none())
    }

    /// The fixed step of a fixed-step run: `dt`, or [`auto_dt_for`] the scene and stepper.
    pub fn step_size(&self, scene: &Scene) -> f64 {
        self.dt.unwrap_or_else(|| auto_dt_for(scene, self.stepper))
    }
}

/// Steps per shortest contact time in the automatic step size.
pub const AUTO_DT_STEPS_PER_CONTACT: f64 = 2000.0;

/// The automatic step: `dt = t_c / 2000` with `t_c = π r / (3 c)` the smallest linearised
/// contact half-period over the particles (`docs/MODEL.md` §Automatic step). For small
/// overlaps a sphere in contact is a linear spring of stiffness 9 K V0 / (2 r²), whose
/// half-period with the reduced mass of two equal spheres is π r / (3 c); it is 4.58 μs for
/// the paper's spheres, whose measured contact lasts 4.41 μs. The step is further limited so
/// that no particle moves more than 1e-4 of its radius per step.
pub fn auto_dt(scene: &Scene) -> f64 {
    let mats = scene.materials();
    let mut dt = f64::INFINITY;
    for i in 0..scene.len() {
        let m = &mats[scene.material_indices()[i] as usize];
        let r = scene.radii()[i];
        let tc = std::f64::consts::PI * r / (3.0 * m.sound_speed);
        dt = dt.min(tc / AUTO_DT_STEPS_PER_CONTACT);
        let v = scene.velocities()[i].norm();
        if v > 0.0 {
            dt = dt.min(1e-4 * r / v);
        }
    }
    if dt.is_finite() {
        dt
    } else {
        1e-9
    }
}

/// How much smaller than [`auto_dt`] the automatic step of the fixed-step symplectic
/// steppers is on a scene that may start compressed (`allow_initial_overlap`): Verlet 10,
/// Yoshida4 20.
///
/// Why: a particle already under pressure that touches a new partner (or a wall) sees its
/// force jump (`docs/MODEL.md`, force jump at onset), and a fixed step that straddles the jump
/// makes an energy error of first order in dt per onset. RK4's four stages average the jump
/// out well enough at `auto_dt`; Verlet's two half-kicks and Yoshida4's oversized sub-steps
/// do not. Measured by `thermodem stress` on pre-compressed fcc beds in a box (32, 108 and
/// 256 spheres, `docs/STABILITY.md`): at `auto_dt` Verlet reaches max ΔE/E_ref 0.7–2.1e-3
/// and Yoshida4 1.9–3.3e-3, over the default tolerance 1e-3; at these divisors they stay at
/// or below about 1.4e-4 and 2.7e-4. Event-driven runs land on the onsets instead and are not
/// affected.
pub fn precompressed_divisor(stepper: StepperKind) -> f64 {
    match stepper {
        StepperKind::Verlet => 10.0,
        StepperKind::Yoshida4 => 20.0,
        _ => 1.0,
    }
}

/// The automatic fixed step for `stepper` on `scene`: [`auto_dt`], divided by
/// [`precompressed_divisor`] when the scene may start compressed.
pub fn auto_dt_for(scene: &Scene, stepper: StepperKind) -> f64 {
    if scene.allow_initial_overlap {
        auto_dt(scene) / precompressed_divisor(stepper)
    } else {
        auto_dt(scene)
    }
}

/// Energy totals of one state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Energy {
    /// Σ p²/2m [J].
    pub kinetic: f64,
    /// Σ U [J].
    pub internal: f64,
    /// kinetic + internal [J].
    pub total: f64,
    /// |total - E0| / E_ref, with E_ref = max(|E0|, K0 + W0) (see [`energy_reference`]).
    pub relative_error: f64,
}

/// Neumaier's compensated sum, so the energy bookkeeping does not add its own round-off.
pub(crate) fn compensated_sum(values: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut c) = (0.0f64, 0.0f64);
    for x in values {
        neumaier_add(&mut s, &mut c, x);
    }
    s + c
}

/// One term of Neumaier's sum: `s` the running sum, `c` its compensation (the result is
/// `s + c`).
#[inline(always)]
fn neumaier_add(s: &mut f64, c: &mut f64, x: f64) {
    let t = *s + x;
    *c += if s.abs() >= x.abs() {
        (*s - t) + x
    } else {
        (x - t) + *s
    };
    *s = t;
}

/// The energy that relative energy errors are measured against: max(|E0|, K0 + W0), with K0
/// the initial kinetic energy and W0 the elastic energy stored in the initial compression,
/// the work Σ (U_i - σ_i) the particles can do expanding back to their rest volumes along
/// their isentropes (σ_i the EOS's entropy coordinate; zero for uncompressed particles).
///
/// |E0| alone fails for a pre-compressed bed at rest: U = 0 at t = 0, so E0 = 0 and the
/// "relative" error would be the absolute error in joules, compared with a dimensionless
/// tolerance (too strict for centimetre spheres, blind for micrometre ones).
pub(crate) fn energy_reference(st: &State, props: &Properties, ev: &Eval, e0: f64) -> f64 {
    let kinetic = compensated_sum(
        st.momentum
            .iter()
            .zip(&props.inv_mass)
            .map(|(p, im)| 0.5 * p.norm_squared() * im),
    );
    let elastic = compensated_sum((0..st.len()).filter(|&i| ev.contacts[i] > 0).map(|i| {
        let eos = &props.material_eos[props.material[i] as usize];
        let u = st.internal_energy[i];
        let sigma = eos.entropy_coordinate(props.rest_volume[i], ev.volume[i], u);
        (u - sigma).max(0.0)
    }));
    e0.abs().max(kinetic + elastic)
}

/// Energy totals of `st` (`relative_error` 0: the [`Tracker`] measures it).
///
/// Summed as [`Tracker::observe_step`]'s sweep sums: compensated within chunks of
/// [`TRACK_CHUNK`] particles, the chunks' sums compensated in chunk order. E0 and every tracked
/// energy are then the same function of the state, so an unchanged state has an error of
/// exactly 0 at any size (a sequential E0 against chunked sums showed 1.6e-16 past one chunk).
pub(crate) fn energy(st: &State, props: &Properties) -> Energy {
    let kinetic_of = |range: std::ops::Range<usize>| {
        compensated_sum(range.map(|i| 0.5 * st.momentum[i].norm_squared() * props.inv_mass[i]))
    };
    let internal_of =
        |range: std::ops::Range<usize>| compensated_sum(st.internal_energy[range].iter().copied());
    let n = st.len();
    let (kinetic, internal) = if n <= TRACK_CHUNK {
        (kinetic_of(0..n), internal_of(0..n))
    } else {
        let chunks = || {
            (0..n)
                .step_by(TRACK_CHUNK)
                .map(|a| a..(a + TRACK_CHUNK).min(n))
        };
        (
            compensated_sum(chunks().map(kinetic_of)),
            compensated_sum(chunks().map(internal_of)),
        )
    };
    let total = kinetic + internal;
    Energy {
        kinetic,
        internal,
        total,
        relative_error: 0.0,
    }
}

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
}

impl Frame<'_> {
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
    fn finish(&mut self, outcome: std::result::Result<&Summary, &Error>) -> Result<()> {
        let a = self.0.finish(outcome);
        let b = self.1.finish(outcome);
        a.and(b)
    }
}

/// Keeps every recorded frame in memory as flat arrays (frame-major, particle-minor).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Recorder {
    /// Number of particles.
    pub n: usize,
    /// Recorded times [s], length T.
    pub time: Vec<f64>,
    /// Step index of each frame.
    pub step: Vec<u64>,
    /// Positions, T × N × 3 [m].
    pub position: Vec<f64>,
    /// Velocities, T × N × 3 [m/s].
    pub velocity: Vec<f64>,
    /// Densities, T × N [kg/m³].
    pub density: Vec<f64>,
    /// Pressures, T × N [Pa].
    pub pressure: Vec<f64>,
    /// Internal energies, T × N [J].
    pub internal_energy: Vec<f64>,
    /// Temperatures, T × N [K].
    pub temperature: Vec<f64>,
    /// Entropies relative to the reference state, T × N [J/K].
    pub entropy: Vec<f64>,
    /// Kinetic energy, T [J].
    pub kinetic_energy: Vec<f64>,
    /// Internal energy total, T [J].
    pub internal_energy_total: Vec<f64>,
    /// Total energy, T [J].
    pub total_energy: Vec<f64>,
}

impl Recorder {
    /// Number of recorded frames.
    pub fn frames(&self) -> usize {
        self.time.len()
    }
}

impl Observer for Recorder {
    fn frame(&mut self, f: &Frame<'_>) -> Result<()> {
        let n = f.state.len();
        self.n = n;
        self.time.push(f.time);
        self.step.push(f.step);
        for i in 0..n {
            self.position
                .extend_from_slice(f.state.position[i].as_slice());
            self.velocity.extend_from_slice(f.velocity(i).as_slice());
            self.density.push(f.density(i));
            self.pressure.push(f.eval.pressure[i]);
            self.internal_energy.push(f.state.internal_energy[i]);
            self.temperature.push(f.temperature(i));
            self.entropy.push(f.entropy(i));
        }
        self.kinetic_energy.push(f.energy.kinetic);
        self.internal_energy_total.push(f.energy.internal);
        self.total_energy.push(f.energy.total);
        Ok(())
    }
}

/// What a run measured, tracked at every step. SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Stepper used.
    pub stepper: StepperKind,
    /// Step size [s].
    pub dt: f64,
    /// End time [s].
    pub t_end: f64,
    /// Steps taken (accepted steps, in event-driven runs).
    pub steps: u64,
    /// Right-hand-side evaluations (the cost measure of the work-precision benchmark).
    pub evaluations: u64,
    /// Whether the run was event-driven.
    pub events: bool,
    /// First time any contact exists [s].
    pub contact_start: Option<f64>,
    /// First contact-free time after the last contact [s]; `None` if still in contact.
    pub contact_end: Option<f64>,
    /// contact_end - contact_start [s].
    pub contact_duration: Option<f64>,
    /// Largest pressure of any particle in contact [Pa].
    pub peak_pressure: f64,
    /// Largest density of any particle [kg/m³].
    pub peak_density: f64,
    /// Largest temperature of any particle [K].
    pub max_temperature: f64,
    /// Largest temperature rise T - T0 of any particle [K].
    pub max_temperature_rise: f64,
    /// Velocities at t_end [m/s].
    pub final_velocities: Vec<[f64; 3]>,
    /// Largest |E - E0|/E_ref over all steps, E_ref = max(|E0|, K0 + W0): the initial
    /// energy, or the initial kinetic plus stored elastic energy when that is larger (a
    /// pre-compressed bed at rest has E0 = 0).
    pub max_energy_error: f64,
    /// Largest |Σp - Σp0| over all steps, relative to Σ|p0| [-].
    pub max_momentum_error: f64,
    /// E0 [J].
    pub initial_energy: f64,
    /// E(t_end) [J].
    pub final_energy: f64,
    /// Wall-clock time of the stepping loop [s].
    pub wall_time: f64,
    /// Neighbour search used.
    pub neighbour_search: String,
}

/// Per-step tracking of peaks, contact times and conservation errors.
pub(crate) struct Tracker {
    e0: f64,
    /// The energy relative errors are measured against ([`energy_reference`]).
    e_ref: f64,
    p_scale: f64,
    /// What the errors are measured from in the current numbering ([`Tracker::permute`]).
    base: ErrorBase,
    contact_start: Option<f64>,
    contact_end: Option<f64>,
    was_in_contact: bool,
    peak_pressure: f64,
    peak_density: f64,
    max_temperature: f64,
    max_temperature_rise: f64,
    max_energy_error: f64,
    max_momentum_error: f64,
    last_energy: Energy,
    /// 1/(c_p m) per particle: a cheap bound that skips the exact temperature of particles
    /// that cannot be the hottest ([`Tracker::observe_step`]).
    inv_heat: Vec<f64>,
    /// The sweep's constants when every particle has the same ones (one material, radius and
    /// initial temperature): then it reads them once rather than five arrays per particle.
    uniform: Option<UniformConstants>,
}

/// The errors' origin: E − E0 is (E − `energy`) + `energy_offset`, and Σp − Σp0 likewise.
///
/// At the start `energy` = E0, `momentum` = Σp0 and the offsets are 0. A sum's rounding
/// depends on the order of its terms, so when the run loop renumbers the particles
/// ([`Relabelling`]) the sums of the same state change in their last bits; the tracker then
/// moves its origin to the current state, summed in the new order, and keeps the error up to
/// there, measured in the old order, as the offset. A state that does not change (free
/// flight) keeps errors of exactly 0 across any number of renumberings.
#[derive(Debug, Clone, Copy)]
struct ErrorBase {
    energy: f64,
    energy_offset: f64,
    momentum: Vector3<f64>,
    momentum_offset: Vector3<f64>,
}

/// The per-particle constants [`sweep`] reads.
trait SweepConstants {
    fn mass(&self, i: usize) -> f64;
    fn inv_mass(&self, i: usize) -> f64;
    fn radius(&self, i: usize) -> f64;
    fn t0(&self, i: usize) -> f64;
    /// 1/(c_p m).
    fn inv_heat(&self, i: usize) -> f64;
    /// [`Properties::temperature`].
    fn temperature(&self, i: usize, u: f64) -> f64;
}

/// Each particle's own constants.
struct PerParticle<'a> {
    props: &'a Properties,
    inv_heat: &'a [f64],
}

impl SweepConstants for PerParticle<'_> {
    #[inline]
    fn mass(&self, i: usize) -> f64 {
        self.props.mass[i]
    }
    #[inline]
    fn inv_mass(&self, i: usize) -> f64 {
        self.props.inv_mass[i]
    }
    #[inline]
    fn radius(&self, i: usize) -> f64 {
        self.props.radius[i]
    }
    #[inline]
    fn t0(&self, i: usize) -> f64 {
        self.props.t0[i]
    }
    #[inline]
    fn inv_heat(&self, i: usize) -> f64 {
        self.inv_heat[i]
    }
    #[inline]
    fn temperature(&self, i: usize, u: f64) -> f64 {
        self.props.temperature(i, u)
    }
}

/// One set of constants for every particle, bit for bit those of each particle.
#[derive(Debug, Clone, Copy)]
struct UniformConstants {
    mass: f64,
    inv_mass: f64,
    radius: f64,
    t0: f64,
    inv_heat: f64,
    /// c_p m, the divisor of [`Properties::temperature`].
    heat: f64,
}

impl UniformConstants {
    /// The constants of particle 0 if every particle's are the same bits.
    fn of(props: &Properties, inv_heat: &[f64]) -> Option<UniformConstants> {
        let same = |v: &[f64]| v.iter().all(|x| x.to_bits() == v[0].to_bits());
        let all = [
            &props.mass[..],
            &props.inv_mass,
            &props.radius,
            &props.t0,
            &props.specific_heat,
            inv_heat,
        ];
        if props.mass.is_empty() || !all.iter().all(|v| same(v)) {
            return None;
        }
        Some(UniformConstants {
            mass: props.mass[0],
            inv_mass: props.inv_mass[0],
            radius: props.radius[0],
            t0: props.t0[0],
            inv_heat: inv_heat[0],
            heat: props.specific_heat[0] * props.mass[0],
        })
    }
}

impl SweepConstants for UniformConstants {
    #[inline]
    fn mass(&self, _: usize) -> f64 {
        self.mass
    }
    #[inline]
    fn inv_mass(&self, _: usize) -> f64 {
        self.inv_mass
    }
    #[inline]
    fn radius(&self, _: usize) -> f64 {
        self.radius
    }
    #[inline]
    fn t0(&self, _: usize) -> f64 {
        self.t0
    }
    #[inline]
    fn inv_heat(&self, _: usize) -> f64 {
        self.inv_heat
    }
    #[inline]
    fn temperature(&self, _: usize, u: f64) -> f64 {
        // `Properties::temperature`'s expression with the same operands.
        self.t0 + u / self.heat
    }
}

impl Tracker {
    /// Starts tracking at the initial state `st`, whose evaluation (volumes, contacts) is `ev`.
    pub(crate) fn new(st: &State, props: &Properties, ev: &Eval) -> Tracker {
        let e = energy(st, props);
        let e_ref = energy_reference(st, props, ev, e.total);
        let p0 = total_momentum(&st.momentum);
        let p_scale = st.momentum.iter().map(|p| p.norm()).sum::<f64>();
        let inv_heat: Vec<f64> = (0..props.len())
            .map(|i| 1.0 / (props.specific_heat[i] * props.mass[i]))
            .collect();
        let uniform = UniformConstants::of(props, &inv_heat);
        Tracker {
            e0: e.total,
            e_ref,
            p_scale: if p_scale > 0.0 { p_scale } else { 1.0 },
            base: ErrorBase {
                energy: e.total,
                energy_offset: 0.0,
                momentum: p0,
                momentum_offset: Vector3::zeros(),
            },
            contact_start: None,
            contact_end: None,
            was_in_contact: false,
            peak_pressure: 0.0,
            peak_density: 0.0,
            max_temperature: f64::NEG_INFINITY,
            max_temperature_rise: f64::NEG_INFINITY,
            max_energy_error: 0.0,
            max_momentum_error: 0.0,
            last_energy: Energy {
                relative_error: 0.0,
                ..e
            },
            inv_heat,
            uniform,
        }
    }

    /// Follows a renumbering of the particles: new particle k is old particle `order[k]`.
    /// `before` are the energy and Σp of the current state in the old numbering, as
    /// [`Tracker::sums`] gives them; `st` and `props` are in the new one ([`ErrorBase`]).
    fn permute(
        &mut self,
        order: &[u32],
        before: (f64, Vector3<f64>),
        st: &State,
        props: &Properties,
    ) {
        self.inv_heat = crate::neighbours::permuted(&self.inv_heat, order);
        let (energy, momentum) = Tracker::sums(st, props);
        let b = &mut self.base;
        *b = ErrorBase {
            energy,
            energy_offset: (before.0 - b.energy) + b.energy_offset,
            momentum,
            momentum_offset: (before.1 - b.momentum) + b.momentum_offset,
        };
    }

    /// The total energy and Σp of `st`, summed as [`Tracker::observe_step`] sums them.
    fn sums(st: &State, props: &Properties) -> (f64, Vector3<f64>) {
        (energy(st, props).total, total_momentum(&st.momentum))
    }

    /// |E − E0| / E_ref for a total energy E of this numbering, or |E − E0| when E_ref = 0
    /// (a scene with no energy at all).
    fn energy_error(&self, total: f64) -> f64 {
        let b = &self.base;
        let de = (total - b.energy) + b.energy_offset;
        if self.e_ref != 0.0 {
            (de / self.e_ref).abs()
        } else {
            de.abs()
        }
    }

    /// The fixed-step run loop's per-step pass, one sweep over the particles: the state is
    /// finite ([`check_finite`]), the tracking of [`Tracker::observe`] (peaks, energy and
    /// momentum errors), and, with `step = Some((has_walls, dt))`, the step length check of
    /// [`check_step_length`] for the next step. Returns the energies and whether the step
    /// check failed, so that the caller reports the energy drift first and then
    /// [`check_step_length`]'s error, the order of the three separate passes.
    ///
    /// The sweep runs over fixed chunks of [`TRACK_CHUNK`] particles, in parallel on the
    /// model's pool for large scenes, and the chunks' partial sums are added in chunk order:
    /// the results do not depend on the thread count. Up to [`TRACK_CHUNK`] particles it is
    /// one chunk, and the values are those of [`Tracker::observe`] bit for bit. The exact
    /// density m/V and temperature T0 + U/(c_p m) of a particle are computed only when a
    /// multiplication shows that it may raise the peak (bounds with a margin of 1e-14
    /// relative, far above their rounding): the divisions were most of the pass's cost.
    pub(crate) fn observe_step(
        &mut self,
        model: &Model,
        t: f64,
        st: &State,
        ev: &Eval,
        props: &Properties,
        step: Option<(bool, f64)>,
    ) -> Result<(Energy, bool)> {
        let n = st.len();
        if n < SWEEP_MIN_PARTICLES {
            // A few particles: the separate passes cost less than the sweep's bookkeeping
            // and give the same values.
            check_finite(st, t)?;
            let e = self.observe(t, st, ev, props);
            let too_long = match step {
                Some((has_walls, dt)) => check_step_length(st, props, has_walls, t, dt).is_err(),
                None => false,
            };
            return Ok((e, too_long));
        }
        let in_contact = ev.particles_in_contact > 0;
        let (check_len, dt) = match step {
            Some((has_walls, dt)) => (n >= 2 || has_walls, dt),
            None => (false, 0.0),
        };
        let start = Sweep {
            peak_p: self.peak_pressure,
            peak_d: self.peak_density,
            max_t: self.max_temperature,
            max_rise: self.max_temperature_rise,
            ..Sweep::default()
        };
        let (inv_heat, uniform) = (&self.inv_heat, self.uniform);
        let run = |range| match &uniform {
            Some(c) => sweep(range, start, st, ev, c, check_len, dt),
            None => {
                let c = PerParticle { props, inv_heat };
                sweep(range, start, st, ev, &c, check_len, dt)
            }
        };
        let (one, many);
        let parts: &[Sweep] = if n <= TRACK_CHUNK {
            one = [run(0..n)];
            &one
        } else {
            many = model.map_chunks(n, TRACK_CHUNK, run);
            &many
        };
        let mut all = start;
        let mut p_sum = Vector3::zeros();
        let (mut bad, mut too_long) = (false, false);
        for (k, part) in parts.iter().enumerate() {
            all.peak_p = all.peak_p.max(part.peak_p);
            all.peak_d = all.peak_d.max(part.peak_d);
            all.max_t = all.max_t.max(part.max_t);
            all.max_rise = all.max_rise.max(part.max_rise);
            if k == 0 {
                p_sum = part.p_sum;
            } else {
                p_sum += part.p_sum;
            }
            bad |= part.bad;
            too_long |= part.too_long;
        }
        let (peak_p, peak_d, max_t, max_rise) = (all.peak_p, all.peak_d, all.max_t, all.max_rise);
        let (kinetic, internal) = match parts {
            [one] => (one.ks + one.kc, one.us + one.uc),
            _ => (
                compensated_sum(parts.iter().map(|p| p.ks + p.kc)),
                compensated_sum(parts.iter().map(|p| p.us + p.uc)),
            ),
        };
        if bad {
            check_finite(st, t)?;
        }
        self.note_contact(t, in_contact);
        self.peak_pressure = peak_p;
        self.peak_density = peak_d;
        self.max_temperature = max_t;
        self.max_temperature_rise = max_rise;
        let total = kinetic + internal;
        let e = Energy {
            kinetic,
            internal,
            total,
            relative_error: self.energy_error(total),
        };
        self.note_errors(e, p_sum);
        Ok((e, too_long))
    }

    /// Contact start and end: the first instant with a contact, and the last instant at which
    /// the contacts ended (cleared while a contact is on).
    fn note_contact(&mut self, t: f64, in_contact: bool) {
        if in_contact {
            if self.contact_start.is_none() {
                self.contact_start = Some(t);
            }
            self.contact_end = None;
        } else if self.was_in_contact {
            self.contact_end = Some(t);
        }
        self.was_in_contact = in_contact;
    }

    /// The largest energy and momentum errors so far, from this state's energy and Σ p.
    fn note_errors(&mut self, e: Energy, p: Vector3<f64>) {
        self.max_energy_error = self.max_energy_error.max(e.relative_error);
        let b = &self.base;
        let dp = (p - b.momentum) + b.momentum_offset;
        self.max_momentum_error = self.max_momentum_error.max(dp.norm() / self.p_scale);
        self.last_energy = e;
    }

    pub(crate) fn observe(&mut self, t: f64, st: &State, ev: &Eval, props: &Properties) -> Energy {
        let in_contact = ev.particles_in_contact > 0;
        self.note_contact(t, in_contact);
        for i in 0..st.len() {
            if ev.contacts[i] > 0 {
                self.peak_pressure = self.peak_pressure.max(ev.pressure[i]);
            }
            self.peak_density = self.peak_density.max(props.mass[i] / ev.volume[i]);
            let temp = props.temperature(i, st.internal_energy[i]);
            self.max_temperature = self.max_temperature.max(temp);
            self.max_temperature_rise = self.max_temperature_rise.max(temp - props.t0[i]);
        }
        let mut e = energy(st, props);
        e.relative_error = self.energy_error(e.total);
        self.note_errors(e, total_momentum(&st.momentum));
        e
    }
}

/// Below this many particles [`Tracker::observe_step`] runs the three separate passes.
const SWEEP_MIN_PARTICLES: usize = 64;

/// Particles per chunk of [`Tracker::observe_step`]'s sweep (a fixed number, so that the
/// partial sums do not depend on the thread count).
pub(crate) const TRACK_CHUNK: usize = 8192;

/// Σ p in the order of [`Tracker::observe_step`]'s sweep: sequential within chunks of
/// [`TRACK_CHUNK`] particles, the chunks' sums added in chunk order. The initial momentum and
/// every tracked one are summed alike, so a run whose momenta do not change reports a
/// momentum error of exactly 0 (a sequential p0 against chunked sums showed 7e-18 on 64 000
/// particles in free flight; found by `thermodem stress`).
fn total_momentum(momentum: &[Vector3<f64>]) -> Vector3<f64> {
    momentum
        .chunks(TRACK_CHUNK)
        .map(|c| c.iter().sum::<Vector3<f64>>())
        .sum()
}

/// The run loop's numbering of the particles. After a neighbour-list build whose slot order
/// is not the current numbering, the loop renumbers every per-particle array as the slots
/// ([`Model::relabel`]), so that the pair passes read and write them in place instead of
/// gathering copies (`docs/PERFORMANCE.md` §Scaling). Only steppers with
/// [`Stepper::RELABELS`] are renumbered. Frames, errors and the summary are given in the
/// scene's numbering: `original[k]` is the scene index of particle k.
struct Relabelling {
    /// The scene's index of each particle, `None` while they are the same.
    original: Option<Vec<u32>>,
    /// The constants in the current numbering.
    props: Properties,
}

impl Relabelling {
    fn new(props: &Properties) -> Relabelling {
        Relabelling {
            original: None,
            props: props.clone(),
        }
    }

    /// Follows a renumbering: new particle k is old particle `order[k]`.
    fn permute(&mut self, order: &[u32]) {
        self.props.permute(order);
        self.original = Some(match &self.original {
            None => order.to_vec(),
            Some(original) => crate::neighbours::permuted(original, order),
        });
    }

    /// `err` with the scene's particle index.
    fn error(&self, err: Error) -> Error {
        match &self.original {
            None => err,
            Some(original) => err.renumber_particle(|k| original[k] as usize),
        }
    }

    /// The state and evaluation in the scene's numbering (copies; borrowed when it is the
    /// current one).
    fn scene_order<'a>(
        &self,
        st: &'a State,
        ev: &'a Eval,
    ) -> (std::borrow::Cow<'a, State>, std::borrow::Cow<'a, Eval>) {
        use std::borrow::Cow;
        let Some(original) = &self.original else {
            return (Cow::Borrowed(st), Cow::Borrowed(ev));
        };
        fn back<T: Copy + Default>(v: &[T], original: &[u32]) -> Vec<T> {
            let mut out = vec![T::default(); v.len()];
            for (x, &i) in v.iter().zip(original) {
                out[i as usize] = *x;
            }
            out
        }
        let state = State {
            position: back(&st.position, original),
            momentum: back(&st.momentum, original),
            internal_energy: back(&st.internal_energy, original),
        };
        let eval = Eval {
            volume: back(&ev.volume, original),
            pressure: back(&ev.pressure, original),
            force: back(&ev.force, original),
            volume_rate: back(&ev.volume_rate, original),
            contacts: back(&ev.contacts, original),
            particles_in_contact: ev.particles_in_contact,
            viscous: back(&ev.viscous, original),
        };
        (Cow::Owned(state), Cow::Owned(eval))
    }
}

/// What one chunk of [`Tracker::observe_step`]'s sweep found.
#[derive(Debug, Clone, Copy, Default)]
struct Sweep {
    peak_p: f64,
    peak_d: f64,
    max_t: f64,
    max_rise: f64,
    /// Neumaier sums (sum, compensation) of the kinetic and internal energies.
    ks: f64,
    kc: f64,
    us: f64,
    uc: f64,
    p_sum: Vector3<f64>,
    bad: bool,
    too_long: bool,
}

/// One chunk of [`Tracker::observe_step`], starting from the peaks in `start`.
fn sweep(
    range: std::ops::Range<usize>,
    start: Sweep,
    st: &State,
    ev: &Eval,
    c: &impl SweepConstants,
    check_len: bool,
    dt: f64,
) -> Sweep {
    const MARGIN: f64 = 1e-14;
    let (mut peak_p, mut peak_d) = (start.peak_p, start.peak_d);
    let (mut max_t, mut max_rise) = (start.max_t, start.max_rise);
    let (mut ks, mut kc, mut us, mut uc) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut p_sum = Vector3::zeros();
    let (mut bad, mut too_long) = (false, false);
    for i in range {
        let (x, p, u) = (&st.position[i], &st.momentum[i], st.internal_energy[i]);
        let p2 = p.norm_squared();
        // Not finite if any term is inf or NaN (or if finite terms overflow: then the exact
        // check after the sweep finds nothing and the step goes on).
        bad |= !(x.x + x.y + x.z + p2 + u).is_finite();
        if ev.contacts[i] > 0 {
            peak_p = peak_p.max(ev.pressure[i]);
        }
        let (m, v) = (c.mass(i), ev.volume[i]);
        // m/V > peak ⟺ m > peak V; the exact quotient only near or above the peak.
        if m >= peak_d * v * (1.0 - MARGIN) {
            peak_d = peak_d.max(m / v);
        }
        let q = u * c.inv_heat(i);
        let t0 = c.t0(i);
        let slack = MARGIN * (q.abs() + t0.abs());
        if t0 + q + slack >= max_t || q + slack >= max_rise || !q.is_finite() {
            let temp = c.temperature(i, u);
            max_t = max_t.max(temp);
            max_rise = max_rise.max(temp - t0);
        }
        let im = c.inv_mass(i);
        let k = 0.5 * p2 * im;
        // Neumaier, as `compensated_sum`, for both sums in one sweep.
        neumaier_add(&mut ks, &mut kc, k);
        neumaier_add(&mut us, &mut uc, u);
        p_sum += p;
        if check_len {
            // The expression of `check_step_length`, so that both agree to the bit.
            let s = p2 * im * im * dt * dt;
            let r = c.radius(i);
            too_long |= s > r * r;
        }
    }
    Sweep {
        peak_p,
        peak_d,
        max_t,
        max_rise,
        ks,
        kc,
        us,
        uc,
        p_sum,
        bad,
        too_long,
    }
}

/// Checks that the state is finite; names the first bad particle and quantity.
pub(crate) fn check_finite(st: &State, time: f64) -> Result<()> {
    for i in 0..st.len() {
        let bad = |q: &'static str, v: f64| {
            Err(Error::NonFinite {
                particle: i,
                time,
                quantity: q,
                value: v,
            })
        };
        for v in st.position[i].iter() {
            if !v.is_finite() {
                return bad("position", *v);
            }
        }
        for v in st.momentum[i].iter() {
            if !v.is_finite() {
                return bad("momentum", *v);
            }
        }
        if !st.internal_energy[i].is_finite() {
            return bad("internal energy", st.internal_energy[i]);
        }
    }
    Ok(())
}

/// The energy-error stop: names the particle in the stiffest contact (highest pressure),
/// whose contact sets the step's stability limit (the first particle of the run's numbering,
/// [`Relabelling`], when nothing is in contact).
pub(crate) fn energy_drift(ev: &Eval, time: f64, error: f64, tolerance: f64, dt: f64) -> Error {
    let mut particle = 0;
    let mut pressure = f64::NEG_INFINITY;
    for i in 0..ev.pressure.len() {
        if ev.contacts[i] > 0 && ev.pressure[i] > pressure {
            particle = i;
            pressure = ev.pressure[i];
        }
    }
    Error::EnergyDrift {
        particle,
        time,
        error,
        tolerance,
        dt,
        pressure: if pressure.is_finite() {
            pressure
        } else {
            ev.pressure.first().copied().unwrap_or(0.0)
        },
    }
}

/// Checks that the next fixed step of size `dt` from `st` moves no particle by more than its
/// radius. A longer step can jump two approaching spheres past each other between two
/// evaluations, so that the contact is never seen: a silently wrong result with a perfect
/// energy balance, which no energy check can catch. Scenes with a single particle and no
/// walls have nothing to step over.
pub(crate) fn check_step_length(
    st: &State,
    props: &Properties,
    has_walls: bool,
    time: f64,
    dt: f64,
) -> Result<()> {
    if st.len() < 2 && !has_walls {
        return Ok(());
    }
    for i in 0..st.len() {
        let s = st.momentum[i].norm_squared() * props.inv_mass[i] * props.inv_mass[i] * dt * dt;
        let r = props.radius[i];
        if s > r * r {
            return Err(Error::StepTooLong {
                particle: i,
                time,
                dt,
                distance: s.sqrt(),
                radius: r,
            });
        }
    }
    Ok(())
}

/// The run loop steps at most this long between two calls of [`Observer::interrupted`] (and
/// between recorded frames it steps in batches of this length: see `run_loop`).
const BATCH_TIME: std::time::Duration = std::time::Duration::from_millis(20);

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
        if settings.event_driven() {
            return crate::events::run_events(scene, settings, model, observer);
        }
        match settings.stepper {
            StepperKind::Rk4 => run_loop::<Rk4>(scene, settings, model, observer),
            StepperKind::Verlet => run_loop::<Verlet>(scene, settings, model, observer),
            StepperKind::Yoshida4 => run_loop::<Yoshida4>(scene, settings, model, observer),
            StepperKind::Dopri5 | StepperKind::Dop853 => {
                unreachable!("adaptive steppers are event-driven")
            }
        }
    })();
    let fin = observer.finish(outcome.as_ref());
    let summary = outcome?;
    fin?;
    Ok(summary)
}

fn run_loop<S: Stepper + Send>(
    scene: &Scene,
    settings: &RunSettings,
    mut model: Model,
    observer: &mut dyn Observer,
) -> Result<Summary> {
    let dt = settings.step_size(scene);
    let t_end = settings.t_end;
    let ratio = t_end / dt;
    let n_steps = if (ratio - ratio.round()).abs() <= 1e-9 * ratio.max(1.0) {
        ratio.round()
    } else {
        ratio.ceil()
    };
    if n_steps > 1e13 {
        return Err(Error::invalid(
            "dt",
            dt,
            format!("t_end/dt = {n_steps:e} steps is more than a run can take"),
        ));
    }
    let n_steps = n_steps as u64;
    model.set_threads(settings.threads)?;
    let props_snapshot = model.props.clone();
    let mut st = State::from_scene(scene, &props_snapshot);
    let mut ev = Eval::new(&props_snapshot);
    let first = model.evaluate(
        &st.position,
        &st.momentum,
        &st.internal_energy,
        0.0,
        S::needs_volume_rate(),
        &mut ev,
    );
    // An initial overlap is reported as such even when it is deep enough to break the EOS
    // first (the evaluation above would otherwise report EosRange at t = 0).
    if !scene.allow_initial_overlap && (first.is_err() || ev.particles_in_contact > 0) {
        // The neighbour lists hold every pair that can touch: no O(N²) scan.
        scene.check_overlaps(model.search().lists().pairs())?;
    }
    first?;
    // The numbering the steps run in (`Relabelling`), from the start, so that the tracked
    // sums run in one order from the first step on; frames, errors and the summary are given
    // in the scene's.
    let mut numbering = Relabelling::new(&props_snapshot);
    if S::RELABELS {
        if let Some(order) = model.relabel() {
            st.permute(&order);
            ev.permute(&order);
            numbering.permute(&order);
        }
    }
    let mut stepper = S::new(&model);
    let mut tracker = Tracker::new(&st, &numbering.props, &ev);
    let e = tracker.observe(0.0, &st, &ev, &numbering.props);
    let has_walls = !scene.walls().is_empty();
    check_step_length(&st, &numbering.props, has_walls, 0.0, dt).map_err(|e| numbering.error(e))?;
    let (state, eval) = numbering.scene_order(&st, &ev);
    observer.frame(&Frame {
        step: 0,
        time: 0.0,
        state: &state,
        eval: &eval,
        props: &props_snapshot,
        energy: e,
    })?;
    drop((state, eval));
    let clock = std::time::Instant::now();
    let pool = model.pool();
    let record_every = settings.record_every;
    // Steps between two looks at the batch's clock: every step for scenes whose steps may be
    // slow (a 10⁶-sphere step takes ~0.1 s, and a batch must end within ~20 ms of its last
    // step), every 16 for small ones, whose steps take well under a microsecond.
    let clock_stride: u64 = if st.len() >= 256 { 1 } else { 16 };
    let (mut k, mut t) = (0u64, 0.0);
    while k < n_steps {
        observer.progress(k);
        if observer.interrupted() {
            return Err(Error::Interrupted { time: t, steps: k });
        }
        // The steps up to the next recorded frame, or [`BATCH_TIME`] of them, in one go on the
        // model's pool (`model::in_pool`): the stepping thread hands the passes to the pool's
        // threads once per batch rather than once per pass. Observers are called between
        // batches, on the calling thread.
        let until = (k / record_every + 1)
            .saturating_mul(record_every)
            .min(n_steps);
        let (st_ref, ev_ref, model_ref) = (&mut st, &mut ev, &mut model);
        let (stepper_ref, tracker_ref, numbering_ref) =
            (&mut stepper, &mut tracker, &mut numbering);
        let batch = crate::model::in_pool(&pool, || -> Result<(u64, f64, Energy)> {
            let started = std::time::Instant::now();
            let (mut k, mut t) = (k, t);
            loop {
                k += 1;
                let t_next = if k == n_steps { t_end } else { k as f64 * dt };
                stepper_ref.step(model_ref, st_ref, ev_ref, t, t_next - t)?;
                t = t_next;
                if S::RELABELS {
                    if let Some(order) = model_ref.relabel() {
                        let before = Tracker::sums(st_ref, &numbering_ref.props);
                        st_ref.permute(&order);
                        ev_ref.permute(&order);
                        stepper_ref.relabel(&order);
                        numbering_ref.permute(&order);
                        let props = &numbering_ref.props;
                        tracker_ref.permute(&order, before, st_ref, props);
                    }
                }
                let props = &numbering_ref.props;
                // One sweep: finiteness, tracking and the next step's length.
                let next = (k < n_steps).then_some((has_walls, dt));
                let (e, too_long) =
                    tracker_ref.observe_step(model_ref, t, st_ref, ev_ref, props, next)?;
                if let Some(tol) = settings.energy_tolerance {
                    if e.relative_error > tol {
                        return Err(energy_drift(ev_ref, t, e.relative_error, tol, dt));
                    }
                }
                if too_long {
                    check_step_length(st_ref, props, has_walls, t, dt)?;
                }
                if k == until || (k % clock_stride == 0 && started.elapsed() >= BATCH_TIME) {
                    return Ok((k, t, e));
                }
            }
        });
        let (k_done, t_done, e) = batch.map_err(|err| numbering.error(err))?;
        (k, t) = (k_done, t_done);
        if k % record_every == 0 || k == n_steps {
            let (state, eval) = numbering.scene_order(&st, &ev);
            observer.frame(&Frame {
                step: k,
                time: t,
                state: &state,
                eval: &eval,
                props: &props_snapshot,
                energy: e,
            })?;
        }
    }
    let (st, _) = numbering.scene_order(&st, &ev);
    let wall_time = clock.elapsed().as_secs_f64();
    let evaluations = n_steps * settings.stepper.evaluations_per_step() as u64;
    Ok(tracker.into_summary(
        settings,
        dt,
        n_steps,
        evaluations,
        &st,
        &props_snapshot,
        wall_time,
        model.search_name(),
    ))
}

impl Tracker {
    /// The run's summary from what was tracked.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn into_summary(
        self,
        settings: &RunSettings,
        dt: f64,
        steps: u64,
        evaluations: u64,
        st: &State,
        props: &Properties,
        wall_time: f64,
        search: &str,
    ) -> Summary {
        Summary {
            stepper: settings.stepper,
            dt,
            t_end: settings.t_end,
            steps,
            evaluations,
            events: settings.event_driven(),
            contact_start: self.contact_start,
            contact_end: self.contact_end,
            contact_duration: match (self.contact_start, self.contact_end) {
                (Some(a), Some(b)) => Some(b - a),
                _ => None,
            },
            peak_pressure: self.peak_pressure,
            peak_density: self.peak_density,
            max_temperature: self.max_temperature,
            max_temperature_rise: self.max_temperature_rise,
            final_velocities: st
                .momentum
                .iter()
                .zip(&props.inv_mass)
                .map(|(p, im)| (p * *im).into())
                .collect(),
            max_energy_error: self.max_energy_error,
            max_momentum_error: self.max_momentum_error,
            initial_energy: self.e0,
            final_energy: self.last_energy.total,
            wall_time,
            neighbour_search: search.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Eval, Model};
    use crate::scenes::{FccBed, GranularGas};
    use crate::stepper::{Stepper, Verlet};

    /// The one-sweep tracker gives the separate passes' values bit for bit (one chunk), with
    /// the scene's constants read once (a bed of one material) or per particle (the bed with
    /// them forced per particle, and a polydisperse gas), after steps that give every
    /// particle its own U and momentum.
    #[test]
    fn the_sweep_gives_the_separate_passes_values() {
        let bed = FccBed {
            cells: [3, 3, 3],
            ..Default::default()
        }
        .build()
        .unwrap();
        let gas = GranularGas {
            n: 200,
            ..Default::default()
        }
        .build()
        .unwrap();
        for (scene, uniform) in [(&bed, true), (&gas, false)] {
            let mut model = Model::new(scene);
            let props = model.props.clone();
            let mut st = State::from_scene(scene, &props);
            // A stirred start, so that the bed's particles differ too.
            for (i, p) in st.momentum.iter_mut().enumerate() {
                *p += Vector3::new(1.0, -2.0, 0.5) * (props.mass[i] * ((i % 7) as f64 - 3.0));
            }
            let mut ev = Eval::new(&props);
            let (x, p, u) = (&st.position, &st.momentum, &st.internal_energy);
            model.evaluate(x, p, u, 0.0, false, &mut ev).unwrap();
            let start = Tracker::new(&st, &props, &ev);
            assert_eq!(start.uniform.is_some(), uniform);
            let dt = crate::auto_dt(scene);
            let mut v = Verlet::new(&model);
            for k in 0..30 {
                v.step(&mut model, &mut st, &mut ev, k as f64 * dt, dt)
                    .unwrap();
            }
            let t = 30.0 * dt;
            // Large, varied U (up to ~100 K of heating), so that T0 + U/(c_p m) rounds
            // differently from T0 + U (1/(c_p m)) in many particles; 64 scalings of it, so
            // that the peak temperature itself falls on many such values.
            for scale in 0..64 {
                for (i, u) in st.internal_energy.iter_mut().enumerate() {
                    *u = (0.13 * (i % 11) as f64 + 1e-3 * i as f64) * (1.0 + 1e-3 * scale as f64);
                }
                compare(&st, &ev, &model, &props, scene, dt, t);
            }
        }
    }

    /// Separate passes, sweep and per-particle sweep on `st`, for a step length that passes
    /// the check and one that fails it.
    fn compare(
        st: &State,
        ev: &Eval,
        model: &Model,
        props: &Properties,
        scene: &crate::Scene,
        dt: f64,
        t: f64,
    ) {
        let st0 = State::from_scene(scene, props);
        let walls = !scene.walls().is_empty();
        // The step-length check too: a step that passes and one long enough to fail.
        for dt_next in [dt, 1e-3] {
            let mut passes = Tracker::new(&st0, props, ev);
            let mut swept = Tracker::new(&st0, props, ev);
            let mut per_particle = Tracker::new(&st0, props, ev);
            per_particle.uniform = None;
            let e = passes.observe(t, st, ev, props);
            let long = check_step_length(st, props, walls, t, dt_next).is_err();
            for tr in [&mut swept, &mut per_particle] {
                let next = Some((walls, dt_next));
                let (f, too_long) = tr.observe_step(model, t, st, ev, props, next).unwrap();
                let bits = |e: &Energy| [e.kinetic.to_bits(), e.internal.to_bits()];
                assert_eq!(bits(&f), bits(&e));
                let peaks = |t: &Tracker| {
                    [
                        t.peak_pressure,
                        t.peak_density,
                        t.max_temperature,
                        t.max_temperature_rise,
                    ]
                    .map(f64::to_bits)
                };
                assert_eq!(peaks(tr), peaks(&passes));
                assert_eq!(too_long, long, "dt {dt_next}");
            }
            assert_eq!(long, dt_next > dt, "dt {dt_next}");
            assert!(e.kinetic > 0.0 && e.internal > 0.0 && passes.max_temperature_rise > 50.0);
        }
    }
}
