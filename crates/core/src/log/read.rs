//! Reading run logs back: [`read`] streams a whole file into a [`RunLog`] (the same
//! [`Recorder`] and [`Summary`] the run produced in memory); [`inspect`] reads only the header,
//! the summary section and the metadata records.

use super::parse::{scan, End, Fields, Place, Rec, ScanOptions};
use super::protobuf::decode_particles;
use crate::error::{Error, Result};
use crate::observe::{Recorder, Summary};
use mcap::records::op;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// Metadata records by name; each value is JSON text.
pub type MetadataRecords = BTreeMap<String, BTreeMap<String, String>>;

/// A run log read back.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    /// The header's library string (`thermodem <version>`).
    pub library: String,
    /// The frames, as the in-memory [`Recorder`] holds them. Fields of channels that were not
    /// logged are empty (`/particles`: per-particle arrays; `/energy`: energy totals).
    pub recorder: Recorder,
    /// Relative energy error |E - E0|/E0 of each frame (from `/energy`).
    pub relative_error: Vec<f64>,
    /// The run's summary, when it finished.
    pub summary: Option<Summary>,
    /// Every metadata record (`run`, and `summary` or `error`).
    pub metadata: MetadataRecords,
    /// The scene's TOML (the `scene.toml` attachment).
    pub scene_toml: Option<String>,
    /// Messages per topic (of the complete frames, when the file was cut short).
    pub message_counts: BTreeMap<String, u64>,
    /// Where the file ends, when it was cut short (a kill, a full disk): every complete frame
    /// before that point was read.
    pub truncated: Option<Truncation>,
}

/// A log that ends early: what was recovered and where the readable part ends.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Truncation {
    /// Bytes of complete records (the rest of the file was not readable).
    pub at: u64,
    /// The file's size.
    pub file_size: u64,
    /// Complete frames recovered (frames with a message on every channel).
    pub frames: u64,
    /// Why reading stopped at `at`.
    pub reason: String,
}

impl Truncation {
    /// The warning readers print: how many frames were recovered and where the file ends.
    pub fn warning(&self, path: &str) -> String {
        format!(
            "{path} was not closed (the run was killed or the disk filled): recovered {} \
             complete frames from the first {} of its {} bytes ({}); `thermodem recover` \
             rewrites it as a closed log",
            self.frames, self.at, self.file_size, self.reason
        )
    }
}

impl RunLog {
    /// The `error` metadata record, when the run stopped on an error or an interrupt.
    pub fn error(&self) -> Option<&BTreeMap<String, String>> {
        self.metadata.get("error")
    }
}

fn io(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.display().to_string(),
        message: what.to_string(),
    }
}

fn f64_field(v: &Value, key: &str) -> Option<f64> {
    v.get(key).and_then(Value::as_f64)
}

/// Rebuilds a [`Summary`] from the `summary` metadata record (one JSON value per field).
pub(crate) fn summary_from_record(m: &BTreeMap<String, String>) -> Result<Summary> {
    let mut obj = serde_json::Map::new();
    for (k, v) in m {
        if k == "frames_written" {
            continue;
        }
        let v: Value = serde_json::from_str(v)
            .map_err(|e| Error::SceneFile(format!("summary.{k} is not JSON: {e}")))?;
        obj.insert(k.clone(), v);
    }
    serde_json::from_value(Value::Object(obj))
        .map_err(|e| Error::SceneFile(format!("summary record: {e}")))
}

/// Messages of a channel so far, and its topic.
#[derive(Default)]
struct Topic {
    name: String,
    messages: u64,
}

/// The state of [`read`] between records.
#[derive(Default)]
struct Reading {
    out: RunLog,
    topics: BTreeMap<u16, Topic>,
}

