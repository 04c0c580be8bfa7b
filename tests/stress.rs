//! Fast subsets of the stress suite (`thermodem stress`, docs/STABILITY.md), and regression
//! tests of the bugs it found. Every failure past a stability limit must be an error that
//! names the particle, the time and the cause; nothing may hang, tunnel or return NaN.

use thermodem::scenes::FccBed;
use thermodem::{
    auto_dt, auto_dt_for, simulate, Error, ErrorKind, Frame, Material, NoObserver, Observer,
    Recorder, RunSettings, Scene, StepperKind, Summary,
};

/// t_c = π r/(3 c) of steel, the linearised contact half-period.
fn tc(r: f64) -> f64 {
    std::f64::consts::PI * r / (3.0 * Material::steel_4340().sound_speed)
}

/// Stops a run once it has taken `left` steps (as the run loop reports them through
/// `Observer::progress`): a run that needs more is hung.
struct Capped {
    left: u64,
    steps: u64,
}
impl Capped {
    fn new(left: u64) -> Capped {
        Capped { left, steps: 0 }
    }
}
impl Observer for Capped {
    fn frame(&mut self, _: &Frame<'_>) -> thermodem::Result<()> {
        Ok(())
    }
    fn progress(&mut self, steps_done: u64) {
        self.steps = steps_done;
    }
    fn interrupted(&mut self) -> bool {
        self.steps >= self.left
    }
}

/// A steel fcc bed of `cells`³ cubic cells (r = 1 mm) in a six-wall box, nearest neighbours
/// overlapping by `overlap` of the diameter.
fn bed(cells: usize, overlap: f64) -> Scene {
    FccBed {
        cells: [cells; 3],
        overlap,
        ..FccBed::default()
    }
    .build()
    .unwrap()
}

fn settings(scene: &Scene, stepper: StepperKind, dt: Option<f64>, events: bool) -> RunSettings {
    RunSettings {
        stepper,
        dt,
        events,
        record_every: u64::MAX,
        ..scene.run.clone()
    }
}

/// Asserts that `e` stops a run with a numerical error naming a particle, a time inside the
/// run and its cause, and returns the particle.
fn assert_named(e: &Error, n: usize, t_end: f64) -> usize {
    assert!(
        matches!(e.kind(), ErrorKind::Numerical | ErrorKind::EosRange),
        "not a numerical error: {e}"
    );
    let (particle, time) = match e {
        Error::EnergyDrift { particle, time, .. }
        | Error::StepTooLong { particle, time, .. }
        | Error::NonFinite { particle, time, .. }
        | Error::EosRange { particle, time, .. }
        | Error::VolumeCollapse { particle, time, .. } => (*particle, *time),
        other => panic!("unexpected error {other}"),
    };
    assert!(particle < n, "{e}");
    assert!((0.0..=t_end).contains(&time), "time outside the run: {e}");
    let msg = e.to_string();
    assert!(msg.contains(&format!("particle {particle}")), "{msg}");
    particle
}

fn summary_is_finite(s: &Summary) -> bool {
    [
        s.dt,
        s.peak_pressure,
        s.peak_density,
        s.max_temperature,
        s.max_energy_error,
        s.max_momentum_error,
        s.initial_energy,
        s.final_energy,
    ]
    .iter()
    .chain(s.final_velocities.iter().flatten())
    .all(|x| x.is_finite())
}

/// Regression: with events, a step longer than the whole contact toggled the contact off at
/// its onset and the free flight switched it back on at the same instant, forever.
#[test]
fn events_step_longer_than_contact_terminates() {
    let paper = Scene::paper();
    for st in [StepperKind::Rk4, StepperKind::Verlet, StepperKind::Yoshida4] {
        for f in [1.0, 1.5, 2.0] {
            let mut s = settings(&paper, st, Some(f * tc(0.02)), true);
            s.energy_tolerance = None;
            match simulate(&paper, &s, &mut Capped::new(100_000)) {
                Ok(sum) => {
                    assert!(sum.steps < 100, "{st} dt = {f} t_c: {} steps", sum.steps);
                    assert!(summary_is_finite(&sum), "{sum:?}");
                }
                Err(Error::Interrupted { .. }) => panic!("{st} at dt = {f} t_c hung"),
                Err(e) => {
                    assert_named(&e, 2, paper.run.t_end);
                }
            }
        }
    }
}

