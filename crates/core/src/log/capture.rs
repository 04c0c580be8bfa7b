//! The capture thread: the background thread that writes a log's start records (schemas,
//! channels, `run` metadata, scene attachment), then encodes, compresses and writes the
//! batches of captured frames the stepping thread hands it (`handoff.rs`), and the open file's
//! state, which the stepping thread takes over to write the last frames and close the file.

use super::attachment::write_scene_attachment;
use super::batch::Batch;
use super::energy::{energy_json, ENERGY_SCHEMA};
use super::errors::chain;
use super::metadata::run_metadata;
use super::options::LogOptions;
use super::{foxglove, handoff, protobuf, writer};
use crate::scene::Scene;
use crate::settings::RunSettings;
use crate::state::Properties;
use mcap::records::{MessageHeader, Metadata};
use std::fs::File;
use std::io::BufWriter;

/// The writer thread compresses the open chunk's records while it waits for frames once this
/// many have gathered (a zstd block each; fewer bytes would cost ratio for little).
const COMPRESS_AHEAD_BYTES: usize = 8 * 1024;

pub(super) type McapWriter = writer::Writer<BufWriter<File>>;

/// What the writer thread writes before the first frame.
pub(super) struct Start {
    pub(super) scene: Scene,
    pub(super) settings: RunSettings,
    pub(super) options: LogOptions,
    pub(super) temperature_range: [f64; 2],
}

/// Channel ids of the channels that are on.
#[derive(Default, Clone, Copy)]
struct Ids {
    particles: Option<u16>,
    energy: Option<u16>,
    scene: Option<u16>,
}

/// Registers the channels and writes the `run` metadata and the scene attachment.
fn write_start(w: &mut McapWriter, s: &Start) -> std::io::Result<Ids> {
    let c = s.options.channels;
    let mut ids = Ids::default();
    if c.particles {
        static DESCRIPTOR: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
        // Rotation: a run with friction or spin logs ω and orientations (fields 11, 12).
        let rotation = matches!(crate::friction::Friction::of_scene(&s.scene), Ok(Some(_)));
        let with_rotation;
        let descriptor = if rotation {
            with_rotation = protobuf::particles_descriptor_set_with_rotation();
            &with_rotation
        } else {
            DESCRIPTOR.get_or_init(protobuf::particles_descriptor_set)
        };
        let sid = w.add_schema(protobuf::PARTICLES_SCHEMA_NAME, "protobuf", descriptor)?;
        ids.particles = Some(w.add_channel(sid, "/particles", "protobuf")?);
    }
    if c.energy {
        let sid = w.add_schema("thermodem.Energy", "jsonschema", ENERGY_SCHEMA.as_bytes())?;
        ids.energy = Some(w.add_channel(sid, "/energy", "json")?);
    }
    if c.scene {
        let (name, enc, data) = foxglove::scene_update_schema();
        let sid = w.add_schema(&name, &enc, &data)?;
        ids.scene = Some(w.add_channel(sid, "/scene", "protobuf")?);
    }
    w.write_metadata(&Metadata {
        name: "run".into(),
        metadata: run_metadata(&s.scene, &s.settings, &s.options, s.temperature_range),
    })?;
    write_scene_attachment(w, &s.scene)?;
    Ok(ids)
}

/// Encodes and writes every frame of `b`. `props` are the run's particle constants (for the
/// entropy), `entropy` a scratch buffer.
fn write_batch(
    w: &mut McapWriter,
    ids: Ids,
    scene: Option<&foxglove::SceneEncoder>,
    props: &Properties,
    b: &Batch,
    buf: &mut Vec<u8>,
    entropy: &mut Vec<f64>,
) -> std::io::Result<()> {
    for (k, h) in b.heads.iter().enumerate() {
        b.entropy(k, props, entropy);
        let header = |channel_id| MessageHeader {
            channel_id,
            sequence: h.sequence,
            log_time: h.log_time,
            publish_time: h.log_time,
        };
        let view = b.view(k, entropy);
        if let Some(id) = ids.particles {
            buf.clear();
            protobuf::encode_particles(&view, buf);
            w.write_message(&header(id), buf)?;
        }
        if let Some(id) = ids.energy {
            buf.clear();
            energy_json(h.step, h.time, &h.energy, buf);
            w.write_message(&header(id), buf)?;
        }
        if let (Some(id), Some(enc)) = (ids.scene, scene) {
            buf.clear();
            enc.encode(
                view.position,
                view.orientation,
                view.temperature,
                h.log_time,
                buf,
            );
            w.write_message(&header(id), buf)?;
        }
    }
    Ok(())
}

