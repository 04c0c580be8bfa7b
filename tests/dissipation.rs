//! The optional bulk viscosity (paper eq. 5's non-conservative f): irreversible impact
//! heating with kinetic plus internal energy still conserved.

use proptest::prelude::*;
use thermodem::material::Dissipation;
use thermodem::{simulate, Material, Recorder, RunSettings, Scene, StepperKind, Summary};

/// LS-DYNA's default bulk-viscosity coefficients (quadratic 1.5, linear 0.06).
const LSDYNA: Dissipation = Dissipation {
    linear: 0.06,
    quadratic: 1.5,
};

fn viscous_steel(d: Dissipation) -> Material {
    Material {
        name: "steel-4340-viscous".into(),
        dissipation: Some(d),
        ..Material::steel_4340()
    }
}

fn paper_with(d: Dissipation, v0: f64) -> Scene {
    let mut s = Scene::new();
    let m = viscous_steel(d);
    s.add_particle([-0.0225, 0.0, 0.0], [v0, 0.0, 0.0], 0.02, &m, 298.15)
        .unwrap();
    s.add_particle([0.0225, 0.0, 0.0], [-v0, 0.0, 0.0], 0.02, &m, 298.15)
        .unwrap();
    s.run.t_end = 25e-6;
    s
}

fn run(
    scene: &Scene,
    stepper: StepperKind,
    dt: Option<f64>,
    rtol: Option<f64>,
    events: bool,
    rec: &mut Recorder,
) -> Summary {
    let settings = RunSettings {
        stepper,
        dt,
        rtol,
        events,
        record_every: 1,
        energy_tolerance: None,
        ..scene.run.clone()
    };
    simulate(scene, &settings, rec).unwrap()
}

#[test]
fn paper_example_with_dissipation_leaves_hot_spheres_and_conserves_energy() {
    let scene = paper_with(LSDYNA, 250.0);
    // The viscous pressure switches on at contact onset and off at the pressure peak (V' = 0):
    // the right-hand side is not smooth there. Event-driven runs land on both and conserve
    // energy to 1e-9 and better; fixed steps across the kink are limited to low order (below).
    for (kind, dt, rtol, events, energy_tol) in [
        (StepperKind::Dop853, None, Some(1e-12), true, 1e-9),
        (StepperKind::Rk4, None, Some(1e-11), true, 1e-9),
        (StepperKind::Yoshida4, None, Some(1e-11), true, 1e-9),
        (StepperKind::Rk4, Some(1e-9), None, false, 1e-7),
        (StepperKind::Verlet, Some(1e-9), None, false, 1e-5),
        (StepperKind::Yoshida4, Some(1e-9), None, false, 1e-5),
    ] {
        let mut rec = Recorder::default();
        let s = run(&scene, kind, dt, rtol, events, &mut rec);
        let e = (s.final_velocities[1][0] - s.final_velocities[0][0]) / 500.0;
        let last = rec.frames() - 1;
        let t_final = [rec.temperature[last * 2], rec.temperature[last * 2 + 1]];
        println!("{kind} events={events}: restitution {e:.6}, final T {:.4} K {:.4} K, max |ΔE|/E {:.2e}", t_final[0], t_final[1], s.max_energy_error);
        assert!(s.contact_end.is_some(), "{kind}: spheres did not separate");
        assert!(e > 0.0 && e < 1.0 - 1e-3, "{kind}: restitution {e}");
        assert!(
            t_final.iter().all(|&t| t > 298.15 + 0.1),
            "{kind}: final temperatures {t_final:?}"
        );
        assert!(
            s.max_energy_error <= energy_tol,
            "{kind}: max |ΔE|/E = {:e}",
            s.max_energy_error
        );
        // Heat left behind = kinetic energy lost, to within the run's own energy error.
        let ke_lost = s.initial_energy * (1.0 - e * e);
        let u_left = rec.internal_energy_total[last];
        assert!(
            (u_left - ke_lost).abs() <= (s.max_energy_error + 1e-12) * s.initial_energy,
            "{kind}: U {u_left} vs ΔKE {ke_lost}"
        );
    }
}

