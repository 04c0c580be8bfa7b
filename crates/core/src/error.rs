//! The one error type of the engine.
//!
//! Every failure names what went wrong, where (particle index, field) and when (simulation time),
//! so that a user can act on it without a debugger. Python maps the variants onto its exception
//! hierarchy through [`Error::kind`].

use thiserror::Error;

/// Coarse class of an [`Error`], used by the bindings to pick an exception class.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// Bad user input: scene, material, run settings, files.
    Scene,
    /// Compression beyond the equation of state's physical range.
    EosRange,
    /// The integration went unstable or produced a non-finite value.
    Numerical,
    /// The run was stopped from outside (Ctrl-C).
    Interrupted,
    /// Reading or writing a file failed.
    Io,
    /// A particle passed its melting temperature in a run with `on_melt = "stop"`.
    Melt,
}

/// Everything that can stop a scene from loading or a run from finishing.
#[derive(Debug, Error)]
pub enum Error {
    /// A user-supplied number or setting is out of its domain.
    #[error("invalid {field} = {value}: {reason}")]
    Invalid {
        field: String,
        value: String,
        reason: String,
    },
    /// A material name that is neither in the library nor defined in the scene; `known` holds
    /// the nearest names.
    #[error("unknown material {name:?} (nearest library names: {known}; `thermodem materials` lists them all)")]
    UnknownMaterial { name: String, known: String },
    /// Two particles (or a particle and a wall) overlap at t = 0 without permission.
    #[error("initial overlap: {what} overlap by {overlap:e} m (set allow_initial_overlap = true to start pre-compressed)")]
    InitialOverlap { what: String, overlap: f64 },
    /// A scene file that is not valid TOML or does not match the schema.
    #[error("scene file: {0}")]
    SceneFile(String),
    /// Compression past the last density at which the EOS is physical.
    #[error("particle {particle} at t = {time:e} s: density {density:.6e} kg/m^3 (mu = {mu:.6}) is past the EOS's physical range mu <= {mu_max:.6} of material {material:?}")]
    EosRange {
        particle: usize,
        time: f64,
        density: f64,
        mu: f64,
        mu_max: f64,
        material: String,
    },
    /// The contact volume of a particle reached zero or below.
    #[error("particle {particle} at t = {time:e} s: contact volume {volume:e} m^3 is not positive (compressed out of existence)")]
    VolumeCollapse {
        particle: usize,
        time: f64,
        volume: f64,
    },
    /// A NaN or infinity appeared in the state.
    #[error("particle {particle} at t = {time:e} s: {quantity} became non-finite ({value})")]
    NonFinite {
        particle: usize,
        time: f64,
        quantity: &'static str,
        value: f64,
    },
    /// The relative energy error exceeded the run's tolerance: the step is too large.
    /// `particle` is the one in the stiffest contact (highest pressure), whose contact sets
    /// the stability limit; `pressure` is its pressure [Pa].
    #[error("particle {particle} at t = {time:e} s: relative energy error {error:e} exceeds the tolerance {tolerance:e} (dt = {dt:e} s is past this stepper's stability limit in the stiffest contact, this particle's at {pressure:e} Pa; reduce dt)")]
    EnergyDrift {
        particle: usize,
        time: f64,
        error: f64,
        tolerance: f64,
        dt: f64,
        pressure: f64,
    },
    /// A fixed step would move a particle by more than its radius: contacts could be stepped
    /// over (two spheres passing through each other unseen), so the run stops instead.
    #[error("particle {particle} at t = {time:e} s: a step of dt = {dt:e} s moves it {distance:e} m, more than its radius {radius:e} m, so contacts can be stepped over (reduce dt, or set events = true for long free flights)")]
    StepTooLong {
        particle: usize,
        time: f64,
        dt: f64,
        distance: f64,
        radius: f64,
    },
    /// A recorded temperature below 0 K: the particle's heat capacity
    /// m c_p is so small that the run's error in its internal energy, divided by it, moves
    /// T = T0 + U/(m c_p) past absolute zero.
    #[error("particle {particle} at t = {time:e} s: {quantity} = {value:e} is unphysical: its heat capacity m c_p = {heat_capacity:e} J/K is so small that the run's error in its internal energy (U = {internal_energy:e} J, T0 m c_p = {reserve:e} J) takes T = T0 + U/(m c_p) below 0 K (check the material's specific_heat)")]
    HeatCapacityTooSmall {
        particle: usize,
        time: f64,
        quantity: &'static str,
        value: f64,
        heat_capacity: f64,
        internal_energy: f64,
        reserve: f64,
    },
    /// A particle starts in a state below absolute zero: compressed at t = 0 with so little
    /// internal energy that its temperature on the EOS's scale (`Properties::entropy_temperature`)
    /// is ≤ 0 K, where the entropy is undefined (`docs/MODEL.md` §Initial state).
    #[error("particle {particle} starts compressed (mu = {mu:.6}) with U = {internal_energy:e} J, below absolute zero: the reference isentrope holds U_s0 = {isentrope_energy:e} J there, so its temperature on the EOS's scale, theta T0 + (U - U_s0)/(m c_p), is {temperature:.1} K and its entropy is undefined (start it on the isentrope, initial_state = \"isentrope\", or with less overlap)")]
    BelowAbsoluteZero {
        particle: usize,
        mu: f64,
        internal_energy: f64,
        isentrope_energy: f64,
        temperature: f64,
    },
    /// An event-driven run used up its step budget (`max_steps`) before t_end: its step
    /// size collapsed.
    #[error("at t = {time:e} s of t_end = {t_end:e} s: the run reached its step budget max_steps = {budget} (the step size collapsed to {dt:e} s; raise rtol, or max_steps if the run needs that many)")]
    StepBudget {
        time: f64,
        t_end: f64,
        budget: u64,
        dt: f64,
    },
    /// A particle's temperature passed its material's melting curve in a run with
    /// `on_melt = "stop"` (`docs/MODEL.md` §Melting): the model melts nothing, so the run stops
    /// where its solid EOS no longer describes the particle.
    #[error("particle {particle} at t = {time:e} s: temperature {temperature:.1} K passed the melting temperature T_m = {melting_temperature:.1} K of material {material:?} at its density {density:.6e} kg/m^3 (T/T_m = {homologous:.4}; the model does not melt: on_melt = \"stop\" stops here, \"warn\" notes it and goes on)")]
    Melted {
        particle: usize,
        time: f64,
        temperature: f64,
        melting_temperature: f64,
        homologous: f64,
        density: f64,
        material: String,
    },
    /// The run was interrupted by the caller.
    #[error("interrupted at t = {time:e} s after {steps} steps")]
    Interrupted { time: f64, steps: u64 },
    /// File input/output.
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

impl Error {
    /// The same error with its particle index (if any) mapped by `f`: the run loop numbers
    /// the particles its own way while stepping (`crate::run`) and reports the scene's.
    pub(crate) fn renumber_particle(mut self, f: impl Fn(usize) -> usize) -> Error {
        match &mut self {
            Error::EosRange { particle, .. }
            | Error::VolumeCollapse { particle, .. }
            | Error::NonFinite { particle, .. }
            | Error::EnergyDrift { particle, .. }
            | Error::StepTooLong { particle, .. }
            | Error::HeatCapacityTooSmall { particle, .. }
            | Error::BelowAbsoluteZero { particle, .. }
            | Error::Melted { particle, .. } => *particle = f(*particle),
            Error::Invalid { .. }
            | Error::UnknownMaterial { .. }
            | Error::InitialOverlap { .. }
            | Error::SceneFile(_)
            | Error::StepBudget { .. }
            | Error::Interrupted { .. }
            | Error::Io { .. } => {}
        }
        self
    }

