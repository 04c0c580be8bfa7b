//! MCAP run logs (feature `mcap`): [`McapLogger`] records a run as it steps, [`read`] loads it
//! back, [`inspect`] summarises a file without decoding its messages. File layout:
//! `docs/LOG_FORMAT.md`.
//!
//! A file holds a header (library `thermodem <version>`), a `run` metadata record (everything
//! needed to reproduce the run), the scene's TOML as the attachment `scene.toml`, and per
//! recorded frame up to three messages:
//!
//! * `/particles` — `thermodem.Particles` (protobuf, packed arrays, [`protobuf`]);
//! * `/energy` — JSON with a jsonschema: kinetic, internal, total, relative_error;
//! * `/scene` — `foxglove.SceneUpdate`, one sphere per particle, hand-encoded ([`foxglove`]).
//!
//! At the end it holds a `summary` metadata record (the run's [`Summary`]) or, when the run
//! stopped on an error or an interrupt, an `error` record; either way the file is closed with
//! its summary section, so every frame written so far stays readable.
//!
//! Log time is simulation time × [`LogOptions::time_scale`] (default [`DEFAULT_TIME_SCALE`]
//! = 10⁵: the paper's 25 μs run plays back in 2.5 s), in integer nanoseconds.
//!
//! Memory stays bounded whatever the run's length: the stepping thread copies each frame's
//! values (only those the chosen channels need) into a batch of at most [`BATCH_BYTES`] or one
//! frame, handed over without a thread wake-up (`log/handoff.rs`); a background thread
//! encodes, compresses and writes the other batch, and at the run's end the stepping thread
//! writes the last frames and closes the file itself (through
//! `log/writer.rs`, thermodem's own MCAP writer: the `mcap` crate's spends ~0.45 μs on each
//! small message, a quarter of the paper's run for its 3003). Two batches of captured frames, one encoded
//! message, the open chunk's records (up to [`DEFAULT_CHUNK_SIZE`] and one small message) and
//! the compressed bytes of one chunk are all that is held: for N particles about 80 N bytes per
//! captured frame and 111 N per encoded `/scene` message, whose compressed form (a chunk of its
//! own) is held until it is written.

pub mod foxglove;
mod handoff;
pub mod protobuf;
mod read;
mod writer;

pub use read::{inspect, read, ChannelInfo, Inspection, RunLog};

use crate::error::{Error, Result};
use crate::run::{Energy, Frame, Observer, RunSettings, Summary};
use crate::scene::Scene;
use crate::state::Properties;
use mcap::records::{MessageHeader, Metadata};
use protobuf::FrameView;
use serde::Serialize;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// Default playback scale: 1 μs of simulation is 0.1 s of log time.
pub const DEFAULT_TIME_SCALE: f64 = 1e5;
/// Version of the file layout, recorded as `run.format`.
pub const FORMAT: &str = "thermodem-run/1";
/// Name of the scene attachment.
pub const SCENE_ATTACHMENT: &str = "scene.toml";
/// A batch of captured frames grows until it holds at least this many bytes (at most this
/// plus one frame) before the stepping thread waits for the writer thread to take it: with two
/// batches, the bound on what logging holds in memory. Batches are normally handed over much
/// smaller, whenever the writer is free (`log/handoff.rs`); this is the slack for a writer
/// that is late (a VM's idle core can take a millisecond to wake).
pub const BATCH_BYTES: usize = 64 * 1024;
/// Target uncompressed size of a zstd chunk [bytes]. Each chunk is compressed in one call when
/// it closes: 128 KiB compresses faster and smaller than 1 MiB (zstd fits its tables to the
/// input) and bounds the compression left for the end of a run.
pub const DEFAULT_CHUNK_SIZE: u64 = 128 * 1024;
/// The writer thread compresses the open chunk's records while it waits for frames once this
/// many have gathered (a zstd block each; fewer bytes would cost ratio for little).
const COMPRESS_AHEAD_BYTES: usize = 8 * 1024;

