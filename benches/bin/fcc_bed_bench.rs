//! Cost per particle-step of velocity Verlet on a pre-compressed fcc bed: the thermodem side
//! of `benches/lammps/run_lammps_compare.py`.
//!
//! ```text
//! cargo run --release --example fcc_bed_bench -- [--cells 20] [--steps 1000] [--threads 1]
//!     [--radius 1e-3] [--overlap 1e-4] [--walls | --periodic] [--dt SECONDS] [--friction MU]
//!     [--speed V] [--dump-lammps PATH] [--contact-frames K]
//!     [--gas-fraction PHI [--spread S] [--rms V] [--seed K]]
//! ```
//!
//! Builds `scenes::fcc_bed` (4·cells³ spheres, nearest neighbours overlapping by `overlap` of
//! the diameter: 6 contact pairs per particle in the interior), runs `simulate` with
//! velocity Verlet for `steps` steps and prints one JSON line: particles, contact pairs,
//! the stepping loop's wall time (setup excluded, as in LAMMPS's "Loop time"), the cost per
//! particle-step, list builds, heap bytes per particle and the process's peak RSS.
//! `--friction MU` gives the spheres (and walls) Coulomb friction, with steel's G0 = 77 GPa
//! (Steinberg's strength table) and ν = 0.29, and a small random velocity (0.1 m/s) so that
//! the springs load. `--speed V` sets that velocity (default 0.1 m/s with friction, else 0);
//! with a negative `--overlap` (a gap) and a speed of metres per second the lattice is a
//! granular gas whose contacts open and close during the run. `--dump-lammps PATH` writes the
//! scene's spheres (positions, diameters, density, velocities) as a LAMMPS data file
//! (`atom_style sphere`, SI units) for `benches/lammps/run_lammps_compare.py`, and
//! `--contact-frames K` adds K + 1 evenly spaced counts of the touching pairs per particle
//! over the run to the JSON line (from the volume pass's contact counts). `--periodic` makes the bed periodic along x, y and z over
//! [0, cells · a) (a the lattice constant) in place of walls: the same lattice without
//! surfaces, every sphere with its 12 neighbours (`benches/periodic_cost.py` compares the
//! two). `--gas-fraction PHI` builds a granular gas (`scenes::GranularGas`) of the same
//! number of spheres instead of the bed: random positions at the volume fraction PHI, radii
//! uniform in r (1 ± `--spread`), Maxwellian velocities of root-mean-square speed `--rms`
//! (seed `--seed`), in its box with `--walls`, else free; `benches/lammps/run_lammps_compare.py
//! --case dilute|poly` uses it.

use std::time::Instant;
use thermodem::model::Model;
use thermodem::scenes::{FccBed, GranularGas};
use thermodem::{simulate_with, NoObserver, RunSettings, StepperKind};

fn arg<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    match args.iter().position(|a| a == name) {
        None => default,
        Some(k) => match args.get(k + 1).map(|v| v.parse()) {
            Some(Ok(v)) => v,
            _ => {
                eprintln!("fcc_bed_bench: {name} needs a value");
                std::process::exit(2);
            }
        },
    }
}

/// Peak resident set size of this process [bytes], from /proc (Linux); 0 elsewhere.
fn peak_rss() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// CPU time of this process so far (all threads, live and exited) [s], from /proc (Linux).
/// On a shared machine it is steadier than wall time for single-threaded runs.
fn cpu_time() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            // Fields after the command name (which is in parentheses): utime is the 14th
            // field overall, stime the 15th, in clock ticks (100 per second on Linux).
            let rest = s.rsplit_once(')')?.1;
            let f: Vec<&str> = rest.split_whitespace().collect();
            Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
        })
        .unwrap_or(f64::NAN)
}

