//! The free rotor: a clump spinning near its intermediate axis tumbles with the period of
//! Euler–Poinsot's solution; the splitting keeps L to round-off and the energy bounded, and
//! RK4 on the quaternion (renormalised) drifts.

use super::*;
use nalgebra::Quaternion;
use std::f64::consts::PI;

/// Complete elliptic integral of the first kind K(k) = π / (2 AGM(1, √(1 − k²))).
fn elliptic_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0, (1.0 - k * k).sqrt());
    // The AGM converges quadratically: 40 rounds reach round-off for any k < 1.
    for _ in 0..40 {
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    PI / (2.0 * a)
}

/// The period of the body-frame angular velocity of a free rotor (I1 < I2 < I3) with energy
/// e and |L|² = l2 (Landau & Lifshitz, Mechanics §37): T = 4 K(k)/λ, with for L² > 2 E I2
/// λ² = (I3 − I2)(L² − 2 E I1)/(I1 I2 I3), k² = (I2 − I1)(2 E I3 − L²)/((I3 − I2)(L² − 2 E I1)),
/// and indices 1 and 3 swapped for L² < 2 E I2.
fn tumbling_period(i: Vector3<f64>, e: f64, l2: f64) -> f64 {
    let (i1, i2, i3) = if l2 > 2.0 * e * i[1] {
        (i[0], i[1], i[2])
    } else {
        (i[2], i[1], i[0])
    };
    let lambda = ((i3 - i2) * (l2 - 2.0 * e * i1) / (i1 * i2 * i3)).sqrt();
    let k2 = (i2 - i1) * (2.0 * e * i3 - l2) / ((i3 - i2) * (l2 - 2.0 * e * i1));
    4.0 * elliptic_k(k2.sqrt()) / lambda
}

/// A bent trimer of unequal spheres: three distinct principal moments.
fn tumbler() -> Clump {
    let m = |x: f64, y: f64, z: f64, r: f64| Member {
        offset: Vector3::new(x, y, z),
        radius: r,
    };
    Clump::from_members(
        &[
            m(0.0, 0.0, 0.0, 1.0),
            m(1.2, 0.3, 0.0, 0.8),
            m(-0.2, 1.0, 0.4, 0.6),
        ],
        1.0,
    )
    .unwrap()
}

/// Spin about the intermediate axis at 1 rad/s, with a small spin about the other two.
fn near_intermediate(clump: &Clump) -> RigidBody {
    let i = clump.moments();
    RigidBody {
        position: Vector3::zeros(),
        momentum: Vector3::zeros(),
        orientation: UnitQuaternion::identity(),
        angular_momentum: Vector3::new(0.01, 1.0, 0.01).component_mul(&i),
    }
}

fn energy(b: &RigidBody, i: Vector3<f64>) -> f64 {
    b.kinetic_energy(1.0, i)
}

/// Times at which π2 changes sign, by linear interpolation between steps.
struct Run {
    crossings: Vec<f64>,
    /// max |E − E0|/E0 over the first and the last tenth of the run.
    energy_error: (f64, f64),
    /// max |L − L0|/|L0|.
    momentum_error: f64,
}

fn run(clump: &Clump, dt: f64, steps: usize, step: impl Fn(&mut RigidBody, f64)) -> Run {
    let i = clump.moments();
    let mut b = near_intermediate(clump);
    let (e0, l0) = (energy(&b, i), b.world_angular_momentum());
    let mut out = Run {
        crossings: Vec::new(),
        energy_error: (0.0, 0.0),
        momentum_error: 0.0,
    };
    for n in 0..steps {
        let before = b.angular_momentum[1];
        step(&mut b, dt);
        let after = b.angular_momentum[1];
        if before.signum() != after.signum() {
            out.crossings
                .push(dt * (n as f64 + before / (before - after)));
        }
        let de = (energy(&b, i) / e0 - 1.0).abs();
        if n < steps / 10 {
            out.energy_error.0 = out.energy_error.0.max(de);
        } else if n >= steps - steps / 10 {
            out.energy_error.1 = out.energy_error.1.max(de);
        }
        out.momentum_error = out
            .momentum_error
            .max((b.world_angular_momentum() - l0).norm() / l0.norm());
    }
    out
}

/// Successive crossings of π2 are half a period apart.
fn measured_period(crossings: &[f64]) -> f64 {
    let n = crossings.len();
    assert!(
        n >= 3,
        "only {n} sign changes of pi_2: the body does not tumble"
    );
    2.0 * (crossings[n - 1] - crossings[0]) / (n - 1) as f64
}

