//! Record framing: the output stream with its byte count and CRC, little-endian fields,
//! records (opcode, length, content), and the schema and channel records.

use mcap::records::op;
use std::collections::BTreeMap;
use std::io::{self, Write};

pub(super) const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// An output stream that counts its bytes and keeps a CRC of them (the data section's, then
/// the summary's).
pub(super) struct Out<W: Write> {
    pub(super) w: W,
    pub(super) pos: u64,
    pub(super) crc: crc32fast::Hasher,
    pub(super) failed: bool,
}

impl<W: Write> Out<W> {
    /// Writes `b`. After a failed write (possibly partial) every later one fails too: offsets
    /// and CRCs no longer match the file, so nothing more is appended to it.
    pub(super) fn put(&mut self, b: &[u8]) -> io::Result<()> {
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

    pub(super) fn flush(&mut self) -> io::Result<()> {
        if self.failed {
            return Err(io::Error::other("an earlier write to the file failed"));
        }
        self.w.flush().inspect_err(|_| self.failed = true)
    }
}

/// Little-endian record fields, appended to a byte buffer.
pub(super) trait Put {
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
pub(super) fn record(op: u8, content: &[u8]) -> Vec<u8> {
    let mut r = Vec::with_capacity(9 + content.len());
    r.u8(op).u64(content.len() as u64);
    r.extend_from_slice(content);
    r
}

pub(super) fn map_str(m: &BTreeMap<String, String>) -> Vec<u8> {
    let mut body = Vec::new();
    for (k, v) in m {
        body.str(k).str(v);
    }
    let mut out = Vec::with_capacity(4 + body.len());
    out.bytes32(&body);
    out
}

pub(super) struct Schema {
    pub(super) id: u16,
    pub(super) name: String,
    pub(super) encoding: String,
    pub(super) data: Vec<u8>,
}

pub(super) struct Channel {
    pub(super) id: u16,
    pub(super) schema_id: u16,
    pub(super) topic: String,
    pub(super) message_encoding: String,
}

impl Schema {
    pub(super) fn record(&self) -> Vec<u8> {
        let mut c = Vec::with_capacity(16 + self.data.len());
        c.u16(self.id)
            .str(&self.name)
            .str(&self.encoding)
            .bytes32(&self.data);
        record(op::SCHEMA, &c)
    }
}

impl Channel {
    pub(super) fn record(&self) -> Vec<u8> {
        let mut c = Vec::new();
        c.u16(self.id)
            .u16(self.schema_id)
            .str(&self.topic)
            .str(&self.message_encoding)
            .u32(0); // metadata: an empty map
        record(op::CHANNEL, &c)
    }
}