/// The JSON schema of `/energy` messages.
pub const ENERGY_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "thermodem.Energy",
  "description": "Energy totals of one recorded frame. SI units.",
  "type": "object",
  "properties": {
    "step": {"type": "integer", "minimum": 0, "description": "step index"},
    "time": {"type": "number", "description": "simulation time [s]"},
    "kinetic": {"type": "number", "description": "sum of p^2/2m [J]"},
    "internal": {"type": "number", "description": "sum of internal energies U [J]"},
    "total": {"type": "number", "description": "kinetic + internal [J]"},
    "relative_error": {"type": "number", "minimum": 0, "description": "|total - E0| / E0"}
  },
  "required": ["step", "time", "kinetic", "internal", "total", "relative_error"],
  "additionalProperties": false
}"#;

/// Which channels a log writes. Nothing is computed for a channel that is off.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Channels {
    /// `/particles`: every particle's state per frame.
    pub particles: bool,
    /// `/energy`: energy totals per frame.
    pub energy: bool,
    /// `/scene`: `foxglove.SceneUpdate` spheres per frame.
    pub scene: bool,
}

impl Default for Channels {
    fn default() -> Self {
        Channels::ALL
    }
}

impl Channels {
    /// Every channel.
    pub const ALL: Channels = Channels {
        particles: true,
        energy: true,
        scene: true,
    };
    /// The channel names, in file order.
    pub const NAMES: [&'static str; 3] = ["particles", "energy", "scene"];

    /// Parses channel names (`particles`, `energy`, `scene`, with or without the leading `/`).
    pub fn parse<S: AsRef<str>>(names: &[S]) -> Result<Channels> {
        let mut c = Channels {
            particles: false,
            energy: false,
            scene: false,
        };
        for name in names {
            match name.as_ref().trim_start_matches('/') {
                "particles" => c.particles = true,
                "energy" => c.energy = true,
                "scene" => c.scene = true,
                other => {
                    return Err(Error::invalid(
                        "log_channels",
                        format!("{other:?}"),
                        format!("unknown channel (known: {})", Channels::NAMES.join(", ")),
                    ))
                }
            }
        }
        Ok(c)
    }

    /// The names of the channels that are on.
    pub fn names(&self) -> Vec<&'static str> {
        let on = [self.particles, self.energy, self.scene];
        Channels::NAMES
            .iter()
            .zip(on)
            .filter(|(_, on)| *on)
            .map(|(n, _)| *n)
            .collect()
    }
}

/// How to log a run.
#[derive(Debug, Clone, PartialEq)]
pub struct LogOptions {
    /// Channels to write.
    pub channels: Channels,
    /// Log time [ns] = round(simulation time [s] × `time_scale` × 10⁹).
    pub time_scale: f64,
    /// Temperatures [K] mapped to the ends of the colour map; `None` picks
    /// [min T0, min T0 + ΔT], where ΔT = max over particles of ½|v0|²/c_p (at least 1 K) is the
    /// rise of a particle whose kinetic energy all turns to heat.
    pub temperature_range: Option<[f64; 2]>,
    /// zstd level (1 fastest … 19); 0 is zstd's default (3).
    pub compression_level: u32,
    /// Target uncompressed chunk size [bytes].
    pub chunk_size: u64,
}

impl Default for LogOptions {
    fn default() -> Self {
        LogOptions {
            channels: Channels::ALL,
            time_scale: DEFAULT_TIME_SCALE,
            temperature_range: None,
            compression_level: 1,
            chunk_size: DEFAULT_CHUNK_SIZE,
        }
    }
}

