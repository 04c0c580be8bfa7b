//! Rotation and friction against Coulomb's impulse theory and the energy budget.

use crate::error::Result;
use crate::material::Material;
use crate::observe::{Frame, Observer};
use crate::scene::Scene;
use crate::settings::{RunSettings, StepperKind};
use crate::state::State;
use nalgebra::Vector3;

/// Steel 4340 with a shear modulus and Poisson's ratio (test data: G0 = 77 GPa, Steinberg's
/// strength table; ν = 0.29) and a friction coefficient.
fn steel(mu: f64) -> Material {
    Material {
        name: format!("steel-mu{mu}"),
        shear_modulus: Some(77e9),
        poisson_ratio: Some(0.29),
        friction: mu,
        ..Material::steel_4340()
    }
}

/// Keeps every frame's state, energy and particle entropies.
#[derive(Default)]
struct Frames {
    states: Vec<(f64, State, crate::observe::Energy)>,
    entropy: Vec<Vec<f64>>,
}

impl Observer for Frames {
    fn frame(&mut self, f: &Frame<'_>) -> Result<()> {
        self.states.push((f.time, f.state.clone(), f.energy));
        self.entropy
            .push((0..f.state.len()).map(|i| f.entropy(i)).collect());
        Ok(())
    }
}

fn run(scene: &Scene, stepper: StepperKind, dt: f64, t_end: f64, every: u64) -> Frames {
    let settings = RunSettings {
        stepper,
        dt: Some(dt),
        t_end,
        record_every: every,
        ..RunSettings::default()
    };
    let mut frames = Frames::default();
    crate::simulate(scene, &settings, &mut frames).unwrap();
    frames
}

/// A sphere of radius r hits a wall at z = 0 with normal speed vn and tangential speed vt.
fn oblique_at_wall(mu: f64, vn: f64, vt: f64) -> Scene {
    let r = 0.01;
    let mut s = Scene::new();
    s.add_particle([0.0, 0.0, r + 1e-7], [vt, 0.0, -vn], r, &steel(mu), 298.15)
        .unwrap();
    s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    s.set_wall_friction(0, mu).unwrap();
    s
}

/// Gross sliding at a wall: Δv_t = μ(1+e) v_n and ω' r = (5/2) μ (1+e) v_n (Coulomb's
/// impulse theory for a solid sphere), for incidence angles past tan θ = (7/2) μ (1+e),
/// with e the run's own normal restitution.
#[test]
fn gross_sliding_at_a_wall_follows_coulombs_impulse_law() {
    let (mu, vn, r) = (0.1, 10.0, 0.01);
    for tan_theta in [1.0, 2.0, 4.0, 8.0] {
        let vt = vn * tan_theta;
        let f = run(
            &oblique_at_wall(mu, vn, vt),
            StepperKind::Verlet,
            1e-10,
            4e-6,
            40000,
        );
        let (_, end, _) = f.states.last().unwrap();
        let m = steel(mu).density * crate::scene::rest_volume(r);
        let v = end.momentum[0] / m;
        let w = end.rotation.as_ref().unwrap().angular_velocity[0];
        assert!(v.z > 0.0, "the sphere must have left the wall: {v}");
        let e = v.z / vn;
        let want = mu * (1.0 + e) * vn;
        let dvt = vt - v.x;
        // The friction force −x at the contact point below the centre spins the sphere
        // about +y.
        let spin = w.y * r;
        let (err_v, err_w) = ((dvt / want - 1.0).abs(), (spin / (2.5 * want) - 1.0).abs());
        println!(
            "tan θ = {tan_theta}: e = {e:.6}, Δv_t/μ(1+e)v_n = {:.6}, ω r/(5/2 μ(1+e)v_n) = {:.6}",
            dvt / want,
            spin / (2.5 * want)
        );
        assert!(
            err_v < 1e-3 && err_w < 1e-3,
            "tan θ = {tan_theta}: {err_v:e}, {err_w:e}"
        );
    }
}