/// `scene` with every sphere given a velocity of `speed` in a direction of its own
/// (deterministic), so that the contacts' tangential springs load.
fn with_jitter(scene: &thermodem::Scene, speed: f64) -> thermodem::Scene {
    let mut out = thermodem::Scene::new();
    out.allow_initial_overlap = scene.allow_initial_overlap;
    let mats = scene.materials();
    for i in 0..scene.len() {
        let a = i as f64 * 2.399_963_229_728_653; // golden angle
        let z = 1.0 - 2.0 * ((i as f64 * 0.618_033_988_749_895) % 1.0);
        let s = (1.0 - z * z).sqrt();
        let v = [speed * s * a.cos(), speed * s * a.sin(), speed * z];
        let m = &mats[scene.material_indices()[i] as usize];
        let x = scene.positions()[i];
        out.add_particle(
            [x.x, x.y, x.z],
            v,
            scene.radii()[i],
            m,
            scene.temperatures()[i],
        )
        .expect("valid particle");
    }
    for w in scene.walls() {
        let (p, n) = (w.point, w.normal.into_inner());
        out.add_wall([p.x, p.y, p.z], [n.x, n.y, n.z])
            .expect("valid wall");
    }
    out
}

/// `scene`'s spheres with their velocities, without its walls (the granular gas's box), so
/// that both codes of `run_lammps_compare.py` step the same free spheres.
fn without_walls(scene: &thermodem::Scene) -> thermodem::Scene {
    let mut out = thermodem::Scene::new();
    let mats = scene.materials();
    for i in 0..scene.len() {
        let m = &mats[scene.material_indices()[i] as usize];
        let (x, v) = (scene.positions()[i], scene.velocities()[i]);
        out.add_particle(
            [x.x, x.y, x.z],
            [v.x, v.y, v.z],
            scene.radii()[i],
            m,
            scene.temperatures()[i],
        )
        .expect("valid particle");
    }
    out
}

/// Writes `scene`'s spheres as a LAMMPS data file (`atom_style sphere`, units si): ids in
/// particle order, one atom type, the box the spheres' extent with a margin (the input
/// shrink-wraps it).
fn dump_lammps(scene: &thermodem::Scene, path: &str) {
    use std::fmt::Write as _;
    let (x, r) = (scene.positions(), scene.radii());
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for (p, &ri) in x.iter().zip(r) {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a] - 2.0 * ri);
            hi[a] = hi[a].max(p[a] + 2.0 * ri);
        }
    }
    let mut out = format!(
        "LAMMPS data file written by fcc_bed_bench\n\n{} atoms\n1 atom types\n\n",
        scene.len()
    );
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        let _ = writeln!(out, "{:?} {:?} {name}lo {name}hi", lo[a], hi[a]);
    }
    out.push_str("\nAtoms # sphere\n\n");
    let mats = scene.materials();
    for i in 0..scene.len() {
        let m = &mats[scene.material_indices()[i] as usize];
        let p = x[i];
        let _ = writeln!(
            out,
            "{} 1 {:?} {:?} {:?} {:?} {:?}",
            i + 1,
            2.0 * r[i],
            m.density,
            p.x,
            p.y,
            p.z
        );
    }
    out.push_str("\nVelocities\n\n");
    for (i, v) in scene.velocities().iter().enumerate() {
        let _ = writeln!(out, "{} {:?} {:?} {:?} 0 0 0", i + 1, v.x, v.y, v.z);
    }
    std::fs::write(path, out).expect("writable data file");
}

/// Counts the touching pairs per particle at each recorded frame.
struct ContactCounts(Vec<f64>);

