//! Conservation, convergence and elastic-limit checks of the core model (issue: engine core).

use thermodem::{simulate, Material, NoObserver, Recorder, RunSettings, Scene, StepperKind};

fn steel() -> Material {
    Material::steel_4340()
}

/// A softer, lighter test material (not in the library: only for mixed-material tests).
fn soft() -> Material {
    Material {
        name: "test-soft".into(),
        density: 2700.0,
        sound_speed: 5200.0,
        gamma0: 2.0,
        b: 0.48,
        s1: 1.4,
        s2: 0.0,
        s3: 0.0,
        specific_heat: 900.0,
        source: None,
        dissipation: None,
        ..Material::steel_4340()
    }
}

/// Three spheres pre-compressed in a triangle with small velocities: every contact persists
/// for the whole run, so the right-hand side is smooth and the steppers show their order.
fn smooth_triangle() -> Scene {
    let mut s = Scene::new();
    s.allow_initial_overlap = true;
    let r = 0.02;
    let d = 2.0 * r - 2e-4;
    let h = d * 3f64.sqrt() / 2.0;
    s.add_particle([0.0, 0.0, 0.0], [12.0, -5.0, 3.0], r, &steel(), 298.15)
        .unwrap();
    s.add_particle([d, 0.0, 0.0], [-8.0, 6.0, -2.0], r, &steel(), 298.15)
        .unwrap();
    s.add_particle([d / 2.0, h, 0.0], [1.0, -9.0, 4.0], 0.018, &soft(), 298.15)
        .unwrap();
    s
}

fn final_state(scene: &Scene, stepper: StepperKind, dt: f64, t_end: f64) -> Vec<f64> {
    let mut rec = Recorder::default();
    let settings = RunSettings {
        stepper,
        dt: Some(dt),
        t_end,
        record_every: u64::MAX,
        energy_tolerance: None,
        ..RunSettings::default()
    };
    simulate(scene, &settings, &mut rec).unwrap();
    let n = rec.n;
    let t = rec.frames() - 1;
    let mut out = rec.position[t * n * 3..(t + 1) * n * 3].to_vec();
    out.extend_from_slice(&rec.velocity[t * n * 3..(t + 1) * n * 3]);
    out
}

fn max_diff(a: &[f64], b: &[f64], scale: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .zip(scale)
        .map(|((x, y), s)| (x - y).abs() / s)
        .fold(0.0, f64::max)
}

#[test]
fn convergence_orders_on_a_smooth_multi_contact_case() {
    let scene = smooth_triangle();
    let t_end = 1e-6;
    // Positions scaled by 1 mm, velocities by 10 m/s.
    let scale: Vec<f64> = (0..18).map(|k| if k < 9 { 1e-3 } else { 10.0 }).collect();
    let reference = final_state(&scene, StepperKind::Yoshida4, 1e-6 / 4096.0, t_end);
    for (kind, expected, dt0) in [
        (StepperKind::Rk4, 4.0, 1e-6 / 32.0),
        (StepperKind::Verlet, 2.0, 1e-6 / 64.0),
        (StepperKind::Yoshida4, 4.0, 1e-6 / 32.0),
    ] {
        let errs: Vec<f64> = (0..3)
            .map(|k| {
                max_diff(
                    &final_state(&scene, kind, dt0 / f64::powi(2.0, k), t_end),
                    &reference,
                    &scale,
                )
            })
            .collect();
        let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        println!("{kind}: errors {errs:?} orders {orders:.3?}");
        for o in &orders {
            assert!(
                (o - expected).abs() < 0.3,
                "{kind}: measured order {o:.3}, expected {expected} (errors {errs:?})"
            );
        }
    }
}

#[test]
fn momentum_is_conserved_to_round_off_for_every_stepper() {
    let mut scene = smooth_triangle();
    scene
        .add_particle(
            [0.1, 0.1, 0.0],
            [-3000.0, -3000.0, 0.0],
            0.01,
            &steel(),
            298.15,
        )
        .unwrap();
    for kind in [StepperKind::Rk4, StepperKind::Verlet, StepperKind::Yoshida4] {
        let settings = RunSettings {
            stepper: kind,
            dt: Some(1e-9),
            t_end: 3e-6,
            record_every: 1,
            energy_tolerance: None,
            ..RunSettings::default()
        };
        let s = simulate(&scene, &settings, &mut NoObserver).unwrap();
        assert!(
            s.max_momentum_error < 1e-14,
            "{kind}: max |Δp|/Σ|p| = {:e}",
            s.max_momentum_error
        );
    }
}

/// 1-D elastic collision velocities.
fn elastic(m1: f64, v1: f64, m2: f64, v2: f64) -> (f64, f64) {
    (
        ((m1 - m2) * v1 + 2.0 * m2 * v2) / (m1 + m2),
        ((m2 - m1) * v2 + 2.0 * m1 * v1) / (m1 + m2),
    )
}

