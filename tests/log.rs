//! MCAP run logs: round trip, channel selection, faults, memory bound (`docs/LOG_FORMAT.md`).
use std::path::{Path, PathBuf};
use thermodem::log::{self, Channels, LogOptions, McapLogger};
use thermodem::run::{Energy, Frame};
use thermodem::state::{Properties, State};
use thermodem::{simulate, Error, Observer, Recorder, RunSettings, Scene, StepperKind, Tee};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("thermodem-log-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn paper_settings(record_every: u64) -> RunSettings {
    RunSettings {
        record_every,
        ..Scene::paper().run
    }
}

/// Stops the run (as Ctrl-C would) once it has seen `after` frames.
struct StopAfter {
    seen: usize,
    after: usize,
}
impl Observer for StopAfter {
    fn frame(&mut self, _: &Frame<'_>) -> thermodem::Result<()> {
        self.seen += 1;
        Ok(())
    }
    fn interrupted(&mut self) -> bool {
        self.seen >= self.after
    }
}

#[test]
fn paper_run_round_trips_exactly() {
    let scene = Scene::paper();
    let settings = paper_settings(25);
    let path = tmp("paper.mcap");
    let mut rec = Recorder::default();
    let mut logger = McapLogger::create(&path, &scene, &settings, &LogOptions::default()).unwrap();
    let summary = simulate(&scene, &settings, &mut Tee(&mut rec, &mut logger)).unwrap();
    assert_eq!(logger.frames(), 1001);
    drop(logger);

    let back = log::read(&path).unwrap();
    assert_eq!(back.recorder, rec, "frames differ after the round trip");
    assert_eq!(back.summary.as_ref(), Some(&summary));
    assert!(back.error().is_none());
    assert_eq!(back.library, format!("thermodem {}", thermodem::VERSION));
    assert_eq!(back.relative_error.len(), 1001);
    assert_eq!(back.relative_error[0], 0.0);
    assert!(back
        .relative_error
        .iter()
        .all(|e| *e <= summary.max_energy_error));
    for topic in ["/particles", "/energy", "/scene"] {
        assert_eq!(back.message_counts[topic], 1001, "{topic}");
    }

    // The attachment is the scene; `run.settings` the settings actually used.
    let toml = back.scene_toml.as_deref().unwrap();
    assert_eq!(Scene::from_toml_str(toml).unwrap(), scene);

    let run = &back.metadata["run"];
    let num = |k: &str| run[k].parse::<f64>().unwrap();
    assert_eq!(num("dt"), 1e-9);
    assert_eq!(num("t_end"), 25e-6);
    assert_eq!(num("record_every"), 25.0);
    assert_eq!(num("record_interval"), 25.0 * 1e-9);
    assert_eq!(num("time_scale"), log::DEFAULT_TIME_SCALE);
    assert_eq!(run["stepper"], "\"rk4\"");
    assert!(
        run["settings"].contains("\"record_every\":25"),
        "{}",
        run["settings"]
    );
    assert_eq!(run["version"], format!("\"{}\"", thermodem::VERSION));
    assert!(run.contains_key("git_revision"));
    assert!(run["materials"].contains("\"steel-4340\""));
    assert!(
        run["particles"].contains("\"radius\":[0.02,0.02]"),
        "{}",
        run["particles"]
    );

    let info = log::inspect(&path).unwrap();
    assert_eq!(info.library, back.library);
    assert_eq!(info.summary.as_ref(), Some(&summary));
    let topics: Vec<_> = info.channels.iter().map(|c| c.topic.as_str()).collect();
    assert_eq!(topics, ["/particles", "/energy", "/scene"]);
    assert_eq!(info.message_count, 3 * 1001);
    assert_eq!(info.channels[2].schema_name, "foxglove.SceneUpdate");
    assert_eq!(info.channels[0].schema_name, "thermodem.Particles");
    // Log time = sim time × 1e5: the run's 25 μs play back in 2.5 s.
    assert_eq!(info.log_time_range, (0, 2_500_000_000));
    assert!(info.chunk_count >= 1);
    assert_eq!(info.attachments[0].0, "scene.toml");
}

