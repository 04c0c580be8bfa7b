//! Cost of heat conduction: the same pre-compressed fcc bed stepped with conduction on and
//! off, in alternating rounds of one process, and the median stepping-loop wall time of each.
//!
//! ```text
//! cargo run --release --example conduction_cost -- [--cells 20] [--steps 200] [--rounds 5]
//!     [--threads 1] [--stepper verlet|rk4|yoshida4]
//! ```
//!
//! The bed is `scenes::fcc_bed` (4·cells³ spheres, 32 000 at the default 20 cells, six
//! contacts per interior sphere, in a box) on its isentropes, with a reference temperature
//! rising linearly from 300 K to 400 K along x, so that every touching pair exchanges heat.
//! The conducting material is steel 4340 with G0 = 77 GPa (Steinberg's strength table),
//! ν = 0.29 and k = 44.5 W/(m K) (a bench value of steel's order; the cost does not depend on
//! it); the run without conduction uses the same material with the switch off. Prints one
//! row per round and the medians, and the ratio on/off.

use thermodem::scene::InitialState;
use thermodem::scenes::FccBed;
use thermodem::{simulate, NoObserver, RunSettings, Scene, StepperKind};

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    match args.iter().position(|a| a == name) {
        None => default,
        Some(k) => match args.get(k + 1).map(|v| v.parse()) {
            Some(Ok(v)) => v,
            _ => {
                eprintln!("conduction_cost: {name} needs a value");
                std::process::exit(2);
            }
        },
    }
}

/// The bed with T0 from 300 K to 400 K along x.
fn bed(cells: usize) -> Scene {
    let material = thermodem::Material {
        name: "steel-4340-conducting".into(),
        shear_modulus: Some(77e9),
        poisson_ratio: Some(0.29),
        thermal_conductivity: Some(44.5),
        ..thermodem::Material::steel_4340()
    };
    let p = FccBed {
        cells: [cells; 3],
        walls: true,
        material,
        ..Default::default()
    };
    let flat = p.build().expect("valid bed");
    let x = flat.positions();
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), c| {
            (a.min(c.x), b.max(c.x))
        });
    let mut s = Scene::new();
    for c in x {
        let t0 = 300.0 + 100.0 * (c.x - lo) / (hi - lo);
        s.add_particle([c.x, c.y, c.z], [0.0; 3], p.radius, &p.material, t0)
            .expect("valid particle");
    }
    for w in flat.walls() {
        let (q, n) = (w.point, w.normal.into_inner());
        s.add_wall([q.x, q.y, q.z], [n.x, n.y, n.z])
            .expect("valid wall");
    }
    s.allow_initial_overlap = true;
    s.set_initial_state(InitialState::Isentrope);
    s
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cells: usize = arg(&args, "--cells", 20);
    let steps: u64 = arg(&args, "--steps", 200);
    let rounds: usize = arg(&args, "--rounds", 5);
    let threads: usize = arg(&args, "--threads", 1);
    let stepper: StepperKind = arg(&args, "--stepper", StepperKind::Verlet);
    let off = bed(cells);
    let mut on = off.clone();
    on.set_conduction(true);
    let dt = thermodem::auto_dt_for(&off, stepper);
    let settings = RunSettings {
        stepper,
        dt: Some(dt),
        t_end: dt * steps as f64,
        record_every: steps,
        threads: Some(threads),
        ..RunSettings::default()
    };
    println!(
        "{} spheres, {steps} steps of {dt:.3e} s ({stepper}), {threads} thread(s)",
        off.len()
    );
    println!("round   off [s]    on [s]   on/off");
    let (mut t_off, mut t_on) = (Vec::new(), Vec::new());
    for r in 0..rounds {
        let a = simulate(&off, &settings, &mut NoObserver).expect("the bed runs");
        let b = simulate(&on, &settings, &mut NoObserver).expect("the bed runs");
        println!(
            "{r:>5} {:>9.3} {:>9.3} {:>8.3}",
            a.wall_time,
            b.wall_time,
            b.wall_time / a.wall_time
        );
        t_off.push(a.wall_time);
        t_on.push(b.wall_time);
        if r == 0 {
            println!(
                "      (heat moved: max T {:.4} K, min T {:.4} K; energy error {:.2e})",
                b.max_temperature,
                b.conduction.min_temperature.unwrap_or(f64::NAN),
                b.max_energy_error
            );
        }
    }
    let (m_off, m_on) = (median(t_off), median(t_on));
    println!("median {m_off:>8.3} {m_on:>9.3} {:>8.3}", m_on / m_off);
}
