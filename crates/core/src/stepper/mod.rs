//! Time steppers. Each implements [`Stepper`] and is monomorphised into the run loop.
//!
//! * [`Rk4`]: classical 4th-order Runge–Kutta on (c, p, U), the paper's method.
//! * [`Verlet`]: velocity Verlet (kick–drift–kick), 2nd-order symplectic.
//! * [`Yoshida4`]: Yoshida's triple-jump composition of Verlet, 4th-order symplectic.
//!
//! The symplectic steppers advance U along each particle's isentrope during the drift
//! ([`crate::model::Model::advance_isentropic`]), so they integrate the Hamiltonian
//! H(c, p) = Σ p²/2m + Σ U_s(V(c)) exactly as a separable system and keep its energy error
//! bounded.

mod rk4;
mod symplectic;
pub mod tableau;

pub use rk4::Rk4;
pub use symplectic::{yoshida4_weights, Verlet, Yoshida4};

use crate::error::{Error, Result};
use crate::model::{Eval, Model};
use crate::state::State;
use serde::{Deserialize, Serialize};

/// A one-step method. On entry to [`Stepper::step`], `ev` holds the evaluation at the current
/// state; on exit it must hold the evaluation at the new state (volumes and pressures at least;
/// forces as the stepper needs them).
pub trait Stepper {
    /// Name used in settings, the CLI and Python.
    const NAME: &'static str;
    /// Order of accuracy on smooth problems.
    const ORDER: u32;
    /// Whether the method is symplectic (bounded energy error over long runs).
    const SYMPLECTIC: bool;
    /// Allocates the stepper's buffers for `model`.
    fn new(model: &Model) -> Self;
    /// Whether evaluations must fill volume rates (dU/dt = -P V').
    fn needs_volume_rate() -> bool;
    /// Whether the run loop may renumber the particles between steps ([`Stepper::relabel`];
    /// `crate::run`'s relabelling): steppers whose buffers do not follow stay at `false`.
    const RELABELS: bool = false;
    /// Renumbers the stepper's per-particle buffers: new particle k is old particle
    /// `order[k]`. Called between steps, only when [`Stepper::RELABELS`].
    fn relabel(&mut self, _order: &[u32]) {}
    /// Advances `st` from `t` to `t + dt`.
    fn step(
        &mut self,
        model: &mut Model,
        st: &mut State,
        ev: &mut Eval,
        t: f64,
        dt: f64,
    ) -> Result<()>;
}

/// The steppers by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum StepperKind {
    /// Classical Runge–Kutta 4.
    #[default]
    Rk4,
    /// Velocity Verlet.
    Verlet,
    /// Yoshida 4th-order symplectic composition.
    Yoshida4,
    /// Dormand–Prince 5(4), adaptive; always event-driven.
    Dopri5,
    /// Dormand–Prince 8(5,3) (DOP853), adaptive; always event-driven.
    Dop853,
}

impl StepperKind {
    /// Every stepper, in documentation order.
    pub const ALL: [StepperKind; 5] = [
        StepperKind::Rk4,
        StepperKind::Verlet,
        StepperKind::Yoshida4,
        StepperKind::Dopri5,
        StepperKind::Dop853,
    ];

    /// The stepper's name.
    pub fn name(self) -> &'static str {
        match self {
            StepperKind::Rk4 => Rk4::NAME,
            StepperKind::Verlet => Verlet::NAME,
            StepperKind::Yoshida4 => Yoshida4::NAME,
            StepperKind::Dopri5 => tableau::DOPRI5.name,
            StepperKind::Dop853 => tableau::DOP853.name,
        }
    }

    /// Order of accuracy.
    pub fn order(self) -> u32 {
        match self {
            StepperKind::Rk4 => Rk4::ORDER,
            StepperKind::Verlet => Verlet::ORDER,
            StepperKind::Yoshida4 => Yoshida4::ORDER,
            StepperKind::Dopri5 => tableau::DOPRI5.order,
            StepperKind::Dop853 => tableau::DOP853.order,
        }
    }

    /// Whether the stepper is symplectic.
    pub fn symplectic(self) -> bool {
        match self {
            StepperKind::Rk4 => Rk4::SYMPLECTIC,
            StepperKind::Verlet => Verlet::SYMPLECTIC,
            StepperKind::Yoshida4 => Yoshida4::SYMPLECTIC,
            StepperKind::Dopri5 | StepperKind::Dop853 => false,
        }
    }

    /// Force evaluations per step, used to compare costs.
    pub fn evaluations_per_step(self) -> u32 {
        match self {
            StepperKind::Rk4 => 4,
            StepperKind::Verlet => 1,
            StepperKind::Yoshida4 => 3,
            StepperKind::Dopri5 => 6,
            StepperKind::Dop853 => 12,
        }
    }

    /// Whether the stepper controls its step size from an embedded error estimate (these
    /// always run event-driven).
    pub fn adaptive(self) -> bool {
        matches!(self, StepperKind::Dopri5 | StepperKind::Dop853)
    }
}

impl std::str::FromStr for StepperKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        StepperKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                Error::invalid(
                    "stepper",
                    format!("{s:?}"),
                    format!(
                        "must be one of {}",
                        StepperKind::ALL.map(|k| k.name()).join(", ")
                    ),
                )
            })
    }
}

impl std::fmt::Display for StepperKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
