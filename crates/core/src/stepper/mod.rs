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

use crate::error::Result;
use crate::model::{Eval, Model};
use crate::state::State;

pub use crate::settings::StepperKind;

/// A one-step method. On entry to [`Stepper::step`], `ev` holds the evaluation at the current
/// state; on exit it must hold the evaluation at the new state (volumes and pressures at least;
/// forces as the stepper needs them).
pub trait Stepper {
    /// The stepper's kind: its name, order and cost are read from the kind's table
    /// ([`StepperKind::traits`]).
    const KIND: StepperKind;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Each implementation declares the kind whose table row describes it.
    #[test]
    fn every_stepper_declares_its_kind() {
        assert_eq!(Rk4::KIND, StepperKind::Rk4);
        assert_eq!(Verlet::KIND, StepperKind::Verlet);
        assert_eq!(Yoshida4::KIND, StepperKind::Yoshida4);
        assert_eq!(tableau::RK4.kind, StepperKind::Rk4);
        assert_eq!(tableau::DOPRI5.kind, StepperKind::Dopri5);
        assert_eq!(tableau::DOP853.kind, StepperKind::Dop853);
        for kind in StepperKind::ALL {
            assert_eq!(kind.name().parse::<StepperKind>().unwrap(), kind);
            assert_eq!(
                kind.adaptive(),
                matches!(kind, StepperKind::Dopri5 | StepperKind::Dop853)
            );
        }
        // The table's cost column is each tableau's stage count (the FSAL stage of DOPRI5
        // is the next step's first).
        for tab in [&tableau::RK4, &tableau::DOPRI5, &tableau::DOP853] {
            assert_eq!(
                tab.c.len() as u32,
                tab.kind.evaluations_per_step(),
                "{}",
                tab.kind
            );
        }
    }
}
