//! Heat conduction against closed forms: a held pair, a chain against the discrete diffusion
//! equation and its continuum limit, the entropy, the energy budget with a bath, bad input.

use super::*;
use crate::error::ErrorKind;
use crate::material::Material;
use crate::observe::{Recorder, Summary};
use crate::scene::{InitialState, Scene};
use crate::settings::{RunSettings, StepperKind};
use crate::simulate;

/// Steel 4340's EOS with a test material's shear modulus, Poisson's ratio, conductivity `k`
/// [W/(m K)] and specific heat `c_p` [J/(kg K)]: a small c_p makes a contact's thermal time
/// C/H tens of μs, so that the runs are short (these are test values, not library data).
fn conductor(name: &str, k: f64, c_p: f64) -> Material {
    let mut m = Material::steel_4340();
    m.name = name.to_string();
    m.shear_modulus = Some(8.0e10);
    m.poisson_ratio = Some(0.29);
    m.thermal_conductivity = Some(k);
    m.specific_heat = c_p;
    m
}

/// Fractional overlap of every contact of the pre-compressed scenes: each sphere is shrunk to
/// s = 1 − EPS of its radius at each of its two contacts.
const EPS: f64 = 1e-4;
const R: f64 = 0.01;

/// Spheres of radius R in a row along x between a wall at x = 0 and one past the last, every
/// contact at the same fractional overlap, so that the row is in mechanical equilibrium, on
/// their isentropes (`initial_state = "isentrope"`: T_s = θ T0 for each).
fn row(mats: &[(&Material, f64)]) -> Scene {
    let s1 = 1.0 - EPS;
    let mut s = Scene::new();
    let mut x = R * s1;
    for (m, t0) in mats {
        s.add_particle([x, 0.0, 0.0], [0.0; 3], R, m, *t0).unwrap();
        x += 2.0 * R * s1;
    }
    s.add_wall([0.0; 3], [1.0, 0.0, 0.0]).unwrap();
    s.add_wall([x - R * s1, 0.0, 0.0], [-1.0, 0.0, 0.0])
        .unwrap();
    s.allow_initial_overlap = true;
    s.set_initial_state(InitialState::Isentrope);
    s.set_conduction(true);
    s
}

fn run(s: &Scene, stepper: StepperKind, dt: f64, t_end: f64, frames: u64) -> (Recorder, Summary) {
    let steps = (t_end / dt).round() as u64;
    let settings = RunSettings {
        stepper,
        dt: Some(dt),
        t_end,
        record_every: (steps / frames).max(1),
        energy_tolerance: None,
        ..RunSettings::default()
    };
    let mut rec = Recorder::default();
    let sum = simulate(s, &settings, &mut rec).unwrap();
    (rec, sum)
}

/// T_s of particle `i` in frame `k` (`Properties::entropy_temperature` at the recorded
/// density and internal energy).
fn t_s(props: &Properties, rec: &Recorder, k: usize, i: usize) -> f64 {
    let n = rec.n;
    let v = props.mass[i] / rec.density[k * n + i];
    props.entropy_temperature(i, v, rec.internal_energy[k * n + i])
}

/// The least-squares slope of ln y against t over the points with t in [t0, t1].
fn log_slope(t: &[f64], y: &[f64], (t0, t1): (f64, f64)) -> f64 {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(y)
        .filter(|(t, _)| **t >= t0 && **t <= t1)
        .map(|(t, y)| (*t, y.ln()))
        .collect();
    let m = pts.len() as f64;
    let (st, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mt, my) = (st / m, sy / m);
    let num: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum();
    let den: f64 = pts.iter().map(|p| (p.0 - mt) * (p.0 - mt)).sum();
    num / den
}

