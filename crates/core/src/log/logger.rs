//! [`McapLogger`], the [`Observer`] that streams a run to an MCAP file: it creates the file,
//! copies each frame into a batch on the stepping thread and hands batches to the capture
//! thread (`capture.rs`, through `handoff.rs`), and at the run's end writes the last frames and
//! the closing record itself.

use super::batch::{Batch, Head, BATCH_BYTES};
use super::capture::{write_loop, FileState, Start};
use super::errors::{chain, io_error};
use super::metadata::{error_record, summary_record};
use super::options::{default_temperature_range, log_time, Channels, LogOptions};
use super::{handoff, writer};
use crate::error::{Error, Result};
use crate::observe::{Frame, Observer, Summary};
use crate::scene::Scene;
use crate::settings::RunSettings;
use mcap::records::Metadata;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// Creates (or empties) the log file at `path` under an exclusive lock, held until the file
/// is closed: a second writer to the same path, in this process or another, fails here with
/// [`Error::Io`] naming the path, before it empties the first one's file.
pub(super) fn create_locked(path: &Path) -> Result<File> {
    let name = path.display().to_string();
    let file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| io_error(&name, e))?;
    // Devices (/dev/null, /dev/full) are neither locked nor truncated.
    if !file.metadata().map(|m| m.is_file()).unwrap_or(false) {
        return Ok(file);
    }
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            return Err(io_error(
                &name,
                "another run is writing this log (the file is locked): give each run its own \
                 log path",
            ))
        }
        Err(std::fs::TryLockError::Error(e)) => {
            return Err(io_error(&name, format!("cannot lock the log: {e}")))
        }
    }
    file.set_len(0).map_err(|e| io_error(&name, e))?;
    Ok(file)
}

/// An [`Observer`] that streams the run to an MCAP file.
///
/// [`McapLogger::create`] creates the file and writes and flushes its header, so an unwritable
/// path or a full disk is reported before stepping starts. Each frame is copied on the stepping
/// thread (only the quantities the chosen channels need) into a batch; a background thread
/// writes the `run` metadata and the scene attachment, then encodes, compresses and writes the
/// batches (`handoff.rs` says how they are handed over). Exactly two batches exist (one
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
        let file = create_locked(path_ref)?;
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
                file.write_last(pending.iter().chain(std::iter::once(&*last)), &record)
            })
            .map_err(|msg| io_error(&self.path, msg))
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
        let head = Head {
            step: f.step,
            time: f.time,
            log_time: log_time(f.time, self.time_scale),
            sequence: self.frames as u32,
            energy: f.energy,
        };
        if !self.batch.push(f, head, self.channels) {
            return Err(io_error(
                &self.path,
                "the particle count changed during the run",
            ));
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
            Ok(summary) => summary_record(summary, self.frames),
            Err(e) => error_record(e, self.frames, self.last),
        };
        self.close(record)
    }
}

impl Drop for McapLogger {
    fn drop(&mut self) {
        if !self.finished {
            let e = Error::Io {
                path: self.path.clone(),
                message: "the logger was dropped before the run finished".into(),
            };
            let record = error_record(&e, self.frames, self.last);
            let _ = self.close(record);
        }
    }
}