    /// The exception class this error maps to.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::Invalid { .. }
            | Error::UnknownMaterial { .. }
            | Error::InitialOverlap { .. }
            | Error::BelowAbsoluteZero { .. }
            | Error::SceneFile(_) => ErrorKind::Scene,
            Error::EosRange { .. } | Error::VolumeCollapse { .. } => ErrorKind::EosRange,
            Error::NonFinite { .. }
            | Error::EnergyDrift { .. }
            | Error::StepTooLong { .. }
            | Error::HeatCapacityTooSmall { .. }
            | Error::StepBudget { .. } => ErrorKind::Numerical,
            Error::Interrupted { .. } => ErrorKind::Interrupted,
            Error::Io { .. } => ErrorKind::Io,
            Error::Melted { .. } => ErrorKind::Melt,
        }
    }

    /// Shorthand for [`Error::Invalid`]. The value is echoed as [`Echo`] shows it: floats in
    /// their shortest round-trip form, text capped at [`ECHO_MAX_CHARS`].
    pub fn invalid(field: impl Into<String>, value: impl Echo, reason: impl Into<String>) -> Self {
        Error::Invalid {
            field: field.into(),
            value: value.echo(),
            reason: reason.into(),
        }
    }
}

/// The longest text an error message echoes back: a longer value is cut there, and the
/// message says how long it was.
pub const ECHO_MAX_CHARS: usize = 200;