/// Gross sliding of two unequal spheres: the tangential impulse is μ times the normal one,
/// J_t = μ (1+e) m* v_n with m* = m1 m2/(m1 + m2), so sphere 1 loses Δv_t = J_t/m1 and spins
/// up to ω1 = J_t r1/I1 = 5 J_t/(2 m1 r1), sphere 2 to ω2 = 5 J_t/(2 m2 r2).
#[test]
fn gross_sliding_of_two_unequal_spheres_follows_coulombs_impulse_law() {
    let (mu, vn, vt) = (0.05, 1.0, 2.0);
    let (r1, r2) = (0.01, 0.015);
    let mut s = Scene::new();
    let mat = steel(mu);
    s.add_particle(
        [-(r1 + r2) - 1e-8, 0.0, 0.0],
        [vn, vt, 0.0],
        r1,
        &mat,
        298.15,
    )
    .unwrap();
    s.add_particle([0.0, 0.0, 0.0], [0.0; 3], r2, &mat, 298.15)
        .unwrap();
    let f = run(&s, StepperKind::Verlet, 1e-10, 1.2e-5, 100);
    let (m1, m2) = (s.mass(0), s.mass(1));
    let m_star = m1 * m2 / (m1 + m2);
    // The contact frame at the closest approach: the normal turns by a few 1e-4 rad during
    // the contact as the spheres slide past each other, and its mean is the normal there to
    // second order.
    let (_, mid, _) = f
        .states
        .iter()
        .min_by(|a, b| {
            let d = |st: &State| (st.position[0] - st.position[1]).norm();
            d(&a.1).total_cmp(&d(&b.1))
        })
        .unwrap();
    let n = (mid.position[1] - mid.position[0]).normalize();
    let (_, start, _) = &f.states[0];
    let (_, end, _) = f.states.last().unwrap();
    let dp1 = end.momentum[0] - start.momentum[0];
    let tangential = |v: Vector3<f64>| v - n * n.dot(&v);
    let v_rel0 = start.momentum[0] / m1 - start.momentum[1] / m2;
    let v_rel1 = end.momentum[0] / m1 - end.momentum[1] / m2;
    let vn0 = v_rel0.dot(&n);
    let e = -v_rel1.dot(&n) / vn0;
    let j_n = (1.0 + e) * m_star * vn0;
    let j_t = mu * j_n;
    let rot = end.rotation.as_ref().unwrap();
    let (w1, w2) = (
        rot.angular_velocity[0].norm(),
        rot.angular_velocity[1].norm(),
    );
    let checks = [
        ("J_n", -dp1.dot(&n) / j_n),
        ("Δv1_t", tangential(dp1).norm() / m1 / (j_t / m1)),
        ("v2_t", tangential(end.momentum[1]).norm() / m2 / (j_t / m2)),
        ("ω1", w1 / (5.0 * j_t / (2.0 * m1 * r1))),
        ("ω2", w2 / (5.0 * j_t / (2.0 * m2 * r2))),
    ];
    println!("e = {e:.6}: {checks:?}");
    for (what, ratio) in checks {
        assert!((ratio - 1.0).abs() < 1e-3, "{what}: {ratio}");
    }
}

