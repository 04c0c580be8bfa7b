//! Reading run logs back: [`read`] streams a whole file into a [`RunLog`] (the same
//! [`Recorder`] and [`Summary`] the run produced in memory); [`inspect`] reads only the header,
//! the summary section and the metadata records.

use super::protobuf::decode_particles;
use crate::error::{Error, Result};
use crate::observe::{Recorder, Summary};
use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek};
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
    /// Messages per topic.
    pub message_counts: BTreeMap<String, u64>,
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

/// Reads a whole run log. Streams the file: memory is what the returned [`RunLog`] holds plus
/// one chunk.
pub fn read(path: impl AsRef<Path>) -> Result<RunLog> {
    let path = path.as_ref();
    let mut file = BufReader::with_capacity(
        1 << 20,
        File::open(path).map_err(|e| io(path, super::chain(&e)))?,
    );
    let mut reader = LinearReader::new();
    let mut out = RunLog::default();
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let rec = &mut out.recorder;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| io(path, super::chain(&e)))? {
            LinearReadEvent::ReadRequest(need) => {
                let got = file
                    .read(reader.insert(need))
                    .map_err(|e| io(path, super::chain(&e)))?;
                reader.notify_read(got);
            }
            LinearReadEvent::Record { data, opcode } => {
                match mcap::parse_record(opcode, data).map_err(|e| io(path, super::chain(&e)))? {
                    Record::Header(h) => out.library = h.library,
                    Record::Channel(c) => {
                        topics.insert(c.id, c.topic);
                    }
                    Record::Message { header, data } => {
                        let topic = topics.get(&header.channel_id).map(String::as_str);
                        let Some(topic) = topic else {
                            return Err(io(path, "message on an unknown channel"));
                        };
                        *out.message_counts.entry(topic.to_string()).or_default() += 1;
                        match topic {
                            "/particles" => {
                                let p = decode_particles(&data)
                                    .map_err(|e| io(path, super::chain(&e)))?;
                                let n = p.count as usize;
                                if rec.position.is_empty() {
                                    rec.n = n;
                                }
                                if n != rec.n {
                                    return Err(io(path, "particle count changes between frames"));
                                }
                                rec.position.extend_from_slice(&p.position);
                                rec.velocity.extend_from_slice(&p.velocity);
                                rec.density.extend_from_slice(&p.density);
                                rec.pressure.extend_from_slice(&p.pressure);
                                rec.internal_energy.extend_from_slice(&p.internal_energy);
                                rec.temperature.extend_from_slice(&p.temperature);
                                rec.entropy.extend_from_slice(&p.entropy);
                                // Times come from /particles when it is logged, else /energy.
                                rec.time.push(p.time);
                                rec.step.push(p.step);
                            }
                            "/energy" => {
                                let v: Value = serde_json::from_slice(&data)
                                    .map_err(|e| io(path, super::chain(&e)))?;
                                let get = |k: &str| {
                                    f64_field(&v, k)
                                        .ok_or_else(|| io(path, format!("/energy lacks {k}")))
                                };
                                rec.kinetic_energy.push(get("kinetic")?);
                                rec.internal_energy_total.push(get("internal")?);
                                rec.total_energy.push(get("total")?);
                                out.relative_error.push(get("relative_error")?);
                                if !topics.values().any(|t| t == "/particles") {
                                    rec.time.push(get("time")?);
                                    rec.step.push(
                                        v.get("step")
                                            .and_then(Value::as_u64)
                                            .ok_or_else(|| io(path, "/energy lacks step"))?,
                                    );
                                }
                            }
                            _ => {}
                        }
                    }
                    Record::Metadata(m) => {
                        out.metadata.insert(m.name, m.metadata);
                    }
                    Record::Attachment { header, data, .. }
                        if header.name == super::SCENE_ATTACHMENT =>
                    {
                        out.scene_toml = Some(
                            String::from_utf8(data.into_owned())
                                .map_err(|e| io(path, format!("scene.toml: {e}")))?,
                        );
                    }
                    _ => {}
                }
            }
        }
    }
    if let Some(m) = out.metadata.get("summary") {
        out.summary = Some(summary_from_record(m).map_err(|e| io(path, super::chain(&e)))?);
    }
    Ok(out)
}