impl LogOptions {
    fn validate(&self) -> Result<()> {
        crate::error::require_positive("log time_scale", self.time_scale)?;
        if let Some([lo, hi]) = self.temperature_range {
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err(Error::invalid(
                    "log temperature_range",
                    format!("[{lo}, {hi}]"),
                    "must be finite with hi > lo",
                ));
            }
        }
        if self.compression_level > 19 {
            return Err(Error::invalid(
                "log compression_level",
                self.compression_level,
                "must be 0 (default) to 19",
            ));
        }
        if self.chunk_size == 0 {
            return Err(Error::invalid("log chunk_size", 0, "must be >= 1"));
        }
        Ok(())
    }
}

/// The default colour range of a scene (see [`LogOptions::temperature_range`]).
pub fn default_temperature_range(scene: &Scene) -> [f64; 2] {
    let mats = scene.materials();
    let t_lo = scene
        .temperatures()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let mut rise: f64 = 1.0;
    for i in 0..scene.len() {
        let cp = mats[scene.material_indices()[i] as usize].specific_heat;
        rise = rise.max(0.5 * scene.velocities()[i].norm_squared() / cp);
    }
    let t_lo = if t_lo.is_finite() { t_lo } else { 0.0 };
    [t_lo, t_lo + rise]
}

/// Per-frame scalars of a captured frame.
#[derive(Clone, Copy)]
struct Head {
    step: u64,
    time: f64,
    log_time: u64,
    sequence: u32,
    energy: Energy,
}

/// Frames captured on the stepping thread, as struct-of-arrays (frame-major): only what the
/// channels that are on need. The writer thread encodes them.
#[derive(Default)]
struct Batch {
    n: usize,
    heads: Vec<Head>,
    position: Vec<[f64; 3]>,
    velocity: Vec<[f64; 3]>,
    density: Vec<f64>,
    pressure: Vec<f64>,
    internal_energy: Vec<f64>,
    temperature: Vec<f64>,
}

impl Batch {
    fn clear(&mut self) {
        self.heads.clear();
        self.position.clear();
        self.velocity.clear();
        self.density.clear();
        self.pressure.clear();
        self.internal_energy.clear();
        self.temperature.clear();
    }

    /// Bytes held (length, not capacity).
    fn bytes(&self) -> usize {
        self.heads.len() * std::mem::size_of::<Head>()
            + 24 * (self.position.len() + self.velocity.len())
            + 8 * (self.density.len()
                + self.pressure.len()
                + self.internal_energy.len()
                + self.temperature.len())
    }

    /// Frame `k` of the batch; `entropy` is its entropies (empty when `/particles` is off).
    fn view<'a>(&'a self, k: usize, entropy: &'a [f64]) -> FrameView<'a> {
        fn part<T>(v: &[T], k: usize, n: usize) -> &[T] {
            if v.is_empty() {
                v
            } else {
                &v[k * n..(k + 1) * n]
            }
        }
        let n = self.n;
        FrameView {
            step: self.heads[k].step,
            time: self.heads[k].time,
            position: part(&self.position, k, n),
            velocity: part(&self.velocity, k, n),
            density: part(&self.density, k, n),
            pressure: part(&self.pressure, k, n),
            internal_energy: part(&self.internal_energy, k, n),
            temperature: part(&self.temperature, k, n),
            entropy,
        }
    }
}

type McapWriter = writer::Writer<BufWriter<File>>;

/// What the writer thread writes before the first frame.
struct Start {
    scene: Scene,
    settings: RunSettings,
    options: LogOptions,
    temperature_range: [f64; 2],
}

