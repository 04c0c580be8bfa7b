//! The reader against damaged and truncated logs: a seeded mutation loop over a real log, and
//! a cut at every record boundary (and inside every record) of a small one. The bar: every
//! outcome is a typed error ([`Error::Io`] naming the offset), the same data as the original,
//! or, for a file cut short, exactly its complete frames; never a panic or different data.
//!
//! `THERMODEM_FUZZ_MUTATIONS` sets the number of mutations (default 600); the counts are
//! printed (`cargo test -p thermodem-core --lib fuzz -- --nocapture`).

use super::parse::{scan, End, Place, ScanOptions};
use super::{inspect, read, recover, LogOptions, McapLogger, RunLog};
use crate::error::Error;
use crate::observe::Recorder;
use crate::{simulate, RunSettings, Scene};
use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("thermodem-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The paper's run, 51 frames, in chunks of 2 KiB (about 30 of them).
fn small_log(path: &Path) {
    let scene = Scene::paper();
    let settings = RunSettings {
        record_every: 500,
        ..scene.run.clone()
    };
    let options = LogOptions {
        chunk_size: 2048,
        ..LogOptions::default()
    };
    let mut logger = McapLogger::create(path, &scene, &settings, &options).unwrap();
    simulate(&scene, &settings, &mut logger).unwrap();
}

/// A small xorshift generator: the same mutations on every run.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Offsets of the top-level records, and per chunk its end.
fn boundaries(path: &Path) -> (Vec<u64>, BTreeMap<u64, u64>) {
    let mut starts = Vec::new();
    let mut ends = BTreeMap::new();
    scan(path, ScanOptions::default(), &mut |r| {
        starts.push(r.offset);
        if r.op == mcap::records::op::CHUNK {
            ends.insert(r.offset, r.offset + 9 + r.body.len() as u64);
        }
        Ok(())
    })
    .unwrap();
    (starts, ends)
}

/// Per message (in file order): its channel and the end of its chunk.
fn message_ends(path: &Path, chunk_ends: &BTreeMap<u64, u64>) -> Vec<(u16, u64)> {
    let mut out = Vec::new();
    let options = ScanOptions {
        decode_chunks: true,
        salvage: false,
    };
    scan(path, options, &mut |r| {
        if let (mcap::records::op::MESSAGE, Place::Chunk(c)) = (r.op, r.place) {
            out.push((u16::from_le_bytes([r.body[0], r.body[1]]), chunk_ends[&c]));
        }
        Ok(())
    })
    .unwrap();
    out
}

/// The first `frames` frames of a log.
fn prefix(log: &RunLog, frames: usize) -> (Recorder, Vec<f64>) {
    let mut r = log.recorder.clone();
    let n = r.n;
    if frames == 0 {
        r.n = 0;
    }
    r.time.truncate(frames);
    r.step.truncate(frames);
    r.position.truncate(3 * n * frames);
    r.velocity.truncate(3 * n * frames);
    for v in [
        &mut r.density,
        &mut r.pressure,
        &mut r.internal_energy,
        &mut r.temperature,
        &mut r.entropy,
    ] {
        v.truncate(n * frames);
    }
    for v in [
        &mut r.kinetic_energy,
        &mut r.internal_energy_total,
        &mut r.total_energy,
    ] {
        v.truncate(frames);
    }
    let mut e = log.relative_error.clone();
    e.truncate(frames);
    (r, e)
}

fn same(a: &RunLog, b: &RunLog) -> bool {
    a.recorder == b.recorder
        && a.relative_error == b.relative_error
        && a.summary == b.summary
        && a.metadata == b.metadata
        && a.scene_toml == b.scene_toml
        && a.library == b.library
        && a.message_counts == b.message_counts
        && b.truncated.is_none()
}

fn inspection_text(p: &Path) -> Result<String, Error> {
    inspect(p).map(|mut i| {
        i.file_size = 0;
        format!("{i:?}")
    })
}

#[derive(Default, Debug)]
struct Counts {
    tried: u64,
    typed_error: u64,
    identical: u64,
    /// Read back as cut short, with a warning, holding a prefix of the frames.
    recovered_prefix: u64,
    bad: u64,
}

fn mutate(rng: &mut Rng, bytes: &[u8], starts: &[u64]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let at = rng.below(b.len());
    match rng.below(7) {
        0 => b[at] ^= 1 << rng.below(8),
        1 => b[at] = rng.next() as u8,
        2 => {
            // A length field: a record's (or a field in a record's first 48 bytes: a chunk's
            // sizes, a string's length), or any 8 bytes, set to a huge or a random value.
            let at = if rng.below(2) == 0 {
                let field = [1, 1 + 8 * rng.below(6), 1 + rng.below(48)][rng.below(3)];
                (starts[rng.below(starts.len())] as usize + field).min(b.len() - 1)
            } else {
                at
            };
            let v = [
                u64::MAX,
                1 << 62,
                4658995805300981760,
                rng.next() >> rng.below(64),
            ][rng.below(4)];
            let end = (at + 8).min(b.len());
            b[at..end].copy_from_slice(&v.to_le_bytes()[..end - at]);
        }
        3 => {
            let n = 1 + rng.below(64).min(b.len() - at - 1);
            b.drain(at..at + n);
        }
        4 => {
            let junk: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.next() as u8).collect();
            b.splice(at..at, junk);
        }
        5 => {
            // Several bytes at once.
            for _ in 0..2 + rng.below(8) {
                let i = rng.below(b.len());
                b[i] = rng.next() as u8;
            }
        }
        _ => {
            // A u32 field (a CRC, a string length) set to zero or all ones.
            let end = (at + 4).min(b.len());
            let v = if rng.below(2) == 0 { 0u8 } else { 0xff };
            b[at..end].iter_mut().for_each(|x| *x = v);
        }
    }
    b
}

