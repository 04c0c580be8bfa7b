//! Steinberg's Mie–Grüneisen equation of state (paper eq. 3), in the convention that
//! reproduces the paper's figures: `mu = rho/rho0 - 1`, `E = U/V0`.
//!
//! See `docs/MODEL.md` §EOS. Compression (`mu > 0`):
//!
//! ```text
//!        rho0 c² mu [1 + (1 - γ0/2) mu - (b/2) mu²]
//! P = ------------------------------------------------- + (γ0 + b mu) E
//!     [1 - (S1-1) mu - S2 mu²/(mu+1) - S3 mu³/(mu+1)²]²
//! ```
//!
//! Expansion (`mu <= 0`): `P = rho0 c² mu + (γ0 + b mu) E`.

use serde::{Deserialize, Serialize};

/// Coefficients of the Steinberg/Mie–Grüneisen EOS for one material.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MieGruneisen {
    /// Reference density rho0 [kg/m³].
    pub rho0: f64,
    /// Bulk sound speed c_s0 [m/s].
    pub c0: f64,
    /// Grüneisen gamma at the reference state.
    pub gamma0: f64,
    /// First-order volume correction of gamma.
    pub b: f64,
    /// Hugoniot slope coefficients (`us = c0 + S1 up + S2 up²/us + ...`).
    pub s1: f64,
    pub s2: f64,
    pub s3: f64,
}

/// The denominator of the compression branch, D(mu), and its derivative.
#[inline]
fn denominator(e: &MieGruneisen, mu: f64) -> (f64, f64) {
    if e.s2 == 0.0 && e.s3 == 0.0 {
        // The common case (steel: S2 = S3 = 0) without the four divisions of the S2 and S3
        // terms, which are then exact zeros: the same bits as the general expression.
        return (1.0 - (e.s1 - 1.0) * mu, -(e.s1 - 1.0));
    }
    let m1 = mu + 1.0;
    let d = 1.0 - (e.s1 - 1.0) * mu - e.s2 * mu * mu / m1 - e.s3 * mu * mu * mu / (m1 * m1);
    let dd = -(e.s1 - 1.0)
        - e.s2 * (mu * mu + 2.0 * mu) / (m1 * m1)
        - e.s3 * (mu * mu * mu + 3.0 * mu * mu) / (m1 * m1 * m1);
    (d, dd)
}

/// The `mu_max` results of the last few EOSes, keyed by their coefficients' bits.
mod mu_max_cache {
    use std::sync::Mutex;

    const SLOTS: usize = 8;
    static CACHE: Mutex<Vec<([u64; 7], f64)>> = Mutex::new(Vec::new());

    pub(super) fn get(key: &[u64; 7]) -> Option<f64> {
        let c = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        c.iter().find(|(k, _)| k == key).map(|&(_, mu)| mu)
    }

    pub(super) fn put(key: [u64; 7], mu: f64) {
        let mut c = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        if c.len() >= SLOTS {
            c.remove(0);
        }
        c.push((key, mu));
    }
}

impl MieGruneisen {
    /// rho0 c², the bulk modulus at the reference state [Pa].
    #[inline]
    pub fn bulk_modulus(&self) -> f64 {
        self.rho0 * self.c0 * self.c0
    }

    /// Grüneisen coefficient Γ(mu) = γ0 + b mu, multiplying E in both branches.
    #[inline]
    pub fn gruneisen(&self, mu: f64) -> f64 {
        self.gamma0 + self.b * mu
    }

    /// Cold (E = 0) pressure P_c(mu) and its derivative dP_c/dmu.
    #[inline]
    pub fn cold(&self, mu: f64) -> (f64, f64) {
        if mu <= 0.0 {
            let k = self.bulk_modulus();
            return (k * mu, k);
        }
        self.cold_compression(mu)
    }