/// Regression: on the lightly pre-compressed bed, a pair touching at exactly zero gap that
/// its contact pushes apart while its neighbours push it together was switched on and off at
/// the same instant forever.
#[test]
fn bed_zero_gap_touch_terminates() {
    let bed = bed(2, 1e-4);
    for (st, f) in [
        (StepperKind::Rk4, 0.1),
        (StepperKind::Verlet, 0.5),
        (StepperKind::Dop853, 0.1),
    ] {
        let mut s = settings(&bed, st, Some(f * tc(1e-3)), true);
        s.t_end = 4.0 * tc(1e-3);
        s.energy_tolerance = None;
        let sum = simulate(&bed, &s, &mut Capped::new(100_000))
            .unwrap_or_else(|e| panic!("{st} at {f} t_c: {e}"));
        assert!(sum.steps < 10_000, "{st}: {} steps", sum.steps);
        assert!(summary_is_finite(&sum));
    }
}

/// Regression: on a symmetric pre-compressed bed, pressure peaks of symmetric particles
/// (V' at round-off level) restarted each other's location forever.
#[test]
fn bed_event_driven_terminates() {
    let bed = bed(2, 1e-3);
    let mut s = settings(&bed, StepperKind::Rk4, Some(1e-2 * tc(1e-3)), true);
    s.t_end = 4.0 * tc(1e-3);
    let sum = simulate(&bed, &s, &mut Capped::new(100_000)).unwrap();
    // Event location keeps the energy where a fixed step at the same dt loses 6e-3
    // (docs/STABILITY.md): measured 5e-7.
    assert!(sum.max_energy_error < 1e-5, "{}", sum.max_energy_error);
    assert!(summary_is_finite(&sum));
}

/// Regression: past Yoshida4's limit on a pre-compressed bed, without the energy tolerance, a
/// couple in a sliding mode at zero gap was switched on and off at instants 1e-19 s apart:
/// the run made no progress (found by `thermodem stress`). The Zeno guard holds such couples
/// for one full step.
#[test]
fn event_chatter_at_zero_gap_terminates() {
    let bed = bed(3, 1e-4);
    for f in [0.3, 0.5] {
        let mut s = settings(&bed, StepperKind::Yoshida4, Some(f * tc(1e-3)), true);
        s.t_end = 4.0 * tc(1e-3);
        s.energy_tolerance = None;
        // Past the limit the run may finish (with a large energy error: no tolerance) or stop
        // on a numerical error; it may not run into the step cap.
        match simulate(&bed, &s, &mut Capped::new(100_000)) {
            Ok(sum) => {
                assert!(sum.steps < 50_000, "{f}: {} steps", sum.steps);
                assert!(summary_is_finite(&sum));
            }
            Err(e) => assert!(
                matches!(e.kind(), ErrorKind::Numerical | ErrorKind::EosRange),
                "yoshida4 + events at {f} t_c: {e}"
            ),
        }
    }
}

/// Regression: a fixed dt longer than r/|v| jumped the paper's spheres through each other with
/// no contact and a perfect energy balance. Now the run stops before the first such step.
#[test]
fn tunnelling_is_an_error() {
    let mut paper = Scene::paper();
    paper.run.t_end = 1e-3;
    for st in [StepperKind::Rk4, StepperKind::Verlet, StepperKind::Yoshida4] {
        for dt in [1e-4, 2e-4, 1e-3] {
            let e = simulate(
                &paper,
                &settings(&paper, st, Some(dt), false),
                &mut NoObserver,
            )
            .unwrap_err();
            match e {
                Error::StepTooLong {
                    particle,
                    time,
                    distance,
                    radius,
                    ..
                } => {
                    assert_eq!(particle, 0);
                    assert_eq!(time, 0.0);
                    assert!(distance > radius && radius == 0.02, "{e}");
                }
                other => panic!("{st} dt = {dt}: {other}"),
            }
            assert_eq!(e.kind(), ErrorKind::Numerical);
        }
    }
    // Just below a radius per step the run goes on (and the energy check catches the rest).
    let dt = 0.99 * 0.02 / 250.0;
    let e = simulate(
        &paper,
        &settings(&paper, StepperKind::Rk4, Some(dt), false),
        &mut NoObserver,
    )
    .unwrap_err();
    assert!(!matches!(e, Error::StepTooLong { .. }), "{e}");
    // One particle in empty space has nothing to step over.
    let mut one = Scene::new();
    one.add_particle(
        [0.0; 3],
        [250.0, 0.0, 0.0],
        0.02,
        &Material::steel_4340(),
        300.0,
    )
    .unwrap();
    one.run.t_end = 1e-3;
    let sum = simulate(
        &one,
        &settings(&one, StepperKind::Rk4, Some(1e-4), false),
        &mut NoObserver,
    )
    .unwrap();
    assert_eq!(sum.steps, 10);
}

