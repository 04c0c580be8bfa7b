//! Friction across periodic boundaries (`docs/MODEL.md` §Periodic boundaries, "Friction"): a
//! contact with a ghost is the contact with its real particle, its spring is kept by the pair
//! and the whole boxes between them, through wrapping and list rebuilds.

use super::wall_tests::{budget_error, run, steel, Frames};
use crate::scene::Scene;
use crate::settings::{RunSettings, StepperKind};
use crate::state::State;
use nalgebra::Vector3;

/// The periodic box's side [m] (periodic along x, y and z from 0).
const L: f64 = 0.1;

/// The oblique frictional impact of `friction::tests` (two steel spheres of 1 cm, μ = 0.3,
/// 200 and −100 m/s along x, 30 m/s along z for the first, 20 m/s along y for the second;
/// the first spun), with the second sphere's centre at `at`, in the periodic box: every
/// coordinate wrapped into [0, L).
fn impact(at: [f64; 3]) -> Scene {
    let mat = steel(0.3);
    let mut s = Scene::new();
    let a = [at[0] - 0.0201, at[1] + 0.004, at[2]];
    let wrap = |x: [f64; 3]| x.map(|c: f64| c.rem_euclid(L));
    s.add_particle(wrap(a), [200.0, 0.0, 30.0], 0.01, &mat, 298.15)
        .unwrap();
    s.add_particle(wrap(at), [-100.0, 20.0, 0.0], 0.01, &mat, 298.15)
        .unwrap();
    s.set_angular_velocity(0, [3e3, -2e3, 1e3]).unwrap();
    for a in 0..3 {
        s.set_periodic(a, 0.0, L).unwrap();
    }
    s
}

/// The second sphere's centre for the impact across three faces: the first sphere starts
/// across x = 0 from it, and starts at z = L − 30 m/s × 2 µs, so that it crosses the face
/// z = L 2 µs in, while the two touch (from 0.33 µs on, for some microseconds).
const EDGE: [f64; 3] = [0.01, 0.098, L - 6e-5];

/// Σ x × p + I ω of `st` with `positions` for x.
fn angular(st: &State, positions: &[Vector3<f64>]) -> Vector3<f64> {
    let spin = st.rotation.as_ref().unwrap().spin_momentum();
    positions
        .iter()
        .zip(&st.momentum)
        .map(|(x, p)| x.cross(p))
        .sum::<Vector3<f64>>()
        + spin
}

/// The two spheres as one pair: the second at its image nearest the first.
fn pair_positions(st: &State) -> Vec<Vector3<f64>> {
    let d = st.position[1] - st.position[0];
    let m = d.map(|c| c - L * (c / L).round());
    vec![st.position[0], st.position[0] + m]
}

/// The same oblique frictional impact in the middle of the box and across three of its
/// faces at once (the first sphere starts across x = 0 from the second, and crosses z = L
/// while the two touch, so that its spring lives through a wrap and list rebuilds) gives
/// the same velocities, spins, internal energies, tangential energy and frictional heat to
/// round-off, with Verlet, Yoshida4 and RK4. Angular momentum about a fixed point: the pair
/// taken at its nearest images keeps it to round-off; the state's own (unwrapped)
/// positions, 0.1 m apart across x, do not (the contact forces act on the two sides of the
/// box: the change is the image shift × the impulse).
#[test]
fn a_frictional_impact_across_the_faces_equals_one_in_the_middle() {
    let (at_mid, at_edge) = ([0.06, 0.05, 0.05], EDGE);
    let (mid, edge) = (impact(at_mid), impact(at_edge));
    let moved = Vector3::from(at_edge) - Vector3::from(at_mid);
    for (stepper, dt) in [
        (StepperKind::Verlet, 1e-9),
        (StepperKind::Yoshida4, 1e-9),
        (StepperKind::Rk4, 5e-10),
    ] {
        let every = (1e-6 / dt) as u64;
        let (a, b) = (
            run(&mid, stepper, dt, 1e-5, every),
            run(&edge, stepper, dt, 1e-5, every),
        );
        assert_eq!(a.states.len(), b.states.len());
        let mut tangential: f64 = 0.0;
        let mut de: f64 = 0.0;
        let (mut l_pair, mut l_own): (f64, f64) = (0.0, 0.0);
        let l0_pair = angular(&b.states[0].1, &pair_positions(&b.states[0].1));
        let l0_own = angular(&b.states[0].1, &b.states[0].1.position);
        for ((_, sa, ea), (_, sb, eb)) in a.states.iter().zip(&b.states) {
            let (ra, rb) = (sa.rotation.as_ref().unwrap(), sb.rotation.as_ref().unwrap());
            for i in 0..2 {
                let (va, vb) = (sa.momentum[i] / mid.mass(i), sb.momentum[i] / mid.mass(i));
                assert!((va - vb).norm() < 1e-9 * 200.0, "{stepper}: v {va} vs {vb}");
                let (wa, wb) = (ra.angular_velocity[i], rb.angular_velocity[i]);
                assert!((wa - wb).norm() < 1e-9 * 1e5, "{stepper}: ω {wa} vs {wb}");
                let (ua, ub) = (sa.internal_energy[i], sb.internal_energy[i]);
                assert!(
                    (ua - ub).abs() < 1e-9 * ea.total,
                    "{stepper}: U {ua} vs {ub}"
                );
                // Positions: the same up to the move and whole boxes.
                let d = sb.position[i] - sa.position[i] - moved;
                let rest = d.map(|c| c - L * (c / L).round());
                assert!(rest.norm() < 1e-12, "{stepper}: positions differ by {rest}");
            }
            assert!((ea.tangential - eb.tangential).abs() < 1e-9 * ea.total);
            assert!(
                (ra.heat - rb.heat).abs() < 1e-9 * ea.total,
                "{stepper}: heat"
            );
            de = de.max((ea.total - eb.total).abs() / ea.total);
            tangential = tangential.max(eb.tangential);
            let lp = angular(sb, &pair_positions(sb));
            l_pair = l_pair.max((lp - l0_pair).norm() / l0_pair.norm());
            l_own = l_own.max((angular(sb, &sb.position) - l0_own).norm() / l0_own.norm());
        }
        let (_, end, _) = b.states.last().unwrap();
        let rot = end.rotation.as_ref().unwrap();
        println!(
            "{stepper}: heat {:.6e} J, peak tangential energy {tangential:.4e} J, \
             max |ΔL|/|L| at the nearest images {l_pair:.3e}, at the own positions {l_own:.3e}, \
             max |E_edge − E_mid|/E {de:.3e}",
            rot.heat
        );
        // Round-off: the two frames' positions (0.05 m against 0.09 m) round differently.
        assert!(de < 1e-11, "{stepper}: energies differ by {de:e}");
        assert!(
            rot.heat > 0.0 && tangential > 0.0,
            "{stepper}: the impact slides"
        );
        assert!(l_pair < 1e-11, "{stepper}: {l_pair:e}");
        assert!(l_own > 1e-3, "{stepper}: {l_own:e}");
        // The first sphere crossed z = L during the run.
        assert!(end.position[0].z > L, "{}", end.position[0].z);
    }
}

