//! Chunked parallel loops that give the same result for any thread count.
//!
//! Every loop here hands each chunk of an output slice to a closure that computes it from
//! inputs alone, so a value never depends on how the work was split: running with one
//! thread, with many, or with a different chunk length gives bitwise-identical outputs. The
//! only cross-chunk step is the reduction, and callers reduce with associative, commutative,
//! exact operations (integer sums, max, the error of the lowest particle index).
//!
//! With `par == false` the closure runs once over the whole slice on the calling thread, so
//! small scenes and single-threaded runs pay nothing for rayon.

use rayon::prelude::*;
use std::ops::Range;

/// Chunks never get shorter than this many items: below it rayon's task overhead (a few
/// microseconds per split) is no longer small against the work in a chunk.
pub(crate) const MIN_CHUNK: usize = 256;

/// Chunks per thread, so that work stealing can even out uneven chunks (an impact zone is
/// far busier than a bed at rest).
const CHUNKS_PER_THREAD: usize = 8;

/// Chunk length for `n` items on the current rayon pool.
pub(crate) fn chunk_len(n: usize) -> usize {
    let t = rayon::current_num_threads().max(1);
    n.div_ceil(CHUNKS_PER_THREAD * t).max(MIN_CHUNK)
}

/// Runs `f(offset, chunk)` over chunks of `a` and reduces the results with `red`.
pub(crate) fn chunks1<A, R>(
    par: bool,
    a: &mut [A],
    f: impl Fn(usize, &mut [A]) -> R + Sync + Send,
    id: impl Fn() -> R + Sync + Send,
    red: impl Fn(R, R) -> R + Sync + Send,
) -> R
where
    A: Send,
    R: Send,
{
    if !par || a.len() <= MIN_CHUNK {
        return f(0, a);
    }
    let c = chunk_len(a.len());
    a.par_chunks_mut(c)
        .enumerate()
        .map(|(k, x)| f(k * c, x))
        .reduce(id, red)
}

/// Runs `f(offset, chunk_a, chunk_b)` over matching chunks of `a` and `b` (equal lengths)
/// and reduces the results with `red`.
pub(crate) fn chunks2<A, B, R>(
    par: bool,
    a: &mut [A],
    b: &mut [B],
    f: impl Fn(usize, &mut [A], &mut [B]) -> R + Sync + Send,
    id: impl Fn() -> R + Sync + Send,
    red: impl Fn(R, R) -> R + Sync + Send,
) -> R
where
    A: Send,
    B: Send,
    R: Send,
{
    debug_assert_eq!(a.len(), b.len());
    if !par || a.len() <= MIN_CHUNK {
        return f(0, a, b);
    }
    let c = chunk_len(a.len());
    a.par_chunks_mut(c)
        .zip(b.par_chunks_mut(c))
        .enumerate()
        .map(|(k, (x, y))| f(k * c, x, y))
        .reduce(id, red)
}

/// Runs `f(offset, chunk_a, chunk_b, chunk_c)` over matching chunks of `a`, `b` and `c`
/// (equal lengths) and reduces the results with `red`.
pub(crate) fn chunks3<A, B, C, R>(
    par: bool,
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    f: impl Fn(usize, &mut [A], &mut [B], &mut [C]) -> R + Sync + Send,
    id: impl Fn() -> R + Sync + Send,
    red: impl Fn(R, R) -> R + Sync + Send,
) -> R
where
    A: Send,
    B: Send,
    C: Send,
    R: Send,
{
    debug_assert!(a.len() == b.len() && b.len() == c.len());
    if !par || a.len() <= MIN_CHUNK {
        return f(0, a, b, c);
    }
    let n = chunk_len(a.len());
    a.par_chunks_mut(n)
        .zip(b.par_chunks_mut(n))
        .zip(c.par_chunks_mut(n))
        .enumerate()
        .map(|(k, ((x, y), z))| f(k * n, x, y, z))
        .reduce(id, red)
}

/// Runs `f(offset, chunk_a, chunk_b, chunk_c, chunk_d)` over matching chunks of four slices
/// (equal lengths) and reduces the results with `red`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn chunks4<A, B, C, D, R>(
    par: bool,
    a: &mut [A],
    b: &mut [B],
    c: &mut [C],
    d: &mut [D],
    f: impl Fn(usize, &mut [A], &mut [B], &mut [C], &mut [D]) -> R + Sync + Send,
    id: impl Fn() -> R + Sync + Send,
    red: impl Fn(R, R) -> R + Sync + Send,
) -> R
where
    A: Send,
    B: Send,
    C: Send,
    D: Send,
    R: Send,
{
    debug_assert!(a.len() == b.len() && b.len() == c.len() && c.len() == d.len());
    if !par || a.len() <= MIN_CHUNK {
        return f(0, a, b, c, d);
    }
    let n = chunk_len(a.len());
    a.par_chunks_mut(n)
        .zip(b.par_chunks_mut(n))
        .zip(c.par_chunks_mut(n))
        .zip(d.par_chunks_mut(n))
        .enumerate()
        .map(|(k, (((x, y), z), w))| f(k * n, x, y, z, w))
        .reduce(id, red)
}

