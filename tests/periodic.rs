//! Periodic boundaries: minimum-image pairs, wrapped positions with image counters,
//! and the invariances a periodic box must keep.

use thermodem::scenes::{FccBed, GranularGas};
use thermodem::{simulate, Material, Recorder, RunSettings, Scene, StepperKind, Summary};

fn steel() -> Material {
    Material::steel_4340()
}

/// The paper's head-on pair (r = 2 cm, ±250 m/s) with its contact point at `x_contact`, in a
/// box periodic along x, y and z over [0, 0.2) m, both drifting at 1000 m/s along y from
/// y = 0.19 m, so that both cross the face y = 0.2 m during the run.
fn head_on(x_contact: f64) -> Scene {
    let mut s = Scene::new();
    let l = 0.2;
    for (dx, v) in [(-0.0225, 250.0), (0.0225, -250.0)] {
        let x = (x_contact + dx).rem_euclid(l);
        s.add_particle([x, 0.19, 0.1], [v, 1000.0, 0.0], 0.02, &steel(), 298.15)
            .unwrap();
    }
    for a in 0..3 {
        s.set_periodic(a, 0.0, l).unwrap();
    }
    s.run = RunSettings {
        stepper: StepperKind::Rk4,
        dt: Some(1e-9),
        t_end: 25e-6,
        record_every: 500,
        ..RunSettings::default()
    };
    s
}

fn run(scene: &Scene) -> (Summary, Recorder) {
    let mut rec = Recorder::default();
    let sum = simulate(scene, &scene.run, &mut rec).unwrap();
    (sum, rec)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(f64::MIN_POSITIVE)
}

#[test]
fn a_collision_across_the_boundary_equals_one_in_the_middle() {
    let (mid, rm) = run(&head_on(0.1));
    let (edge, re) = run(&head_on(0.0));
    assert!(
        mid.peak_pressure > 1e9,
        "the spheres collide: {}",
        mid.peak_pressure
    );
    assert!(rel(mid.peak_pressure, edge.peak_pressure) < 1e-12);
    assert!(rel(mid.peak_density, edge.peak_density) < 1e-12);
    assert!(rel(mid.final_energy, edge.final_energy) < 1e-12);
    assert!(rel(mid.max_temperature, edge.max_temperature) < 1e-12);
    for (a, b) in mid.final_velocities.iter().zip(&edge.final_velocities) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-9 * 250.0, "{a:?} vs {b:?}");
        }
    }
    assert!(mid.final_velocities[0][0] < -249.0, "they bounce back");
    for (a, b) in rm.total_energy.iter().zip(&re.total_energy) {
        assert!(rel(*a, *b) < 1e-12);
    }
    for (a, b) in rm.pressure.iter().zip(&re.pressure) {
        assert!((a - b).abs() <= 1e-9 * mid.peak_pressure, "{a} vs {b}");
    }
    // The frames: positions in the box, and image counters that count the crossing of
    // y = 0.2 m (25 mm of drift from y = 0.19 m), from which the unwrapped path follows.
    let (t, n) = (re.frames(), re.n);
    assert_eq!(re.image.len(), t * n * 3);
    let last = (t - 1) * n * 3;
    for r in [&rm, &re] {
        assert_eq!(r.image[..6], [0; 6]);
        assert_eq!(
            r.image[last..last + 6],
            [0, 1, 0, 0, 1, 0],
            "both crossed y = 0.2"
        );
        assert!(r.position.iter().all(|x| (0.0..0.2).contains(x)));
        let y_unwrapped = r.position[last + 1] + 0.2 * r.image[last + 1] as f64;
        assert!(
            (y_unwrapped - (0.19 + 1000.0 * 25e-6)).abs() < 1e-9,
            "{y_unwrapped}"
        );
    }
}