/// A frictional granular gas in a fully periodic box: 64 spheres of 1 to 2 mm at 50 m/s,
/// spun at 10⁴ rad/s, a fifth of the volume.
fn frictional_gas() -> (Scene, f64) {
    let gas = crate::scenes::GranularGas {
        n: 64,
        radius_min: 1e-3,
        radius_max: 2e-3,
        volume_fraction: 0.2,
        rms_speed: 50.0,
        seed: 3,
        material: steel(0.4),
        ..crate::scenes::GranularGas::default()
    }
    .build()
    .unwrap();
    let side = gas.walls().iter().map(|w| w.point.x).fold(0.0, f64::max);
    let mut s = Scene::new();
    let m = gas.materials()[0].clone();
    for i in 0..gas.len() {
        let (x, v) = (gas.positions()[i], gas.velocities()[i]);
        s.add_particle(x.into(), v.into(), gas.radii()[i], &m, 298.15)
            .unwrap();
        let a = i as f64 * 2.399_963_229_728_653;
        s.set_angular_velocity(i, [1e4 * a.cos(), 1e4 * a.sin(), 5e3 * (0.7 * a).cos()])
            .unwrap();
    }
    for a in 0..3 {
        s.set_periodic(a, 0.0, side).unwrap();
    }
    (s, side)
}

fn momentum(st: &State) -> Vector3<f64> {
    st.momentum.iter().sum()
}