/// A sphere at rest pre-compressed against a wall, of radius r: E0 = 0 (U = 0 at t = 0).
fn precompressed_on_wall(r: f64) -> Scene {
    let mut s = Scene::new();
    s.add_particle(
        [r * (1.0 - 1e-3), 0.0, 0.0],
        [0.0; 3],
        r,
        &Material::steel_4340(),
        300.0,
    )
    .unwrap();
    s.add_wall([0.0; 3], [1.0, 0.0, 0.0]).unwrap();
    s.allow_initial_overlap = true;
    s.run.t_end = 4.0 * tc(r);
    s
}

/// Regression: with E0 = 0 the "relative" energy error was the absolute one in joules, so it
/// depended on the size of the spheres. Relative to the stored elastic energy it does not
/// (the model has no length scale besides r), and the launched sphere carries that energy.
#[test]
fn precompressed_energy_error_is_relative() {
    let mut errors = Vec::new();
    // Powers of two (about 1 μm, 8 mm, 1 m), so that scaling the scene is exact in binary
    // floating point and the dimensionless run is the same to the last bit.
    for r in [2f64.powi(-20), 2f64.powi(-7), 1.0] {
        let scene = precompressed_on_wall(r);
        let mut rec = Recorder::default();
        let s = RunSettings {
            stepper: StepperKind::Verlet,
            dt: None,
            record_every: u64::MAX,
            ..scene.run.clone()
        };
        let sum = simulate(&scene, &s, &mut rec).unwrap();
        assert_eq!(sum.initial_energy, 0.0);
        assert!(sum.contact_end.is_some(), "r = {r}: still on the wall");
        let ke = *rec.kinetic_energy.last().unwrap();
        let u = *rec.internal_energy_total.last().unwrap();
        // All of the stored elastic energy W0 ends up kinetic, U ends at -W0: the error
        // relative to W0 is |ke + u| / ke.
        assert!(ke > 0.0 && u < 0.0);
        let rel = (ke + u).abs() / ke;
        assert!(
            rel <= sum.max_energy_error * (1.0 + 1e-9),
            "{rel} > {}",
            sum.max_energy_error
        );
        errors.push(sum.max_energy_error);
    }
    // Same dimensionless run at every size: the same error. (With E0 = 0 as the reference,
    // the old "relative" error scaled with r³ across these sizes.)
    assert!(errors[0] > 0.0 && errors[0] < 1e-4, "{errors:?}");
    for e in &errors[1..] {
        assert_eq!(*e, errors[0], "{errors:?}");
    }
}

/// Past the limit, every stepper's stop names particle, time and cause; nothing returns NaN.
#[test]
fn past_the_limit_errors_are_named() {
    let paper = Scene::paper();
    for st in [
        StepperKind::Rk4,
        StepperKind::Verlet,
        StepperKind::Yoshida4,
        StepperKind::Dopri5,
        StepperKind::Dop853,
    ] {
        for events in [false, true] {
            if st.adaptive() && !events {
                continue;
            }
            for f in [0.3, 0.7, 1.0, 2.0] {
                for tol in [Some(1e-3), None] {
                    let mut s = settings(&paper, st, Some(f * tc(0.02)), events);
                    s.energy_tolerance = tol;
                    match simulate(&paper, &s, &mut Capped::new(100_000)) {
                        Ok(sum) => {
                            assert!(summary_is_finite(&sum), "{st} {f}: {sum:?}");
                            if let Some(tol) = tol {
                                assert!(sum.max_energy_error <= tol);
                            }
                        }
                        Err(e) => {
                            assert_named(&e, 2, paper.run.t_end);
                            if let Error::EnergyDrift {
                                particle,
                                dt,
                                pressure,
                                ..
                            } = e
                            {
                                assert!(dt.is_finite() && dt > 0.0, "{e}");
                                assert!(pressure.is_finite(), "{e}");
                                assert!(particle < 2);
                            }
                        }
                    }
                }
            }
        }
    }
    // Regression: Yoshida's backward middle sub-step made failures at t = 0 report t < 0.
    let bed = bed(2, 1e-3);
    for f in [0.5, 0.7, 1.0] {
        let s = settings(&bed, StepperKind::Yoshida4, Some(f * tc(1e-3)), false);
        let e = simulate(&bed, &s, &mut NoObserver).unwrap_err();
        assert_named(&e, bed.len(), bed.run.t_end);
    }
}

