//! The MCAP writer behind [`super::McapLogger`]: the records and layout the `mcap` crate's
//! `Writer` produces (header, schemas and channels in the first chunk, chunks each followed by
//! their message indexes, data end, a summary section with schemas, channels, statistics,
//! chunk, attachment and metadata indexes and summary offsets, footer, every CRC), written
//! with less work per message.
//!
//! Why not the crate's writer: it serialises a message record field by field, seven small
//! writes each going through its CRC writer and a zstd streaming call. For the paper's run
//! (3003 messages of ~230 bytes) that is ~1.3 ms, as long as a quarter of the run, where
//! appending the record to a buffer and compressing each 128 KiB chunk in one call costs
//! ~0.55 ms, nearly all of it zstd. Here a message record is appended to the open chunk's
//! buffer, compressed when the chunk closes (see [`chunk::FEED_BYTES`] for large chunks and messages;
//! a large message is fed straight from the caller's buffer, not copied). The compressed bytes
//! are held until the chunk is written, so its header goes first with its sizes and CRC and
//! nothing is written twice. A chunk closes, as in the crate's writer, before a message that
//! finds it already over the target size.
//!
//! The files: `record` (framing, fields, CRC of the output), `chunk` (the open chunk and its
//! compression), `summary` (the summary section and footer); this one holds the writer and its
//! schema, channel, message, metadata and attachment records.
//!
//! `tests/log.rs` reads files back with the `mcap` crate (CRCs checked) and
//! `tests/python/test_mcap.py` with Python's `mcap`; a unit test (`tests.rs`) checks that with
//! compression off the file is byte for byte the `mcap` crate's.

mod chunk;
mod record;
mod summary;
#[cfg(test)]
mod tests;

use chunk::{Chunk, ChunkIndex};
use mcap::records::{op, AttachmentHeader, MessageHeader, Metadata};
use record::{map_str, record, Channel, Out, Put, Schema, MAGIC};
use std::collections::BTreeMap;
use std::io::{self, Write};
use zstd::zstd_safe::CCtx;

/// What an in-progress attachment still expects.
struct Attachment {
    offset: u64,
    header: AttachmentHeader,
    len: u64,
    left: u64,
    crc: crc32fast::Hasher,
}

/// Writes an MCAP file of zstd-compressed chunks (or uncompressed ones, `level` `None`).
pub struct Writer<W: Write> {
    out: Out<W>,
    /// zstd level, `None` for uncompressed chunks.
    level: Option<i32>,
    cctx: Option<CCtx<'static>>,
    chunk_size: u64,
    chunk: Chunk,
    schemas: Vec<Schema>,
    channels: Vec<Channel>,
    chunk_indexes: Vec<ChunkIndex>,
    /// (offset, length, name) of each metadata record.
    metadata_indexes: Vec<(u64, u64, String)>,
    attachment_indexes: Vec<(u64, u64, AttachmentHeader, u64)>,
    attachment: Option<Attachment>,
    message_counts: BTreeMap<u16, u64>,
    bounds: Option<(u64, u64)>,
    finished: bool,
}

fn widen(b: Option<(u64, u64)>, t: u64) -> Option<(u64, u64)> {
    Some(match b {
        None => (t, t),
        Some((s, e)) => (s.min(t), e.max(t)),
    })
}

impl<W: Write> Writer<W> {
    /// Writes the magic and the header record to `w`.
    pub fn new(w: W, library: &str, level: Option<i32>, chunk_size: u64) -> io::Result<Writer<W>> {
        let mut out = Out {
            w,
            pos: 0,
            crc: crc32fast::Hasher::new(),
            failed: false,
        };
        out.put(MAGIC)?;
        let mut h = Vec::new();
        h.str("").str(library);
        out.put(&record(op::HEADER, &h))?;
        Ok(Writer {
            out,
            level,
            cctx: None,
            chunk_size,
            chunk: Chunk::new(chunk_size),
            schemas: Vec::new(),
            channels: Vec::new(),
            chunk_indexes: Vec::new(),
            metadata_indexes: Vec::new(),
            attachment_indexes: Vec::new(),
            attachment: None,
            message_counts: BTreeMap::new(),
            bounds: None,
            finished: false,
        })
    }

    fn check_open(&self) -> io::Result<()> {
        if self.out.failed {
            return Err(io::Error::other("an earlier write to the file failed"));
        }
        if self.finished {
            return Err(io::Error::other("the MCAP file is already finished"));
        }
        if self.attachment.is_some() {
            return Err(io::Error::other("an attachment is in progress"));
        }
        Ok(())
    }