impl thermodem::Observer for ContactCounts {
    fn frame(&mut self, f: &thermodem::Frame<'_>) -> thermodem::Result<()> {
        let n = f.eval.contacts.len().max(1);
        let total: u64 = f.eval.contacts.iter().map(|&c| u64::from(c)).sum();
        self.0.push(total as f64 / 2.0 / n as f64);
        Ok(())
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cells: usize = arg(&args, "--cells", 20);
    let steps: u64 = arg(&args, "--steps", 1000);
    let threads: usize = arg(&args, "--threads", 1);
    let radius: f64 = arg(&args, "--radius", 1e-3);
    let overlap: f64 = arg(&args, "--overlap", 1e-4);
    let walls = args.iter().any(|a| a == "--walls");
    let periodic = args.iter().any(|a| a == "--periodic");
    let friction: f64 = arg(&args, "--friction", 0.0);
    let speed: f64 = arg(&args, "--speed", if friction > 0.0 { 0.1 } else { 0.0 });
    let contact_frames: u64 = arg(&args, "--contact-frames", 0);
    let mut bed = FccBed {
        cells: [cells; 3],
        radius,
        overlap,
        walls,
        ..Default::default()
    };
    if friction > 0.0 {
        bed.material = thermodem::Material {
            name: "steel-4340-frictional".into(),
            shear_modulus: Some(77e9),
            poisson_ratio: Some(0.29),
            friction,
            ..bed.material
        };
    }
    let gas_fraction: f64 = arg(&args, "--gas-fraction", 0.0);
    let t_build = Instant::now();
    let mut scene = if gas_fraction > 0.0 {
        let spread: f64 = arg(&args, "--spread", 0.0);
        let gas = GranularGas {
            n: 4 * cells * cells * cells,
            radius_min: radius * (1.0 - spread),
            radius_max: radius * (1.0 + spread),
            volume_fraction: gas_fraction,
            rms_speed: arg(&args, "--rms", 20.0),
            seed: arg(&args, "--seed", 1),
            material: bed.material.clone(),
            ..Default::default()
        }
        .build()
        .expect("valid gas");
        if walls {
            gas
        } else {
            without_walls(&gas)
        }
    } else {
        bed.build().expect("valid bed")
    };
    if speed != 0.0 {
        scene = with_jitter(&scene, speed);
    }
    if friction > 0.0 {
        for w in 0..scene.walls().len() {
            scene
                .set_wall_friction(w, friction)
                .expect("valid friction");
        }
    }
    if periodic {
        // Periodic boundaries: the bed's lattice repeats with period cells · a.
        let l = cells as f64 * bed.lattice_constant();
        for a in 0..3 {
            scene.set_periodic(a, 0.0, l).expect("valid periodic box");
        }
    }
    if let Some(k) = args.iter().position(|a| a == "--dump-lammps") {
        dump_lammps(&scene, &args[k + 1]);
    }
    let dt: f64 = arg(&args, "--dt", thermodem::auto_dt(&scene));
    let settings = RunSettings {
        stepper: StepperKind::Verlet,
        dt: Some(dt),
        t_end: dt * steps as f64,
        record_every: steps
            .checked_div(contact_frames)
            .map_or(u64::MAX, |every| every.max(1)),
        energy_tolerance: None,
        threads: Some(threads),
        ..RunSettings::default()
    };
    let model = Model::new(&scene);
    let n = scene.len();
    // Contact pairs at t = 0, counted independently of the engine's lists.
    let d_nn = 2.0 * radius * (1.0 - overlap);
    let pairs = {
        let mut m = Model::new(&scene);
        let mut ev = thermodem::model::Eval::new(&m.props);
        m.volumes(scene.positions(), 0.0, &mut ev)
            .expect("valid bed");
        let (x, r) = (scene.positions(), scene.radii());
        m.search()
            .lists()
            .pairs()
            .filter(|&(i, j)| scene.periodic().min_image(&(x[i] - x[j])).norm() < r[i] + r[j])
            .count()
    };
    let setup = t_build.elapsed().as_secs_f64();
    let cpu0 = cpu_time();
    let mut counts = ContactCounts(Vec::new());
    let summary = if contact_frames > 0 {
        simulate_with(&scene, &settings, model, &mut counts).expect("run")
    } else {
        simulate_with(&scene, &settings, model, &mut NoObserver).expect("run")
    };
    let cpu = cpu_time() - cpu0;
    let per = summary.wall_time / (n as f64 * steps as f64);
    println!(
        "{{\"particles\": {n}, \"steps\": {steps}, \"threads\": {threads}, \"dt\": {dt:e}, \
         \"nearest_neighbour_distance\": {d_nn:e}, \"contacts_per_particle\": {:.4}, \
         \"contact_pairs_per_particle\": {:.4}, \"loop_time_s\": {:.4}, \
         \"ns_per_particle_step\": {:.2}, \"cpu_s\": {cpu:.3}, \"cpu_ns_per_particle_step\": {:.2}, \
         \"setup_s\": {setup:.3}, \"search\": \"{}\", \
         \"max_energy_error\": {:e}, \"periodic\": {periodic}, \"friction\": {friction}, \"speed\": {speed}, \"frictional_heat\": {:e}, \"peak_rss_bytes\": {}, \"touching_pairs_per_particle\": {:?}}}",
        2.0 * pairs as f64 / n as f64,
        pairs as f64 / n as f64,
        summary.wall_time,
        per * 1e9,
        cpu / (n as f64 * steps as f64) * 1e9,
        summary.neighbour_search,
        summary.max_energy_error,
        summary.frictional_heat,
        peak_rss(),
        counts.0,
    );
}
