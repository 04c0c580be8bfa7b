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
//! At the end it holds a `summary` metadata record (the run's [`Summary`](crate::Summary)) or, when the run
//! stopped on an error or an interrupt, an `error` record; either way the file is closed with
//! its summary section, so every frame written so far stays readable.
//!
//! Log time is simulation time × [`LogOptions::time_scale`] (default [`DEFAULT_TIME_SCALE`]
//! = 10⁵: the paper's 25 μs run plays back in 2.5 s), in integer nanoseconds.
//!
//! Memory stays bounded whatever the run's length: the stepping thread copies each frame's
//! values (only those the chosen channels need) into a batch of at most [`BATCH_BYTES`] or one
//! frame, handed over without a thread wake-up (`handoff.rs`); a background thread encodes,
//! compresses and writes the other batch, and at the run's end the stepping thread writes the
//! last frames and closes the file itself, through `writer/`, thermodem's own MCAP writer (the
//! `mcap` crate's spends ~0.45 μs on each small message, a quarter of the paper's run for its
//! 3003). Two batches of captured frames (about 80 N bytes per frame for N particles), one
//! encoded message (111 N bytes for `/scene`, the largest), the open chunk's records (up to
//! [`DEFAULT_CHUNK_SIZE`] plus one message) and one chunk's compressed bytes are all that is
//! held.
//!
//! The files, each one idea: `options` (what to log), `logger` ([`McapLogger`],
//! the stepping thread's side), `batch` (captured frames), `handoff` (passing batches between
//! the threads), `capture` (the thread that encodes and writes them), `metadata` (the `run`,
//! `summary` and `error` records), `attachment` (the scene's TOML), the channel encoders
//! [`protobuf`] (`/particles`), `energy` (`/energy`) and [`foxglove`] (`/scene`), `writer/`
//! (MCAP records, chunks, summary section), `parse` (the bounded, CRC-checking record scan
//! that reads files back), `read` ([`read`]), `inspect` ([`inspect`]) and `recover`
//! ([`recover`]: a log cut short rewritten as a closed one).

mod attachment;
mod batch;
mod capture;
mod energy;
mod errors;
pub mod foxglove;
#[cfg(test)]
mod fuzz_tests;
mod handoff;
mod inspect;
mod logger;
mod metadata;
mod options;
mod parse;
pub mod protobuf;
mod read;
mod recover;
// Rotation in the log.
#[cfg(test)]
mod rotation_tests;
mod writer;

pub use attachment::SCENE_ATTACHMENT;
pub use batch::BATCH_BYTES;
pub use energy::ENERGY_SCHEMA;
pub(crate) use errors::chain;
pub use inspect::{inspect, ChannelInfo, Inspection};
pub use logger::McapLogger;
pub use metadata::FORMAT;
pub use options::{
    default_temperature_range, log_time, Channels, LogOptions, DEFAULT_CHUNK_SIZE,
    DEFAULT_TIME_SCALE,
};
pub use read::{read, RunLog, Truncation};
pub use recover::{recover, Recovery};
