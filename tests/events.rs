//! Event-driven integration: accuracy per unit cost. References are the independent scipy
//! DOP853 solutions with event restarts at rtol = 1e-13 in
//! `python/thermodem/data/reference.json` (made by `python benches/peers/model_ref.py`),
//! agreeing with Radau and a 1-D quadrature to ~1e-13.

use proptest::prelude::*;
use thermodem::{simulate, Material, NoObserver, RunSettings, Scene, StepperKind, Summary};

const PAPER_V: f64 = 249.99999999999457;
const PAPER_P: f64 = 9822362417.376186;
const PAPER_CONTACT_END: f64 = 1.4406976570180285e-05;
const CHAIN_V: [f64; 3] = [-37.14772265420931, 43.841370661178196, 243.30635199303117];

fn chain3_close() -> Scene {
    let mut s = Scene::new();
    let steel = Material::steel_4340();
    for (x, v) in [(0.0, 250.0), (0.045, 0.0), (0.0852, 0.0)] {
        s.add_particle([x, 0.0, 0.0], [v, 0.0, 0.0], 0.02, &steel, 293.15)
            .unwrap();
    }
    s.run.t_end = 40e-6;
    s
}

fn run(
    scene: &Scene,
    stepper: StepperKind,
    dt: Option<f64>,
    rtol: Option<f64>,
    events: bool,
) -> Summary {
    let settings = RunSettings {
        stepper,
        dt,
        rtol,
        events,
        record_every: u64::MAX,
        energy_tolerance: None,
        ..scene.run.clone()
    };
    simulate(scene, &settings, &mut NoObserver).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

#[test]
fn dop853_matches_the_reference_on_the_paper_example() {
    let s = run(
        &Scene::paper(),
        StepperKind::Dop853,
        None,
        Some(1e-10),
        true,
    );
    println!(
        "dop853 rtol 1e-10: {} steps, {} evaluations, v err {:e}, P err {:e}, dE {:e}",
        s.steps,
        s.evaluations,
        rel(s.final_velocities[1][0], PAPER_V),
        rel(s.peak_pressure, PAPER_P),
        s.max_energy_error
    );
    assert!(rel(s.final_velocities[1][0], PAPER_V) < 1e-10);
    assert!(rel(s.peak_pressure, PAPER_P) < 1e-10);
    assert!((s.contact_start.unwrap() - 10e-6).abs() < 1e-18);
    assert!((s.contact_end.unwrap() - PAPER_CONTACT_END).abs() < 1e-15);
    assert!(s.max_energy_error < 1e-10);
    assert!(s.evaluations < 1000, "{} evaluations", s.evaluations);
}

/// DOP853 locates its events on its dense output: the paper's two events (the pressure
/// peak and the separation) cost 3 interpolant stages and 2 retaken steps each, where
/// Illinois on retaken steps took ~6 steps each (348 evaluations at rtol = 1e-9).
#[test]
fn dop853_locates_events_on_its_dense_output() {
    for (rtol, most) in [
        (1e-9, 13 * 12 + 2 * 27 + 12),
        (1e-10, 16 * 12 + 2 * 27 + 12),
    ] {
        let s = run(&Scene::paper(), StepperKind::Dop853, None, Some(rtol), true);
        println!(
            "dop853 rtol {rtol:e}: {} steps, {} evaluations, v err {:e}",
            s.steps,
            s.evaluations,
            rel(s.final_velocities[1][0], PAPER_V)
        );
        assert!(s.evaluations <= most, "{} evaluations", s.evaluations);
        assert!(rel(s.final_velocities[1][0], PAPER_V) < 10.0 * rtol);
        assert!((s.contact_end.unwrap() - PAPER_CONTACT_END).abs() < 1e-6 * 4.4e-6);
    }
}

#[test]
fn multi_contact_chain_with_force_jumps_matches_the_reference() {
    // The middle sphere is already compressed when it touches the third: the new contact's
    // force jumps from zero. Located events keep the error at the tolerance.
    let scene = chain3_close();
    for (kind, rtol, tol) in [
        (StepperKind::Dop853, 1e-11, 1e-9),
        (StepperKind::Dopri5, 1e-11, 1e-8),
        (StepperKind::Yoshida4, 1e-10, 1e-8),
    ] {
        let s = run(&scene, kind, None, Some(rtol), true);
        for (i, v) in CHAIN_V.iter().enumerate() {
            let err = (s.final_velocities[i][0] - v).abs() / 250.0;
            assert!(
                err < tol,
                "{kind}: v[{i}] = {} vs {v} (err {err:e})",
                s.final_velocities[i][0]
            );
        }
    }
    // Without events the fixed-step RK4 is only first order across the jump.
    let coarse = run(&scene, StepperKind::Rk4, Some(1e-9), None, false);
    let evented = run(&scene, StepperKind::Rk4, Some(1e-9), None, true);
    let e_plain = (coarse.final_velocities[2][0] - CHAIN_V[2]).abs();
    let e_event = (evented.final_velocities[2][0] - CHAIN_V[2]).abs();
    println!("chain3_close RK4 dt = 1 ns: |Δv| {e_plain:e} without events, {e_event:e} with");
    assert!(e_event < 1e-3 * e_plain);
}

/// Error of the paper example at step dt, measured on the separation time (a function of the
/// whole trajectory through the contact) against the reference.
fn paper_error(kind: StepperKind, dt: f64, events: bool) -> f64 {
    let s = run(&Scene::paper(), kind, Some(dt), None, events);
    (s.contact_end.unwrap() - PAPER_CONTACT_END).abs() / 4.4e-6 + rel(s.peak_pressure, PAPER_P)
}

fn orders(kind: StepperKind, dts: &[f64], events: bool) -> Vec<f64> {
    let e: Vec<f64> = dts
        .iter()
        .map(|&dt| paper_error(kind, dt, events))
        .collect();
    println!("{kind} events={events}: errors {e:?}");
    e.windows(2)
        .zip(dts.windows(2))
        .map(|(w, d)| (w[0] / w[1]).ln() / (d[0] / d[1]).ln())
        .collect()
}

#[test]
fn convergence_orders_on_the_paper_example_with_events() {
    let dts = [40e-9, 20e-9, 10e-9];
    for (kind, p, dts) in [
        (StepperKind::Rk4, 4.0, &dts[..]),
        (StepperKind::Yoshida4, 4.0, &dts[..]),
        (StepperKind::Verlet, 2.0, &[10e-9, 5e-9, 2.5e-9][..]),
        (StepperKind::Dop853, 8.0, &[400e-9, 300e-9, 200e-9][..]),
    ] {
        let o = orders(kind, dts, true);
        println!("{kind}: orders with events {o:.3?}");
        for x in &o {
            assert!((x - p).abs() < 0.5, "{kind}: order {x:.3} (expected {p})");
        }
    }
}

#[test]
fn without_events_rk4_falls_below_fourth_order() {
    // Steps that straddle the contact onset (dt not dividing 10 μs) see the kink.
    let o = orders(StepperKind::Rk4, &[7e-9, 3.5e-9, 1.75e-9], false);
    println!("rk4 without events: orders {o:.3?}");
    assert!(o.iter().all(|x| *x < 3.0), "{o:?}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]
    /// Grazing and near-simultaneous contacts: a sphere passing another with an impact
    /// parameter within 1e-6 of contact, plus a third arriving at nearly the same time. The
    /// event-driven DOP853 agrees with RK4 at tiny fixed steps: no contact is missed.
    #[test]
    fn events_never_miss_a_contact(graze in -1e-6f64..1e-6, lag in -2e-9f64..2e-9, angle in 0.0f64..std::f64::consts::PI) {
        let steel = Material::steel_4340();
        let r = 0.01;
        let mut s = Scene::new();
        s.add_particle([0.0, 0.0, 0.0], [0.0, 0.0, 0.0], r, &steel, 293.15).unwrap();
        // Grazing: offset b = 2r (1 + graze) perpendicular to the approach.
        let b = 2.0 * r * (1.0 + graze);
        s.add_particle([-0.03, b, 0.0], [300.0, 0.0, 0.0], r, &steel, 293.15).unwrap();
        // Near-simultaneous: a head-on striker from direction `angle` in the x-z plane.
        let (c, sn) = (angle.cos(), angle.sin());
        let dist = 2.0 * r + 300.0 * ((0.03 - (4.0 * r * r - b * b).max(0.0).sqrt()) / 300.0 + lag);
        s.add_particle([dist * c, 0.0, -dist * sn], [-300.0 * c, 0.0, 300.0 * sn], r, &steel, 293.15).unwrap();
        s.run.t_end = 2e-4 / 300.0 * 100.0 * 0.5;
        let ev = run(&s, StepperKind::Dop853, None, Some(1e-10), true);
        let fine = run(&s, StepperKind::Rk4, Some(0.25e-9), None, false);
        prop_assert_eq!(ev.contact_start.is_some(), fine.contact_start.is_some());
        for i in 0..3 {
            for k in 0..3 {
                let d = (ev.final_velocities[i][k] - fine.final_velocities[i][k]).abs();
                prop_assert!(d < 1e-4 * 300.0, "particle {} comp {}: {} vs {}", i, k, ev.final_velocities[i][k], fine.final_velocities[i][k]);
            }
        }
    }
}

/// Event-driven runs of larger scenes watch the pairs of a cell list instead of all pairs: a
/// 60-sphere Newton's cradle (gaps between spheres, so the pulse is a sequence of binary
/// collisions) passes the striker's velocity to the last sphere and leaves the rest at rest,
/// with no contact missed along the way.
#[test]
fn event_driven_cradle_of_sixty_uses_the_cell_list_and_misses_nothing() {
    let scene = thermodem::scenes::Chain {
        n: 60,
        ..Default::default()
    }
    .build()
    .unwrap();
    assert!(scene.len() >= thermodem::neighbours::BRUTE_FORCE_BELOW);
    let settings = RunSettings {
        stepper: StepperKind::Dop853,
        rtol: Some(1e-10),
        record_every: u64::MAX,
        energy_tolerance: None,
        ..scene.run.clone()
    };
    let s = simulate(&scene, &settings, &mut NoObserver).unwrap();
    let v = &s.final_velocities;
    println!("cradle of 60, dop853 + events: last sphere {:.12} m/s, {} steps, {} evaluations, max |ΔE|/E {:e}", v[59][0], s.steps, s.evaluations, s.max_energy_error);
    assert!(
        (v[59][0] - 1.0).abs() < 1e-6,
        "last sphere leaves at {} m/s",
        v[59][0]
    );
    for (i, vi) in v.iter().enumerate().take(59) {
        assert!(
            vi[0].abs() < 1e-6,
            "sphere {i} left moving at {} m/s",
            vi[0]
        );
    }
    // 59 binary collisions in sequence, each carrying the whole kinetic energy and each
    // integrated to rtol: the energy error accumulates to at most about n·rtol.
    assert!(
        s.max_energy_error < 60.0 * 1e-10,
        "max |ΔE|/E = {:e}",
        s.max_energy_error
    );
}
