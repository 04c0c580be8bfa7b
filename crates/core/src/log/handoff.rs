//! The hand-off of captured frames from the stepping thread to the log's writer thread.
//!
//! Two batches exist: the stepping thread fills one while the writer writes the other, so
//! memory is bounded by two batches whatever the run's length. What this module is about is
//! keeping thread wake-ups off the stepping thread's path. On the development VM waking a
//! sleeping thread costs the waker ~25 μs and the sleeper ~50–100 μs before it runs again;
//! the paper's run (5 ms, 1001 frames) handed over a batch every ~0.4 ms through a channel
//! and paid ~0.4 ms of wake-ups, and as much again at the end of the run. So:
//!
//! * The writer looks for a batch on its own timer ([`POLL_MIN`], backing off to
//!   [`POLL_MAX`] while none comes, then sleeping until woken after [`IDLE_POLLS`] empty
//!   looks). Its timer costs the stepping thread nothing.
//! * When the writer has the second batch free it says so ([`Sender::hungry`], one relaxed
//!   atomic load per frame), and the stepping thread hands its batch over at the next frame:
//!   a swap under an uncontended mutex, no system call. Batches therefore stay small (what
//!   arrives between two looks) and the writer keeps up.
//! * The stepping thread wakes the writer only when it must wait for it: a batch full at
//!   [`super::BATCH_BYTES`] (or one frame) before the writer took the last one, the run's end,
//!   or a writer that went to sleep after a long idle spell. Waiting spins for up to
//!   [`SPIN`] (yielding, so a writer that shares the core still runs) before sleeping, because
//!   the wait is normally shorter than a sleeper's wake-up.
//! * At the end the stepping thread does not wake the writer and wait for it (two wake-ups,
//!   ~0.2 ms): it waits only for a batch the writer is in the middle of, then takes the
//!   writer's state (the open file, behind a mutex the writer holds only while it writes a
//!   batch or compresses ahead) and writes the last batches and the closing records itself. The writer thread
//!   finds the state gone at its next look and ends on its own; nobody joins it.

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::Thread;
use std::time::{Duration, Instant};

/// The writer looks for a batch this often while frames are coming…
pub(super) const POLL_MIN: Duration = Duration::from_micros(200);
/// …backing off by doubling up to this interval while none come…
pub(super) const POLL_MAX: Duration = Duration::from_micros(3200);
/// …and after this many empty looks at the longest interval it sleeps until woken.
pub(super) const IDLE_POLLS: u32 = 10;
/// The error of a hand-off after the end.
const CLOSED: &str = "the log is already closed";
/// The stepping thread spins this long for the writer before it sleeps.
pub(super) const SPIN: Duration = Duration::from_millis(2);

/// Where the second batch is: the stepping thread holds the first.
enum Other<B> {
    /// Written and cleared: the stepping thread may hand its batch over and take this one.
    Empty(B),
    /// Handed over, not yet taken by the writer.
    Full(B),
    /// Being written (or, before the writer's start records are out, not yet made; or taken
    /// back by the stepping thread at the end).
    Writing,
}

struct Exchange<B> {
    other: Other<B>,
    /// The stepping thread has taken the writer's state over: the writer thread ends.
    taken_over: bool,
    /// The stepping thread sleeps on [`Shared::changed`].
    waiting: bool,
    /// The writer thread's error, once it has stopped on one (an I/O error or a panic).
    stopped: Option<String>,
}

struct Shared<B, S> {
    exchange: Mutex<Exchange<B>>,
    /// The writer's state: `None` until its start records are out.
    state: Mutex<Option<S>>,
    /// Signalled when the second batch comes back or the writer stops, if someone sleeps.
    changed: Condvar,
    /// Bumped on every such change: what a spinning stepping thread watches.
    epoch: AtomicU64,
    /// The second batch is empty: the next frame hands its batch over.
    hungry: AtomicBool,
    /// The writer is between looks (timer) or asleep; `asleep` only when no timer runs.
    parked: AtomicBool,
    asleep: AtomicBool,
}