#[test]
fn a_clump_near_its_intermediate_axis_tumbles_with_euler_poinsot_period() {
    let clump = tumbler();
    let i = clump.moments();
    let b = near_intermediate(&clump);
    let expected = tumbling_period(i, energy(&b, i), b.angular_momentum.norm_squared());
    let dt = 1e-3;
    let steps = (3.2 * expected / dt) as usize;
    assert!(steps >= 100_000, "{steps}");
    let out = run(&clump, dt, steps, |b, h| free_rotor(b, i, h));
    let period = measured_period(&out.crossings);
    let rel = (period / expected - 1.0).abs();
    eprintln!(
        "moments {i:?}, T = {expected} s analytic, {period} s measured (rel. {rel:e}), {steps} steps; \
         energy error {:e} / {:e} (first / last tenth), |L| error {:e}",
        out.energy_error.0, out.energy_error.1, out.momentum_error
    );
    assert!(rel < 1e-4, "period error {rel:e}");
    assert!(
        out.momentum_error < 1e-12,
        "L error {:e}",
        out.momentum_error
    );
    assert!(
        out.energy_error.1 < 1e-5,
        "energy error {:e}",
        out.energy_error.1
    );
}

/// One RK4 step of Euler's equations π' = π × Ω and q' = ½ q (0, Ω), Ω = π/I, with the
/// quaternion renormalised after the step.
fn rk4_step(b: &mut RigidBody, i: Vector3<f64>, h: f64) {
    let rate = |q: &Quaternion<f64>, p: &Vector3<f64>| {
        let w = p.component_div(&i);
        (q * Quaternion::from_imag(w) * 0.5, p.cross(&w))
    };
    let (q0, p0) = (*b.orientation.quaternion(), b.angular_momentum);
    let (k1q, k1p) = rate(&q0, &p0);
    let (k2q, k2p) = rate(&(q0 + k1q * (0.5 * h)), &(p0 + k1p * (0.5 * h)));
    let (k3q, k3p) = rate(&(q0 + k2q * (0.5 * h)), &(p0 + k2p * (0.5 * h)));
    let (k4q, k4p) = rate(&(q0 + k3q * h), &(p0 + k3p * h));
    let q = q0 + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
    b.orientation = UnitQuaternion::new_normalize(q);
    b.angular_momentum = p0 + (k1p + k2p * 2.0 + k3p * 2.0 + k4p) * (h / 6.0);
}

#[test]
fn the_splitting_keeps_the_energy_bounded_where_rk4_drifts() {
    let clump = tumbler();
    let i = clump.moments();
    let (dt, steps) = (0.05, 100_000);
    let split = run(&clump, dt, steps, |b, h| free_rotor(b, i, h));
    let rk4 = run(&clump, dt, steps, |b, h| rk4_step(b, i, h));
    eprintln!(
        "dt = {dt}, {steps} steps: splitting energy error {:e} / {:e}, |L| {:e}; \
         RK4 {:e} / {:e}, |L| {:e} (first / last tenth)",
        split.energy_error.0,
        split.energy_error.1,
        split.momentum_error,
        rk4.energy_error.0,
        rk4.energy_error.1,
        rk4.momentum_error
    );
    // Bounded: no growth from the first tenth of the run to the last.
    assert!(
        split.energy_error.1 < 1.05 * split.energy_error.0,
        "{:?}",
        split.energy_error
    );
    assert!(split.momentum_error < 1e-12);
    // RK4 drifts: its (4th-order, so smaller) energy error grows through the run, and its
    // angular momentum, which the splitting keeps to round-off, drifts with it.
    assert!(
        rk4.energy_error.1 > 3.0 * rk4.energy_error.0,
        "{:?}",
        rk4.energy_error
    );
    assert!(
        rk4.momentum_error > 1e4 * split.momentum_error,
        "{:e}",
        rk4.momentum_error
    );
}

#[test]
fn the_splitting_is_second_order() {
    let clump = tumbler();
    let i = clump.moments();
    let t = 10.0;
    let at = |dt: f64| {
        let mut b = near_intermediate(&clump);
        for _ in 0..(t / dt).round() as usize {
            free_rotor(&mut b, i, dt);
        }
        b
    };
    let reference = at(1e-4);
    let err = |dt: f64| {
        let b = at(dt);
        (b.orientation.inverse() * reference.orientation).angle()
            + (b.angular_momentum - reference.angular_momentum).norm()
                / reference.angular_momentum.norm()
    };
    let (e1, e2) = (err(0.02), err(0.01));
    let order = (e1 / e2).log2();
    eprintln!("errors at t = {t}: {e1:e} (dt 0.02), {e2:e} (dt 0.01): order {order:.3}");
    assert!((order - 2.0).abs() < 0.1, "order {order}");
}

