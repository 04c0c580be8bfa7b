//! [`Tracker`]: per-step tracking of peaks, contact times and conservation errors, in one
//! sweep over the particles.

use super::energy::{
    compensated_sum, energy, energy_reference, potential_energy, rotation_energies, sum_term,
    total_momentum, with_potential,
};
use super::energy::{Energy, TRACK_CHUNK};
use super::guards::{check_finite, check_step_length};
use super::Summary;
use crate::error::Result;
use crate::model::Eval;
use crate::parallel;
use crate::settings::RunSettings;
use crate::state::{Properties, State};
use nalgebra::Vector3;
use rayon::ThreadPool;
use std::sync::Arc;

/// Per-step tracking of peaks, contact times and conservation errors.
pub(crate) struct Tracker {
    /// Largest |ω| so far [rad/s].
    max_angular_velocity: f64,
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
    /// The largest kinetic energy of the pistons so far, a scale of the energy
    /// error with pistons.
    piston_scale: f64,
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
                energy: e.total - e.wall_work,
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
            max_angular_velocity: st.rotation.as_ref().map_or(0.0, |r| {
                r.angular_velocity
                    .iter()
                    .map(|w| w.norm())
                    .fold(0.0, f64::max)
            }),
            last_energy: Energy {
                relative_error: 0.0,
                ..e
            },
            inv_heat,
            uniform,
            piston_scale: 0.0,
        }
    }

    /// Follows a renumbering of the particles: new particle k is old particle `order[k]`.
    /// `before` are the energy and Σp of the current state in the old numbering, as
    /// [`Tracker::sums`] gives them; `st` and `props` are in the new one ([`ErrorBase`]).
    pub(crate) fn permute(
        &mut self,
        order: &[u32],
        before: (f64, Vector3<f64>),
        st: &State,
        props: &Properties,
    ) {
        self.inv_heat = crate::state::permuted(&self.inv_heat, order);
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
    pub(crate) fn sums(st: &State, props: &Properties) -> (f64, Vector3<f64>) {
        let e = energy(st, props);
        (e.total - e.wall_work, total_momentum(&st.momentum))
    }

    /// |E − W − E0| / max(E_ref, |W|) for a total energy E of this numbering and the walls'
    /// work W, or |E − W − E0| when both are 0 (a scene with no energy at all).
    fn energy_error(&self, total: f64, wall_work: f64) -> f64 {
        let b = &self.base;
        let de = ((total - wall_work) - b.energy) + b.energy_offset;
        // The walls' work is a scale too: a piston compressing a bed at rest has E_ref = 0.
        // With fixed walls (W = 0) this is E_ref itself. So is the largest kinetic energy
        // of the pistons so far (0 without): W = W_F − Δ(½ M u²) is a difference of two
        // that grow while a piston falls freely, and both return to 0 when it bounces back.
        let e_ref = self.e_ref.max(wall_work.abs()).max(self.piston_scale);
        if e_ref != 0.0 {
            (de / e_ref).abs()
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
        pool: &Option<Arc<ThreadPool>>,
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
        let sparse = 2 * ev.particles_in_contact < n; // most free: skip zero terms, same bits
        let per = PerParticle { props, inv_heat };
        let run = |range| match (&uniform, sparse) {
            (Some(c), false) => sweep::<false>(range, start, st, ev, c, check_len, dt),
            (Some(c), true) => sweep::<true>(range, start, st, ev, c, check_len, dt),
            (None, false) => sweep::<false>(range, start, st, ev, &per, check_len, dt),
            (None, true) => sweep::<true>(range, start, st, ev, &per, check_len, dt),
        };
        let (one, many);
        let parts: &[Sweep] = if n <= TRACK_CHUNK {
            one = [run(0..n)];
            &one
        } else {
            many =
                parallel::map_chunks(pool, parallel::runs_parallel(pool, n), n, TRACK_CHUNK, run);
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
        let (rotational, tangential) = rotation_energies(st);
        self.note_spin(st);
        let potential = potential_energy(st, props);
        let total = with_potential(
            kinetic + internal + rotational + tangential,
            potential,
            props,
        );
        let e = Energy {
            kinetic,
            internal,
            rotational,
            tangential,
            potential,
            wall_work: st.wall_work,
            total,
            relative_error: {
                self.note_pistons(st, props);
                self.energy_error(total, st.wall_work)
            },
        };
        self.note_errors(e, p_sum, t, props);
        Ok((e, too_long))
    }

    /// The largest |ω| so far (a no-op without rotation).
    fn note_spin(&mut self, st: &State) {
        if let Some(r) = &st.rotation {
            for w in &r.angular_velocity {
                self.max_angular_velocity = self.max_angular_velocity.max(w.norm());
            }
        }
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

    /// The largest energy and momentum errors so far, from this state's energy and Σ p at
    /// time `t` (under gravity Σp0 + t Σ m g is what Σp should be).
    fn note_errors(&mut self, e: Energy, p: Vector3<f64>, t: f64, props: &Properties) {
        self.max_energy_error = self.max_energy_error.max(e.relative_error);
        let b = &self.base;
        let mut dp = (p - b.momentum) + b.momentum_offset;
        if let Some(g) = props.gravity {
            dp -= g * (props.mass.iter().sum::<f64>() * t);
        }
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
        self.note_spin(st);
        self.note_pistons(st, props);
        e.relative_error = self.energy_error(e.total, e.wall_work);
        self.note_errors(e, total_momentum(&st.momentum), t, props);
        e
    }
}

// Pistons.
impl Tracker {
    /// Raises the largest kinetic energy of the pistons to `st`'s.
    fn note_pistons(&mut self, st: &State, props: &Properties) {
        self.piston_scale = self
            .piston_scale
            .max(super::energy::piston_kinetic(st, props));
    }
}

/// Below this many particles [`Tracker::observe_step`] runs the three separate passes.
const SWEEP_MIN_PARTICLES: usize = 64;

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

/// One chunk of [`Tracker::observe_step`] from the peaks in `start` (`energy::sum_term`).
fn sweep<const SKIP_ZEROS: bool>(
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
        sum_term::<SKIP_ZEROS>(&mut ks, &mut kc, k);
        sum_term::<SKIP_ZEROS>(&mut us, &mut uc, u);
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

/// The tracker's scalars in a checkpoint (`run::checkpoint`): names and values, in this order.
/// `Option`s are NaN when `None`, `bool`s 0 or 1; a feature that adds tracked state adds its
/// names here.
impl Tracker {
    /// The energies of the last tracked state.
    pub(crate) fn last_energy(&self) -> Energy {
        self.last_energy
    }

    pub(crate) fn scalars(&self) -> Vec<(&'static str, f64)> {
        let (b, e) = (&self.base, &self.last_energy);
        vec![
            ("max_angular_velocity", self.max_angular_velocity),
            ("e0", self.e0),
            ("e_ref", self.e_ref),
            ("p_scale", self.p_scale),
            ("base.energy", b.energy),
            ("base.energy_offset", b.energy_offset),
            ("base.momentum.x", b.momentum.x),
            ("base.momentum.y", b.momentum.y),
            ("base.momentum.z", b.momentum.z),
            ("base.momentum_offset.x", b.momentum_offset.x),
            ("base.momentum_offset.y", b.momentum_offset.y),
            ("base.momentum_offset.z", b.momentum_offset.z),
            ("contact_start", self.contact_start.unwrap_or(f64::NAN)),
            ("contact_end", self.contact_end.unwrap_or(f64::NAN)),
            ("was_in_contact", f64::from(u8::from(self.was_in_contact))),
            ("peak_pressure", self.peak_pressure),
            ("peak_density", self.peak_density),
            ("max_temperature", self.max_temperature),
            ("max_temperature_rise", self.max_temperature_rise),
            ("max_energy_error", self.max_energy_error),
            ("max_momentum_error", self.max_momentum_error),
            ("energy.kinetic", e.kinetic),
            ("energy.internal", e.internal),
            ("energy.rotational", e.rotational),
            ("energy.tangential", e.tangential),
            ("energy.total", e.total),
            ("energy.relative_error", e.relative_error),
            ("energy.potential", e.potential),
            ("energy.wall_work", e.wall_work),
            ("piston_scale", self.piston_scale),
        ]
    }

    /// A tracker of a run resumed at `st` (in the run's current numbering, whose constants
    /// are `props`), with the scalars [`Tracker::scalars`] gave; `get(name)` reads one.
    pub(crate) fn restored(
        st: &State,
        props: &Properties,
        ev: &Eval,
        get: &dyn Fn(&'static str) -> Result<f64>,
    ) -> Result<Tracker> {
        let mut t = Tracker::new(st, props, ev);
        let opt = |x: f64| (!x.is_nan()).then_some(x);
        t.max_angular_velocity = get("max_angular_velocity")?;
        t.e0 = get("e0")?;
        t.e_ref = get("e_ref")?;
        t.p_scale = get("p_scale")?;
        t.base = ErrorBase {
            energy: get("base.energy")?,
            energy_offset: get("base.energy_offset")?,
            momentum: Vector3::new(
                get("base.momentum.x")?,
                get("base.momentum.y")?,
                get("base.momentum.z")?,
            ),
            momentum_offset: Vector3::new(
                get("base.momentum_offset.x")?,
                get("base.momentum_offset.y")?,
                get("base.momentum_offset.z")?,
            ),
        };
        t.contact_start = opt(get("contact_start")?);
        t.contact_end = opt(get("contact_end")?);
        t.was_in_contact = get("was_in_contact")? != 0.0;
        t.peak_pressure = get("peak_pressure")?;
        t.peak_density = get("peak_density")?;
        t.max_temperature = get("max_temperature")?;
        t.max_temperature_rise = get("max_temperature_rise")?;
        t.max_energy_error = get("max_energy_error")?;
        t.max_momentum_error = get("max_momentum_error")?;
        t.last_energy = Energy {
            kinetic: get("energy.kinetic")?,
            internal: get("energy.internal")?,
            rotational: get("energy.rotational")?,
            tangential: get("energy.tangential")?,
            total: get("energy.total")?,
            relative_error: get("energy.relative_error")?,
            potential: get("energy.potential")?,
            wall_work: get("energy.wall_work")?,
        };
        if !st.pistons.is_empty() {
            t.piston_scale = get("piston_scale")?;
        }
        Ok(t)
    }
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
            max_angular_velocity: self.max_angular_velocity,
            frictional_heat: st.rotation.as_ref().map_or(0.0, |r| r.heat),
            // Melting watch: filled in by the run's books (`run::book`).
            max_homologous_temperature: None,
            melted: Vec::new(),
            melt_unwatched: Vec::new(),
            wall_work: st.wall_work,
            peak_wall_force: 0.0,
            conduction: Default::default(),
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
                let (f, too_long) = tr
                    .observe_step(model.pool(), t, st, ev, props, next)
                    .unwrap();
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