impl<B, S> Shared<B, S> {
    /// Every update of the exchange is a single assignment, so a panic elsewhere cannot leave
    /// it inconsistent: a poisoned lock is taken as is.
    fn lock(&self) -> MutexGuard<'_, Exchange<B>> {
        self.exchange.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Publishes a change made under `x` to a spinning or sleeping stepping thread.
    fn changed(&self, x: &mut Exchange<B>) {
        self.epoch.fetch_add(1, Ordering::SeqCst);
        if std::mem::take(&mut x.waiting) {
            self.changed.notify_one();
        }
    }
}

/// The stepping thread's end.
pub(super) struct Sender<B, S> {
    shared: Arc<Shared<B, S>>,
    writer: Option<Thread>,
}

/// The writer thread's end. Dropping it before the stepping thread took over (an error, a
/// panic) marks the writer stopped, so the stepping thread never waits for it in vain.
pub(super) struct Receiver<B, S> {
    shared: Arc<Shared<B, S>>,
    /// Empty looks since the last batch (a `Cell`: the state guard [`Receiver::next`] returns
    /// borrows the receiver).
    idle_polls: Cell<u32>,
}

/// A connected pair. The writer's [`Receiver::start`] installs its state and makes the second
/// batch available.
pub(super) fn pair<B, S>() -> (Sender<B, S>, Receiver<B, S>) {
    let shared = Arc::new(Shared {
        exchange: Mutex::new(Exchange {
            other: Other::Writing,
            taken_over: false,
            waiting: false,
            stopped: None,
        }),
        state: Mutex::new(None),
        changed: Condvar::new(),
        epoch: AtomicU64::new(0),
        hungry: AtomicBool::new(false),
        parked: AtomicBool::new(false),
        asleep: AtomicBool::new(false),
    });
    (
        Sender {
            shared: Arc::clone(&shared),
            writer: None,
        },
        Receiver {
            shared,
            idle_polls: Cell::new(0),
        },
    )
}

impl<B, S> Sender<B, S> {
    /// The writer thread, to wake it.
    pub(super) fn set_writer(&mut self, writer: Thread) {
        self.writer = Some(writer);
    }

    /// The second batch is free: hand the current one over now.
    pub(super) fn hungry(&self) -> bool {
        self.shared.hungry.load(Ordering::Relaxed)
    }

    fn wake(&self) {
        if let Some(t) = &self.writer {
            t.unpark();
        }
    }

