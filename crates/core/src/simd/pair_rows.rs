//! The pair loops' rows: one slot's candidate partners, in the two passes that cost most.
//!
//! The volume pass sums, over slot k's row, ΔV/V0 = (d/(r_i + r_j))³ − 1 for the partners in
//! contact and keeps g = 3 d/(r_i + r_j)³ per list entry; the force pass, from that cache,
//! sums (x_i − x_j) g (q_i + q_j) with q = P V0 (`docs/MODEL.md`, `model.rs`).
//!
//! **Summation order.** Entry e of a row adds into partial sum e mod [`LANES`]; the row's sum
//! is (s₀ + s₁) + (s₂ + s₃). That order depends on the row alone (so on the geometry, not on
//! threads or particle order), and it lets a vector unit take four entries at once. Two
//! copies compute it:
//!
//! * [`scalar`], one entry at a time, for any CPU;
//! * `avx2` (x86-64), four entries per block in 256-bit registers: one `vsqrtpd` for four
//!   roots, the partners' positions transposed in registers for the volume pass, and one
//!   vector of (x, y, z) per entry in the force pass.
//!
//! Both perform the same IEEE operations in the same order (no fused multiply-adds; Rust
//! never contracts `a * b + c`), so they give the same bits: `tests` checks it on random
//! polydisperse rows. [`Simd::detect`] picks the copy once per process.

use super::{Level, Simd};
use nalgebra::Vector3;

/// Partial sums per row (and entries per vector block).
pub(crate) const LANES: usize = 4;

/// The neighbour lists and packed positions the rows read, in slot order.
#[derive(Clone, Copy)]
pub(crate) struct Rows<'a> {
    /// Row k is `list[start[k]..start[k + 1]]` (CSR over slots).
    pub start: &'a [u32],
    /// Partner slots.
    pub list: &'a [u32],
    /// `[x, y, z, r]` per slot.
    pub xr: &'a [[f64; 4]],
}

impl Rows<'_> {
    #[inline]
    fn range(&self, k: usize) -> std::ops::Range<usize> {
        self.start[k] as usize..self.start[k + 1] as usize
    }
}

/// Volume-pass rows of slots `o..o + sums.len()`: `sums[m]` = Σ ΔV/V0 and `counts[m]` = the
/// pairs in contact of slot o + m; `geom` (the entries of those rows, from `start[o]` on)
/// gets each entry's g (0 out of contact). `uniform` = ((2r)², 1/(2r)³) when every sphere
/// has radius r: no division then.
pub(crate) fn volume_rows(
    simd: Simd,
    rows: Rows,
    o: usize,
    uniform: Option<(f64, f64)>,
    sums: &mut [f64],
    counts: &mut [u32],
    geom: &mut [f64],
) {
    match simd.0 {
        Level::Scalar => scalar::volume_rows(rows, o, uniform, sums, counts, geom),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a `Level::Avx2` value is only made by `Simd::cpu` after
        // `is_x86_feature_detected!` found AVX2 on this CPU, so the instructions `avx2` is
        // compiled with exist here.
        Level::Avx2 => unsafe { avx2::volume_rows(rows, o, uniform, sums, counts, geom) },
    }
}

/// Force-pass rows of slots `o..o + force.len()` from the volume pass's `geom`:
/// `force[m]` = Σ (x_i − x_j) g (q_i + q_j) over slot o + m's row (zero when `contacts` of
/// the slot is 0). `rows.xr` holds q = P V0 in its fourth lane here, in place of the radius
/// (which the force rows do not need), so that an entry loads one 32-byte record.
pub(crate) fn force_rows(
    simd: Simd,
    rows: Rows,
    o: usize,
    geom: &[f64],
    contacts: &[u32],
    force: &mut [Vector3<f64>],
) {
    match simd.0 {
        Level::Scalar => scalar::force_rows(rows, o, geom, contacts, force),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as in `volume_rows`: AVX2 was detected on this CPU.
        Level::Avx2 => unsafe { avx2::force_rows(rows, o, geom, contacts, force) },
    }
}

/// One entry at a time, partial sum e mod [`LANES`] (rows walked in blocks of four so that
/// the partial sums stay in registers).
pub(crate) mod scalar {
    use super::{Rows, LANES};
    use nalgebra::Vector3;

