use super::walls::may_touch;
use super::*;
use crate::scenes::FccBed;
use nalgebra::{Unit, Vector3};

/// The symplectic steppers' fused kick, drift, packing and displacement check
/// (`Model::drift_volumes`, which runs once the particles are numbered as slots) gives
/// the separate `kick_drift` and `volumes` bit for bit: positions, momenta, volumes,
/// contacts and the rebuild decision; and `Model::isentrope_forces` (q written by the
/// isentrope pass) gives `advance_isentropic_pressures` and `forces`' U, P and forces, on a stirred bed in a box, at a drift short enough
/// to keep the lists and at one long enough to rebuild them (and renumber again).
#[test]
fn the_fused_passes_give_the_separate_passes_values() {
    let scene = FccBed {
        cells: [6, 5, 4],
        walls: true,
        ..Default::default()
    }
    .build()
    .unwrap();
    let n = scene.len();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let vec_bits = |v: &[Vector3<f64>]| {
        v.iter()
            .flat_map(|x| x.iter().map(|c| c.to_bits()))
            .collect::<Vec<_>>()
    };
    // The bed moves almost rigidly at ~34 m/s, each sphere with its own small deviation:
    // 5 μs moves it 170 μm, past half the skin (100 μm), without crushing any contact
    // (the kick is kept short for that, 0.1 ns).
    for (h, rebuilds) in [(2e-9, false), (5e-6, true)] {
        let mut out = Vec::new();
        for fused in [false, true] {
            let mut model = Model::new(&scene);
            let mut pos = scene.positions().to_vec();
            let mut mom: Vec<_> = (0..n)
                .map(|i| {
                    let f = i as f64;
                    let own = Vector3::new((f * 0.37).sin(), (f * 0.71).cos(), (f * 1.3).sin());
                    Vector3::new(1e-3, 5e-4, 0.0) + own * 1e-6
                })
                .collect();
            let u = vec![0.0; n];
            let mut ev = Eval::new(&model.props);
            model.evaluate(&pos, &mom, &u, 0.0, false, &mut ev).unwrap();
            let order = model
                .relabel()
                .expect("an fcc bed is not generated in cell order");
            assert!(model.search().lists().identity);
            let perm = |v: &mut Vec<Vector3<f64>>| *v = crate::state::permuted(v, &order);
            perm(&mut pos);
            perm(&mut mom);
            ev.permute(&order);
            let force = ev.force.clone();
            let v_old = ev.volume.clone();
            let builds = model.search().builds();
            if fused {
                model
                    .drift_volumes(&mut pos, &mut mom, &force, 1e-10, h, 0.0, &mut ev)
                    .unwrap();
            } else {
                model.kick_drift(&mut pos, &mut mom, &force, 1e-10, h);
                model.volumes(&pos, 0.0, &mut ev).unwrap();
            }
            assert_eq!(model.search().builds() > builds, rebuilds, "h = {h:e}");
            // Then the isentrope step, pressures and forces: q written by the isentrope
            // pass into the packed records (`isentrope_forces`), or by the force pass.
            let (mut u, mut cache) = (vec![0.0; n], IsentropeCache::default());
            if fused {
                model
                    .isentrope_forces(&pos, &mom, &v_old, &mut cache, &mut u, 0.0, &mut ev)
                    .unwrap();
            } else {
                model
                    .advance_isentropic_pressures(&v_old, &mut cache, &mut u, 0.0, &mut ev)
                    .unwrap();
                model.forces(&pos, &mom, false, &mut ev);
            }
            assert!(u.iter().any(|&x| x != 0.0) && ev.force.iter().any(|f| f.x != 0.0));
            out.push((
                bits(&u),
                bits(&ev.pressure),
                vec_bits(&ev.force),
                Vec::new(),
            ));
            out.push((
                vec_bits(&pos),
                vec_bits(&mom),
                bits(&ev.volume),
                ev.contacts.clone(),
            ));
        }
        assert!(out[..2] == out[2..], "h = {h:e}: the fused passes differ");
    }
}

