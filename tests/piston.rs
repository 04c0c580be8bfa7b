//! Pistons: a wall of mass M under an external force, moving by Newton's law with
//! the particles' reaction. Its energy budget closes at the stepper's order, it conserves
//! momentum with the particles when no force acts on it, a checkpoint carries it (in the
//! core's checkpoint tests), and bad input names its field.

use thermodem::{simulate, Frame, Material, Observer, RunSettings, Scene, StepperKind, Summary};

/// A 32-sphere fcc bed (r = 1 mm, steel) in a box whose lid (wall 5, normal −z) is lifted
/// `gap` above the bed and made a piston of mass `mass` pushed down by `force` [N].
fn piston_on_bed(mass: f64, force: f64, gap: f64) -> Scene {
    let bed = thermodem::scenes::FccBed {
        cells: [2, 2, 2],
        radius: 1e-3,
        overlap: 0.0,
        walls: true,
        ..Default::default()
    }
    .build()
    .unwrap();
    let mut s = Scene::new();
    let steel = Material::steel_4340();
    for (i, x) in bed.positions().iter().enumerate() {
        s.add_particle((*x).into(), [0.0; 3], bed.radii()[i], &steel, 298.15)
            .unwrap();
    }
    for (k, w) in bed.walls().iter().enumerate() {
        let lift = if k == 5 { gap } else { 0.0 };
        let p = w.point - w.normal.into_inner() * lift;
        s.add_wall(p.into(), w.normal.into_inner().into()).unwrap();
    }
    assert!(s.walls()[5].normal.z < -0.5, "wall 5 is the lid");
    s.set_wall_piston(5, mass, [0.0, 0.0, -force]).unwrap();
    s
}

fn settings(stepper: StepperKind, dt: f64, t_end: f64) -> RunSettings {
    RunSettings {
        stepper,
        dt: Some(dt),
        t_end,
        record_every: 20,
        energy_tolerance: None,
        ..RunSettings::default()
    }
}

/// The piston's height and velocity and the particles' momentum, per frame.
#[derive(Default)]
struct PistonTrace {
    z: Vec<f64>,
    uz: Vec<f64>,
    momentum: Vec<[f64; 3]>,
    wall_work: Vec<f64>,
    total: Vec<f64>,
}

struct Traced<'a>(&'a mut PistonTrace, usize);

impl Observer for Traced<'_> {
    fn frame(&mut self, f: &Frame<'_>) -> thermodem::Result<()> {
        let w = &f.walls[self.1];
        self.0.z.push(w.point.z);
        self.0.uz.push(w.velocity.z);
        let p: nalgebra::Vector3<f64> = f.state.momentum.iter().sum();
        self.0.momentum.push(p.into());
        self.0.wall_work.push(f.energy.wall_work);
        self.0.total.push(f.energy.total);
        Ok(())
    }
}

fn run(scene: &Scene, s: &RunSettings, wall: usize) -> (PistonTrace, Summary) {
    let mut tr = PistonTrace::default();
    let sum = simulate(scene, s, &mut Traced(&mut tr, wall)).unwrap();
    (tr, sum)
}

