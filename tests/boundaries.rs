//! Gravity and moving walls: a bouncing sphere, a piston compressing a bed, the
//! walls' forces per frame and the refusals.

use thermodem::{
    simulate, Frame, Material, Observer, Recorder, RunSettings, Scene, StepperKind, Summary,
};

/// A steel-4340 sphere of radius 5 mm whose centre starts at rest h = 1 mm above the height
/// r at which it touches a floor at z = 0, under g = 10⁶ m/s² (downwards).
///
/// The large g keeps the test short: the flight 2√(2h/g) = 89.4 μs is ~80 contact times
/// (≈ 1.1 μs at the impact speed √(2gh) = 44.7 m/s), so 100 bounces take 4.5·10⁶ steps of
/// 2 ns. With g = 9.81 the flights would be 10⁴ times longer in steps. The weight m g is
/// still below 1 % of the peak contact force (≈ 5·10⁵ N), so the contact stays a short
/// elastic collision.
const R: f64 = 5e-3;
const H: f64 = 1e-3;
const G: f64 = 1e6;

fn bounce_scene() -> Scene {
    let mut s = Scene::new();
    s.add_particle(
        [0.0, 0.0, R + H],
        [0.0; 3],
        R,
        &Material::steel_4340(),
        298.15,
    )
    .unwrap();
    s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    s.set_gravity([0.0, 0.0, -G]).unwrap();
    s
}

/// Keeps what the bounce analysis needs of each frame.
#[derive(Default)]
struct Trace {
    t: Vec<f64>,
    z: Vec<f64>,
    vz: Vec<f64>,
    contact: Vec<bool>,
    err: Vec<f64>,
    potential: Vec<f64>,
    u: Vec<f64>,
}

impl Observer for Trace {
    fn frame(&mut self, f: &Frame<'_>) -> thermodem::Result<()> {
        self.t.push(f.time);
        self.z.push(f.state.position[0].z);
        self.vz.push(f.velocity(0).z);
        self.contact.push(f.eval.contacts[0] > 0);
        self.err.push(f.energy.relative_error);
        self.potential.push(f.energy.potential);
        self.u.push(f.state.internal_energy[0]);
        Ok(())
    }
}

fn run_bounce(stepper: StepperKind, dt: f64, bounces: f64) -> (Trace, Summary) {
    let flight = 2.0 * (2.0 * H / G).sqrt();
    let settings = RunSettings {
        stepper,
        dt: Some(dt),
        t_end: bounces * (flight + 1.1e-6),
        record_every: 20,
        energy_tolerance: None,
        ..RunSettings::default()
    };
    let mut trace = Trace::default();
    let summary = simulate(&bounce_scene(), &settings, &mut trace).unwrap();
    (trace, summary)
}

/// Each flight's apex (t, z), from the in-flight frame where v_z changes sign: in free
/// flight the motion is the parabola of g, so t_a = t + v_z/g and z_a = z + v_z²/(2g).
/// The first apex is the release at t = 0.
fn apexes(tr: &Trace) -> Vec<(f64, f64)> {
    let mut out = vec![(0.0, R + H)];
    for j in 1..tr.t.len() - 1 {
        if !tr.contact[j] && !tr.contact[j + 1] && tr.vz[j] >= 0.0 && tr.vz[j + 1] < 0.0 {
            out.push((
                tr.t[j] + tr.vz[j] / G,
                tr.z[j] + tr.vz[j] * tr.vz[j] / (2.0 * G),
            ));
        }
    }
    out
}