    /// The compression branch of the cold curve and its derivative, continued analytically to
    /// any mu > -1. Event-driven runs use it for every particle in contact, so that the
    /// right-hand side stays smooth when a contact closes at mu = 0.
    #[inline]
    pub fn cold_compression(&self, mu: f64) -> (f64, f64) {
        let k = self.bulk_modulus();
        let a1 = 1.0 - 0.5 * self.gamma0;
        let n = 1.0 + a1 * mu - 0.5 * self.b * mu * mu;
        let dn = a1 - self.b * mu;
        let (d, dd) = denominator(self, mu);
        // One division: every run evaluates this once per particle in contact and step, and
        // a division's latency (not its result's last bit) is what the pressure pass waits on.
        let inv_d = 1.0 / d;
        let inv_d2 = inv_d * inv_d;
        let p = k * mu * n * inv_d2;
        let dp = k * ((n + mu * dn) * inv_d2 - 2.0 * mu * n * dd * (inv_d2 * inv_d));
        (p, dp)
    }

    /// Pressure P(mu, E) [Pa], with E the internal energy per unit reference volume [J/m³].
    #[inline]
    pub fn pressure(&self, mu: f64, e: f64) -> f64 {
        self.cold(mu).0 + self.gruneisen(mu) * e
    }

    /// Pressure on the analytic continuation of the compression branch (see
    /// [`MieGruneisen::cold_compression`]).
    #[inline]
    pub fn pressure_compression(&self, mu: f64, e: f64) -> f64 {
        self.cold_compression(mu).0 + self.gruneisen(mu) * e
    }

    /// Isentropic sound speed [m/s] at (mu, E):
    /// c² = (1/rho0) [∂P/∂mu + (∂P/∂E) P/(1+mu)²], since dE = P dmu/(1+mu)² along an isentrope.
    /// Returns 0 where the EOS has lost stability (c² <= 0).
    pub fn sound_speed(&self, mu: f64, e: f64) -> f64 {
        let (pc, dpc) = self.cold(mu);
        let g = self.gruneisen(mu);
        let p = pc + g * e;
        let dp_dmu = dpc + self.b * e;
        let c2 = (dp_dmu + g * p / ((1.0 + mu) * (1.0 + mu))) / self.rho0;
        if c2 > 0.0 {
            c2.sqrt()
        } else {
            0.0
        }
    }

    /// The largest compression mu for which the EOS is physical: the first mu > 0 at which the
    /// cold curve stops rising (dP_c/dmu = 0, a negative bulk modulus beyond) or its denominator
    /// reaches zero. Infinite if neither happens below mu = 1e3.
    pub fn mu_max(&self) -> f64 {
        // The scan costs ~200 cold-curve evaluations, and every run's set-up asks for it
        // once per material (the model, the validation, the melting watch): the last few
        // EOSes' results are kept, keyed by their coefficients' bits (the same value).
        let key = self.bits();
        if let Some(mu) = mu_max_cache::get(&key) {
            return mu;
        }
        let mu = self.mu_max_scan();
        mu_max_cache::put(key, mu);
        mu
    }

    /// The coefficients' bits, the key of the `mu_max` cache.
    fn bits(&self) -> [u64; 7] {
        [
            self.rho0,
            self.c0,
            self.gamma0,
            self.b,
            self.s1,
            self.s2,
            self.s3,
        ]
        .map(f64::to_bits)
    }

