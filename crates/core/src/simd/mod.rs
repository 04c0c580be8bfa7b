//! The two hottest kinds of loop, written so that a vector unit can take four at once.
//!
//! * [`pair_rows`]: the volume and force passes' rows of neighbour-list entries;
//! * [`isentrope`]: the symplectic steppers' per-particle isentrope step and pressure.
//!
//! Each has a copy for any CPU and an AVX2 copy (x86-64, chosen at run time by
//! [`Simd::detect`]). The copies perform the same IEEE operations in the same order, with no
//! fused multiply-adds (Rust never contracts `a * b + c`), so they give the same bits:
//! vectorising changes the speed of a run, never its result, on any machine. Tests compare the
//! copies bit for bit.
//!
//! `unsafe` here is confined to two things, each with its reason at the site: calling an
//! AVX2 function after the CPU was found to have AVX2, and unaligned 32-byte loads and stores
//! through references to `[f64; 4]`. It pays: on the 32 000-sphere fcc bed the AVX2 copies
//! take a Verlet step from 72.8 to 57.5 ns per particle (`docs/PERFORMANCE.md`).

pub(crate) mod isentrope;
pub(crate) mod pair_rows;

/// Which copy of the loops runs. The level is private to this module, so an AVX2 value
/// exists only where [`Simd::detect`] found AVX2 on the CPU: that is what makes the calls
/// into the AVX2 copies sound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Simd(Level);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Level {
    /// The copy for any CPU.
    Scalar,
    /// The AVX2 copy (x86-64).
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Simd {
    /// The copy for any CPU.
    pub(crate) const SCALAR: Simd = Simd(Level::Scalar);

    /// The fastest copy this CPU runs. `THERMODEM_SIMD=scalar` forces [`Simd::SCALAR`], for
    /// comparisons (the results are the same bits).
    pub(crate) fn detect() -> Simd {
        static DETECTED: std::sync::OnceLock<Simd> = std::sync::OnceLock::new();
        *DETECTED.get_or_init(|| {
            if std::env::var("THERMODEM_SIMD").is_ok_and(|v| v == "scalar") {
                return Simd::SCALAR;
            }
            Simd::cpu()
        })
    }

    /// The fastest copy this CPU runs, whatever the environment says (the tests compare it
    /// with the scalar copy).
    pub(crate) fn cpu() -> Simd {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Simd(Level::Avx2);
        }
        Simd::SCALAR
    }
}

/// 256-bit loads, stores and shuffles shared by the AVX2 copies.
#[cfg(target_arch = "x86_64")]
pub(crate) mod x86 {
    use std::arch::x86_64::*;

    /// The four f64 of `p` in one register.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) fn load(p: &[f64; 4]) -> __m256d {
        // SAFETY: `p` is four initialised, contiguous f64; the load allows any alignment.
        unsafe { _mm256_loadu_pd(p.as_ptr()) }
    }

    /// Writes the four lanes of `v` to `p`.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) fn store(p: &mut [f64; 4], v: __m256d) {
        // SAFETY: `p` is four contiguous f64 we hold exclusively; any alignment is allowed.
        unsafe { _mm256_storeu_pd(p.as_mut_ptr(), v) }
    }

    /// Asks for the cache line holding `p` to be fetched into all cache levels; a hint, with
    /// no effect on any value.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) fn prefetch<T>(p: *const T) {
        // A prefetch reads nothing into the program and never faults, whatever the address
        // (it is dropped for an invalid one), so it is a safe call.
        _mm_prefetch::<_MM_HINT_T0>(p.cast::<i8>())
    }

    /// The 4×4 transpose: lane j of output c is lane c of input j.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(crate) fn transpose(r: [__m256d; 4]) -> [__m256d; 4] {
        let (lo01, hi01) = (
            _mm256_unpacklo_pd(r[0], r[1]),
            _mm256_unpackhi_pd(r[0], r[1]),
        );
        let (lo23, hi23) = (
            _mm256_unpacklo_pd(r[2], r[3]),
            _mm256_unpackhi_pd(r[2], r[3]),
        );
        [
            _mm256_permute2f128_pd(lo01, lo23, 0x20),
            _mm256_permute2f128_pd(hi01, hi23, 0x20),
            _mm256_permute2f128_pd(lo01, lo23, 0x31),
            _mm256_permute2f128_pd(hi01, hi23, 0x31),
        ]
    }
}

/// The vector copy the tests compare with the scalar one, or `None` (said on stderr) when
/// this CPU has none.
#[cfg(test)]
fn vector_copy() -> Option<Simd> {
    let simd = Simd::cpu();
    if simd == Simd::SCALAR {
        eprintln!("no vector copy on this CPU: nothing to compare");
        return None;
    }
    Some(simd)
}

/// A small deterministic generator (xorshift64*) for the copies' tests: uniform in [0, 1).
#[cfg(test)]
struct Rng(u64);

#[cfg(test)]
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}