    /// Flushes the output (not the open chunk, which is written when it closes).
    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
    /// Registers a schema (its record goes into the open chunk); returns its id (from 1).
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> io::Result<u16> {
        self.check_open()?;
        let s = Schema {
            id: self.schemas.len() as u16 + 1,
            name: name.into(),
            encoding: encoding.into(),
            data: data.to_vec(),
        };
        let r = s.record();
        self.chunk_record(&r, &[])?;
        self.schemas.push(s);
        Ok(self.schemas.len() as u16)
    }

    /// Registers a channel without metadata (its record goes into the open chunk); returns its
    /// id (from 1).
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
    ) -> io::Result<u16> {
        self.check_open()?;
        let c = Channel {
            id: self.channels.len() as u16 + 1,
            schema_id,
            topic: topic.into(),
            message_encoding: message_encoding.into(),
        };
        let r = c.record();
        self.chunk_record(&r, &[])?;
        self.channels.push(c);
        Ok(self.channels.len() as u16)
    }

    /// Writes a message on a registered channel.
    pub fn write_message(&mut self, h: &MessageHeader, data: &[u8]) -> io::Result<()> {
        self.check_open()?;
        if h.channel_id == 0 || h.channel_id as usize > self.channels.len() {
            return Err(io::Error::other(format!(
                "unknown channel {}",
                h.channel_id
            )));
        }
        if self.chunk.size > self.chunk_size {
            self.close_chunk()?;
        }
        self.bounds = widen(self.bounds, h.log_time);
        *self.message_counts.entry(h.channel_id).or_insert(0) += 1;
        let c = &mut self.chunk;
        c.bounds = widen(c.bounds, h.log_time);
        c.index
            .entry(h.channel_id)
            .or_default()
            .push((h.log_time, c.size));
        let mut head = [0u8; 31];
        head[0] = op::MESSAGE;
        head[1..9].copy_from_slice(&(22 + data.len() as u64).to_le_bytes());
        head[9..11].copy_from_slice(&h.channel_id.to_le_bytes());
        head[11..15].copy_from_slice(&h.sequence.to_le_bytes());
        head[15..23].copy_from_slice(&h.log_time.to_le_bytes());
        head[23..31].copy_from_slice(&h.publish_time.to_le_bytes());
        self.chunk_record(&head, data)
    }

    /// Writes a metadata record (closing the open chunk first).
    pub fn write_metadata(&mut self, m: &Metadata) -> io::Result<()> {
        self.check_open()?;
        self.close_chunk()?;
        let mut c = Vec::new();
        c.str(&m.name);
        c.extend_from_slice(&map_str(&m.metadata));
        let r = record(op::METADATA, &c);
        self.metadata_indexes
            .push((self.out.pos, r.len() as u64, m.name.clone()));
        self.out.put(&r)
    }

    /// Starts an attachment of `len` bytes, to be given by [`Writer::put_attachment_bytes`].
    pub fn start_attachment(&mut self, len: u64, header: AttachmentHeader) -> io::Result<()> {
        self.check_open()?;
        self.close_chunk()?;
        let mut c = Vec::new();
        c.u64(header.log_time)
            .u64(header.create_time)
            .str(&header.name)
            .str(&header.media_type)
            .u64(len);
        let offset = self.out.pos;
        let mut r = Vec::with_capacity(9 + c.len());
        r.u8(op::ATTACHMENT).u64(c.len() as u64 + len + 4);
        r.extend_from_slice(&c);
        self.out.put(&r)?;
        let mut crc = crc32fast::Hasher::new();
        crc.update(&c);
        self.attachment = Some(Attachment {
            offset,
            header,
            len,
            left: len,
            crc,
        });
        Ok(())
    }

    /// Writes bytes of the attachment in progress.
    pub fn put_attachment_bytes(&mut self, b: &[u8]) -> io::Result<()> {
        let a = self
            .attachment
            .as_mut()
            .ok_or_else(|| io::Error::other("no attachment in progress"))?;
        if b.len() as u64 > a.left {
            return Err(io::Error::other("more attachment bytes than announced"));
        }
        a.left -= b.len() as u64;
        a.crc.update(b);
        self.out.put(b)
    }

    /// Finishes the attachment in progress (all its bytes given).
    pub fn finish_attachment(&mut self) -> io::Result<()> {
        match self.attachment.take() {
            None => Err(io::Error::other("no attachment in progress")),
            Some(a) if a.left > 0 => {
                let left = a.left;
                self.attachment = Some(a);
                Err(io::Error::other(format!(
                    "{left} attachment bytes still expected"
                )))
            }
            Some(a) => {
                self.out.put(&a.crc.finalize().to_le_bytes())?;
                let length = self.out.pos - a.offset;
                self.attachment_indexes
                    .push((a.offset, length, a.header, a.len));
                Ok(())
            }
        }
    }
    /// The output stream.
    #[cfg(test)]
    fn get_ref(&self) -> &W {
        &self.out.w
    }
}