impl Reading {
    fn record(&mut self, r: &Rec<'_>) -> Result<()> {
        let bad = |what: String| Error::Io {
            path: String::new(),
            message: format!(
                "at byte {}: {} {what}",
                r.offset,
                super::parse::op_name(r.op)
            ),
        };
        let mut f = Fields::new(r.body);
        match (r.op, r.place) {
            (op::HEADER, _) => {
                f.str().map_err(bad)?;
                self.out.library = f.str().map_err(bad)?;
            }
            (op::CHANNEL, Place::Chunk(_)) => {
                let id = f.u16().map_err(bad)?;
                f.u16().map_err(bad)?;
                let name = f.str().map_err(bad)?;
                self.topics.insert(id, Topic { name, messages: 0 });
            }
            (op::MESSAGE, Place::Data) => {
                return Err(bad(
                    "outside a chunk (thermodem writes every message in one)".into(),
                ));
            }
            (op::MESSAGE, _) => {
                let id = f.u16().map_err(bad)?;
                f.take(20).map_err(bad)?;
                let topic = self
                    .topics
                    .get_mut(&id)
                    .ok_or_else(|| bad(format!("on an unknown channel {id}")))?;
                topic.messages += 1;
                let name = topic.name.clone();
                *self.out.message_counts.entry(name.clone()).or_default() += 1;
                self.message(&name, f.rest())
                    .map_err(|e| bad(e.to_string()))?;
            }
            (op::METADATA, Place::Data) => {
                let name = f.str().map_err(bad)?;
                let m = f.map_str().map_err(bad)?;
                self.out.metadata.insert(name, m);
            }
            (op::ATTACHMENT, Place::Data) => {
                let (name, data) = attachment(r.body).map_err(bad)?;
                if name == super::SCENE_ATTACHMENT {
                    self.out.scene_toml = Some(
                        String::from_utf8(data.to_vec())
                            .map_err(|e| bad(format!("scene.toml: {e}")))?,
                    );
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn message(&mut self, topic: &str, data: &[u8]) -> Result<()> {
        let rec = &mut self.out.recorder;
        let fail = |what: String| Error::Io {
            path: String::new(),
            message: what,
        };
        match topic {
            "/particles" => {
                let p = decode_particles(data)?;
                let n = p.count as usize;
                if rec.position.is_empty() {
                    rec.n = n;
                }
                if n != rec.n {
                    return Err(fail("particle count changes between frames".into()));
                }
                rec.position.extend_from_slice(&p.position);
                rec.velocity.extend_from_slice(&p.velocity);
                rec.density.extend_from_slice(&p.density);
                rec.pressure.extend_from_slice(&p.pressure);
                rec.internal_energy.extend_from_slice(&p.internal_energy);
                rec.temperature.extend_from_slice(&p.temperature);
                rec.entropy.extend_from_slice(&p.entropy);
                // Rotation: ω and orientations of a run with rotation.
                rec.angular_velocity.extend_from_slice(&p.angular_velocity);
                rec.orientation.extend_from_slice(&p.orientation);
                // Times come from /particles when it is logged, else /energy.
                rec.time.push(p.time);
                rec.step.push(p.step);
            }
            "/energy" => {
                let v: Value = serde_json::from_slice(data)
                    .map_err(|e| fail(format!("/energy: {}", super::chain(&e))))?;
                let get =
                    |k: &str| f64_field(&v, k).ok_or_else(|| fail(format!("/energy lacks {k}")));
                rec.kinetic_energy.push(get("kinetic")?);
                rec.internal_energy_total.push(get("internal")?);
                rec.total_energy.push(get("total")?);
                self.out.relative_error.push(get("relative_error")?);
                if !self.topics.values().any(|t| t.name == "/particles") {
                    rec.time.push(get("time")?);
                    rec.step.push(
                        v.get("step")
                            .and_then(Value::as_u64)
                            .ok_or_else(|| fail("/energy lacks step".into()))?,
                    );
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Keeps the first `frames` frames (those with a message on every channel).
    fn keep_frames(&mut self, frames: usize) {
        let rec = &mut self.out.recorder;
        let n = rec.n;
        if frames == 0 {
            rec.n = 0;
        }
        rec.time.truncate(frames);
        rec.step.truncate(frames);
        for v in [&mut rec.position, &mut rec.velocity] {
            v.truncate(3 * n * frames);
        }
        if !rec.angular_velocity.is_empty() {
            rec.angular_velocity.truncate(3 * n * frames);
            rec.orientation.truncate(4 * n * frames);
        }
        for v in [
            &mut rec.density,
            &mut rec.pressure,
            &mut rec.internal_energy,
            &mut rec.temperature,
            &mut rec.entropy,
        ] {
            v.truncate(n * frames);
        }
        for v in [
            &mut rec.kinetic_energy,
            &mut rec.internal_energy_total,
            &mut rec.total_energy,
            &mut self.out.relative_error,
        ] {
            v.truncate(frames);
        }
        for c in self.out.message_counts.values_mut() {
            *c = (*c).min(frames as u64);
        }
    }
}

/// An attachment record's name and data, its CRC checked.
pub(crate) fn attachment(body: &[u8]) -> std::result::Result<(String, &[u8]), String> {
    let mut f = Fields::new(body);
    f.u64()?;
    f.u64()?;
    let name = f.str()?;
    f.str()?;
    let data = f.bytes64()?;
    let covered = body.len() - f.rest().len();
    let mut f = Fields::new(&body[covered..]);
    let want = f.u32()?;
    let got = crc32fast::hash(&body[..covered]);
    if want != 0 && got != want {
        return Err(format!(
            "{name:?}: CRC mismatch: its bytes hash to {got:#010x}, the record says {want:#010x}"
        ));
    }
    Ok((name, data))
}

/// Frames with a message on every channel: those complete in a file cut short.
pub(crate) fn complete_frames(counts: impl Iterator<Item = u64>) -> u64 {
    counts.min().unwrap_or(0)
}

/// Names the file in an error from the scan's visitor (which does not know the path).
fn on_path(path: &Path, e: Error) -> Error {
    match e {
        Error::Io { path: p, message }
            if p.is_empty() || p == super::protobuf::PARTICLES_SCHEMA_NAME =>
        {
            Error::Io {
                path: path.display().to_string(),
                message: if p.is_empty() {
                    message
                } else {
                    format!("{p}: {message}")
                },
            }
        }
        e => e,
    }
}

/// Reads a whole run log. Streams the file: memory is what the returned [`RunLog`] holds plus
/// one chunk. Every CRC is checked; damage is an [`Error::Io`] naming the byte offset. A file
/// that was cut short (no closing magic) reads back with every complete frame, and
/// [`RunLog::truncated`] says so.
pub fn read(path: impl AsRef<Path>) -> Result<RunLog> {
    let path = path.as_ref();
    let mut st = Reading::default();
    let options = ScanOptions {
        decode_chunks: true,
        salvage: false,
    };
    let end = scan(path, options, &mut |r| st.record(r)).map_err(|e| on_path(path, e))?;
    if let End::Truncated { at, reason } = end {
        let frames = complete_frames(st.topics.values().map(|t| t.messages));
        st.keep_frames(frames as usize);
        st.out.truncated = Some(Truncation {
            at,
            file_size: std::fs::metadata(path).map(|m| m.len()).unwrap_or(at),
            frames,
            reason,
        });
    }
    let mut out = st.out;
    if let Some(m) = out.metadata.get("summary") {
        out.summary = Some(summary_from_record(m).map_err(|e| io(path, super::chain(&e)))?);
    }
    Ok(out)
}