/// The open file and what encoding a batch needs: the writer thread's while the run steps,
/// the stepping thread's at its end.
pub(super) struct FileState {
    w: McapWriter,
    /// The first error of the compression done ahead while idle (`write_loop`), reported by
    /// the next write instead of that write's "an earlier write failed".
    ahead_error: Option<std::io::Error>,
    ids: Ids,
    scene: Option<foxglove::SceneEncoder>,
    props: Properties,
    buf: Vec<u8>,
    entropy: Vec<f64>,
}

impl FileState {
    fn write(&mut self, b: &Batch) -> std::io::Result<()> {
        if let Some(e) = self.ahead_error.take() {
            return Err(e);
        }
        write_batch(
            &mut self.w,
            self.ids,
            self.scene.as_ref(),
            &self.props,
            b,
            &mut self.buf,
            &mut self.entropy,
        )
    }

    /// Closes the file whatever `written` says (summary section, footer, flushed): a valid
    /// file with every frame written so far.
    fn close(&mut self, written: std::io::Result<()>) -> std::result::Result<(), String> {
        let closed = self.w.finish();
        written.and(closed).map_err(|e| chain(&e))
    }

    /// Writes `batches` and the closing `record`, then closes the file whatever happened: what
    /// the stepping thread does at the run's end, having taken the file over.
    pub(super) fn write_last<'a>(
        &mut self,
        batches: impl IntoIterator<Item = &'a Batch>,
        record: &Metadata,
    ) -> std::result::Result<(), String> {
        let written = batches
            .into_iter()
            .try_for_each(|b| self.write(b))
            .and_then(|()| self.w.write_metadata(record));
        self.close(written)
    }
}

/// The writer thread: writes the start records, then the batches handed over, until the
/// stepping thread takes the file over at the run's end (`handoff`). On an error it closes the
/// file (a valid file with every frame written so far) and reports the error.
pub(super) fn write_loop(
    mut w: McapWriter,
    start: Start,
    inbox: handoff::Receiver<Batch, FileState>,
) {
    let ids = match write_start(&mut w, &start) {
        Ok(ids) => ids,
        Err(e) => {
            let _ = w.finish();
            drop(w);
            return inbox.failed(chain(&e));
        }
    };
    let [t_lo, t_hi] = start.temperature_range;
    let file = FileState {
        w,
        ahead_error: None,
        ids,
        scene: ids
            .scene
            .map(|_| foxglove::SceneEncoder::new(start.scene.radii(), t_lo, t_hi)),
        props: Properties::from_scene(&start.scene),
        buf: Vec::new(),
        entropy: Vec::new(),
    };
    drop(start);
    inbox.start(file, Batch::default());
    // Between batches, compress what the open chunk holds, so that the chunk that closes the
    // file has little left to compress on the stepping thread's time (an error here is
    // reported by the next write).
    let ahead = |file: &mut FileState| {
        if let Err(e) = file.w.compress_pending(COMPRESS_AHEAD_BYTES) {
            file.ahead_error.get_or_insert(e);
        }
    };
    while let Some((mut b, mut state)) = inbox.next(ahead) {
        let file = state
            .as_mut()
            .expect("started above; only a take-over removes it");
        let written = file.write(&b);
        if let Err(e) = written {
            let msg = file.close(Err(e)).expect_err("an error stays an error");
            // The file is closed: nobody may write to it again.
            *state = None;
            drop(state);
            return inbox.failed(msg);
        }
        drop(state);
        b.clear();
        inbox.give_back(b);
    }
}
