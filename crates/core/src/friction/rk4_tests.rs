//! RK4 carrying friction in its right-hand side (`friction::rate`): Coulomb's impulse result
//! for gross sliding, and the energy budget of a frictional impact with its convergence
//! order.

use super::wall_tests::{budget_error, run, steel};
use crate::scene::Scene;
use crate::settings::StepperKind;
use crate::state::State;
use nalgebra::Vector3;

/// A sphere of radius 1 cm hits a wall at z = 0 with normal speed vn and tangential speed
/// vt; the wall slides along x at `wall_speed`.
fn oblique_at_wall(mu: f64, vn: f64, vt: f64, wall_speed: f64) -> Scene {
    let r = 0.01;
    let mut s = Scene::new();
    s.add_particle([0.0, 0.0, r + 1e-7], [vt, 0.0, -vn], r, &steel(mu), 298.15)
        .unwrap();
    s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    s.set_wall_friction(0, mu).unwrap();
    if wall_speed != 0.0 {
        s.set_wall_velocity(0, [wall_speed, 0.0, 0.0]).unwrap();
    }
    s
}

/// Gross sliding at a wall with RK4: Δv_t = μ(1+e) v_n and ω' r = (5/2) μ (1+e) v_n, as with
/// Verlet (`friction::tests`), at a fixed wall and at one sliding at 3 m/s along x under the
/// sphere (the law holds in the wall's frame: v_t is taken against the wall).
#[test]
fn rk4_gross_sliding_at_a_wall_follows_coulombs_impulse_law() {
    let (mu, vn, r) = (0.1, 10.0, 0.01);
    for wall_speed in [0.0, 3.0] {
        for tan_theta in [1.0, 2.0, 4.0, 8.0] {
            let vt = vn * tan_theta;
            let s = oblique_at_wall(mu, vn, vt + wall_speed, wall_speed);
            let f = run(&s, StepperKind::Rk4, 2.5e-11, 4e-6, 160000);
            let (_, end, e_end) = f.states.last().unwrap();
            let v = end.momentum[0] / s.mass(0);
            let w = end.rotation.as_ref().unwrap().angular_velocity[0];
            assert!(v.z > 0.0, "the sphere must have left the wall: {v}");
            let e = v.z / vn;
            let want = mu * (1.0 + e) * vn;
            let dvt = vt + wall_speed - v.x;
            let spin = w.y * r;
            let (err_v, err_w) = ((dvt / want - 1.0).abs(), (spin / (2.5 * want) - 1.0).abs());
            let budget = budget_error(&f);
            println!(
                "wall at {wall_speed} m/s, tan θ = {tan_theta}: e = {e:.6}, \
                 Δv_t/μ(1+e)v_n = {:.6}, ω r/(5/2 μ(1+e)v_n) = {:.6}, W = {:.4e} J, \
                 max |E − W − E0| = {budget:.3e} J",
                dvt / want,
                spin / (2.5 * want),
                e_end.wall_work
            );
            assert!(
                err_v < 1e-3 && err_w < 1e-3,
                "tan θ = {tan_theta}: {err_v:e}, {err_w:e}"
            );
            if wall_speed != 0.0 {
                // The sliding wall works on the sphere through the tangential force only.
                assert!(e_end.wall_work.abs() > 0.0);
            }
            let heat = end.rotation.as_ref().unwrap().heat;
            assert!(budget < 1e-3 * heat, "{budget:e} of heat {heat:e}");
        }
    }
    // The budget's order at the wall: the Coulomb limit grows while the contact loads, so
    // a sliding contact switches between stick and slip within every step, and the error is
    // of first order in dt.
    let s = oblique_at_wall(mu, vn, vn, 0.0);
    let errors: Vec<f64> = [2e-10, 1e-10]
        .iter()
        .map(|&dt| budget_error(&run(&s, StepperKind::Rk4, dt, 4e-6, (1e-8 / dt) as u64)))
        .collect();
    let order = (errors[0] / errors[1]).log2();
    println!(
        "rk4 at a wall, tan θ = 1: max |E − W − E0| = {:.3e}, {:.3e} J at dt = 2e-10, \
         1e-10: order {order:.2}",
        errors[0], errors[1]
    );
    assert!(order > 0.9, "order {order}");
}

/// Two spheres in a frictional oblique impact with RK4: kinetic + rotational + internal +
/// tangential energy is conserved to RK4's error, which falls with dt at the order the
/// non-smooth stick–slip switch leaves it; the heat goes into U (entropies never fall),
/// and angular momentum about the origin is conserved to round-off.
#[test]
fn rk4_frictional_impact_keeps_the_energy_budget() {
    let mat = steel(0.3);
    let mut s = Scene::new();
    s.add_particle(
        [-0.0201, 0.004, 0.0],
        [200.0, 0.0, 30.0],
        0.01,
        &mat,
        298.15,
    )
    .unwrap();
    s.add_particle([0.0, 0.0, 0.0], [-100.0, 20.0, 0.0], 0.01, &mat, 298.15)
        .unwrap();
    let mut errors = Vec::new();
    let dts = [2e-9, 1e-9, 5e-10];
    for dt in dts {
        let f = run(&s, StepperKind::Rk4, dt, 1e-5, 10);
        let angular = |st: &State| -> Vector3<f64> {
            let spin = st.rotation.as_ref().unwrap().spin_momentum();
            st.position
                .iter()
                .zip(&st.momentum)
                .map(|(x, p)| x.cross(p))
                .sum::<Vector3<f64>>()
                + spin
        };
        let l0 = angular(&f.states[0].1);
        let max_l = f
            .states
            .iter()
            .map(|(_, st, _)| (angular(st) - l0).norm() / l0.norm())
            .fold(0.0, f64::max);
        let (_, end, e_end) = f.states.last().unwrap();
        let rot = end.rotation.as_ref().unwrap();
        let err = budget_error(&f) / f.states[0].2.total;
        println!(
            "rk4 dt = {dt:e}: max |ΔE|/E0 = {err:.3e}, max |ΔL|/|L| = {max_l:.3e}, heat = \
             {:.6e} J, rotational {:.6e} J",
            rot.heat, e_end.rotational
        );
        assert!(rot.heat > 0.0, "the impact must slide");
        for k in 1..f.entropy.len() {
            for (i, (now, before)) in f.entropy[k].iter().zip(&f.entropy[k - 1]).enumerate() {
                assert!(
                    now - before >= -1e-12,
                    "particle {i}, frame {k}: {before} -> {now}"
                );
            }
        }
        assert!(max_l < 1e-11, "angular momentum error {max_l:e}");
        errors.push(err);
    }
    for k in 0..2 {
        let order = (errors[k] / errors[k + 1]).log2();
        println!(
            "rk4: order {order:.2} between dt = {:e} and {:e}",
            dts[k],
            dts[k + 1]
        );
        assert!(order > 1.8, "order {order}");
    }
    assert!(errors[2] < 1e-9, "energy error {:e}", errors[2]);
}
