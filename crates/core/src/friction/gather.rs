//! The pair contacts of the tangential pass ([`super::tangential_pass`]) in gather form.
//!
//! A first sweep moves each pair's spring once, from the side of its lower slot, and writes
//! the pair's tangential force on that slot's particle, its torque arm and its heat beside
//! the pair's list entry. A second sweep gives each slot the sums over its own row, taking
//! the partner's entry (found once per list build, [`Work`]) for a pair seen from its upper
//! side. Both sweeps run on the model's pool over chunks of slots, the first over chunks of
//! a fixed length, and every sum runs in row order or in chunk order: the forces, torques,
//! heats and energies do not depend on the thread count.
//!
//! The kernel is the law of `docs/MODEL.md` §Friction, written so that a sticking contact
//! takes no square root and its divisions do not wait on each other. With d = c_i − c_j,
//! r_s = r_i + r_j and the contact point where the shrunk spheres touch (lever arms
//! r_i |d|/r_s and r_j |d|/r_s):
//!
//! ```text
//! m   = d − v_ij h/2                               the middle of the drift
//! v_t = v_rel − m (m·v_rel)/|m|²,  v_rel = v_ij − ((r_i ω_i + r_j ω_j)/r_s) × m
//! ξ'  = (ξ − d (d·ξ)/|d|²) (1 − c)^(−1/2),  c = (d·ξ)²/(|d|² |ξ|²)   (the re-projection)
//! τ_i = −(d × F_t) r_i/r_s,  τ_j = −(d × F_t) r_j/r_s
//! ```
//!
//! which are the unit-normal forms with the lengths cancelled. Below c = 10⁻⁶ the scale
//! (1 − c)^(−1/2) is its series 1 + c/2 + 3c²/8, whose remainder (< 5c³/16 ≈ 3·10⁻¹⁹) is below
//! the rounding of a double; above it the scale is computed as √(|ξ|²/|ξ'|²).

use super::lanes::{Batch, Done, LANES};
use super::pass::{pair_stiffness, PassInput, PassOutput};
use super::Friction;
use crate::neighbours::NeighbourLists;
use crate::parallel::chunks as par;
use crate::parallel::{on_pool, runs_parallel};
use crate::rotation::{Springs, TangentialEnergy};
use nalgebra::Vector3;
use std::ops::Range;

/// Slots per chunk of the first sweep. Fixed, so that its partial sums of the stored energy
/// and the heat, added in chunk order, are the same for any thread count.
const CHUNK: usize = 512;

/// Below this share c of a spring's length along the new normal, the re-projection's scale
/// (1 − c)^(−1/2) is taken from its series (see the module's documentation).
const SERIES_BELOW: f64 = 1e-6;

/// What the first sweep writes for a pair, beside the entry of its lower slot.
#[derive(Debug, Clone, Copy, Default)]
struct PairTerms {
    /// Tangential force on the lower slot's particle [N] (the partner gets its negative).
    force: Vector3<f64>,
    /// (d × F_t)/r_s [N]: the torque on either particle is −r times it.
    arm: Vector3<f64>,
    /// The slip's heat, or the energy a spring gives up when its contact ends [J]: half to
    /// each particle.
    heat: f64,
}

/// The gather form's buffers, kept from pass to pass (by the stepper that runs the pass).
#[derive(Debug, Default)]
pub struct Work {
    /// The lists' build count, entry count and slot count the mirror was found for.
    layout: Option<(u64, usize, usize)>,
    /// For an entry e of slot k's row that names a slot l < k, the entry of l's row that
    /// names k (unused for the other entries).
    mirror: Vec<u32>,
    /// Whether every entry has its mirror (a list of candidates is symmetric); if not, the
    /// second sweep runs as a serial scatter.
    symmetric: bool,
    terms: Vec<PairTerms>,
    /// Slot-ordered sums, for particles not numbered as slots.
    force: Vec<Vector3<f64>>,
    torque: Vec<Vector3<f64>>,
    heat: Vec<f64>,
}

