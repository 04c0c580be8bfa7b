//! thermodem's MCAP reader underneath [`super::read`], [`super::inspect`] and
//! [`super::recover`]: a linear scan of a file's records that trusts no length it reads.
//!
//! Every length is checked against the bytes that are actually there (the file's size, the
//! enclosing record, the chunk) before anything is allocated or read, so a file that is not
//! MCAP, or a damaged one, ends in an [`Error::Io`] naming the byte offset, never in an
//! abort or a panic. Every CRC the writer computes is checked: each chunk's (over its
//! uncompressed records), each attachment's, the data section's (in the data end record) and
//! the summary section's (in the footer). A chunk's records are decompressed with at most the
//! size its header announces, and must be exactly that size.
//!
//! A file that ends without the closing magic was cut short (a kill, a full disk): the scan
//! then stops at the last complete record and reports where the file ends
//! ([`End::Truncated`]). A file that does end with the magic was closed, and any record that
//! runs past the end of it is damage, not truncation.

use crate::error::{Error, Result};
use mcap::records::op;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

/// The MCAP magic that opens and closes a file.
pub(crate) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// Opcode, then the content's length as a u64.
const RECORD_HEAD: u64 = 9;

/// How a scan ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum End {
    /// The file was closed: data end, summary section, footer and magic, every CRC good.
    Closed,
    /// The file ends early (or, when salvaging, holds damage) at byte `at`: every record
    /// before it was read.
    Truncated {
        /// Offset of the first byte that is not part of a complete record.
        at: u64,
        /// Why the scan stopped there.
        reason: String,
    },
}

/// Where a record sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Place {
    /// The data section, outside chunks.
    Data,
    /// Inside the chunk record that starts at this offset.
    Chunk(u64),
    /// The summary section.
    Summary,
}

/// One record given to the visitor of [`scan`].
pub(crate) struct Rec<'a> {
    /// Offset of the record (of its chunk, for a record inside a chunk).
    pub offset: u64,
    pub op: u8,
    pub body: &'a [u8],
    pub place: Place,
}

/// What [`scan`] does with chunks and damage.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ScanOptions {
    /// Decompress chunks and visit the records inside (their CRCs are checked); otherwise
    /// a chunk is visited as one record (the data section's CRC still covers its bytes).
    pub decode_chunks: bool,
    /// Treat damage in the data section like a truncation at the damaged record, keeping
    /// what precedes it (for [`super::recover`]).
    pub salvage: bool,
}

fn err(path: &Path, at: u64, what: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.display().to_string(),
        message: format!("at byte {at}: {what}"),
    }
}

fn io(path: &Path, e: &std::io::Error) -> Error {
    Error::Io {
        path: path.display().to_string(),
        message: super::chain(e),
    }
}

/// Little-endian fields of a record's content; every read is checked against what is left.
pub(crate) struct Fields<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Fields<'a> {
    pub(crate) fn new(data: &'a [u8]) -> Self {
        Fields { data, at: 0 }
    }
    pub(crate) fn take(&mut self, n: u64) -> std::result::Result<&'a [u8], String> {
        let left = (self.data.len() - self.at) as u64;
        if n > left {
            return Err(format!(
                "a field of {n} bytes at {} runs past its record ({left} bytes left)",
                self.at
            ));
        }
        let s = &self.data[self.at..self.at + n as usize];
        self.at += n as usize;
        Ok(s)
    }
    fn arr<const N: usize>(&mut self) -> std::result::Result<[u8; N], String> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N as u64)?);
        Ok(a)
    }
    pub(crate) fn u8(&mut self) -> std::result::Result<u8, String> {
        Ok(self.arr::<1>()?[0])
    }
    pub(crate) fn u16(&mut self) -> std::result::Result<u16, String> {
        Ok(u16::from_le_bytes(self.arr()?))
    }
    pub(crate) fn u32(&mut self) -> std::result::Result<u32, String> {
        Ok(u32::from_le_bytes(self.arr()?))
    }
    pub(crate) fn u64(&mut self) -> std::result::Result<u64, String> {
        Ok(u64::from_le_bytes(self.arr()?))
    }
    /// Bytes prefixed by a u32 length.
    pub(crate) fn bytes32(&mut self) -> std::result::Result<&'a [u8], String> {
        let n = self.u32()?;
        self.take(u64::from(n))
    }
    /// Bytes prefixed by a u64 length.
    pub(crate) fn bytes64(&mut self) -> std::result::Result<&'a [u8], String> {
        let n = self.u64()?;
        self.take(n)
    }
    pub(crate) fn str(&mut self) -> std::result::Result<String, String> {
        let b = self.bytes32()?;
        String::from_utf8(b.to_vec()).map_err(|_| "a string is not UTF-8".to_string())
    }
    /// A map of strings (u32 byte length, then key and value strings).
    pub(crate) fn map_str(
        &mut self,
    ) -> std::result::Result<std::collections::BTreeMap<String, String>, String> {
        let mut f = Fields::new(self.bytes32()?);
        let mut m = std::collections::BTreeMap::new();
        while !f.is_empty() {
            let k = f.str()?;
            m.insert(k, f.str()?);
        }
        Ok(m)
    }
    /// The rest of the record.
    pub(crate) fn rest(&mut self) -> &'a [u8] {
        let s = &self.data[self.at..];
        self.at = self.data.len();
        s
    }
    pub(crate) fn is_empty(&self) -> bool {
        self.at == self.data.len()
    }
}