/// The total entropy of every frame never falls by more than the mechanical integrator's
/// noise: an error δE in U is an entropy error of δE/T, and the bound is ten times the run's
/// largest energy error over the lowest T_s. Returns the entropy made.
fn entropy_grows(rec: &Recorder, sum: &Summary, t_min: f64) -> f64 {
    let n = rec.n;
    let total = |k: usize| rec.entropy[k * n..(k + 1) * n].iter().sum::<f64>();
    let e_ref = sum.initial_energy.abs().max(1e-300);
    let floor = 10.0 * sum.max_energy_error * e_ref / t_min;
    for k in 1..rec.frames() {
        assert!(
            total(k) >= total(k - 1) - floor,
            "frame {k}: S {} -> {} (floor {floor:e})",
            total(k - 1),
            total(k)
        );
    }
    total(rec.frames() - 1) - total(0)
}

#[test]
fn a_held_pair_relaxes_at_the_conductance_rate_to_the_capacity_weighted_mean() {
    let a = conductor("conductor-a", 4450.0, 0.448);
    let b = conductor("conductor-b", 2000.0, 0.9);
    let s = row(&[(&a, 300.0), (&b, 400.0)]);
    let props = Properties::from_scene(&s);
    let law = Conduction::of_scene(&s).unwrap().unwrap();
    let radius = law.pair_contact_radius(&props, 0, 1);
    // H from the reported contact radius, by the law itself.
    let h = 4.0 * radius / (1.0 / 4450.0 + 1.0 / 2000.0);
    assert!((law.pair_conductance(&props, 0, 1) / h - 1.0).abs() < 1e-15);
    let (c1, c2) = (
        props.mass[0] * props.specific_heat[0],
        props.mass[1] * props.specific_heat[1],
    );
    let rate = h * (1.0 / c1 + 1.0 / c2);
    for stepper in [StepperKind::Verlet, StepperKind::Yoshida4, StepperKind::Rk4] {
        let (rec, sum) = run(&s, stepper, 1e-9, 8.0 / rate, 80);
        let frames = rec.frames();
        let dt: Vec<f64> = (0..frames)
            .map(|k| t_s(&props, &rec, k, 1) - t_s(&props, &rec, k, 0))
            .collect();
        let fit = -log_slope(&rec.time, &dt, (0.0, 3.0 / rate));
        println!(
            "{stepper}: a = {radius:.5} m, H = {h:.4} W/K, rate {rate:.6e} /s, fitted {fit:.6e} /s ({:+.2e})",
            fit / rate - 1.0
        );
        assert!(
            (fit / rate - 1.0).abs() < 0.01,
            "{stepper}: fitted rate {fit:e}, expected {rate:e}"
        );
        // The common final temperature is the capacity-weighted mean of the start's.
        let mean = (c1 * t_s(&props, &rec, 0, 0) + c2 * t_s(&props, &rec, 0, 1)) / (c1 + c2);
        let last = frames - 1;
        for i in 0..2 {
            let t = t_s(&props, &rec, last, i);
            println!("  T_s{i} = {t:.6} K, mean {mean:.6} K");
            assert!(
                (t - mean).abs() < 100.0 * (-8.0f64).exp(),
                "{stepper}: T_s{i} = {t}, mean {mean}"
            );
        }
        // Kinetic + internal energy is conserved: the exchange moves U only.
        let e0 = rec.total_energy[0];
        let de = rec
            .total_energy
            .iter()
            .map(|e| (e - e0).abs())
            .fold(0.0, f64::max);
        let moved = c1 * (t_s(&props, &rec, last, 0) - t_s(&props, &rec, 0, 0));
        println!("  max |E - E0| = {de:.3e} J of {moved:.4} J moved");
        assert!(de < 1e-9 * moved, "{stepper}: max |E - E0| = {de:e} J");
        let ds = entropy_grows(&rec, &sum, 300.0);
        assert!(ds > 0.0);
    }
}

/// The slowest decay rate of a row of `n` spheres at a bath of conductance 2H (the wall's
/// contact radius is the pair's, and k_w = ∞) at one end and adiabatic at the other: the
/// matrix (H/C) tridiag(−1, [3, 2, …, 2, 1], −1) has the eigenvectors sin((k − ½) α) with
/// α = (2m + 1)π/(2n), so the slowest rate is (4H/C) sin²(π/(4n)).
fn slowest_rate(h_over_c: f64, n: usize) -> f64 {
    4.0 * h_over_c * (std::f64::consts::PI / (4.0 * n as f64)).sin().powi(2)
}