    /// Waits until `ready` holds for the exchange or the writer has stopped: spinning for up
    /// to [`SPIN`], then asleep.
    fn wait_until(&self, ready: impl Fn(&Exchange<B>) -> bool) -> MutexGuard<'_, Exchange<B>> {
        let shared = &*self.shared;
        let deadline = Instant::now() + SPIN;
        let mut woken = false;
        loop {
            let seen = shared.epoch.load(Ordering::SeqCst);
            let mut x = shared.lock();
            if ready(&x) || x.stopped.is_some() || x.taken_over {
                return x;
            }
            if Instant::now() < deadline {
                drop(x);
                // A writer between timed looks would otherwise take up to a look's interval.
                if !woken && shared.parked.load(Ordering::SeqCst) {
                    self.wake();
                    woken = true;
                }
                for k in 0..64u32 {
                    if shared.epoch.load(Ordering::SeqCst) != seen {
                        break;
                    }
                    if k % 16 == 15 {
                        std::thread::yield_now();
                    } else {
                        std::hint::spin_loop();
                    }
                }
            } else {
                x.waiting = true;
                self.wake();
                drop(shared.changed.wait(x).unwrap_or_else(|e| e.into_inner()));
            }
        }
    }

    /// Swaps `batch` with the second batch if that one is free; with `wait`, waits until it
    /// is. Returns whether the batch was handed over, or the writer's error if it stopped.
    pub(super) fn offer(&mut self, batch: &mut B, wait: bool) -> Result<bool, String> {
        let shared = Arc::clone(&self.shared);
        let mut x = if wait {
            self.wait_until(|x| matches!(x.other, Other::Empty(_)))
        } else {
            shared.lock()
        };
        if let Some(e) = &x.stopped {
            return Err(e.clone());
        }
        if x.taken_over {
            return Err(CLOSED.into());
        }
        if !matches!(x.other, Other::Empty(_)) {
            return Ok(false);
        }
        let Other::Empty(next) = std::mem::replace(&mut x.other, Other::Writing) else {
            unreachable!("checked above")
        };
        x.other = Other::Full(std::mem::replace(batch, next));
        shared.hungry.store(false, Ordering::SeqCst);
        drop(x);
        // A writer in a timed look finds the batch by itself; one asleep needs waking.
        if shared.asleep.swap(false, Ordering::SeqCst) {
            self.wake();
        }
        Ok(true)
    }

    /// The end of the run: waits for a batch the writer is writing, takes the writer's state
    /// over and calls `finish` with it, a batch handed over but not yet taken (if any) and the
    /// current `batch`. The writer thread ends by itself. Returns `finish`'s outcome, or the
    /// writer's error if it had stopped.
    pub(super) fn close(
        &mut self,
        batch: &mut B,
        finish: impl FnOnce(&mut S, Option<B>, &mut B) -> Result<(), String>,
    ) -> Result<(), String> {
        let shared = Arc::clone(&self.shared);
        let mut x = self.wait_until(|x| !matches!(x.other, Other::Writing));
        if let Some(e) = &x.stopped {
            return Err(e.clone());
        }
        if x.taken_over {
            return Err(CLOSED.into());
        }
        x.taken_over = true;
        let pending = match std::mem::replace(&mut x.other, Other::Writing) {
            Other::Full(b) => Some(b),
            _ => None,
        };
        drop(x);
        // The writer holds the state while `other` is `Writing` and for its short idle work
        // (`next`); with `taken_over` set it takes it no more.
        let mut state = shared.state.lock().unwrap_or_else(|e| e.into_inner());
        let outcome = match state.as_mut() {
            Some(s) => finish(s, pending, batch),
            None => Err("the log writer stopped unexpectedly".into()),
        };
        // The file closes here.
        *state = None;
        drop(state);
        // A writer asleep would never look again.
        if shared.asleep.swap(false, Ordering::SeqCst) {
            self.wake();
        }
        outcome
    }
}

impl<B, S> Receiver<B, S> {
    /// Installs the writer's state (its start records written) and makes the second batch
    /// available.
    pub(super) fn start(&self, state: S, second: B) {
        *self.shared.state.lock().unwrap_or_else(|e| e.into_inner()) = Some(state);
        self.give_back(second);
    }

    /// Makes a written (cleared) batch available to the stepping thread.
    pub(super) fn give_back(&self, b: B) {
        let mut x = self.shared.lock();
        x.other = Other::Empty(b);
        self.shared.hungry.store(true, Ordering::SeqCst);
        self.shared.changed(&mut x);
    }

    /// Whether [`Receiver::take`] would find a batch or the take-over.
    fn has_work(&self) -> bool {
        let x = self.shared.lock();
        x.taken_over || matches!(x.other, Other::Full(_))
    }

    /// A batch handed over, `Some(None)` for none yet, `None` once the stepping thread has
    /// taken over.
    fn take(&self) -> Option<Option<B>> {
        let mut x = self.shared.lock();
        if x.taken_over {
            return None;
        }
        if matches!(x.other, Other::Full(_)) {
            let Other::Full(b) = std::mem::replace(&mut x.other, Other::Writing) else {
                unreachable!("checked above")
            };
            return Some(Some(b));
        }
        Some(None)
    }