/// A record's name, for messages.
pub(crate) fn op_name(o: u8) -> String {
    let name = match o {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::ATTACHMENT_INDEX => "attachment index",
        op::STATISTICS => "statistics",
        op::METADATA => "metadata",
        op::METADATA_INDEX => "metadata index",
        op::SUMMARY_OFFSET => "summary offset",
        op::DATA_END => "data end",
        _ => return format!("record of opcode {o:#04x}"),
    };
    format!("{name} record")
}

/// Decompresses a chunk's records: at most `size` bytes, and exactly `size`.
fn decompress(compression: &str, data: &[u8], size: u64) -> std::result::Result<Vec<u8>, String> {
    match compression {
        "" => {
            if data.len() as u64 != size {
                return Err(format!(
                    "an uncompressed chunk of {} bytes announces {size}",
                    data.len()
                ));
            }
            Ok(data.to_vec())
        }
        "zstd" => {
            let dec =
                zstd::stream::read::Decoder::with_buffer(data).map_err(|e| format!("zstd: {e}"))?;
            let mut out = Vec::new();
            // Grows with what zstd actually produces: a size field cannot size an allocation.
            dec.take(size.saturating_add(1))
                .read_to_end(&mut out)
                .map_err(|e| format!("the chunk's zstd data is damaged: {e}"))?;
            if out.len() as u64 != size {
                return Err(format!(
                    "the chunk decompresses to {}{} bytes, its header says {size}",
                    if out.len() as u64 > size {
                        "more than "
                    } else {
                        ""
                    },
                    out.len().min(usize::try_from(size).unwrap_or(usize::MAX))
                ));
            }
            Ok(out)
        }
        other => Err(format!("unsupported chunk compression {other:?}")),
    }
}

