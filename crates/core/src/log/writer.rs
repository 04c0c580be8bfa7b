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
//! buffer, compressed when the chunk closes (see [`FEED_BYTES`] for large chunks and messages;
//! a large message is fed straight from the caller's buffer, not copied). The compressed bytes
//! are held until the chunk is written, so its header goes first with its sizes and CRC and
//! nothing is written twice. A chunk closes, as in the crate's writer, before a message that
//! finds it already over the target size.
//!
//! `tests/log.rs` reads files back with the `mcap` crate (CRCs checked) and
//! `tests/python/test_mcap.py` with Python's `mcap`; a unit test below checks that with
//! compression off the file is byte for byte the `mcap` crate's.

use mcap::records::{op, AttachmentHeader, MessageHeader, Metadata};
use std::collections::BTreeMap;
use std::io::{self, Write};
use std::sync::Mutex;
use zstd::zstd_safe::{
    self, zstd_sys::ZSTD_EndDirective, CCtx, InBuffer, OutBuffer, ResetDirective,
};

/// zstd contexts of finished writers, for the next ones: a context's first use allocates and
/// touches about a megabyte of tables and buffers, a tenth of a short run's logging cost.
static CONTEXTS: Mutex<Vec<CCtx<'static>>> = Mutex::new(Vec::new());
/// Contexts kept at most (one per writer alive at once is what a process reuses).
const POOLED_CONTEXTS: usize = 4;

/// Records of the open chunk are held until it closes and then compressed in one call (zstd's
/// single-pass path: no copy into its stream buffer, parameters fitted to the chunk's size);
/// a chunk target larger than this, or a message at least this large, is fed to the chunk's
/// zstd stream as it comes instead, so that no more than this is held uncompressed.
pub const FEED_BYTES: usize = 1024 * 1024;

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

fn zstd_err(code: usize) -> io::Error {
    io::Error::other(format!("zstd: {}", zstd_safe::get_error_name(code)))
}

/// An output stream that counts its bytes and keeps a CRC of them (the data section's, then
/// the summary's).
struct Out<W: Write> {
    w: W,
    pos: u64,
    crc: crc32fast::Hasher,
    failed: bool,
}

impl<W: Write> Out<W> {
    /// Writes `b`. After a failed write (possibly partial) every later one fails too: offsets
    /// and CRCs no longer match the file, so nothing more is appended to it.
    fn put(&mut self, b: &[u8]) -> io::Result<()> {
        if self.failed {
            return Err(io::Error::other("an earlier write to the file failed"));
        }
        if let Err(e) = self.w.write_all(b) {
            self.failed = true;
            return Err(e);
        }
        self.crc.update(b);
        self.pos += b.len() as u64;
        Ok(())
    }

    fn flush(&mut self) -> io::Result<()> {
        if self.failed {
            return Err(io::Error::other("an earlier write to the file failed"));
        }
        self.w.flush().inspect_err(|_| self.failed = true)
    }
}

/// Little-endian record fields, appended to a byte buffer.
trait Put {
    fn u8(&mut self, v: u8) -> &mut Self;
    fn u16(&mut self, v: u16) -> &mut Self;
    fn u32(&mut self, v: u32) -> &mut Self;
    fn u64(&mut self, v: u64) -> &mut Self;
    fn str(&mut self, s: &str) -> &mut Self;
    fn bytes32(&mut self, b: &[u8]) -> &mut Self;
}