/// Runs `f(range)` over chunks of `0..n` (read-only work) and reduces with `red`.
pub(crate) fn ranges<R>(
    par: bool,
    n: usize,
    f: impl Fn(Range<usize>) -> R + Sync + Send,
    id: impl Fn() -> R + Sync + Send,
    red: impl Fn(R, R) -> R + Sync + Send,
) -> R
where
    R: Send,
{
    if !par || n <= MIN_CHUNK {
        return f(0..n);
    }
    let c = chunk_len(n);
    (0..n.div_ceil(c))
        .into_par_iter()
        .map(|k| f(k * c..((k + 1) * c).min(n)))
        .reduce(id, red)
}

/// `out[i] = src[idx[i]]` for every i: a gather, in parallel when `par`.
pub(crate) fn gather<T: Copy + Send + Sync>(par: bool, out: &mut [T], src: &[T], idx: &[u32]) {
    chunks1(
        par,
        out,
        |o, chunk| {
            for (x, &k) in chunk.iter_mut().zip(&idx[o..]) {
                *x = src[k as usize];
            }
        },
        || (),
        |_, _| (),
    )
}

/// `out_a[k] = src_a[idx[k]]` and `out_b[k] = src_b[idx[k]]` in one pass (one parallel region
/// instead of two: on two threads each region boundary may cost a wake-up).
pub(crate) fn gather2<T: Copy + Send + Sync, U: Copy + Send + Sync>(
    par: bool,
    out_a: &mut [T],
    src_a: &[T],
    out_b: &mut [U],
    src_b: &[U],
    idx: &[u32],
) {
    chunks2(
        par,
        out_a,
        out_b,
        |o, a, b| {
            for ((x, y), &k) in a.iter_mut().zip(b.iter_mut()).zip(&idx[o..]) {
                *x = src_a[k as usize];
                *y = src_b[k as usize];
            }
        },
        || (),
        |_, _| (),
    )
}

/// Runs `f(first_slot, a, b, e)` over chunks of slots, where `a` and `b` hold one item per
/// slot and `e` one item per list entry (CSR `start`, as in [`crate::neighbours::NeighbourLists`]): each
/// chunk gets its slots' items and exactly its slots' entries. Reduces with `red`. Splits
/// recursively with `rayon::join`, so it allocates nothing.
pub(crate) fn chunks_csr<A, B, E, R>(
    par: bool,
    start: &[u32],
    a: &mut [A],
    b: &mut [B],
    e: &mut [E],
    f: &(impl Fn(usize, &mut [A], &mut [B], &mut [E]) -> R + Sync),
    red: &(impl Fn(R, R) -> R + Sync),
) -> R
where
    A: Send,
    B: Send,
    E: Send,
    R: Send,
{
    #[allow(clippy::too_many_arguments)]
    fn go<A: Send, B: Send, E: Send, R: Send>(
        chunk: usize,
        start: &[u32],
        k0: usize,
        a: &mut [A],
        b: &mut [B],
        e: &mut [E],
        f: &(impl Fn(usize, &mut [A], &mut [B], &mut [E]) -> R + Sync),
        red: &(impl Fn(R, R) -> R + Sync),
    ) -> R {
        let n = a.len();
        if n <= chunk {
            return f(k0, a, b, e);
        }
        let mid = n / 2;
        let (a1, a2) = a.split_at_mut(mid);
        let (b1, b2) = b.split_at_mut(mid);
        let (e1, e2) = e.split_at_mut((start[k0 + mid] - start[k0]) as usize);
        let (r1, r2) = rayon::join(
            || go(chunk, start, k0, a1, b1, e1, f, red),
            || go(chunk, start, k0 + mid, a2, b2, e2, f, red),
        );
        red(r1, r2)
    }
    debug_assert_eq!(a.len(), b.len());
    debug_assert_eq!(e.len(), start[a.len()] as usize);
    if !par || a.len() <= MIN_CHUNK {
        return f(0, a, b, e);
    }
    go(chunk_len(a.len()), start, 0, a, b, e, f, red)
}
