//! Many particles ("Must show"): conservation on a 10⁴-sphere projectile impact,
//! independence of particle order and thread count, Newton's cradle, memory per particle and
//! the initial-overlap check through the neighbour lists.
//!
//! Run with `-- --nocapture` to see the measured numbers quoted in `docs/PERFORMANCE.md`.

use nalgebra::Vector3;
use thermodem::model::Model;
use thermodem::neighbours::{BruteForce, CellList, NeighbourLists, NeighbourSearch};
use thermodem::run::{Frame, Observer};
use thermodem::scenes::{Chain, FccBed, GranularGas, ProjectileIntoBed};
use thermodem::{
    simulate, simulate_with, Error, Material, NoObserver, Recorder, RunSettings, Scene, StepperKind,
};

fn settings(stepper: StepperKind, dt: f64, steps: u64, threads: Option<usize>) -> RunSettings {
    RunSettings {
        stepper,
        dt: Some(dt),
        t_end: dt * steps as f64,
        record_every: u64::MAX,
        energy_tolerance: None,
        threads,
        ..RunSettings::default()
    }
}

/// Positions, velocities and internal energies of the last recorded frame, as raw bits.
fn final_bits(rec: &Recorder) -> (Vec<u64>, Vec<u64>, Vec<u64>) {
    let n = rec.n;
    let t = rec.frames() - 1;
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    (
        bits(&rec.position[t * 3 * n..(t + 1) * 3 * n]),
        bits(&rec.velocity[t * 3 * n..(t + 1) * 3 * n]),
        bits(&rec.internal_energy[t * n..(t + 1) * n]),
    )
}