/// The automatic step sits well inside every fixed-step stepper's limit on the paper's
/// example: ten times it still passes the default energy tolerance (docs/STABILITY.md
/// measures margins of about 40x for the symplectic steppers and 300x for RK4).
#[test]
fn auto_dt_is_inside_the_limit() {
    let paper = Scene::paper();
    let auto = auto_dt(&paper);
    for st in [StepperKind::Rk4, StepperKind::Verlet, StepperKind::Yoshida4] {
        for (dt, must_pass) in [(auto, true), (10.0 * auto, true)] {
            let out = simulate(
                &paper,
                &settings(&paper, st, Some(dt), false),
                &mut NoObserver,
            );
            assert_eq!(out.is_ok(), must_pass, "{st} at {dt:e}: {out:?}");
        }
        // ... and the limit exists: at t_c/2 every fixed step fails, with a named error.
        let e = simulate(
            &paper,
            &settings(&paper, st, Some(0.5 * tc(0.02)), false),
            &mut NoObserver,
        )
        .unwrap_err();
        assert_named(&e, 2, paper.run.t_end);
    }
}

/// On a pre-compressed bed in a box, the scene's automatic step is past the fixed-step
/// symplectic steppers' bounded range (a particle under pressure touching a new partner sees
/// its force jump, a first-order energy error per onset); `auto_dt_for` divides it for them
/// and puts them back inside. Measured (docs/STABILITY.md): at `auto_dt` Verlet 2.1e-3 and
/// Yoshida4 3.0e-3, at `auto_dt_for` 1.4e-4 and 2.7e-4.
#[test]
fn auto_dt_for_symplectic_steppers_on_a_precompressed_bed() {
    let bed = bed(2, 1e-4);
    assert!(bed.allow_initial_overlap);
    for st in [StepperKind::Verlet, StepperKind::Yoshida4] {
        let mut s = settings(&bed, st, None, false);
        s.t_end = 4.0 * tc(1e-3);
        let sum = simulate(&bed, &s, &mut NoObserver).unwrap_or_else(|e| panic!("{st}: {e}"));
        assert_eq!(sum.dt, auto_dt_for(&bed, st));
        assert!(sum.dt < auto_dt(&bed));
        assert!(
            sum.max_energy_error < 5e-4,
            "{st}: {:e}",
            sum.max_energy_error
        );
        // The scene-only step would not do: over the default tolerance of 1e-3.
        s.dt = Some(auto_dt(&bed));
        s.energy_tolerance = None;
        let coarse = simulate(&bed, &s, &mut NoObserver).unwrap();
        assert!(
            coarse.max_energy_error > 1e-3,
            "{st}: {:e}",
            coarse.max_energy_error
        );
    }
    // RK4 keeps the scene's step.
    assert_eq!(auto_dt_for(&bed, StepperKind::Rk4), auto_dt(&bed));
}

/// Two paper spheres head-on at ±v, 0.5 mm apart.
fn head_on(v: f64) -> Scene {
    let mut s = Scene::new();
    let steel = Material::steel_4340();
    s.add_particle([-0.02025, 0.0, 0.0], [v, 0.0, 0.0], 0.02, &steel, 298.15)
        .unwrap();
    s.add_particle([0.02025, 0.0, 0.0], [-v, 0.0, 0.0], 0.02, &steel, 298.15)
        .unwrap();
    s.run.t_end = 5e-4 / (2.0 * v) + 3.0 * tc(0.02);
    s.run.dt = None;
    s
}

