//! The symplectic steppers' per-particle pass, four particles at a time.
//!
//! [`Model::advance_isentropic_pressures`](crate::model::Model::advance_isentropic_pressures)
//! moves each particle's U along its isentrope from its old to its new volume with one step
//! of the Hermite rule ([`MieGruneisen::isentrope_hermite_inv`]) and evaluates its pressure
//! there. Per particle that is a chain of three divisions and some forty multiplications and
//! additions, each waiting on the last; one particle at a time the CPU spends most of the
//! pass waiting. [`block`] runs the common case of four consecutive particles in the lanes of
//! 256-bit registers: same material (with S2 = S3 = 0), all in contact, compressed (mu > 0,
//! the cold curve's compression branch) within the EOS range, and each either at rest (U
//! kept) or moved within the Hermite rule's step from its cached cold curve. Any other block, and the rest of
//! a chunk, takes the particle-at-a-time path, which decides the errors.
//!
//! Every lane performs [`MieGruneisen::cold_compression`] and
//! [`MieGruneisen::isentrope_hermite_inv`]'s IEEE operations in their order (no fused
//! multiply-adds), so a block gives the same bits as the particle-at-a-time path:
//! `model::tests::fused_isentrope_pressure_pass_matches_the_separate_passes` compares it with
//! the separate passes, which never take this path.

use super::{Level, Simd};
use crate::eos::MieGruneisen;

/// A particle's cached cold curve: [volume it was evaluated at, mu, P_c, dP_c/dmu].
pub(crate) type CachedCold = [f64; 4];

/// The inputs of one block of four particles, all of one material.
pub(crate) struct Block<'a> {
    pub eos: &'a MieGruneisen,
    /// The material's largest valid compression.
    pub mu_max: f64,
    pub v0: &'a [f64; 4],
    pub inv_v0: &'a [f64; 4],
    /// Volumes before and after the drift.
    pub va: &'a [f64; 4],
    pub vb: &'a [f64; 4],
}