/// Over a frictional oblique impact the budget kinetic + rotational + internal + stored
/// tangential energy holds, the slip's heat is in U, and angular momentum about the origin is
/// conserved to round-off. The energy error is of second order in dt, as without friction:
/// the slip's heat is the work the kicks did against the spring (`friction::pass`), not
/// the spring's own drop, which would make it first order.
#[test]
fn frictional_impact_keeps_the_energy_budget_and_angular_momentum() {
    let mat = steel(0.3);
    let mut s = Scene::new();
    s.add_particle(
        [-0.0201, 0.004, 0.0],
        [200.0, 0.0, 30.0],
        0.01,
        &mat,
        298.15,
    )
    .unwrap();
    s.add_particle([0.0, 0.0, 0.0], [-100.0, 20.0, 0.0], 0.01, &mat, 298.15)
        .unwrap();
    for stepper in [StepperKind::Verlet, StepperKind::Yoshida4] {
        let mut errors = Vec::new();
        for dt in [1e-9, 5e-10] {
            let f = run(&s, stepper, dt, 1e-5, 10);
            let angular = |st: &State| -> Vector3<f64> {
                let spin = st.rotation.as_ref().unwrap().spin_momentum();
                st.position
                    .iter()
                    .zip(&st.momentum)
                    .map(|(x, p)| x.cross(p))
                    .sum::<Vector3<f64>>()
                    + spin
            };
            let (_, first, e0) = &f.states[0];
            let l0 = angular(first);
            let mut max_err: f64 = 0.0;
            let mut max_l: f64 = 0.0;
            for (_, st, e) in &f.states {
                max_err = max_err.max(e.relative_error);
                max_l = max_l.max((angular(st) - l0).norm() / l0.norm());
            }
            let (_, end, e_end) = f.states.last().unwrap();
            let rot = end.rotation.as_ref().unwrap();
            println!(
                "{stepper} dt = {dt:e}: max |ΔE|/E = {max_err:.3e}, max |ΔL|/|L| = {max_l:.3e}, \
                 heat = {:.4e} J of E0 = {:.4e} J, rotational {:.4e} J, final error {:.3e}",
                rot.heat, e0.total, e_end.rotational, e_end.relative_error
            );
            assert!(rot.heat > 0.0, "the impact must slide");
            // Heat only enters U: each particle's entropy never falls (beyond the isentrope's
            // round-off), and it has risen by the end.
            for k in 1..f.entropy.len() {
                for (i, (now, before)) in f.entropy[k].iter().zip(&f.entropy[k - 1]).enumerate() {
                    assert!(
                        now - before >= -1e-12,
                        "particle {i}, frame {k}: {before} -> {now}"
                    );
                }
            }
            let s_end = f.entropy.last().unwrap();
            assert!(s_end.iter().all(|&s| s > 0.0), "{s_end:?}");
            println!("{stepper} dt = {dt:e}: entropy rise {s_end:?} J/K");
            assert!(e_end.rotational > 0.0, "the impact must spin the spheres");
            assert!(max_l < 1e-11, "{stepper}: angular momentum error {max_l:e}");
            errors.push(max_err);
        }
        let order = (errors[0] / errors[1]).log2();
        println!("{stepper}: order {order:.2}");
        assert!(errors[0] < 2e-6, "{stepper}: energy error {:e}", errors[0]);
        assert!(order > 1.7, "{stepper}: order {order}");
    }
}

/// A scene without friction and spin carries no rotation at all.
#[test]
fn a_frictionless_scene_carries_no_rotation() {
    let f = run(&Scene::paper(), StepperKind::Verlet, 1e-8, 1e-6, 10);
    assert!(f.states.iter().all(|(_, st, _)| st.rotation.is_none()));
}

/// Event-driven and adaptive runs, which do not carry the springs, refuse a frictional
/// scene, naming the field and the steppers to use.
#[test]
fn event_driven_and_adaptive_runs_refuse_friction() {
    let s = oblique_at_wall(0.1, 10.0, 10.0);
    for settings in [
        RunSettings {
            stepper: StepperKind::Rk4,
            events: true,
            ..RunSettings::default()
        },
        RunSettings {
            stepper: StepperKind::Verlet,
            events: true,
            ..RunSettings::default()
        },
        RunSettings {
            stepper: StepperKind::Dop853,
            ..RunSettings::default()
        },
    ] {
        let e = crate::simulate(&s, &settings, &mut crate::NoObserver).unwrap_err();
        assert_eq!(e.kind(), crate::ErrorKind::Scene, "{e}");
        assert!(e.to_string().contains("run.stepper"), "{e}");
        assert!(e.to_string().contains("rk4, verlet or yoshida4"), "{e}");
    }
}

/// A frictional material without its shear modulus is refused, naming material and field.
#[test]
fn friction_without_shear_modulus_names_the_field() {
    let mut s = Scene::new();
    let m = Material {
        friction: 0.2,
        ..Material::steel_4340()
    };
    s.add_particle([0.0; 3], [1.0, 0.0, 0.0], 0.01, &m, 298.15)
        .unwrap();
    s.add_particle([0.03, 0.0, 0.0], [0.0; 3], 0.01, &m, 298.15)
        .unwrap();
    let settings = RunSettings {
        stepper: StepperKind::Verlet,
        ..RunSettings::default()
    };
    let e = crate::simulate(&s, &settings, &mut crate::NoObserver).unwrap_err();
    assert!(e.to_string().contains("shear_modulus"), "{e}");
    assert!(e.to_string().contains("steel-4340"), "{e}");
}