/// The paper's range runs through with every stepper; 5000 m/s still does; far past the
/// EOS's range every stepper stops with EosRange naming the particle and its density.
#[test]
fn velocity_extremes() {
    let steel = Material::steel_4340();
    let rho_max = steel.density * (1.0 + steel.eos().mu_max());
    for v in [100.0, 1000.0, 5000.0] {
        let s = head_on(v);
        let sum = simulate(
            &s,
            &settings(&s, StepperKind::Rk4, None, false),
            &mut NoObserver,
        )
        .unwrap();
        assert!(sum.contact_end.is_some(), "{v}");
        assert!(sum.peak_density < rho_max);
        assert!(sum.max_energy_error < 1e-9, "{v}: {}", sum.max_energy_error);
    }
    let s = head_on(20_000.0);
    for (st, events) in [
        (StepperKind::Rk4, false),
        (StepperKind::Verlet, false),
        (StepperKind::Dop853, true),
    ] {
        let e = simulate(&s, &settings(&s, st, None, events), &mut NoObserver).unwrap_err();
        assert_named(&e, 2, s.run.t_end);
        match e {
            Error::EosRange { density, .. } => assert!(density > rho_max, "{e}"),
            other => panic!("{st}: {other}"),
        }
    }
}

/// The fast extremes: t_end = 0, one particle, 12 simultaneous contacts, mass ratio 1e6.
#[test]
fn extremes() {
    // t_end = 0: the initial frame, no step, a finite summary (fixed and event-driven).
    let paper = Scene::paper();
    for events in [false, true] {
        let mut rec = Recorder::default();
        let mut s = settings(&paper, StepperKind::Rk4, None, events);
        s.t_end = 0.0;
        let sum = simulate(&paper, &s, &mut rec).unwrap();
        assert_eq!((sum.steps, rec.frames()), (0, 1));
        assert!(summary_is_finite(&sum), "{sum:?}");
    }

    // 12 neighbours arriving at a sphere at rest at the same instant (touching each other
    // at that instant too): the centre stays put, the rebound is symmetric.
    let (r, v, gap) = (0.01, 100.0, 1e-4);
    let d = 2.0 * r + gap;
    let steel = Material::steel_4340();
    let mut s = Scene::new();
    s.add_particle([0.0; 3], [0.0; 3], r, &steel, 300.0)
        .unwrap();
    for (a, b) in [(0, 1), (0, 2), (1, 2)] {
        for sa in [1.0, -1.0] {
            for sb in [1.0, -1.0] {
                let mut u = [0.0; 3];
                u[a] = sa / 2f64.sqrt();
                u[b] = sb / 2f64.sqrt();
                s.add_particle(u.map(|x| d * x), u.map(|x| -v * x), r, &steel, 300.0)
                    .unwrap();
            }
        }
    }
    s.run.t_end = gap / v + 3.0 * tc(r);
    for (st, events) in [(StepperKind::Rk4, false), (StepperKind::Dop853, true)] {
        let mut rec = Recorder::default();
        let sum = simulate(&s, &settings(&s, st, None, events), &mut rec).unwrap();
        let last = rec.frames() - 1;
        let centre = &rec.position[last * 13 * 3..last * 13 * 3 + 3];
        assert!(
            centre.iter().all(|x| x.abs() < 1e-12 * r),
            "{st}: {centre:?}"
        );
        let speeds: Vec<f64> = sum.final_velocities[1..]
            .iter()
            .map(|u| u.iter().map(|x| x * x).sum::<f64>().sqrt())
            .collect();
        let (lo, hi) = speeds
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        assert!((hi - lo) / v < 1e-9, "{st}: {speeds:?}");
        assert!(
            sum.max_energy_error < 1e-6,
            "{st}: {}",
            sum.max_energy_error
        );
    }

    // Mass ratio 1e6: the small sphere rebounds elastically, momentum is kept.
    let mut s = Scene::new();
    s.add_particle(
        [-2e-4 - 1e-5, 0.0, 0.0],
        [250.0, 0.0, 0.0],
        2e-4,
        &steel,
        300.0,
    )
    .unwrap();
    s.add_particle([0.02, 0.0, 0.0], [0.0; 3], 0.02, &steel, 300.0)
        .unwrap();
    s.run.t_end = 1e-5 / 250.0 + 4.0 * tc(2e-4);
    let (m0, m1) = (s.mass(0), s.mass(1));
    assert!((m1 / m0 / 1e6 - 1.0).abs() < 1e-12);
    let elastic = 250.0 * (m0 - m1) / (m0 + m1);
    for (st, events) in [(StepperKind::Rk4, false), (StepperKind::Dop853, true)] {
        let sum = simulate(&s, &settings(&s, st, None, events), &mut NoObserver).unwrap();
        let v0 = sum.final_velocities[0][0];
        assert!(
            (v0 - elastic).abs() / 250.0 < 1e-6,
            "{st}: {v0} vs {elastic}"
        );
        assert!(sum.max_momentum_error < 1e-13, "{}", sum.max_momentum_error);
    }
}

