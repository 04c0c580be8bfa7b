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
//!
//! ```text
//! cargo run --release --example paper_timing -- --events RTOL [REPEATS]
//! ```
//!
//! The event-driven run of the paper's scene with DOP853 at `rtol = RTOL` (events on, the
//! scene's own frames), into a `Recorder`: the median of REPEATS (default 2000) calls, and the
//! right-hand-side evaluations and steps of one. What `valgrind --tool=callgrind` is pointed
//! at to count the instructions of an event-driven call.
//!
//! ```text
//! cargo run --release --example paper_timing -- --one-step [REPEATS]
//! ```
//!
//! The fixed cost of a call from Rust, in parts: one RK4 step of the paper's scene
//! (`dt = t_end = 1 ns`), the median of REPEATS (default 20 000) of each of: the model's
//! set-up (`Model::new`), the run into a `NoObserver`, and into a `Recorder` (the frames
//! `td.simulate` returns). One JSON line of medians in seconds.

use std::time::Instant;
use thermodem::model::Model;
use thermodem::{simulate, NoObserver, Recorder, Scene};

/// The median of `repeats` timed calls of `f` after `repeats / 10` untimed ones.
fn median_of(repeats: usize, mut f: impl FnMut()) -> f64 {
    for _ in 0..repeats / 10 {
        f();
    }
    let mut t: Vec<f64> = (0..repeats)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// `--one-step`: the parts of a one-step call.
fn one_step(repeats: usize) {
    let scene = Scene::paper();
    let settings = thermodem::RunSettings {
        dt: Some(1e-9),
        t_end: 1e-9,
        ..scene.run.clone()
    };
    let model = median_of(repeats, || {
        std::hint::black_box(Model::new(&scene));
    });
    let bare = median_of(repeats, || {
        let s = simulate(&scene, &settings, &mut NoObserver).expect("paper step");
        std::hint::black_box(s);
    });
    let recorded = median_of(repeats, || {
        let mut rec = Recorder::default();
        let s = simulate(&scene, &settings, &mut rec).expect("paper step");
        std::hint::black_box((s, rec));
    });
    println!(
        "{{\"repeats\": {repeats}, \"model_new_s\": {model:e}, \"simulate_no_observer_s\": {bare:e}, \"simulate_recorder_s\": {recorded:e}}}"
    );
}

/// `--events RTOL`: one DOP853 call with events at `rtol`.
fn events(rtol: f64, repeats: usize) {
    let scene = Scene::paper();
    let settings = thermodem::RunSettings {
        stepper: thermodem::StepperKind::Dop853,
        dt: None,
        events: true,
        rtol: Some(rtol),
        ..scene.run.clone()
    };
    let mut summary = None;
    let median = median_of(repeats, || {
        let mut rec = Recorder::default();
        let s = simulate(&scene, &settings, &mut rec).expect("paper run with events");
        summary = Some(std::hint::black_box(s));
    });
    let s = summary.expect("at least one call");
    println!(
        "{{\"repeats\": {repeats}, \"rtol\": {rtol:e}, \"median_s\": {median:e}, \"evaluations\": {}, \"steps\": {}}}",
        s.evaluations, s.steps
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(k) = args.iter().position(|a| a == "--events") {
        let rtol = args.get(k + 1).and_then(|a| a.parse().ok()).unwrap_or(1e-9);
        let repeats = args.get(k + 2).and_then(|a| a.parse().ok()).unwrap_or(2000);
        events(rtol, repeats);
        return;
    }
    if std::env::args().any(|a| a == "--one-step") {
        let repeats = std::env::args()
            .nth(2)
            .and_then(|a| a.parse().ok())
            .unwrap_or(20_000);
        one_step(repeats);
        return;
    }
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