#[test]
fn fixed_step_energy_error_converges_across_the_viscous_kink() {
    let scene = paper_with(LSDYNA, 250.0);
    let errs: Vec<f64> = [2e-9, 1e-9, 0.5e-9]
        .iter()
        .map(|&dt| {
            run(
                &scene,
                StepperKind::Rk4,
                Some(dt),
                None,
                false,
                &mut Recorder::default(),
            )
            .max_energy_error
        })
        .collect();
    let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
    println!("rk4 fixed step with dissipation: max |ΔE|/E {errs:?}, orders {orders:?}");
    assert!(orders.iter().all(|&o| o > 1.5), "{orders:?}");
}

/// The symplectic steppers apply the viscosity as an exactly energy-conserving sub-flow
/// D(h/2) ∘ Φ_h ∘ D(h/2); what remains of their energy error comes from fixed steps across the
/// switch-on of q at contact onset and its switch-off at the peak. It converges at least at
/// first order (measured 1.2–2.0); with events it is at the 1e-10 level (above).
#[test]
fn symplectic_steppers_with_dissipation_converge_across_the_viscous_switch() {
    let scene = paper_with(LSDYNA, 250.0);
    for kind in [StepperKind::Verlet, StepperKind::Yoshida4] {
        let errs: Vec<f64> = [2e-9, 1e-9, 0.5e-9]
            .iter()
            .map(|&dt| {
                run(
                    &scene,
                    kind,
                    Some(dt),
                    None,
                    false,
                    &mut Recorder::default(),
                )
                .max_energy_error
            })
            .collect();
        let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        println!("{kind} with dissipation: max |ΔE|/E {errs:?}, orders {orders:?}");
        assert!(orders.iter().all(|&o| o > 0.8), "{kind}: {orders:?}");
    }
}

#[test]
fn conservative_model_has_zero_entropy_production() {
    let mut rec = Recorder::default();
    run(
        &Scene::paper(),
        StepperKind::Dop853,
        None,
        Some(1e-12),
        true,
        &mut rec,
    );
    let smax = rec.entropy.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    // Scale: m c_p = 146 J/K; an entropy of 1e-9 J/K is a σ of ~3e-7 J of the 15 kJ exchanged.
    assert!(smax < 1e-9, "max |S| = {smax:e} J/K");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, .. ProptestConfig::default() })]
    /// Over random two- and three-sphere scenes with random viscosities (including none), each
    /// particle's entropy never decreases beyond the integrator's noise floor: an error of
    /// rtol·E0 in U is an entropy error of rtol·E0/T0, and the bound is ten times that.
    #[test]
    fn entropy_never_decreases(n in 2usize..=3, v in 100.0f64..800.0, lin in 0.0f64..0.5, quad in 0.0f64..3.0, off in -0.5f64..0.5, r2 in 0.01f64..0.03) {
        let m = viscous_steel(Dissipation { linear: lin, quadratic: quad });
        let mut s = Scene::new();
        s.add_particle([0.0, 0.0, 0.0], [v, 0.0, 0.0], 0.02, &m, 298.15).unwrap();
        s.add_particle([0.02 + r2 + 1e-3, off * (0.02 + r2), 0.0], [-v * 0.5, 0.0, 0.0], r2, &m, 298.15).unwrap();
        if n == 3 {
            s.add_particle([0.02 + 2.0 * r2 + 0.03, 0.0, 0.0], [-v, 0.0, 0.0], 0.015, &m, 310.0).unwrap();
        }
        s.run.t_end = 40e-6;
        let mut rec = Recorder::default();
        let sum = run(&s, StepperKind::Dop853, None, Some(1e-10), true, &mut rec);
        let floor = 10.0 * 1e-10 * sum.initial_energy / 298.15;
        for i in 0..n {
            for k in 1..rec.frames() {
                let (a, b) = (rec.entropy[(k - 1) * n + i], rec.entropy[k * n + i]);
                prop_assert!(b >= a - floor, "particle {} frame {}: S {} -> {} (floor {})", i, k, a, b, floor);
            }
        }
        prop_assert!(sum.max_energy_error < 1e-8, "max |ΔE|/E = {}", sum.max_energy_error);
    }
}
