//! The integrator inside contact segments: explicit Runge–Kutta tableaus (with their error
//! estimates) and the symplectic compositions, over the fixed-set right-hand side.

use super::contacts::ContactSet;
use super::dense::Dense;
use super::rhs::{Deriv, SetRhs};
use crate::error::Result;
use crate::model::{Eval, Model};
use crate::scene::Scene;
use crate::settings::{RunSettings, StepperKind};
use crate::state::State;
use crate::stepper::tableau::{ErrorEstimate, Tableau, DOP853, DOP853_DENSE, DOPRI5, RK4};
use crate::stepper::yoshida4_weights;
use nalgebra::Vector3;

/// The time-stepping method inside contact segments.
pub(super) enum Method {
    Rk(&'static Tableau),
    Symplectic(Vec<f64>),
}

/// Buffers and method of the event-driven loop.
pub(super) struct Integrator<'m> {
    pub(super) rhs: SetRhs<'m>,
    pub(super) method: Method,
    k: Vec<Deriv>,
    k_new: Deriv,
    /// DOP853's three dense-output stages, and the interpolant of the last step
    /// ([`Integrator::dense`]); empty for the other methods.
    extra: Vec<Deriv>,
    pub(super) dense: Option<Dense>,
    stage: State,
    ev_stage: Eval,
    v_old: Vec<f64>,
    f_q: Vec<Vector3<f64>>,
    pub(super) evaluations: u64,
    /// Reference scales of the error norm: radius, momentum and energy per particle.
    scale_x: Vec<f64>,
    scale_p: Vec<f64>,
    scale_u: Vec<f64>,
    pub(super) rtol: f64,
}

impl<'m> Integrator<'m> {
    /// The integrator of `settings.stepper` for `scene`, with error scales from the scene's
    /// fastest particle (at least 1 m/s).
    pub(super) fn new(model: &'m Model, settings: &RunSettings, scene: &Scene, rtol: f64) -> Self {
        let n = scene.len();
        let props = &model.props;
        let method = match settings.stepper {
            StepperKind::Rk4 => Method::Rk(&RK4),
            StepperKind::Dopri5 => Method::Rk(&DOPRI5),
            StepperKind::Dop853 => Method::Rk(&DOP853),
            StepperKind::Verlet => Method::Symplectic(vec![1.0]),
            StepperKind::Yoshida4 => Method::Symplectic(yoshida4_weights().to_vec()),
        };
        let v_ref = scene
            .velocities()
            .iter()
            .map(|v| v.norm())
            .fold(1.0, f64::max);
        let dop853 = settings.stepper == StepperKind::Dop853;
        let stages = match &method {
            Method::Rk(t) => t.c.len(),
            Method::Symplectic(_) => 0,
        };
        Integrator {
            rhs: SetRhs {
                model,
                viscous_force: !matches!(method, Method::Symplectic(_)),
            },
            method,
            k: vec![Deriv::zeros(n); stages.max(1)],
            k_new: Deriv::zeros(n),
            extra: vec![Deriv::zeros(n); if dop853 { 3 } else { 0 }],
            dense: dop853.then(|| Dense::new(n)),
            stage: State::zeros(n),
            ev_stage: Eval::new(props),
            v_old: props.rest_volume.clone(),
            f_q: Vec::new(),
            evaluations: 0,
            scale_x: props.radius.clone(),
            scale_p: props.mass.iter().map(|m| m * v_ref).collect(),
            scale_u: props.mass.iter().map(|m| m * v_ref * v_ref).collect(),
            rtol,
        }
    }