/// The frictional periodic gas conserves linear momentum to round-off with every stepper,
/// and keeps the energy budget (kinetic + rotational + internal + tangential) bounded, below
/// 1e-3, with Verlet and Yoshida4; slip heats the spheres, and no sphere's
/// entropy falls. RK4's budget is printed, not asserted, and the run's energy guard is off
/// for it: the gas's contacts slide farther per step than their springs' Coulomb lengths,
/// which RK4 does not resolve (`docs/MODEL.md` §Friction, RK4).
#[test]
fn a_frictional_periodic_gas_keeps_momentum_and_the_energy_budget() {
    let (s, side) = frictional_gas();
    let t_end = 40e-6;
    let p_scale: f64 = (0..s.len())
        .map(|i| s.mass(i) * s.velocities()[i].norm())
        .sum();
    let mut budgets = Vec::new();
    for (stepper, dt) in [
        (StepperKind::Verlet, 2e-9),
        (StepperKind::Verlet, 1e-9),
        (StepperKind::Yoshida4, 2e-9),
        (StepperKind::Yoshida4, 1e-9),
        (StepperKind::Rk4, 1e-9),
    ] {
        let settings = RunSettings {
            stepper,
            dt: Some(dt),
            t_end,
            record_every: (1e-6 / dt) as u64,
            energy_tolerance: None,
            ..RunSettings::default()
        };
        let mut f = Frames::default();
        crate::simulate(&s, &settings, &mut f).unwrap();
        let p0 = momentum(&f.states[0].1);
        let dp = f
            .states
            .iter()
            .map(|(_, st, _)| (momentum(st) - p0).norm())
            .fold(0.0, f64::max);
        let e0 = f.states[0].2.total;
        let budget = budget_error(&f) / e0;
        let (_, end, _) = f.states.last().unwrap();
        let rot = end.rotation.as_ref().unwrap();
        // Spheres crossed the faces (the state's positions are unwrapped).
        let crossed = end
            .position
            .iter()
            .any(|x| x.iter().any(|&c| !(0.0..side).contains(&c)));
        println!(
            "{stepper} dt = {dt:e}: |ΔP|/Σ m|v| = {:.3e}, max |ΔE|/E0 = {budget:.3e}, \
             heat {:.4e} J of E0 = {e0:.4e} J",
            dp / p_scale,
            rot.heat
        );
        assert!(crossed, "{stepper}: no sphere crossed a face");
        assert!(rot.heat > 0.0, "{stepper}: the gas's collisions slide");
        assert!(dp / p_scale < 1e-13, "{stepper}: {:e}", dp / p_scale);
        if stepper != StepperKind::Rk4 {
            assert!(budget < 1e-3, "{stepper}: {budget:e}");
            budgets.push(budget);
        }
        for k in 1..f.entropy.len() {
            for (now, before) in f.entropy[k].iter().zip(&f.entropy[k - 1]) {
                assert!(now - before >= -1e-12, "{stepper}: {before} -> {now}");
            }
        }
    }
    // The budget error does not fall with dt here (Verlet 5.3e-5 at 2 ns, 4.7e-5 at 1 ns):
    // most of it is one jump, 3.2e-4 J at t ≈ 36 µs at both steps, in a collision where the
    // frictionless gas jumps too (by 3.6e-5 and 1.1e-5 of E0 at 2 and 1 ns). Printed, not
    // asserted (`docs/MODEL.md` §Periodic boundaries, "Friction").
    println!("symplectic budget errors {budgets:?}");
}

/// A frictional periodic run split at a checkpoint equals the whole run in every bit, with
/// springs loaded at the split: the impact across the faces split in mid-contact (its
/// spring across x = 0: its entry's whole boxes are not 0), with Verlet, Yoshida4 and RK4,
/// and the gas with Verlet.
#[test]
fn a_frictional_periodic_run_resumes_bit_for_bit() {
    let (gas, _) = frictional_gas();
    let edge = impact(EDGE);
    for (s, stepper, dt, steps) in [
        (&edge, StepperKind::Verlet, 1e-9, 4000.0),
        (&edge, StepperKind::Yoshida4, 1e-9, 4000.0),
        (&edge, StepperKind::Rk4, 5e-10, 8000.0),
        (&gas, StepperKind::Verlet, 2e-9, 4000.0),
    ] {
        let settings = RunSettings {
            stepper,
            dt: Some(dt),
            t_end: steps * dt,
            record_every: 100,
            ..RunSettings::default()
        };
        let whole = {
            let mut f = Frames::default();
            crate::simulate(s, &settings, &mut f).unwrap();
            f
        };
        let dir = std::env::temp_dir().join(format!(
            "thermodem-periodic-friction-{}-{stepper}-{}",
            std::process::id(),
            s.len()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.ckpt");
        let first = RunSettings {
            t_end: 0.5 * steps * dt,
            checkpoint: Some(path.display().to_string()),
            ..settings.clone()
        };
        crate::simulate(s, &first, &mut crate::NoObserver).unwrap();
        let c = crate::run::Checkpoint::read(&path).unwrap();
        let mut second = Frames::default();
        crate::run::resume(&c, &settings, &mut second).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        let rot = c.state.rotation.as_ref().unwrap();
        let l = rot.springs.layout();
        let across = l
            .image
            .iter()
            .zip(&rot.springs.pair_xi)
            .filter(|(im, xi)| **im != [0; 3] && **xi != Vector3::zeros())
            .count();
        println!(
            "{stepper}: {} springs at the split, {across} across a face",
            rot.springs.len()
        );
        assert!(!rot.springs.is_empty(), "{stepper}: springs at the split");
        if std::ptr::eq(s, &edge) {
            assert!(
                across > 0,
                "{stepper}: the impact's spring is across a face"
            );
        }
        let at = whole
            .states
            .iter()
            .position(|(t, _, _)| *t == c.time)
            .unwrap();
        assert_eq!(whole.states.len() - at, second.states.len());
        for ((ta, sa, ea), (tb, sb, eb)) in whole.states[at..].iter().zip(&second.states) {
            assert_eq!(ta.to_bits(), tb.to_bits());
            assert!(sa == sb, "{stepper}: the states differ at t = {ta:e}");
            assert_eq!(format!("{ea:?}"), format!("{eb:?}"));
        }
    }
}
