//! The paper's example (Son et al., §IV, Table I) reproduced to its printed digits.
//! RK4 at dt = 1 ns for 25 μs, c_s0 = 4578 m/s.

use thermodem::{simulate, NoObserver, Scene, StepperKind, Summary};

fn paper_run(stepper: StepperKind) -> Summary {
    let scene = Scene::paper();
    let settings = thermodem::RunSettings {
        stepper,
        ..scene.run.clone()
    };
    simulate(&scene, &settings, &mut NoObserver).unwrap()
}

#[test]
fn paper_table_rk4() {
    let s = paper_run(StepperKind::Rk4);
    let start = s.contact_start.unwrap();
    let dur = s.contact_duration.unwrap();
    assert!((start - 10e-6).abs() <= 1e-9, "contact start {start}");
    assert!((dur - 4.407e-6).abs() <= 0.005e-6, "contact duration {dur}");
    let kbar = s.peak_pressure / 1e8;
    assert!(
        (kbar / 98.2 - 1.0).abs() <= 0.006,
        "peak pressure {kbar} kbar"
    );
    assert!(
        (s.peak_density / 8239.0 - 1.0).abs() <= 5e-4,
        "peak density {}",
        s.peak_density
    );
    let rise = 250.0f64.powi(2) / (2.0 * 448.0);
    assert!(
        (s.max_temperature_rise / rise - 1.0).abs() <= 1e-6,
        "max temperature rise {} vs {rise}",
        s.max_temperature_rise
    );
    assert!(
        (s.final_velocities[0][0] / -250.0 - 1.0).abs() <= 1e-6,
        "{:?}",
        s.final_velocities
    );
    assert!(
        (s.final_velocities[1][0] / 250.0 - 1.0).abs() <= 1e-6,
        "{:?}",
        s.final_velocities
    );
    assert!(
        s.max_energy_error <= 1e-12,
        "max energy error {}",
        s.max_energy_error
    );
    assert_eq!(s.steps, 25_000);
}

#[test]
fn paper_symplectic_steppers_agree() {
    for k in [StepperKind::Verlet, StepperKind::Yoshida4] {
        let s = paper_run(k);
        assert!(
            (s.contact_duration.unwrap() - 4.407e-6).abs() <= 0.005e-6,
            "{k}: {:?}",
            s.contact_duration
        );
        assert!(
            (s.peak_pressure / 1e8 / 98.2 - 1.0).abs() <= 0.006,
            "{k}: {}",
            s.peak_pressure
        );
        assert!(
            (s.final_velocities[1][0] / 250.0 - 1.0).abs() <= 1e-5,
            "{k}: {:?}",
            s.final_velocities
        );
    }
}