#[test]
fn symplectic_run_round_trips_with_auto_dt() {
    let scene = Scene::paper();
    let settings = RunSettings {
        stepper: StepperKind::Yoshida4,
        dt: None,
        record_every: 400,
        ..Scene::paper().run
    };
    let path = tmp("yoshida.mcap");
    let mut rec = Recorder::default();
    let mut logger = McapLogger::create(&path, &scene, &settings, &LogOptions::default()).unwrap();
    let summary = simulate(&scene, &settings, &mut Tee(&mut rec, &mut logger)).unwrap();
    drop(logger);
    let back = log::read(&path).unwrap();
    assert_eq!(back.recorder, rec);
    assert_eq!(back.summary, Some(summary.clone()));
    let run = &back.metadata["run"];
    assert_eq!(run["dt"].parse::<f64>().unwrap(), summary.dt);
    assert_eq!(run["dt_source"], "\"auto\"");
}

#[test]
fn channels_that_are_off_are_absent() {
    let scene = Scene::paper();
    let settings = paper_settings(250);
    let path = tmp("energy-only.mcap");
    let options = LogOptions {
        channels: Channels::parse(&["energy"]).unwrap(),
        ..LogOptions::default()
    };
    let mut rec = Recorder::default();
    let mut logger = McapLogger::create(&path, &scene, &settings, &options).unwrap();
    simulate(&scene, &settings, &mut Tee(&mut rec, &mut logger)).unwrap();
    drop(logger);
    let info = log::inspect(&path).unwrap();
    let topics: Vec<_> = info.channels.iter().map(|c| c.topic.as_str()).collect();
    assert_eq!(topics, ["/energy"]);
    let back = log::read(&path).unwrap();
    assert_eq!(back.recorder.time, rec.time);
    assert_eq!(back.recorder.step, rec.step);
    assert_eq!(back.recorder.total_energy, rec.total_energy);
    assert!(back.recorder.position.is_empty());
    assert_eq!(back.metadata["run"]["channels"], "[\"energy\"]");
}

#[test]
fn interrupted_run_leaves_a_closed_file_with_its_frames_and_the_error() {
    let scene = Scene::paper();
    let settings = paper_settings(100);
    let path = tmp("interrupted.mcap");
    let mut rec = Recorder::default();
    let mut stop = StopAfter { seen: 0, after: 7 };
    let mut logger = McapLogger::create(&path, &scene, &settings, &LogOptions::default()).unwrap();
    let mut both = Tee(&mut rec, &mut logger);
    let err = simulate(&scene, &settings, &mut Tee(&mut both, &mut stop)).unwrap_err();
    assert!(matches!(err, Error::Interrupted { .. }), "{err}");
    drop(logger);

    // A valid file: the summary section is there, every frame so far and the error too.
    let info = log::inspect(&path).unwrap();
    assert_eq!(info.message_count, 3 * 7);
    assert!(info.summary.is_none());
    let back = log::read(&path).unwrap();
    assert_eq!(back.recorder, rec);
    assert_eq!(back.recorder.frames(), 7);
    let e = back.error().unwrap();
    assert_eq!(e["kind"], "\"Interrupted\"");
    assert_eq!(e["frames_written"], "7");
    assert!(e["message"].contains("interrupted at t = "), "{e:?}");
    assert_eq!(e["steps"], "600");
}