/// Appends the `/energy` message of a frame to `buf`: the JSON object
/// `{"step":…,"time":…,"kinetic":…,"internal":…,"total":…,"relative_error":…}`, byte for byte
/// what `serde_json` writes for a struct of these fields (numbers in its shortest round-trip
/// form, non-finite floats as `null`), without its per-field serializer calls.
fn energy_json(step: u64, time: f64, e: &Energy, buf: &mut Vec<u8>) {
    fn num(buf: &mut Vec<u8>, key: &[u8], v: f64) {
        buf.extend_from_slice(key);
        serde_json::to_writer(&mut *buf, &v).expect("writing to a Vec cannot fail");
    }
    buf.extend_from_slice(b"{\"step\":");
    serde_json::to_writer(&mut *buf, &step).expect("writing to a Vec cannot fail");
    num(buf, b",\"time\":", time);
    num(buf, b",\"kinetic\":", e.kinetic);
    num(buf, b",\"internal\":", e.internal);
    num(buf, b",\"total\":", e.total);
    num(buf, b",\"relative_error\":", e.relative_error);
    buf.push(b'}');
}

/// An [`Observer`] that streams the run to an MCAP file.
///
/// [`McapLogger::create`] creates the file and writes and flushes its header, so an unwritable
/// path or a full disk is reported before stepping starts. Each frame is copied on the stepping
/// thread (only the quantities the chosen channels need) into a batch; a background thread
/// writes the `run` metadata and the scene attachment, then encodes, compresses and writes the
/// batches (see [`Shared`] for how they are handed over). Exactly two batches exist (one
/// filling, one being written), each of at most [`BATCH_BYTES`] plus one frame, so memory stays
/// at about two captured frames plus one encoded message, whatever the run's length.
/// [`Observer::finish`] (called by [`crate::simulate`] with the outcome) writes the `summary`
/// or `error` record and closes the file; dropping an unfinished logger does the same with an
/// `error` record saying so.
pub struct McapLogger {
    path: String,
    channels: Channels,
    time_scale: f64,
    batch: Batch,
    handoff: handoff::Sender<Batch, FileState>,
    frames: u64,
    last: Option<(u64, f64)>,
    finished: bool,
}

fn io_error(path: &str, what: impl std::fmt::Display) -> Error {
    Error::Io {
        path: path.to_string(),
        message: what.to_string(),
    }
}

/// An error and its sources, e.g. "I/O error from writing…: No space left on device (os error 28)".
pub(crate) fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut src = e.source();
    while let Some(x) = src {
        let t = x.to_string();
        if !s.contains(&t) {
            s.push_str(": ");
            s.push_str(&t);
        }
        src = x.source();
    }
    s
}

/// Log time [ns] of simulation time `t` [s]: round(t × `time_scale` × 10⁹).
pub fn log_time(t: f64, time_scale: f64) -> u64 {
    (t * time_scale * 1e9).round().max(0.0) as u64
}

fn git_revision() -> Option<&'static str> {
    option_env!("THERMODEM_GIT_REVISION")
}

/// Serialises `v` as JSON text (the form of every metadata value).
fn js<T: Serialize + ?Sized>(v: &T) -> String {
    serde_json::to_string(v).expect("metadata values serialise")
}