/// A force pass with volume rates after a symplectic one on the same positions (the
/// dissipative half-step of Verlet) sees the radii, not the q = P V0 the symplectic pass
/// left in the packed records: a sphere pressed into a wall gets the wall's volume rate
/// and force of a fresh model.
#[test]
fn a_rate_pass_after_a_symplectic_pass_reads_the_radii() {
    let steel = crate::Material {
        dissipation: Some(Dissipation {
            linear: 0.06,
            quadratic: 1.5,
        }),
        ..crate::Material::steel_4340()
    };
    let mut scene = Scene::new();
    // Each sphere 1 μm into the wall below it, moving into it; the pair 2 μm apart.
    for x in [0.0, 2.002e-3] {
        scene
            .add_particle([x, 0.0, 0.999e-3], [0.0, 0.0, -10.0], 1e-3, &steel, 298.15)
            .unwrap();
    }
    scene.add_wall([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
    let pos = scene.positions().to_vec();
    let mom: Vec<_> = scene.velocities().iter().map(|v| v * 1.0).collect();
    let u = vec![0.0; pos.len()];
    let rate_pass = |model: &mut Model, symplectic_first: bool| {
        let mut ev = Eval::new(&model.props);
        model.volumes(&pos, 0.0, &mut ev).unwrap();
        model.pressures(&u, 0.0, &mut ev).unwrap();
        if symplectic_first {
            model.forces(&pos, &mom, false, &mut ev);
        }
        model.forces(&pos, &mom, true, &mut ev);
        (ev.force.clone(), ev.volume_rate.clone())
    };
    let (f_fresh, r_fresh) = rate_pass(&mut Model::new(&scene), false);
    let (f, r) = rate_pass(&mut Model::new(&scene), true);
    assert!(
        r_fresh[0] < 0.0 && f_fresh[0].z > 1e3,
        "{r_fresh:?} {f_fresh:?}"
    );
    assert_eq!(f, f_fresh);
    assert_eq!(r, r_fresh);
}

/// A sphere that was just within reach of a wall at the list build (h = r + 0.95 δ, δ the
/// cell list's half skin) and then moves 0.999 δ towards it, with no rebuild, touches
/// it: both passes must find the contact. Fails for a displacement bound under-estimated
/// by 10 % or more (the candidates would leave the sphere out).
#[test]
fn a_sphere_that_reaches_a_wall_before_the_next_build_is_found() {
    let (r, skin) = (1e-3, 2e-4);
    let delta = 0.5 * skin;
    let steel = crate::Material::steel_4340();
    let mut scene = Scene::new();
    scene
        .add_particle([0.0, 0.0, r + 0.95 * delta], [0.0; 3], r, &steel, 298.15)
        .unwrap();
    scene
        .add_particle([0.0, 0.0, 20.0 * r], [0.0; 3], r, &steel, 298.15)
        .unwrap();
    scene.add_wall([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
    let mut model = Model::with_search(&scene, Box::new(neighbours::CellList::new(skin)));
    let mut pos = scene.positions().to_vec();
    let mom = vec![Vector3::zeros(); 2];
    let mut ev = Eval::new(&model.props);
    model.volumes(&pos, 0.0, &mut ev).unwrap();
    assert_eq!(ev.contacts[0], 0);
    let builds = model.search().builds();
    pos[0].z -= 0.999 * delta;
    model.volumes(&pos, 0.0, &mut ev).unwrap();
    assert_eq!(
        model.search().builds(),
        builds,
        "the move must not rebuild the lists"
    );
    assert_eq!(ev.contacts[0], 1, "the wall contact was missed");
    assert!(ev.volume[0] < model.props.rest_volume[0]);
    model.pressures(&[0.0; 2], 0.0, &mut ev).unwrap();
    model.forces(&pos, &mom, false, &mut ev);
    assert!(ev.force[0].z > 0.0, "{:?}", ev.force[0]);
}

/// The candidate test's margins hold where the rounding of h is largest: tilted walls,
/// spheres up to 10⁴ m from the wall's point along it, 10 µm to 1 mm in radius. For each,
/// the build position is put where the computed h is the smallest value at or above
/// r + δ (+ 1e-9 relative, the margin alone), and the sphere is moved as far towards the
/// wall as the displacement test allows; wherever that computed h falls below r (a
/// contact), `may_touch` must have said so at the build. Such contacts exist (the test
/// counts them), so a margin relative to r + δ alone fails here.
#[test]
fn the_wall_candidate_margin_covers_the_rounding_far_along_tilted_walls() {
    let mut seed = 12345u64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut contacts = 0;
    for (r, skin, lateral) in [(1e-4, 2e-5, 1e3), (1e-5, 2e-6, 1e2), (1e-3, 2e-4, 1e4)] {
        let bound = 0.5 * skin;
        let reach = (r + bound) * (1.0 + 1e-9);
        for _ in 0..4000 {
            let n = Unit::new_normalize(Vector3::new(1.0 + rnd(), 1.0 + rnd(), rnd()));
            let wall = Wall {
                point: Vector3::zeros(),
                normal: n,
                velocity: Vector3::zeros(),
            };
            let a = Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
            let t = (a - n.into_inner() * a.dot(&n)).normalize() * lateral;
            let mut xb = t + n.into_inner() * reach;
            for _ in 0..200 {
                if wall.distance(&xb) < reach {
                    break;
                }
                xb -= n.into_inner() * (1e-16 * lateral);
            }
            for _ in 0..400 {
                if wall.distance(&xb) >= reach {
                    break;
                }
                xb += n.into_inner() * (2e-17 * lateral);
            }
            let mut x = xb - n.into_inner() * bound;
            for _ in 0..400 {
                if (x - xb).norm_squared() <= bound * bound {
                    break;
                }
                x += n.into_inner() * (2e-17 * lateral);
            }
            if (x - xb).norm_squared() > bound * bound || wall.distance(&x) >= r {
                continue;
            }
            contacts += 1;
            assert!(
                may_touch(&wall, &xb, r, bound),
                "missed: r {r:e}, x_build {xb:?}, x {x:?}, h {:e}",
                wall.distance(&x)
            );
        }
    }
    assert!(
        contacts > 10,
        "only {contacts} contacts at the margin's edge"
    );
}

/// The symplectic steppers' fused pass gives the same U and pressures, bit for bit, as
/// the separate isentrope and pressure passes, on a cached and an uncached start, with
/// particles compressing, expanding and leaving contact.
#[test]
fn fused_isentrope_pressure_pass_matches_the_separate_passes() {
    let scene = FccBed {
        cells: [3, 3, 3],
        overlap: 2e-4,
        ..FccBed::default()
    }
    .build()
    .unwrap();
    let mut a = Model::new(&scene);
    let mut b = Model::new(&scene);
    let n = scene.len();
    let mut pos = scene.positions().to_vec();
    let mut u: Vec<f64> = (0..n).map(|i| 1e-6 * (i % 7) as f64).collect();
    let mut ev_a = Eval::new(&a.props);
    let mut ev_b = Eval::new(&b.props);
    a.volumes(&pos, 0.0, &mut ev_a).unwrap();
    b.volumes(&pos, 0.0, &mut ev_b).unwrap();
    let mut u_b = u.clone();
    let mut cache = IsentropeCache::default();
    for step in 0..6 {
        // Move the spheres apart and together by amounts up to 1e-6 r, some out of contact.
        for (i, x) in pos.iter_mut().enumerate() {
            let s = ((i * 7 + step * 3) % 11) as f64 - 5.0;
            x.x += 2e-10 * s * if step % 2 == 0 { 1.0 } else { -0.5 };
            if step == 3 && i % 5 == 0 {
                x.z += 4e-7; // a jump that leaves the Hermite rule's range (RK4 path)
            }
        }
        let (v_old_a, v_old_b) = (ev_a.volume.clone(), ev_b.volume.clone());
        a.volumes(&pos, 0.0, &mut ev_a).unwrap();
        b.volumes(&pos, 0.0, &mut ev_b).unwrap();
        a.advance_isentropic(&v_old_a, &ev_a, &mut u);
        a.pressures(&u, 0.0, &mut ev_a).unwrap();
        b.advance_isentropic_pressures(&v_old_b, &mut cache, &mut u_b, 0.0, &mut ev_b)
            .unwrap();
        for i in 0..n {
            assert_eq!(u[i].to_bits(), u_b[i].to_bits(), "step {step}, U of {i}");
            assert_eq!(
                ev_a.pressure[i].to_bits(),
                ev_b.pressure[i].to_bits(),
                "step {step}, P of {i}"
            );
        }
    }
    assert!(u.iter().any(|&x| x != 0.0));
}

/// Steps `scene` with `S` as the fixed-step run loop does (renumbered as slots after each
/// list build) and returns the final state's bits, the steps whose passes skipped slots (the
/// near filter in use with some slot not near) and the list builds.
fn near_run<S: crate::stepper::Stepper>(
    scene: &Scene,
    whole: bool,
    steps: usize,
    dt: f64,
) -> (Vec<u64>, usize, u64) {
    let mut model = Model::new(scene);
    if whole {
        model.use_whole_passes();
    }
    let mut st = crate::state::State::from_scene(scene, &model.props);
    let mut ev = Eval::new(&model.props);
    let (x, p, u) = (&st.position, &st.momentum, &st.internal_energy);
    model.evaluate(x, p, u, 0.0, false, &mut ev).unwrap();
    if let Some(order) = model.relabel() {
        st.permute(&order);
        ev.permute(&order);
    }
    let mut stepper = S::new(&model);
    let mut sparse = 0;
    for k in 0..steps {
        stepper
            .step(&mut model, &mut st, &mut ev, k as f64 * dt, dt)
            .unwrap();
        if model.near.live && model.near.flags.contains(&0) {
            sparse += 1;
        }
        if let Some(order) = model.relabel() {
            st.permute(&order);
            ev.permute(&order);
            stepper.relabel(&order);
        }
    }
    let bits = (st.position.iter().chain(&st.momentum))
        .flat_map(|v| v.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
        .chain(st.internal_energy.iter().map(|u| u.to_bits()))
        .chain(ev.pressure.iter().map(|p| p.to_bits()))
        .collect();
    (bits, sparse, model.search().builds())
}

/// The near filter (`near.rs`) changes no value: a fast polydisperse gas in a box (contacts
/// opening and closing, walls, list builds) and an fcc bed at rest with a gap between
/// neighbours end, stepped by Verlet and by Yoshida4, in the same bits (positions, momenta,
/// U and pressures) as with every slot in every pass; and the filter did skip slots (in
/// every step of the bed at rest, which filters once and never builds its lists again).
#[test]
fn the_near_filter_changes_no_value() {
    use crate::scenes::GranularGas;
    use crate::stepper::{Verlet, Yoshida4};
    let gas = GranularGas {
        n: 600,
        volume_fraction: 0.2,
        rms_speed: 300.0,
        seed: 7,
        ..Default::default()
    }
    .build()
    .unwrap();
    let dt = 35.0 * crate::auto_dt(&gas);
    let (filtered, sparse, builds) = near_run::<Verlet>(&gas, false, 1500, dt);
    let (whole, none, _) = near_run::<Verlet>(&gas, true, 1500, dt);
    println!("gas, verlet: {sparse} of 1500 steps sparse, {builds} list builds");
    assert!(filtered == whole, "verlet: the near filter changed the gas");
    assert!(
        sparse > 500 && none == 0 && builds > 5,
        "{sparse} {none} {builds}"
    );
    let (filtered, sparse, _) = near_run::<Yoshida4>(&gas, false, 500, dt);
    let (whole, _, _) = near_run::<Yoshida4>(&gas, true, 500, dt);
    assert!(
        filtered == whole,
        "yoshida4: the near filter changed the gas"
    );
    assert!(sparse > 100, "yoshida4: {sparse}");
    let rest = FccBed {
        cells: [5, 5, 5],
        overlap: -2e-4,
        ..Default::default()
    }
    .build()
    .unwrap();
    let dt = crate::auto_dt(&rest);
    let (filtered, sparse, builds) = near_run::<Verlet>(&rest, false, 50, dt);
    let (whole, _, _) = near_run::<Verlet>(&rest, true, 50, dt);
    assert!(filtered == whole, "the near filter changed the bed at rest");
    assert_eq!((sparse, builds), (50, 1));
}
