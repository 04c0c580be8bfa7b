//! Restitution and impact heating with the bulk viscosity (docs/PAPER.md §Dissipation):
//! `cargo run --release --example restitution [-- OUT.csv]`.
//!
//! Two sweeps of the paper's geometry (equal 4340-steel spheres, r = 2 cm, T0 = 25 °C),
//! event-driven DOP853 at rtol = 1e-10:
//! 1. impact speed 100–1000 m/s per sphere with LS-DYNA's default coefficients;
//! 2. at 250 m/s, the coefficients scaled by k, to see how hot the spheres can be left.

use thermodem::material::Dissipation;
use thermodem::{simulate, Material, Recorder, RunSettings, Scene, StepperKind};

fn run(v0: f64, d: Dissipation) -> Result<(f64, f64, f64, f64, f64), thermodem::Error> {
    let m = Material {
        name: "steel-4340-viscous".into(),
        dissipation: Some(d),
        ..Material::steel_4340()
    };
    let mut s = Scene::new();
    s.add_particle([-0.0205, 0.0, 0.0], [v0, 0.0, 0.0], 0.02, &m, 298.15)?;
    s.add_particle([0.0205, 0.0, 0.0], [-v0, 0.0, 0.0], 0.02, &m, 298.15)?;
    let settings = RunSettings {
        stepper: StepperKind::Dop853,
        rtol: Some(1e-10),
        t_end: 0.0005 / v0 + 30e-6,
        record_every: u64::MAX,
        energy_tolerance: None,
        ..RunSettings::default()
    };
    let mut rec = Recorder::default();
    let sum = simulate(&s, &settings, &mut rec)?;
    let e = (sum.final_velocities[1][0] - sum.final_velocities[0][0]) / (2.0 * v0);
    let last = rec.frames() - 1;
    Ok((
        e,
        rec.temperature[last * 2] - 273.15,
        sum.peak_pressure,
        sum.max_temperature - 273.15,
        sum.max_energy_error,
    ))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let lsdyna = Dissipation {
        linear: 0.06,
        quadratic: 1.5,
    };
    let mut csv = String::from(
        "sweep,v0_m_s,k,restitution,final_T_C,peak_pressure_Pa,max_T_C,max_energy_error\n",
    );
    println!("LS-DYNA coefficients (linear 0.06, quadratic 1.5), T0 = 25 °C\n");
    println!("| v0 per sphere [m/s] | restitution | final T [°C] | peak T [°C] | peak P [kbar] | max ΔE/E |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for k in 1..=10 {
        let v0 = 100.0 * k as f64;
        match run(v0, lsdyna) {
            Ok((e, tf, p, tmax, de)) => {
                println!(
                    "| {v0:.0} | {e:.4} | {tf:.2} | {tmax:.2} | {:.1} | {de:.1e} |",
                    p / 1e8
                );
                csv += &format!("velocity,{v0},1,{e},{tf},{p},{tmax},{de}\n");
            }
            Err(err) => println!("| {v0:.0} | stopped: {err} | | | | |"),
        }
    }
    println!("\nAt 250 m/s, coefficients scaled by k (the conservative limit is k = 0)\n");
    println!("| k | restitution | final T [°C] | peak T [°C] | max ΔE/E |");
    println!("| --- | --- | --- | --- | --- |");
    for k in [
        0.0, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0,
    ] {
        let d = Dissipation {
            linear: 0.06 * k,
            quadratic: 1.5 * k,
        };
        let (e, tf, p, tmax, de) = run(250.0, d)?;
        println!("| {k} | {e:.4} | {tf:.2} | {tmax:.2} | {de:.1e} |");
        csv += &format!("coefficient,250,{k},{e},{tf},{p},{tmax},{de}\n");
    }
    let limit = 25.0 + 250.0f64.powi(2) / (2.0 * 448.0);
    println!("\nUpper bound for any dissipation (restitution 0: all kinetic energy becomes heat): {limit:.2} °C");
    if let Some(path) = std::env::args().nth(1) {
        std::fs::write(&path, csv)?;
        println!("wrote {path}");
    }
    Ok(())
}