    /// One step of size h from (y0, ev0) into (y1, ev1). Returns the error norm (0 for
    /// fixed-step methods).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn step(
        &mut self,
        set: &ContactSet,
        y0: &State,
        ev0: &Eval,
        t: f64,
        h: f64,
        y1: &mut State,
        ev1: &mut Eval,
    ) -> Result<f64> {
        let n = y0.len();
        match &self.method {
            Method::Rk(tab) => {
                self.k[0].set_from(self.rhs.model, y0, ev0);
                for s in 1..tab.c.len() {
                    let row = tab.a[s];
                    for i in 0..n {
                        let (mut dx, mut dp, mut du) = (Vector3::zeros(), Vector3::zeros(), 0.0);
                        for (j, &a) in row.iter().enumerate().take(s) {
                            if a != 0.0 {
                                dx += self.k[j].dx[i] * a;
                                dp += self.k[j].dp[i] * a;
                                du += self.k[j].du[i] * a;
                            }
                        }
                        self.stage.position[i] = y0.position[i] + dx * h;
                        self.stage.momentum[i] = y0.momentum[i] + dp * h;
                        self.stage.internal_energy[i] = y0.internal_energy[i] + du * h;
                    }
                    self.rhs
                        .eval(set, &self.stage, t + tab.c[s] * h, &mut self.ev_stage)?;
                    self.evaluations += 1;
                    self.k[s].set_from(self.rhs.model, &self.stage, &self.ev_stage);
                }
                for i in 0..n {
                    let (mut dx, mut dp, mut du) = (Vector3::zeros(), Vector3::zeros(), 0.0);
                    for (j, &b) in tab.b.iter().enumerate() {
                        dx += self.k[j].dx[i] * b;
                        dp += self.k[j].dp[i] * b;
                        du += self.k[j].du[i] * b;
                    }
                    y1.position[i] = y0.position[i] + dx * h;
                    y1.momentum[i] = y0.momentum[i] + dp * h;
                    y1.internal_energy[i] = y0.internal_energy[i] + du * h;
                }
                self.rhs.eval(set, y1, t + h, ev1)?;
                self.evaluations += 1;
                Ok(match tab.error {
                    ErrorEstimate::None => 0.0,
                    ErrorEstimate::Embedded(e) => {
                        self.k_new.set_from(self.rhs.model, y1, ev1);
                        self.error_norm(y0, y1, h, |c, i| {
                            let s = tab.b.len();
                            let mut acc = c.pick(&self.k_new, i) * e[s];
                            for (j, &ej) in e.iter().enumerate().take(s) {
                                acc += c.pick(&self.k[j], i) * ej;
                            }
                            acc
                        })
                    }
                    ErrorEstimate::Dop853 { e5, e3 } => {
                        self.k_new.set_from(self.rhs.model, y1, ev1);
                        let s = tab.b.len();
                        let comb = |w: &[f64], c: Comp, i: usize| {
                            let mut acc = c.pick(&self.k_new, i) * w[s];
                            for (j, &wj) in w.iter().enumerate().take(s) {
                                acc += c.pick(&self.k[j], i) * wj;
                            }
                            acc
                        };
                        let e5n = self.error_norm(y0, y1, 1.0, |c, i| comb(e5, c, i));
                        let e3n = self.error_norm(y0, y1, 1.0, |c, i| comb(e3, c, i));
                        if e5n == 0.0 && e3n == 0.0 {
                            0.0
                        } else {
                            // Hairer: err = |h| err5² / sqrt(err5² + 0.01 err3²) (RMS norms).
                            h.abs() * e5n * e5n / (e5n * e5n + 0.01 * e3n * e3n).sqrt()
                        }
                    }
                })
            }
            Method::Symplectic(weights) => {
                y1.clone_from(y0);
                ev1.clone_from(ev0);
                // Splitting D(h/2) ∘ Φ_h ∘ D(h/2) with the dissipative sub-flow outside the
                // composition (a no-op for conservative scenes).
                self.rhs
                    .dissipate(set, y1, t, 0.5 * h, ev1, &mut self.f_q)?;
                let mut tt = t;
                let p = &self.rhs.model.props;
                for &w in weights {
                    let sub = w * h;
                    for i in 0..n {
                        y1.momentum[i] += ev1.force[i] * (0.5 * sub);
                        y1.position[i] += y1.momentum[i] * (p.inv_mass[i] * sub);
                    }
                    self.v_old.copy_from_slice(&ev1.volume);
                    // Volumes at the drifted positions, then U along the isentrope.
                    self.rhs.volumes(set, y1, ev1);
                    self.rhs
                        .model
                        .advance_isentropic(&self.v_old, ev1, &mut y1.internal_energy);
                    // Failures are reported inside [t, t + h]: the triple jump's middle
                    // sub-step runs backwards, so tt + sub can lie before t (negative times
                    // in error messages at t = 0).
                    self.rhs.finish(set, y1, (tt + sub).clamp(t, t + h), ev1)?;
                    self.evaluations += 1;
                    for i in 0..n {
                        y1.momentum[i] += ev1.force[i] * (0.5 * sub);
                    }
                    tt += sub;
                }
                // Volume rates (for peak detection) at the final momenta.
                self.rhs.rates(set, y1, ev1);
                if self.rhs.model.dissipative() {
                    self.rhs.model.viscous_pressures(ev1);
                    self.rhs
                        .dissipate(set, y1, t + h, 0.5 * h, ev1, &mut self.f_q)?;
                }
                Ok(0.0)
            }
        }
    }

    /// Builds DOP853's interpolant (`self.dense`) of the step just taken, from (y0, t) by h
    /// to y1: the step's stages are still in `self.k` and `self.k_new`. Three more
    /// right-hand-side evaluations. A failing extra stage (a state past the EOS's range) is
    /// returned as its error, and the interpolant is not to be used.
    pub(super) fn build_dense(
        &mut self,
        set: &ContactSet,
        y0: &State,
        y1: &State,
        t: f64,
        h: f64,
    ) -> Result<()> {
        let Some(mut dense) = self.dense.take() else {
            return Ok(());
        };
        let out = self.fill_dense(set, y0, y1, t, h, &mut dense);
        self.dense = Some(dense);
        out
    }

    fn fill_dense(
        &mut self,
        set: &ContactSet,
        y0: &State,
        y1: &State,
        t: f64,
        h: f64,
        dense: &mut Dense,
    ) -> Result<()> {
        let n = y0.len();
        let tab = &DOP853_DENSE;
        // Stage j of the extended scheme: 0..12 the step's, 12 the FSAL f(t + h, y1), 13..16
        // the extra ones.
        for r in 0..3 {
            let row = &tab.a_extra[r];
            for i in 0..n {
                let (mut dx, mut dp, mut du) = (Vector3::zeros(), Vector3::zeros(), 0.0);
                for (j, &a) in row.iter().enumerate().take(13 + r) {
                    if a != 0.0 {
                        let k = self.extended(j);
                        dx += k.dx[i] * a;
                        dp += k.dp[i] * a;
                        du += k.du[i] * a;
                    }
                }
                self.stage.position[i] = y0.position[i] + dx * h;
                self.stage.momentum[i] = y0.momentum[i] + dp * h;
                self.stage.internal_energy[i] = y0.internal_energy[i] + du * h;
            }
            self.rhs
                .eval(set, &self.stage, t + tab.c_extra[r] * h, &mut self.ev_stage)?;
            self.evaluations += 1;
            self.extra[r].set_from(self.rhs.model, &self.stage, &self.ev_stage);
        }
        let (k0, k12) = (&self.k[0], &self.k_new);
        let [f0, f1, f2, rest @ ..] = &mut dense.f[..] else {
            unreachable!("seven rows")
        };
        for i in 0..n {
            let dx = y1.position[i] - y0.position[i];
            let dp = y1.momentum[i] - y0.momentum[i];
            let du = y1.internal_energy[i] - y0.internal_energy[i];
            (f0.dx[i], f0.dp[i], f0.du[i]) = (dx, dp, du);
            f1.dx[i] = k0.dx[i] * h - dx;
            f1.dp[i] = k0.dp[i] * h - dp;
            f1.du[i] = k0.du[i] * h - du;
            f2.dx[i] = dx * 2.0 - (k12.dx[i] + k0.dx[i]) * h;
            f2.dp[i] = dp * 2.0 - (k12.dp[i] + k0.dp[i]) * h;
            f2.du[i] = 2.0 * du - (k12.du[i] + k0.du[i]) * h;
        }
        for (r, fr) in rest.iter_mut().enumerate() {
            for i in 0..n {
                let (mut dx, mut dp, mut du) = (Vector3::zeros(), Vector3::zeros(), 0.0);
                for (j, &d) in tab.d[r].iter().enumerate() {
                    if d != 0.0 {
                        let k = self.extended(j);
                        dx += k.dx[i] * d;
                        dp += k.dp[i] * d;
                        du += k.du[i] * d;
                    }
                }
                fr.dx[i] = dx * h;
                fr.dp[i] = dp * h;
                fr.du[i] = du * h;
            }
        }
        dense.h = h;
        Ok(())
    }

    /// Stage `j` of DOP853's extended scheme (see [`Integrator::build_dense`]).
    fn extended(&self, j: usize) -> &Deriv {
        match j {
            0..=11 => &self.k[j],
            12 => &self.k_new,
            _ => &self.extra[j - 13],
        }
    }

    /// RMS norm of the error estimate `err(c, i)` (times h) over all components, each scaled
    /// by rtol times its reference size.
    pub(super) fn error_norm(
        &self,
        y0: &State,
        y1: &State,
        h: f64,
        err: impl Fn(Comp, usize) -> f64,
    ) -> f64 {
        let n = y0.len();
        let mut sum = 0.0;
        for i in 0..n {
            for c in 0..3 {
                let ex = err(Comp::X(c), i) * h / (self.rtol * self.scale_x[i]);
                let sp = self.rtol
                    * (self.scale_p[i] + y0.momentum[i][c].abs().max(y1.momentum[i][c].abs()));
                let ep = err(Comp::P(c), i) * h / sp;
                sum += ex * ex + ep * ep;
            }
            let su = self.rtol
                * (self.scale_u[i] + y0.internal_energy[i].abs().max(y1.internal_energy[i].abs()));
            let eu = err(Comp::U, i) * h / su;
            sum += eu * eu;
        }
        (sum / (7 * n) as f64).sqrt()
    }
}

/// One scalar component of a particle's derivative.
#[derive(Clone, Copy)]
pub(super) enum Comp {
    X(usize),
    P(usize),
    U,
}

impl Comp {
    #[inline]
    pub(super) fn pick(self, k: &Deriv, i: usize) -> f64 {
        match self {
            Comp::X(c) => k.dx[i][c],
            Comp::P(c) => k.dp[i][c],
            Comp::U => k.du[i],
        }
    }
}