/// The smooth case, where the steppers show their orders: a 1 g piston pushed by 10³ N
/// falls 0.5 μm onto a free sphere (r = 1 mm, steel) and bats it away (one contact). The
/// energy E = K + U of the sphere less the work the piston did on it, W = W_F − Δ(½ M u²)
/// with W_F the force's work (= F·Δx for a constant force: the potential −F·x), is conserved
/// to the stepper's error: falling as dt⁴ with RK4 and dt² with Verlet; Yoshida4 shows
/// order 2 here as well (2.4e-5 at 4 ns, 1.5e-6 at 1 ns).
#[test]
fn a_pistons_energy_budget_closes_at_the_steppers_order() {
    let steel = Material::steel_4340();
    let mut s = Scene::new();
    s.add_particle([0.0; 3], [0.0; 3], 1e-3, &steel, 298.15)
        .unwrap();
    s.add_wall([0.0, 0.0, 1.0005e-3], [0.0, 0.0, -1.0]).unwrap();
    s.set_wall_piston(0, 1e-3, [0.0, 0.0, -1e3]).unwrap();
    for (stepper, order, worst) in [
        (StepperKind::Rk4, 4.0, 1e-10),
        (StepperKind::Verlet, 2.0, 1e-5),
        (StepperKind::Yoshida4, 2.0, 2e-6),
    ] {
        let errs: Vec<f64> = [4e-9, 2e-9, 1e-9]
            .iter()
            .map(|&dt| {
                let (tr, sum) = run(&s, &settings(stepper, dt, 4e-6), 0);
                let v = tr.momentum.last().unwrap()[2];
                assert!(v < 0.0, "{stepper}: the sphere is batted away");
                assert!(sum.wall_work > 1e-4, "{stepper}: W = {}", sum.wall_work);
                println!(
                    "{stepper} dt {dt:e}: W = {:.9e} J, max |E − W − E0|/E_ref = {:.3e}",
                    sum.wall_work, sum.max_energy_error
                );
                sum.max_energy_error
            })
            .collect();
        let rate = (errs[0] / errs[2]).log2() / 2.0;
        println!("{stepper}: observed order {rate:.2}");
        assert!(errs[2] < worst, "{stepper}: {errs:?}");
        assert!(rate > order - 0.5, "{stepper}: order {rate} from {errs:?}");
    }
}

/// A 1 g piston pushed by 10⁴ N falls 1 μm onto a 32-sphere bed in a box (reaching it at
/// ≈ 4.5 m/s after 0.45 μs) and presses it for 1 μs. The budget closes within the
/// stepper's error, which here is set by the many contacts that open and close (each a kink
/// of the right-hand side; a sphere squeezed between two walls shows it with a prescribed
/// wall as well): RK4 9.7e-4 at 1 ns, 1.4e-4 at 0.25 ns; Verlet 3.4e-3 to 1.8e-3, not
/// monotone in between.
#[test]
fn a_piston_pressing_a_bed_closes_its_budget() {
    let scene = piston_on_bed(1e-3, 1e4, 1e-6);
    // (stepper, bound on the errors, how much the finest must be below the coarsest)
    for (stepper, worst, gain) in [
        (StepperKind::Rk4, 2e-3, 4.0),
        (StepperKind::Verlet, 1e-2, 1.5),
    ] {
        let errs: Vec<f64> = [1e-9, 5e-10, 2.5e-10]
            .iter()
            .map(|&dt| {
                let (tr, sum) = run(&scene, &settings(stepper, dt, 1.5e-6), 5);
                let dz = tr.z[0] - tr.z.last().unwrap();
                assert!(
                    dz > 0.9e-6,
                    "{stepper}: the piston presses the bed ({dz:e} m)"
                );
                println!(
                    "{stepper} dt {dt:e}: piston down {dz:.4e} m, W = {:.6e} J, \
                     max |E − W − E0|/E_ref = {:.3e}",
                    sum.wall_work, sum.max_energy_error
                );
                sum.max_energy_error
            })
            .collect();
        assert!(
            errs.iter().all(|&e| e < worst) && errs[2] < errs[0] / gain,
            "{stepper}: {errs:?}"
        );
    }
}

