//! Per-step cost of each stepper at a fixed dt, on 2, 100 and 10⁴ particles in contact.
//!
//! ```text
//! cargo bench --bench steppers                 # everything, a few minutes
//! cargo bench --bench steppers -- 'per_step/100/'   # one size
//! ```
//!
//! Scenes (all in contact for the whole measured stretch):
//! * 2: the paper's spheres (r = 2 cm, 4340 steel) starting 1e-4 of a diameter into contact,
//!   closing at 500 m/s, dt = 1 ns; 4000 steps (4 μs of the 4.4 μs contact) per run;
//! * 100 and 10⁴: `scenes::fcc_bed` (r = 1 mm, 10⁻⁴ overlap, walls: 12 contacts per interior
//!   sphere), cells 5×5×1 and 25×10×10, dt = `auto_dt` (t_c/2000), 200 and 10 steps per run.
//!
//! One criterion iteration is one step: `iter_custom` runs as many fresh runs of at most the
//! steps above as the iteration count needs, and times each from its first frame (after the
//! setup and the initial evaluation) to its last (after the last step), so scene building,
//! the model's setup and the neighbour-list build are not counted but list rebuilds during
//! the run are. Fixed-step runs (`events = false`) use the model's automatic neighbour search
//! (brute force for 2, the cell list otherwise); event-driven runs (`rk4+events`,
//! `verlet+events`, `yoshida4+events`, `dopri5`, `dop853`, all at the same fixed dt) share
//! one step size across the scene (`docs/MODEL.md` §Events) and are benched on 2 and 100
//! particles only. One thread
//! (`threads = 1`), so figures are per core. Throughput is in particles per second, i.e.
//! the inverse of the cost per particle-step.
//!
//! `THERMODEM_BENCH_CLOCK=cpu` times the process's CPU time (`CLOCK_PROCESS_CPUTIME_ID`,
//! Linux) instead of the wall clock: on a machine shared with other work it is the better
//! estimate of what the steps cost. The default is the wall clock.
use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use std::time::{Duration, Instant};
use thermodem::scenes::FccBed;
use thermodem::{
    auto_dt, simulate, Frame, Material, Observer, Result, RunSettings, Scene, StepperKind,
};

/// What is timed: the wall clock, or the process's CPU time.
#[derive(Clone, Copy, PartialEq)]
enum Timer {
    Wall,
    Cpu,
}

impl Timer {
    fn from_env() -> Timer {
        match std::env::var("THERMODEM_BENCH_CLOCK").as_deref() {
            Ok("cpu") if cpu_time().is_some() => Timer::Cpu,
            Ok("cpu") => panic!("THERMODEM_BENCH_CLOCK=cpu: no process CPU clock here"),
            Ok("wall") | Err(_) => Timer::Wall,
            Ok(other) => panic!("THERMODEM_BENCH_CLOCK={other}: expected wall or cpu"),
        }
    }
}

/// CPU time of this process (all threads), from `clock_gettime(CLOCK_PROCESS_CPUTIME_ID)`.
#[cfg(all(target_os = "linux", target_pointer_width = "64"))]
fn cpu_time() -> Option<Duration> {
    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
    }
    const CLOCK_PROCESS_CPUTIME_ID: i32 = 2;
    let mut ts = Timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec of the platform's layout (64-bit Linux).
    let rc = unsafe { clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    (rc == 0).then(|| Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32))
}

#[cfg(not(all(target_os = "linux", target_pointer_width = "64")))]
fn cpu_time() -> Option<Duration> {
    None
}

/// Notes the clock at the first and the last frame.
struct Clock {
    timer: Timer,
    origin: Instant,
    first: Option<Duration>,
    last: Option<Duration>,
}

impl Clock {
    fn new(timer: Timer) -> Clock {
        Clock {
            timer,
            origin: Instant::now(),
            first: None,
            last: None,
        }
    }
    fn elapsed(&self) -> Duration {
        self.last.unwrap() - self.first.unwrap()
    }
}

