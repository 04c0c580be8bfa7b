//! A run split at a checkpoint equals the whole run, bit for bit, in every array and in the
//! summary; damaged and foreign files are refused by name.

use super::*;
use crate::error::Error;
use crate::material::Material;
use crate::observe::{Frame, Observer, Recorder, Summary};
use crate::scenes::{GranularGas, ProjectileIntoBed};
use crate::settings::StepperKind;

/// A temporary directory removed on drop.
struct Dir(std::path::PathBuf);

impl Dir {
    fn new(tag: &str) -> Dir {
        let d = std::env::temp_dir().join(format!(
            "thermodem-ckpt-{tag}-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::create_dir_all(&d).unwrap();
        Dir(d)
    }
    fn file(&self, name: &str) -> std::path::PathBuf {
        self.0.join(name)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn settings(stepper: StepperKind, dt: f64, steps: u64, every: u64) -> RunSettings {
    RunSettings {
        stepper,
        dt: Some(dt),
        t_end: steps as f64 * dt,
        record_every: every,
        ..RunSettings::default()
    }
}

/// Every f64 of `a`'s frames from step `from` on against `b`'s, bit for bit.
fn same_frames(a: &Recorder, b: &Recorder, from_a: usize, frames: usize) {
    let n = a.n;
    assert_eq!(a.n, b.n);
    let cut = |v: &Vec<f64>, per: usize, from: usize| -> Vec<u64> {
        v[from * per..(from + frames) * per]
            .iter()
            .map(|x| x.to_bits())
            .collect()
    };
    assert_eq!(&a.step[from_a..from_a + frames], &b.step[..frames]);
    if !a.image.is_empty() {
        let per = 3 * n;
        assert_eq!(
            &a.image[from_a * per..(from_a + frames) * per],
            &b.image[..frames * per],
            "image counters differ"
        );
    }
    let nw = 3 * a.n_walls;
    let fields: [(&str, &Vec<f64>, &Vec<f64>, usize); 17] = [
        ("time", &a.time, &b.time, 1),
        ("position", &a.position, &b.position, 3 * n),
        ("velocity", &a.velocity, &b.velocity, 3 * n),
        ("density", &a.density, &b.density, n),
        ("pressure", &a.pressure, &b.pressure, n),
        ("internal_energy", &a.internal_energy, &b.internal_energy, n),
        ("temperature", &a.temperature, &b.temperature, n),
        ("entropy", &a.entropy, &b.entropy, n),
        ("kinetic_energy", &a.kinetic_energy, &b.kinetic_energy, 1),
        ("total_energy", &a.total_energy, &b.total_energy, 1),
        (
            "angular_velocity",
            &a.angular_velocity,
            &b.angular_velocity,
            3 * n,
        ),
        ("orientation", &a.orientation, &b.orientation, 4 * n),
        ("frictional_heat", &a.frictional_heat, &b.frictional_heat, 1),
        ("wall_force", &a.wall_force, &b.wall_force, nw),
        ("wall_position", &a.wall_position, &b.wall_position, nw),
        (
            "potential_energy",
            &a.potential_energy,
            &b.potential_energy,
            1,
        ),
        ("wall_work", &a.wall_work, &b.wall_work, 1),
    ];
    for (name, x, y, per) in fields {
        if (x.is_empty() && y.is_empty()) || per == 0 {
            continue;
        }
        assert_eq!(cut(x, per, from_a), cut(y, per, 0), "{name} differs");
    }
}

/// The summary fields a split run must reproduce (all but the wall time).
fn same_summary(a: &Summary, b: &Summary) {
    let strip = |s: &Summary| Summary {
        wall_time: 0.0,
        ..s.clone()
    };
    let (a, b) = (strip(a), strip(b));
    // Compared as text of the bits, so that an unset (NaN-free) field and -0.0 count.
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}

/// Runs `scene` whole, and split at step `k` through a checkpoint file; asserts that both
/// give the same frames and summary. Returns the checkpoint read back.
fn split_equals_whole(scene: &Scene, s: RunSettings, k: u64, tag: &str) -> Checkpoint {
    let dir = Dir::new(tag);
    let path = dir.file("run.ckpt");
    let mut whole = Recorder::default();
    let sum_whole = crate::run::simulate(scene, &s, &mut whole).unwrap();
    let first_settings = RunSettings {
        t_end: k as f64 * s.dt.unwrap(),
        checkpoint: Some(path.display().to_string()),
        ..s.clone()
    };
    let mut first = Recorder::default();
    crate::run::simulate(scene, &first_settings, &mut first).unwrap();
    let c = Checkpoint::read(&path).unwrap();
    assert_eq!((c.step, c.time), (k, k as f64 * s.dt.unwrap()));
    assert_eq!(
        c.scene.to_toml_string(),
        scene.to_toml_string(),
        "the checkpoint's scene is the run's"
    );
    let mut second = Recorder::default();
    let sum_split = crate::run::resume(&c, &s, &mut second).unwrap();
    same_frames(&whole, &first, 0, first.frames());
    let at = whole.step.iter().position(|&st| st == k).unwrap();
    assert_eq!(second.step[0], k);
    assert_eq!(at + second.frames(), whole.frames());
    same_frames(&whole, &second, at, second.frames());
    same_summary(&sum_whole, &sum_split);
    c
}

/// The paper's two spheres with RK4, split in mid-contact.
#[test]
fn rk4_paper_split_in_contact_equals_the_whole_run() {
    let s = settings(StepperKind::Rk4, 2e-9, 9000, 100);
    let mut rec = Recorder::default();
    let sum = crate::run::simulate(&Scene::paper(), &s, &mut rec).unwrap();
    let onset = (sum.contact_start.unwrap() / 2e-9) as u64;
    let k = (onset / 100 + 10) * 100;
    assert!(
        k < 9000 && sum.contact_end.is_some(),
        "onset at step {onset}"
    );
    let c = split_equals_whole(&Scene::paper(), s, k, "rk4");
    assert!(c.eval.particles_in_contact > 0, "the split is in contact");
}

/// A projectile into a walled bed: cell lists rebuilt, particles renumbered, walls.
fn bed() -> Scene {
    ProjectileIntoBed {
        bed_cells: [4, 4, 3],
        projectile_radius: 1e-3,
        speed: 1000.0,
        ..ProjectileIntoBed::default()
    }
    .build()
    .unwrap()
}

#[test]
fn verlet_and_yoshida4_bed_split_equals_the_whole_run() {
    for (stepper, tag) in [
        (StepperKind::Verlet, "verlet"),
        (StepperKind::Yoshida4, "y4"),
    ] {
        let s = settings(stepper, 1e-10, 3000, 100);
        let c = split_equals_whole(&bed(), s, 2000, tag);
        assert!(c.original.is_some(), "{tag}: the particles were renumbered");
        assert!(
            c.eval.particles_in_contact > 0,
            "{tag}: in contact at the split"
        );
    }
}

/// A fast gas, whose lists are rebuilt before and after the split.
#[test]
fn verlet_gas_split_between_list_builds_equals_the_whole_run() {
    let gas = GranularGas {
        n: 200,
        rms_speed: 500.0,
        ..GranularGas::default()
    }
    .build()
    .unwrap();
    let s = settings(StepperKind::Verlet, 1e-10, 6000, 200);
    let c = split_equals_whole(&gas, s, 3000, "gas");
    assert!(
        c.search.builds > 1,
        "{} builds before the split",
        c.search.builds
    );
}

#[test]
fn frictional_bed_split_equals_the_whole_run() {
    // Test data: G0 = 77 GPa (Steinberg's strength table), ν = 0.29.
    let steel = Material {
        name: "steel-friction".into(),
        shear_modulus: Some(77e9),
        poisson_ratio: Some(0.29),
        friction: 0.3,
        ..Material::steel_4340()
    };
    let mut scene = ProjectileIntoBed {
        bed_cells: [3, 3, 3],
        projectile_radius: 2e-3,
        material: steel.clone(),
        projectile_material: steel,
        ..ProjectileIntoBed::default()
    }
    .build()
    .unwrap();
    for w in 0..scene.walls().len() {
        scene.set_wall_friction(w, 0.4).unwrap();
    }
    let m = scene.materials()[0].clone();
    scene.set_pair_friction(&m, &m, 0.5).unwrap();
    // RK4 with friction: its springs, kept by contact within a step, are in the state too.
    for (stepper, name) in [
        (StepperKind::Verlet, "friction"),
        (StepperKind::Rk4, "friction-rk4"),
    ] {
        let s = settings(stepper, 4e-10, 2000, 50);
        let c = split_equals_whole(&scene, s, 1500, name);
        let r = c
            .state
            .rotation
            .as_ref()
            .expect("a frictional run keeps its springs");
        assert!(
            !r.springs.is_empty(),
            "{stepper}: springs are loaded at the split"
        );
        assert!(
            r.heat > 0.0,
            "{stepper}: slip has made heat before the split"
        );
    }
}

/// An observer that asks to stop once it has seen step `at`.
struct StopAt {
    at: u64,
    seen: bool,
}

impl Observer for StopAt {
    fn frame(&mut self, f: &Frame<'_>) -> crate::error::Result<()> {
        self.seen |= f.step >= self.at;
        Ok(())
    }
    fn interrupted(&mut self) -> bool {
        self.seen
    }
}

/// An interrupted run writes its state where it stopped, and resuming from it gives the
/// whole run's end.
#[test]
fn an_interrupted_run_resumes_from_where_it_stopped() {
    let dir = Dir::new("interrupt");
    let path = dir.file("stop.ckpt");
    let s = RunSettings {
        checkpoint: Some(path.display().to_string()),
        ..settings(StepperKind::Verlet, 1e-10, 1000, 100)
    };
    let err = crate::run::simulate(
        &bed(),
        &s,
        &mut StopAt {
            at: 300,
            seen: false,
        },
    );
    assert!(
        matches!(err, Err(Error::Interrupted { steps: 300, .. })),
        "{err:?}"
    );
    let c = Checkpoint::read(&path).unwrap();
    assert_eq!(c.step, 300);
    let mut whole = Recorder::default();
    let a = crate::run::simulate(
        &bed(),
        &RunSettings {
            checkpoint: None,
            ..s.clone()
        },
        &mut whole,
    )
    .unwrap();
    let b = crate::run::resume(&c, &s, &mut Recorder::default()).unwrap();
    same_summary(&a, &b);
}

/// Reads the checkpoint file's step at every progress report (each batch's start).
struct Watch {
    path: std::path::PathBuf,
    steps: Vec<u64>,
}

impl Observer for Watch {
    fn frame(&mut self, _: &Frame<'_>) -> crate::error::Result<()> {
        Ok(())
    }
    fn progress(&mut self, _: u64) {
        if let Ok(c) = Checkpoint::read(&self.path) {
            if self.steps.last() != Some(&c.step) {
                self.steps.push(c.step);
            }
        }
    }
}

/// Periodic checkpoints land on their steps, between the frames; the last one written is
/// the final state.
#[test]
fn periodic_checkpoints_land_on_their_steps() {
    let dir = Dir::new("every");
    let path = dir.file("every.ckpt");
    let s = RunSettings {
        checkpoint: Some(path.display().to_string()),
        checkpoint_every: Some(70),
        ..settings(StepperKind::Rk4, 2e-9, 300, 100)
    };
    let mut watch = Watch {
        path: path.clone(),
        steps: Vec::new(),
    };
    crate::run::simulate(&Scene::paper(), &s, &mut watch).unwrap();
    assert_eq!(watch.steps, [70, 140, 210, 280]);
    assert_eq!(Checkpoint::read(&path).unwrap().step, 300);
}

/// The settings a resumed run may not change are refused by name.
#[test]
fn a_resumed_run_keeps_its_stepper_and_step() {
    let dir = Dir::new("refuse");
    let path = dir.file("r.ckpt");
    let s = RunSettings {
        checkpoint: Some(path.display().to_string()),
        ..settings(StepperKind::Rk4, 2e-9, 100, 100)
    };
    crate::run::simulate(&Scene::paper(), &s, &mut Recorder::default()).unwrap();
    let c = Checkpoint::read(&path).unwrap();
    let field = |r: crate::error::Result<Summary>| match r {
        Err(Error::Invalid { field, .. }) => field,
        other => panic!("expected a refusal, got {other:?}"),
    };
    let later = RunSettings {
        t_end: 4e-7,
        ..s.clone()
    };
    let mut rec = Recorder::default();
    let cases = [
        (
            RunSettings {
                stepper: StepperKind::Verlet,
                ..later.clone()
            },
            "stepper",
        ),
        (
            RunSettings {
                dt: Some(1e-9),
                ..later.clone()
            },
            "dt",
        ),
        (s.clone(), "t_end"),
        (
            RunSettings {
                events: true,
                checkpoint: None,
                ..later.clone()
            },
            "events",
        ),
    ];
    for (bad, name) in cases {
        assert_eq!(field(crate::run::resume(&c, &bad, &mut rec)), name);
    }
    let e = RunSettings {
        checkpoint_every: Some(10),
        checkpoint: None,
        ..s.clone()
    }
    .validate()
    .unwrap_err();
    assert!(e.to_string().contains("checkpoint_every"), "{e}");
}

/// A foreign file, a truncated one and one with a flipped byte are each an `Error::Io`
/// naming the path and the fault; no byte flip anywhere panics.
#[test]
fn damaged_and_foreign_files_are_refused() {
    let dir = Dir::new("damage");
    let path = dir.file("d.ckpt");
    let s = RunSettings {
        checkpoint: Some(path.display().to_string()),
        ..settings(StepperKind::Verlet, 1e-10, 200, 100)
    };
    crate::run::simulate(&bed(), &s, &mut Recorder::default()).unwrap();
    let good = std::fs::read(&path).unwrap();
    let message = |bytes: &[u8]| match Checkpoint::from_bytes(&path, bytes) {
        Err(Error::Io { path: p, message }) => {
            assert_eq!(p, path.display().to_string());
            message
        }
        Err(e) => panic!("expected a file error, got {e}"),
        Ok(_) => "read".into(),
    };
    assert!(message(b"[scene]\nname = 'x'\n").contains("not a thermodem checkpoint"));
    assert!(message(&good[..good.len() / 2]).contains("damaged"));
    let step = (good.len() / 97).max(1);
    for at in (0..good.len()).step_by(step) {
        let mut bad = good.clone();
        bad[at] ^= 0x20;
        let m = message(&bad);
        assert_ne!(m, "read", "a flip at byte {at} was read as good");
    }
    let missing = Checkpoint::read(&dir.file("none.ckpt")).unwrap_err();
    assert!(missing.to_string().contains("none.ckpt"), "{missing}");
}

/// A crash mid-write leaves the previous checkpoint whole: the new one is written beside it
/// and renamed over it only once complete.
#[test]
fn a_failed_write_keeps_the_previous_checkpoint() {
    let dir = Dir::new("atomic");
    let path = dir.file("a.ckpt");
    format::write_atomic(&path, b"first").unwrap();
    // A temporary name that is a directory makes the write fail before the rename.
    let tmp = dir.file(&format!(".a.ckpt.{}.tmp", std::process::id()));
    std::fs::create_dir(&tmp).unwrap();
    assert!(format::write_atomic(&path, b"second").is_err());
    assert_eq!(std::fs::read(&path).unwrap(), b"first");
}

/// A fast gas in a fully periodic box: the lists' periodic images and offsets are part of
/// the checkpoint, so the split run crosses the faces as the whole run does.
#[test]
fn periodic_gas_split_equals_the_whole_run() {
    let gas = GranularGas {
        n: 200,
        rms_speed: 500.0,
        ..GranularGas::default()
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
    }
    for a in 0..3 {
        s.set_periodic(a, 0.0, side).unwrap();
    }
    let settings = settings(StepperKind::Verlet, 1e-10, 6000, 200);
    let c = split_equals_whole(&s, settings, 3000, "periodic");
    assert!(
        c.search.builds > 1,
        "{} builds before the split",
        c.search.builds
    );
    assert!(
        !c.search.ghosts.is_empty(),
        "the lists hold periodic images"
    );
}

/// The melting watch's state is part of the checkpoint: a run split after the spheres passed
/// a (test) melting curve reports the whole run's passings and largest T/T_m.
#[test]
fn melting_watch_split_equals_the_whole_run() {
    let m = Material {
        name: "steel-with-melt-curve".into(),
        melt_temperature: Some(320.0),
        melt_a: Some(1.5),
        ..Material::steel_4340()
    };
    let mut scene = Scene::new();
    for (x, v) in [(-0.0225, 250.0), (0.0225, -250.0)] {
        scene
            .add_particle([x, 0.0, 0.0], [v, 0.0, 0.0], 0.02, &m, 300.0)
            .unwrap();
    }
    let s = settings(StepperKind::Rk4, 2e-9, 9000, 100);
    let mut rec = Recorder::default();
    let whole = crate::run::simulate(&scene, &s, &mut rec).unwrap();
    let first = whole.melted.first().expect("the test curve is passed").time;
    let k = ((first / 2e-9) as u64 / 100 + 5) * 100;
    assert!(k < 9000);
    let c = split_equals_whole(&scene, s, k, "melt");
    assert!(c.melt.is_some_and(|m| m.melted.iter().any(|&x| x)));
}

/// Gravity and a moving wall: the walls' work is part of the state, the walls are placed at
/// the checkpoint's time, and the largest wall force is part of the books.
#[test]
fn gravity_and_a_moving_wall_split_equals_the_whole_run() {
    let mut scene = bed();
    scene.set_gravity([0.0, 0.0, -1e6]).unwrap();
    let w = (0..scene.walls().len())
        .find(|&w| scene.walls()[w].normal.x > 0.5)
        .expect("a side wall facing +x");
    scene.set_wall_velocity(w, [20.0, 0.0, 0.0]).unwrap();
    let s = settings(StepperKind::Verlet, 1e-10, 3000, 100);
    let c = split_equals_whole(&scene, s, 2000, "walls");
    assert!(
        c.state.wall_work != 0.0,
        "the wall has done work before the split"
    );
    assert!(c.tracked("book.peak_wall_force").unwrap() > 0.0);
}

/// A piston: its displacement and velocity are part of the state, and the
/// largest kinetic energy it had is part of the books; a bed pressed by a piston under
/// gravity splits bit for bit, with every stepper.
#[test]
fn a_piston_split_equals_the_whole_run() {
    let mut scene = bed();
    scene.set_gravity([0.0, 0.0, -1e6]).unwrap();
    // A lid just above the highest sphere (the projectile, flying down).
    let top = (0..scene.len())
        .map(|i| scene.positions()[i].z + scene.radii()[i])
        .fold(f64::NEG_INFINITY, f64::max);
    let lid = scene
        .add_wall([0.0, 0.0, top + 1e-7], [0.0, 0.0, -1.0])
        .unwrap();
    scene.set_wall_piston(lid, 1e-3, [0.0, 0.0, -1e3]).unwrap();
    for (stepper, tag) in [
        (StepperKind::Verlet, "piston-verlet"),
        (StepperKind::Rk4, "piston-rk4"),
        (StepperKind::Yoshida4, "piston-y4"),
    ] {
        let s = settings(stepper, 1e-10, 3000, 100);
        let c = split_equals_whole(&scene, s, 2000, tag);
        assert_eq!(c.state.pistons.len(), 1);
        assert!(
            c.state.pistons[0].velocity.z < 0.0,
            "{tag}: the piston moves"
        );
        assert!(c.tracked("piston_scale").unwrap() > 0.0);
    }
}

/// A dissipative bed under gravity with Verlet: the first pass of a resumed step is the
/// dissipative sub-flow's force pass, before any volume pass (it panicked on the restored
/// lists' missing geometry buffer); with a piston, its viscous kick is in the state too.
#[test]
fn a_dissipative_bed_with_a_piston_split_equals_the_whole_run() {
    let mut scene = Scene::new();
    let steel = Material {
        name: "steel-viscous".into(),
        dissipation: Some(crate::material::Dissipation {
            linear: 1.0,
            quadratic: 1.5,
        }),
        ..Material::steel_4340()
    };
    let bed = bed();
    for i in 0..bed.len() {
        let v = bed.velocities()[i];
        scene
            .add_particle(
                bed.positions()[i].into(),
                v.into(),
                bed.radii()[i],
                &steel,
                298.15,
            )
            .unwrap();
    }
    for w in bed.walls() {
        scene
            .add_wall(w.point.into(), w.normal.into_inner().into())
            .unwrap();
    }
    scene.set_gravity([0.0, 0.0, -1e6]).unwrap();
    let top = (0..scene.len())
        .map(|i| scene.positions()[i].z + scene.radii()[i])
        .fold(f64::NEG_INFINITY, f64::max);
    let lid = scene
        .add_wall([0.0, 0.0, top + 1e-7], [0.0, 0.0, -1.0])
        .unwrap();
    scene.set_wall_piston(lid, 1e-4, [0.0, 0.0, -1e3]).unwrap();
    let s = settings(StepperKind::Verlet, 1e-10, 3000, 100);
    let c = split_equals_whole(&scene, s, 2000, "viscous-piston");
    assert!(c.state.pistons[0].velocity.z != 0.0);
}