    /// The next batch, with the writer's state to write it; `None` once the stepping thread
    /// has taken over (the writer thread should end). Looks on a timer while frames come,
    /// backing off while none do, then sleeps until woken. The first time a look finds
    /// nothing, `idle` runs on the state (work that can be done ahead of need).
    #[allow(clippy::type_complexity)]
    pub(super) fn next(
        &self,
        mut idle: impl FnMut(&mut S),
    ) -> Option<(B, MutexGuard<'_, Option<S>>)> {
        // 200 μs, 400 μs, … 3.2 ms, then IDLE_POLLS more looks at 3.2 ms.
        const BACK_OFF: u32 = POLL_MAX.as_micros().ilog2() - POLL_MIN.as_micros().ilog2();
        let shared = &*self.shared;
        let lock_state = || shared.state.lock().unwrap_or_else(|e| e.into_inner());
        let mut idle_done = false;
        loop {
            match self.take() {
                None => return None,
                Some(Some(b)) => {
                    self.idle_polls.set(0);
                    return Some((b, lock_state()));
                }
                Some(None) => {}
            }
            if !idle_done {
                idle_done = true;
                if let Some(s) = lock_state().as_mut() {
                    idle(s);
                }
                continue;
            }
            shared.parked.store(true, Ordering::SeqCst);
            let idle = self.idle_polls.get();
            if idle >= BACK_OFF + IDLE_POLLS {
                shared.asleep.store(true, Ordering::SeqCst);
                #[cfg(test)]
                tests::pause_before_sleep();
                // A batch handed over before `asleep` was set would wait for a wake-up that
                // never comes: look once more (without taking it: the top of the loop does).
                if self.has_work() {
                    shared.asleep.store(false, Ordering::SeqCst);
                    shared.parked.store(false, Ordering::SeqCst);
                    self.idle_polls.set(0);
                    continue;
                }
                std::thread::park();
                shared.asleep.store(false, Ordering::SeqCst);
            } else {
                std::thread::park_timeout(POLL_MIN * (1 << idle.min(BACK_OFF)));
                self.idle_polls.set(idle + 1);
            }
            shared.parked.store(false, Ordering::SeqCst);
        }
    }

    /// The writer stopped on `error` (after closing the file as far as it could): the
    /// stepping thread reports it.
    pub(super) fn failed(&self, error: String) {
        let mut x = self.shared.lock();
        x.stopped = Some(error);
        self.shared.hungry.store(true, Ordering::SeqCst);
        self.shared.changed(&mut x);
    }
}