/// How an error message shows a value the user gave: short enough to read, exact enough to
/// find. Floats print in the shortest form that reads back to the same bits (plain decimal up
/// to 24 characters, else scientific: 1e300, not 301 digits); text is capped at
/// [`ECHO_MAX_CHARS`] characters.
pub trait Echo {
    /// The value as an error message shows it.
    fn echo(&self) -> String;
}

impl Echo for f64 {
    fn echo(&self) -> String {
        echo_f64(*self)
    }
}

impl Echo for str {
    fn echo(&self) -> String {
        echo_str(self)
    }
}

impl Echo for String {
    fn echo(&self) -> String {
        echo_str(self)
    }
}

impl<T: Echo + ?Sized> Echo for &T {
    fn echo(&self) -> String {
        (**self).echo()
    }
}

macro_rules! echo_integers {
    ($($t:ty),*) => {$(
        impl Echo for $t {
            fn echo(&self) -> String {
                self.to_string()
            }
        }
    )*};
}
echo_integers!(i32, i64, i128, u32, u64, usize);

/// `v` in its shortest round-trip form: Rust's plain decimal when that is at most 24
/// characters long, else scientific (`{:e}`, also shortest round-trip).
pub fn echo_f64(v: f64) -> String {
    let plain = v.to_string();
    if plain.len() <= 24 {
        plain
    } else {
        format!("{v:e}")
    }
}

/// `s`, or its first [`ECHO_MAX_CHARS`] characters and how long it was.
pub fn echo_str(s: &str) -> String {
    match s.char_indices().nth(ECHO_MAX_CHARS) {
        None => s.to_string(),
        Some((cut, _)) => format!("{}... ({} characters in all)", &s[..cut], s.chars().count()),
    }
}

/// Result alias used across the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Checks that `value` is finite, strictly positive and not subnormal (a subnormal scale
/// such as a radius of 1e-310 m underflows to 0 as soon as it is squared or divided into).
pub fn require_positive(field: impl Into<String>, value: f64) -> Result<f64> {
    if value.is_normal() && value > 0.0 {
        Ok(value)
    } else if value > 0.0 && value.is_finite() {
        Err(Error::invalid(
            field,
            value,
            format!("is subnormal: must be at least {:e}", f64::MIN_POSITIVE),
        ))
    } else {
        Err(Error::invalid(field, value, "must be finite and > 0"))
    }
}

/// Checks that `value` is finite.
pub fn require_finite(field: impl Into<String>, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::invalid(field, value, "must be finite"))
    }
}

/// Checks that `value` is finite and non-negative.
pub fn require_non_negative(field: impl Into<String>, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::invalid(field, value, "must be finite and >= 0"))
    }
}