/// A granular gas of `n` spheres in a fully periodic box (its builder's box walls replaced by
/// periodic axes over the same box), shifted by `shift` (a fraction of the box per axis), run
/// for `t_frac` of the builder's run.
fn periodic_gas(n: usize, shift: [f64; 3], t_frac: f64) -> (Scene, f64) {
    let gas = GranularGas {
        n,
        volume_fraction: 0.2,
        rms_speed: 50.0,
        seed: 7,
        ..GranularGas::default()
    }
    .build()
    .unwrap();
    let side = gas.walls().iter().map(|w| w.point.x).fold(0.0, f64::max);
    let mut s = Scene::new();
    let m = &gas.materials()[0];
    for i in 0..gas.len() {
        let x = gas.positions()[i];
        let p = [0, 1, 2].map(|a| (x[a] + shift[a] * side).rem_euclid(side));
        let v = gas.velocities()[i];
        s.add_particle(p, [v.x, v.y, v.z], gas.radii()[i], m, 298.15)
            .unwrap();
    }
    for a in 0..3 {
        s.set_periodic(a, 0.0, side).unwrap();
    }
    // The builder's run (Verlet at the automatic step), for twice its length.
    s.run = RunSettings {
        t_end: t_frac * gas.run.t_end,
        ..gas.run.clone()
    };
    (s, side)
}

fn momentum(scene: &Scene, rec: &Recorder, frame: usize) -> [f64; 3] {
    let n = rec.n;
    let mut p = [0.0; 3];
    for i in 0..n {
        for (k, pk) in p.iter_mut().enumerate() {
            *pk += scene.mass(i) * rec.velocity[(frame * n + i) * 3 + k];
        }
    }
    p
}

#[test]
fn a_periodic_gas_conserves_momentum_and_energy() {
    let (scene, _) = periodic_gas(300, [0.0; 3], 0.5);
    let (sum, rec) = run(&scene);
    // The same gas in the builder's walled box, for the energy error "as before".
    let mut walled = GranularGas {
        n: 300,
        volume_fraction: 0.2,
        rms_speed: 50.0,
        seed: 7,
        ..GranularGas::default()
    }
    .build()
    .unwrap();
    walled.run = scene.run.clone();
    let (sum_w, _) = run(&walled);
    let p_scale: f64 = (0..scene.len())
        .map(|i| scene.mass(i) * scene.velocities()[i].norm())
        .sum();
    let p0 = momentum(&scene, &rec, 0);
    let p1 = momentum(&scene, &rec, rec.frames() - 1);
    let dp = (0..3).map(|k| (p1[k] - p0[k]).powi(2)).sum::<f64>().sqrt();
    println!(
        "periodic gas: |dP|/P_scale = {:.3e}, max energy error {:.3e} (walled box {:.3e}), \
         {} steps, {} frames",
        dp / p_scale,
        sum.max_energy_error,
        sum_w.max_energy_error,
        sum.steps,
        rec.frames()
    );
    assert!(dp / p_scale < 1e-13, "|dP|/P_scale = {:e}", dp / p_scale);
    assert!(sum.max_momentum_error < 1e-13, "{}", sum.max_momentum_error);
    assert!(sum.max_energy_error < 1e-4, "{}", sum.max_energy_error);
    assert!(
        sum.max_energy_error < 2.0 * sum_w.max_energy_error,
        "periodic {:e}, walled {:e}",
        sum.max_energy_error,
        sum_w.max_energy_error
    );
    // Collisions across the faces happened: some sphere has crossed one.
    assert!(rec.image.iter().any(|&k| k != 0));
}

/// A pre-compressed fcc bed of 4·4³ spheres (nearest neighbours overlapping by 1e-4 of the
/// diameter) in a fully periodic box of 4 lattice constants, every sphere given a jitter of
/// 1 m/s in a direction of its own, shifted by `shift` (a fraction of the box per axis), each
/// coordinate then moved up or down by `nudge` units in the last place of the box length L; run for a
/// tenth of the builder's run (40 000 steps).
fn periodic_bed(shift: [f64; 3], nudge: f64) -> (Scene, f64) {
    let bed = FccBed {
        cells: [4, 4, 4],
        walls: false,
        ..FccBed::default()
    };
    let l = 4.0 * bed.lattice_constant();
    let b = bed.build().unwrap();
    let mut s = Scene::new();
    s.allow_initial_overlap = true;
    for (i, x) in b.positions().iter().enumerate() {
        let g = i as f64 * 2.399_963_229_728_653;
        let z = 1.0 - 2.0 * ((i as f64 * 0.618_033_988_749_895) % 1.0);
        let r = (1.0 - z * z).sqrt();
        let ulp = l * f64::EPSILON;
        // Up or down, by coordinate: a nudge, not a translation.
        let sign = |a: usize| {
            if ((3 * i + a) as f64 * 0.618_033_988_749_895) % 1.0 < 0.5 {
                -1.0
            } else {
                1.0
            }
        };
        let p = [0, 1, 2].map(|a| (x[a] + shift[a] * l).rem_euclid(l) + sign(a) * nudge * ulp);
        s.add_particle(
            p,
            [r * g.cos(), r * g.sin(), z],
            b.radii()[i],
            &steel(),
            298.15,
        )
        .unwrap();
    }
    for a in 0..3 {
        s.set_periodic(a, 0.0, l).unwrap();
    }
    s.run = RunSettings {
        record_every: 100,
        t_end: 0.1 * b.run.t_end,
        ..b.run.clone()
    };
    (s, l)
}

