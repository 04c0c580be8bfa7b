//! Chunks: the open chunk's records, their zstd compression (one call when the chunk closes,
//! streamed for large chunks and messages, or ahead of time while the log's writer thread is
//! idle), the pool of zstd contexts, and writing a closed chunk with its message indexes.

use super::record::Put;
use super::Writer;
use mcap::records::op;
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

fn zstd_err(code: usize) -> io::Error {
    io::Error::other(format!("zstd: {}", zstd_safe::get_error_name(code)))
}

/// The open chunk.
pub(super) struct Chunk {
    /// Records not yet fed to the compressor.
    pub(super) pending: Vec<u8>,
    /// Compressed output so far (or, uncompressed, every record).
    pub(super) data: Vec<u8>,
    /// Uncompressed bytes so far.
    pub(super) size: u64,
    pub(super) crc: crc32fast::Hasher,
    pub(super) bounds: Option<(u64, u64)>,
    /// Per channel: (log time, offset in the chunk) of each message.
    pub(super) index: BTreeMap<u16, Vec<(u64, u64)>>,
}

/// Where a written chunk and its message indexes are, for the summary section.
pub(super) struct ChunkIndex {
    pub(super) start: u64,
    pub(super) end: u64,
    pub(super) offset: u64,
    pub(super) length: u64,
    pub(super) index_offsets: BTreeMap<u16, u64>,
    pub(super) index_length: u64,
    pub(super) compressed: u64,
    pub(super) uncompressed: u64,
}

impl Chunk {
    /// An empty chunk for a target of `chunk_size` bytes.
    pub(super) fn new(chunk_size: u64) -> Chunk {
        Chunk {
            // A chunk's records, the message that takes it over its target included.
            pending: Vec::with_capacity((chunk_size as usize).min(FEED_BYTES) + (16 << 10)),
            data: Vec::new(),
            size: 0,
            crc: crc32fast::Hasher::new(),
            bounds: None,
            index: BTreeMap::new(),
        }
    }
}

impl<W: Write> Writer<W> {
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

    /// Appends a record (`a` then `b`) to the open chunk.
    pub(super) fn chunk_record(&mut self, a: &[u8], b: &[u8]) -> io::Result<()> {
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
    pub(super) fn close_chunk(&mut self) -> io::Result<()> {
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
