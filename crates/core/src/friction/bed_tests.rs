//! A packed bed holds: a pile of spheres standing on a floor under gravity, with no side
//! walls, keeps its shape with friction and collapses without (`docs/MODEL.md` §Friction,
//! "A pile holds").

use super::wall_tests::{budget_error, steel, Frames};
use crate::scene::Scene;
use crate::settings::{RunSettings, StepperKind};

/// Radius of the pile's spheres [m] and the gravity [m/s²]: large spheres and a strong
/// gravity make the collapse take few steps of the contact's stable dt.
const R: f64 = 0.05;
const G: f64 = 100.0;

/// A triangular pile in the x–z plane: rows of 4, 3, 2 and 1 touching steel spheres
/// (centres 2R apart, rows √3 R apart, both 1e-9 wider) on a floor at z = 0, with coefficient `mu` between
/// spheres and at the floor, under gravity −z. Returns the scene and the top sphere's index.
fn pile(mu: f64, rows: usize) -> (Scene, usize) {
    let mat = steel(mu);
    let mut s = Scene::new();
    for row in 0..rows {
        let n = rows - row;
        for k in 0..n {
            // A gap of 1e-9 R between neighbours: the scene refuses overlapping spheres.
            let x = (2.0 * k as f64 - (n - 1) as f64) * R * (1.0 + 1e-9);
            let z = R * (1.0 + 1e-9) + row as f64 * 3f64.sqrt() * R * (1.0 + 1e-9);
            s.add_particle([x, 0.0, z], [0.0; 3], R, &mat, 298.15)
                .unwrap();
        }
    }
    s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    s.set_wall_friction(0, mu).unwrap();
    s.set_gravity([0.0, 0.0, -G]).unwrap();
    let top = s.len() - 1;
    (s, top)
}

/// The pyramid of three touching spheres (rows of 2 and 1) stands if and only if the spheres'
/// contacts carry μ ≥ 2 − √3 ≈ 0.268: statics of the lower sphere (torque: equal tangential
/// forces at the floor and at the upper contact; forces: F_t/F_n = 1/(2 + √3) at the upper
/// contact, 0.089 at the floor). Over 50 ms, 1.6 free-fall times of a sphere through its
/// radius (√(2R/g) = 32 ms), the piles with μ = 0.35 and 0.5 keep their top's height within
/// 1e-4 and their base's width within 5e-4, while those with μ = 0 and 0.2 spread on the
/// floor and their tops fall by more than a tenth of their height (figures printed). The
/// frictional runs' budget E − E0 closes within 1e-3 of the potential energy a collapse
/// releases.
#[test]
fn a_frictional_pyramid_holds_above_coulombs_threshold_and_collapses_below() {
    let (dt, t_end) = (2e-6, 0.05);
    let mut released: f64 = 0.0;
    let mut budgets = Vec::new();
    for mu in [0.0, 0.2, 0.35, 0.5] {
        let (s, top) = pile(mu, 2);
        // Without the run's energy-drift stop: the budget of the collapsing piles is printed
        // (their sliding at loads near zero is under-resolved at this dt), the holding
        // piles' is asserted.
        let settings = RunSettings {
            stepper: StepperKind::Verlet,
            dt: Some(dt),
            t_end,
            record_every: 1000,
            energy_tolerance: None,
            ..RunSettings::default()
        };
        let mut f = Frames::default();
        crate::simulate(&s, &settings, &mut f).unwrap();
        let (_, first, e0) = &f.states[0];
        let (_, end, e_end) = f.states.last().unwrap();
        let height = |st: &crate::state::State| st.position[top].z;
        let width = |st: &crate::state::State| st.position[1].x - st.position[0].x;
        let dh = height(end) / height(first) - 1.0;
        let dw = width(end) / width(first) - 1.0;
        let budget = budget_error(&f);
        println!(
            "μ = {mu}: top height {:.6} → {:.6} m ({dh:+.3e}), base width {:.6} → {:.6} m \
             ({dw:+.3e}), max |E − E0| = {budget:.3e} J, heat {:.3e} J",
            height(first),
            height(end),
            width(first),
            width(end),
            end.rotation.as_ref().map_or(0.0, |r| r.heat),
        );
        if mu < 2.0 - 3f64.sqrt() {
            assert!(dh < -0.02, "μ = {mu}: the pyramid must collapse: {dh:e}");
            released = released.max(e0.potential - e_end.potential);
        } else {
            assert!(
                dh.abs() < 1e-4 && dw.abs() < 5e-4,
                "μ = {mu}: moved {dh:e}, {dw:e}"
            );
            budgets.push(budget);
        }
    }
    for b in budgets {
        assert!(b < 1e-3 * released, "budget {b:e} of {released:e}");
    }
}