#[test]
fn shifting_every_particle_changes_only_the_positions() {
    // The shifted bed against the bed itself and against the bed moved by one ulp of the
    // box length per coordinate: the size of the round-off a shift makes in the wrapped
    // coordinates (x + s rounds to the ulp of L), and in the images (x + L, likewise).
    let shift = [0.37, 0.61, 0.83];
    let (a, side) = periodic_bed([0.0; 3], 0.0);
    let (sa, ra) = run(&a);
    let (sb, rb) = run(&periodic_bed(shift, 0.0).0);
    let (sc, rc) = run(&periodic_bed([0.0; 3], 1.0).0);
    let worst = |x: &[f64], y: &[f64], scale: f64| {
        x.iter()
            .zip(y)
            .map(|(p, q)| (p - q).abs() / scale)
            .fold(0.0, f64::max)
    };
    let u_scale = ra.internal_energy.iter().copied().fold(0.0, f64::max);
    let p_scale = sa.peak_pressure;
    let diffs = |rb: &Recorder, sb: &Summary| {
        [
            worst(&ra.velocity, &rb.velocity, 1.0),
            worst(&ra.internal_energy, &rb.internal_energy, u_scale),
            worst(&ra.pressure, &rb.pressure, p_scale),
            worst(&ra.temperature, &rb.temperature, 1.0),
            rel(sa.peak_pressure, sb.peak_pressure),
            rel(sa.final_energy, sb.final_energy),
        ]
    };
    let (shifted, nudged) = (diffs(&rb, &sb), diffs(&rc, &sc));
    println!(
        "shift vs 1 ulp of L, {} steps: max |dv| [m/s, speeds ~1] {:.2e} vs {:.2e}; max |dU|/U_max \
         {:.2e} vs {:.2e}; max |dP|/P_peak {:.2e} vs {:.2e}; max |dT| [K] {:.2e} vs {:.2e}; \
         peak P {:.2e} vs {:.2e}; E_final {:.2e} vs {:.2e}",
        sa.steps,
        shifted[0], nudged[0], shifted[1], nudged[1], shifted[2], nudged[2],
        shifted[3], nudged[3], shifted[4], nudged[4], shifted[5], nudged[5]
    );
    assert!(
        sa.peak_pressure > 1e8,
        "the bed is compressed: {}",
        sa.peak_pressure
    );
    for (k, (s, c)) in shifted.iter().zip(&nudged).enumerate() {
        assert!(*s < 1e-7, "quantity {k}: {s:e}");
        // The shift also reorders the cells, and so each sphere's force sum: a few tens of
        // times the nudge's difference, still round-off (a wrong image is a difference of 1).
        assert!(
            *s <= 100.0 * c.max(1e-15),
            "quantity {k}: shifted {s:e}, one ulp {c:e}"
        );
    }
    assert_eq!(ra.density.len(), rb.density.len());
    // The positions differ by the shift, modulo the box.
    for (i, (p, q)) in ra.position.iter().zip(&rb.position).enumerate() {
        let d = (q - p - shift[i % 3] * side).rem_euclid(side);
        assert!(d.min(side - d) < 1e-12 * side, "{p} {q}");
    }
}

