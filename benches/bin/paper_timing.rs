//! Wall time of the paper's whole run from Rust: `Scene::paper()` with its own settings
//! (RK4, dt = 1 ns, 25 μs, a frame every 10 steps) recorded in memory by a [`Recorder`], the
//! same work that `td.simulate(td.Scene.paper())` does from Python.
//!
//! ```text
//! cargo run --release --example paper_timing -- [REPEATS] [--all]
//! ```
//!
//! Prints one JSON line: `{"repeats": R, "median_s": ..., "min_s": ..., "frames": ...}`, plus
//! `"times_s": [...]` with `--all`. `benches/python_overhead.py` compares it with the same run
//! from Python.

use std::time::Instant;
use thermodem::{simulate, Recorder, Scene};

fn main() {
    let all = std::env::args().any(|a| a == "--all");
    let repeats: usize = match std::env::args().nth(1).filter(|a| a != "--all") {
        None => 21,
        Some(a) => match a.parse() {
            Ok(n) if n > 0 => n,
            _ => {
                eprintln!("paper_timing: REPEATS must be a positive integer, got {a:?}");
                std::process::exit(2);
            }
        },
    };
    let scene = Scene::paper();
    let mut times = Vec::with_capacity(repeats);
    let mut frames = 0;
    // One untimed warm-up run (page faults, CPU frequency), as the Python side does.
    for k in 0..=repeats {
        let t0 = Instant::now();
        let mut rec = Recorder::default();
        let summary = match simulate(&scene, &scene.run, &mut rec) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("paper_timing: {e}");
                std::process::exit(1);
            }
        };
        let dt = t0.elapsed().as_secs_f64();
        std::hint::black_box((&summary, &rec));
        frames = rec.frames();
        if k > 0 {
            times.push(dt);
        }
    }
    let listed = if all {
        let t: Vec<String> = times.iter().map(|t| format!("{t:e}")).collect();
        format!(", \"times_s\": [{}]", t.join(", "))
    } else {
        String::new()
    };
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    println!(
        "{{\"repeats\": {repeats}, \"median_s\": {median:e}, \"min_s\": {:e}, \"frames\": {frames}{listed}}}",
        times[0]
    );
}