/// Steps the four particles of `b` and writes their U, pressures and cold-curve caches, if
/// every lane is on the common path; otherwise writes nothing and returns false.
pub(crate) fn block(
    simd: Simd,
    b: &Block,
    u: &mut [f64; 4],
    pressure: &mut [f64; 4],
    cache: &mut [CachedCold; 4],
) -> bool {
    if b.eos.s2 != 0.0 || b.eos.s3 != 0.0 {
        return false;
    }
    match simd.0 {
        Level::Scalar => false,
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a `Level::Avx2` value is only made by `Simd::cpu` after
        // `is_x86_feature_detected!` found AVX2 on this CPU.
        Level::Avx2 => unsafe { avx2::block(b, u, pressure, cache) },
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::super::x86::{load, store, transpose};
    use super::{Block, CachedCold};
    use crate::eos::ISENTROPE_HERMITE_MAX_DMU;
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx2")]
    #[inline]
    fn all(mask: __m256d) -> bool {
        _mm256_movemask_pd(mask) == 0b1111
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn block(
        b: &Block,
        u: &mut [f64; 4],
        pressure: &mut [f64; 4],
        cache: &mut [CachedCold; 4],
    ) -> bool {
        let e = b.eos;
        let set = _mm256_set1_pd;
        let (add, sub, mul) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd);
        let neg = |x: __m256d| _mm256_xor_pd(x, set(-0.0));
        let (one, zero) = (set(1.0), _mm256_setzero_pd());
        let (v0, inv_v0, va, vb) = (load(b.v0), load(b.inv_v0), load(b.va), load(b.vb));
        // The cache's columns: the volume it holds, and the cold curve there (the start a).
        let [cached_v, mu_a, pc_a, dpc_a] = transpose(cache.map(|c| load(&c)));
        // A particle that did not move keeps its U (it needs no start a); one that moved
        // needs its start cached.
        let moved = _mm256_cmp_pd(va, vb, _CMP_NEQ_UQ);
        let hit = _mm256_cmp_pd(cached_v, va, _CMP_EQ_OQ);
        if _mm256_movemask_pd(_mm256_andnot_pd(hit, moved)) != 0 {
            return false;
        }
        // The end b: `MieGruneisen::cold_point` and `cold_compression`, for mu > 0.
        let mu = sub(_mm256_div_pd(v0, vb), one);
        let in_range = _mm256_and_pd(
            _mm256_cmp_pd(mu, zero, _CMP_GT_OQ),
            _mm256_cmp_pd(mu, set(b.mu_max), _CMP_LE_OQ),
        );
        let step_ok = _mm256_cmp_pd(
            _mm256_andnot_pd(set(-0.0), sub(mu, mu_a)),
            set(ISENTROPE_HERMITE_MAX_DMU),
            _CMP_LE_OQ,
        );
        if !all(_mm256_and_pd(
            in_range,
            _mm256_or_pd(step_ok, _mm256_cmp_pd(va, vb, _CMP_EQ_OQ)),
        )) {
            return false;
        }
        let k = set(e.bulk_modulus());
        let a1 = 1.0 - 0.5 * e.gamma0;
        let n = sub(add(one, mul(set(a1), mu)), mul(mul(set(0.5 * e.b), mu), mu));
        let dn = sub(set(a1), mul(set(e.b), mu));
        let d = sub(one, mul(set(e.s1 - 1.0), mu));
        let dd = set(-(e.s1 - 1.0));
        let inv_d = _mm256_div_pd(one, d);
        let inv_d2 = mul(inv_d, inv_d);
        let pc_b = mul(mul(mul(k, mu), n), inv_d2);
        let dpc_b = mul(
            k,
            sub(
                mul(add(n, mul(mu, dn)), inv_d2),
                mul(mul(mul(mul(set(2.0), mu), n), dd), mul(inv_d2, inv_d)),
            ),
        );
        // `MieGruneisen::isentrope_hermite_inv` from a to b over h = vb - va.
        let gruneisen = |m: __m256d| add(set(e.gamma0), mul(set(e.b), m));
        let ua = load(u);
        let h = sub(vb, va);
        let sa = mul(mul(add(one, mu_a), add(one, mu_a)), inv_v0);
        let sb = mul(mul(add(one, mu), add(one, mu)), inv_v0);
        let (ca, cb) = (neg(pc_a), neg(pc_b));
        let ba = mul(neg(gruneisen(mu_a)), inv_v0);
        let bb = mul(neg(gruneisen(mu)), inv_v0);
        let (dca, dcb) = (mul(dpc_a, sa), mul(dpc_b, sb));
        let dbb = mul(mul(set(e.b), sb), inv_v0);
        let dba = mul(mul(set(e.b), sa), inv_v0);
        let fa = add(ca, mul(ba, ua));
        let dfa = add(add(dca, mul(dba, ua)), mul(ba, fa));
        let (h2, h12) = (mul(set(0.5), h), mul(mul(h, h), set(1.0 / 12.0)));
        let rhs = add(
            add(ua, mul(h2, add(fa, cb))),
            mul(h12, sub(sub(dfa, dcb), mul(bb, cb))),
        );
        let den = add(sub(one, mul(h2, bb)), mul(h12, add(dbb, mul(bb, bb))));
        let ub = _mm256_blendv_pd(ua, _mm256_div_pd(rhs, den), moved);
        // The pressure at b: P_c + Γ(mu) U/V0.
        let p = add(pc_b, mul(gruneisen(mu), mul(ub, inv_v0)));
        let finite = _mm256_cmp_pd(sub(p, p), zero, _CMP_EQ_OQ);
        if !all(finite) {
            return false;
        }
        store(u, ub);
        store(pressure, p);
        let rows = transpose([vb, mu, pc_b, dpc_b]);
        for (c, r) in cache.iter_mut().zip(rows) {
            store(c, r);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::super::{vector_copy, Rng};
    use super::*;
    use crate::eos::{ColdPoint, ISENTROPE_HERMITE_MAX_DMU};

    /// The particle-at-a-time path of `Model::advance_isentropic_pressures` for a particle in
    /// contact: (U, P, cache) or `None` for a fault.
    fn one(
        eos: &MieGruneisen,
        mu_max: f64,
        (v0, inv_v0, va, vb): (f64, f64, f64, f64),
        mut u: f64,
        cached: CachedCold,
    ) -> Option<(f64, f64, CachedCold)> {
        let b = eos.cold_point(v0, vb);
        if b.mu > mu_max {
            return None;
        }
        if va != vb {
            let [cv, mu, pc, dpc] = cached;
            let a = if cv == va {
                ColdPoint { mu, pc, dpc }
            } else {
                eos.cold_point(v0, va)
            };
            u = eos.isentrope_between_inv(v0, inv_v0, va, vb, u, &a, &b);
        }
        let p = b.pc + eos.gruneisen(b.mu) * (u * inv_v0);
        p.is_finite().then_some((u, p, [vb, b.mu, b.pc, b.dpc]))
    }

    /// Random blocks — lanes at rest, moved within and just past the Hermite step, cached and
    /// not, near mu = 0 and past mu_max — against the particle-at-a-time path: an accepted
    /// block gives its bits in every lane; a declined one writes nothing and has a lane the
    /// block cannot take.
    #[test]
    fn a_block_gives_the_bits_of_one_particle_at_a_time_or_writes_nothing() {
        let Some(simd) = vector_copy() else {
            return;
        };
        let eos = crate::Material::steel_4340().eos();
        let mu_max = 0.02;
        let v0_mean = 4.0 / 3.0 * std::f64::consts::PI * 1e-9;
        let mut rng = Rng(7);
        let (mut accepted, mut at_rest, mut declined) = (0, 0, 0);
        for _ in 0..20_000 {
            let mut lanes = [(0.0, 0.0, 0.0, 0.0); 4];
            let (mut u, mut cache) = ([0.0; 4], [[0.0; 4]; 4]);
            for j in 0..4 {
                // Each lane its own sphere size, so that lanes cannot be mixed up unseen.
                let v0 = v0_mean * (0.5 + rng.next());
                let near_zero = rng.next() < 0.05;
                let mu_a = if near_zero {
                    1e-5 * rng.next()
                } else {
                    0.021 * rng.next()
                };
                let va = v0 / (1.0 + mu_a);
                let step = ISENTROPE_HERMITE_MAX_DMU * (2.4 * rng.next() - 1.2);
                let vb = if rng.next() < 0.3 {
                    va
                } else {
                    v0 / (1.0 + mu_a + step)
                };
                lanes[j] = (v0, 1.0 / v0, va, vb);
                u[j] = 1e-3 * rng.next();
                let a = eos.cold_point(v0, va);
                cache[j] = match rng.next() {
                    x if x < 0.9 => [va, a.mu, a.pc, a.dpc],
                    x if x < 0.95 => [f64::NAN; 4],
                    _ => [va * (1.0 + 1e-12), a.mu, a.pc, a.dpc],
                };
            }
            let col = |f: fn(&(f64, f64, f64, f64)) -> f64| lanes.map(|l| f(&l));
            let (v0s, inv, va, vb) = (col(|l| l.0), col(|l| l.1), col(|l| l.2), col(|l| l.3));
            let input = Block {
                eos: &eos,
                mu_max,
                v0: &v0s,
                inv_v0: &inv,
                va: &va,
                vb: &vb,
            };
            let (mut u_out, mut p_out, mut c_out) = (u, [f64::NAN; 4], cache);
            let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            if block(simd, &input, &mut u_out, &mut p_out, &mut c_out) {
                accepted += 1;
                at_rest += (0..4).filter(|&j| va[j] == vb[j]).count();
                for j in 0..4 {
                    let (uj, pj, cj) = one(&eos, mu_max, lanes[j], u[j], cache[j])
                        .expect("an accepted lane has no fault");
                    assert_eq!(bits(&[u_out[j], p_out[j]]), bits(&[uj, pj]), "lane {j}");
                    assert_eq!(bits(&c_out[j]), bits(&cj), "cache of lane {j}");
                }
            } else {
                declined += 1;
                // Some lane is off the common path.
                let common = |j: usize| {
                    let b = eos.cold_point(v0s[j], vb[j]);
                    let moved_ok = cache[j][0] == va[j]
                        && (b.mu - cache[j][1]).abs() <= ISENTROPE_HERMITE_MAX_DMU;
                    one(&eos, mu_max, lanes[j], u[j], cache[j]).is_some()
                        && b.mu > 0.0
                        && (va[j] == vb[j] || moved_ok)
                };
                assert!(!(0..4).all(common), "a common block declined: {lanes:?}");
                assert_eq!(bits(&u_out), bits(&u));
                assert!(p_out.iter().all(|p| p.is_nan()));
                assert_eq!(bits(c_out.as_flattened()), bits(cache.as_flattened()));
            }
        }
        // Both outcomes, and accepted blocks with lanes at rest, must have been seen.
        assert!(
            accepted > 1000 && declined > 1000,
            "{accepted} accepted, {declined} declined"
        );
        assert!(at_rest > 1000, "{at_rest} accepted lanes at rest");
        eprintln!("{accepted} blocks accepted ({at_rest} lanes at rest), {declined} declined");
    }
}