impl Observer for Clock {
    fn frame(&mut self, _frame: &Frame<'_>) -> Result<()> {
        let now = match self.timer {
            Timer::Wall => self.origin.elapsed(),
            Timer::Cpu => cpu_time().unwrap(),
        };
        self.first.get_or_insert(now);
        self.last = Some(now);
        Ok(())
    }
}

/// Two of the paper's spheres 1e-4 of a diameter into contact, closing at 500 m/s.
fn pair_in_contact() -> Scene {
    let steel = Material::steel_4340();
    let r = 0.02;
    let x = r * (1.0 - 1e-4);
    let mut s = Scene::new();
    s.add_particle([-x, 0.0, 0.0], [250.0, 0.0, 0.0], r, &steel, 298.15)
        .unwrap();
    s.add_particle([x, 0.0, 0.0], [-250.0, 0.0, 0.0], r, &steel, 298.15)
        .unwrap();
    s.allow_initial_overlap = true;
    s
}

fn bed(cells: [usize; 3]) -> Scene {
    FccBed {
        cells,
        ..FccBed::default()
    }
    .build()
    .unwrap()
}

/// The benched configurations: (label, stepper, events).
const CONFIGS: [(&str, StepperKind, bool); 8] = [
    ("rk4", StepperKind::Rk4, false),
    ("verlet", StepperKind::Verlet, false),
    ("yoshida4", StepperKind::Yoshida4, false),
    ("rk4+events", StepperKind::Rk4, true),
    ("verlet+events", StepperKind::Verlet, true),
    ("yoshida4+events", StepperKind::Yoshida4, true),
    ("dopri5", StepperKind::Dopri5, true),
    ("dop853", StepperKind::Dop853, true),
];

/// Time of `steps` steps (summed over fresh runs of at most `per_run` steps).
fn time_steps(
    timer: Timer,
    scene: &Scene,
    base: &RunSettings,
    dt: f64,
    per_run: u64,
    steps: u64,
) -> Duration {
    let mut total = Duration::ZERO;
    let mut left = steps;
    while left > 0 {
        let k = left.min(per_run);
        let settings = RunSettings {
            t_end: dt * k as f64,
            ..base.clone()
        };
        let mut clock = Clock::new(timer);
        let s = simulate(scene, &settings, &mut clock).expect("bench run");
        assert!(
            s.steps >= k && s.steps <= k + 1,
            "{} steps for {k}",
            s.steps
        );
        total += clock.elapsed();
        left -= k;
    }
    total
}

fn per_step(c: &mut Criterion) {
    let timer = Timer::from_env();
    let sizes: [(&str, Scene, u64, f64); 3] = [
        ("2", pair_in_contact(), 4000, 0.5),
        ("100", bed([5, 5, 1]), 200, 1.0),
        ("10000", bed([25, 10, 10]), 10, 2.0),
    ];
    for (name, scene, per_run, secs) in &sizes {
        let n = scene.len();
        let dt = if n == 2 { 1e-9 } else { auto_dt(scene) };
        let mut g = c.benchmark_group(format!("per_step/{name}"));
        g.throughput(Throughput::Elements(n as u64));
        g.sample_size(if n > 1000 { 10 } else { 20 });
        g.warm_up_time(Duration::from_millis(if n > 1000 { 500 } else { 200 }));
        g.measurement_time(Duration::from_secs_f64(*secs));
        g.sampling_mode(SamplingMode::Flat);
        for (label, stepper, events) in CONFIGS {
            if events && n > 1000 {
                continue; // one step size for the whole scene: see the module comment
            }
            let base = RunSettings {
                stepper,
                events,
                dt: Some(dt),
                record_every: u64::MAX,
                energy_tolerance: None,
                threads: Some(1),
                ..RunSettings::default()
            };
            g.bench_function(label, |b| {
                b.iter_custom(|iters| time_steps(timer, scene, &base, dt, *per_run, iters))
            });
        }
        g.finish();
    }
}

criterion_group!(benches, per_step);
criterion_main!(benches);
