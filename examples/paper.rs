//! Prints the paper's example table (docs/PAPER.md) with thermodem's figures beside the
//! paper's: `cargo run --release --example paper [-- STEPPER [DT]]`.

use thermodem::{simulate, NoObserver, RunSettings, Scene, StepperKind};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let scene = Scene::paper();
    let stepper: StepperKind = args.next().as_deref().unwrap_or("rk4").parse()?;
    let dt: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1e-9);
    let settings = RunSettings {
        stepper,
        dt: Some(dt),
        ..scene.run.clone()
    };
    let s = simulate(&scene, &settings, &mut NoObserver)?;
    let rise = 250.0f64.powi(2) / (2.0 * 448.0);
    println!(
        "thermodem {} — paper example, {} at dt = {:e} s, {} steps, {:.3} ms wall time\n",
        thermodem::VERSION,
        stepper,
        s.dt,
        s.steps,
        s.wall_time * 1e3
    );
    println!("| quantity | paper | thermodem | required |");
    println!("| --- | --- | --- | --- |");
    println!(
        "| contact start | 10 μs | {:.4} μs | 10.000 μs ± 1 ns |",
        s.contact_start.unwrap_or(f64::NAN) * 1e6
    );
    println!(
        "| contact duration | 4.4 μs | {:.4} μs | 4.407 μs ± 0.005 μs |",
        s.contact_duration.unwrap_or(f64::NAN) * 1e6
    );
    println!(
        "| peak pressure | 97.9 kbar | {:.2} kbar | 98.2 kbar ± 0.6 % |",
        s.peak_pressure / 1e8
    );
    println!(
        "| peak density | 8237 kg/m³ | {:.2} kg/m³ | 8239 kg/m³ ± 0.05 % |",
        s.peak_density
    );
    println!(
        "| max temperature rise | 95.9 °C − T0 | {:.6} K | v0²/(2 c_p) = {rise:.6} K ± 1e-6 rel. |",
        s.max_temperature_rise
    );
    println!(
        "| final velocities | exchange | {:.9}, {:.9} m/s | ∓250 m/s ± 1e-6 rel. |",
        s.final_velocities[0][0], s.final_velocities[1][0]
    );
    println!(
        "| max ΔE/E during run | \"conserved\" | {:.2e} | ≤ 1e-12 |",
        s.max_energy_error
    );
    Ok(())
}