/// Symplectic energy error stays bounded over a long bouncing run, RK4's grows: 4·10⁵ steps
/// (the stress suite runs 10⁷), compared between the two halves.
#[test]
fn long_bounce_bounded_for_symplectic() {
    let r = 0.02;
    let mut s = Scene::new();
    s.add_particle(
        [r + 5e-4, 0.0, 0.0],
        [250.0, 0.0, 0.0],
        r,
        &Material::steel_4340(),
        300.0,
    )
    .unwrap();
    s.add_wall([0.0; 3], [1.0, 0.0, 0.0]).unwrap();
    s.add_wall([2.0 * r + 1e-3, 0.0, 0.0], [-1.0, 0.0, 0.0])
        .unwrap();
    let dt = 2e-9;
    let n = 400_000u64;
    let half = |st: StepperKind, steps: u64| {
        let mut sc = s.clone();
        sc.run = RunSettings {
            stepper: st,
            dt: Some(dt),
            t_end: steps as f64 * dt,
            energy_tolerance: None,
            record_every: u64::MAX,
            ..RunSettings::default()
        };
        simulate(&sc, &sc.run, &mut NoObserver)
            .unwrap()
            .max_energy_error
    };
    for st in [StepperKind::Verlet, StepperKind::Yoshida4] {
        let (a, b) = (half(st, n / 2), half(st, n));
        // Bounded: the maximum over the whole run is the maximum over its first half, to
        // the resolution of the sampling of the oscillation (one contact in either half).
        assert!(b < 1.1 * a, "{st}: {a:e} -> {b:e}");
        assert!(b < 1e-5, "{st}: {b:e}");
    }
    let (a, b) = (half(StepperKind::Rk4, n / 2), half(StepperKind::Rk4, n));
    // RK4 drifts: twice the run, about twice the error.
    assert!(b > 1.5 * a && b < 2.5 * a, "rk4: {a:e} -> {b:e}");
}

/// A 22³ lattice (10 648 spheres, past one tracking chunk) of 1 mm steel spheres `spacing` apart,
/// with deterministic pseudo-random velocities in (-`speed`, `speed`) m/s: free flight.
fn free_flight_lattice(speed: f64, spacing: f64) -> Scene {
    let steel = Material::steel_4340();
    let mut s = Scene::new();
    let side = 22;
    let mut k = 0u64;
    for i in 0..side {
        for j in 0..side {
            for l in 0..side {
                k = k
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let v = |shift: u32| speed * (((k >> shift) & 0xffff) as f64 / 32768.0 - 1.0);
                s.add_particle(
                    [i as f64 * spacing, j as f64 * spacing, l as f64 * spacing],
                    [v(0), v(16), v(32)],
                    1e-3,
                    &steel,
                    300.0,
                )
                .unwrap();
            }
        }
    }
    s
}

/// Regression: in free flight nothing changes the momenta, so the tracked momentum and energy
/// errors are exactly 0 — also past one tracking chunk (8192 particles), where the initial
/// momentum was summed sequentially and the tracked one in chunks (7e-18 on 64 000 spheres).
#[test]
fn free_flight_errors_are_exactly_zero_past_one_chunk() {
    let s = free_flight_lattice(1.0, 3e-3);
    let dt = auto_dt(&s);
    for st in [StepperKind::Verlet, StepperKind::Rk4] {
        let mut set = settings(&s, st, Some(dt), false);
        set.t_end = 4.0 * dt;
        let sum = simulate(&s, &set, &mut NoObserver).unwrap();
        assert!(sum.contact_start.is_none());
        assert_eq!(sum.max_momentum_error, 0.0, "{st}");
        assert_eq!(sum.max_energy_error, 0.0, "{st}");
    }
}