#[test]
fn a_run_that_fails_records_its_error() {
    let scene = Scene::paper();
    // At 50 ns steps RK4's energy error reaches ~3e-8 in contact: a 1e-9 tolerance stops the run.
    let settings = RunSettings {
        dt: Some(50e-9),
        energy_tolerance: Some(1e-9),
        record_every: 1,
        ..Scene::paper().run
    };
    let path = tmp("drift.mcap");
    let mut logger = McapLogger::create(&path, &scene, &settings, &LogOptions::default()).unwrap();
    let err = simulate(&scene, &settings, &mut logger).unwrap_err();
    assert!(matches!(err, Error::EnergyDrift { .. }), "{err}");
    drop(logger);
    let back = log::read(&path).unwrap();
    let e = back.error().unwrap();
    assert_eq!(e["kind"], "\"Numerical\"");
    assert!(e["message"].contains("energy error"), "{e:?}");
    assert_eq!(
        e["frames_written"].parse::<usize>().unwrap(),
        back.recorder.frames()
    );
    assert!(back.recorder.frames() > 1);
}

#[test]
fn unwritable_paths_fail_before_stepping() {
    let scene = Scene::paper();
    let bad = Path::new("/nonexistent-thermodem-dir/run.mcap");
    let e = McapLogger::create(bad, &scene, &scene.run, &LogOptions::default())
        .err()
        .unwrap();
    assert!(matches!(e, Error::Io { .. }), "{e}");
    assert!(
        e.to_string()
            .contains("/nonexistent-thermodem-dir/run.mcap"),
        "{e}"
    );
    // A full disk: /dev/full fails every write with ENOSPC.
    if Path::new("/dev/full").exists() {
        let e = McapLogger::create("/dev/full", &scene, &scene.run, &LogOptions::default())
            .err()
            .unwrap();
        assert!(e.to_string().contains("No space left"), "{e}");
    }
}

#[test]
fn an_unfinished_logger_closes_its_file_when_dropped() {
    let scene = Scene::paper();
    let path = tmp("dropped.mcap");
    {
        let logger = McapLogger::create(&path, &scene, &scene.run, &LogOptions::default());
        drop(logger.unwrap());
    }
    let back = log::read(&path).unwrap();
    assert!(back.error().unwrap()["message"].contains("dropped before the run finished"));
    assert!(back.metadata.contains_key("run"));
}

/// Peak-RSS growth while logging `FRAMES` frames of `N` particles, measured in a child process
/// (this test binary re-run with `THERMODEM_LOG_MEMORY_CHILD` set) so other tests don't count.
const N: usize = 100_000;
const FRAMES: u64 = 40;

fn status_kib(key: &str) -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = s.lines().find(|l| l.starts_with(key)).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

fn memory_child() {
    let mut scene = Scene::new();
    let steel = thermodem::Material::steel_4340();
    let side = (N as f64).cbrt().ceil() as usize;
    for i in 0..N {
        let (x, y, z) = (i % side, (i / side) % side, i / (side * side));
        let p = [x as f64 * 0.01, y as f64 * 0.01, z as f64 * 0.01];
        let v = [(i % 7) as f64, 0.0, -((i % 5) as f64)];
        scene.add_particle(p, v, 0.004, &steel, 300.0).unwrap();
    }
    let props = Properties::from_scene(&scene);
    let mut state = State::from_scene(&scene, &props);
    let eval = thermodem::model::Eval::new(&props);
    let path = tmp("memory.mcap");
    let mut logger = McapLogger::create(&path, &scene, &scene.run, &LogOptions::default()).unwrap();
    let energy = Energy {
        kinetic: 1.0,
        internal: 0.0,
        rotational: 0.0,
        tangential: 0.0,
        potential: 0.0,
        wall_work: 0.0,
        total: 1.0,
        relative_error: 0.0,
    };
    // Encoded size of one frame on every channel.
    let frame_bytes = {
        let pos: Vec<[f64; 3]> = state.position.iter().map(|p| [p.x, p.y, p.z]).collect();
        let per = vec![300.0; N];
        let view = log::protobuf::FrameView {
            step: 0,
            time: 0.0,
            position: &pos,
            velocity: &pos,
            density: &per,
            pressure: &per,
            internal_energy: &per,
            temperature: &per,
            entropy: &per,
            angular_velocity: &[],
            orientation: &[],
        };
        let mut buf = Vec::new();
        log::protobuf::encode_particles(&view, &mut buf);
        let enc = log::foxglove::SceneEncoder::new(scene.radii(), 300.0, 400.0);
        enc.encode(&pos, &[], &per, 0, &mut buf);
        buf.len() as u64
    };

    let before = status_kib("VmRSS:");
    for k in 0..FRAMES {
        for (i, p) in state.position.iter_mut().enumerate() {
            p.x += 1e-6 * ((i as u64 + k) % 3) as f64;
        }
        state.internal_energy[k as usize] += 1.0;
        let f = Frame {
            step: k,
            time: k as f64 * 1e-9,
            state: &state,
            eval: &eval,
            props: &props,
            energy,
            periodic: Default::default(),
            walls: &[],
            wall_force: &[],
        };
        logger.frame(&f).unwrap();
    }
    logger
        .finish(Err(&Error::Interrupted {
            time: 0.0,
            steps: 0,
        }))
        .unwrap();
    let peak = status_kib("VmHWM:");
    let info = log::inspect(&path).unwrap();
    assert_eq!(info.message_count, 3 * FRAMES);
    std::fs::remove_file(&path).unwrap();
    println!(
        "MEMORY frame_bytes={frame_bytes} growth_bytes={}",
        (peak.saturating_sub(before)) * 1024
    );
}

