//! Cost per particle-step of velocity Verlet on a pre-compressed fcc bed in a box, for
//! N = 10³ … 10⁶ (O(N), within 1.5× across the range), and the brute-force /
//! cell-list crossover that sets `neighbours::BRUTE_FORCE_BELOW`.
//!
//! ```text
//! cargo bench --bench scaling                 # everything
//! cargo bench --bench scaling -- fcc_bed      # the scaling series only
//! cargo bench --bench scaling -- crossover    # brute force against the cell list
//! python3 benches/scaling_table.py            # the table, from target/criterion
//! ```
//!
//! Each measurement is one `Verlet::step` of a prepared model (one thread; setup excluded),
//! so it is the engine's cost: the neighbour update, the four passes and the kicks. Criterion
//! reports it as elements (particles) per second; `scaling_table.py` turns that into ns per
//! particle-step.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::time::Duration;
use thermodem::model::{Eval, Model};
use thermodem::neighbours::{BruteForce, CellList, NeighbourSearch};
use thermodem::scenes::{FccBed, GranularGas};
use thermodem::state::State;
use thermodem::stepper::{Stepper, Verlet};
use thermodem::Scene;

/// A model of `scene` with `search`, one thread, evaluated at t = 0 and numbered as its slots
/// (as `simulate` numbers them, `Model::relabel`), and its Verlet stepper.
fn prepared(scene: &Scene, search: Box<dyn NeighbourSearch>) -> (Model, State, Eval, Verlet) {
    let mut model = Model::with_search(scene, search);
    model.set_threads(Some(1)).unwrap();
    let mut st = State::from_scene(scene, &model.props);
    let mut ev = Eval::new(&model.props);
    model
        .evaluate(
            &st.position,
            &st.momentum,
            &st.internal_energy,
            0.0,
            false,
            &mut ev,
        )
        .unwrap();
    if let Some(order) = model.relabel() {
        st.permute(&order);
        ev.permute(&order);
    }
    let v = Verlet::new(&model);
    (model, st, ev, v)
}

fn step_bench(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    id: BenchmarkId,
    scene: &Scene,
    search: Box<dyn NeighbourSearch>,
) {
    let dt = thermodem::auto_dt(scene);
    let (mut model, mut st, mut ev, mut v) = prepared(scene, search);
    let mut t = 0.0;
    c.throughput(Throughput::Elements(scene.len() as u64));
    c.bench_function(id, |b| {
        b.iter(|| {
            v.step(&mut model, &mut st, &mut ev, t, dt).unwrap();
            // What the run loop does after each step (a no-op unless the lists were rebuilt).
            if let Some(order) = model.relabel() {
                st.permute(&order);
                ev.permute(&order);
                v.relabel(&order);
            }
            t += dt;
        })
    });
}

/// fcc cells giving 10³, 10⁴, 10⁵ and 10⁶ spheres (4 per cell).
const SIZES: [(usize, [usize; 3]); 4] = [
    (1_000, [5, 5, 10]),
    (10_000, [10, 10, 25]),
    (100_000, [25, 25, 40]),
    (1_000_000, [50, 50, 100]),
];

fn fcc_bed(c: &mut Criterion) {
    let mut g = c.benchmark_group("fcc_bed_verlet");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    for (n, cells) in SIZES {
        let scene = FccBed {
            cells,
            ..Default::default()
        }
        .build()
        .unwrap();
        assert_eq!(scene.len(), n);
        let search = Box::new(CellList::for_radii(scene.radii()));
        step_bench(&mut g, BenchmarkId::from_parameter(n), &scene, search);
    }
    g.finish();
}

fn crossover(c: &mut Criterion) {
    let mut g = c.benchmark_group("crossover");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    // A dilute gas (10 % solid, moving) and a dense bed (every neighbour in contact).
    for n in [2usize, 4, 8, 16, 32, 64, 128] {
        let gas = GranularGas {
            n,
            volume_fraction: 0.1,
            ..Default::default()
        }
        .build()
        .unwrap();
        step_bench(
            &mut g,
            BenchmarkId::new("gas/brute-force", n),
            &gas,
            Box::new(BruteForce::default()),
        );
        step_bench(
            &mut g,
            BenchmarkId::new("gas/cell-list", n),
            &gas,
            Box::new(CellList::for_radii(gas.radii())),
        );
    }
    for cells in [
        [1, 1, 2],
        [2, 2, 1],
        [2, 2, 2],
        [3, 2, 2],
        [3, 3, 2],
        [3, 3, 3],
    ] {
        let bed = FccBed {
            cells,
            ..Default::default()
        }
        .build()
        .unwrap();
        let n = bed.len();
        step_bench(
            &mut g,
            BenchmarkId::new("bed/brute-force", n),
            &bed,
            Box::new(BruteForce::default()),
        );
        step_bench(
            &mut g,
            BenchmarkId::new("bed/cell-list", n),
            &bed,
            Box::new(CellList::for_radii(bed.radii())),
        );
    }
    g.finish();
}

criterion_group!(benches, fcc_bed, crossover);
criterion_main!(benches);