/// Pair coefficients round-trip through the scene file, and a bad one is named.
#[test]
fn pair_friction_round_trips_through_toml() {
    let mut s = oblique_at_wall(0.25, 10.0, 5.0);
    let (a, b) = (steel(0.1), steel(0.2));
    s.set_pair_friction(&a, &b, 0.35).unwrap();
    let text = s.to_toml_string();
    assert!(text.contains("[[pair_friction]]"), "{text}");
    let back = Scene::from_toml_str(&text).unwrap();
    assert_eq!(back, s);
    let bad = text.replace("friction = 0.35", "friction = -1.0");
    let e = Scene::from_toml_str(&bad).unwrap_err().to_string();
    assert!(
        e.contains("pair_friction[0].friction") && e.contains("-1"),
        "{e}"
    );
    let unknown = text.replace("\"steel-mu0.2\"]", "\"no-such\"]");
    let e = Scene::from_toml_str(&unknown).unwrap_err().to_string();
    assert!(e.contains("pair_friction[0].materials"), "{e}");
}

/// Spins and wall friction round-trip through the scene file.
#[test]
fn spins_and_wall_friction_round_trip_through_toml() {
    let mut s = oblique_at_wall(0.25, 10.0, 5.0);
    s.set_angular_velocity(0, [1.0, -2.0, 3.5]).unwrap();
    let text = s.to_toml_string();
    assert!(
        text.contains("angular_velocity") && text.contains("friction = 0.25"),
        "{text}"
    );
    let back = Scene::from_toml_str(&text).unwrap();
    assert_eq!(back.wall_friction(0), 0.25);
    assert_eq!(back.angular_velocities()[0], Vector3::new(1.0, -2.0, 3.5));
    // The last `friction` is the wall's (the material's comes first).
    let at = text.rfind("friction = 0.25").unwrap();
    let bad = format!("{}friction = -0.5{}", &text[..at], &text[at + 15..]);
    let e = Scene::from_toml_str(&bad).unwrap_err().to_string();
    assert!(e.contains("walls[0].friction") && e.contains("-0.5"), "{e}");
    let e = s
        .set_angular_velocity(0, [f64::NAN, 0.0, 0.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("particles[0].angular_velocity[0]"), "{e}");
}

/// The tangential pass runs on the model's pool in chunks that do not depend on the thread
/// count: a frictional bed in a box (2048 spheres, enough for the pool; every neighbour pair
/// in contact, spun so that the springs load and slide, walls with friction) ends in the same
/// bits on one thread and on two.
#[test]
fn a_frictional_bed_gives_the_same_bits_on_one_and_two_threads() {
    let bed = crate::scenes::FccBed {
        cells: [8, 8, 8],
        overlap: 2e-5,
        material: steel(0.5),
        ..Default::default()
    };
    let mut scene = bed.build().unwrap();
    assert!(scene.len() >= crate::parallel::PARALLEL_MIN_PARTICLES);
    for i in 0..scene.len() {
        let a = i as f64 * 2.399_963_229_728_653;
        let w = [2e4 * a.cos(), 2e4 * a.sin(), 1e4 * (0.7 * a).cos()];
        scene.set_angular_velocity(i, w).unwrap();
    }
    for w in 0..scene.walls().len() {
        scene.set_wall_friction(w, 0.3).unwrap();
    }
    let dt = crate::auto_dt(&scene);
    let end = |threads: usize| {
        let settings = RunSettings {
            stepper: StepperKind::Verlet,
            dt: Some(dt),
            t_end: 40.0 * dt,
            record_every: 40,
            threads: Some(threads),
            ..RunSettings::default()
        };
        let mut frames = Frames::default();
        crate::simulate(&scene, &settings, &mut frames).unwrap();
        frames.states.pop().unwrap()
    };
    let (t1, s1, e1) = end(1);
    let (t2, s2, e2) = end(2);
    let rot = s1.rotation.as_ref().unwrap();
    assert!(rot.heat > 0.0, "the bed must slide: heat {}", rot.heat);
    assert!(
        rot.springs.len() > scene.len(),
        "springs {}",
        rot.springs.len()
    );
    assert_eq!(t1, t2);
    assert!(s1 == s2, "the states differ between one and two threads");
    assert_eq!(e1, e2);
}