/// RK4 at a small step: every apex is at h and every period is 2√(2h/g) + t_c to 1e-6
/// relative, over 100 bounces.
///
/// What is compared: the apex heights z_a − r against h; the apex-to-apex periods P_k
/// against 2√(2h/g) + t_c, with t_c the first contact's duration, measured where the two
/// flight parabolas around it cross z = r (touch at t_a,0 + √(2h_0/g), leave at
/// t_a,1 − √(2h_1/g)). The periods test that the flights are the parabolas of g from the
/// apex height h and that every contact lasts as long as the first. The t_c found agrees
/// with the contact time of a gravity-free impact at √(2gh), found by the event-driven loop,
/// to 1 % (the weight changes the contact slightly).
#[test]
fn a_dropped_sphere_rebounds_to_its_height_with_the_period_of_its_fall() {
    let (tr, summary) = run_bounce(StepperKind::Rk4, 1e-9, 100.5);
    let ap = apexes(&tr);
    assert!(ap.len() >= 101, "{} apexes", ap.len());
    let flight = 2.0 * (2.0 * H / G).sqrt();
    let touch = ap[0].0 + (2.0 * (ap[0].1 - R) / G).sqrt();
    let leave = ap[1].0 - (2.0 * (ap[1].1 - R) / G).sqrt();
    let t_c = leave - touch;
    let period = flight + t_c;
    let (mut worst_h, mut worst_p) = (0.0f64, 0.0f64);
    let m = bounce_scene().mass(0);
    for k in [1, 2, 3, 50, 100] {
        let j = tr.t.iter().position(|&t| t >= ap[k].0).unwrap();
        eprintln!(
            "apex {k}: dz/h = {:e}, U/(m g h) = {:e}",
            ((ap[k].1 - R) - H) / H,
            tr.u[j] / (m * G * H)
        );
    }
    for k in 1..=100 {
        worst_h = worst_h.max(((ap[k].1 - R) - H).abs() / H);
        worst_p = worst_p.max(((ap[k].0 - ap[k - 1].0) - period).abs() / period);
    }
    println!(
        "rk4 dt 1 ns: t_c = {t_c:.6e} s, worst apex {worst_h:.2e}, worst period {worst_p:.2e}, \
         max energy error {:.2e}",
        summary.max_energy_error
    );
    assert!(worst_h < 1e-6, "apex heights off by {worst_h:e}");
    assert!(worst_p < 1e-6, "periods off by {worst_p:e}");
    assert!(
        summary.max_energy_error < 1e-6,
        "{}",
        summary.max_energy_error
    );
    // The potential m g z is in the budget: at the release it is the whole energy.
    let m = bounce_scene().mass(0);
    assert!((tr.potential[0] - m * G * (R + H)).abs() < 1e-12 * m * G * (R + H));
    // The contact time against a gravity-free impact at the same speed, event-driven.
    let mut free = Scene::new();
    let v = (2.0 * G * H).sqrt();
    free.add_particle(
        [0.0, 0.0, R + 1e-6],
        [0.0, 0.0, -v],
        R,
        &Material::steel_4340(),
        298.15,
    )
    .unwrap();
    free.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    let settings = RunSettings {
        events: true,
        t_end: 4e-6,
        record_every: u64::MAX,
        ..RunSettings::default()
    };
    let s = simulate(&free, &settings, &mut thermodem::NoObserver).unwrap();
    let t_free = s.contact_duration.unwrap();
    println!("gravity-free contact time {t_free:.6e} s");
    assert!((t_c - t_free).abs() < 1e-2 * t_free, "{t_c} vs {t_free}");
}

/// Verlet and Yoshida4 at the same step: the energy error stays bounded, no larger over the
/// last 50 bounces than over the first 50.
#[test]
fn symplectic_bounces_stay_bounded() {
    for stepper in [StepperKind::Verlet, StepperKind::Yoshida4] {
        let (tr, summary) = run_bounce(stepper, 4e-9, 100.5);
        let half = tr.t[tr.t.len() - 1] / 2.0;
        let first = (0..tr.t.len())
            .filter(|&j| tr.t[j] < half)
            .map(|j| tr.err[j])
            .fold(0.0, f64::max);
        let second = (0..tr.t.len())
            .filter(|&j| tr.t[j] >= half)
            .map(|j| tr.err[j])
            .fold(0.0, f64::max);
        println!("{stepper}: energy error first half {first:.3e}, second half {second:.3e}");
        assert!(
            second <= 1.1 * first,
            "{stepper}: {first:e} then {second:e}"
        );
        assert!(summary.max_energy_error < 1e-3, "{stepper}");
        let ap = apexes(&tr);
        assert!(ap.len() >= 101, "{stepper}: {} apexes", ap.len());
    }
}

/// Gravity and moving walls are refused by the event-driven loop, by field.
#[test]
fn events_refuse_gravity_and_moving_walls() {
    let settings = RunSettings {
        events: true,
        t_end: 1e-6,
        ..RunSettings::default()
    };
    let e = simulate(&bounce_scene(), &settings, &mut Recorder::default()).unwrap_err();
    assert!(e.to_string().contains("scene.gravity"), "{e}");
    let mut s = Scene::new();
    s.add_particle(
        [0.0, 0.0, 0.01],
        [0.0; 3],
        R,
        &Material::steel_4340(),
        298.15,
    )
    .unwrap();
    s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
    s.set_wall_velocity(0, [0.0, 0.0, 1.0]).unwrap();
    let e = simulate(&s, &settings, &mut Recorder::default()).unwrap_err();
    assert!(e.to_string().contains("walls[0].velocity"), "{e}");
}

/// A 32-sphere fcc bed (r = 1 mm, steel) in a box whose lid (wall 5, normal −z) moves down
/// at `v` [m/s].
fn piston_scene(v: f64) -> Scene {
    let bed = thermodem::scenes::FccBed {
        cells: [2, 2, 2],
        radius: 1e-3,
        overlap: 0.0,
        walls: true,
        ..Default::default()
    };
    let mut s = bed.build().unwrap();
    s.set_wall_velocity(5, [0.0, 0.0, -v]).unwrap();
    s
}

fn piston_run(stepper: StepperKind, dt: f64) -> (Recorder, Summary) {
    let settings = RunSettings {
        stepper,
        dt: Some(dt),
        t_end: 2e-6,
        record_every: 50,
        energy_tolerance: None,
        ..RunSettings::default()
    };
    let mut rec = Recorder::default();
    let s = simulate(&piston_scene(10.0), &settings, &mut rec).unwrap();
    (rec, s)
}