impl McapLogger {
    /// Creates `path` and writes its header, for a run of `scene` with `settings`; the `run`
    /// metadata and the scene attachment follow from the writer thread.
    pub fn create(
        path: impl AsRef<Path>,
        scene: &Scene,
        settings: &RunSettings,
        options: &LogOptions,
    ) -> Result<McapLogger> {
        let path_ref = path.as_ref();
        let path = path_ref.display().to_string();
        options.validate()?;
        settings.validate()?;
        let file = File::create(path_ref).map_err(|e| io_error(&path, e))?;
        let level = i32::try_from(options.compression_level).expect("validated: at most 19");
        let mut w = writer::Writer::new(
            BufWriter::with_capacity(1 << 16, file),
            &format!("thermodem {}", crate::VERSION),
            Some(level),
            options.chunk_size,
        )
        .map_err(|e| io_error(&path, chain(&e)))?;
        // Push the header to the file: a full disk shows up here, before stepping.
        w.flush().map_err(|e| io_error(&path, chain(&e)))?;

        let start = Start {
            scene: scene.clone(),
            settings: settings.clone(),
            options: options.clone(),
            temperature_range: options
                .temperature_range
                .unwrap_or_else(|| default_temperature_range(scene)),
        };
        let (mut handoff, inbox) = handoff::pair();
        // The thread is not joined: the stepping thread closes the file itself (see
        // `handoff`), and the thread ends by itself at its next look.
        let worker = std::thread::Builder::new()
            .name("thermodem-mcap".into())
            .spawn(move || write_loop(w, start, inbox))
            .map_err(|e| io_error(&path, format!("cannot start the writer thread: {e}")))?;
        handoff.set_writer(worker.thread().clone());
        Ok(McapLogger {
            path,
            channels: options.channels,
            time_scale: options.time_scale,
            batch: Batch::default(),
            handoff,
            frames: 0,
            last: None,
            finished: false,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Frames logged so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Hands the current batch to the writer thread: now if `wait`, else only if the writer
    /// is free.
    fn hand_over(&mut self, wait: bool) -> Result<()> {
        match self.handoff.offer(&mut self.batch, wait) {
            Ok(_) => Ok(()),
            Err(msg) => Err(io_error(&self.path, msg)),
        }
    }

    /// Writes the last frames and `record` and closes the file (on this thread: see
    /// `handoff`).
    fn close(&mut self, record: Metadata) -> Result<()> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        self.handoff
            .close(&mut self.batch, |file, pending, last| {
                let written = pending
                    .iter()
                    .chain(std::iter::once(&*last))
                    .try_for_each(|b| file.write(b))
                    .and_then(|()| file.w.write_metadata(&record));
                file.close(written)
            })
            .map_err(|msg| io_error(&self.path, msg))
    }

    fn error_record(&self, e: &Error) -> Metadata {
        let mut m = BTreeMap::new();
        m.insert("kind".into(), js(&format!("{:?}", e.kind())));
        m.insert("message".into(), js(&e.to_string()));
        m.insert("frames_written".into(), js(&self.frames));
        if let Some((step, time)) = self.last {
            m.insert("last_step".into(), js(&step));
            m.insert("last_time".into(), js(&time));
        }
        if let Error::Interrupted { time, steps } = e {
            m.insert("time".into(), js(time));
            m.insert("steps".into(), js(steps));
        }
        Metadata {
            name: "error".into(),
            metadata: m,
        }
    }
}

impl Observer for McapLogger {
    fn frame(&mut self, f: &Frame<'_>) -> Result<()> {
        if self.finished {
            return Err(io_error(
                &self.path,
                "frame logged after the log was closed",
            ));
        }
        let n = f.state.len();
        let b = &mut self.batch;
        if b.heads.is_empty() {
            b.n = n;
        } else if b.n != n {
            return Err(io_error(
                &self.path,
                "the particle count changed during the run",
            ));
        }
        b.heads.push(Head {
            step: f.step,
            time: f.time,
            log_time: log_time(f.time, self.time_scale),
            sequence: self.frames as u32,
            energy: f.energy,
        });
        let c = self.channels;
        if c.particles || c.scene {
            b.position
                .extend(f.state.position.iter().map(|p| [p.x, p.y, p.z]));
            b.temperature.extend((0..n).map(|i| f.temperature(i)));
        }
        if c.particles {
            b.velocity.extend((0..n).map(|i| {
                let v = f.velocity(i);
                [v.x, v.y, v.z]
            }));
            b.density.extend((0..n).map(|i| f.density(i)));
            b.pressure.extend_from_slice(&f.eval.pressure);
            b.internal_energy
                .extend_from_slice(&f.state.internal_energy);
            // Entropy (a logarithm and the EOS's reference isentrope) is computed by the
            // writer thread from the density, as `Frame::entropy` computes it.
        }
        self.frames += 1;
        self.last = Some((f.step, f.time));
        if self.batch.bytes() >= BATCH_BYTES {
            self.hand_over(true)?;
        } else if self.handoff.hungry() {
            self.hand_over(false)?;
        }
        Ok(())
    }

    fn finish(&mut self, outcome: std::result::Result<&Summary, &Error>) -> Result<()> {
        let record = match outcome {
            Ok(summary) => {
                let mut m = BTreeMap::new();
                if let Value::Object(fields) = json!(summary) {
                    for (k, v) in fields {
                        m.insert(k, v.to_string());
                    }
                }
                m.insert("frames_written".into(), js(&self.frames));
                Metadata {
                    name: "summary".into(),
                    metadata: m,
                }
            }
            Err(e) => self.error_record(e),
        };
        self.close(record)
    }
}

impl Drop for McapLogger {
    fn drop(&mut self) {
        if !self.finished {
            let record = self.error_record(&Error::Io {
                path: self.path.clone(),
                message: "the logger was dropped before the run finished".into(),
            });
            let _ = self.close(record);
        }
    }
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
        let descriptor = DESCRIPTOR.get_or_init(protobuf::particles_descriptor_set);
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
    // The scene's TOML, streamed: `Scene::to_toml_string` builds a document tree of a few KB
    // per particle, too much for 10⁶ particles.
    let head = scene_toml_head(&s.scene);
    let len = {
        let mut count = CountingSink(0);
        write_scene_toml_with(&s.scene, &head, &mut count).expect("counting cannot fail");
        count.0
    };
    w.start_attachment(
        len,
        mcap::records::AttachmentHeader {
            log_time: 0,
            create_time: 0,
            name: SCENE_ATTACHMENT.into(),
            media_type: "application/toml".into(),
        },
    )?;
    {
        let mut sink = AttachmentSink {
            w: &mut *w,
            buf: Vec::with_capacity(1 << 16),
            err: None,
        };
        let r = write_scene_toml_with(&s.scene, &head, &mut sink).and_then(|()| sink.flush_buf());
        if let Some(e) = sink.err.take() {
            return Err(e);
        }
        r?;
    }
    w.finish_attachment()?;
    Ok(ids)
}

/// Counts bytes.
struct CountingSink(u64);
impl std::io::Write for CountingSink {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0 += b.len() as u64;
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Buffers bytes into an open attachment.
struct AttachmentSink<'a> {
    w: &'a mut McapWriter,
    buf: Vec<u8>,
    err: Option<std::io::Error>,
}
impl AttachmentSink<'_> {
    fn flush_buf(&mut self) -> std::io::Result<()> {
        if self.buf.is_empty() {
            return Ok(());
        }
        let r = self.w.put_attachment_bytes(&self.buf);
        self.buf.clear();
        r.map_err(|e| {
            let msg = chain(&e);
            self.err = Some(e);
            std::io::Error::other(msg)
        })
    }
}
impl std::io::Write for AttachmentSink<'_> {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.buf.extend_from_slice(b);
        if self.buf.len() >= 1 << 16 {
            self.flush_buf()?;
        }
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.flush_buf()
    }
}