#[test]
fn logging_a_large_run_holds_a_bounded_number_of_frames() {
    if std::env::var_os("THERMODEM_LOG_MEMORY_CHILD").is_some() {
        memory_child();
        return;
    }
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "logging_a_large_run_holds_a_bounded_number_of_frames",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("THERMODEM_LOG_MEMORY_CHILD", "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let at = stdout
        .find("MEMORY ")
        .expect("the child reports its memory");
    let line = stdout[at..].lines().next().unwrap();
    let field = |k: &str| -> u64 {
        let f = line.split_whitespace().find(|f| f.starts_with(k)).unwrap();
        f[k.len() + 1..].parse().unwrap()
    };
    let (frame, growth) = (field("frame_bytes"), field("growth_bytes"));
    // 40 frames of 10⁵ particles are ~40 encoded frames (19 MB each); the logger holds two
    // batches of captured frames (80 B a particle each, under half an encoded frame), one
    // encoded message and zstd's window: the bound is two encoded frames and 32 MiB.
    let bound = 2 * frame + 32 * 1024 * 1024;
    eprintln!("frame {frame} B, peak growth {growth} B, bound {bound} B");
    assert!(
        frame > 15_000_000,
        "a 10⁵-particle frame is ~19 MB, got {frame}"
    );
    assert!(
        growth <= bound,
        "logging grew the peak RSS by {growth} B, over the bound {bound} B ({} frames)",
        growth as f64 / frame as f64
    );
}

#[test]
fn a_second_writer_to_a_log_fails_at_start_and_leaves_the_first_alone() {
    let scene = Scene::paper();
    let path = tmp("two-writers.mcap");
    let first = McapLogger::create(&path, &scene, &scene.run, &LogOptions::default()).unwrap();
    let size = std::fs::metadata(&path).unwrap().len();
    assert!(size > 0);
    // Another thread of this process, as a second run would.
    let p = path.clone();
    let second = std::thread::spawn(move || {
        let scene = Scene::paper();
        McapLogger::create(&p, &scene, &scene.run, &LogOptions::default()).err()
    })
    .join()
    .unwrap()
    .expect("the second writer fails");
    match &second {
        Error::Io { path: p, message } => {
            assert_eq!(Path::new(p), path.as_path());
            assert!(
                message.contains("another run is writing this log"),
                "{message}"
            );
        }
        e => panic!("{e}"),
    }
    assert_eq!(std::fs::metadata(&path).unwrap().len(), size, "not emptied");
    drop(first);
    let back = log::read(&path).unwrap();
    assert!(back.truncated.is_none() && back.metadata.contains_key("run"));
    // Closed: the path can be written again.
    let again = McapLogger::create(&path, &scene, &scene.run, &LogOptions::default());
    assert!(again.is_ok());
}