/// |ΔE − W|/W of a run of `scene` (ΔE the rise of kinetic plus internal energy).
fn work_error(scene: &Scene, stepper: StepperKind, dt: f64, t_end: f64) -> f64 {
    let settings = RunSettings {
        stepper,
        dt: Some(dt),
        t_end,
        record_every: u64::MAX,
        energy_tolerance: None,
        ..RunSettings::default()
    };
    let s = simulate(scene, &settings, &mut thermodem::NoObserver).unwrap();
    let rise = s.final_energy - s.initial_energy;
    assert!(s.wall_work > 0.0);
    let err = (rise - s.wall_work).abs() / s.wall_work;
    println!(
        "{stepper} dt {dt:e}: W = {:.9e} J, ΔE = {rise:.9e} J, |ΔE − W|/W = {err:.2e}",
        s.wall_work
    );
    err
}

/// A smooth case, where the steppers show their orders: a sphere (r = 1 mm, steel) pressed
/// 1 μm into a lid that moves down at 10 m/s is batted away (one contact, which starts
/// compressed and opens once). The lid's work is the sphere's energy rise to the stepper's
/// error, falling as dt⁴ with RK4 and dt² with Verlet.
#[test]
fn a_moving_walls_work_is_the_energy_rise_at_the_steppers_order() {
    let mut s = Scene::new();
    s.allow_initial_overlap = true;
    s.add_particle(
        [0.0, 0.0, 0.001],
        [0.0; 3],
        1e-3,
        &Material::steel_4340(),
        298.15,
    )
    .unwrap();
    s.add_wall([0.0, 0.0, 0.002 - 1e-6], [0.0, 0.0, -1.0])
        .unwrap();
    s.set_wall_velocity(0, [0.0, 0.0, -10.0]).unwrap();
    for (stepper, order, worst) in [
        (StepperKind::Rk4, 4.0, 1e-8),
        (StepperKind::Verlet, 2.0, 1e-4),
    ] {
        let errs: Vec<f64> = [4e-9, 2e-9, 1e-9]
            .iter()
            .map(|&dt| work_error(&s, stepper, dt, 2e-6))
            .collect();
        let rate = (errs[0] / errs[2]).log2() / 2.0;
        println!("{stepper}: observed order {rate:.2}");
        assert!(errs[2] < worst, "{stepper}: {errs:?}");
        assert!(rate > order - 0.5, "{stepper}: order {rate} from {errs:?}");
    }
}

/// A piston compresses a bed at constant speed (32 spheres, 10 m/s, 20 μm in 2 μs): the work
/// it does equals the rise of kinetic plus internal energy within the stepper's error, which
/// here is set by the many contacts that open and close (each a kink of the right-hand side)
/// and falls with dt at about order 1.6 for both steppers.
#[test]
fn the_pistons_work_is_the_beds_energy_rise() {
    let scene = piston_scene(10.0);
    for (stepper, worst) in [(StepperKind::Rk4, 2e-4), (StepperKind::Verlet, 1.5e-3)] {
        let errs: Vec<f64> = [1e-9, 5e-10, 2.5e-10]
            .iter()
            .map(|&dt| work_error(&scene, stepper, dt, 2e-6))
            .collect();
        assert!(
            errs[2] < worst && errs[2] < errs[0] / 4.0,
            "{stepper}: {errs:?}"
        );
    }
}

/// The frames carry each wall's force and position: the lid moves at its speed, feels the
/// bed push it up, and ∫ F·v dt over the frames is the summary's work (to the frames'
/// trapezoid); the floor feels the same push down once the wave has crossed.
#[test]
fn frames_carry_the_walls_forces_and_positions() {
    let (rec, s) = piston_run(StepperKind::Rk4, 1e-9);
    let (t, w) = (rec.frames(), rec.n_walls);
    assert_eq!(w, 6);
    assert_eq!(rec.wall_force.len(), t * w * 3);
    assert_eq!(rec.wall_position.len(), t * w * 3);
    let lid_z = |k: usize| rec.wall_position[(k * w + 5) * 3 + 2];
    let lid_fz = |k: usize| rec.wall_force[(k * w + 5) * 3 + 2];
    let last = t - 1;
    assert!((lid_z(0) - lid_z(last) - 10.0 * rec.time[last]).abs() < 1e-12);
    assert!(lid_fz(last) > 0.0, "{}", lid_fz(last));
    let mut work = 0.0;
    for k in 1..t {
        // The wall's push on the bed is −R; its velocity is −10 m/s in z.
        let p = |k: usize| -lid_fz(k) * -10.0;
        work += 0.5 * (p(k - 1) + p(k)) * (rec.time[k] - rec.time[k - 1]);
    }
    assert!(
        (work - s.wall_work).abs() < 2e-2 * s.wall_work,
        "{work} vs {}",
        s.wall_work
    );
    assert!(s.peak_wall_force >= lid_fz(last));
}