fn sci(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.3e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

// ---------------------------------------------------------------------------------------
// Conservation on a 10⁴-sphere impact
// ---------------------------------------------------------------------------------------

/// 10 192 spheres of 1 mm in a free-floating fcc bed (no walls, so momentum is conserved),
/// hit by a 3 mm sphere at 750 m/s.
fn impact_10k() -> Scene {
    ProjectileIntoBed {
        walls: false,
        ..Default::default()
    }
    .build()
    .unwrap()
}

#[test]
fn impact_of_ten_thousand_spheres_conserves_momentum_to_round_off() {
    let scene = impact_10k();
    assert!(scene.len() >= 10_000);
    let dt = thermodem::auto_dt(&scene);
    // 600 steps: the projectile is in contact from the first steps, compresses its target
    // and the spheres under it (tens of GPa) and the front reaches the third layer.
    for stepper in [StepperKind::Verlet, StepperKind::Rk4] {
        let s = simulate(&scene, &settings(stepper, dt, 600, None), &mut NoObserver).unwrap();
        println!(
            "{stepper}: max |ΔΣp|/Σ|p0| = {:.2e}, max |ΔE|/E0 = {:.2e}, peak P = {:.1} GPa, max ΔT = {:.0} K, {}",
            s.max_momentum_error,
            s.max_energy_error,
            s.peak_pressure / 1e9,
            s.max_temperature_rise,
            s.neighbour_search
        );
        assert_eq!(s.neighbour_search, "cell-list");
        assert!(
            s.peak_pressure > 1e10,
            "the impact must be violent: {}",
            s.peak_pressure
        );
        // Each pair force is computed bitwise antisymmetrically (model.rs), so Σ F is zero
        // up to the rounding of the per-particle sums: of order 1e-16 of Σ|F| per step,
        // accumulating like a random walk over 600 steps. 1e-13 is ~500 ulps.
        assert!(
            s.max_momentum_error < 1e-13,
            "{stepper}: momentum error {:e}",
            s.max_momentum_error
        );
    }
}

/// Checks at every step that no particle gains or loses a contact: the right-hand side is
/// then smooth and a fixed-step method shows its order.
struct SameContacts {
    initial: Option<Vec<u32>>,
    changed: usize,
}

impl Observer for SameContacts {
    fn frame(&mut self, f: &Frame<'_>) -> thermodem::Result<()> {
        match &self.initial {
            None => self.initial = Some(f.eval.contacts.clone()),
            Some(c) => {
                if *c != f.eval.contacts {
                    self.changed += 1;
                }
            }
        }
        Ok(())
    }
}

/// The 10⁴ bed pre-compressed (every nearest-neighbour pair in contact, 0.6 GPa) with the
/// projectile already pressed into its target: over the window below no contact opens or
/// closes (checked), so the energy error must shrink with the stepper's order.
fn precompressed_impact_10k() -> Scene {
    let p = ProjectileIntoBed {
        walls: false,
        ..Default::default()
    };
    let bed = FccBed {
        cells: p.bed_cells,
        radius: p.radius,
        overlap: 1e-4,
        walls: false,
        ..Default::default()
    };
    let mut s = bed.build().unwrap();
    let top = s.positions().iter().map(|x| x.z).fold(f64::MIN, f64::max);
    let centre = s.positions().iter().fold(Vector3::zeros(), |a, x| a + x) / s.len() as f64;
    let target = *s
        .positions()
        .iter()
        .filter(|x| x.z == top)
        .min_by(|a, b| {
            (a.xy() - centre.xy())
                .norm()
                .total_cmp(&(b.xy() - centre.xy()).norm())
        })
        .unwrap();
    let z = target.z + (p.radius + p.projectile_radius) * (1.0 - 1e-3);
    s.add_particle(
        [target.x, target.y, z],
        [0.0, 0.0, -p.speed],
        p.projectile_radius,
        &p.projectile_material,
        298.15,
    )
    .unwrap();
    s
}

#[test]
fn impact_energy_error_has_the_steppers_order_while_contacts_persist() {
    let scene = precompressed_impact_10k();
    assert!(scene.len() > 10_000);
    let dt0 = thermodem::auto_dt(&scene);
    let window = 160.0 * dt0;
    // Yoshida4 reaches the ~1e-12 floor of the isentrope quadrature and round-off at dt0, so
    // it is measured at larger steps.
    for (stepper, order, dt_max) in [
        (StepperKind::Verlet, 2.0, 2.0 * dt0),
        (StepperKind::Yoshida4, 4.0, 16.0 * dt0),
    ] {
        let mut errs = Vec::new();
        for k in 0..3 {
            let dt = dt_max / 2f64.powi(k);
            let steps = (window / dt).round() as u64;
            let mut obs = SameContacts {
                initial: None,
                changed: 0,
            };
            let mut set = settings(stepper, dt, steps, None);
            set.record_every = 1;
            let s = simulate(&scene, &set, &mut obs).unwrap();
            assert_eq!(obs.changed, 0, "{stepper}: the contact topology changed");
            errs.push(s.max_energy_error);
        }
        let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        println!(
            "{stepper}: max |ΔE|/E0 {}, observed orders {orders:.2?}",
            sci(&errs)
        );
        for o in &orders {
            assert!(
                (o - order).abs() < 0.3,
                "{stepper}: observed order {o:.2}, expected {order} (errors {errs:?})"
            );
        }
    }
}

/// The same impact without pre-compression, where contacts keep opening and closing under
/// pressure: a fixed step steps over the force jumps that `docs/MODEL.md` describes, so the
/// energy error no longer follows the stepper's order, though it stays small and falls with
/// dt. Reported, and bounded, not claimed to be of order 2.
#[test]
fn impact_energy_error_with_opening_contacts_is_reported() {
    let scene = impact_10k();
    let dt0 = thermodem::auto_dt(&scene);
    let mut errs = Vec::new();
    for k in 0..3 {
        let dt = 4.0 * dt0 / 2f64.powi(k);
        let steps = (2000.0 * dt0 / dt).round() as u64;
        let s = simulate(
            &scene,
            &settings(StepperKind::Verlet, dt, steps, None),
            &mut NoObserver,
        )
        .unwrap();
        errs.push(s.max_energy_error);
    }
    println!("verlet with contact events: max |ΔE|/E0 {}", sci(&errs));
    assert!(errs.iter().all(|&e| e < 1e-3));
    assert!(errs[2] < errs[0]);
}

// ---------------------------------------------------------------------------------------
// Independence of thread count and particle order
// ---------------------------------------------------------------------------------------

/// An impact into a walled bed of 2 048 + 1 spheres (above the parallel threshold), with a
/// skin so thin that the lists are rebuilt every few steps.
fn threaded_case() -> (Scene, f64) {
    let scene = ProjectileIntoBed {
        bed_cells: [8, 8, 8],
        speed: 1000.0,
        ..Default::default()
    }
    .build()
    .unwrap();
    assert!(scene.len() >= thermodem::model::PARALLEL_MIN_PARTICLES);
    let dt = thermodem::auto_dt(&scene);
    (scene, dt)
}

fn run_rec(scene: &Scene, set: &RunSettings, skin: Option<f64>) -> (Recorder, u64) {
    let mut rec = Recorder::default();
    let model = match skin {
        Some(s) => Model::with_search(scene, Box::new(CellList::new(s))),
        None => Model::new(scene),
    };
    let s = simulate_with(scene, set, model, &mut rec).unwrap();
    assert!(s.peak_pressure > 0.0);
    (rec, s.steps)
}

#[test]
fn results_are_bitwise_identical_for_any_thread_count() {
    let (scene, dt) = threaded_case();
    let skin = 1e-3 * scene.radii()[0];
    for stepper in [StepperKind::Verlet, StepperKind::Rk4] {
        let one = final_bits(&run_rec(&scene, &settings(stepper, dt, 150, Some(1)), Some(skin)).0);
        // More threads than cores is fine: the split, not the hardware, is what could matter.
        for t in [2, 3] {
            let many =
                final_bits(&run_rec(&scene, &settings(stepper, dt, 150, Some(t)), Some(skin)).0);
            assert!(one == many, "{stepper}: {t} threads differ from 1");
        }
    }
}

/// The vector copies of the pair rows and the isentrope pass (AVX2, where the CPU has it)
/// and the copies for any CPU give the same trajectory, bit for bit: a 1000 m/s impact into
/// a walled bed (unequal radii, contacts opening and closing, lists rebuilt every few steps),
/// and a pre-compressed walled bed stirred with random velocities of up to 10 m/s (every row
/// full, 12 contacts in the interior, no two alike: the order of each row's sum matters).
#[test]
fn vector_and_scalar_copies_give_the_same_trajectory() {
    #[cfg(target_arch = "x86_64")]
    let vector = std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    let vector = false;
    if !vector || std::env::var("THERMODEM_SIMD").is_ok() {
        eprintln!("no vector copy in use here: this compares the scalar copies with themselves");
    }
    let (impact, dt_impact) = threaded_case();
    let still = FccBed {
        cells: [8, 8, 8],
        ..Default::default()
    }
    .build()
    .unwrap();
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    let mut uniform = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        20.0 * ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
    };
    let mut bed = Scene::new();
    bed.allow_initial_overlap = still.allow_initial_overlap;
    for i in 0..still.len() {
        let m = &still.materials()[still.material_indices()[i] as usize];
        let v = [uniform(), uniform(), uniform()];
        bed.add_particle(still.positions()[i].into(), v, still.radii()[i], m, 298.15)
            .unwrap();
    }
    for w in still.walls() {
        bed.add_wall(w.point.into(), w.normal.into_inner().into())
            .unwrap();
    }
    let dt_bed = thermodem::auto_dt(&bed);
    for (scene, dt) in [(&impact, dt_impact), (&bed, dt_bed)] {
        let skin = 1e-3 * scene.radii()[0];
        for stepper in [StepperKind::Verlet, StepperKind::Yoshida4] {
            let set = settings(stepper, dt, 150, Some(1));
            let fast = final_bits(&run_rec(scene, &set, Some(skin)).0);
            let mut model = Model::with_search(scene, Box::new(CellList::new(skin)));
            model.use_scalar_copies();
            let mut rec = Recorder::default();
            simulate_with(scene, &set, model, &mut rec).unwrap();
            assert!(fast == final_bits(&rec), "{stepper}: the copies differ");
        }
    }
}