/// One channel of a file.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    /// Topic, e.g. `/particles`.
    pub topic: String,
    /// Message encoding (`protobuf`, `json`).
    pub message_encoding: String,
    /// Schema name (e.g. `foxglove.SceneUpdate`).
    pub schema_name: String,
    /// Schema encoding (`protobuf`, `jsonschema`).
    pub schema_encoding: String,
    /// Messages on the channel.
    pub message_count: u64,
}

/// What [`inspect`] finds: the header, channels with their message counts, metadata and
/// attachments, read from the summary section without decoding any message.
#[derive(Debug, Clone, Default)]
pub struct Inspection {
    /// The header's library string.
    pub library: String,
    /// The header's profile.
    pub profile: String,
    /// Channels in id order.
    pub channels: Vec<ChannelInfo>,
    /// Total messages.
    pub message_count: u64,
    /// Chunks.
    pub chunk_count: u32,
    /// First and last log time [ns].
    pub log_time_range: (u64, u64),
    /// Attachments: name, media type, size [bytes].
    pub attachments: Vec<(String, String, u64)>,
    /// Metadata records by name.
    pub metadata: MetadataRecords,
    /// The run's summary, when it finished.
    pub summary: Option<Summary>,
    /// File size [bytes].
    pub file_size: u64,
}

fn read_record_at(file: &mut File, offset: u64, path: &Path) -> Result<(u8, Vec<u8>)> {
    file.seek(std::io::SeekFrom::Start(offset))
        .map_err(|e| io(path, super::chain(&e)))?;
    let mut head = [0u8; 9];
    file.read_exact(&mut head)
        .map_err(|e| io(path, super::chain(&e)))?;
    let len = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
    let mut body = vec![0u8; len as usize];
    file.read_exact(&mut body)
        .map_err(|e| io(path, super::chain(&e)))?;
    Ok((head[0], body))
}

/// Reads a file's header, summary section and metadata records.
pub fn inspect(path: impl AsRef<Path>) -> Result<Inspection> {
    let path = path.as_ref();
    let mut file = File::open(path).map_err(|e| io(path, super::chain(&e)))?;
    let file_size = file
        .metadata()
        .map_err(|e| io(path, super::chain(&e)))?
        .len();
    let mut out = Inspection {
        file_size,
        ..Default::default()
    };
    // The header is the first record after the 8-byte magic.
    let (op, body) = read_record_at(&mut file, mcap::MAGIC.len() as u64, path)?;
    match mcap::parse_record(op, &body).map_err(|e| io(path, super::chain(&e)))? {
        Record::Header(h) => {
            out.library = h.library;
            out.profile = h.profile;
        }
        _ => return Err(io(path, "the first record is not a header")),
    }
    let mut reader = SummaryReader::new();
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| io(path, super::chain(&e)))? {
            SummaryReadEvent::ReadRequest(need) => {
                let got = file
                    .read(reader.insert(need))
                    .map_err(|e| io(path, super::chain(&e)))?;
                reader.notify_read(got);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to).map_err(|e| io(path, super::chain(&e)))?;
                reader.notify_seeked(pos);
            }
        }
    }
    let summary = reader
        .finish()
        .ok_or_else(|| io(path, "no summary section (the file was not closed)"))?;
    let stats = summary.stats.clone().unwrap_or_default();
    out.message_count = stats.message_count;
    out.chunk_count = stats.chunk_count;
    out.log_time_range = (stats.message_start_time, stats.message_end_time);
    let mut ids: Vec<_> = summary.channels.keys().copied().collect();
    ids.sort_unstable();
    for id in ids {
        let c = &summary.channels[&id];
        out.channels.push(ChannelInfo {
            topic: c.topic.clone(),
            message_encoding: c.message_encoding.clone(),
            schema_name: c
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            schema_encoding: c
                .schema
                .as_ref()
                .map(|s| s.encoding.clone())
                .unwrap_or_default(),
            message_count: stats.channel_message_counts.get(&id).copied().unwrap_or(0),
        });
    }
    for a in &summary.attachment_indexes {
        out.attachments
            .push((a.name.clone(), a.media_type.clone(), a.data_size));
    }
    for mi in &summary.metadata_indexes {
        let (op, body) = read_record_at(&mut file, mi.offset, path)?;
        if let Record::Metadata(m) =
            mcap::parse_record(op, &body).map_err(|e| io(path, super::chain(&e)))?
        {
            out.metadata.insert(m.name, m.metadata);
        }
    }
    if let Some(m) = out.metadata.get("summary") {
        out.summary = Some(summary_from_record(m).map_err(|e| io(path, super::chain(&e)))?);
    }
    Ok(out)
}