    /// [`MieGruneisen::mu_max`] without the cache.
    fn mu_max_scan(&self) -> f64 {
        let bad = |mu: f64| {
            let (d, _) = denominator(self, mu);
            d <= 0.0 || self.cold(mu).1 <= 0.0
        };
        // Geometric scan for a bracket, then bisection to full precision.
        let mut lo = 0.0;
        let mut hi = 1e-3;
        while !bad(hi) {
            lo = hi;
            hi *= 1.05;
            if hi > 1e3 {
                return f64::INFINITY;
            }
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if bad(mid) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        lo
    }

    /// Advances the internal energy U [J] of a particle of reference volume `v0` along its
    /// isentrope dU = -P dV, from volume `va` to `vb`.
    ///
    /// This is what makes the symplectic steppers exact Hamiltonian integrators: the potential
    /// of a particle is U_s(V), its internal energy as a function of volume at fixed entropy.
    /// dU/dV = -P_c(mu(V)) - Γ(mu(V)) U / V0 is linear in U. A step of at most
    /// [`ISENTROPE_HERMITE_MAX_DMU`] in mu (every step of a run at the automatic step size) is
    /// one step of the 4th-order Hermite rule ([`MieGruneisen::isentrope_hermite`], two
    /// cold-curve evaluations); a longer one is integrated with classical RK4 in V over
    /// sub-intervals of at most 1e-3 in mu. Both are far below the stepper's error.
    pub fn isentrope(&self, v0: f64, va: f64, vb: f64, ua: f64) -> f64 {
        if va == vb {
            return ua;
        }
        let a = self.cold_point(v0, va);
        let b = self.cold_point(v0, vb);
        self.isentrope_between(v0, va, vb, ua, &a, &b)
    }

    /// [`MieGruneisen::isentrope`] with the cold curve at both ends given (`a` at `va`, `b` at
    /// `vb`, from [`MieGruneisen::cold_point`]): the symplectic steppers' pass keeps the end
    /// of one step for the start of the next, so a step costs one cold-curve evaluation,
    /// which the pressure at `vb` then reuses.
    #[inline]
    pub fn isentrope_between(
        &self,
        v0: f64,
        va: f64,
        vb: f64,
        ua: f64,
        a: &ColdPoint,
        b: &ColdPoint,
    ) -> f64 {
        self.isentrope_between_inv(v0, 1.0 / v0, va, vb, ua, a, b)
    }

    /// [`MieGruneisen::isentrope_between`] with 1/V0 given (`inv_v0`, bitwise 1.0 / v0).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn isentrope_between_inv(
        &self,
        v0: f64,
        inv_v0: f64,
        va: f64,
        vb: f64,
        ua: f64,
        a: &ColdPoint,
        b: &ColdPoint,
    ) -> f64 {
        if va == vb {
            return ua;
        }
        if (b.mu - a.mu).abs() <= ISENTROPE_HERMITE_MAX_DMU {
            self.isentrope_hermite_inv(inv_v0, vb - va, ua, a, b)
        } else {
            self.isentrope_rk4(v0, va, vb, ua)
        }
    }

    /// The mu = V0/V - 1 of volume `v` and the cold curve P_c, dP_c/dmu there.
    #[inline]
    pub fn cold_point(&self, v0: f64, v: f64) -> ColdPoint {
        let mu = v0 / v - 1.0;
        let (pc, dpc) = self.cold(mu);
        ColdPoint { mu, pc, dpc }
    }

    /// One step of the two-point Hermite (corrected trapezoid) rule for the linear ODE
    /// u' = A(V) + B(V) u, A = -P_c(mu), B = -Γ(mu)/V0, over h = V_b - V_a:
    ///
    /// ```text
    /// u_b = u_a + h/2 (f_a + f_b) + h²/12 (f'_a - f'_b),   f = A + B u,  f' = A' + B' u + B f
    /// ```
    ///
    /// with A' = dP_c/dmu (1+mu)²/V0 and B' = b (1+mu)²/V0² (dmu/dV = -(1+mu)²/V0). Implicit
    /// in u_b but linear, so solved in closed form. 4th order (local error h⁵ f⁽⁵⁾/720), and
    /// symmetric: the step from b back to a undoes the step from a to b, like the exact
    /// isentrope and like the Störmer–Verlet map it serves.
    #[inline]
    pub fn isentrope_hermite(&self, v0: f64, h: f64, ua: f64, a: &ColdPoint, b: &ColdPoint) -> f64 {
        self.isentrope_hermite_inv(1.0 / v0, h, ua, a, b)
    }

