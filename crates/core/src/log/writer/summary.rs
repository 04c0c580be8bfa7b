//! The end of the file: data end, the summary section (schemas, channels, statistics, chunk,
//! attachment and metadata indexes, summary offsets), footer and closing magic.

use super::record::{record, Channel, Put, Schema, MAGIC};
use super::Writer;
use mcap::records::op;
use std::io::{self, Write};

impl<W: Write> Writer<W> {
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
        // (opcode, offset, length) of each group of records, for the summary offsets.
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        for (opcode, records) in self.summary_groups() {
            if records.is_empty() {
                continue;
            }
            let start = self.out.pos;
            for r in &records {
                self.out.put(r)?;
            }
            groups.push((opcode, start, self.out.pos - start));
        }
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

    /// The summary section's records, in file order, grouped by opcode: schemas, channels,
    /// statistics, chunk indexes, attachment indexes, metadata indexes.
    fn summary_groups(&self) -> [(u8, Vec<Vec<u8>>); 6] {
        let schemas: Vec<Vec<u8>> = self.schemas.iter().map(Schema::record).collect();
        let channels: Vec<Vec<u8>> = self.channels.iter().map(Channel::record).collect();
        [
            (op::SCHEMA, schemas),
            (op::CHANNEL, channels),
            (op::STATISTICS, vec![self.statistics()]),
            (op::CHUNK_INDEX, self.chunk_index_records()),
            (op::ATTACHMENT_INDEX, self.attachment_index_records()),
            (op::METADATA_INDEX, self.metadata_index_records()),
        ]
    }

    /// The statistics record: message, schema, channel, attachment, metadata and chunk
    /// counts, the log time bounds, and the message count per channel.
    fn statistics(&self) -> Vec<u8> {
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
        record(op::STATISTICS, &s)
    }

    fn chunk_index_records(&self) -> Vec<Vec<u8>> {
        let compression = if self.level.is_some() { "zstd" } else { "" };
        self.chunk_indexes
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
            .collect()
    }

    fn attachment_index_records(&self) -> Vec<Vec<u8>> {
        self.attachment_indexes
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
            .collect()
    }

    fn metadata_index_records(&self) -> Vec<Vec<u8>> {
        self.metadata_indexes
            .iter()
            .map(|(offset, length, name)| {
                let mut b = Vec::new();
                b.u64(*offset).u64(*length).str(name);
                record(op::METADATA_INDEX, &b)
            })
            .collect()
    }
}