#[test]
fn walls_and_periodic_axes_combine() {
    // A bed periodic in x and y on a floor in z, falling onto it at 5 m/s.
    let bed = FccBed {
        cells: [4, 4, 2],
        walls: false,
        overlap: -1e-3,
        ..FccBed::default()
    };
    let a = bed.lattice_constant();
    let scene0 = bed.build().unwrap();
    let mut s = Scene::new();
    for (i, x) in scene0.positions().iter().enumerate() {
        s.add_particle(
            [x.x, x.y, x.z],
            [0.0, 0.0, -5.0],
            scene0.radii()[i],
            &steel(),
            298.15,
        )
        .unwrap();
    }
    s.set_periodic(0, 0.0, 4.0 * a).unwrap();
    s.set_periodic(1, 0.0, 4.0 * a).unwrap();
    s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    s.run = RunSettings {
        stepper: StepperKind::Verlet,
        dt: None,
        t_end: 20e-6,
        record_every: 500,
        ..RunSettings::default()
    };
    let (sum, rec) = run(&s);
    assert!(sum.peak_pressure > 1e8);
    // Verlet at the automatic step: the stepper's own error, a few 1e-6.
    assert!(sum.max_energy_error < 1e-4, "{}", sum.max_energy_error);
    // The lateral momentum stays 0 (the floor only pushes along z), to round-off.
    let p = momentum(&s, &rec, rec.frames() - 1);
    let scale = 5.0 * (0..s.len()).map(|i| s.mass(i)).sum::<f64>();
    assert!(
        p[0].abs() / scale < 1e-13 && p[1].abs() / scale < 1e-13,
        "{p:?}"
    );
    assert!(p[2] > 0.0, "the bed bounces off the floor: {p:?}");
    // Every layer of the bed sees 12 neighbours laterally: no sphere is pushed sideways by a
    // missing neighbour at the box's side, so x and y velocities stay at round-off.
    let vmax = rec
        .velocity
        .chunks(3)
        .map(|v| v[0].abs().max(v[1].abs()))
        .fold(0.0, f64::max);
    assert!(vmax < 1e-9, "lateral speed {vmax}");
}

#[test]
fn bad_periodic_input_is_a_scene_error_naming_the_field() {
    let mut s = head_on(0.1);
    let msg = |r: thermodem::Result<_>| r.map(|_| ()).unwrap_err().to_string();
    assert!(msg(s.set_periodic(0, 1.0, 1.0)).contains("periodic.x"));
    assert!(msg(s.set_periodic(1, 0.0, f64::NAN)).contains("periodic.y"));
    assert!(msg(s.set_periodic(3, 0.0, 1.0)).contains("periodic.axis"));
    // A box below two neighbour cells (2.2 × 2 r_max = 0.088 m).
    s.set_periodic(2, 0.0, 0.08).unwrap();
    let e = simulate(&s, &s.run, &mut thermodem::NoObserver).unwrap_err();
    assert_eq!(e.kind(), thermodem::ErrorKind::Scene);
    assert!(e.to_string().contains("periodic.z"), "{e}");
    // A particle outside the box.
    let mut s = head_on(0.1);
    s.set_periodic(1, 0.0, 0.1).unwrap();
    let e = simulate(&s, &s.run, &mut thermodem::NoObserver).unwrap_err();
    assert!(e.to_string().contains("particles[0].position[1]"), "{e}");
    // A wall across a periodic axis.
    let mut s = head_on(0.1);
    s.add_wall([0.0; 3], [1.0, 0.0, 0.0]).unwrap();
    let e = simulate(&s, &s.run, &mut thermodem::NoObserver).unwrap_err();
    assert!(e.to_string().contains("walls[0].normal"), "{e}");
    // The event-driven loop refuses, naming periodic.
    let s = head_on(0.1);
    let ev = RunSettings {
        events: true,
        ..s.run.clone()
    };
    let e = simulate(&s, &ev, &mut thermodem::NoObserver).unwrap_err();
    assert!(e.to_string().contains("periodic"), "{e}");
    // The scene file form, and its round trip.
    let text = s.to_toml_string();
    assert!(text.contains("[periodic]"), "{text}");
    assert_eq!(Scene::from_toml_str(&text).unwrap(), s);
    let bad = text.replace("x = [0.0, 0.2]", "x = [0.2, 0.0]");
    assert_ne!(bad, text);
    let e = Scene::from_toml_str(&bad).unwrap_err().to_string();
    assert!(e.contains("periodic.x"), "{e}");
}