impl Put for Vec<u8> {
    fn u8(&mut self, v: u8) -> &mut Self {
        self.push(v);
        self
    }
    fn u16(&mut self, v: u16) -> &mut Self {
        self.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u64(&mut self, v: u64) -> &mut Self {
        self.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn str(&mut self, s: &str) -> &mut Self {
        self.bytes32(s.as_bytes())
    }
    fn bytes32(&mut self, b: &[u8]) -> &mut Self {
        self.u32(b.len() as u32);
        self.extend_from_slice(b);
        self
    }
}

/// A record: opcode, content length, content.
fn record(op: u8, content: &[u8]) -> Vec<u8> {
    let mut r = Vec::with_capacity(9 + content.len());
    r.u8(op).u64(content.len() as u64);
    r.extend_from_slice(content);
    r
}

fn map_str(m: &BTreeMap<String, String>) -> Vec<u8> {
    let mut body = Vec::new();
    for (k, v) in m {
        body.str(k).str(v);
    }
    let mut out = Vec::with_capacity(4 + body.len());
    out.bytes32(&body);
    out
}

struct Schema {
    id: u16,
    name: String,
    encoding: String,
    data: Vec<u8>,
}

struct Channel {
    id: u16,
    schema_id: u16,
    topic: String,
    message_encoding: String,
}

impl Schema {
    fn record(&self) -> Vec<u8> {
        let mut c = Vec::with_capacity(16 + self.data.len());
        c.u16(self.id)
            .str(&self.name)
            .str(&self.encoding)
            .bytes32(&self.data);
        record(op::SCHEMA, &c)
    }
}

impl Channel {
    fn record(&self) -> Vec<u8> {
        let mut c = Vec::new();
        c.u16(self.id)
            .u16(self.schema_id)
            .str(&self.topic)
            .str(&self.message_encoding)
            .u32(0); // metadata: an empty map
        record(op::CHANNEL, &c)
    }
}

/// The open chunk.
struct Chunk {
    /// Records not yet fed to the compressor.
    pending: Vec<u8>,
    /// Compressed output so far (or, uncompressed, every record).
    data: Vec<u8>,
    /// Uncompressed bytes so far.
    size: u64,
    crc: crc32fast::Hasher,
    bounds: Option<(u64, u64)>,
    /// Per channel: (log time, offset in the chunk) of each message.
    index: BTreeMap<u16, Vec<(u64, u64)>>,
}

struct ChunkIndex {
    start: u64,
    end: u64,
    offset: u64,
    length: u64,
    index_offsets: BTreeMap<u16, u64>,
    index_length: u64,
    compressed: u64,
    uncompressed: u64,
}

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
            chunk: Chunk {
                // A chunk's records, the message that takes it over its target included.
                pending: Vec::with_capacity((chunk_size as usize).min(FEED_BYTES) + (16 << 10)),
                data: Vec::new(),
                size: 0,
                crc: crc32fast::Hasher::new(),
                bounds: None,
                index: BTreeMap::new(),
            },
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

    /// Compresses the open chunk's pending records now, if there are at least `min_bytes`,
    /// so that closing the chunk later has less to do (the log's writer thread calls this when
    /// it is idle: the chunk that closes the file is compressed on the stepping thread's
    /// time). The chunk stays open; its zstd frame gets one more block.
    pub fn compress_pending(&mut self, min_bytes: usize) -> io::Result<()> {
        self.check_open()?;
        if self.level.is_none() || self.chunk.pending.len() < min_bytes {
            return Ok(());
        }
        self.feed(ZSTD_EndDirective::ZSTD_e_flush)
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

    /// Appends a record (`a` then `b`) to the open chunk.
    fn chunk_record(&mut self, a: &[u8], b: &[u8]) -> io::Result<()> {
        // The CRC is taken over large pieces (the pending records, a large message, or the
        // whole uncompressed chunk): crc32fast's SIMD path needs long inputs.
        let c = &mut self.chunk;
        c.size += (a.len() + b.len()) as u64;
        if self.level.is_none() {
            c.data.extend_from_slice(a);
            c.data.extend_from_slice(b);
            return Ok(());
        }
        c.pending.extend_from_slice(a);
        if b.len() >= FEED_BYTES {
            // A large message: feed it from the caller's buffer rather than copying it.
            self.feed(ZSTD_EndDirective::ZSTD_e_continue)?;
            self.chunk.crc.update(b);
            self.compress(b, ZSTD_EndDirective::ZSTD_e_continue)?;
        } else {
            self.chunk.pending.extend_from_slice(b);
            if self.chunk.pending.len() >= FEED_BYTES {
                self.feed(ZSTD_EndDirective::ZSTD_e_continue)?;
            }
        }
        Ok(())
    }

    /// Feeds the pending records to the compressor: `e_continue` (zstd may hold them),
    /// `e_flush` (compressed now, as a block of their own), `e_end` (the frame ends).
    fn feed(&mut self, directive: ZSTD_EndDirective) -> io::Result<()> {
        let pending = std::mem::take(&mut self.chunk.pending);
        self.chunk.crc.update(&pending);
        let r = self.compress(&pending, directive);
        self.chunk.pending = pending;
        self.chunk.pending.clear();
        r
    }

    /// Compresses `input` into the open chunk's data. A zstd error fails the writer as a write
    /// error does (the chunk cannot be completed).
    fn compress(&mut self, input: &[u8], directive: ZSTD_EndDirective) -> io::Result<()> {
        let r = self.compress_into_chunk(input, directive);
        if r.is_err() {
            self.out.failed = true;
        }
        r
    }

    fn compress_into_chunk(
        &mut self,
        input: &[u8],
        directive: ZSTD_EndDirective,
    ) -> io::Result<()> {
        if input.is_empty() && directive == ZSTD_EndDirective::ZSTD_e_continue {
            return Ok(());
        }
        if self.cctx.is_none() {
            let pooled = CONTEXTS.lock().ok().and_then(|mut p| p.pop());
            let mut c = match pooled {
                Some(c) => c,
                None => CCtx::try_create()
                    .ok_or_else(|| io::Error::other("cannot create a zstd context"))?,
            };
            // A pooled context may hold a frame its last writer left unfinished.
            c.reset(ResetDirective::SessionOnly).map_err(zstd_err)?;
            c.set_parameter(zstd_safe::CParameter::CompressionLevel(
                self.level.unwrap_or(0),
            ))
            .map_err(zstd_err)?;
            self.cctx = Some(c);
        }
        let (Some(cctx), c) = (self.cctx.as_mut(), &mut self.chunk) else {
            unreachable!("the context was created above")
        };
        let mut src = InBuffer::around(input);
        loop {
            c.data
                .reserve(zstd_safe::compress_bound(input.len() - src.pos()).max(1 << 12));
            let len = c.data.len();
            let mut dst = OutBuffer::around_pos(&mut c.data, len);
            let left = cctx
                .compress_stream2(&mut dst, &mut src, directive)
                .map_err(zstd_err)?;
            let done = match directive {
                ZSTD_EndDirective::ZSTD_e_continue => src.pos() == input.len(),
                _ => left == 0,
            };
            if done {
                return Ok(());
            }
        }
    }

    /// Closes the open chunk, if it holds anything: writes it and its message indexes.
    fn close_chunk(&mut self) -> io::Result<()> {
        if self.chunk.size == 0 {
            return Ok(());
        }
        if self.level.is_some() {
            self.feed(ZSTD_EndDirective::ZSTD_e_end)?;
        } else {
            let c = &mut self.chunk;
            c.crc.update(&c.data);
        }
        let c = &mut self.chunk;
        let (start, end) = c.bounds.unwrap_or((0, 0));
        let compression = if self.level.is_some() { "zstd" } else { "" };
        let crc = std::mem::replace(&mut c.crc, crc32fast::Hasher::new()).finalize();
        let mut head = Vec::with_capacity(64);
        head.u64(start)
            .u64(end)
            .u64(c.size)
            .u32(crc)
            .str(compression)
            .u64(c.data.len() as u64);
        let offset = self.out.pos;
        let length = 9 + head.len() as u64 + c.data.len() as u64;
        let mut prefix = Vec::with_capacity(9 + head.len());
        prefix.u8(op::CHUNK).u64(length - 9);
        prefix.extend_from_slice(&head);
        self.out.put(&prefix)?;
        self.out.put(&c.data)?;
        let mut index_offsets = BTreeMap::new();
        let index_start = self.out.pos;
        let mut r = Vec::new();
        for (&channel, entries) in &c.index {
            index_offsets.insert(channel, self.out.pos);
            r.clear();
            r.u8(op::MESSAGE_INDEX)
                .u64(2 + 4 + 16 * entries.len() as u64)
                .u16(channel)
                .u32(16 * entries.len() as u32);
            for &(t, o) in entries {
                r.u64(t).u64(o);
            }
            self.out.put(&r)?;
        }
        self.chunk_indexes.push(ChunkIndex {
            start,
            end,
            offset,
            length,
            index_offsets,
            index_length: self.out.pos - index_start,
            compressed: c.data.len() as u64,
            uncompressed: c.size,
        });
        c.data.clear();
        c.size = 0;
        c.bounds = None;
        c.index.clear();
        // `data` keeps its capacity: the next large message reuses the pages rather than
        // faulting in fresh ones (the largest chunk's compressed size stays resident).
        Ok(())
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

    /// Closes the open chunk and writes the data end, the summary section and the footer,
    /// then flushes. Later calls do nothing.
    pub fn finish(&mut self) -> io::Result<()> {
        if self.finished {
            return Ok(());
        }
        if let Some(a) = self.attachment.take() {
            // An attachment cut short cannot be completed: the file ends without a summary.
            self.finished = true;
            return Err(io::Error::other(format!(
                "attachment {:?} left unfinished",
                a.header.name
            )));
        }
        self.close_chunk()?;
        self.finished = true;
        let data_crc = std::mem::replace(&mut self.out.crc, crc32fast::Hasher::new()).finalize();
        let mut r = Vec::new();
        r.u8(op::DATA_END).u64(4).u32(data_crc);
        self.out.put(&r)?;
        // Summary: the CRC restarts here.
        self.out.crc = crc32fast::Hasher::new();
        let summary_start = self.out.pos;
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        let mut group = |out: &mut Out<W>, opcode: u8, records: &[Vec<u8>]| -> io::Result<()> {
            if records.is_empty() {
                return Ok(());
            }
            let start = out.pos;
            for r in records {
                out.put(r)?;
            }
            groups.push((opcode, start, out.pos - start));
            Ok(())
        };
        let schemas: Vec<Vec<u8>> = self.schemas.iter().map(Schema::record).collect();
        group(&mut self.out, op::SCHEMA, &schemas)?;
        let channels: Vec<Vec<u8>> = self.channels.iter().map(Channel::record).collect();
        group(&mut self.out, op::CHANNEL, &channels)?;
        let (start, end) = self.bounds.unwrap_or((0, 0));
        let mut s = Vec::new();
        s.u64(self.message_counts.values().sum())
            .u16(self.schemas.len() as u16)
            .u32(self.channels.len() as u32)
            .u32(self.attachment_indexes.len() as u32)
            .u32(self.metadata_indexes.len() as u32)
            .u32(self.chunk_indexes.len() as u32)
            .u64(start)
            .u64(end)
            .u32(10 * self.message_counts.len() as u32);
        for (&ch, &n) in &self.message_counts {
            s.u16(ch).u64(n);
        }
        group(&mut self.out, op::STATISTICS, &[record(op::STATISTICS, &s)])?;
        let compression = if self.level.is_some() { "zstd" } else { "" };
        let chunk_indexes: Vec<Vec<u8>> = self
            .chunk_indexes
            .iter()
            .map(|c| {
                let mut b = Vec::new();
                b.u64(c.start)
                    .u64(c.end)
                    .u64(c.offset)
                    .u64(c.length)
                    .u32(10 * c.index_offsets.len() as u32);
                for (&ch, &o) in &c.index_offsets {
                    b.u16(ch).u64(o);
                }
                b.u64(c.index_length)
                    .str(compression)
                    .u64(c.compressed)
                    .u64(c.uncompressed);
                record(op::CHUNK_INDEX, &b)
            })
            .collect();
        group(&mut self.out, op::CHUNK_INDEX, &chunk_indexes)?;
        let attachment_indexes: Vec<Vec<u8>> = self
            .attachment_indexes
            .iter()
            .map(|(offset, length, h, size)| {
                let mut b = Vec::new();
                b.u64(*offset)
                    .u64(*length)
                    .u64(h.log_time)
                    .u64(h.create_time)
                    .u64(*size)
                    .str(&h.name)
                    .str(&h.media_type);
                record(op::ATTACHMENT_INDEX, &b)
            })
            .collect();
        group(&mut self.out, op::ATTACHMENT_INDEX, &attachment_indexes)?;
        let metadata_indexes: Vec<Vec<u8>> = self
            .metadata_indexes
            .iter()
            .map(|(offset, length, name)| {
                let mut b = Vec::new();
                b.u64(*offset).u64(*length).str(name);
                record(op::METADATA_INDEX, &b)
            })
            .collect();
        group(&mut self.out, op::METADATA_INDEX, &metadata_indexes)?;
        let summary_offset_start = self.out.pos;
        for (opcode, start, length) in groups {
            let mut b = Vec::new();
            b.u8(opcode).u64(start).u64(length);
            self.out.put(&record(op::SUMMARY_OFFSET, &b))?;
        }
        let mut f = Vec::new();
        f.u8(op::FOOTER)
            .u64(20)
            .u64(summary_start)
            .u64(summary_offset_start);
        self.out.put(&f)?;
        let crc = std::mem::replace(&mut self.out.crc, crc32fast::Hasher::new()).finalize();
        self.out.put(&crc.to_le_bytes())?;
        self.out.put(MAGIC)?;
        self.out.flush()
    }

    /// The output stream.
    #[cfg(test)]
    fn get_ref(&self) -> &W {
        &self.out.w
    }
}

impl<W: Write> Drop for Writer<W> {
    fn drop(&mut self) {
        if let (Some(c), Ok(mut pool)) = (self.cctx.take(), CONTEXTS.lock()) {
            if pool.len() < POOLED_CONTEXTS {
                pool.push(c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    /// The same records through the `mcap` crate's writer and this one.
    /// `ahead`: call [`Writer::compress_pending`] with this threshold after every message, as
    /// the log's writer thread does when idle.
    fn both(
        level: Option<i32>,
        chunk_size: u64,
        ahead: Option<usize>,
        messages: &[(u16, u64, Vec<u8>)],
    ) -> [Vec<u8>; 2] {
        let meta = Metadata {
            name: "run".into(),
            metadata: [
                ("a".to_string(), "\"x\"".to_string()),
                ("b".into(), "1".into()),
            ]
            .into_iter()
            .collect(),
        };
        let att = AttachmentHeader {
            log_time: 0,
            create_time: 0,
            name: "scene.toml".into(),
            media_type: "application/toml".into(),
        };
        let body = b"a = 1\nb = [2, 3]\n";

        let mut theirs = mcap::WriteOptions::new()
            .library("thermodem test")
            .profile("")
            .compression(level.map(|_| mcap::Compression::Zstd))
            .compression_level(level.unwrap_or(0) as u32)
            .compression_threads(0)
            .chunk_size(Some(chunk_size))
            .create(Cursor::new(Vec::new()))
            .unwrap();
        let mut ours =
            Writer::new(Cursor::new(Vec::new()), "thermodem test", level, chunk_size).unwrap();
        for (name, enc) in [("p", "protobuf"), ("e", "jsonschema")] {
            let a = theirs.add_schema(name, enc, b"schema data").unwrap();
            let b = ours.add_schema(name, enc, b"schema data").unwrap();
            assert_eq!(a, b);
            let topic = format!("/{name}");
            let a = theirs
                .add_channel(a, &topic, "protobuf", &BTreeMap::new())
                .unwrap();
            let b = ours.add_channel(b, &topic, "protobuf").unwrap();
            assert_eq!(a, b);
        }
        theirs.write_metadata(&meta).unwrap();
        ours.write_metadata(&meta).unwrap();
        theirs
            .start_attachment(body.len() as u64, att.clone())
            .unwrap();
        theirs.put_attachment_bytes(&body[..5]).unwrap();
        theirs.put_attachment_bytes(&body[5..]).unwrap();
        theirs.finish_attachment().unwrap();
        ours.start_attachment(body.len() as u64, att).unwrap();
        ours.put_attachment_bytes(&body[..5]).unwrap();
        ours.put_attachment_bytes(&body[5..]).unwrap();
        ours.finish_attachment().unwrap();
        for (k, (ch, t, data)) in messages.iter().enumerate() {
            let h = MessageHeader {
                channel_id: *ch,
                sequence: k as u32,
                log_time: *t,
                publish_time: *t,
            };
            theirs.write_to_known_channel(&h, data).unwrap();
            ours.write_message(&h, data).unwrap();
            if let Some(min) = ahead {
                ours.compress_pending(min).unwrap();
            }
        }
        let end = Metadata {
            name: "summary".into(),
            metadata: BTreeMap::new(),
        };
        theirs.write_metadata(&end).unwrap();
        ours.write_metadata(&end).unwrap();
        theirs.finish().unwrap();
        ours.finish().unwrap();
        [
            theirs.into_inner().into_inner(),
            ours.get_ref().get_ref().clone(),
        ]
    }

    fn messages() -> Vec<(u16, u64, Vec<u8>)> {
        let mut m = Vec::new();
        for k in 0..400u64 {
            let big = if k % 97 == 5 { 1_200_000 } else { 0 };
            let data: Vec<u8> = (0..(50 + (k * 37) % 700 + big))
                .map(|i| (i * k % 251) as u8)
                .collect();
            m.push((1 + (k % 2) as u16, 1000 * (k / 2), data));
        }
        m
    }

    #[test]
    fn uncompressed_files_are_the_mcap_crates_byte_for_byte() {
        for (chunk_size, ahead) in [(1 << 20, None), (4096, None), (1 << 20, Some(1))] {
            let [theirs, ours] = both(None, chunk_size, ahead, &messages());
            assert_eq!(theirs.len(), ours.len(), "chunk size {chunk_size}");
            assert!(theirs == ours, "chunk size {chunk_size}");
        }
    }

    #[test]
    fn compressed_files_read_back_with_the_mcap_crate() {
        let msgs = messages();
        for (level, chunk_size, ahead) in [
            (1, 1 << 20, None),
            (3, 4096, None),
            (1, 64 * 1024, None),
            // Chunks compressed ahead, in zstd blocks of one or several messages.
            (1, 128 * 1024, Some(1)),
            (1, 128 * 1024, Some(8192)),
        ] {
            let [theirs, ours] = both(Some(level), chunk_size, ahead, &msgs);
            // The summaries agree but for where the chunks end (compressed sizes differ).
            let a = mcap::Summary::read(&theirs).unwrap().unwrap();
            let b = mcap::Summary::read(&ours).unwrap().unwrap();
            assert_eq!(a.stats, b.stats);
            assert_eq!(a.chunk_indexes.len(), b.chunk_indexes.len());
            for (x, y) in a.chunk_indexes.iter().zip(&b.chunk_indexes) {
                assert_eq!(x.uncompressed_size, y.uncompressed_size);
                assert_eq!(x.message_start_time, y.message_start_time);
                assert_eq!(x.message_end_time, y.message_end_time);
                assert_eq!(x.compression, y.compression);
            }
            assert_eq!(a.metadata_indexes.len(), b.metadata_indexes.len());
            assert_eq!(a.attachment_indexes.len(), b.attachment_indexes.len());
            // Every message, in order, with its header; every record and CRC checked.
            let got: Vec<_> = mcap::MessageStream::new_with_options(
                &ours,
                mcap::read::Options::ValidateChunkCrcs.into(),
            )
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (m.channel.id, m.log_time, m.data.into_owned())
            })
            .collect();
            assert_eq!(
                got, msgs,
                "level {level}, chunk size {chunk_size}, ahead {ahead:?}"
            );
            // Every message found again through the chunk and message indexes.
            let mut indexed = Vec::new();
            for chunk in &b.chunk_indexes {
                if chunk.message_index_offsets.is_empty() {
                    assert_eq!(chunk.message_index_length, 0); // the schemas' chunk
                    continue;
                }
                for entries in b.read_message_indexes(&ours, chunk).unwrap().values() {
                    for e in entries {
                        let m = b.seek_message(&ours, chunk, e).unwrap();
                        assert_eq!(m.log_time, e.log_time);
                        indexed.push((m.sequence, m.channel.id, m.log_time, m.data.to_vec()));
                    }
                }
            }
            indexed.sort();
            let indexed: Vec<_> = indexed.into_iter().map(|(_, c, t, d)| (c, t, d)).collect();
            assert_eq!(indexed, msgs);
            let attachment = mcap::read::attachment(&ours, &b.attachment_indexes[0]).unwrap();
            assert_eq!(&attachment.data[..], b"a = 1\nb = [2, 3]\n");
        }
    }

    /// Accepts `room` bytes, then fails every write.
    struct Full {
        room: usize,
        got: Vec<u8>,
    }
    impl Write for Full {
        fn write(&mut self, b: &[u8]) -> io::Result<usize> {
            if self.room == 0 {
                return Err(io::Error::other("disk full"));
            }
            let n = b.len().min(self.room);
            self.room -= n;
            self.got.extend_from_slice(&b[..n]);
            Ok(n)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn nothing_is_written_after_a_failed_write() {
        let out = Full {
            room: 100,
            got: Vec::new(),
        };
        let mut w = Writer::new(out, "t", Some(1), 64).unwrap();
        let id = w.add_schema("s", "e", &[7; 200]).unwrap();
        let ch = w.add_channel(id, "/t", "json").unwrap();
        let h = MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        // The schemas' chunk is over its target: it is written (and fails) before the message.
        assert!(w.write_message(&h, b"{}").is_err());
        let before = w.get_ref().got.len();
        assert!(before <= 100);
        assert!(w.write_message(&h, b"{}").is_err());
        let m = Metadata {
            name: "error".into(),
            metadata: BTreeMap::new(),
        };
        assert!(w.write_metadata(&m).is_err());
        assert!(w.finish().is_err());
        assert_eq!(w.get_ref().got.len(), before);
    }

    #[test]
    fn misuse_is_an_error() {
        let mut w = Writer::new(Cursor::new(Vec::new()), "t", Some(1), 1024).unwrap();
        let h = MessageHeader {
            channel_id: 1,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        assert!(w.write_message(&h, b"x").is_err(), "unknown channel");
        let att = AttachmentHeader {
            log_time: 0,
            create_time: 0,
            name: "a".into(),
            media_type: "b".into(),
        };
        w.start_attachment(3, att).unwrap();
        assert!(w.put_attachment_bytes(b"abcd").is_err());
        assert!(w.finish_attachment().is_err());
        w.put_attachment_bytes(b"abc").unwrap();
        w.finish_attachment().unwrap();
        w.finish().unwrap();
        assert!(w.add_schema("s", "e", b"").is_err());
    }
}