impl Work {
    /// Finds the mirror entries of `lists` (built `builds` times), unless known already.
    fn align(&mut self, lists: &NeighbourLists, builds: u64) {
        let (start, list, n) = (&lists.start, &lists.list, lists.len());
        let key = (builds, list.len(), n);
        if self.layout == Some(key) {
            return;
        }
        self.mirror.clear();
        self.mirror.resize(list.len(), u32::MAX);
        let (mut up, mut down) = (0usize, 0usize);
        let mut found = true;
        for k in 0..n {
            for e in start[k] as usize..start[k + 1] as usize {
                let l = list[e] as usize;
                if l > k {
                    up += 1;
                    continue;
                }
                if l == k || l >= n {
                    found = false;
                    continue;
                }
                down += 1;
                let row = &list[start[l] as usize..start[l + 1] as usize];
                match row.binary_search(&(k as u32)) {
                    Ok(p) => self.mirror[e] = start[l] + p as u32,
                    Err(_) => found = false,
                }
            }
        }
        self.symmetric = found && up == down;
        self.terms.clear();
        self.terms.resize(list.len(), PairTerms::default());
        self.layout = Some(key);
    }
}

/// The first sweep: the law of one pair, and the whole-row loop over a chunk of slots.
struct Sweep<'a> {
    friction: &'a Friction,
    input: &'a PassInput<'a>,
    lists: &'a NeighbourLists,
    advance: Option<f64>,
}

