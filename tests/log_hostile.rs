//! The log reader and writer against a hostile user (classes 1-4), through the
//! public API only: files that are not MCAP, damaged logs, logs cut short, two writers on one
//! path. `crates/core/src/log/fuzz_tests.rs` fuzzes the same reader harder.
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use thermodem::log::{self, LogOptions, McapLogger};
use thermodem::{simulate, Error, RunSettings, Scene};

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("thermodem-hostile-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// The paper's run, 251 frames, in 4 KiB chunks.
fn small_log(path: &Path) -> log::RunLog {
    let scene = Scene::paper();
    let settings = RunSettings {
        record_every: 100,
        ..scene.run.clone()
    };
    let options = LogOptions {
        chunk_size: 4096,
        ..LogOptions::default()
    };
    let mut logger = McapLogger::create(path, &scene, &settings, &options).unwrap();
    simulate(&scene, &settings, &mut logger).unwrap();
    drop(logger);
    log::read(path).unwrap()
}

#[test]
fn files_that_are_not_mcap_are_io_errors_not_aborts() {
    let toml = tmp("scene.toml");
    std::fs::write(&toml, Scene::paper().to_toml_string()).unwrap();
    let png = tmp("x.png");
    std::fs::write(
        &png,
        b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x10\0\0\0\x10\x08\x06",
    )
    .unwrap();
    let zip = tmp("run.npz");
    std::fs::write(&zip, b"PK\x03\x04\x14\0\0\0\x08\0".repeat(40)).unwrap();
    for p in [
        toml.as_path(),
        png.as_path(),
        zip.as_path(),
        Path::new("/etc/passwd"),
    ] {
        if !p.exists() {
            continue;
        }
        for r in [log::inspect(p).map(|_| ()), log::read(p).map(|_| ())] {
            match r {
                Err(Error::Io { path, message }) => {
                    assert_eq!(Path::new(&path), p);
                    assert!(message.contains("not an MCAP file"), "{message}");
                }
                other => panic!("{}: {other:?}", p.display()),
            }
        }
    }
}

#[test]
fn damaged_logs_are_io_errors_never_panics_or_different_numbers() {
    let path = tmp("orig.mcap");
    let want = small_log(&path);
    let bytes = std::fs::read(&path).unwrap();
    let bad = tmp("bad.mcap");
    let mut rng = 0x9e37_79b9_7f4a_7c15u64;
    let (mut errors, mut panics, mut different) = (0, 0, 0);
    for i in 0..400 {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        let mut m = bytes.clone();
        let at = (rng % m.len() as u64) as usize;
        if i % 2 == 0 {
            m[at] ^= 1 << (rng >> 60 & 7);
        } else {
            // A huge length or count.
            let end = (at + 8).min(m.len());
            m[at..end].copy_from_slice(&u64::MAX.to_le_bytes()[..end - at]);
        }
        std::fs::write(&bad, &m).unwrap();
        match catch_unwind(AssertUnwindSafe(|| (log::read(&bad), log::inspect(&bad)))) {
            Err(_) => panics += 1,
            Ok((r, s)) => {
                match r {
                    Err(Error::Io { message, .. }) if message.contains("byte") => errors += 1,
                    Err(e) => panic!("mutation {i}: not a file error: {e}"),
                    Ok(log) if log.recorder == want.recorder && log.metadata == want.metadata => {}
                    Ok(_) => different += 1,
                }
                assert!(matches!(s, Err(Error::Io { .. }) | Ok(_)));
            }
        }
    }
    assert_eq!((panics, different), (0, 0), "{errors} errors");
    assert!(errors > 350);
}

#[test]
fn a_log_cut_short_reads_back_its_complete_frames() {
    let path = tmp("whole.mcap");
    let want = small_log(&path);
    let bytes = std::fs::read(&path).unwrap();
    // Cut in the middle: the last chunks and the summary are gone.
    let cut = tmp("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let got = log::read(&cut).expect("a file cut short is readable");
    let frames = got.recorder.frames();
    assert!(frames > 5 && frames < want.recorder.frames(), "{frames}");
    assert_eq!(got.recorder.time[..], want.recorder.time[..frames]);
    assert_eq!(
        got.recorder.position[..],
        want.recorder.position[..6 * frames]
    );
    let t = got.truncated.as_ref().expect("and says so");
    assert_eq!(t.frames as usize, frames);
    assert!(log::inspect(&cut).unwrap().truncated.is_some());
    let out = tmp("recovered.mcap");
    let r = log::recover(&cut, &out).unwrap();
    assert_eq!(r.frames as usize, frames);
    let back = log::read(&out).unwrap();
    assert!(back.truncated.is_none());
    assert_eq!(back.recorder, got.recorder);
}

#[test]
fn two_writers_to_one_log() {
    let scene = Scene::paper();
    let path = tmp("shared.mcap");
    let _first = McapLogger::create(&path, &scene, &scene.run, &LogOptions::default()).unwrap();
    let e = McapLogger::create(&path, &scene, &scene.run, &LogOptions::default())
        .err()
        .expect("the second writer fails at start");
    assert!(e.to_string().contains(&path.display().to_string()), "{e}");
}
