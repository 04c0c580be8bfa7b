//! The internal energy at t = 0 of a pre-compressed start (`docs/MODEL.md` §Initial state):
//! a start on the reference isentrope gives all its stored energy back as motion, a cold
//! (U = 0) start gives back that energy divided by θ, and a cold start below absolute zero is
//! refused by name instead of giving NaN entropies.

use thermodem::scene::InitialState;
use thermodem::scenes::{fcc_bed, FccBed};
use thermodem::{simulate, Error, ErrorKind, Material, Recorder, RunSettings, Scene, StepperKind};

const R: f64 = 1e-3;

/// Two steel spheres at rest, their centres 2R(1 − 3·10⁻⁴) apart: pre-compressed.
fn squeezed_pair(start: InitialState) -> Scene {
    let mut s = Scene::new();
    s.allow_initial_overlap = true;
    let m = Material::steel_4340();
    let half = R * (1.0 - 3e-4);
    s.add_particle([-half, 0.0, 0.0], [0.0; 3], R, &m, 298.15)
        .unwrap();
    s.add_particle([half, 0.0, 0.0], [0.0; 3], R, &m, 298.15)
        .unwrap();
    s.set_initial_state(start);
    s
}

/// RK4 with events (which land on the separation, so that no step straddles the contact's
/// end) until the pair has flown apart.
fn release(scene: &Scene) -> Recorder {
    let settings = RunSettings {
        stepper: StepperKind::Rk4,
        dt: Some(4e-10),
        events: true,
        t_end: 2e-7,
        ..RunSettings::default()
    };
    let mut rec = Recorder::default();
    simulate(scene, &settings, &mut rec).unwrap();
    rec
}

#[test]
fn a_pair_released_from_the_isentrope_gives_back_its_stored_energy_and_keeps_zero_entropy() {
    let iso = release(&squeezed_pair(InitialState::Isentrope));
    let cold = release(&squeezed_pair(InitialState::Cold));
    let last = iso.time.len() - 1;
    // Out of contact at the end: both back at the rest density.
    let rho0 = Material::steel_4340().density;
    for rec in [&iso, &cold] {
        assert!((rec.density[2 * last] - rho0).abs() < 1e-12 * rho0);
    }
    // The isentrope start stores U_s0 in each sphere: released reversibly, it all becomes
    // kinetic energy and U returns to 0.
    let stored = iso.internal_energy[0] + iso.internal_energy[1];
    assert!(stored > 0.0, "U at t = 0: {stored:e}");
    let kinetic = iso.kinetic_energy[last];
    println!("isentrope: stored {stored:.12e} J, final kinetic {kinetic:.12e} J");
    assert!((kinetic - stored).abs() < 1e-9 * stored);
    for &u in &iso.internal_energy[2 * last..] {
        assert!(u.abs() < 1e-10 * stored, "final U {u:e}");
    }
    // Zero entropy throughout: the history is reversible.
    let c = iso.entropy.iter().fold(0.0f64, |a, s| a.max(s.abs()));
    assert!(c < 1e-12, "largest |S| = {c:e} J/K");
    // A cold start from the same volumes lies σ = −U_s0/θ below the isentrope; σ is kept, so
    // the pair leaves with U = σ and kinetic energy Σ U_s0/θ.
    let mu = rho0_mu(cold.density[0], rho0);
    let theta = Material::steel_4340().eos().theta(mu);
    let ratio = iso.kinetic_energy[last] / cold.kinetic_energy[last];
    println!("mu = {mu:.6e}, theta = {theta:.12}, kinetic ratio {ratio:.12}");
    assert!((ratio - theta).abs() < 1e-9, "{ratio} vs θ = {theta}");
    assert!(cold.entropy[0] < 0.0 && (cold.entropy[2 * last] - cold.entropy[0]).abs() < 1e-12);
}

fn rho0_mu(rho: f64, rho0: f64) -> f64 {
    rho / rho0 - 1.0
}

/// A bed pre-compressed by an overlap of 0.5 % of the diameter (ρ up to 1.22 ρ0): with
/// U = 0 its cold energy exceeds θ m c_p T0, a state below absolute zero that used to run
/// with NaN entropies and temperatures of −500 K.
fn deep_bed() -> Scene {
    fcc_bed(&FccBed {
        cells: [2, 2, 2],
        overlap: 5e-3,
        ..FccBed::default()
    })
    .unwrap()
}

#[test]
fn a_cold_start_below_absolute_zero_is_refused_by_name() {
    let settings = RunSettings {
        t_end: 2e-7,
        ..RunSettings::default()
    };
    let err = simulate(&deep_bed(), &settings, &mut thermodem::NoObserver).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::Scene);
    let Error::BelowAbsoluteZero {
        particle,
        temperature,
        ..
    } = &err
    else {
        panic!("{err}")
    };
    assert!(*particle < 32 && *temperature <= 0.0, "{err}");
    let text = err.to_string();
    assert!(
        text.contains("initial_state") && text.contains("isentrope"),
        "{text}"
    );
    // The same bed on the isentrope runs, and every output is finite and above 0 K.
    let mut bed = deep_bed();
    bed.set_initial_state(InitialState::Isentrope);
    let mut rec = Recorder::default();
    simulate(&bed, &settings, &mut rec).unwrap();
    assert!(rec.entropy.iter().all(|s| s.is_finite()));
    assert!(rec.temperature.iter().all(|&t| t.is_finite() && t > 0.0));
}

#[test]
fn the_initial_state_is_a_scene_file_field() {
    let mut s = squeezed_pair(InitialState::Isentrope);
    let text = s.to_toml_string();
    assert!(text.contains("initial_state = \"isentrope\""), "{text}");
    assert_eq!(
        Scene::from_toml_str(&text).unwrap().initial_state(),
        InitialState::Isentrope
    );
    s.set_initial_state(InitialState::Cold);
    assert!(!s.to_toml_string().contains("initial_state"));
    let bad = text.replace("\"isentrope\"", "\"warm\"");
    let e = Scene::from_toml_str(&bad).unwrap_err().to_string();
    assert!(
        e.contains("scene.initial_state") && e.contains("warm"),
        "{e}"
    );
}