/// Regression: the symplectic run loop renumbers the particles after list builds that
/// reorder them, and a sum's rounding depends on the order of its terms; the tracker moves
/// its origin at each renumbering (`run.rs`, `ErrorBase`), so free flight still reports
/// errors of exactly 0 across many renumberings (1.8e-17 momentum error without it).
#[test]
fn free_flight_errors_stay_exactly_zero_across_renumberings() {
    // 4 mm gaps: no contact for the first 1.1 ms.
    let s = free_flight_lattice(1.0, 6e-3);
    // 20 μs steps: up to 35 μm per step, so the lists (skin 0.2 mm) are rebuilt every few
    // steps and spheres change cells.
    let (dt, steps) = (2e-5, 40);
    // The premise: the run loop's model is renumbered again and again.
    let mut model = thermodem::model::Model::new(&s);
    let mut st = thermodem::state::State::from_scene(&s, &model.props);
    let mut ev = thermodem::model::Eval::new(&model.props);
    let mut renumberings = 0;
    for k in 0..steps {
        st.position
            .iter_mut()
            .zip(&st.momentum)
            .enumerate()
            .for_each(|(i, (x, p))| {
                *x += *p * (model.props.inv_mass[i] * dt);
            });
        let (x, p, u) = (&st.position, &st.momentum, &st.internal_energy);
        model
            .evaluate(x, p, u, k as f64 * dt, false, &mut ev)
            .unwrap();
        if let Some(order) = model.relabel() {
            st.permute(&order);
            ev.permute(&order);
            renumberings += 1;
        }
    }
    assert!(renumberings > 5, "only {renumberings} renumberings");
    for st in [StepperKind::Verlet, StepperKind::Yoshida4] {
        let mut set = settings(&s, st, Some(dt), false);
        set.t_end = steps as f64 * dt;
        let sum = simulate(&s, &set, &mut NoObserver).unwrap();
        assert!(sum.contact_start.is_none());
        assert_eq!(sum.max_momentum_error, 0.0, "{st}");
        assert_eq!(sum.max_energy_error, 0.0, "{st}");
    }
}

/// `Observer::progress` reports the steps actually taken, before each poll: the fixed-step loop
/// polls once per batch (a batch ends at a recorded frame or after 20 ms of stepping), so a
/// progress display cannot count polls.
#[test]
fn progress_reports_the_steps_taken() {
    struct Seen {
        progress: Vec<u64>,
        frames: Vec<u64>,
        polls: u64,
    }
    impl Observer for Seen {
        fn frame(&mut self, f: &Frame<'_>) -> thermodem::Result<()> {
            self.frames.push(f.step);
            Ok(())
        }
        fn progress(&mut self, steps_done: u64) {
            self.progress.push(steps_done);
        }
        fn interrupted(&mut self) -> bool {
            self.polls += 1;
            false
        }
    }
    let paper = Scene::paper();
    for stepper in [StepperKind::Rk4, StepperKind::Verlet] {
        let s = RunSettings {
            stepper,
            record_every: 1000,
            ..paper.run.clone()
        };
        let mut seen = Seen {
            progress: Vec::new(),
            frames: Vec::new(),
            polls: 0,
        };
        let sum = simulate(&paper, &s, &mut seen).unwrap();
        assert_eq!(sum.steps, 25_000);
        // One report per poll, starting at 0, increasing, never past the run.
        assert_eq!(seen.progress.len() as u64, seen.polls);
        assert_eq!(seen.progress[0], 0);
        assert!(
            seen.progress.windows(2).all(|w| w[0] < w[1]),
            "{:?}",
            seen.progress
        );
        assert!(*seen.progress.last().unwrap() < sum.steps);
        // Every recorded frame but the last is followed by a poll at its step.
        for &k in &seen.frames[..seen.frames.len() - 1] {
            assert!(
                seen.progress.contains(&k),
                "{stepper:?}: no poll at frame step {k}"
            );
        }
    }
}