/// Checks a chunk (CRC, compression) and visits the records inside it.
fn visit_chunk(
    offset: u64,
    body: &[u8],
    visit: &mut dyn FnMut(&Rec<'_>) -> Result<()>,
    path: &Path,
) -> Result<()> {
    let bad = |what: String| err(path, offset, format!("chunk: {what}"));
    let mut f = Fields::new(body);
    let head = (|| -> std::result::Result<_, String> {
        f.u64()?;
        f.u64()?;
        let size = f.u64()?;
        let crc = f.u32()?;
        let compression = f.str()?;
        let data = f.bytes64()?;
        Ok((size, crc, compression, data))
    })();
    let (size, crc, compression, data) = head.map_err(bad)?;
    let records = decompress(&compression, data, size).map_err(bad)?;
    let got = crc32fast::hash(&records);
    if crc != 0 && got != crc {
        return Err(bad(format!(
            "CRC mismatch: the records hash to {got:#010x}, the chunk says {crc:#010x}"
        )));
    }
    let mut at = 0usize;
    while at < records.len() {
        let mut f = Fields::new(&records[at..]);
        let (o, body) = (|| -> std::result::Result<_, String> { Ok((f.u8()?, f.bytes64()?)) })()
            .map_err(|e| bad(format!("record at {at} of its records: {e}")))?;
        if !matches!(o, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
            return Err(bad(format!("holds a {}", op_name(o))));
        }
        visit(&Rec {
            offset,
            op: o,
            body,
            place: Place::Chunk(offset),
        })?;
        at += RECORD_HEAD as usize + body.len();
    }
    Ok(())
}

/// A source of bytes that keeps count and the CRCs of the data and summary sections.
struct Input {
    r: BufReader<File>,
    pos: u64,
    /// The data section's CRC so far (until the data end record).
    data_crc: Option<crc32fast::Hasher>,
    /// The summary section's CRC so far (from the data end record to the footer's CRC).
    summary_crc: Option<crc32fast::Hasher>,
    /// Where the summary section starts (just after the data end record).
    summary_start: u64,
}

impl Input {
    fn read(&mut self, buf: &mut [u8], path: &Path) -> Result<()> {
        self.r.read_exact(buf).map_err(|e| io(path, &e))?;
        self.pos += buf.len() as u64;
        for h in [&mut self.data_crc, &mut self.summary_crc]
            .into_iter()
            .flatten()
        {
            h.update(buf);
        }
        Ok(())
    }
}

/// Whether the file ends with the MCAP magic (it was closed).
fn ends_with_magic(file: &File, size: u64, path: &Path) -> Result<bool> {
    use std::io::{Seek, SeekFrom};
    if size < 2 * MAGIC.len() as u64 {
        return Ok(false);
    }
    let mut tail = [0u8; 8];
    let mut f = file;
    f.seek(SeekFrom::End(-8)).map_err(|e| io(path, &e))?;
    f.read_exact(&mut tail).map_err(|e| io(path, &e))?;
    f.seek(SeekFrom::Start(0)).map_err(|e| io(path, &e))?;
    Ok(&tail == MAGIC)
}

/// Scans the MCAP file at `path` from its start, giving each record to `visit` in file order.
pub(crate) fn scan(
    path: &Path,
    options: ScanOptions,
    visit: &mut dyn FnMut(&Rec<'_>) -> Result<()>,
) -> Result<End> {
    let file = File::open(path).map_err(|e| io(path, &e))?;
    let size = file.metadata().map_err(|e| io(path, &e))?.len();
    let closed = ends_with_magic(&file, size, path)?;
    let mut input = Input {
        r: BufReader::with_capacity(1 << 20, file),
        pos: 0,
        data_crc: Some(crc32fast::Hasher::new()),
        summary_crc: None,
        summary_start: 0,
    };
    let mut magic = [0u8; 8];
    if size < MAGIC.len() as u64 || {
        input.read(&mut magic, path)?;
        &magic != MAGIC
    } {
        return Err(Error::Io {
            path: path.display().to_string(),
            message: format!(
                "not an MCAP file: it does not start with the MCAP magic ({size} bytes)"
            ),
        });
    }
    let mut body = Vec::new();
    let mut place = Place::Data;
    loop {
        let at = input.pos;
        let left = size - at;
        let cut = |reason: String| -> Result<End> {
            if closed {
                Err(err(path, at, reason))
            } else {
                Ok(End::Truncated { at, reason })
            }
        };
        if left < RECORD_HEAD {
            return cut(if left == 0 {
                "the file ends without a data end record, summary or footer".into()
            } else {
                format!("the file ends {left} bytes into a record's head")
            });
        }
        // The data section's CRC stops before the data end record.
        let before = input.data_crc.clone();
        let mut head = [0u8; RECORD_HEAD as usize];
        input.read(&mut head, path)?;
        let o = head[0];
        let len = u64::from_le_bytes(head[1..].try_into().expect("8 bytes"));
        if len > left - RECORD_HEAD {
            return cut(format!(
                "a {} of {len} bytes runs past the end of the file ({} bytes left)",
                op_name(o),
                left - RECORD_HEAD
            ));
        }
        body.clear();
        body.resize(len as usize, 0);
        if o == op::FOOTER {
            // The summary section's CRC runs to the footer's CRC field.
            let k = len.min(16) as usize;
            input.read(&mut body[..k], path)?;
            let summary = input.summary_crc.take().map(|h| h.finalize());
            input.read(&mut body[k..], path)?;
            footer(path, at, &body, summary, place, input.summary_start)?;
            let mut magic = [0u8; 8];
            if !closed && size - input.pos < MAGIC.len() as u64 {
                return Ok(End::Truncated {
                    at: input.pos,
                    reason: "the file ends in its closing magic".into(),
                });
            }
            if size - input.pos != MAGIC.len() as u64 {
                return Err(err(
                    path,
                    input.pos,
                    format!(
                        "{} bytes follow the footer (the closing magic is 8)",
                        size - input.pos
                    ),
                ));
            }
            input.read(&mut magic, path)?;
            if &magic != MAGIC {
                return Err(err(
                    path,
                    size - 8,
                    "the file does not end with the MCAP magic",
                ));
            }
            return Ok(End::Closed);
        }
        input.read(&mut body, path)?;
        let checked = match o {
            op::DATA_END => data_end(path, at, &body, before, &mut place).map(|()| {
                input.data_crc = None;
                input.summary_crc = Some(crc32fast::Hasher::new());
                input.summary_start = input.pos;
            }),
            op::HEADER if at != MAGIC.len() as u64 => Err(err(path, at, "a second header")),
            _ if at == MAGIC.len() as u64 && o != op::HEADER => {
                Err(err(path, at, "the first record is not a header"))
            }
            op::CHUNK if place != Place::Data => {
                Err(err(path, at, "a chunk in the summary section"))
            }
            op::CHUNK if options.decode_chunks => visit_chunk(at, &body, visit, path),
            _ => visit(&Rec {
                offset: at,
                op: o,
                body: &body,
                place,
            }),
        };
        if let Err(e) = checked {
            if options.salvage && place == Place::Data {
                return Ok(End::Truncated {
                    at,
                    reason: e.to_string(),
                });
            }
            return Err(e);
        }
    }
}

/// The data end record: checks the data section's CRC (`before`: the CRC of every byte
/// before this record) and starts the summary section.
fn data_end(
    path: &Path,
    at: u64,
    body: &[u8],
    before: Option<crc32fast::Hasher>,
    place: &mut Place,
) -> Result<()> {
    let Some(before) = before.filter(|_| *place == Place::Data) else {
        return Err(err(path, at, "a second data end record"));
    };
    let want = Fields::new(body)
        .u32()
        .map_err(|e| err(path, at, format!("data end: {e}")))?;
    let got = before.finalize();
    if want != 0 && got != want {
        return Err(err(
            path,
            at,
            format!(
                "data section CRC mismatch: its bytes hash to {got:#010x}, the data end \
                 record says {want:#010x}"
            ),
        ));
    }
    *place = Place::Summary;
    Ok(())
}

/// The footer: where the summary section starts, and its CRC (`got`: the CRC of the bytes
/// from the summary's start to the footer's CRC field).
fn footer(
    path: &Path,
    at: u64,
    body: &[u8],
    got: Option<u32>,
    place: Place,
    summary_start: u64,
) -> Result<()> {
    if place != Place::Summary {
        return Err(err(path, at, "a footer before the data end record"));
    }
    let mut f = Fields::new(body);
    let (start, offsets, want) =
        (|| -> std::result::Result<_, String> { Ok((f.u64()?, f.u64()?, f.u32()?)) })()
            .map_err(|e| err(path, at, format!("footer: {e}")))?;
    let no_summary = start == 0 && at == summary_start;
    if start != summary_start && !no_summary {
        return Err(err(
            path,
            at,
            format!(
                "the footer puts the summary section at byte {start}, it starts at {summary_start}"
            ),
        ));
    }
    if offsets != 0 && !(summary_start..=at).contains(&offsets) {
        return Err(err(
            path,
            at,
            format!("the footer puts the summary offsets at byte {offsets}, outside the summary section"),
        ));
    }
    let got = got.unwrap_or(0);
    if want != 0 && !no_summary && got != want {
        return Err(err(
            path,
            at,
            format!(
                "summary section CRC mismatch: its bytes hash to {got:#010x}, the footer \
                 says {want:#010x}"
            ),
        ));
    }
    Ok(())
}