/// The whole scene TOML, as the attachment holds it.
#[cfg(test)]
fn write_scene_toml(scene: &Scene, out: &mut dyn std::io::Write) -> std::io::Result<()> {
    write_scene_toml_with(scene, &scene_toml_head(scene), out)
}

/// The part of the scene TOML before the particles (settings, materials, walls), through
/// [`Scene::to_toml_string`] of the scene without its particles.
fn scene_toml_head(scene: &Scene) -> String {
    let mut head = scene.clone();
    head.position.clear();
    head.velocity.clear();
    head.radius.clear();
    head.material.clear();
    head.temperature.clear();
    let text = head.to_toml_string();
    let mut out = String::with_capacity(text.len());
    for line in text.lines().filter(|l| l.trim() != "particles = []") {
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// Writes `scene` as TOML that [`Scene::from_toml_str`] reads back to an equal scene: `head`
/// (from [`scene_toml_head`], built once although the attachment is written twice, to count
/// its bytes and into the file), then one `[[particles]]` table per particle, streamed
/// (floats in Rust's shortest round-trip form).
fn write_scene_toml_with(
    scene: &Scene,
    head: &str,
    out: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    out.write_all(head.as_bytes())?;
    let names: Vec<String> = scene.materials().iter().map(|m| js(&m.name)).collect();
    let v3 = |v: &nalgebra::Vector3<f64>| format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z);
    for i in 0..scene.len() {
        write!(
            out,
            "\n[[particles]]\nposition = {}\nvelocity = {}\nradius = {:?}\nmaterial = {}\ntemperature = {:?}\n",
            v3(&scene.position[i]),
            v3(&scene.velocity[i]),
            scene.radius[i],
            names[scene.material[i] as usize],
            scene.temperature[i],
        )?;
    }
    Ok(())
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
        entropy.clear();
        if !b.density.is_empty() {
            // As `Frame::entropy` does: from the recorded density, so the values match.
            let n = b.n;
            let (rho, u) = (
                &b.density[k * n..(k + 1) * n],
                &b.internal_energy[k * n..(k + 1) * n],
            );
            entropy.extend((0..n).map(|i| props.entropy(i, props.mass[i] / rho[i], u[i])));
        }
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
            enc.encode(view.position, view.temperature, h.log_time, buf);
            w.write_message(&header(id), buf)?;
        }
    }
    Ok(())
}