impl<B, S> Drop for Receiver<B, S> {
    fn drop(&mut self) {
        let mut x = self.shared.lock();
        if x.stopped.is_none() && !x.taken_over {
            x.stopped = Some("the log writer stopped unexpectedly".into());
            self.shared.hungry.store(true, Ordering::SeqCst);
            self.shared.changed(&mut x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;

    /// Test hook: how long the writer pauses between marking itself asleep and its last look
    /// [μs], to widen that window.
    static PAUSE_BEFORE_SLEEP_US: AtomicU64 = AtomicU64::new(0);

    pub(super) fn pause_before_sleep() {
        let us = PAUSE_BEFORE_SLEEP_US.load(Ordering::SeqCst);
        if us > 0 {
            std::thread::sleep(Duration::from_micros(us));
        }
    }

    /// A batch handed over while the writer is going to sleep (after it marked itself asleep,
    /// before its last look) is written, not dropped; the run does not hang (found in review:
    /// the last look took the batch and threw it away).
    #[test]
    fn a_batch_handed_over_as_the_writer_falls_asleep_is_written() {
        PAUSE_BEFORE_SLEEP_US.store(30_000, Ordering::SeqCst);
        let (mut tx, rx) = pair::<Vec<u32>, Seen>();
        let shared = Arc::clone(&tx.shared);
        let w = std::thread::spawn(move || writer(rx, Duration::ZERO));
        tx.set_writer(w.thread().clone());
        // The writer backs off (200 μs … 3.2 ms, ~35 ms in all), then marks itself asleep.
        while !shared.asleep.load(Ordering::SeqCst) {
            std::thread::sleep(Duration::from_micros(200));
        }
        let mut batch = vec![1, 2, 3];
        assert!(tx.offer(&mut batch, false).unwrap());
        // Let the writer finish its pause and its last look before the end comes.
        std::thread::sleep(Duration::from_millis(60));
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut seen = Vec::new();
            let mut last = vec![4];
            let r = tx.close(&mut last, |state, pending, last| {
                state.extend(pending.unwrap_or_default());
                state.append(last);
                seen = std::mem::take(state);
                Ok(())
            });
            let _ = done_tx.send((r, seen));
        });
        let (r, seen) = done_rx
            .recv_timeout(Duration::from_secs(5))
            .expect("close hung: the handed-over batch was dropped");
        PAUSE_BEFORE_SLEEP_US.store(0, Ordering::SeqCst);
        assert_eq!(r, Ok(()));
        assert_eq!(seen, vec![1, 2, 3, 4]);
        w.join().unwrap();
    }

    /// After the end, the hand-off says so instead of waiting.
    #[test]
    fn a_second_close_is_an_error_not_a_wait() {
        let (mut tx, rx) = pair::<Vec<u32>, Seen>();
        let w = std::thread::spawn(move || writer(rx, Duration::ZERO));
        tx.set_writer(w.thread().clone());
        let mut batch = vec![1];
        assert_eq!(tx.close(&mut batch, |_, _, _| Ok(())), Ok(()));
        assert_eq!(
            tx.close(&mut batch, |_, _, _| Ok(())),
            Err(CLOSED.to_string())
        );
        assert_eq!(tx.offer(&mut batch, true), Err(CLOSED.to_string()));
        w.join().unwrap();
    }

    /// The writer's state in the tests: what it has written.
    type Seen = Vec<u32>;

    fn writer(rx: Receiver<Vec<u32>, Seen>, pause: Duration) {
        rx.start(Vec::new(), Vec::new());
        while let Some((mut b, mut state)) = rx.next(|_| ()) {
            state.as_mut().unwrap().extend_from_slice(&b);
            std::thread::sleep(pause);
            drop(state);
            b.clear();
            rx.give_back(b);
        }
    }

    /// Many batches through the pair, the writer slower or faster than the stepping thread:
    /// every value arrives once and in order, the last ones through `close`.
    #[test]
    fn every_batch_arrives_in_order() {
        for pause_us in [0u64, 30, 300] {
            let (mut tx, rx) = pair::<Vec<u32>, Seen>();
            let w = std::thread::spawn(move || writer(rx, Duration::from_micros(pause_us)));
            tx.set_writer(w.thread().clone());
            let mut batch = Vec::new();
            for k in 0..5000u32 {
                batch.push(k);
                if batch.len() >= 64 {
                    assert!(tx.offer(&mut batch, true).unwrap());
                } else if tx.hungry() {
                    tx.offer(&mut batch, false).unwrap();
                }
            }
            let mut seen = Vec::new();
            tx.close(&mut batch, |state, pending, last| {
                state.extend(pending.unwrap_or_default());
                state.append(last);
                seen = std::mem::take(state);
                Ok(())
            })
            .unwrap();
            // The writer thread ends by itself once taken over.
            w.join().unwrap();
            assert_eq!(seen, (0..5000).collect::<Vec<_>>(), "pause {pause_us} us");
        }
    }

    /// A writer that fails or panics is reported, never waited for forever.
    #[test]
    fn a_stopped_writer_is_reported() {
        let (mut tx, rx) = pair::<Vec<u32>, Seen>();
        let w = std::thread::spawn(move || {
            rx.start(Vec::new(), Vec::new());
            rx.failed("disk full".into());
        });
        tx.set_writer(w.thread().clone());
        w.join().unwrap();
        let mut batch = vec![1];
        assert_eq!(tx.offer(&mut batch, true), Err("disk full".into()));

        let (mut tx, rx) = pair::<Vec<u32>, Seen>();
        let w = std::thread::spawn(move || {
            let _rx = rx;
            panic!("writer panics (expected in this test)");
        });
        tx.set_writer(w.thread().clone());
        assert!(w.join().is_err());
        let mut batch = vec![1];
        let got = tx.close(&mut batch, |_, _, _| Ok(()));
        assert!(got.unwrap_err().contains("stopped unexpectedly"));
    }
}