    /// [`MieGruneisen::isentrope_hermite`] with 1/V0 given.
    #[inline]
    pub fn isentrope_hermite_inv(
        &self,
        inv_v0: f64,
        h: f64,
        ua: f64,
        a: &ColdPoint,
        b: &ColdPoint,
    ) -> f64 {
        let sa = (1.0 + a.mu) * (1.0 + a.mu) * inv_v0;
        let sb = (1.0 + b.mu) * (1.0 + b.mu) * inv_v0;
        let (ca, cb) = (-a.pc, -b.pc);
        let (ba, bb) = (
            -self.gruneisen(a.mu) * inv_v0,
            -self.gruneisen(b.mu) * inv_v0,
        );
        let (dca, dcb) = (a.dpc * sa, b.dpc * sb);
        let (dba, dbb) = (self.b * sa * inv_v0, self.b * sb * inv_v0);
        let fa = ca + ba * ua;
        let dfa = dca + dba * ua + ba * fa;
        let (h2, h12) = (0.5 * h, h * h * (1.0 / 12.0));
        let rhs = ua + h2 * (fa + cb) + h12 * (dfa - dcb - bb * cb);
        let den = 1.0 - h2 * bb + h12 * (dbb + bb * bb);
        rhs / den
    }

    /// The isentrope by classical RK4 in V over sub-intervals of at most 1e-3 in mu.
    pub fn isentrope_rk4(&self, v0: f64, va: f64, vb: f64, ua: f64) -> f64 {
        if va == vb {
            return ua;
        }
        let dmu = (v0 / vb - v0 / va).abs();
        let n = (dmu / 1e-3).ceil().clamp(1.0, 1e6) as usize;
        let h = (vb - va) / n as f64;
        let f = |v: f64, u: f64| {
            let mu = v0 / v - 1.0;
            -self.pressure(mu, u / v0)
        };
        let mut v = va;
        let mut u = ua;
        for _ in 0..n {
            let k1 = f(v, u);
            let k2 = f(v + 0.5 * h, u + 0.5 * h * k1);
            let k3 = f(v + 0.5 * h, u + 0.5 * h * k2);
            let k4 = f(v + h, u + h * k3);
            u += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            v += h;
        }
        u
    }
}

/// Largest step in mu that [`MieGruneisen::isentrope`] takes with the one-step Hermite rule.
/// At the automatic step size a particle's mu changes by ~1e-5 per step or less; the rule's
/// local error there is ~(Δmu)⁵ K V0, some 20 orders of magnitude below U.
pub const ISENTROPE_HERMITE_MAX_DMU: f64 = 1e-4;

/// The cold curve at one volume: mu = V0/V - 1, P_c(mu), dP_c/dmu.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ColdPoint {
    /// Compression mu.
    pub mu: f64,
    /// Cold pressure P_c(mu) [Pa].
    pub pc: f64,
    /// dP_c/dmu [Pa].
    pub dpc: f64,
}