#[test]
fn a_kicked_body_gains_the_impulse_and_its_angular_momentum() {
    let clump = tumbler();
    let (m, i) = (clump.mass(), clump.moments());
    let mut b = clump.place(
        Vector3::zeros(),
        UnitQuaternion::from_euler_angles(0.2, 0.4, -0.3),
        Vector3::zeros(),
        Vector3::zeros(),
    );
    let (f, tau, h) = (
        Vector3::new(1.0, 0.0, 0.0),
        Vector3::new(0.0, 0.0, 2.0),
        0.5,
    );
    b.kick(f, tau, h);
    assert!((b.momentum - f * h).norm() < 1e-15);
    assert!((b.world_angular_momentum() - tau * h).norm() < 1e-14);
    // The drift moves the centre by h P/M and keeps L.
    let x0 = b.position;
    b.drift(m, i, h);
    assert!((b.position - x0 - f * (h * h / m)).norm() < 1e-14);
    assert!((b.world_angular_momentum() - tau * h).norm() < 1e-14);
}

/// Kick–drift–kick sub-steps of weights `weights` (one: Verlet; the triple jump: Yoshida's
/// fourth order) of a clump whose members are tied to fixed anchors by linear springs of
/// stiffness κ, V = Σ ½ κ |x_k − a_k|²: the torques of the member forces enter through the
/// kicks of π. Returns max |E − E0|/E0 over the first and the last tenth of `steps`.
fn tethered(clump: &Clump, dt: f64, steps: usize, weights: &[f64]) -> (f64, f64) {
    let (m, i, kappa) = (clump.mass(), clump.moments(), 50.0);
    let mut b = clump.place(
        Vector3::zeros(),
        UnitQuaternion::identity(),
        Vector3::new(0.3, -0.2, 0.1),
        Vector3::new(0.5, 1.0, -0.7),
    );
    let anchors: Vec<_> = (0..clump.members().len())
        .map(|k| clump.member_motion(&b, k).0 + Vector3::new(0.05 * k as f64, 0.1, -0.02))
        .collect();
    let forces = |b: &RigidBody| -> (Vec<Vector3<f64>>, f64) {
        let mut v = 0.0;
        let f = anchors
            .iter()
            .enumerate()
            .map(|(k, a)| {
                let s = clump.member_motion(b, k).0 - a;
                v += 0.5 * kappa * s.norm_squared();
                -s * kappa
            })
            .collect();
        (f, v)
    };
    let (mut f, v0) = forces(&b);
    let e0 = b.kinetic_energy(m, i) + v0;
    let mut err = (0.0f64, 0.0f64);
    let mut v = v0;
    for n in 0..steps {
        for w in weights {
            let h = w * dt;
            let (ft, tau) = clump.resultant(&b, &f);
            b.kick(ft, tau, 0.5 * h);
            b.drift(m, i, h);
            (f, v) = forces(&b);
            let (ft, tau) = clump.resultant(&b, &f);
            b.kick(ft, tau, 0.5 * h);
        }
        let de = ((b.kinetic_energy(m, i) + v) / e0 - 1.0).abs();
        if n < steps / 10 {
            err.0 = err.0.max(de);
        } else if n >= steps - steps / 10 {
            err.1 = err.1.max(de);
        }
    }
    err
}

#[test]
fn kick_drift_kick_with_torques_keeps_the_energy_bounded_at_second_order() {
    let clump = tumbler();
    let coarse = tethered(&clump, 2e-3, 100_000, &[1.0]);
    let fine = tethered(&clump, 1e-3, 200_000, &[1.0]);
    let order = (coarse.1 / fine.1).log2();
    eprintln!(
        "tethered clump: energy error {coarse:?} (dt 2e-3), {fine:?} (dt 1e-3), order {order:.3}"
    );
    assert!(
        coarse.1 < 1.5 * coarse.0 && fine.1 < 1.5 * fine.0,
        "{coarse:?} {fine:?}"
    );
    assert!((order - 2.0).abs() < 0.2, "order {order}");
}

#[test]
fn the_triple_jump_of_the_rigid_body_step_is_fourth_order() {
    // Yoshida (1990): w1 = 1/(2 − 2^(1/3)), w0 = 1 − 2 w1.
    let w1 = 1.0 / (2.0 - 2f64.cbrt());
    let weights = [w1, 1.0 - 2.0 * w1, w1];
    let clump = tumbler();
    let coarse = tethered(&clump, 2e-2, 10_000, &weights);
    let fine = tethered(&clump, 1e-2, 20_000, &weights);
    let order = (coarse.1 / fine.1).log2();
    eprintln!("tethered clump, triple jump: energy error {coarse:?} (dt 2e-2), {fine:?} (dt 1e-2), order {order:.3}");
    assert!(
        coarse.1 < 1.5 * coarse.0 && fine.1 < 1.5 * fine.0,
        "{coarse:?} {fine:?}"
    );
    assert!((order - 4.0).abs() < 0.3, "order {order}");
}
