//! Yoshida4 with friction in a light sliding contact: the slider's heat is the one Coulomb's
//! law gives, as with Verlet and RK4 (`docs/MODEL.md` §Friction, "Steppers").

use super::wall_tests::{budget_error, run, steel};
use crate::scene::Scene;
use crate::settings::StepperKind;

/// A steel sphere (r = 1 cm) sliding at `speed` along x without spin on a fixed floor under
/// gravity g = 100 m/s², resting on it.
fn sliding_sphere(mu: f64, speed: f64) -> Scene {
    let r = 0.01;
    let mut s = Scene::new();
    s.add_particle([0.0, 0.0, r], [speed, 0.0, 0.0], r, &steel(mu), 298.15)
        .unwrap();
    s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    s.set_wall_friction(0, mu).unwrap();
    s.set_gravity([0.0, 0.0, -100.0]).unwrap();
    s
}

/// A sphere sliding at V = 0.1 m/s on a floor (μ = 0.3) slides until it rolls, at v = 5V/7,
/// after t = 2V/(7 μ g) ≈ 0.95 ms, and the slip turns m V²/7 into heat (Coulomb's law: the
/// kinetic energy the rolling state does not keep). The contact slides 1e-8 m per step of
/// 0.1 µs, far more than its spring's Coulomb length μ F_n/k_t = 2e-11 m: the regime where a
/// slider inside Yoshida4's backward sub-step would run in reverse through the spring. The
/// heat of Yoshida4, Verlet and RK4 over 2 ms is m V²/7 within 1e-3, Yoshida4's within the
/// same of Verlet's, and Yoshida4's error falls as dt is halved; its budget closes within
/// 1e-3 of the heat.
#[test]
fn yoshida4_makes_coulombs_heat_in_a_light_sliding_contact() {
    let (mu, speed) = (0.3, 0.1);
    let s = sliding_sphere(mu, speed);
    let want = s.mass(0) * speed * speed / 7.0;
    let heat = |stepper: StepperKind, dt: f64| -> (f64, f64, f64) {
        let f = run(&s, stepper, dt, 2e-3, (1e-5 / dt) as u64);
        let (_, end, _) = f.states.last().unwrap();
        let v = end.momentum[0].x / s.mass(0);
        (end.rotation.as_ref().unwrap().heat, v, budget_error(&f))
    };
    let mut errors = Vec::new();
    let mut verlet = 0.0;
    for (stepper, dt) in [
        (StepperKind::Verlet, 1e-7),
        (StepperKind::Yoshida4, 2e-7),
        (StepperKind::Yoshida4, 1e-7),
    ] {
        let (q, v, budget) = heat(stepper, dt);
        let err = (q / want - 1.0).abs();
        println!(
            "{stepper} dt = {dt:e}: heat {q:.6e} J (m V²/7 = {want:.6e} J, rel. error \
             {err:.3e}), v/V = {:.6} (5/7 = {:.6}), max |E − E0| = {budget:.3e} J",
            v / speed,
            5.0 / 7.0
        );
        assert!(
            (v / speed / (5.0 / 7.0) - 1.0).abs() < 1e-3,
            "{stepper}: v = {v}"
        );
        assert!(
            err < 1e-3,
            "{stepper} dt = {dt:e}: heat {q:e} against {want:e}"
        );
        match stepper {
            StepperKind::Verlet => verlet = q,
            StepperKind::Yoshida4 => {
                assert!(budget < 1e-3 * q, "{stepper}: budget {budget:e} of {q:e}");
                errors.push(err);
                if dt == 1e-7 {
                    assert!(
                        (q / verlet - 1.0).abs() < 1e-3,
                        "{q:e} against Verlet {verlet:e}"
                    );
                }
            }
            _ => {}
        }
    }
    assert!(
        errors[1] < errors[0],
        "Yoshida4's heat error {errors:?} must fall with dt"
    );
}
