//! DOP853's dense output over a step: the 7th-order interpolant of the step's stages
//! (`stepper::tableau::DOP853_DENSE`) that locates an event inside the step without retaking
//! it. Three more right-hand-side evaluations build it; each point of it is a polynomial in
//! the step fraction.

use super::rhs::Deriv;
use crate::state::State;

/// The interpolant's coefficients F0..F6 of one step, per component (`Deriv`'s fields hold
/// the position, momentum and energy parts), and the step's size.
pub(super) struct Dense {
    pub(super) f: Vec<Deriv>,
    pub(super) h: f64,
}

impl Dense {
    pub(super) fn new(n: usize) -> Self {
        Dense {
            f: vec![Deriv::zeros(n); 7],
            h: 0.0,
        }
    }

    /// The state at `t0 + x` (0 ≤ x ≤ h) of the step from `y0`, into `out`:
    /// y0 + s (F0 + (1-s) (F1 + s (F2 + (1-s) (F3 + s (F4 + (1-s) (F5 + s F6)))))), s = x/h.
    pub(super) fn at(&self, y0: &State, x: f64, out: &mut State) {
        let s = x / self.h;
        let s1 = 1.0 - s;
        let w = [s, s1, s, s1, s, s1, s];
        let f = &self.f;
        for i in 0..y0.len() {
            let (mut px, mut pp, mut pu) =
                (f[6].dx[i] * w[6], f[6].dp[i] * w[6], f[6].du[i] * w[6]);
            for r in (0..6).rev() {
                px = (px + f[r].dx[i]) * w[r];
                pp = (pp + f[r].dp[i]) * w[r];
                pu = (pu + f[r].du[i]) * w[r];
            }
            out.position[i] = y0.position[i] + px;
            out.momentum[i] = y0.momentum[i] + pp;
            out.internal_energy[i] = y0.internal_energy[i] + pu;
        }
    }
}
