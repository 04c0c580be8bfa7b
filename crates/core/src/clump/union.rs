//! Volume, centroid and second moment of a union of spheres (`docs/MODEL.md` §Clumps).
//!
//! Every point of the union is counted once, in the first member (in input order) that
//! holds it: member i integrates over its own ball less the balls of members 0..i. Along a
//! ray c_i + s u from its centre, that set is [0, r_i] less an interval per earlier ball,
//! found in closed form (a quadratic in s), so the radial integrals ∫ s² ds, ∫ s³ ds,
//! ∫ s⁴ ds are exact. Only the directions u are a quadrature: Gauss–Legendre in cos θ (in
//! panels split where the ray meets the rim of the nearest earlier ball, or grazes it) times
//! a uniform rule in φ, with the polar axis of member i pointing at that ball. The rule
//! integrates the constants, u and u uᵀ of an untouched ball exactly, so a single sphere is
//! exact to round-off; a member cut by one earlier ball has an integrand that is smooth in
//! each panel and constant in φ, so dimers and rods converge spectrally; a member cut by
//! several converges algebraically in the number of directions (its error is measured in
//! `clump/tests.rs`).

use nalgebra::{Matrix3, Vector3};

/// The moments of a solid of unit density: ∫ dV, ∫ x dV and ∫ (x − x_ref)(x − x_ref)ᵀ dV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    /// Volume [m³].
    pub volume: f64,
    /// Centroid [m].
    pub centroid: Vector3<f64>,
    /// ∫ (x − c)(x − c)ᵀ dV about the centroid c [m⁵].
    pub second: Matrix3<f64>,
}

/// Nodes of the angular rule.
#[derive(Debug, Clone, Copy)]
pub struct Resolution {
    /// Gauss–Legendre nodes in cos θ per panel.
    pub polar: usize,
    /// Uniform nodes in φ.
    pub azimuthal: usize,
    /// The factor on both for a member cut by more than one earlier ball, whose integrand
    /// has kinks the panels do not follow.
    pub several: usize,
}

