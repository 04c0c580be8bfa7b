//! [`inspect`]: what a run log holds, from its summary section and metadata records, without
//! decoding any message (a file cut short is scanned chunk by chunk instead).

use super::parse::{op_name, scan, End, Fields, Place, Rec, ScanOptions};
use super::read::{complete_frames, summary_from_record, MetadataRecords, Truncation};
use crate::error::{Error, Result};
use crate::observe::Summary;
use mcap::records::op;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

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
    /// Where the file ends, when it was cut short; the counts are then those of the complete
    /// frames.
    pub truncated: Option<Truncation>,
}

/// Records gathered by the scan.
#[derive(Default)]
struct Gathered {
    out: Inspection,
    schemas: BTreeMap<u16, (String, String)>,
    /// id -> (schema id, topic, message encoding).
    channels: BTreeMap<u16, (u16, String, String)>,
    counts: BTreeMap<u16, u64>,
    chunks: BTreeSet<u64>,
    times: Option<(u64, u64)>,
}

type Field<T> = std::result::Result<T, String>;

impl Gathered {
    fn record(&mut self, r: &Rec<'_>, summary: bool) -> Field<()> {
        let mut f = Fields::new(r.body);
        let defs = if summary {
            Place::Summary
        } else {
            Place::Chunk(0)
        };
        let here = |p: Place| match (p, defs) {
            (Place::Chunk(_), Place::Chunk(_)) => true,
            (a, b) => a == b,
        };
        match r.op {
            op::HEADER => {
                self.out.profile = f.str()?;
                self.out.library = f.str()?;
            }
            op::SCHEMA if here(r.place) => {
                let id = f.u16()?;
                let name = f.str()?;
                self.schemas.insert(id, (name, f.str()?));
            }
            op::CHANNEL if here(r.place) => {
                let id = f.u16()?;
                let schema = f.u16()?;
                let topic = f.str()?;
                self.channels.insert(id, (schema, topic, f.str()?));
            }
            op::MESSAGE => {
                let id = f.u16()?;
                f.u32()?;
                let t = f.u64()?;
                *self.counts.entry(id).or_default() += 1;
                self.times = Some(match self.times {
                    None => (t, t),
                    Some((a, b)) => (a.min(t), b.max(t)),
                });
                if let Place::Chunk(c) = r.place {
                    self.chunks.insert(c);
                }
            }
            op::STATISTICS if r.place == Place::Summary => {
                self.out.message_count = f.u64()?;
                f.u16()?;
                for _ in 0..3 {
                    f.u32()?;
                }
                self.out.chunk_count = f.u32()?;
                self.out.log_time_range = (f.u64()?, f.u64()?);
                let mut m = Fields::new(f.bytes32()?);
                while !m.is_empty() {
                    let id = m.u16()?;
                    self.counts.insert(id, m.u64()?);
                }
            }
            op::METADATA if r.place == Place::Data => {
                let name = f.str()?;
                self.out.metadata.insert(name, f.map_str()?);
            }
            op::ATTACHMENT if r.place == Place::Data => {
                let (name, data) = super::read::attachment(r.body)?;
                f.u64()?;
                f.u64()?;
                f.str()?;
                let media = f.str()?;
                self.out.attachments.push((name, media, data.len() as u64));
            }
            _ => {}
        }
        Ok(())
    }

    fn channels(&mut self, keep: impl Fn(u64) -> u64) {
        for (id, (schema, topic, encoding)) in &self.channels {
            let (name, schema_encoding) = self.schemas.get(schema).cloned().unwrap_or_default();
            self.out.channels.push(super::ChannelInfo {
                topic: topic.clone(),
                message_encoding: encoding.clone(),
                schema_name: name,
                schema_encoding,
                message_count: keep(self.counts.get(id).copied().unwrap_or(0)),
            });
        }
    }
}

fn gather(path: &Path, decode_chunks: bool) -> Result<(Gathered, End)> {
    let mut g = Gathered::default();
    let options = ScanOptions {
        decode_chunks,
        salvage: false,
    };
    let end = scan(path, options, &mut |r| {
        g.record(r, !decode_chunks).map_err(|e| Error::Io {
            path: path.display().to_string(),
            message: format!("at byte {}: {}: {e}", r.offset, op_name(r.op)),
        })
    })?;
    Ok((g, end))
}

/// Reads a file's header, summary section and metadata records. Every byte is read (the
/// data and summary sections' CRCs are checked) but no chunk is decompressed, unless the
/// file was cut short: it is then read chunk by chunk, and [`Inspection::truncated`] says
/// how many complete frames it holds and where it ends.
pub fn inspect(path: impl AsRef<Path>) -> Result<Inspection> {
    let path = path.as_ref();
    let file_size = std::fs::metadata(path)
        .map_err(|e| Error::Io {
            path: path.display().to_string(),
            message: super::chain(&e),
        })?
        .len();
    let (mut g, end) = gather(path, false)?;
    if let End::Truncated { .. } = end {
        let (mut t, end) = gather(path, true)?;
        let End::Truncated { at, reason } = end else {
            unreachable!("the same file, cut short both times")
        };
        let frames = complete_frames(
            t.channels
                .keys()
                .map(|id| t.counts.get(id).copied().unwrap_or(0)),
        );
        t.channels(|n| n.min(frames));
        t.out.message_count = t.out.channels.iter().map(|c| c.message_count).sum();
        t.out.chunk_count = t.chunks.len() as u32;
        t.out.log_time_range = t.times.unwrap_or((0, 0));
        t.out.truncated = Some(Truncation {
            at,
            file_size,
            frames,
            reason,
        });
        g = t;
    } else {
        g.channels(|n| n);
    }
    let mut out = g.out;
    out.file_size = file_size;
    if let Some(m) = out.metadata.get("summary") {
        out.summary = Some(summary_from_record(m).map_err(|e| Error::Io {
            path: path.display().to_string(),
            message: super::chain(&e),
        })?);
    }
    Ok(out)
}