/// The chain at a bath: its fitted slowest rate, the discrete rate, H/C; asserts the energy
/// budget with the bath's heat and the entropy.
fn chain_rate(n: usize, stepper: StepperKind, dt: f64) -> (f64, f64, f64) {
    let m = conductor("conductor-chain", 4.45e5, 0.448);
    let mut s = row(&vec![(&m, 300.0); n]);
    s.set_wall_temperature(0, 400.0, f64::INFINITY).unwrap();
    let props = Properties::from_scene(&s);
    let law = Conduction::of_scene(&s).unwrap().unwrap();
    let h = law.pair_conductance(&props, 0, 1);
    let h_w = law.wall_conductance(&props, 0, 0).unwrap();
    assert!(
        (h_w / (2.0 * h) - 1.0).abs() < 1e-14,
        "H_w = {h_w}, H = {h}"
    );
    assert_eq!(law.wall_conductance(&props, n - 1, 1), None);
    let h_over_c = h / (props.mass[0] * props.specific_heat[0]);
    let rate = slowest_rate(h_over_c, n);
    let (rec, sum) = run(&s, stepper, dt, 4.0 / rate, 200);
    // The heat still to come in: Σ C (T_w − T_s) decays at the slowest rate once the faster
    // modes (9 times faster and more) have gone.
    let c = props.mass[0] * props.specific_heat[0];
    let deficit: Vec<f64> = (0..rec.frames())
        .map(|k| (0..n).map(|i| c * (400.0 - t_s(&props, &rec, k, i))).sum())
        .collect();
    let fit = -log_slope(&rec.time, &deficit, (1.5 / rate, 4.0 / rate));
    // The bath's heat is in the budget: E − W = E0 with W = −heat_to_walls.
    let (e0, last) = (rec.total_energy[0], rec.frames() - 1);
    let budget = rec.total_energy[last] - rec.wall_work[last] - e0;
    let q_in = -sum.conduction.heat_to_walls;
    assert_eq!(sum.conduction.heat_flow.len(), 2);
    assert_eq!(sum.conduction.heat_flow[1], 0.0);
    assert!((sum.conduction.heat_flow[0] - sum.conduction.heat_to_walls).abs() == 0.0);
    println!(
        "chain n = {n}, {stepper}, dt = {dt:e}: fitted {fit:.6e} /s, discrete {rate:.6e} /s \
         ({:+.2e}); heat in {q_in:.4} J, budget error {budget:.2e} J",
        fit / rate - 1.0
    );
    assert!(
        q_in > 0.0 && budget.abs() < 1e-9 * q_in,
        "budget {budget:e} J of {q_in} J"
    );
    // The summary's extremes of the reported T bracket every frame's, and no sphere's T_s
    // passes the bath's (the exchange never overshoots).
    let t_rec = |f: fn(f64, f64) -> f64, x0| rec.temperature.iter().copied().fold(x0, f);
    assert!(sum.conduction.min_temperature.unwrap() <= t_rec(f64::min, f64::INFINITY));
    assert!(sum.max_temperature >= t_rec(f64::max, f64::NEG_INFINITY));
    let hottest = (0..rec.frames())
        .flat_map(|k| (0..n).map(move |i| (k, i)))
        .map(|(k, i)| t_s(&props, &rec, k, i))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(hottest < 400.0, "T_s = {hottest} K past the bath's 400 K");
    // The particles alone gain entropy at least Q/T_w... and never lose any.
    let ds = entropy_grows(&rec, &sum, 300.0);
    assert!(ds > q_in / 400.0, "ΔS = {ds} J/K, Q/T_w = {}", q_in / 400.0);
    (fit, rate, h_over_c)
}