impl Default for Resolution {
    /// 48 polar nodes per panel and 96 azimuthal ones, four times as many each for a member
    /// cut by several others: round-off for dimers and rods, about 1e-5 relative for members
    /// cut by several others (measured in `clump/tests.rs`, docs/MODEL.md §Clumps).
    fn default() -> Self {
        Resolution {
            polar: 48,
            azimuthal: 96,
            several: 4,
        }
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton on P_n from the Chebyshev guess).
pub fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|k| {
            let mut x = (std::f64::consts::PI * (k as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for j in 2..=n {
                    let jf = j as f64;
                    let p2 = ((2.0 * jf - 1.0) * x * p1 - (jf - 1.0) * p0) / jf;
                    p0 = p1;
                    p1 = p2;
                }
                let pn = if n == 0 { 1.0 } else { p1 };
                let pm = if n == 1 { 1.0 } else { p0 };
                dp = n as f64 * (x * pn - pm) / (x * x - 1.0);
                let dx = pn / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// The moments of the union of balls (centre, radius), counted once per point.
pub fn union_moments(balls: &[(Vector3<f64>, f64)], res: Resolution) -> Moments {
    // Moments about the mean centre keep the second moment free of cancellation.
    let reference = balls.iter().map(|b| b.0).sum::<Vector3<f64>>() / balls.len() as f64;
    let mut volume = 0.0;
    let mut first = Vector3::zeros();
    let mut second = Matrix3::zeros();
    for (i, &(c, r)) in balls.iter().enumerate() {
        let c = c - reference;
        let earlier: Vec<(Vector3<f64>, f64)> = balls[..i]
            .iter()
            .map(|&(cj, rj)| (cj - reference - c, rj))
            .filter(|(d, rj)| d.norm() < r + rj)
            .collect();
        let m = member_moments(r, &earlier, res);
        volume += m[0];
        first += c * m[0] + m.fixed_rows::<3>(1).into_owned();
        let m1 = m.fixed_rows::<3>(1).into_owned();
        let m2 = Matrix3::new(m[4], m[5], m[6], m[5], m[7], m[8], m[6], m[8], m[9]);
        second += c * c.transpose() * m[0] + c * m1.transpose() + m1 * c.transpose() + m2;
    }
    let centroid = first / volume;
    Moments {
        volume,
        centroid: centroid + reference,
        second: second - centroid * centroid.transpose() * volume,
    }
}

/// Moments of ball (0, r) less the balls `cut` (centres relative to its own): ∫ dV,
/// ∫ x dV (3) and the upper triangle of ∫ x xᵀ dV (6), row by row.
fn member_moments(
    r: f64,
    cut: &[(Vector3<f64>, f64)],
    res: Resolution,
) -> nalgebra::SVector<f64, 10> {
    // The polar axis points at the nearest cutting ball; e1, e2 complete the frame.
    let nearest = cut
        .iter()
        .min_by(|a, b| a.0.norm().total_cmp(&b.0.norm()))
        .copied();
    let axis = nearest
        .map(|(d, _)| d.normalize())
        .filter(|a| a.iter().all(|x| x.is_finite()))
        .unwrap_or_else(Vector3::z);
    let e1 = if axis.x.abs() < 0.9 {
        Vector3::x().cross(&axis).normalize()
    } else {
        Vector3::y().cross(&axis).normalize()
    };
    let e2 = axis.cross(&e1);
    let (breaks, graze) = panel_breaks(r, nearest);
    let factor = if cut.len() > 1 { res.several.max(1) } else { 1 };
    let (polar, azimuthal) = (res.polar * factor, res.azimuthal * factor);
    let nodes = gauss_legendre(polar);
    let dphi = std::f64::consts::TAU / azimuthal as f64;
    let mut out = nalgebra::SVector::<f64, 10>::zeros();
    let mut kept = Vec::with_capacity(cut.len() + 1);
    for pair in breaks.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        for &(x, w) in &nodes {
            // Above the grazing cone the cut's depth grows as √(cos θ − cos θ_t): the
            // substitution cos θ = a + (b − a) t² makes the integrand smooth in t.
            let (mu, w) = if graze == Some(a) {
                let t = 0.5 * (1.0 + x);
                (a + (b - a) * t * t, w * (b - a) * t)
            } else {
                (0.5 * (a + b) + 0.5 * (b - a) * x, w * 0.5 * (b - a))
            };
            let sin = (1.0 - mu * mu).max(0.0).sqrt();
            let w = w * dphi;
            for k in 0..azimuthal {
                let phi = (k as f64 + 0.5) * dphi;
                let u = axis * mu + (e1 * phi.cos() + e2 * phi.sin()) * sin;
                kept_intervals(r, u, cut, &mut kept);
                let (mut m0, mut m1, mut m2) = (0.0, 0.0, 0.0);
                for &(s0, s1) in &kept {
                    m0 += (s1.powi(3) - s0.powi(3)) / 3.0;
                    m1 += (s1.powi(4) - s0.powi(4)) / 4.0;
                    m2 += (s1.powi(5) - s0.powi(5)) / 5.0;
                }
                out[0] += w * m0;
                for (d, ud) in u.iter().enumerate() {
                    out[1 + d] += w * m1 * ud;
                }
                let uu = [
                    u.x * u.x,
                    u.x * u.y,
                    u.x * u.z,
                    u.y * u.y,
                    u.y * u.z,
                    u.z * u.z,
                ];
                for (d, v) in uu.iter().enumerate() {
                    out[4 + d] += w * m2 * v;
                }
            }
        }
    }
    out
}

/// The panels of cos θ for a ball of radius r cut by `nearest` (centre at distance d on the
/// polar axis, radius ρ): a break where the ray leaves the ball through the rim of the
/// two spheres' intersection, cos θ = (d² + r² − ρ²)/(2 d r), and where it grazes the cutting
/// sphere, cos θ_t = √(1 − ρ²/d²) (for d ≥ ρ), which is also returned when the graze lies
/// inside the ball (tangent length √(d² − ρ²) < r) and the depth of the cut has a square-root
/// onset there.
fn panel_breaks(r: f64, nearest: Option<(Vector3<f64>, f64)>) -> (Vec<f64>, Option<f64>) {
    let mut b = vec![-1.0, 1.0];
    let mut graze = None;
    if let Some((c, rho)) = nearest {
        let d = c.norm();
        if d > 0.0 {
            b.push((d * d + r * r - rho * rho) / (2.0 * d * r));
            if d >= rho {
                let t = (1.0 - rho * rho / (d * d)).sqrt();
                b.push(t);
                if d * d - rho * rho < r * r {
                    graze = Some(t);
                }
            }
        }
    }
    b.retain(|x| (-1.0..=1.0).contains(x));
    b.sort_by(f64::total_cmp);
    b.dedup_by(|x, y| (*x - *y).abs() < 1e-14);
    if graze.is_some_and(|t| !b.contains(&t)) {
        graze = None;
    }
    (b, graze)
}

/// The parts of the ray s u, 0 ≤ s ≤ r, outside every ball of `cut`, into `kept`.
fn kept_intervals(
    r: f64,
    u: Vector3<f64>,
    cut: &[(Vector3<f64>, f64)],
    kept: &mut Vec<(f64, f64)>,
) {
    kept.clear();
    kept.push((0.0, r));
    for &(c, rho) in cut {
        // |s u − c|² < ρ²  ⇔  s² − 2 s (u·c) + |c|² − ρ² < 0.
        let b = u.dot(&c);
        let disc = b * b - (c.norm_squared() - rho * rho);
        if disc <= 0.0 {
            continue;
        }
        let root = disc.sqrt();
        let (lo, hi) = (b - root, b + root);
        let mut next = Vec::with_capacity(kept.len() + 1);
        for &(s0, s1) in kept.iter() {
            if hi <= s0 || lo >= s1 {
                next.push((s0, s1));
                continue;
            }
            if lo > s0 {
                next.push((s0, lo));
            }
            if hi < s1 {
                next.push((hi, s1));
            }
        }
        *kept = next;
    }
}