#[test]
fn mutated_logs_give_typed_errors_or_the_same_data() {
    let d = dir();
    let orig = d.join("orig.mcap");
    small_log(&orig);
    let bytes = std::fs::read(&orig).unwrap();
    let want = read(&orig).unwrap();
    let want_inspect = inspection_text(&orig).unwrap();
    let (starts, _) = boundaries(&orig);
    let n: u64 = std::env::var("THERMODEM_FUZZ_MUTATIONS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let mut rng = Rng(0x5eed_1234_abcd_0017);
    let mut c = Counts::default();
    let mut bad = Vec::new();
    let path = d.join("mutated.mcap");
    for i in 0..n {
        let m = mutate(&mut rng, &bytes, &starts);
        if m == bytes {
            continue;
        }
        std::fs::write(&path, &m).unwrap();
        c.tried += 1;
        let got = catch_unwind(AssertUnwindSafe(|| (read(&path), inspection_text(&path))));
        match got {
            Err(_) => {
                c.bad += 1;
                bad.push(format!("mutation {i}: panic"));
            }
            Ok((r, s)) => {
                let read_ok = match &r {
                    Err(Error::Io { message, .. }) => {
                        message.contains("byte") || message.contains("MCAP")
                    }
                    Err(_) => false,
                    Ok(log) => match &log.truncated {
                        None => same(&want, log),
                        Some(t) => {
                            let (rec, err) = prefix(&want, t.frames as usize);
                            log.recorder == rec && log.relative_error == err
                        }
                    },
                };
                let inspect_ok = match &s {
                    Err(Error::Io { .. }) => true,
                    Err(_) => false,
                    Ok(text) => *text == want_inspect || text.contains("truncated: Some"),
                };
                if read_ok && inspect_ok {
                    if matches!(&r, Ok(log) if log.truncated.is_some()) {
                        c.recovered_prefix += 1;
                    } else if r.is_ok() {
                        c.identical += 1;
                    } else {
                        c.typed_error += 1;
                    }
                } else {
                    c.bad += 1;
                    bad.push(format!(
                        "mutation {i}: read {:?} / inspect {:?}",
                        r.err(),
                        s.err()
                    ));
                }
            }
        }
    }
    eprintln!("reader fuzz: {c:?}");
    assert!(
        bad.is_empty(),
        "{} bad outcomes: {:#?}",
        bad.len(),
        &bad[..bad.len().min(10)]
    );
    assert!(c.tried >= n * 9 / 10);
}

/// Checks a cut at `cut` bytes: read gives the complete frames with a warning, inspect agrees,
/// recover writes a closed log of the same frames.
fn check_cut(bytes: &[u8], cut: usize, msgs: &[(u16, u64)], want: &RunLog, d: &Path) {
    let path = d.join("cut.mcap");
    std::fs::write(&path, &bytes[..cut]).unwrap();
    let mut per: BTreeMap<u16, u64> = BTreeMap::new();
    for (ch, end) in msgs {
        let e = per.entry(*ch).or_insert(0);
        if *end <= cut as u64 {
            *e += 1;
        }
    }
    let frames = per.values().copied().min().unwrap_or(0) as usize;
    let log = match read(&path) {
        Ok(log) => log,
        // Cut before the run's metadata or the scene were complete: nothing to recover.
        Err(Error::Io { .. }) if frames == 0 => return,
        Err(e) => panic!("cut at {cut}: {e}"),
    };
    let t = log.truncated.as_ref().expect("a cut file says so");
    assert_eq!(t.frames as usize, frames, "cut at {cut}");
    assert_eq!(t.file_size, cut as u64);
    let (rec, err) = prefix(want, frames);
    assert_eq!(log.recorder, rec, "cut at {cut}");
    assert_eq!(log.relative_error, err, "cut at {cut}");
    let i = inspect(&path).unwrap();
    assert_eq!(i.truncated.as_ref().map(|t| t.frames), Some(frames as u64));
    let out = d.join("recovered.mcap");
    let r = match recover(&path, &out) {
        Ok(r) => r,
        Err(Error::Io { .. }) if frames == 0 => return,
        Err(e) => panic!("cut at {cut}: recover: {e}"),
    };
    assert_eq!(r.frames as usize, frames);
    let back = read(&out).unwrap();
    assert!(
        back.truncated.is_none(),
        "cut at {cut}: the recovered log is closed"
    );
    assert_eq!(back.recorder, rec, "cut at {cut}: recovered frames");
    assert_eq!(back.scene_toml, log.scene_toml, "cut at {cut}");
    assert_eq!(
        back.metadata.get("run"),
        log.metadata.get("run"),
        "cut at {cut}"
    );
    if frames > 0 {
        assert_eq!(back.scene_toml, want.scene_toml);
        assert_eq!(back.metadata["run"], want.metadata["run"]);
    }
    // The run's own closing record when the cut came after it, else the one recover adds.
    let had_summary = log.metadata.contains_key("summary");
    assert_eq!(
        back.metadata.contains_key("summary"),
        had_summary,
        "cut at {cut}"
    );
    assert_eq!(
        back.metadata.contains_key("error"),
        !had_summary,
        "cut at {cut}"
    );
}

#[test]
fn a_log_cut_at_any_record_boundary_reads_back_its_complete_frames() {
    let d = dir();
    let orig = d.join("cut-orig.mcap");
    small_log(&orig);
    let bytes = std::fs::read(&orig).unwrap();
    let want = read(&orig).unwrap();
    let (starts, chunk_ends) = boundaries(&orig);
    let msgs = message_ends(&orig, &chunk_ends);
    let mut rng = Rng(17);
    let mut cuts = 0;
    for w in starts.windows(2) {
        let (a, b) = (w[0] as usize, w[1] as usize);
        for cut in [a, a + 1, a + 9, a + rng.below(b - a)] {
            if cut < b {
                check_cut(&bytes, cut, &msgs, &want, &d);
                cuts += 1;
            }
        }
    }
    // The summary section onwards: every frame is there, the file is still not closed.
    let last = *starts.last().unwrap() as usize;
    check_cut(&bytes, last, &msgs, &want, &d);
    check_cut(&bytes, bytes.len() - 1, &msgs, &want, &d);
    eprintln!("{cuts} cuts at and inside {} records", starts.len());
    assert!(cuts > 100);
    assert!(matches!(
        scan(&orig, ScanOptions::default(), &mut |_| Ok(())),
        Ok(End::Closed)
    ));
}

#[test]
fn files_that_are_not_mcap_are_typed_errors() {
    let d = dir();
    let mut cases: Vec<(&str, Vec<u8>)> = vec![
        ("empty", vec![]),
        ("passwd", b"root:x:0:0:root:/root:/bin/bash\n".to_vec()),
        ("png", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x10".to_vec()),
        ("npz", b"PK\x03\x04\x14\0\0\0\0\0".repeat(20)),
        ("toml", b"[[materials]]\nname = \"x\"\n".to_vec()),
    ];
    // The magic, then a header whose length is the one the probe's abort asked for.
    let mut huge = super::parse::MAGIC.to_vec();
    huge.push(1);
    huge.extend_from_slice(&4658995805300981760u64.to_le_bytes());
    huge.extend_from_slice(super::parse::MAGIC);
    cases.push(("huge length", huge));
    for (name, b) in cases {
        let p = d.join(format!("{}.bin", name.replace(' ', "_")));
        std::fs::write(&p, &b).unwrap();
        for r in [read(&p).map(|_| ()), inspect(&p).map(|_| ())] {
            match r {
                Err(Error::Io { path, message }) => {
                    assert!(path.ends_with(".bin"), "{name}: {path}");
                    assert!(
                        message.contains("MCAP") || message.contains("byte"),
                        "{name}: {message}"
                    );
                }
                other => panic!("{name}: {other:?}"),
            }
        }
    }
}