#[test]
fn a_chain_at_a_bath_relaxes_at_the_discrete_diffusion_rate() {
    for stepper in [StepperKind::Verlet, StepperKind::Rk4] {
        let (fit, rate, _) = chain_rate(8, stepper, 1e-9);
        assert!(
            (fit / rate - 1.0).abs() < 0.01,
            "{stepper}: {fit:e} against {rate:e}"
        );
    }
}

#[test]
fn a_long_chain_relaxes_at_the_continuum_rate() {
    // The continuum limit of the row: a rod of n cells, T fixed at the bath end (half a cell
    // out) and insulated at the other: rate (H/C) (π/(2n))².
    let n = 40;
    let (fit, rate, h_over_c) = chain_rate(n, StepperKind::Rk4, 2e-8);
    let continuum = h_over_c * (std::f64::consts::PI / (2.0 * n as f64)).powi(2);
    println!(
        "continuum {continuum:.6e} /s ({:+.2e} from the discrete)",
        rate / continuum - 1.0
    );
    assert!(
        (fit / continuum - 1.0).abs() < 0.01,
        "{fit:e} against {continuum:e}"
    );
}

#[test]
fn the_exchange_never_overshoots_where_explicit_euler_does() {
    // One pair's step at x = H h (1/C_i + 1/C_j): the closed form leaves ΔT e^(−x) (same
    // sign, smaller); explicit Euler leaves ΔT (1 − x), which overshoots past x = 1 and grows
    // past x = 2.
    let (ci, cj, dt0) = (2.0, 3.0, 10.0);
    let s = 1.0 / ci + 1.0 / cj;
    for x in [1e-6, 0.5, 1.5, 2.5, 50.0] {
        let q = pair_heat(dt0, s, x / s);
        let after = dt0 - q * s;
        assert!(
            (after - dt0 * (-x).exp()).abs() <= 1e-12 * dt0,
            "x = {x}: {after}"
        );
        assert!(after >= 0.0 && after <= dt0);
        let euler = dt0 * (1.0 - x);
        assert_eq!(euler < 0.0, x > 1.0);
    }
}

#[test]
fn conduction_off_builds_nothing_and_a_bath_without_it_is_refused() {
    let m = conductor("conductor-a", 44.5, 448.0);
    let mut s = row(&[(&m, 300.0), (&m, 400.0)]);
    s.set_conduction(false);
    assert!(Conduction::of_scene(&s).unwrap().is_none());
    s.set_wall_temperature(0, 350.0, 10.0).unwrap();
    let e = Conduction::of_scene(&s).unwrap_err();
    assert!(e.to_string().contains("scene.conduction"), "{e}");
}

#[test]
fn bad_conduction_input_is_a_scene_error_naming_the_field() {
    let m = conductor("conductor-a", 44.5, 448.0);
    let mut s = row(&[(&m, 300.0), (&m, 400.0)]);
    for (t, k, field) in [
        (0.0, 1.0, "walls[0].temperature"),
        (-5.0, 1.0, "walls[0].temperature"),
        (f64::NAN, 1.0, "walls[0].temperature"),
        (f64::INFINITY, 1.0, "walls[0].temperature"),
        (300.0, -1.0, "walls[0].conductivity"),
        (300.0, 0.0, "walls[0].conductivity"),
        (300.0, f64::NAN, "walls[0].conductivity"),
    ] {
        let e = s.set_wall_temperature(0, t, k).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Scene);
        assert!(e.to_string().contains(field), "{t}, {k}: {e}");
    }
    for k in [-1.0, 0.0, f64::NAN, f64::INFINITY] {
        let mut bad = m.clone();
        bad.thermal_conductivity = Some(k);
        let e = bad.validate().unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Scene);
        assert!(e.to_string().contains("thermal_conductivity"), "{k}: {e}");
    }
    for field in ["thermal_conductivity", "shear_modulus", "poisson_ratio"] {
        let mut bad = m.clone();
        bad.name = format!("lacks-{field}");
        match field {
            "thermal_conductivity" => bad.thermal_conductivity = None,
            "shear_modulus" => bad.shear_modulus = None,
            _ => bad.poisson_ratio = None,
        }
        let s = row(&[(&bad, 300.0), (&bad, 400.0)]);
        let e = Conduction::of_scene(&s).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::Scene);
        assert!(
            e.to_string().contains(&format!("'{}' {field}", bad.name)),
            "{e}"
        );
    }
    // The file form names them too.
    let text = s.to_toml_string();
    let bad = text.replacen("[[walls]]", "[[walls]]\ntemperature = -3.0", 1);
    let e = Scene::from_toml_str(&bad).unwrap_err();
    assert!(e.to_string().contains("walls[0].temperature"), "{e}");
    s.set_wall_temperature(1, 350.0, f64::INFINITY).unwrap();
    let back = Scene::from_toml_str(&s.to_toml_string()).unwrap();
    assert_eq!(back, s);
    assert!(back.conduction());
}