#[test]
fn unequal_and_dissimilar_spheres_leave_with_elastic_velocities() {
    for (ma, mb, ra, rb) in [
        (steel(), steel(), 0.02, 0.01),
        (steel(), soft(), 0.015, 0.02),
    ] {
        let mut s = Scene::new();
        s.add_particle([-ra - 1e-3, 0.0, 0.0], [200.0, 0.0, 0.0], ra, &ma, 298.15)
            .unwrap();
        s.add_particle([rb + 1e-3, 0.0, 0.0], [-150.0, 0.0, 0.0], rb, &mb, 298.15)
            .unwrap();
        let (m1, m2) = (s.mass(0), s.mass(1));
        let (e1, e2) = elastic(m1, 200.0, m2, -150.0);
        for kind in [StepperKind::Rk4, StepperKind::Verlet, StepperKind::Yoshida4] {
            let settings = RunSettings {
                stepper: kind,
                dt: Some(1e-9),
                t_end: 14e-6,
                record_every: u64::MAX,
                energy_tolerance: None,
                ..RunSettings::default()
            };
            let sum = simulate(&s, &settings, &mut NoObserver).unwrap();
            assert!(
                sum.contact_end.is_some(),
                "{kind}: still in contact at t_end"
            );
            let (v1, v2) = (sum.final_velocities[0][0], sum.final_velocities[1][0]);
            assert!(
                (v1 - e1).abs() < 1e-5 * 200.0 && (v2 - e2).abs() < 1e-5 * 200.0,
                "{kind} {}/{}: ({v1}, {v2}) vs elastic ({e1}, {e2})",
                ma.name,
                mb.name
            );
        }
    }
}

/// A sphere bouncing between two walls 1 mm apart from its surface, 10⁶ steps: about 250
/// wall contacts. The symplectic steppers' energy error stays bounded (no growth between the
/// first and the second half of the run); RK4's drifts.
#[test]
fn symplectic_energy_error_stays_bounded_over_a_million_steps() {
    let mut s = Scene::new();
    s.add_particle([0.0, 0.0, 0.0], [250.0, 0.0, 0.0], 0.02, &steel(), 298.15)
        .unwrap();
    s.add_wall([-0.0205, 0.0, 0.0], [1.0, 0.0, 0.0]).unwrap();
    s.add_wall([0.0205, 0.0, 0.0], [-1.0, 0.0, 0.0]).unwrap();
    let dt = 2e-9;
    let steps = 1_000_000u64;
    for kind in [StepperKind::Verlet, StepperKind::Yoshida4, StepperKind::Rk4] {
        let half = RunSettings {
            stepper: kind,
            dt: Some(dt),
            t_end: dt * (steps / 2) as f64,
            record_every: u64::MAX,
            energy_tolerance: None,
            ..RunSettings::default()
        };
        let full = RunSettings {
            t_end: dt * steps as f64,
            ..half.clone()
        };
        let a = simulate(&s, &half, &mut NoObserver).unwrap();
        let b = simulate(&s, &full, &mut NoObserver).unwrap();
        println!(
            "{kind}: max |ΔE|/E over 5e5 steps {:.3e}, over 1e6 steps {:.3e}, final {:.3e}",
            a.max_energy_error,
            b.max_energy_error,
            (b.final_energy / b.initial_energy - 1.0).abs()
        );
        if kind.symplectic() {
            assert!(
                b.max_energy_error < 1e-5,
                "{kind}: {:e}",
                b.max_energy_error
            );
            assert!(
                b.max_energy_error <= 1.05 * a.max_energy_error,
                "{kind}: error grew from {:e} to {:e}",
                a.max_energy_error,
                b.max_energy_error
            );
        }
    }
}

/// A deep initial overlap is reported as an initial overlap (a scene error), not as the EOS
/// range error its compression would also cause.
#[test]
fn deep_initial_overlap_is_an_overlap_error() {
    let mut s = Scene::new();
    s.add_particle([0.0, 0.0, 0.0], [0.0; 3], 0.02, &steel(), 298.15)
        .unwrap();
    s.add_particle([0.005, 0.0, 0.0], [0.0; 3], 0.02, &steel(), 298.15)
        .unwrap();
    for kind in [StepperKind::Rk4, StepperKind::Verlet] {
        let settings = RunSettings {
            stepper: kind,
            dt: Some(1e-9),
            t_end: 1e-8,
            ..RunSettings::default()
        };
        let e = simulate(&s, &settings, &mut NoObserver).unwrap_err();
        assert!(
            matches!(e, thermodem::Error::InitialOverlap { .. }),
            "{kind}: {e}"
        );
    }
}
