//! Prints a digest of a fixed set of runs, exact to the bit, so that a change meant to keep
//! the numbers (a refactor, a new kernel layout) can be checked: run it before and after and
//! `diff` the outputs.
//!
//! `cargo run --release --example fingerprint [-- --quick]`
//!
//! Each line names a run and gives its steps, its max energy and momentum errors and its
//! final velocities in Rust's shortest round-trip form (17 significant digits or fewer that
//! parse back to the same f64), then an FNV-1a hash over the bits of every recorded frame.

use thermodem::scenes::{FccBed, GranularGas, ProjectileIntoBed};
use thermodem::{simulate, Recorder, RunSettings, Scene, StepperKind, Summary};

/// FNV-1a over the bit patterns of a float sequence.
fn hash(values: impl IntoIterator<Item = f64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in v.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn frames_hash(r: &Recorder) -> u64 {
    let streams: [&[f64]; 9] = [
        &r.time,
        &r.position,
        &r.velocity,
        &r.density,
        &r.pressure,
        &r.internal_energy,
        &r.temperature,
        &r.kinetic_energy,
        &r.total_energy,
    ];
    hash(streams.iter().flat_map(|s| s.iter().copied()))
}

fn report(name: &str, s: &Summary, r: &Recorder) {
    let v: Vec<String> = s
        .final_velocities
        .iter()
        .take(2)
        .map(|v| format!("[{:?}, {:?}, {:?}]", v[0], v[1], v[2]))
        .collect();
    println!(
        "{name}: steps {} evals {} max_energy_error {:?} max_momentum_error {:?} \
         peak_pressure {:?} final_velocities {} frames {} hash {:016x}",
        s.steps,
        s.evaluations,
        s.max_energy_error,
        s.max_momentum_error,
        s.peak_pressure,
        v.join(" "),
        r.frames(),
        frames_hash(r)
    );
}

fn run(name: &str, scene: &Scene, settings: RunSettings) {
    let mut rec = Recorder::default();
    match simulate(scene, &settings, &mut rec) {
        Ok(s) => report(name, &s, &rec),
        Err(e) => println!("{name}: error {e}"),
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let quick = std::env::args().any(|a| a == "--quick");
    let paper = Scene::paper();
    let base = paper.run.clone();
    run("paper rk4 1ns", &paper, base.clone());
    for (kind, dt) in [
        (StepperKind::Verlet, 1e-9),
        (StepperKind::Yoshida4, 2e-9),
        (StepperKind::Rk4, 2e-8),
    ] {
        run(
            &format!("paper {kind} {dt:e} events"),
            &paper,
            RunSettings {
                stepper: kind,
                dt: Some(dt),
                events: true,
                ..base.clone()
            },
        );
    }
    for kind in [StepperKind::Dopri5, StepperKind::Dop853] {
        run(
            &format!("paper {kind} rtol 1e-9"),
            &paper,
            RunSettings {
                stepper: kind,
                dt: None,
                rtol: Some(1e-9),
                events: true,
                ..base.clone()
            },
        );
    }

    let cells = if quick { 4 } else { 10 };
    let bed = FccBed {
        cells: [cells; 3],
        ..FccBed::default()
    }
    .build()?;
    for kind in [StepperKind::Verlet, StepperKind::Rk4] {
        run(
            &format!("fcc_bed {cells}^3 walls {kind}"),
            &bed,
            RunSettings {
                stepper: kind,
                dt: None,
                t_end: 300.0 * thermodem::auto_dt(&bed),
                record_every: 50,
                threads: Some(1),
                ..RunSettings::default()
            },
        );
    }

    let impact = ProjectileIntoBed {
        bed_cells: [6, 6, 5],
        ..ProjectileIntoBed::default()
    }
    .build()?;
    for kind in [StepperKind::Verlet, StepperKind::Yoshida4] {
        run(
            &format!("projectile_into_bed 6x6x5 {kind}"),
            &impact,
            RunSettings {
                stepper: kind,
                dt: Some(1e-10),
                t_end: 0.3e-6,
                record_every: 100,
                threads: Some(2),
                ..RunSettings::default()
            },
        );
    }

    let gas = GranularGas {
        n: 300,
        rms_speed: 300.0,
        ..GranularGas::default()
    }
    .build()?;
    for (kind, events, dt) in [
        (StepperKind::Verlet, false, 1e-9),
        (StepperKind::Rk4, true, 4e-9),
        (StepperKind::Dop853, true, 0.0),
    ] {
        let rtol = (dt == 0.0).then_some(1e-8);
        run(
            &format!("granular_gas 300 {kind} events={events}"),
            &gas,
            RunSettings {
                stepper: kind,
                dt: (dt > 0.0).then_some(dt),
                t_end: 5e-6,
                record_every: 200,
                events,
                rtol,
                threads: Some(1),
                ..RunSettings::default()
            },
        );
    }
    Ok(())
}