#[test]
fn lists_are_rebuilt_during_the_threaded_run() {
    let (scene, dt) = threaded_case();
    let skin = 1e-3 * scene.radii()[0];
    let mut model = Model::with_search(&scene, Box::new(CellList::new(skin)));
    model.set_threads(Some(2)).unwrap();
    let props = model.props.clone();
    let mut st = thermodem::state::State::from_scene(&scene, &props);
    let mut ev = thermodem::model::Eval::new(&props);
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
    use thermodem::stepper::{Stepper, Verlet};
    let mut v = Verlet::new(&model);
    for k in 0..150 {
        v.step(&mut model, &mut st, &mut ev, k as f64 * dt, dt)
            .unwrap();
    }
    let builds = model.search().builds();
    println!("list builds in 150 steps: {builds}");
    assert!(builds > 5, "only {builds} builds");
}

/// `scene` with its particles added in the order `perm` (new particle k is old `perm[k]`).
fn permuted(scene: &Scene, perm: &[usize]) -> Scene {
    let mut s = Scene::new();
    s.allow_initial_overlap = scene.allow_initial_overlap;
    s.run = scene.run.clone();
    for &i in perm {
        let m = &scene.materials()[scene.material_indices()[i] as usize];
        s.add_particle(
            scene.positions()[i].into(),
            scene.velocities()[i].into(),
            scene.radii()[i],
            m,
            scene.temperatures()[i],
        )
        .unwrap();
    }
    for w in scene.walls() {
        s.add_wall(w.point.into(), w.normal.into_inner().into())
            .unwrap();
    }
    s
}

/// A deterministic shuffle (Fisher–Yates on a linear congruential generator).
fn shuffle(n: usize, seed: u64) -> Vec<usize> {
    let mut p: Vec<usize> = (0..n).collect();
    let mut s = seed;
    for i in (1..n).rev() {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        p.swap(i, ((s >> 33) as usize) % (i + 1));
    }
    p
}

/// Final state of `scene` run with `set`, per particle of the *original* order.
fn run_in_order(
    scene: &Scene,
    perm: &[usize],
    set: &RunSettings,
) -> (Vec<u64>, Vec<u64>, Vec<u64>) {
    let sp = permuted(scene, perm);
    let mut rec = Recorder::default();
    simulate(&sp, set, &mut rec).unwrap();
    let (x, v, u) = final_bits(&rec);
    let n = perm.len();
    let (mut xo, mut vo, mut uo) = (vec![0; 3 * n], vec![0; 3 * n], vec![0; n]);
    for (k, &i) in perm.iter().enumerate() {
        xo[3 * i..3 * i + 3].copy_from_slice(&x[3 * k..3 * k + 3]);
        vo[3 * i..3 * i + 3].copy_from_slice(&v[3 * k..3 * k + 3]);
        uo[i] = u[k];
    }
    (xo, vo, uo)
}

