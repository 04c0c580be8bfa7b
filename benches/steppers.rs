//! Per-step cost of each stepper on the paper's two spheres in contact.
use criterion::{criterion_group, criterion_main, Criterion};
use thermodem::{simulate, NoObserver, RunSettings, Scene, StepperKind};

fn paper_contact(c: &mut Criterion) {
    let scene = Scene::paper();
    let mut g = c.benchmark_group("paper_1000_steps_in_contact");
    for kind in StepperKind::ALL {
        // 1000 steps of 1 ns starting 1 μs into contact: the work of the paper's run.
        let settings = RunSettings {
            stepper: kind,
            dt: Some(1e-9),
            t_end: 12e-6,
            record_every: u64::MAX,
            ..RunSettings::default()
        };
        g.bench_function(kind.name(), |b| {
            b.iter(|| simulate(&scene, &settings, &mut NoObserver).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, paper_contact);
criterion_main!(benches);