/// A free piston (no force, no gravity) of mass M = 4 m hit by one sphere at 10 m/s: the
/// momentum of sphere + piston is conserved to round-off through the contact, and after it
/// the velocities are the elastic ones, v' = (m − M)/(m + M) v and u' = 2m/(m + M) v, to the
/// model's small energy loss to internal energy (none: the contact is elastic and U returns).
#[test]
fn a_free_piston_and_a_sphere_conserve_momentum() {
    let steel = Material::steel_4340();
    for stepper in [StepperKind::Rk4, StepperKind::Verlet] {
        let mut s = Scene::new();
        s.add_particle([0.0, 0.0, 0.0], [0.0, 0.0, 10.0], 1e-3, &steel, 298.15)
            .unwrap();
        let m = steel.density * 4.0 / 3.0 * std::f64::consts::PI * 1e-9;
        s.add_wall([0.0, 0.0, 1.01e-3], [0.0, 0.0, -1.0]).unwrap();
        s.set_wall_piston(0, 4.0 * m, [0.0; 3]).unwrap();
        let (tr, sum) = run(&s, &settings(stepper, 1e-9, 4e-6), 0);
        let p0 = m * 10.0;
        let worst = tr
            .momentum
            .iter()
            .zip(&tr.uz)
            .map(|(p, u)| (p[2] + 4.0 * m * u - p0).abs() / p0)
            .fold(0.0, f64::max);
        let last = tr.uz.len() - 1;
        let (v, u) = (tr.momentum[last][2] / m, tr.uz[last]);
        println!(
            "{stepper}: max |Δ(p + M u)|/p0 = {worst:.2e}, v' = {v:.6} m/s, u' = {u:.6} m/s, \
             energy error {:.2e}",
            sum.max_energy_error
        );
        assert!(worst < 1e-12, "{stepper}: {worst:e}");
        assert!((v - (-3.0 / 5.0 * 10.0)).abs() < 1e-3 * 10.0, "{v}");
        assert!((u - 2.0 / 5.0 * 10.0).abs() < 1e-3 * 10.0, "{u}");
        assert!(sum.max_energy_error < 1e-4, "{}", sum.max_energy_error);
    }
}

/// Under gravity, a piston resting on nothing falls freely (its gravity M g is part of its
/// force) and the force history is followed: F rises linearly from 0 to F1 over [0, T], so
/// that M z'' = F(t) − M g gives z(T) = z0 − g T²/2 + F1 T²/(6 M) exactly (RK4 integrates
/// the cubic exactly).
#[test]
fn a_piston_follows_its_force_history_and_gravity() {
    let steel = Material::steel_4340();
    let mut s = Scene::new();
    s.add_particle([0.0, 0.0, 0.0], [0.0; 3], 1e-3, &steel, 298.15)
        .unwrap();
    s.add_wall([0.0, 0.0, 0.5], [0.0, 0.0, -1.0]).unwrap();
    let (mass, f1, t1, g) = (2.0, 30.0, 1e-3, 9.81);
    s.set_gravity([0.0, 0.0, -g]).unwrap();
    s.set_wall_piston_history(0, mass, &[[0.0, 0.0, 0.0, 0.0], [t1, 0.0, 0.0, f1]])
        .unwrap();
    let (tr, sum) = run(&s, &settings(StepperKind::Rk4, 1e-5, t1), 0);
    let z = *tr.z.last().unwrap();
    let want = 0.5 - 0.5 * g * t1 * t1 + f1 * t1 * t1 / (6.0 * mass);
    assert!((z - want).abs() < 1e-13, "{z} vs {want}");
    let u = *tr.uz.last().unwrap();
    let want_u = -g * t1 + f1 * t1 / (2.0 * mass);
    assert!((u - want_u).abs() < 1e-12, "{u} vs {want_u}");
    // The work on the particles is 0: W_F = Δ(½ M u²) (the force and gravity only
    // accelerate the piston).
    assert!(sum.wall_work.abs() < 1e-12, "{}", sum.wall_work);
    let (trv, _) = run(&s, &settings(StepperKind::Verlet, 1e-5, t1), 0);
    assert!((trv.z.last().unwrap() - want).abs() < 1e-9);
}

