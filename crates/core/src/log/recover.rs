//! [`recover`]: rewrites a log that was cut short (a kill, a full disk) or damaged into a
//! closed one, with every complete frame, its metadata and attachments, a summary section and
//! an `error` record saying where the original ends.

use super::errors::io_error;
use super::logger::create_locked;
use super::options::{LogOptions, DEFAULT_CHUNK_SIZE};
use super::parse::{op_name, scan, End, Fields, Place, Rec, ScanOptions};
use super::read::{attachment, complete_frames, Truncation};
use super::writer::Writer;
use crate::error::{Error, Result};
use mcap::records::{op, AttachmentHeader, MessageHeader, Metadata};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// What [`recover`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recovery {
    /// Complete frames written (a message on every channel).
    pub frames: u64,
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
    /// Metadata records copied, by name (`run`, and `summary` or `error` if the run got that
    /// far; an `error` record is added when it did not).
    pub metadata: Vec<String>,
    /// Where the input ends, `None` when it was a closed, undamaged log.
    pub truncated: Option<Truncation>,
    /// The output's size [bytes].
    pub bytes: u64,
}

fn scan_salvaging(path: &Path, visit: &mut dyn FnMut(&Rec<'_>) -> Result<()>) -> Result<End> {
    let options = ScanOptions {
        decode_chunks: true,
        salvage: true,
    };
    scan(path, options, visit)
}

/// The state of the copy.
struct Copy {
    w: Option<Writer<BufWriter<File>>>,
    out: String,
    frames: u64,
    schemas: BTreeMap<u16, u16>,
    /// id in the input -> (id in the output, topic, messages written, last message).
    channels: BTreeMap<u16, (u16, String, u64, Vec<u8>)>,
    metadata: Vec<String>,
    file: Option<File>,
}

impl Copy {
    fn record(&mut self, r: &Rec<'_>) -> std::result::Result<(), String> {
        let mut f = Fields::new(r.body);
        let fail = |e: std::io::Error| format!("writing: {e}");
        if r.op == op::HEADER {
            f.str()?;
            let library = f.str()?;
            let file = self.file.take().ok_or("a second header")?;
            let options = LogOptions::default();
            let level = i32::try_from(options.compression_level).unwrap_or(1);
            let w = Writer::new(
                BufWriter::with_capacity(1 << 16, file),
                &library,
                Some(level),
                DEFAULT_CHUNK_SIZE,
            );
            self.w = Some(w.map_err(fail)?);
            return Ok(());
        }
        let w = self.w.as_mut().ok_or("a record before the header")?;
        match (r.op, r.place) {
            (op::SCHEMA, Place::Chunk(_)) => {
                let id = f.u16()?;
                let name = f.str()?;
                let encoding = f.str()?;
                let data = f.bytes32()?;
                let new = w.add_schema(&name, &encoding, data).map_err(fail)?;
                self.schemas.insert(id, new);
            }
            (op::CHANNEL, Place::Chunk(_)) => {
                let id = f.u16()?;
                let schema = f.u16()?;
                let topic = f.str()?;
                let encoding = f.str()?;
                let schema = match schema {
                    0 => 0,
                    s => *self
                        .schemas
                        .get(&s)
                        .ok_or("a channel of an unknown schema")?,
                };
                let new = w.add_channel(schema, &topic, &encoding).map_err(fail)?;
                self.channels.insert(id, (new, topic, 0, Vec::new()));
            }
            (op::MESSAGE, Place::Chunk(_)) => {
                let id = f.u16()?;
                let sequence = f.u32()?;
                let log_time = f.u64()?;
                let publish_time = f.u64()?;
                let data = f.rest();
                let c = self
                    .channels
                    .get_mut(&id)
                    .ok_or("a message on an unknown channel")?;
                if c.2 < self.frames {
                    let h = MessageHeader {
                        channel_id: c.0,
                        sequence,
                        log_time,
                        publish_time,
                    };
                    w.write_message(&h, data).map_err(fail)?;
                    c.2 += 1;
                    c.3.clear();
                    c.3.extend_from_slice(data);
                }
            }
            (op::METADATA, Place::Data) => {
                let name = f.str()?;
                let metadata = f.map_str()?;
                self.metadata.push(name.clone());
                w.write_metadata(&Metadata { name, metadata })
                    .map_err(fail)?;
            }
            (op::ATTACHMENT, Place::Data) => {
                let log_time = f.u64()?;
                let create_time = f.u64()?;
                f.str()?;
                let media_type = f.str()?;
                let (name, data) = attachment(r.body)?;
                let header = AttachmentHeader {
                    log_time,
                    create_time,
                    name,
                    media_type,
                };
                w.start_attachment(data.len() as u64, header)
                    .map_err(fail)?;
                w.put_attachment_bytes(data).map_err(fail)?;
                w.finish_attachment().map_err(fail)?;
            }
            _ => {}
        }
        Ok(())
    }

    /// The last frame's step and time, from the last `/energy` or `/particles` message.
    fn last_frame(&self) -> Option<(u64, f64)> {
        for (_, topic, n, data) in self.channels.values() {
            if *n == 0 {
                continue;
            }
            match topic.as_str() {
                "/particles" => {
                    if let Ok(p) = super::protobuf::decode_particles(data) {
                        return Some((p.step, p.time));
                    }
                }
                "/energy" => {
                    let v: serde_json::Value = serde_json::from_slice(data).ok()?;
                    return Some((v.get("step")?.as_u64()?, v.get("time")?.as_f64()?));
                }
                _ => {}
            }
        }
        None
    }
}

/// Whether `a` and `b` name the same existing file.
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Rewrites the log at `input` as a closed log at `output`: every complete frame (a message
/// on every channel) up to where the input ends or is damaged, its metadata records and
/// attachments, then a summary section. When the input has neither a `summary` nor an
/// `error` record, an `error` record (kind `Io`) is added that says where it ends. The input
/// is only read; a log still being written (locked) is refused.
pub fn recover(input: impl AsRef<Path>, output: impl AsRef<Path>) -> Result<Recovery> {
    let (input, output) = (input.as_ref(), output.as_ref());
    let out_name = output.display().to_string();
    if same_file(input, output) {
        return Err(io_error(
            &out_name,
            "is the input: write the recovered log elsewhere",
        ));
    }
    let probe = File::open(input).map_err(|e| io_error(&input.display().to_string(), e))?;
    if let Err(std::fs::TryLockError::WouldBlock) = probe.try_lock_shared() {
        return Err(io_error(
            &input.display().to_string(),
            "a run is still writing this log (it is locked)",
        ));
    }
    let file_size = probe.metadata().map(|m| m.len()).unwrap_or(0);
    drop(probe);
    // First pass: how many frames are complete.
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let end = scan_salvaging(input, &mut |r| {
        if let (op::CHANNEL, Place::Chunk(_)) = (r.op, r.place) {
            if let Ok(id) = Fields::new(r.body).u16() {
                counts.entry(id).or_insert(0);
            }
        }
        if let (op::MESSAGE, Place::Chunk(_)) = (r.op, r.place) {
            if let Ok(id) = Fields::new(r.body).u16() {
                *counts.entry(id).or_insert(0) += 1;
            }
        }
        Ok(())
    })?;
    let frames = complete_frames(counts.values().copied());
    let mut copy = Copy {
        w: None,
        out: out_name.clone(),
        frames,
        schemas: BTreeMap::new(),
        channels: BTreeMap::new(),
        metadata: Vec::new(),
        file: Some(create_locked(output)?),
    };
    scan_salvaging(input, &mut |r| {
        copy.record(r).map_err(|e| Error::Io {
            path: copy.out.clone(),
            message: format!("at byte {} of the input: {}: {e}", r.offset, op_name(r.op)),
        })
    })?;
    let truncated = match end {
        End::Closed => None,
        End::Truncated { at, reason } => Some(Truncation {
            at,
            file_size,
            frames,
            reason,
        }),
    };
    let last = copy.last_frame();
    let Copy {
        w,
        channels,
        mut metadata,
        ..
    } = copy;
    let mut w = w.ok_or_else(|| io_error(&input.display().to_string(), "no header record"))?;
    let finished = metadata.iter().any(|m| m == "summary" || m == "error");
    if let (Some(t), false) = (&truncated, finished) {
        let e = Error::Io {
            path: input.display().to_string(),
            message: format!(
                "the log was cut short: it ends at byte {} of {} ({}); {} complete frames \
                 were recovered",
                t.at, t.file_size, t.reason, t.frames
            ),
        };
        w.write_metadata(&super::metadata::error_record(&e, frames, last))
            .map_err(|e| io_error(&out_name, e))?;
        metadata.push("error".into());
    }
    w.finish().map_err(|e| io_error(&out_name, e))?;
    drop(w);
    let bytes = std::fs::metadata(output).map(|m| m.len()).unwrap_or(0);
    Ok(Recovery {
        frames,
        messages: channels.into_values().map(|(_, t, n, _)| (t, n)).collect(),
        metadata,
        truncated,
        bytes,
    })
}