    /// The entry's (ΔV/V0, g) when in contact.
    #[inline(always)]
    fn volume_entry(
        xi: &[f64; 4],
        xj: &[f64; 4],
        uniform: Option<(f64, f64)>,
    ) -> Option<(f64, f64)> {
        let (dx, dy, dz) = (xi[0] - xj[0], xi[1] - xj[1], xi[2] - xj[2]);
        let d2 = dx * dx + dy * dy + dz * dz;
        let (r_sum2, inv3) = match uniform {
            Some(u) => u,
            None => {
                let r_sum = xi[3] + xj[3];
                let inv = 1.0 / r_sum;
                (r_sum * r_sum, inv * inv * inv)
            }
        };
        if d2 < r_sum2 {
            let d = d2.sqrt();
            Some((d2 * d * inv3 - 1.0, 3.0 * d * inv3))
        } else {
            None
        }
    }

    pub(crate) fn volume_rows(
        rows: Rows,
        o: usize,
        uniform: Option<(f64, f64)>,
        sums: &mut [f64],
        counts: &mut [u32],
        geom: &mut [f64],
    ) {
        let e0 = rows.start[o] as usize;
        let xr = rows.xr;
        for (m, (sum, count)) in sums.iter_mut().zip(counts.iter_mut()).enumerate() {
            let k = o + m;
            let range = rows.range(k);
            let g = &mut geom[range.start - e0..range.end - e0];
            let xi = &xr[k];
            let mut acc = [0.0; LANES];
            let mut c = 0u32;
            // Out of contact the vector copy adds +0.0, which leaves a partial sum as it is
            // (a partial sum is never -0.0: x - 1.0 and x + (-x) round to +0.0).
            let mut entry =
                |j: usize, l: u32, g: &mut f64| match volume_entry(xi, &xr[l as usize], uniform) {
                    Some((dv, gv)) => {
                        acc[j] += dv;
                        *g = gv;
                        c += 1;
                    }
                    None => *g = 0.0,
                };
            let partners = &rows.list[range];
            let mut blocks = partners.chunks_exact(LANES).zip(g.chunks_exact_mut(LANES));
            for (ls, gs) in &mut blocks {
                for j in 0..LANES {
                    entry(j, ls[j], &mut gs[j]);
                }
            }
            let done = partners.len() / LANES * LANES;
            for (j, (&l, g)) in partners[done..].iter().zip(&mut g[done..]).enumerate() {
                entry(j, l, g);
            }
            *sum = (acc[0] + acc[1]) + (acc[2] + acc[3]);
            *count = c;
        }
    }

    pub(crate) fn force_rows(
        rows: Rows,
        o: usize,
        geom: &[f64],
        contacts: &[u32],
        force: &mut [Vector3<f64>],
    ) {
        let xr = rows.xr;
        for (m, f) in force.iter_mut().enumerate() {
            let k = o + m;
            *f = Vector3::zeros();
            if contacts[k] == 0 {
                continue;
            }
            let range = rows.range(k);
            let [xi, yi, zi, qi] = xr[k];
            let mut acc = [[0.0; 3]; LANES];
            // Every entry, in contact or not: one out of contact (g = 0) adds ±0.0, which
            // leaves a partial sum that starts at +0.0 as it is, in both copies. (Should
            // q_i + q_j overflow, 0 · inf makes the force NaN in both, and the run stops.)
            let mut entry = |j: usize, l: u32, g: f64| {
                let [xj, yj, zj, qj] = xr[l as usize];
                let w = g * (qi + qj);
                let a = &mut acc[j];
                a[0] += (xi - xj) * w;
                a[1] += (yi - yj) * w;
                a[2] += (zi - zj) * w;
            };
            let (partners, gs) = (&rows.list[range.clone()], &geom[range]);
            let mut blocks = partners.chunks_exact(LANES).zip(gs.chunks_exact(LANES));
            for (ls, gb) in &mut blocks {
                for j in 0..LANES {
                    entry(j, ls[j], gb[j]);
                }
            }
            let done = partners.len() / LANES * LANES;
            for (j, (&l, &g)) in partners[done..].iter().zip(&gs[done..]).enumerate() {
                entry(j, l, g);
            }
            let [a0, a1, a2, a3] = acc;
            *f = Vector3::new(
                (a0[0] + a1[0]) + (a2[0] + a3[0]),
                (a0[1] + a1[1]) + (a2[1] + a3[1]),
                (a0[2] + a1[2]) + (a2[2] + a3[2]),
            );
        }
    }
}

