//! Energy totals and the sums behind them.
//!
//! Every sum of the tracker runs in one fixed order (compensated within chunks of
//! [`TRACK_CHUNK`] particles, the chunks' sums in chunk order), so that E0 and every tracked
//! energy are the same function of the state and an unchanged state has an error of exactly 0
//! at any size and any thread count.

use crate::model::Eval;
use crate::state::{Properties, State};
use nalgebra::Vector3;
use serde::Serialize;

/// Energy totals of one state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Energy {
    /// Σ p²/2m [J].
    pub kinetic: f64,
    /// Σ U [J].
    pub internal: f64,
    /// Σ ½ I ω² [J] (0 without rotation).
    pub rotational: f64,
    /// Σ ½ k_t |ξ|², the energy stored in the tangential springs [J] (0 without friction).
    pub tangential: f64,
    // Gravity and moving walls.
    /// −Σ m g·c, the potential of the scene's gravity [J] (0 without gravity).
    pub potential: f64,
    /// Work done on the particles by the moving walls since t = 0 [J] (0 with fixed walls).
    pub wall_work: f64,
    /// kinetic + rotational + internal + tangential + potential [J].
    pub total: f64,
    /// |total − wall_work − E0| / E_ref, with E_ref = max(|E0|, K0 + W0) (see
    /// [`energy_reference`]): what the walls put in is not an error.
    pub relative_error: f64,
}

/// The potential −Σ m g·c of the gravity in `props` (0 without), summed as the tracker's
/// sweep sums: compensated within chunks of [`TRACK_CHUNK`] particles, the chunks' sums
/// compensated in chunk order.
pub(crate) fn potential_energy(st: &State, props: &Properties) -> f64 {
    let Some(g) = props.gravity else {
        return 0.0;
    };
    let of = |range: std::ops::Range<usize>| {
        compensated_sum(range.map(|i| -props.mass[i] * g.dot(&st.position[i])))
    };
    let n = st.len();
    if n <= TRACK_CHUNK {
        of(0..n)
    } else {
        compensated_sum(
            (0..n)
                .step_by(TRACK_CHUNK)
                .map(|a| of(a..(a + TRACK_CHUNK).min(n))),
        )
    }
}

/// The pistons' kinetic energy Σ ½ M u² (0 without pistons).
pub(crate) fn piston_kinetic(st: &State, props: &Properties) -> f64 {
    let k = st.pistons.iter().zip(&props.piston_mass);
    k.map(|(s, m)| 0.5 * m * s.velocity.norm_squared()).sum()
}

/// The rotational energy Σ ½ I ω² and the stored tangential energy of `st` (zeros without
/// rotation).
pub(crate) fn rotation_energies(st: &State) -> (f64, f64) {
    match &st.rotation {
        Some(r) => (
            compensated_sum(
                r.angular_velocity
                    .iter()
                    .zip(&r.inertia)
                    .map(|(w, i)| 0.5 * i * w.norm_squared()),
            ),
            r.stored,
        ),
        None => (0.0, 0.0),
    }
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
pub(super) fn neumaier_add(s: &mut f64, c: &mut f64, x: f64) {
    let t = *s + x;
    *c += if s.abs() >= x.abs() {
        (*s - t) + x
    } else {
        (x - t) + *s
    };
    *s = t;
}

/// [`neumaier_add`] of `x`, without the work for a zero term (a particle at rest, or out of
/// contact with U = 0): adding ±0 leaves a finite running sum `s` and its compensation `c`
/// as they are, bit for bit, unless one of them is −0.0, which then takes the full step.
#[inline(always)]
fn add_term(s: &mut f64, c: &mut f64, x: f64) {
    const NEG_ZERO: u64 = 0x8000_0000_0000_0000;
    if x == 0.0 && s.is_finite() && s.to_bits() != NEG_ZERO && c.to_bits() != NEG_ZERO {
        return;
    }
    neumaier_add(s, c, x);
}

/// One term of a Neumaier sum: with `SKIP_ZEROS` by [`add_term`], else [`neumaier_add`].
#[inline(always)]
pub(super) fn sum_term<const SKIP_ZEROS: bool>(s: &mut f64, c: &mut f64, x: f64) {
    if SKIP_ZEROS {
        add_term(s, c, x)
    } else {
        neumaier_add(s, c, x)
    }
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
    let (rotational, tangential) = rotation_energies(st);
    let potential = potential_energy(st, props);
    let total = with_potential(
        kinetic + internal + rotational + tangential,
        potential,
        props,
    );
    Energy {
        kinetic,
        internal,
        rotational,
        tangential,
        potential,
        wall_work: st.wall_work,
        total,
        relative_error: 0.0,
    }
}

/// `sum` plus the potential, with gravity only (without, `sum` keeps its bits).
#[inline]
pub(crate) fn with_potential(sum: f64, potential: f64, props: &Properties) -> f64 {
    if props.gravity.is_some() {
        sum + potential
    } else {
        sum
    }
}

/// Particles per chunk of [`Tracker::observe_step`]'s sweep (a fixed number, so that the
/// partial sums do not depend on the thread count).
pub(crate) const TRACK_CHUNK: usize = 8192;

/// Σ p in the order of [`Tracker::observe_step`]'s sweep: sequential within chunks of
/// [`TRACK_CHUNK`] particles, the chunks' sums added in chunk order. The initial momentum and
/// every tracked one are summed alike, so a run whose momenta do not change reports a
/// momentum error of exactly 0 (a sequential p0 against chunked sums showed 7e-18 on 64 000
/// particles in free flight; found by `thermodem stress`).
pub(crate) fn total_momentum(momentum: &[Vector3<f64>]) -> Vector3<f64> {
    momentum
        .chunks(TRACK_CHUNK)
        .map(|c| c.iter().sum::<Vector3<f64>>())
        .sum()
}