impl Sweep<'_> {
    /// Slots `slots`, whose entries (from `start[slots.start]` on) are `xi` and `terms`:
    /// every entry to a higher slot gets its pair's terms. Returns the stored energy and
    /// the heat of the chunk. When advancing, the touching frictional pairs go through the
    /// law four at a time ([`lanes::Batch`]).
    fn rows(
        &self,
        slots: Range<usize>,
        xi: &mut [Vector3<f64>],
        terms: &mut [PairTerms],
    ) -> (f64, f64) {
        let lists = self.lists;
        let e0 = lists.start[slots.start] as usize;
        let (mut stored, mut heat) = (0.0, 0.0);
        let input = self.input;
        let (x, p, w, props) = (
            input.position,
            input.momentum,
            input.angular_velocity,
            input.props,
        );
        let mut b = Batch::default();
        for k in slots {
            let i = lists.order[k] as usize;
            let (ri, mi) = (props.radius[i], props.material[i]);
            let (vi, si) = (p[i] * props.inv_mass[i], w[i] * ri);
            let (qi, kvi) = (input.q(i), self.friction.bulk_modulus(mi) * props.rest_volume[i]);
            for e in lists.start[k] as usize..lists.start[k + 1] as usize {
                let l = lists.list[e] as usize;
                if l <= k {
                    continue;
                }
                let j = lists.order[l] as usize;
                let dx = x[i] - x[j];
                let d2 = dx.norm_squared();
                let rs = ri + props.radius[j];
                let mj = props.material[j];
                let mu = self.friction.pair_mu(mi, mj);
                let Some(h) = self.advance.filter(|_| d2 < rs * rs && mu > 0.0) else {
                    let (s, t) = self.pair(i, j, &mut xi[e - e0]);
                    terms[e - e0] = t;
                    stored += s;
                    heat += t.heat;
                    continue;
                };
                let n = b.len;
                b.lane_of(n, e - e0, dx, d2);
                Batch::set(&mut b.v, n, vi - p[j] * props.inv_mass[j]);
                Batch::set(&mut b.spin, n, si + w[j] * props.radius[j]);
                Batch::set(&mut b.old, n, xi[e - e0]);
                b.rs[n] = rs;
                b.q[n] = qi + input.q(j);
                b.mu[n] = mu;
                b.ratio[n] = self.friction.pair_ratio(mi, mj);
                b.kv[n] = kvi + self.friction.bulk_modulus(mj) * props.rest_volume[j];
                b.len += 1;
                if b.len == LANES {
                    flush(&mut b, h, xi, terms, &mut stored, &mut heat);
                }
            }
        }
        if let (Some(h), true) = (self.advance, b.len > 0) {
            flush(&mut b, h, xi, terms, &mut stored, &mut heat);
        }
        (stored, heat)
    }

    /// Pair (i, j) with spring `spring` (ξ of i against j), moved on when advancing: the
    /// pair's stored energy and terms.
    #[inline(always)]
    fn pair(&self, i: usize, j: usize, spring: &mut Vector3<f64>) -> (f64, PairTerms) {
        let input = self.input;
        let props = input.props;
        let (ri, rj) = (props.radius[i], props.radius[j]);
        let dx = input.position[i] - input.position[j];
        let d2 = dx.norm_squared();
        let rs = ri + rj;
        let old = *spring;
        if d2 >= rs * rs {
            // Not touching: a spring left from a contact that ended gives its energy up.
            if self.advance.is_some() && old != Vector3::zeros() {
                *spring = Vector3::zeros();
                let k_t = pair_stiffness(self.friction, props, i, j, 1.0 / rs);
                let heat = 0.5 * k_t * old.norm_squared();
                return (0.0, PairTerms { heat, ..PairTerms::default() });
            }
            return (0.0, PairTerms::default());
        }
        let mu = self.friction.pair_mu(props.material[i], props.material[j]);
        if mu <= 0.0 {
            return (0.0, PairTerms::default());
        }
        let inv_rs = 1.0 / rs;
        let k_t = pair_stiffness(self.friction, props, i, j, inv_rs);
        let f_n = 3.0 * d2 * (inv_rs * inv_rs * inv_rs) * (input.q(i) + input.q(j));
        let limit = mu * f_n.max(0.0) / k_t;
        let (xi, heat) = match self.advance {
            Some(h) => {
                let v_t = self.tangential_velocity(i, j, dx, inv_rs, h);
                let (xi, heat) = advance(old, dx, d2, v_t * h, limit, k_t);
                *spring = xi;
                (xi, heat)
            }
            None => (old, 0.0),
        };
        let force = xi * -k_t;
        let arm = dx.cross(&force) * inv_rs;
        let terms = PairTerms { force, arm, heat };
        (0.5 * k_t * xi.norm_squared(), terms)
    }

    /// The contact points' relative tangential velocity at the middle of the drift
    /// (positions h/2 back along the momenta), so that the spring's increment is
    /// time-symmetric.
    #[inline(always)]
    fn tangential_velocity(
        &self,
        i: usize,
        j: usize,
        dx: Vector3<f64>,
        inv_rs: f64,
        h: f64,
    ) -> Vector3<f64> {
        let input = self.input;
        let (props, p, w) = (input.props, input.momentum, input.angular_velocity);
        let v_ij = p[i] * props.inv_mass[i] - p[j] * props.inv_mass[j];
        let mid = dx - v_ij * (0.5 * h);
        let inv_m2 = 1.0 / mid.norm_squared();
        let spin = (w[i] * props.radius[i] + w[j] * props.radius[j]) * inv_rs;
        let v_rel = v_ij - spin.cross(&mid);
        v_rel - mid * (mid.dot(&v_rel) * inv_m2)
    }
}

/// Runs the law over batch `b` (step `h`) and writes its lanes' springs and terms.
#[inline(always)]
fn flush(
    b: &mut Batch,
    h: f64,
    xi: &mut [Vector3<f64>],
    terms: &mut [PairTerms],
    stored: &mut f64,
    heat: &mut f64,
) {
    b.pad();
    let d = b.run(h);
    for k in 0..b.len {
        let e = b.entry[k];
        xi[e] = Done::get(&d.xi, k);
        terms[e] = PairTerms {
            force: Done::get(&d.force, k),
            arm: Done::get(&d.arm, k),
            heat: d.heat[k],
        };
        *stored += d.stored[k];
        *heat += d.heat[k];
    }
    b.len = 0;
}