/// The symplectic run loop steps with the particles numbered as the neighbour search's slots
/// (`Model::relabel`), but reports in the scene's numbering: the frames, the summary's final
/// velocities and the particle an error names.
#[test]
fn relabelled_runs_report_in_the_scenes_numbering() {
    // A dilute gas in free flight, generated in random order (not cell order).
    let gas = GranularGas {
        n: 3000,
        volume_fraction: 0.02,
        ..Default::default()
    }
    .build()
    .unwrap();
    let n = gas.len();
    let mut model = Model::new(&gas);
    let mut st = thermodem::state::State::from_scene(&gas, &model.props);
    let mut ev = thermodem::model::Eval::new(&model.props);
    let (x, p, u) = (&st.position, &st.momentum, &st.internal_energy);
    model.evaluate(x, p, u, 0.0, false, &mut ev).unwrap();
    let order = model.relabel().expect("the gas is not in cell order");
    st.permute(&order);
    assert!(
        order
            .iter()
            .enumerate()
            .filter(|&(k, &i)| k != i as usize)
            .count()
            > n / 2
    );
    let dt = thermodem::auto_dt(&gas);
    let mut set = settings(StepperKind::Verlet, dt, 10, None);
    set.record_every = 5;
    let mut rec = Recorder::default();
    let sum = simulate(&gas, &set, &mut rec).unwrap();
    assert!(
        sum.contact_start.is_none(),
        "the gas must stay in free flight"
    );
    let props = thermodem::state::Properties::from_scene(&gas);
    let t = rec.frames() - 1;
    for i in 0..n {
        // Free flight: p = m v stays as it is, and v = p (1/m) is reported.
        let v = gas.velocities()[i] * props.mass[i] * props.inv_mass[i];
        assert_eq!(sum.final_velocities[i], <[f64; 3]>::from(v), "particle {i}");
        assert_eq!(
            rec.velocity[3 * (t * n + i)..3 * (t * n + i) + 3],
            sum.final_velocities[i]
        );
        let x0 = gas.positions()[i];
        assert_eq!(
            rec.position[3 * i..3 * i + 3],
            [x0.x, x0.y, x0.z],
            "frame 0, particle {i}"
        );
    }
    // The renumbered model no longer matches the scene's numbering: simulate_with says so
    // rather than pairing the scene's state with permuted constants.
    match simulate_with(&gas, &set, model, &mut NoObserver) {
        Err(Error::Invalid { field, .. }) => assert_eq!(field, "model"),
        other => panic!(
            "expected an invalid model, got {:?}",
            other.map(|s| s.steps)
        ),
    }
    let other = Model::new(&Scene::paper());
    match simulate_with(&gas, &set, other, &mut NoObserver) {
        Err(Error::Invalid { field, reason, .. }) => {
            assert_eq!(field, "model");
            assert!(reason.contains("another scene"), "{reason}");
        }
        other => panic!(
            "expected an invalid model, got {:?}",
            other.map(|s| s.steps)
        ),
    }
    // One sphere far too fast for the step: the error names it by its scene index.
    let fast = order[n / 2] as usize;
    let mut s = Scene::new();
    for i in 0..n {
        let m = &gas.materials()[gas.material_indices()[i] as usize];
        let v = if i == fast {
            [1e4, 0.0, 0.0]
        } else {
            gas.velocities()[i].into()
        };
        s.add_particle(gas.positions()[i].into(), v, gas.radii()[i], m, 300.0)
            .unwrap();
    }
    let e = simulate(
        &s,
        &settings(StepperKind::Verlet, 1e-6, 10, None),
        &mut NoObserver,
    )
    .unwrap_err();
    match e {
        Error::StepTooLong { particle, .. } => assert_eq!(particle, fast, "{e}"),
        e => panic!("expected StepTooLong, got {e}"),
    }
}