/// Gauss–Legendre nodes and weights on [-1, 1], 8 points (exact for degree-15 polynomials).
const GL8: [(f64, f64); 8] = [
    (-0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
    (-0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (-0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (-0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_47),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_26),
];

impl MieGruneisen {
    /// θ(mu) = exp(∫₀^mu Γ(m)/(1+m)² dm) = (1+mu)^b exp((γ0 - b) mu/(1+mu)): the factor by
    /// which an isentrope's thermal energy grows with compression. Every isentrope of this EOS
    /// is U(V) = U_s0(V) + σ θ(mu(V)) for a constant σ (the linear ODE dU/dV = -P_c - Γ U/V0).
    pub fn theta(&self, mu: f64) -> f64 {
        if mu == 0.0 {
            // Exactly what the formula gives there (1^b = 1 and e^0 = 1 are exact), without
            // its pow and exp: the entropy of every frame of a particle out of contact.
            return 1.0;
        }
        (1.0 + mu).powf(self.b) * ((self.gamma0 - self.b) * mu / (1.0 + mu)).exp()
    }

    /// U_s0: the internal energy [J] on the isentrope through the reference state (V0, U = 0),
    /// at compression `mu`, for a particle of reference volume `v0`:
    /// U_s0 = θ(mu) V0 ∫₀^mu P_c(m) / (θ(m) (1+m)²) dm (composite 8-point Gauss–Legendre,
    /// panels of at most 0.02 in mu: exact to round-off for this smooth integrand).
    pub fn reference_isentrope(&self, v0: f64, mu: f64) -> f64 {
        if mu == 0.0 {
            return 0.0;
        }
        let panels = (mu.abs() / 0.02).ceil().max(1.0) as usize;
        let h = mu / panels as f64;
        let mut sum = 0.0;
        for k in 0..panels {
            let mid = (k as f64 + 0.5) * h;
            for (x, w) in GL8 {
                let m = mid + 0.5 * h * x;
                sum += w * self.cold(m).0 / (self.theta(m) * (1.0 + m) * (1.0 + m));
            }
        }
        self.theta(mu) * v0 * 0.5 * h * sum
    }

    /// The entropy coordinate σ = (U - U_s0(V)) / θ(mu) [J]: constant along every isentrope,
    /// so it changes only by dissipation, dσ = -q dV / θ ≥ 0 in compression.
    pub fn entropy_coordinate(&self, v0: f64, v: f64, u: f64) -> f64 {
        let mu = v0 / v - 1.0;
        (u - self.reference_isentrope(v0, mu)) / self.theta(mu)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steel() -> MieGruneisen {
        MieGruneisen {
            rho0: 7810.0,
            c0: 4578.0,
            gamma0: 1.67,
            b: 0.43,
            s1: 1.33,
            s2: 0.0,
            s3: 0.0,
        }
    }

    #[test]
    fn cold_derivative_matches_finite_difference() {
        let e = MieGruneisen {
            s2: 0.3,
            s3: 0.1,
            ..steel()
        };
        for &mu in &[-0.1, 0.01, 0.2, 0.8, 1.5] {
            let h = 1e-6;
            let fd = (e.cold(mu + h).0 - e.cold(mu - h).0) / (2.0 * h);
            let an = e.cold(mu).1;
            assert!(
                (fd - an).abs() < 1e-6 * an.abs(),
                "mu={mu}: fd {fd} vs {an}"
            );
        }
    }

    /// The cache gives the scan's bits, per EOS: a changed coefficient is a new key.
    #[test]
    fn mu_max_cache_gives_the_scan_per_eos() {
        let a = steel();
        let b = MieGruneisen { s1: 1.6, ..steel() };
        for _ in 0..2 {
            assert_eq!(a.mu_max().to_bits(), a.mu_max_scan().to_bits());
            assert_eq!(b.mu_max().to_bits(), b.mu_max_scan().to_bits());
        }
        assert_ne!(a.mu_max(), b.mu_max());
    }

    #[test]
    fn steel_cold_curve_peaks_near_3_27_rho0() {
        let mu = steel().mu_max();
        assert!(
            (mu + 1.0 - 3.27).abs() < 0.01,
            "rho_max/rho0 = {}",
            mu + 1.0
        );
        assert!(steel().cold(mu * 0.999).1 > 0.0);
    }

    #[test]
    fn reference_sound_speed_is_c0() {
        let e = steel();
        assert!((e.sound_speed(0.0, 0.0) - 4578.0).abs() < 1e-9);
    }

    #[test]
    fn entropy_coordinate_is_constant_along_isentropes() {
        // Start off the reference isentrope (σ ≠ 0), compress along dU = -P dV: σ is unchanged.
        let e = steel();
        let v0 = 1e-5;
        let u_start = 3.0;
        let s0 = e.entropy_coordinate(v0, v0, u_start);
        assert!((s0 - u_start).abs() < 1e-12);
        for f in [0.99, 0.95, 0.9, 0.8] {
            let u = e.isentrope(v0, v0, f * v0, u_start);
            let s = e.entropy_coordinate(v0, f * v0, u);
            assert!(
                (s - s0).abs() < 1e-9 * u.abs().max(1.0),
                "V = {f} V0: σ = {s} vs {s0} (U = {u})"
            );
        }
    }

    /// The one-step Hermite rule against the RK4 path it replaces for short steps and against
    /// the exact isentrope U_s0(V) + σ θ(mu): on steel and on an EOS with S2, S3 ≠ 0, from
    /// mu = 0 to 0.5, hot and cold, compressing and expanding by up to the rule's limit of
    /// 1e-4 in mu. The differences are round-off (< 1e-13 of the energy scale: U, or a light
    /// contact's K V0 (1e-3)² near onset), while one
    /// Verlet step at the automatic step size errs by ~(π/2000)² ≈ 2.5e-6 of the contact's
    /// energy: the rule is 7 orders of magnitude below the stepper.
    #[test]
    fn hermite_isentrope_matches_rk4_and_the_exact_isentrope() {
        let general = MieGruneisen {
            s2: 0.3,
            s3: 0.1,
            ..steel()
        };
        let v0 = 4.0 / 3.0 * std::f64::consts::PI * 1e-9; // r = 1 mm
        let mut worst_rk4: f64 = 0.0;
        let mut worst_exact: f64 = 0.0;
        for e in [steel(), general] {
            let k = e.bulk_modulus();
            for mu_a in [0.0, 1e-4, 3e-3, 0.03, 0.1, 0.5] {
                for thermal in [0.0, 1.0, 100.0] {
                    // U on the reference isentrope plus some heat (σ ≥ 0)
                    let ua = e.reference_isentrope(v0, mu_a) + thermal * k * v0 * 1e-6;
                    for dmu in [1e-10, 1e-8, 1e-6, 1e-5, 5e-5, 9.9e-5] {
                        for sign in [1.0, -1.0] {
                            let mu_b = mu_a + sign * dmu;
                            if mu_b < 0.0 {
                                continue;
                            }
                            let (va, vb) = (v0 / (1.0 + mu_a), v0 / (1.0 + mu_b));
                            let (a, b) = (e.cold_point(v0, va), e.cold_point(v0, vb));
                            assert!((b.mu - a.mu).abs() <= ISENTROPE_HERMITE_MAX_DMU);
                            let h = e.isentrope_hermite(v0, vb - va, ua, &a, &b);
                            assert_eq!(h, e.isentrope(v0, va, vb, ua), "isentrope uses the rule");
                            let rk4 = e.isentrope_rk4(v0, va, vb, ua);
                            let sigma = e.entropy_coordinate(v0, va, ua);
                            let exact = e.reference_isentrope(v0, b.mu) + sigma * e.theta(b.mu);
                            // Energy scale: U, or that of a light contact (mu = 1e-3) near onset,
                            // where U ∝ mu² is tiny and mu = V0/V - 1 itself carries 1e-16 of
                            // absolute round-off whatever the rule.
                            let scale = ua.abs().max(h.abs()).max(k * v0 * 1e-6);
                            worst_rk4 = worst_rk4.max((h - rk4).abs() / scale);
                            worst_exact = worst_exact.max((h - exact).abs() / scale);
                            // symmetric: the step back undoes the step
                            let back = e.isentrope_hermite(v0, va - vb, h, &b, &a);
                            assert!(
                                (back - ua).abs() <= 1e-14 * scale,
                                "mu {mu_a} -> {mu_b}: back {back} vs {ua}"
                            );
                        }
                    }
                }
            }
        }
        assert!(worst_rk4 < 1e-13, "Hermite vs RK4: {worst_rk4:e}");
        assert!(worst_exact < 1e-12, "Hermite vs exact: {worst_exact:e}");
        eprintln!("Hermite isentrope: max |Δ| vs RK4 {worst_rk4:.1e}, vs exact {worst_exact:.1e}");
    }

    #[test]
    fn isentrope_conserves_energy_balance() {
        // Compress and expand back: U returns to its start (reversible), and the work matches
        // the trapezoid estimate of -∫P dV to the quadrature's order.
        let e = steel();
        let v0 = 1e-5;
        let u1 = e.isentrope(v0, v0, 0.95 * v0, 0.0);
        assert!(u1 > 0.0);
        let u2 = e.isentrope(v0, 0.95 * v0, v0, u1);
        assert!(u2.abs() < 1e-12 * u1, "u back = {u2}");
    }
}