/// The open file and what encoding a batch needs: the writer thread's while the run steps,
/// the stepping thread's at its end.
struct FileState {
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
}

/// The writer thread: writes the start records, then the batches handed over, until the
/// stepping thread takes the file over at the run's end (`handoff`). On an error it closes the
/// file (a valid file with every frame written so far) and reports the error.
fn write_loop(mut w: McapWriter, start: Start, inbox: handoff::Receiver<Batch, FileState>) {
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

/// The `run` metadata: settings, materials, particles, walls, versions. Every value is JSON.
fn run_metadata(
    scene: &Scene,
    settings: &RunSettings,
    options: &LogOptions,
    [t_lo, t_hi]: [f64; 2],
) -> BTreeMap<String, String> {
    let dt = settings.step_size(scene);
    let n = scene.len();
    let mut m = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        m.insert(k.to_string(), v);
    };
    put("format", js(FORMAT));
    put("version", js(crate::VERSION));
    put("git_revision", js(&git_revision()));
    put("stepper", js(&settings.stepper));
    put("dt", js(&dt));
    put(
        "dt_source",
        js(if settings.dt.is_some() {
            "settings"
        } else {
            "auto"
        }),
    );
    put("t_end", js(&settings.t_end));
    put("record_every", js(&settings.record_every));
    put("record_interval", js(&(settings.record_every as f64 * dt)));
    put("energy_tolerance", js(&settings.energy_tolerance));
    put("settings", js(settings));
    put("time_scale", js(&options.time_scale));
    put("log_time", js("round(time [s] * time_scale * 1e9) ns"));
    put("channels", js(&options.channels.names()));
    put("colour_map", js(foxglove::COLOUR_MAP));
    put("temperature_range", js(&[t_lo, t_hi]));
    put("particle_count", js(&n));
    put("materials", js(scene.materials()));
    #[derive(Serialize)]
    struct ParticleParameters<'a> {
        radius: &'a [f64],
        mass: Vec<f64>,
        material: &'a [u32],
        reference_temperature: &'a [f64],
    }
    put(
        "particles",
        js(&ParticleParameters {
            radius: scene.radii(),
            mass: (0..n).map(|i| scene.mass(i)).collect(),
            material: scene.material_indices(),
            reference_temperature: scene.temperatures(),
        }),
    );
    put(
        "walls",
        js(&scene
            .walls()
            .iter()
            .map(|w| {
                json!({"point": [w.point.x, w.point.y, w.point.z],
                            "normal": [w.normal.x, w.normal.y, w.normal.z]})
            })
            .collect::<Vec<_>>()),
    );
    put("allow_initial_overlap", js(&scene.allow_initial_overlap));
    put("scene_attachment", js(SCENE_ATTACHMENT));
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channels_parse_and_name() {
        let c = Channels::parse(&["/energy", "scene"]).unwrap();
        assert_eq!(
            c,
            Channels {
                particles: false,
                energy: true,
                scene: true
            }
        );
        assert_eq!(c.names(), vec!["energy", "scene"]);
        let e = Channels::parse(&["pressure"]).unwrap_err().to_string();
        assert!(
            e.contains("\"pressure\"") && e.contains("particles, energy, scene"),
            "{e}"
        );
    }

    #[test]
    fn default_time_scale_plays_the_paper_in_seconds() {
        let playback = Scene::paper().run.t_end * DEFAULT_TIME_SCALE;
        assert!((1.0..=10.0).contains(&playback), "{playback} s");
    }

    #[test]
    fn default_colour_range_spans_the_papers_heating() {
        let [lo, hi] = default_temperature_range(&Scene::paper());
        assert_eq!(lo, crate::scene::DEFAULT_TEMPERATURE);
        // ½ v² / c_p = 250² / (2 · 448) K: the paper's peak rise.
        assert!((hi - lo - 250.0f64.powi(2) / 896.0).abs() < 1e-9);
    }

    #[test]
    fn streamed_scene_toml_reads_back_equal() {
        let mut s = Scene::paper();
        s.add_wall([0.0, 0.0, -1.0], [0.0, 0.5, 2.0]).unwrap();
        let mut odd = crate::Material::steel_4340();
        odd.name = "my \"odd\" steel\\1".into();
        odd.density = 1.0 / 3.0;
        s.add_particle(
            [1e-9, -0.0, 1e20],
            [1.0 / 7.0, 0.0, -3.5e-300],
            0.1,
            &odd,
            301.0,
        )
        .unwrap();
        s.allow_initial_overlap = true;
        s.run.dt = None;
        let mut out = Vec::new();
        write_scene_toml(&s, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(Scene::from_toml_str(&text).unwrap(), s, "{text}");
    }

    #[test]
    fn energy_json_is_serde_jsons_encoding() {
        #[derive(Serialize)]
        struct EnergyMessage {
            step: u64,
            time: f64,
            kinetic: f64,
            internal: f64,
            total: f64,
            relative_error: f64,
        }
        let values = [
            0.0,
            -0.0,
            1.0,
            1e-9,
            2.5e-5,
            1.0 / 3.0,
            -7.25e300,
            f64::MIN_POSITIVE,
            5e-324,
            1e21,
            123456789.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for (k, &x) in values.iter().enumerate() {
            let y = values[(k + 3) % values.len()];
            let e = Energy {
                kinetic: x,
                internal: y,
                total: x + y,
                relative_error: y.abs(),
            };
            for step in [0, 1, 25_000, u64::MAX] {
                let mut got = vec![b'#'];
                energy_json(step, x, &e, &mut got);
                let want = serde_json::to_vec(&EnergyMessage {
                    step,
                    time: x,
                    kinetic: e.kinetic,
                    internal: e.internal,
                    total: e.total,
                    relative_error: e.relative_error,
                })
                .unwrap();
                assert_eq!(&got[1..], &want[..], "{}", String::from_utf8_lossy(&got));
            }
        }
    }

    #[test]
    fn bad_options_are_named() {
        let o = LogOptions {
            time_scale: 0.0,
            ..LogOptions::default()
        };
        assert!(o.validate().unwrap_err().to_string().contains("time_scale"));
        let o = LogOptions {
            temperature_range: Some([300.0, 300.0]),
            ..LogOptions::default()
        };
        assert!(o
            .validate()
            .unwrap_err()
            .to_string()
            .contains("temperature_range"));
    }
}
