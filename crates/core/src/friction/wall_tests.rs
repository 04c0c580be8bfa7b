//! Friction at moving walls: the wall's velocity enters the contact point's relative
//! tangential velocity, and the walls' work includes the tangential forces' work, so that
//! E − W_wall stays the conserved quantity.

use crate::error::Result;
use crate::material::Material;
use crate::observe::{Energy, Frame, Observer};
use crate::scene::Scene;
use crate::settings::{RunSettings, StepperKind};
use crate::state::State;

/// Steel 4340 with G0 = 77 GPa (Steinberg's strength table), ν = 0.29 (test data).
pub(super) fn steel(mu: f64) -> Material {
    Material {
        name: format!("steel-mu{mu}"),
        shear_modulus: Some(77e9),
        poisson_ratio: Some(0.29),
        friction: mu,
        ..Material::steel_4340()
    }
}

/// Every frame's time, state, energy and particle entropies.
#[derive(Default)]
pub(super) struct Frames {
    pub(super) states: Vec<(f64, State, Energy)>,
    pub(super) entropy: Vec<Vec<f64>>,
}

impl Observer for Frames {
    fn frame(&mut self, f: &Frame<'_>) -> Result<()> {
        self.states.push((f.time, f.state.clone(), f.energy));
        self.entropy
            .push((0..f.state.len()).map(|i| f.entropy(i)).collect());
        Ok(())
    }
}

pub(super) fn run(scene: &Scene, stepper: StepperKind, dt: f64, t_end: f64, every: u64) -> Frames {
    let settings = RunSettings {
        stepper,
        dt: Some(dt),
        t_end,
        record_every: every,
        ..RunSettings::default()
    };
    let mut frames = Frames::default();
    crate::simulate(scene, &settings, &mut frames).unwrap();
    frames
}

/// The largest |E − W − E0| over the frames [J].
pub(super) fn budget_error(f: &Frames) -> f64 {
    let e0 = f.states[0].2.total;
    f.states
        .iter()
        .map(|(_, _, e)| (e.total - e.wall_work - e0).abs())
        .fold(0.0, f64::max)
}

/// A steel sphere (r = 1 cm) at rest on a floor under gravity g = 100 m/s², the floor
/// sliding along x at `speed`.
fn sphere_on_a_sliding_floor(mu: f64, speed: f64) -> Scene {
    let r = 0.01;
    let mut s = Scene::new();
    s.add_particle([0.0, 0.0, r], [0.0; 3], r, &steel(mu), 298.15)
        .unwrap();
    s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    s.set_wall_friction(0, mu).unwrap();
    s.set_wall_velocity(0, [speed, 0.0, 0.0]).unwrap();
    s.set_gravity([0.0, 0.0, -100.0]).unwrap();
    s
}

/// A floor sliding at V under a sphere at rest drags it along and spins it up until it rolls
/// on the floor: its angular momentum about the contact line is conserved, so it ends at
/// v = 2V/7, ω r = −5V/7 (ω about −y), the contact point moving with the floor. The slip on
/// the way makes heat; the budget kinetic + rotational + internal + tangential + potential − W
/// closes to the stepper's error, of second order in dt.
#[test]
fn a_sliding_floor_spins_a_sphere_up_to_rolling_and_the_budget_closes() {
    let (mu, speed, r) = (0.3, 0.1, 0.01);
    let s = sphere_on_a_sliding_floor(mu, speed);
    // Rolling after t = 2V/(7 μ g) ≈ 0.95 ms.
    let mut errors = Vec::new();
    // Verlet: RK4 resolves a slip only while the contact slides less per step than its
    // spring's Coulomb length μ F_n/k_t, 2e-11 m here against 1e-8 m per step
    // (`docs/MODEL.md` §Friction and rotation, RK4).
    for stepper in [StepperKind::Verlet] {
        for dt in [1e-7, 5e-8] {
            let f = run(&s, stepper, dt, 2e-3, 100);
            let (_, end, e_end) = f.states.last().unwrap();
            let v = end.momentum[0] / s.mass(0);
            let rot = end.rotation.as_ref().unwrap();
            let w = rot.angular_velocity[0];
            let err = budget_error(&f);
            println!(
                "{stepper} dt = {dt:e}: v/V = {:.6} (2/7 = {:.6}), ω r/V = {:.6} (−5/7), \
                 heat = {:.4e} J, W = {:.4e} J, max |E − W − E0| = {err:.3e} J",
                v.x / speed,
                2.0 / 7.0,
                w.y * r / speed,
                rot.heat,
                e_end.wall_work,
            );
            assert!((v.x / speed / (2.0 / 7.0) - 1.0).abs() < 1e-3, "v = {v}");
            assert!(
                (w.y * r / speed / (-5.0 / 7.0) - 1.0).abs() < 1e-3,
                "ω = {w}"
            );
            assert!(rot.heat > 0.0, "the sphere must slide before it rolls");
            // The floor's work: the kinetic and rotational energy it gave plus the heat.
            let given = e_end.kinetic + e_end.rotational;
            assert!(
                e_end.wall_work > given,
                "W = {:e} must exceed the motion's energy {given:e}",
                e_end.wall_work
            );
            assert!(
                err < 1e-3 * e_end.wall_work,
                "{err:e} of W {:e}",
                e_end.wall_work
            );
            errors.push(err);
        }
    }
    let order = (errors[0] / errors[1]).log2();
    println!("verlet: budget order {order:.2}");
    assert!(order > 1.5, "order {order}");
}
