//! The EOS's temperature T_s = θ(μ) T0 + (U − U_s0(V))/(m c_p) of every sphere, fast: each
//! exchange needs it for every sphere in contact, and θ and U_s0 (a Gauss–Legendre quadrature,
//! `MieGruneisen::reference_isentrope`) cost some twenty transcendental evaluations a sphere.
//! Over the compressions of touching spheres, 0 < μ ≤ [`MU_FIT`], each material's θ(μ) and
//! U_s0/V0 are smooth (their nearest singularity, at μ = −1 or at the cold curve's pole
//! μ = 1/(s1 − 1), lies a hundred times the interval's half-width away), and a Chebyshev
//! interpolant of degree 12 of (θ − 1)/μ and of U_s0/(V0 μ²) reproduces them to rounding
//! (`tests.rs::the_fitted_temperature_is_the_eos_temperature`). Past `MU_FIT` the exact
//! functions are evaluated.

use crate::eos::MieGruneisen;
use crate::state::Properties;

/// The upper end of the fitted compressions.
pub(super) const MU_FIT: f64 = 0.02;
const DEGREE: usize = 12;

/// A Chebyshev interpolant on [0, MU_FIT].
#[derive(Debug, Clone)]
struct Fit([f64; DEGREE]);

impl Fit {
    /// The interpolant of `f` at the Chebyshev nodes (none of which is μ = 0).
    fn of(f: impl Fn(f64) -> f64) -> Fit {
        use std::f64::consts::PI;
        let n = DEGREE as f64;
        let vals: Vec<f64> = (0..DEGREE)
            .map(|k| {
                let x = (PI * (k as f64 + 0.5) / n).cos();
                f(0.5 * MU_FIT * (x + 1.0))
            })
            .collect();
        let mut c = [0.0; DEGREE];
        for (j, cj) in c.iter_mut().enumerate() {
            let s: f64 = (0..DEGREE)
                .map(|k| vals[k] * (PI * j as f64 * (k as f64 + 0.5) / n).cos())
                .sum();
            *cj = 2.0 * s / n;
        }
        c[0] *= 0.5;
        Fit(c)
    }

    /// Clenshaw's sum at μ in [0, MU_FIT].
    #[inline]
    fn at(&self, mu: f64) -> f64 {
        let x = 2.0 * mu / MU_FIT - 1.0;
        let (mut b1, mut b2) = (0.0, 0.0);
        for &c in self.0[1..].iter().rev() {
            let b0 = 2.0 * x * b1 - b2 + c;
            b2 = b1;
            b1 = b0;
        }
        x * b1 - b2 + self.0[0]
    }
}

/// θ(μ) and U_s0/V0 of one material.
#[derive(Debug, Clone)]
pub(super) struct EosFit {
    eos: MieGruneisen,
    theta: Fit,
    cold: Fit,
}

impl EosFit {
    pub(super) fn of(eos: &MieGruneisen) -> EosFit {
        EosFit {
            eos: *eos,
            theta: Fit::of(|mu| (eos.theta(mu) - 1.0) / mu),
            cold: Fit::of(|mu| eos.reference_isentrope(1.0, mu) / (mu * mu)),
        }
    }

    /// (θ(μ), U_s0/V0) at compression `mu`.
    #[inline]
    pub(super) fn at(&self, mu: f64) -> (f64, f64) {
        if mu > 0.0 && mu <= MU_FIT {
            (1.0 + mu * self.theta.at(mu), mu * mu * self.cold.at(mu))
        } else if mu == 0.0 {
            (1.0, 0.0)
        } else {
            (self.eos.theta(mu), self.eos.reference_isentrope(1.0, mu))
        }
    }
}

/// T_s of particle `i` at volume `v` with internal energy `u`, and 1/(m c_p), from `fits`
/// (indexed by material).
#[inline]
pub(super) fn temperature(
    fits: &[EosFit],
    props: &Properties,
    i: usize,
    v: f64,
    u: f64,
) -> (f64, f64) {
    let inv_c = 1.0 / (props.mass[i] * props.specific_heat[i]);
    let v0 = props.rest_volume[i];
    let (theta, cold) = fits[props.material[i] as usize].at(v0 / v - 1.0);
    (theta * props.t0[i] + (u - v0 * cold) * inv_c, inv_c)
}
