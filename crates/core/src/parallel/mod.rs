//! Parallel work that gives the same bits for any thread count: the chunked loops
//! ([`chunks`]), the thread pool's scheduling ([`in_pool`], [`map_chunks`]), and the
//! gathers that renumber per-particle arrays in parallel (the sequential renumbering,
//! [`crate::state::permuted`], sits with the state it permutes).
//!
//! A pool is an `Option<Arc<rayon::ThreadPool>>` (`None`: the calling thread), owned by the
//! model ([`crate::model::Model::set_threads`]); whether a pass over `n` particles uses it is
//! [`runs_parallel`].

pub(crate) mod chunks;

use rayon::ThreadPool;
use std::sync::Arc;

/// Scenes with fewer particles run every pass on the calling thread: below this a pass takes
/// a few tens of microseconds and handing it to a pool costs more than it saves.
pub const PARALLEL_MIN_PARTICLES: usize = 2048;

/// Whether passes over `n` particles run in parallel on `pool`: it exists and `n` is at least
/// [`PARALLEL_MIN_PARTICLES`].
#[inline]
pub(crate) fn runs_parallel(pool: &Option<Arc<ThreadPool>>, n: usize) -> bool {
    pool.is_some() && n >= PARALLEL_MIN_PARTICLES
}

/// Runs `f` on `pool` when `par`, else on the calling thread. Called from one of the pool's
/// own threads (inside [`in_pool`]) it runs `f` directly: no hand-off.
pub(crate) fn on_pool<R: Send>(
    pool: &Option<Arc<ThreadPool>>,
    par: bool,
    f: impl FnOnce() -> R + Send,
) -> R {
    match pool {
        Some(p) if par => p.install(f),
        _ => f(),
    }
}

/// Runs `f` on one of `pool`'s threads (on the calling thread without a pool), waiting for it.
///
/// Every pass hands its work to the pool with [`rayon::ThreadPool::install`] when called from
/// outside it: the calling thread sleeps and a pool thread wakes, twice per pass. On the
/// development VM a wake-up costs ~25 μs to the waker and 50–100 μs before the sleeper runs,
/// and a velocity-Verlet step has five passes, so for a 32 000-sphere bed (1.6 ms a step on
/// two threads) the hand-offs were a quarter of the step. The run loop therefore runs whole
/// batches of steps through this, and the passes inside find themselves on the pool already.
///
/// Inside a batch the other pool threads do not go to sleep between passes: rayon parks a
/// thread that found no work for ~30 μs, and waking it again costs the stepping thread a
/// system call and the pass the sleeper's 50–100 μs wake-up, at each of a step's dozen
/// parallel passes (7.5 % of a two-thread run of the 32 000-sphere bed went to
/// `try_to_wake_up` and the scheduler). So each other thread runs a task that keeps taking
/// work (`rayon::yield_now`) until the batch ends: it spins for at most a batch (~20 ms), on
/// a pool that exists only for scenes large enough to use it (`Model::set_threads`), and
/// only when its threads and those of the process's other running batches fit on the cores.
pub(crate) fn in_pool<R: Send>(pool: &Option<Arc<ThreadPool>>, f: impl FnOnce() -> R + Send) -> R {
    let Some(p) = pool else {
        return f();
    };
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    // Spinning threads would take cores from stepping threads if there are more threads than
    // cores: a CPU quota, `threads` set above the CPU count, or several runs at once (threads
    // of a Python sweep). So a batch spins only if its pool's threads, with those of every
    // other batch running in the process, fit on the cores.
    static IN_BATCHES: AtomicUsize = AtomicUsize::new(0);
    struct Leave(usize);
    impl Drop for Leave {
        fn drop(&mut self) {
            IN_BATCHES.fetch_sub(self.0, Ordering::Relaxed);
        }
    }
    // Once per process: on Linux the answer reads the cgroup's CPU quota from files, which
    // is no work for every batch.
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    let cores = *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |c| c.get()));
    let threads = p.current_num_threads();
    let others = IN_BATCHES.fetch_add(threads, Ordering::Relaxed);
    let _leave = Leave(threads);
    if threads < 2 || others + threads > cores {
        return p.install(f);
    }
    p.install(|| {
        /// Ends the spinning however `f` ends (a panic included), so the scope can close.
        struct Done<'a>(&'a AtomicBool);
        impl Drop for Done<'_> {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Release);
            }
        }
        let done = AtomicBool::new(false);
        let stepping = rayon::current_thread_index();
        rayon::scope(|s| {
            for _ in 1..rayon::current_num_threads() {
                s.spawn(|_| {
                    // The stepping thread may pick a spinner off its own queue while it
                    // waits in a pass: it must not spin there (nobody would end the batch).
                    if rayon::current_thread_index() == stepping {
                        return;
                    }
                    while !done.load(Ordering::Acquire) {
                        if rayon::yield_now() != Some(rayon::Yield::Executed) {
                            std::hint::spin_loop();
                        }
                    }
                });
            }
            let _done = Done(&done);
            f()
        })
    })
}

/// `f` over the chunks `0..chunk`, `chunk..2 chunk`, … of `0..n` (at least one, possibly
/// empty), on `pool` when `par`, else on the calling thread; the results in chunk order. The
/// chunks do not depend on the thread count, so neither does anything reduced from them in
/// that order.
pub(crate) fn map_chunks<R: Send>(
    pool: &Option<Arc<ThreadPool>>,
    par: bool,
    n: usize,
    chunk: usize,
    f: impl Fn(std::ops::Range<usize>) -> R + Sync + Send,
) -> Vec<R> {
    use rayon::prelude::*;
    let k = n.div_ceil(chunk).max(1);
    let range = |c: usize| c * chunk..((c + 1) * chunk).min(n);
    if k == 1 || !par || pool.is_none() {
        return (0..k).map(|c| f(range(c))).collect();
    }
    on_pool(pool, true, || {
        (0..k).into_par_iter().map(|c| f(range(c))).collect()
    })
}