#[test]
fn bad_pistons_are_named() {
    let mut s = Scene::new();
    s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    for mass in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = s.set_wall_piston(0, mass, [0.0; 3]).unwrap_err();
        assert!(e.to_string().contains("walls[0].mass"), "{e}");
    }
    let e = s.set_wall_piston(0, 1.0, [0.0, f64::NAN, 0.0]).unwrap_err();
    assert!(e.to_string().contains("walls[0].force[1]"), "{e}");
    let e = s
        .set_wall_piston_history(0, 1.0, &[[0.0, 0.0, 0.0, f64::INFINITY]])
        .unwrap_err();
    assert!(
        e.to_string().contains("walls[0].force_history[0][3]"),
        "{e}"
    );
    assert!(s.set_wall_piston(1, 1.0, [0.0; 3]).is_err());
    let toml = |wall: &str| {
        format!(
            "[[particles]]\nposition = [0, 0, 0.01]\nvelocity = [0, 0, 0]\nradius = 1e-3\n\
             material = \"steel-4340\"\n[[walls]]\npoint = [0, 0, 0]\nnormal = [0, 0, 1]\n{wall}"
        )
    };
    for (wall, field) in [
        ("mass = 1.0\nvelocity = [0, 0, 1]\n", "walls[0].velocity"),
        (
            "mass = 1.0\nvelocity_history = [[0, 0, 0, 1]]\n",
            "walls[0].velocity_history",
        ),
        ("force = [0, 0, 1]\n", "walls[0].mass"),
        ("mass = 0.0\nforce = [0, 0, 1]\n", "walls[0].mass"),
        (
            "mass = 1.0\nforce = [0, 0, 1]\nforce_history = [[0, 0, 0, 1]]\n",
            "walls[0].force",
        ),
        ("mass = 1.0\nforce = [0, nan, 1]\n", "walls[0].force[1]"),
    ] {
        let e = Scene::from_toml_str(&toml(wall)).unwrap_err();
        assert!(e.to_string().contains(field), "{wall}: {e}");
    }
    // A piston round-trips through TOML.
    let s = Scene::from_toml_str(&toml("mass = 2.5\nforce = [0, 0, -3]\n")).unwrap();
    let back = Scene::from_toml_str(&s.to_toml_string()).unwrap();
    assert_eq!(s.wall_motion(0), back.wall_motion(0));
    assert!(s.wall_motion(0).and_then(|m| m.piston()).is_some());
    let h = Scene::from_toml_str(&toml(
        "mass = 2.5\nforce_history = [[0, 0, 0, -3], [1, 0, 0, 0]]\n",
    ))
    .unwrap();
    let back = Scene::from_toml_str(&h.to_toml_string()).unwrap();
    assert_eq!(h.wall_motion(0), back.wall_motion(0));
}

/// A piston takes the normal reaction only: friction on its wall is refused by name.
#[test]
fn a_piston_wall_with_friction_is_refused() {
    let steel = Material {
        shear_modulus: Some(7.7e10),
        poisson_ratio: Some(0.29),
        ..Material::steel_4340()
    };
    let mut s = Scene::new();
    s.add_particle([0.0, 0.0, 2e-3], [0.0; 3], 1e-3, &steel, 298.15)
        .unwrap();
    s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    s.set_wall_piston(0, 1e-3, [0.0, 0.0, 1.0]).unwrap();
    s.set_wall_friction(0, 0.3).unwrap();
    let run = settings(StepperKind::Verlet, 1e-9, 1e-8);
    let e = simulate(&s, &run, &mut thermodem::NoObserver).unwrap_err();
    assert!(e.to_string().contains("walls[0].friction"), "{e}");
    // The same wall fixed, with its friction, runs.
    let mut fixed = Scene::new();
    fixed
        .add_particle([0.0, 0.0, 2e-3], [0.0; 3], 1e-3, &steel, 298.15)
        .unwrap();
    fixed.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    fixed.set_wall_friction(0, 0.3).unwrap();
    simulate(&fixed, &run, &mut thermodem::NoObserver).unwrap();
}