/// Four entries per block in 256-bit registers.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::super::x86::{load, prefetch, store, transpose};

    /// List entries ahead of the current row whose lines the rows prefetch: a few rows ahead,
    /// so that the streams' next lines arrive before they are needed at every 4 KiB page
    /// boundary, where the hardware prefetchers stop.
    const AHEAD: usize = 128;
    use super::{Rows, LANES};
    use nalgebra::Vector3;
    use std::arch::x86_64::*;

    /// (s₀ + s₁) + (s₂ + s₃) of the four lanes.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn lane_sum(v: __m256d) -> f64 {
        let pairs = _mm_hadd_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
        _mm_cvtsd_f64(_mm_add_sd(pairs, _mm_unpackhi_pd(pairs, pairs)))
    }

    /// One block of four partners `p` of a particle at `xi` (radius lanes `ri`): the lanes'
    /// ΔV/V0 and g, both zero out of contact or at and past `len`, and the contact mask.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn volume_block(
        xi: __m256d,
        ri: __m256d,
        p: [__m256d; 4],
        len: usize,
        uniform: Option<(f64, f64)>,
    ) -> (__m256d, __m256d, __m256d) {
        let one = _mm256_set1_pd(1.0);
        // Squared offsets per partner, transposed: lane j of x2 is dx_j², and so on.
        let s = p.map(|pj| {
            let d = _mm256_sub_pd(xi, pj);
            _mm256_mul_pd(d, d)
        });
        let [x2, y2, z2, _] = transpose(s);
        let mut d2 = _mm256_add_pd(_mm256_add_pd(x2, y2), z2);
        if len < LANES {
            let lane = _mm256_set_pd(3.0, 2.0, 1.0, 0.0);
            let past = _mm256_cmp_pd(lane, _mm256_set1_pd(len as f64), _CMP_GE_OQ);
            d2 = _mm256_blendv_pd(d2, _mm256_set1_pd(f64::INFINITY), past);
        }
        let (r_sum2, inv3) = match uniform {
            Some((r_sum2, inv3)) => (_mm256_set1_pd(r_sum2), _mm256_set1_pd(inv3)),
            None => {
                let r_sum = _mm256_add_pd(ri, transpose(p)[3]);
                let inv = _mm256_div_pd(one, r_sum);
                (
                    _mm256_mul_pd(r_sum, r_sum),
                    _mm256_mul_pd(_mm256_mul_pd(inv, inv), inv),
                )
            }
        };
        let inside = _mm256_cmp_pd(d2, r_sum2, _CMP_LT_OQ);
        let d = _mm256_sqrt_pd(d2);
        let term = _mm256_sub_pd(_mm256_mul_pd(_mm256_mul_pd(d2, d), inv3), one);
        let g = _mm256_mul_pd(_mm256_mul_pd(_mm256_set1_pd(3.0), d), inv3);
        (
            _mm256_and_pd(inside, term),
            _mm256_and_pd(inside, g),
            inside,
        )
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn volume_rows(
        rows: Rows,
        o: usize,
        uniform: Option<(f64, f64)>,
        sums: &mut [f64],
        counts: &mut [u32],
        geom: &mut [f64],
    ) {
        let e0 = rows.start[o] as usize;
        let xr = rows.xr;
        for (m, (sum, count)) in sums.iter_mut().zip(counts.iter_mut()).enumerate() {
            let k = o + m;
            let range = rows.range(k);
            let partners = &rows.list[range.clone()];
            prefetch(rows.list.as_ptr().wrapping_add(range.start + AHEAD));
            prefetch(geom.as_ptr().wrapping_add(range.start - e0 + AHEAD));
            let g = &mut geom[range.start - e0..range.end - e0];
            let xi = load(&xr[k]);
            let ri = _mm256_set1_pd(xr[k][3]);
            let mut acc = _mm256_setzero_pd();
            let mut c = 0u32;
            let mut blocks = partners.chunks_exact(LANES);
            let mut gblocks = g.chunks_exact_mut(LANES);
            for (ls, gs) in (&mut blocks).zip(&mut gblocks) {
                let p = [0, 1, 2, 3].map(|j| load(&xr[ls[j] as usize]));
                let (dv, gv, inside) = volume_block(xi, ri, p, LANES, uniform);
                acc = _mm256_add_pd(acc, dv);
                store(gs.try_into().expect("a block of four"), gv);
                c += _mm256_movemask_pd(inside).count_ones();
            }
            let (ls, gs) = (blocks.remainder(), gblocks.into_remainder());
            if let Some(&last) = ls.last() {
                // The short last block repeats its last partner in the lanes past its end,
                // which `volume_block` masks out.
                let p =
                    [0, 1, 2, 3].map(|j| load(&xr[ls.get(j).copied().unwrap_or(last) as usize]));
                let (dv, gv, inside) = volume_block(xi, ri, p, ls.len(), uniform);
                acc = _mm256_add_pd(acc, dv);
                let mut tmp = [0.0; 4];
                store(&mut tmp, gv);
                for (g, t) in gs.iter_mut().zip(tmp) {
                    *g = t;
                }
                c += _mm256_movemask_pd(inside).count_ones();
            }
            *sum = lane_sum(acc);
            *count = c;
        }
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn force_rows(
        rows: Rows,
        o: usize,
        geom: &[f64],
        contacts: &[u32],
        force: &mut [Vector3<f64>],
    ) {
        let xr = rows.xr;
        // Flips the sign of the fourth lane: (x, y, z, q) → (x, y, z, -q).
        let neg_q = _mm256_set_pd(-0.0, 0.0, 0.0, 0.0);
        for (m, f) in force.iter_mut().enumerate() {
            let k = o + m;
            if contacts[k] == 0 {
                *f = Vector3::zeros();
                continue;
            }
            let range = rows.range(k);
            prefetch(rows.list.as_ptr().wrapping_add(range.start + AHEAD));
            prefetch(geom.as_ptr().wrapping_add(range.start + AHEAD));
            prefetch(geom.as_ptr().wrapping_add(range.start + AHEAD + 8));
            let (partners, gs) = (&rows.list[range.clone()], &geom[range]);
            let xi = _mm256_xor_pd(load(&xr[k]), neg_q);
            // acc[j]: lanes (x, y, z, -) of the partial sum of entries e ≡ j (mod 4).
            let mut acc = [_mm256_setzero_pd(); LANES];
            // d = (x_i - x_j, y_i - y_j, z_i - z_j, -(q_i + q_j)) exactly, so w = g d₃ =
            // -g (q_i + q_j) and acc - d w = acc + (x_i - x_j) g (q_i + q_j): the scalar
            // copy's bits.
            let entry = |acc: __m256d, l: u32, g: &f64| {
                let d = _mm256_sub_pd(xi, load(&xr[l as usize]));
                let w = _mm256_mul_pd(_mm256_broadcast_sd(g), _mm256_permute4x64_pd(d, 0xff));
                _mm256_sub_pd(acc, _mm256_mul_pd(d, w))
            };
            let mut blocks = partners.chunks_exact(LANES).zip(gs.chunks_exact(LANES));
            for (ls, gb) in &mut blocks {
                for j in 0..LANES {
                    acc[j] = entry(acc[j], ls[j], &gb[j]);
                }
            }
            let done = partners.len() / LANES * LANES;
            for (j, (&l, g)) in partners[done..].iter().zip(&gs[done..]).enumerate() {
                acc[j] = entry(acc[j], l, g);
            }
            let s = _mm256_add_pd(_mm256_add_pd(acc[0], acc[1]), _mm256_add_pd(acc[2], acc[3]));
            let mut out = [0.0; 4];
            store(&mut out, s);
            *f = Vector3::new(out[0], out[1], out[2]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{vector_copy, Rng};
    use super::*;

    /// Random rows of 0–13 partners among 40 slots in a small box, radii in [0.5, 1.5]
    /// (or all 1 with `uniform`), so that some partners are in contact and some are not.
    fn scene(seed: u64, uniform: bool) -> (Vec<u32>, Vec<u32>, Vec<[f64; 4]>, Vec<f64>) {
        let mut rng = Rng(seed);
        let n = 40;
        let xr: Vec<[f64; 4]> = (0..n)
            .map(|_| {
                let r = if uniform { 1.0 } else { 0.5 + rng.next() };
                [4.0 * rng.next(), 4.0 * rng.next(), 4.0 * rng.next(), r]
            })
            .collect();
        let q: Vec<f64> = (0..n).map(|_| 1e9 * (rng.next() - 0.2)).collect();
        let (mut start, mut list) = (vec![0u32], Vec::new());
        for k in 0..n {
            let len = (rng.next() * 14.0) as usize;
            for _ in 0..len {
                let mut l = (rng.next() * n as f64) as u32;
                if l as usize == k {
                    l = ((k + 1) % n) as u32;
                }
                list.push(l);
            }
            start.push(list.len() as u32);
        }
        (start, list, xr, q)
    }

    /// Entries out of contact add nothing in both copies; should q_i + q_j overflow for one,
    /// both copies give a force that is not finite (and the run stops on it).
    #[test]
    fn entries_out_of_contact_add_nothing_and_overflow_is_not_finite_in_both() {
        // Slot 0 touches slot 1; slot 2 is a candidate out of contact.
        let rows_with = |q2: f64| {
            let xr = vec![
                [0.0, 0.0, 0.0, f64::MAX],
                [1.9, 0.0, 0.0, 1e9],
                [0.0, 2.5, 0.0, q2],
            ];
            let mut out = Vec::new();
            for s in [Simd::SCALAR, Simd::cpu()] {
                let (start, list) = (vec![0, 2, 3, 4], vec![1, 2, 0, 0]);
                let rows = Rows {
                    start: &start,
                    list: &list,
                    xr: &xr,
                };
                let mut force = vec![Vector3::zeros(); 1];
                force_rows(s, rows, 0, &[0.5, 0.0, 0.5, 0.0], &[1, 1, 1], &mut force);
                out.push(force[0]);
            }
            out
        };
        let expect = (0.0 - 1.9) * (0.5 * (f64::MAX + 1e9));
        // A finite q for the entry out of contact: its g = 0 must make it add nothing.
        for f in rows_with(1e9) {
            assert_eq!(f, Vector3::new(expect, 0.0, 0.0));
        }
        for f in rows_with(f64::MAX) {
            assert!(!f.x.is_finite() || !f.y.is_finite(), "{f:?}");
        }
    }

    #[test]
    fn every_copy_gives_the_same_bits_as_the_scalar_rows() {
        let Some(simd) = vector_copy() else {
            return;
        };
        let mut compared = 0;
        for seed in 1..200u64 {
            for uniform in [false, true] {
                let (start, list, xr, q) = scene(seed, uniform);
                let rows = Rows {
                    start: &start,
                    list: &list,
                    xr: &xr,
                };
                let u = uniform.then_some((4.0, 1.0 / 8.0));
                let n = xr.len();
                // Two chunks, the second starting mid-way, as the parallel passes split them.
                for (o, len) in [(0, n / 3), (n / 3, n - n / 3)] {
                    let es = start[o] as usize..start[o + len] as usize;
                    let run = |s: Simd| {
                        let (mut sums, mut counts) = (vec![0.0; len], vec![0; len]);
                        let mut geom = vec![f64::NAN; es.len()];
                        volume_rows(s, rows, o, u, &mut sums, &mut counts, &mut geom);
                        let mut full_geom = vec![0.0; list.len()];
                        full_geom[es.clone()].copy_from_slice(&geom);
                        let mut force = vec![Vector3::zeros(); len];
                        let contacts: Vec<u32> = (0..n).map(|k| (k % 5 != 0) as u32).collect();
                        // The force pass's records: q in place of the radius.
                        let xq: Vec<[f64; 4]> = xr
                            .iter()
                            .zip(&q)
                            .map(|(p, &q)| [p[0], p[1], p[2], q])
                            .collect();
                        let rows = Rows { xr: &xq, ..rows };
                        force_rows(s, rows, o, &full_geom, &contacts, &mut force);
                        (sums, counts, geom, force)
                    };
                    let (a, b) = (run(Simd::SCALAR), run(simd));
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&a.0), bits(&b.0), "sums, seed {seed}");
                    assert_eq!(a.1, b.1, "counts, seed {seed}");
                    assert_eq!(bits(&a.2), bits(&b.2), "geometry, seed {seed}");
                    let fa: Vec<f64> = a.3.iter().flat_map(|f| f.iter().copied()).collect();
                    let fb: Vec<f64> = b.3.iter().flat_map(|f| f.iter().copied()).collect();
                    assert_eq!(bits(&fa), bits(&fb), "forces, seed {seed}");
                    compared += a.1.iter().sum::<u32>();
                }
            }
        }
        // The scenes must have contacts for the comparison to mean anything.
        assert!(compared > 1000, "only {compared} contacts compared");
    }
}
