//! Logging overhead: wall time of a run with an [`McapLogger`] on every channel (file creation
//! and closing included) against the same run with no observer.
//!
//! ```text
//! cargo run --release --example log_overhead [-- [--paper] [--bed] [--stress] [REPEATS]]
//! ```
//!
//! The flags pick cases (none: all three).
//! Cases: the paper's example recording 1000 frames (RK4, 1 ns, 25 μs, a frame
//! every 25 steps) and a 32 000-sphere fcc bed (`scenes::FccBed` with 20³ cells: nearest
//! neighbours pre-compressed by 10⁻⁴ of the diameter, in a box; velocity Verlet at the
//! automatic step) recording 100 frames, a frame every 40 steps, and the same bed recording a
//! frame every 10 steps as a stress case. Each case alternates plain and logged runs `REPEATS`
//! times (default 5; the paper 40 times as many) and reports medians and minima of the wall
//! time, the median of the ratios of each logged run to the plain run before it, the load
//! average before and after, and means of the process CPU time (user + system, all threads: the logger's writer
//! thread competes with the stepping threads for the same cores, so CPU time is the cost a
//! loaded machine sees); overhead = logged / plain − 1.

use std::time::Instant;
use thermodem::log::{LogOptions, McapLogger};
use thermodem::scenes::FccBed;
use thermodem::{simulate, NoObserver, RunSettings, Scene, StepperKind};

/// User + system CPU time of this process so far [s] (`/proc/self/stat`, clock ticks).
fn cpu_time() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit_once(')').map(|x| x.1).unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks = |k: usize| {
        f.get(k)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    // Fields 14 and 15 of stat(5) are the 12th and 13th after the command name.
    (ticks(11) + ticks(12)) / 100.0
}

/// The 1-minute load average (`/proc/loadavg`).
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn case(name: &str, scene: &Scene, settings: &RunSettings, repeats: usize) {
    let _ = case_stats(name, scene, settings, repeats);
}

fn case_stats(name: &str, scene: &Scene, settings: &RunSettings, repeats: usize) -> (f64, f64) {
    let path = std::env::temp_dir().join(format!(
        "thermodem-log-overhead-{}.mcap",
        std::process::id()
    ));
    let load_before = load_average();
    let (mut plain, mut logged) = (Vec::new(), Vec::new());
    let (mut plain_cpu, mut logged_cpu) = (Vec::new(), Vec::new());
    let mut frames = 0;
    for _ in 0..repeats {
        let (t, c) = (Instant::now(), cpu_time());
        simulate(scene, settings, &mut NoObserver).unwrap();
        plain.push(t.elapsed().as_secs_f64());
        plain_cpu.push(cpu_time() - c);

        // A fresh file each time: truncating the last run's file is the filesystem's cost.
        let _ = std::fs::remove_file(&path);
        let (t, c) = (Instant::now(), cpu_time());
        let mut logger =
            McapLogger::create(&path, scene, settings, &LogOptions::default()).unwrap();
        simulate(scene, settings, &mut logger).unwrap();
        frames = logger.frames();
        drop(logger);
        logged.push(t.elapsed().as_secs_f64());
        logged_cpu.push(cpu_time() - c);
    }
    let size = std::fs::metadata(&path).unwrap().len();
    std::fs::remove_file(&path).unwrap();
    let best = (
        plain.iter().copied().fold(f64::INFINITY, f64::min),
        logged.iter().copied().fold(f64::INFINITY, f64::min),
    );
    // Each logged run against the plain run just before it: robust to the load drifting.
    let paired = median(logged.iter().zip(&plain).map(|(l, p)| l / p).collect());
    let (p, l) = (median(plain), median(logged));
    // CPU time is read in clock ticks (10 ms): average over the repeats rather than a median.
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (pc, lc) = (mean(&plain_cpu), mean(&logged_cpu));
    let pct = |r: f64| 100.0 * (r - 1.0);
    println!(
        "{name}: {} particles, {} steps, {frames} frames, file {:.2} MB, {repeats} repeats, \
         load average {load_before} -> {}\n  \
         wall: median plain {:.2} ms, logged {:.2} ms: {:+.1} %; median of paired ratios {:+.1} %; \
         best {:.2} ms, {:.2} ms: {:+.1} %\n  \
         cpu:  mean plain {:.2} ms, logged {:.2} ms: {:+.1} %  ({:.2} us of CPU per frame)",
        scene.len(),
        (settings.t_end / settings.dt.unwrap_or(f64::NAN)).round(),
        size as f64 / 1e6,
        load_average(),
        1e3 * p,
        1e3 * l,
        pct(l / p),
        pct(paired),
        1e3 * best.0,
        1e3 * best.1,
        pct(best.1 / best.0),
        1e3 * pc,
        1e3 * lc,
        pct(lc / pc),
        1e6 * (lc - pc) / frames as f64,
    );
    best
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let repeats: usize = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .map(|s| s.parse().expect("REPEATS is a number"))
        .unwrap_or(5);
    // `--paper`, `--bed` (a frame every 40 steps) and `--stress` (every 10) pick cases; none
    // runs them all.
    let flags = ["--paper", "--bed", "--stress"];
    let picked = |flag: &str| {
        args.iter().all(|a| !flags.contains(&a.as_str())) || args.iter().any(|a| a == flag)
    };

    let paper = Scene::paper();
    let settings = RunSettings {
        record_every: 25,
        ..paper.run.clone()
    };
    // A paper run takes milliseconds: many repeats, so that CPU time (clock ticks) resolves.
    if picked("--paper") {
        case("paper, 1000 frames", &paper, &settings, 40 * repeats);
    }

    let bed = FccBed {
        cells: [20, 20, 20],
        ..FccBed::default()
    }
    .build()
    .unwrap();
    let dt = thermodem::auto_dt(&bed);
    for (record_every, flag) in [(40, "--bed"), (10, "--stress")] {
        if !picked(flag) {
            continue;
        }
        let settings = RunSettings {
            stepper: StepperKind::Verlet,
            dt: Some(dt),
            t_end: 100.0 * record_every as f64 * dt,
            record_every,
            energy_tolerance: None,
            ..RunSettings::default()
        };
        let name = format!("fcc bed 20^3 cells, 100 frames, a frame every {record_every} steps");
        case(&name, &bed, &settings, repeats);
    }
}