/// Renumbering in the middle of a run (after list builds that reorder the slots) changes no
/// result: `simulate_with`, which renumbers after every such build, ends in the same state,
/// bit for bit, as a loop of steps that never renumbers, for both symplectic steppers, on the
/// 1000 m/s impact (polydisperse) with a skin thin enough for many builds. It fails if any per-particle
/// array the steps carry over (the state, the stepper's isentrope cache with its 1/V0, the
/// constants) missed a
/// renumbering, or if the result were not put back in the scene's numbering.
#[test]
fn renumbering_mid_run_changes_no_result() {
    use thermodem::stepper::{Stepper, Verlet, Yoshida4};
    let (bed, dt) = threaded_case();
    // Polydisperse (five radii in the bed), so that a constant left in the old numbering
    // (1/V0, the mass) would change the result.
    let mut scene = Scene::new();
    scene.allow_initial_overlap = bed.allow_initial_overlap;
    for i in 0..bed.len() {
        let m = &bed.materials()[bed.material_indices()[i] as usize];
        let r = bed.radii()[i] * (1.0 - 1e-5 * (i % 5) as f64);
        let (x, v) = (bed.positions()[i].into(), bed.velocities()[i].into());
        scene
            .add_particle(x, v, r, m, bed.temperatures()[i])
            .unwrap();
    }
    let skin = 1e-3 * scene.radii()[0];
    let steps = 150;
    fn manual<S: Stepper>(
        scene: &Scene,
        skin: f64,
        dt: f64,
        steps: u64,
        relabel: bool,
    ) -> (Vec<u64>, Vec<u64>, Vec<u64>, usize) {
        let mut model = Model::with_search(scene, Box::new(CellList::new(skin)));
        let mut st = thermodem::state::State::from_scene(scene, &model.props);
        let mut ev = thermodem::model::Eval::new(&model.props);
        let (x, p, u) = (&st.position, &st.momentum, &st.internal_energy);
        model.evaluate(x, p, u, 0.0, false, &mut ev).unwrap();
        // The scene index of each particle, to put the result back in the scene's order.
        let mut original: Vec<usize> = (0..scene.len()).collect();
        let mut renumberings = 0;
        let mut renumber = |model: &mut Model,
                            st: &mut thermodem::state::State,
                            ev: &mut thermodem::model::Eval,
                            s: Option<&mut S>,
                            original: &mut Vec<usize>| {
            if let Some(order) = model.relabel() {
                st.permute(&order);
                ev.permute(&order);
                if let Some(s) = s {
                    s.relabel(&order);
                }
                *original = order.iter().map(|&k| original[k as usize]).collect();
                renumberings += 1;
            }
        };
        if relabel {
            renumber(&mut model, &mut st, &mut ev, None, &mut original);
        }
        let mut stepper = S::new(&model);
        let mut t = 0.0;
        for k in 1..=steps {
            // The run loop's times: the last step ends at t_end = steps dt exactly.
            let t_next = if k == steps {
                dt * steps as f64
            } else {
                k as f64 * dt
            };
            stepper
                .step(&mut model, &mut st, &mut ev, t, t_next - t)
                .unwrap();
            t = t_next;
            if relabel {
                renumber(
                    &mut model,
                    &mut st,
                    &mut ev,
                    Some(&mut stepper),
                    &mut original,
                );
            }
        }
        let n = scene.len();
        let (mut x, mut v, mut u) = (vec![0u64; 3 * n], vec![0u64; 3 * n], vec![0u64; n]);
        for (k, &i) in original.iter().enumerate() {
            let vel = st.momentum[k] * model.props.inv_mass[k];
            for c in 0..3 {
                x[3 * i + c] = st.position[k][c].to_bits();
                v[3 * i + c] = vel[c].to_bits();
            }
            u[i] = st.internal_energy[k].to_bits();
        }
        (x, v, u, renumberings)
    }
    for stepper in [StepperKind::Verlet, StepperKind::Yoshida4] {
        let (plain, relabelled) = match stepper {
            StepperKind::Verlet => (
                manual::<Verlet>(&scene, skin, dt, steps, false),
                manual::<Verlet>(&scene, skin, dt, steps, true),
            ),
            _ => (
                manual::<Yoshida4>(&scene, skin, dt, steps, false),
                manual::<Yoshida4>(&scene, skin, dt, steps, true),
            ),
        };
        // The first renumbering is at the start; the test is about the later ones.
        assert!(
            relabelled.3 > 3,
            "{stepper}: only {} renumberings",
            relabelled.3
        );
        assert!(
            plain.0 == relabelled.0 && plain.1 == relabelled.1 && plain.2 == relabelled.2,
            "{stepper}: the renumbered loop differs"
        );
        let mut set = settings(stepper, dt, steps, Some(1));
        set.record_every = steps;
        let (rec, _) = run_rec(&scene, &set, Some(skin));
        let run = final_bits(&rec);
        assert!(run.0 == plain.0, "{stepper}: simulate's positions differ");
        assert!(run.1 == plain.1, "{stepper}: simulate's velocities differ");
        assert!(
            run.2 == plain.2,
            "{stepper}: simulate's internal energies differ"
        );
    }
}

