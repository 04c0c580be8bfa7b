//! The writer against the `mcap` crate's: the same records through both, byte for byte
//! uncompressed, read back with its reader compressed; failed writes and misuse.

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