/// The spring `old` rotated into the tangent plane of normal `dx` (|dx|² = `d2`) at its
/// length, moved by `slide` (its part in that plane) and held to the Coulomb limit `limit`
/// (a length): the new spring and the slip's heat (as in `Contact::advance` of the pass).
#[inline(always)]
fn advance(
    old: Vector3<f64>,
    dx: Vector3<f64>,
    d2: f64,
    slide: Vector3<f64>,
    limit: f64,
    k_t: f64,
) -> (Vector3<f64>, f64) {
    let inv_d2 = 1.0 / d2;
    let len2 = old.norm_squared();
    let mut xi = old;
    if len2 > 0.0 {
        let s = dx.dot(&old);
        xi -= dx * (s * inv_d2);
        let c = s * s * inv_d2 / len2;
        if c < SERIES_BELOW {
            xi *= 1.0 + c * (0.5 + 0.375 * c);
        } else {
            let projected2 = xi.norm_squared();
            if projected2 > 0.0 {
                xi *= (len2 / projected2).sqrt();
            }
        }
    }
    xi += slide - dx * (dx.dot(&slide) * inv_d2);
    let stretch2 = xi.norm_squared();
    if stretch2 > limit * limit {
        // The heat of the return map, k_t (|ξ_old| + |ξ_c|)/2 (|ξ| − |ξ_c|): see
        // `Contact::advance`.
        let (len, stretch) = (len2.sqrt(), stretch2.sqrt());
        let heat = 0.5 * k_t * (len + limit) * (stretch - limit);
        xi *= limit / stretch;
        return (xi, heat);
    }
    (xi, 0.0)
}

/// The pair contacts of [`super::tangential_pass`]: writes (overwrites) every particle's
/// tangential force and torque from its pairs into `out`, adds the pairs' heat to `u`, and
/// moves the springs on when `advance`. Returns the pairs' stored energy and heat.
pub(super) fn pair_pass(
    friction: &Friction,
    springs: &mut Springs,
    input: &PassInput,
    advance: Option<f64>,
    u: &mut [f64],
    out: &mut PassOutput,
) -> TangentialEnergy {
    let lists = input.lists;
    let n = lists.len();
    let work = &mut *out.work;
    if n == 0 || springs.pair_xi.len() != lists.list.len() {
        // Springs not laid out for these lists yet (no advance so far): none is loaded.
        return TangentialEnergy::default();
    }
    work.align(lists, input.builds);
    let par = runs_parallel(input.pool, n);
    let sweep = Sweep {
        friction,
        input,
        lists,
        advance,
    };
    // First sweep, over fixed chunks of slots with their entries.
    let start = &lists.start;
    let mut parts = Vec::with_capacity(n.div_ceil(CHUNK));
    let (mut xs, mut ts) = (&mut springs.pair_xi[..], &mut work.terms[..]);
    for k0 in (0..n).step_by(CHUNK) {
        let k1 = (k0 + CHUNK).min(n);
        let len = (start[k1] - start[k0]) as usize;
        let (xa, xb) = std::mem::take(&mut xs).split_at_mut(len);
        let (ta, tb) = std::mem::take(&mut ts).split_at_mut(len);
        parts.push((k0..k1, xa, ta));
        (xs, ts) = (xb, tb);
    }
    let sums: Vec<(f64, f64)> = on_pool(input.pool, par, || {
        use rayon::prelude::*;
        if par {
            parts
                .into_par_iter()
                .map(|(r, x, t)| sweep.rows(r, x, t))
                .collect()
        } else {
            parts
                .into_iter()
                .map(|(r, x, t)| sweep.rows(r, x, t))
                .collect()
        }
    });
    let mut energy = TangentialEnergy::default();
    for (s, h) in sums {
        energy.stored += s;
        energy.heat += h;
    }
    // Second sweep: each slot's sums over its row.
    let Work {
        mirror,
        symmetric,
        terms,
        force,
        torque,
        heat,
        ..
    } = work;
    if !*symmetric {
        scatter(lists, terms, &input.props.radius, out.force, out.torque, u);
        return energy;
    }
    let identity = lists.identity && out.force.len() == n;
    heat.resize(n, 0.0);
    let rows = Rows {
        lists,
        mirror,
        terms,
        radius: &input.props.radius,
    };
    on_pool(input.pool, par, || {
        if identity {
            rows.sums(par, out.force, out.torque, heat);
        } else {
            force.resize(n, Vector3::zeros());
            torque.resize(n, Vector3::zeros());
            rows.sums(par, force, torque, heat);
            par::gather(par, out.force, force, &lists.slot);
            par::gather(par, out.torque, torque, &lists.slot);
        }
        let (heat, slot) = (&heat[..], &lists.slot);
        par::chunks1(
            par,
            u,
            |o, us| {
                for (m, u) in us.iter_mut().enumerate() {
                    let q = heat[if identity { o + m } else { slot[o + m] as usize }];
                    if q != 0.0 {
                        *u += q;
                    }
                }
            },
            || (),
            |_, _| (),
        );
    });
    energy
}