#[test]
fn results_are_bitwise_independent_of_particle_order() {
    // A dense polydisperse, two-material gas in a box (cell list), a small one (brute
    // force) and the threaded impact.
    let soft = Material {
        name: "test-soft".into(),
        density: 2700.0,
        sound_speed: 5200.0,
        gamma0: 2.0,
        b: 0.48,
        s1: 1.4,
        specific_heat: 900.0,
        ..Material::steel_4340()
    };
    let mut gas = GranularGas {
        n: 600,
        volume_fraction: 0.3,
        rms_speed: 200.0,
        ..Default::default()
    }
    .build()
    .unwrap();
    // Make every third sphere soft: mixed materials, and a material order that the shuffle
    // changes.
    let mut mixed = Scene::new();
    for i in 0..gas.len() {
        let m = if i % 3 == 0 {
            soft.clone()
        } else {
            Material::steel_4340()
        };
        mixed
            .add_particle(
                gas.positions()[i].into(),
                gas.velocities()[i].into(),
                gas.radii()[i],
                &m,
                298.15,
            )
            .unwrap();
    }
    for w in gas.walls() {
        mixed
            .add_wall(w.point.into(), w.normal.into_inner().into())
            .unwrap();
    }
    gas = mixed;
    let small = GranularGas {
        n: 20,
        volume_fraction: 0.3,
        rms_speed: 300.0,
        seed: 7,
        ..Default::default()
    }
    .build()
    .unwrap();
    let (impact, dt_impact) = threaded_case();
    let cases: [(&Scene, f64, u64, Option<usize>); 3] = [
        (&gas, thermodem::auto_dt(&gas), 3000, Some(1)),
        (&small, thermodem::auto_dt(&small), 3000, Some(1)),
        (&impact, dt_impact, 100, Some(2)),
    ];
    for (scene, dt, steps, threads) in cases {
        let set = settings(StepperKind::Verlet, dt, steps, threads);
        let mut rec = Recorder::default();
        let s = simulate(scene, &set, &mut rec).unwrap();
        assert!(s.contact_start.is_some(), "the run must have contacts");
        let reference = final_bits(&rec);
        let n = scene.len();
        let reversed: Vec<usize> = (0..n).rev().collect();
        for perm in [reversed, shuffle(n, 42)] {
            assert!(
                run_in_order(scene, &perm, &set) == reference,
                "{} particles ({}): permuted run differs",
                n,
                s.neighbour_search
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// Newton's cradle
// ---------------------------------------------------------------------------------------

/// Final velocities / striker speed.
fn cradle(c: &Chain) -> (Vec<f64>, f64) {
    let scene = c.build().unwrap();
    let s = simulate(&scene, &scene.run, &mut NoObserver).unwrap();
    assert!(s.contact_end.is_some(), "the chain must have come apart");
    (
        s.final_velocities.iter().map(|v| v[0] / c.speed).collect(),
        s.max_energy_error,
    )
}

/// Separated spheres: each collision is a binary collision of equal spheres, which in this
/// elastic, symmetric model exchanges the two velocities exactly. What is left is the
/// stepper's error, (dt/t_c)² ≈ (1/2000)² = 2.5e-7 per collision of relative size, a few
/// collisions deep: the stated tolerance is 1e-5 on the last sphere's speed and on every
/// other sphere's residual speed.
#[test]
fn newtons_cradle_with_gaps_passes_on_the_striker_velocity() {
    for n in [2, 3, 5, 10] {
        let c = Chain {
            n,
            speed: 1.0,
            gap: 1e-3,
            ..Default::default()
        };
        // Peak overlap of a binary collision, v r/(3c), against the gap.
        let overlap = c.speed * c.radius / (3.0 * c.material.sound_speed);
        assert!(c.gap * 2.0 * c.radius > 10.0 * overlap);
        let (v, e) = cradle(&c);
        let last = v[n - 1];
        let spread = v[..n - 1].iter().fold(0.0f64, |m, x| m.max(x.abs()));
        println!(
            "gapped cradle n={n}: last {last:.9}, max |v_other| {spread:.2e}, max |ΔE|/E {e:.1e}"
        );
        assert!((last - 1.0).abs() < 1e-5, "n={n}: last sphere {last}");
        assert!(spread < 1e-5, "n={n}: others {:?}", &v[..n - 1]);
    }
}

/// The linearised model of a touching chain, integrated independently: equal spheres, the
/// pair force a (P_i + P_j) with P_k proportional to the sum of sphere k's overlaps (volume
/// changes add, so a sphere's pressure feels both its contacts). In units where the mass, the
/// spacing scale and the stiffness are 1: F_k = δ_{k-1} + 2 δ_k + δ_{k+1} on contact k while
/// δ_k > 0. The result is scale-free (linear), so it gives v/v0 for any speed in the limit of
/// small overlaps.
fn linear_chain(n: usize) -> Vec<f64> {
    let mut x: Vec<f64> = (0..n).map(|k| k as f64).collect();
    let mut v = vec![0.0; n];
    v[0] = 1.0;
    let overlaps = |x: &[f64]| -> Vec<f64> {
        (0..n - 1)
            .map(|k| (1.0 - (x[k + 1] - x[k])).max(0.0))
            .collect()
    };
    let accel = |x: &[f64]| -> Vec<f64> {
        let d = overlaps(x);
        let mut a = vec![0.0; n];
        for k in 0..n - 1 {
            if d[k] > 0.0 {
                let left = if k > 0 { d[k - 1] } else { 0.0 };
                let right = if k + 2 < n { d[k + 1] } else { 0.0 };
                let f = left + 2.0 * d[k] + right;
                a[k] -= f;
                a[k + 1] += f;
            }
        }
        a
    };
    let h = 1e-4;
    let mut a = accel(&x);
    for _ in 0..2_000_000 {
        for k in 0..n {
            v[k] += 0.5 * h * a[k];
            x[k] += h * v[k];
        }
        a = accel(&x);
        for k in 0..n {
            v[k] += 0.5 * h * a[k];
        }
        let apart = overlaps(&x).iter().all(|&d| d == 0.0);
        if apart && v.windows(2).all(|w| w[1] >= w[0]) {
            break;
        }
    }
    v
}

/// Touching spheres: the contacts overlap in time and the pulse disperses. This model's
/// contact is a linear spring at small overlap (force ∝ overlap, not Hertz's overlap^3/2),
/// and linear chains are poor cradles: the striker bounces back and the end of the chain
/// leaves in pairs. The measured outcome must be what the model's linear limit predicts
/// (the independent 1-D integration above), to 1e-3 at 1 m/s, ten times the size of the
/// nonlinear terms there (μ ≈ 1e-4 per contact at peak). Spheres that the linear limit sends
/// off as a pair end in marginal contact (touching, at zero force); which of the two leads is
/// decided by perturbations far below the tolerance (the 2e-11 m initial gaps, the nonlinear
/// terms) and is ill-conditioned, so pairs are compared by their mean velocity (their
/// momentum) and the split within a pair is reported.
#[test]
fn touching_newtons_cradle_spreads_as_the_linear_contact_predicts() {
    for n in [3, 5, 10] {
        let c = Chain {
            n,
            speed: 1.0,
            gap: 1e-9,
            ..Default::default()
        };
        let (v, e) = cradle(&c);
        let want = linear_chain(n);
        let p: f64 = v.iter().sum();
        let k: f64 = v.iter().map(|x| x * x).sum();
        // Groups: runs of spheres that the linear limit sends off at the same velocity.
        let mut groups: Vec<Vec<usize>> = vec![vec![0]];
        for i in 1..n {
            if (want[i] - want[i - 1]).abs() < 1e-4 {
                groups.last_mut().unwrap().push(i);
            } else {
                groups.push(vec![i]);
            }
        }
        let mean = |x: &[f64], g: &[usize]| g.iter().map(|&i| x[i]).sum::<f64>() / g.len() as f64;
        let split = groups
            .iter()
            .map(|g| {
                g.iter().map(|&i| v[i]).fold(f64::MIN, f64::max)
                    - g.iter().map(|&i| v[i]).fold(f64::MAX, f64::min)
            })
            .fold(0.0, f64::max);
        println!(
            "touching cradle n={n}: v/v0 = {:.5?}\n    linear limit {:.5?}\n    Σv = {p:.9}, Σv² = {k:.9}, largest split within a pair {split:.1e}, max |ΔE|/E {e:.1e}",
            v, want
        );
        assert!((p - 1.0).abs() < 1e-9, "momentum {p}");
        assert!((k - 1.0).abs() < 1e-5, "energy {k}");
        for g in &groups {
            let (a, b) = (mean(&v, g), mean(&want, g));
            assert!(
                (a - b).abs() < 1e-3,
                "n={n}, spheres {g:?}: {a} vs linear {b}"
            );
        }
        assert!(v[n - 1] < 0.99, "a touching chain is not an exact cradle");
    }
}

// ---------------------------------------------------------------------------------------
// Walls tested for the spheres near them only
// ---------------------------------------------------------------------------------------

/// The cell list, counting its builds, with its displacement bound or (`bounded: false`)
/// without one: then the model tests every wall for every sphere at every pass.
struct Walled {
    cells: CellList,
    bounded: bool,
    builds: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl NeighbourSearch for Walled {
    fn update(&mut self, position: &[Vector3<f64>], radius: &[f64], parallel: bool) -> bool {
        let built = self.cells.update(position, radius, parallel);
        self.builds
            .store(self.cells.builds(), std::sync::atomic::Ordering::Relaxed);
        built
    }
    fn lists(&self) -> &NeighbourLists {
        self.cells.lists()
    }
    fn name(&self) -> &'static str {
        "cell-list"
    }
    fn builds(&self) -> u64 {
        self.cells.builds()
    }
    fn built_at(&self) -> Option<&[Vector3<f64>]> {
        self.cells.built_at()
    }
    fn displacement_bound(&self) -> Option<f64> {
        self.cells.displacement_bound().filter(|_| self.bounded)
    }
    fn update_measured(
        &mut self,
        position: &[Vector3<f64>],
        radius: &[f64],
        parallel: bool,
        max_d2: f64,
    ) -> bool {
        let built = self
            .cells
            .update_measured(position, radius, parallel, max_d2);
        self.builds
            .store(self.cells.builds(), std::sync::atomic::Ordering::Relaxed);
        built
    }
    fn relabel_as_slots(&mut self) -> Option<Vec<u32>> {
        self.cells.relabel_as_slots()
    }
}

/// The passes test a wall only for the spheres that were within their radius plus the
/// search's displacement bound (half the skin) of it at the last list build. That must change
/// no result: a fast polydisperse gas in a box (spheres reaching the walls between list
/// builds, bouncing off them, lists rebuilt every few steps) ends in the same state, bit for
/// bit, as with every wall tested for every sphere, for the symplectic steppers' passes and
/// for RK4's. Fails if the candidates ignore the displacement bound.
#[test]
fn testing_walls_only_near_them_changes_no_result() {
    let gas = GranularGas {
        n: 600,
        volume_fraction: 0.2,
        rms_speed: 300.0,
        seed: 7,
        ..Default::default()
    }
    .build()
    .unwrap();
    // 35 auto steps per step: the spheres (0.5-1 mm, in a 17 mm box) travel ~2 mm in 3000
    // steps, and a contact still takes tens of steps.
    let dt = 35.0 * thermodem::auto_dt(&gas);
    let skin = 0.05 * gas.radii()[0];
    let momentum = |rec: &Recorder, t: usize| {
        let n = rec.n;
        (0..n).fold(Vector3::zeros(), |p, i| {
            let v = &rec.velocity[(t * n + i) * 3..(t * n + i) * 3 + 3];
            p + Vector3::new(v[0], v[1], v[2]) * gas.mass(i)
        })
    };
    for (stepper, steps) in [(StepperKind::Verlet, 3000), (StepperKind::Rk4, 1500)] {
        let set = RunSettings {
            record_every: steps,
            ..settings(stepper, dt, steps, Some(1))
        };
        let run = |bounded: bool| {
            let builds = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
            let search = Walled {
                cells: CellList::new(skin),
                bounded,
                builds: builds.clone(),
            };
            let mut rec = Recorder::default();
            let model = Model::with_search(&gas, Box::new(search));
            simulate_with(&gas, &set, model, &mut rec).unwrap();
            (rec, builds.load(std::sync::atomic::Ordering::Relaxed))
        };
        let (near, builds) = run(true);
        let (every, _) = run(false);
        // The walls did act: without them the gas's momentum would be conserved to round-off
        // (~1e-16 of the sum of |p|).
        let (p0, p1) = (momentum(&near, 0), momentum(&near, near.frames() - 1));
        let scale: f64 = (0..gas.len())
            .map(|i| gas.mass(i) * gas.velocities()[i].norm())
            .sum();
        println!(
            "{stepper}: {builds} list builds, |P1 - P0| = {:.3e} of sum |p| {scale:.3e}",
            (p1 - p0).norm()
        );
        assert!(
            (p1 - p0).norm() > 1e-3 * scale,
            "{stepper}: the walls did nothing"
        );
        assert!(builds > 20, "{stepper}: only {builds} list builds");
        assert!(
            final_bits(&near) == final_bits(&every),
            "{stepper}: the results differ"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Memory and the initial-overlap check
// ---------------------------------------------------------------------------------------

/// Bytes per particle held by the model (constants, slot copies, the cell list with its
/// lists) on an fcc bed of 32 000 spheres, 12 candidates each: the bound documented in
/// `docs/PERFORMANCE.md`.
#[test]
fn memory_per_particle_is_bounded() {
    let scene = FccBed {
        cells: [20, 20, 20],
        ..Default::default()
    }
    .build()
    .unwrap();
    let n = scene.len();
    let dt = thermodem::auto_dt(&scene);
    let mut model = Model::new(&scene);
    let props = model.props.clone();
    let mut st = thermodem::state::State::from_scene(&scene, &props);
    let mut ev = thermodem::model::Eval::new(&props);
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
    use thermodem::stepper::{Stepper, Verlet};
    let mut v = Verlet::new(&model);
    v.step(&mut model, &mut st, &mut ev, 0.0, dt).unwrap();
    let entries = model.search().lists().list.len();
    let model_b = model.heap_bytes() as f64 / n as f64;
    let eval_b = ev.heap_bytes() as f64 / n as f64;
    println!(
        "fcc bed N={n}: {:.2} list entries per particle; model {model_b:.1} B/particle (of which search {:.1}), eval {eval_b:.1} B/particle",
        entries as f64 / n as f64,
        model.search().heap_bytes() as f64 / n as f64,
    );
    assert!(entries <= 12 * n);
    // The documented accounting (docs/PERFORMANCE.md): per particle, 52 B of constants, 92 B
    // of slot-ordered copies and outputs, 36 B of search state (order, slot, start, positions
    // at the last build) and at most 8 B of grid (2 cells per particle); per list entry, 4 B
    // of index and 8 B of cached pair geometry.
    let e = entries as f64 / n as f64;
    let bound = 188.0 + 12.0 * e;
    assert!(
        model_b <= bound,
        "model uses {model_b:.1} B/particle, bound {bound:.1}"
    );
}

#[test]
fn initial_overlap_is_found_through_the_lists() {
    // 32 000 spheres, one moved into its neighbour: found without an O(N²) scan, named.
    let bed = FccBed {
        cells: [20, 20, 20],
        overlap: -1e-3,
        walls: false,
        ..Default::default()
    };
    let mut scene = Scene::new();
    let base = bed.build().unwrap();
    for (i, x) in base.positions().iter().enumerate() {
        let mut x = *x;
        if i == 12_345 {
            x.x -= 0.01 * bed.radius;
        }
        scene
            .add_particle(x.into(), [0.0; 3], bed.radius, &bed.material, 298.15)
            .unwrap();
    }
    let set = settings(StepperKind::Verlet, 1e-10, 1, Some(1));
    let e = simulate(&scene, &set, &mut NoObserver).unwrap_err();
    match &e {
        Error::InitialOverlap { what, .. } => assert!(what.contains("12345"), "{e}"),
        other => panic!("expected an overlap error, got {other}"),
    }
    // A pre-compressed bed needs the permission the builder sets.
    let mut pre = FccBed::default().build().unwrap();
    assert!(pre.allow_initial_overlap);
    assert!(simulate(&pre, &set, &mut NoObserver).is_ok());
    pre.allow_initial_overlap = false;
    assert!(matches!(
        simulate(&pre, &set, &mut NoObserver),
        Err(Error::InitialOverlap { .. })
    ));
    // Brute force (small scenes) reports the same way.
    let mut two = Scene::new();
    let steel = Material::steel_4340();
    two.add_particle([0.0; 3], [0.0; 3], 1.0, &steel, 298.15)
        .unwrap();
    two.add_particle([1.5, 0.0, 0.0], [0.0; 3], 1.0, &steel, 298.15)
        .unwrap();
    let m = Model::with_search(&two, Box::new(BruteForce::default()));
    let e = simulate_with(&two, &set, m, &mut NoObserver).unwrap_err();
    assert!(matches!(e, Error::InitialOverlap { .. }), "{e}");
}