#[test]
fn event_driven_runs_refuse_conduction() {
    let m = conductor("conductor-a", 44.5, 448.0);
    let s = row(&[(&m, 300.0), (&m, 400.0)]);
    let settings = RunSettings {
        stepper: StepperKind::Dop853,
        rtol: Some(1e-8),
        t_end: 1e-7,
        ..RunSettings::default()
    };
    let e = simulate(&s, &settings, &mut crate::NoObserver).unwrap_err();
    assert!(e.to_string().contains("run.stepper"), "{e}");
}

#[test]
fn heat_conducted_into_a_confined_bed_raises_the_pressures_by_gamma_rho_de() {
    // One sphere of a pre-compressed periodic fcc bed (a box of fixed volume without faces,
    // so that every sphere is in equilibrium and nothing moves without the heat) starts
    // 1000 K hotter (on its isentrope,
    // so with the same U and pressure as the others) and heats its neighbours within a thermal
    // time C/H = 10 ns, far shorter than the contact's acoustic time (t_c = πr/(3c) = 2.3 μs):
    // at t = 20 ns the heat has arrived at fixed volume, and each sphere's pressure has risen
    // by the EOS's ΔP = Γ(μ) ΔU/V0 (Γ ρ ΔE per unit mass). The spheres start to move under
    // the pressure change only as (ω t)²/2 = 9e-5 of the hot sphere's ΔP (ω = π/t_c), so a
    // sphere that took 2 % of its heat or more sees ΔP within 5e-3 of the estimate. Measured
    // against the same run without conduction, which removes the bed's own motion.
    let probe = conductor("conductor-probe", 44.5, 1.0);
    let props0 = {
        let mut s = Scene::new();
        s.add_particle([0.0; 3], [0.0; 3], R, &probe, 300.0)
            .unwrap();
        Properties::from_scene(&s)
    };
    let h = {
        let mut s = row(&[(&probe, 300.0), (&probe, 300.0)]);
        s.set_conduction(true);
        let p = Properties::from_scene(&s);
        Conduction::of_scene(&s)
            .unwrap()
            .unwrap()
            .pair_conductance(&p, 0, 1)
    };
    // c_p for C/H = 10 ns.
    let c_p = 10e-9 * h / props0.mass[0];
    let m = conductor("conductor-fast", 44.5, c_p);
    let params = crate::scenes::FccBed {
        cells: [2, 2, 2],
        radius: R,
        overlap: 1e-4,
        walls: false,
        material: m.clone(),
        temperature: 300.0,
    };
    let bed = params.build().unwrap();
    let centre = bed.positions().iter().sum::<nalgebra::Vector3<f64>>() / bed.len() as f64;
    let hot = (0..bed.len())
        .min_by(|&a, &b| {
            let d = |i: usize| (bed.positions()[i] - centre).norm();
            d(a).total_cmp(&d(b))
        })
        .unwrap();
    let mut s = Scene::new();
    for i in 0..bed.len() {
        let x = bed.positions()[i];
        let t0 = if i == hot { 1300.0 } else { 300.0 };
        s.add_particle([x.x, x.y, x.z], [0.0; 3], R, &m, t0)
            .unwrap();
    }
    for a in 0..3 {
        s.set_periodic(a, 0.0, 2.0 * params.lattice_constant())
            .unwrap();
    }
    s.allow_initial_overlap = true;
    s.set_initial_state(InitialState::Isentrope);
    let mut on = s.clone();
    on.set_conduction(true);
    let (off_rec, off_sum) = run(&s, StepperKind::Verlet, 1e-10, 2e-8, 1);
    let (on_rec, on_sum) = run(&on, StepperKind::Verlet, 1e-10, 2e-8, 1);
    let props = Properties::from_scene(&on);
    let (n, k) = (on_rec.n, on_rec.frames() - 1);
    let eos = m.eos();
    let mut worst: f64 = 0.0;
    let mut heated = 0;
    let du_hot = on_rec.internal_energy[k * n + hot] - off_rec.internal_energy[k * n + hot];
    for i in 0..n {
        let du = on_rec.internal_energy[k * n + i] - off_rec.internal_energy[k * n + i];
        if du.abs() < 0.02 * du_hot.abs() {
            continue;
        }
        heated += 1;
        let mu = on_rec.density[k * n + i] / m.density - 1.0;
        let predicted = eos.gruneisen(mu) * du / props.rest_volume[i];
        let dp = on_rec.pressure[k * n + i] - off_rec.pressure[k * n + i];
        worst = worst.max((dp / predicted - 1.0).abs());
    }
    println!(
        "hot sphere {hot}: ΔU = {du_hot:.4e} J; {heated} spheres heated or cooled, worst |ΔP/(Γ ΔU/V0) − 1| = {worst:.2e}; energy error {:.2e}",
        on_sum.max_energy_error
    );
    assert!(heated >= 5, "{heated} spheres took heat");
    assert!(worst < 1e-2, "worst {worst:e}");
    // The bed's energy is exact with the heat inside it, to the rounding of the exchanges:
    // each step's two sweeps add and take each pair's heat once, four roundings of U (the
    // stored U_s0 is far larger than the heat) over the 12 × 32/2 touching pairs.
    let drift = |r: &Recorder| r.total_energy[k] - r.total_energy[0];
    let (de_on, de_off) = (drift(&on_rec), drift(&off_rec));
    let u_max = on_rec
        .internal_energy
        .iter()
        .fold(0.0f64, |a, u| a.max(u.abs()));
    let rounding = 4.0 * 200.0 * 192.0 * 0.5 * f64::EPSILON * u_max;
    println!(
        "ΔE with conduction {de_on:.4e} J, without {de_off:.4e} J (rounding bound {rounding:.2e} J); max errors {:.3e}, {:.3e}",
        on_sum.max_energy_error, off_sum.max_energy_error
    );
    assert!(
        de_on.abs() < rounding,
        "ΔE {de_on:e} J, rounding {rounding:e} J"
    );
}

#[test]
fn the_fitted_temperature_is_the_eos_temperature() {
    // The exchange's θ(μ) and U_s0/V0 against the EOS's own, for every library material,
    // over the fitted compressions and past them.
    let mut worst = (0.0f64, 0.0f64);
    for m in crate::material::library() {
        let eos = m.eos();
        let fit = temperature::EosFit::of(&eos);
        for k in 0..=400 {
            let mu = 1e-9 * (0.05f64 / 1e-9).powf(k as f64 / 400.0);
            let (theta, cold) = fit.at(mu);
            // θ ≈ 1 + Γμ: its error against 1 (θ − 1 of the exact θ has only its rounding).
            let e_theta = (theta - eos.theta(mu)).abs();
            let e_cold =
                (cold - eos.reference_isentrope(1.0, mu)).abs() / eos.reference_isentrope(1.0, mu);
            worst = (worst.0.max(e_theta), worst.1.max(e_cold));
        }
    }
    println!(
        "worst error: θ {:.2e}, U_s0 (relative) {:.2e}",
        worst.0, worst.1
    );
    assert!(worst.0 < 1e-14 && worst.1 < 1e-13, "{worst:?}");
}