/// What the second sweep reads.
struct Rows<'a> {
    lists: &'a NeighbourLists,
    mirror: &'a [u32],
    terms: &'a [PairTerms],
    radius: &'a [f64],
}

impl Rows<'_> {
    /// Each slot's tangential force, torque and heat, summed over its row in row order,
    /// into slot-ordered `force`, `torque` and `heat`.
    fn sums(
        &self,
        par: bool,
        force: &mut [Vector3<f64>],
        torque: &mut [Vector3<f64>],
        heat: &mut [f64],
    ) {
        let (start, list, order) = (&self.lists.start, &self.lists.list, &self.lists.order);
        par::chunks3(
            par,
            force,
            torque,
            heat,
            |o, fs, ts, hs| {
                for (m, ((f, t), q)) in fs.iter_mut().zip(ts.iter_mut()).zip(hs).enumerate() {
                    let k = o + m;
                    let (mut sf, mut sa, mut sq) = (Vector3::zeros(), Vector3::zeros(), 0.0);
                    for e in start[k] as usize..start[k + 1] as usize {
                        if list[e] as usize > k {
                            let p = &self.terms[e];
                            sf += p.force;
                            sa += p.arm;
                            sq += p.heat;
                        } else {
                            let p = &self.terms[self.mirror[e] as usize];
                            sf -= p.force;
                            sa += p.arm;
                            sq += p.heat;
                        }
                    }
                    *f = sf;
                    *t = sa * -self.radius[order[k] as usize];
                    *q = 0.5 * sq;
                }
            },
            || (),
            |_, _| (),
        );
    }
}

/// The second sweep as a serial scatter, for lists in which some pair is seen from one side
/// only.
fn scatter(
    lists: &NeighbourLists,
    terms: &[PairTerms],
    radius: &[f64],
    force: &mut [Vector3<f64>],
    torque: &mut [Vector3<f64>],
    u: &mut [f64],
) {
    for k in 0..lists.len() {
        let i = lists.order[k] as usize;
        for e in lists.start[k] as usize..lists.start[k + 1] as usize {
            let l = lists.list[e] as usize;
            if l <= k {
                continue;
            }
            let j = lists.order[l] as usize;
            let p = &terms[e];
            force[i] += p.force;
            force[j] -= p.force;
            torque[i] -= p.arm * radius[i];
            torque[j] -= p.arm * radius[j];
            if p.heat != 0.0 {
                u[i] += 0.5 * p.heat;
                u[j] += 0.5 * p.heat;
            }
        }
    }
}
