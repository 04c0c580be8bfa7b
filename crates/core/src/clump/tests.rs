//! Mass properties of unions of spheres against closed forms and Monte Carlo, and bad input.

use super::templates::{dimer, rod, tetrahedron, trimer};
use super::*;
use std::f64::consts::PI;

/// A xorshift64* generator: reproducible uniform samples in [0, 1) without a dependency.
pub(super) struct Rng(u64);

impl Rng {
    pub(super) fn new(seed: u64) -> Self {
        Rng(seed.max(1))
    }
    pub(super) fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A volume and a second moment J.
type Estimate = (f64, Matrix3<f64>);

/// Monte Carlo estimates of the volume and of J = ∫ x xᵀ dV about the origin of a union of
/// balls, from `n` uniform points in its bounding box: (volume, J) and their standard errors.
fn monte_carlo(balls: &[(Vector3<f64>, f64)], n: usize) -> (Estimate, Estimate) {
    let lo = balls
        .iter()
        .fold(Vector3::repeat(f64::INFINITY), |a, (c, r)| {
            a.inf(&(c - Vector3::repeat(*r)))
        });
    let hi = balls
        .iter()
        .fold(Vector3::repeat(-f64::INFINITY), |a, (c, r)| {
            a.sup(&(c + Vector3::repeat(*r)))
        });
    let box_volume = (hi - lo).product();
    let mut rng = Rng::new(0x9E37_79B9_7F4A_7C15);
    let (mut s, mut s2) = (0.0, 0.0);
    let (mut j, mut j2) = (Matrix3::zeros(), Matrix3::zeros());
    for _ in 0..n {
        let x = lo
            + (hi - lo).component_mul(&Vector3::new(rng.uniform(), rng.uniform(), rng.uniform()));
        if balls.iter().any(|(c, r)| (x - c).norm_squared() < r * r) {
            s += 1.0;
            s2 += 1.0;
            let xx = x * x.transpose();
            j += xx;
            j2 += xx.component_mul(&xx);
        }
    }
    let nf = n as f64;
    let mean = |a: f64, a2: f64| {
        (
            box_volume * a / nf,
            box_volume * ((a2 / nf - (a / nf).powi(2)) / nf).sqrt(),
        )
    };
    let (v, dv) = mean(s, s2);
    let jm = Matrix3::from_fn(|r, c| mean(j[(r, c)], j2[(r, c)]).0);
    let dj = Matrix3::from_fn(|r, c| mean(j[(r, c)], j2[(r, c)]).1);
    ((v, jm), (dv, dj))
}

/// J about the origin from the moments about the centroid.
fn j_origin(m: &Moments) -> Matrix3<f64> {
    m.second + m.centroid * m.centroid.transpose() * m.volume
}

#[test]
fn a_single_sphere_is_exact() {
    let (c, r) = (Vector3::new(0.1, -0.2, 0.05), 0.3);
    let m = union_moments(&[(c, r)], Resolution::default());
    let v = 4.0 / 3.0 * PI * r.powi(3);
    assert!((m.volume / v - 1.0).abs() < 1e-14, "{}", m.volume / v - 1.0);
    assert!((m.centroid - c).norm() < 1e-15);
    let exact = Matrix3::identity() * (4.0 * PI * r.powi(5) / 15.0);
    assert!(
        (m.second - exact).abs().max() < 1e-14 * exact[(0, 0)],
        "{}",
        m.second - exact
    );
    // The clump of one sphere: mass ρ V, moments 2/5 m r² about each axis.
    let rho = 7850.0;
    let clump = Clump::from_members(
        &[Member {
            offset: c,
            radius: r,
        }],
        rho,
    )
    .unwrap();
    assert!((clump.mass() / (rho * v) - 1.0).abs() < 1e-14);
    for k in 0..3 {
        let i = 0.4 * rho * v * r * r;
        assert!(
            (clump.moments()[k] / i - 1.0).abs() < 1e-13,
            "{}",
            clump.moments()
        );
    }
    assert!(clump.members()[0].offset.norm() < 1e-15);
}

/// The union of two balls of radius r, centres at ±d/2 on x, is two balls cut by the plane
/// x = 0 (each point with x ≤ 0 of the right ball is in the left one), so its moments are
/// those of a truncated ball: integrals of discs π(r² − z²) along its axis, in closed form.
fn dimer_exact(r: f64, d: f64) -> (f64, Matrix3<f64>) {
    let a = 0.5 * d;
    let f0 = |z: f64| PI * (r * r * z - z.powi(3) / 3.0);
    let f1 = |z: f64| PI * (r * r * z * z / 2.0 - z.powi(4) / 4.0);
    let f2 = |z: f64| PI * (r * r * z.powi(3) / 3.0 - z.powi(5) / 5.0);
    // ∫ y² over a disc of radius ρ is π ρ⁴/4.
    let ft = |z: f64| PI / 4.0 * (r.powi(4) * z - 2.0 * r * r * z.powi(3) / 3.0 + z.powi(5) / 5.0);
    let (m0, m1, m2, mt) = (
        f0(a) - f0(-r),
        f1(a) - f1(-r),
        f2(a) - f2(-r),
        ft(a) - ft(-r),
    );
    // The left half's axial coordinate about the union's centre is x = z − d/2.
    let jxx = 2.0 * (m2 - d * m1 + 0.25 * d * d * m0);
    (
        2.0 * m0,
        Matrix3::from_diagonal(&Vector3::new(jxx, 2.0 * mt, 2.0 * mt)),
    )
}

#[test]
fn a_dimer_with_half_overlap_matches_its_closed_form_and_monte_carlo() {
    // 50 % overlap: the centres are one radius apart (overlap 2r − d = r, half a diameter).
    let (r, d) = (0.5, 0.5);
    let members = dimer(r, d).unwrap();
    let balls: Vec<_> = members.iter().map(|m| (m.offset, m.radius)).collect();
    let m = union_moments(&balls, Resolution::default());
    let (v_exact, j_exact) = dimer_exact(r, d);
    assert!(
        (m.volume / v_exact - 1.0).abs() < 1e-13,
        "{}",
        m.volume / v_exact - 1.0
    );
    assert!(m.centroid.norm() < 1e-13 * r, "{}", m.centroid);
    let err = (m.second - j_exact).abs().max() / j_exact.max();
    assert!(err < 1e-13, "relative error of J {err:e}");
    // The sum of the two balls counts the lens twice: 15.6 % more volume than the union here.
    let sum = 2.0 * 4.0 / 3.0 * PI * r.powi(3);
    assert!(sum / v_exact - 1.0 > 0.15, "{}", sum / v_exact);
    let ((v_mc, j_mc), (dv, dj)) = monte_carlo(&balls, 400_000);
    assert!(
        (v_mc - m.volume).abs() < 4.0 * dv,
        "{v_mc} ± {dv} vs {}",
        m.volume
    );
    for k in 0..3 {
        let (a, b, e) = (j_mc[(k, k)], m.second[(k, k)], dj[(k, k)]);
        assert!(
            (a - b).abs() < 4.0 * e,
            "J[{k}{k}]: Monte Carlo {a} ± {e} vs {b}"
        );
    }
}

#[test]
fn members_cut_by_several_others_converge_and_match_monte_carlo() {
    // A tetrahedron of edge 1.2 r: every member overlaps all three others, and all four
    // share the centre region.
    let members = tetrahedron(1.0, 1.2).unwrap();
    let balls: Vec<_> = members.iter().map(|m| (m.offset, m.radius)).collect();
    let coarse = union_moments(&balls, Resolution::default());
    let fine = union_moments(
        &balls,
        Resolution {
            several: 8,
            ..Resolution::default()
        },
    );
    let dv = (coarse.volume / fine.volume - 1.0).abs();
    let dj = (coarse.second - fine.second).abs().max() / fine.second.max();
    eprintln!("tetrahedron, default vs twice the nodes per direction: volume {dv:e}, J {dj:e}");
    assert!(dv < 2e-5 && dj < 2e-5, "volume {dv:e}, J {dj:e}");
    let ((v_mc, j_mc), (sv, sj)) = monte_carlo(&balls, 400_000);
    assert!(
        (v_mc - fine.volume).abs() < 4.0 * sv,
        "{v_mc} ± {sv} vs {}",
        fine.volume
    );
    let j = j_origin(&fine);
    for k in 0..3 {
        assert!(
            (j_mc[(k, k)] - j[(k, k)]).abs() < 4.0 * sj[(k, k)],
            "J[{k}{k}]"
        );
    }
    // Regular tetrahedron: an isotropic inertia tensor, centroid at the origin.
    assert!(fine.centroid.norm() < 1e-6 * fine.volume.cbrt());
    let iso = fine.second.trace() / 3.0;
    assert!((fine.second - Matrix3::identity() * iso).abs().max() < 1e-6 * iso);
}

#[test]
fn principal_axes_make_a_right_handed_body_frame_with_ascending_moments() {
    // A bent trimer of unequal spheres has three distinct moments and skewed axes.
    let members = [
        Member {
            offset: Vector3::new(0.0, 0.0, 0.0),
            radius: 1.0,
        },
        Member {
            offset: Vector3::new(1.2, 0.3, 0.0),
            radius: 0.8,
        },
        Member {
            offset: Vector3::new(-0.2, 1.0, 0.4),
            radius: 0.6,
        },
    ];
    let clump = Clump::from_members(&members, 1000.0).unwrap();
    let i = clump.moments();
    assert!(i[0] < i[1] && i[1] < i[2], "{i}");
    let q = clump.body_to_input();
    assert!((q.to_rotation_matrix().matrix().determinant() - 1.0).abs() < 1e-12);
    // In the body frame the members' centroid moments are diagonal: check by rebuilding the
    // inertia from the body-frame members.
    let body: Vec<_> = clump.members().to_vec();
    let props = MassProperties::of_union(&body, 1000.0, Resolution::default());
    assert!(props.centre.norm() < 1e-12, "{}", props.centre);
    let off = props.inertia - Matrix3::from_diagonal(&props.inertia.diagonal());
    assert!(off.abs().max() < 1e-10 * i[2], "{off}");
    assert!((props.inertia.diagonal() - i).abs().max() < 1e-10 * i[2]);
    // place() puts the members back where they were given, turned and moved.
    let rot = UnitQuaternion::from_euler_angles(0.3, -0.7, 1.1);
    let shift = Vector3::new(1.0, 2.0, 3.0);
    let b = clump.place(shift, rot, Vector3::zeros(), Vector3::zeros());
    for (k, m) in members.iter().enumerate() {
        let (x, _) = clump.member_motion(&b, k);
        assert!((x - (shift + rot * m.offset)).norm() < 1e-12, "member {k}");
    }
}

#[test]
fn member_velocities_and_the_resultant_follow_the_rigid_motion() {
    let clump = Clump::from_members(&trimer(0.5, 0.8).unwrap(), 2000.0).unwrap();
    let (v, w) = (Vector3::new(0.1, -0.3, 0.2), Vector3::new(1.0, 2.0, -0.5));
    let b = clump.place(Vector3::zeros(), UnitQuaternion::identity(), v, w);
    assert!((b.angular_velocity(clump.moments()) - w).norm() < 1e-12);
    for k in 0..3 {
        let (x, vk) = clump.member_motion(&b, k);
        assert!((vk - (v + w.cross(&(x - b.position)))).norm() < 1e-12);
    }
    // Equal and opposite forces make a pure couple; one force makes r × F about the centre.
    let (x0, _) = clump.member_motion(&b, 0);
    let (x1, _) = clump.member_motion(&b, 1);
    let f = Vector3::new(0.0, 0.0, 3.0);
    let (ft, tau) = clump.resultant(&b, &[f, -f, Vector3::zeros()]);
    assert!(ft.norm() == 0.0);
    assert!((tau - (x0 - x1).cross(&f)).norm() < 1e-12);
    let (ft, tau) = clump.resultant(&b, &[f, Vector3::zeros(), Vector3::zeros()]);
    assert_eq!(ft, f);
    assert!((tau - (x0 - b.position).cross(&f)).norm() < 1e-12);
}

fn field(e: Error) -> String {
    match e {
        Error::Invalid { field, .. } => field,
        other => panic!("not Error::Invalid: {other}"),
    }
}

#[test]
fn bad_clumps_are_refused_naming_the_field() {
    let m = |x: f64, r: f64| Member {
        offset: Vector3::new(x, 0.0, 0.0),
        radius: r,
    };
    assert_eq!(
        field(Clump::from_members(&[], 1000.0).unwrap_err()),
        "clump.spheres"
    );
    assert_eq!(
        field(Clump::from_members(&[m(0.0, 1.0), m(0.0, 0.5)], 1000.0).unwrap_err()),
        "clump.spheres[1].offset"
    );
    assert_eq!(
        field(Clump::from_members(&[m(0.0, 1.0), m(1.0, 0.0)], 1000.0).unwrap_err()),
        "clump.spheres[1].radius"
    );
    assert_eq!(
        field(Clump::from_members(&[m(0.0, -1.0)], 1000.0).unwrap_err()),
        "clump.spheres[0].radius"
    );
    assert_eq!(
        field(Clump::from_members(&[m(f64::NAN, 1.0)], 1000.0).unwrap_err()),
        "clump.spheres[0].offset[0]"
    );
    assert_eq!(
        field(Clump::from_members(&[m(0.0, 1.0)], 0.0).unwrap_err()),
        "clump.density"
    );
    let given = |inertia: Matrix3<f64>| MassProperties {
        mass: 1.0,
        centre: Vector3::zeros(),
        inertia,
    };
    let bad = [
        Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)),
        Matrix3::from_diagonal(&Vector3::new(0.0, 1.0, 1.0)),
        Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 3.0)),
        Matrix3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        Matrix3::from_diagonal(&Vector3::new(1.0, f64::NAN, 1.0)),
    ];
    for i in bad {
        let e = Clump::with_mass_properties(&[m(0.0, 1.0)], given(i)).unwrap_err();
        assert_eq!(field(e), "clump.inertia", "{i}");
    }
    let e = Clump::with_mass_properties(
        &[m(0.0, 1.0)],
        MassProperties {
            mass: -1.0,
            ..given(Matrix3::identity())
        },
    )
    .unwrap_err();
    assert_eq!(field(e), "clump.mass");
    assert_eq!(field(rod(0, 1.0, 1.0).unwrap_err()), "clump.n");
    assert_eq!(field(dimer(1.0, 0.0).unwrap_err()), "clump.spacing");
    assert_eq!(field(trimer(-1.0, 1.0).unwrap_err()), "clump.radius");
}

#[test]
fn a_rod_converges_spectrally() {
    // Spacing 0.8 r: member k is cut by k − 1 and k − 2, and the cut of k − 2 lies inside
    // that of k − 1, so the panels at the nearest cut follow every kink.
    let balls: Vec<_> = rod(5, 1.0, 0.8)
        .unwrap()
        .iter()
        .map(|m| (m.offset, m.radius))
        .collect();
    let at = |polar: usize| {
        union_moments(
            &balls,
            Resolution {
                polar,
                azimuthal: 2 * polar,
                several: 1,
            },
        )
    };
    let (a, b) = (at(24), at(48));
    let dv = (a.volume / b.volume - 1.0).abs();
    let dj = (a.second - b.second).abs().max() / b.second.max();
    eprintln!("rod of 5, spacing 0.8 r, 24 vs 48 nodes: volume {dv:e}, J {dj:e}");
    assert!(dv < 1e-11 && dj < 1e-11, "volume {dv:e}, J {dj:e}");
    let d = union_moments(&balls, Resolution::default());
    assert!((d.volume / b.volume - 1.0).abs() < 1e-13);
}
