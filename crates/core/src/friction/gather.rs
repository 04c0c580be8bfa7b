//! The pair contacts of the tangential pass ([`super::tangential_pass`]) in gather form.
//!
//! A first sweep moves each pair's spring once, from the side of its lower slot, adds the
//! pair's tangential force, torque arm and heat to that slot's sums, and keeps them for the
//! partner: packed, one record per pair with a force, and an index from the pair's list
//! entry to it (so a pair out of contact costs its entry 4 bytes, not a record). A second
//! sweep adds to each slot the records of the pairs in which it is the upper slot, found
//! through the partner's entry (the mirror, found once per list build, [`Work`]). Both sweeps run on the model's pool over chunks of slots, the first over chunks of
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

/// An entry whose pair has no record.
const NONE: u32 = u32::MAX;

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
    /// The records of the pairs with a force, packed from their chunk's first (a chunk has
    /// room for a record per entry to a higher slot: `chunk_up`).
    terms: Vec<PairTerms>,
    /// Per chunk of [`CHUNK`] slots, its entries to a higher slot.
    chunk_up: Vec<u32>,
    /// Per entry to a higher slot: its record in `terms`, or [`NONE`].
    index: Vec<u32>,
    /// Per slot: the sums over the pairs in which it is the lower slot.
    own: Vec<PairTerms>,
    /// Per slot: its particle's [`Rec`].
    recs: Vec<Rec>,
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
        self.chunk_up.clear();
        for k in 0..n {
            if k % CHUNK == 0 {
                self.chunk_up.push(0);
            }
            for e in start[k] as usize..start[k + 1] as usize {
                let p = list[e] as usize;
                // A periodic image (p ≥ n) is the pair of k with its real slot, taken from
                // the lower slot's side as a real partner is.
                let l = lists.real_slot(list[e]);
                if l > k {
                    up += 1;
                    *self.chunk_up.last_mut().expect("a chunk") += 1;
                    continue;
                }
                if l == k || l >= n {
                    found = false;
                    continue;
                }
                down += 1;
                let row = &list[start[l] as usize..start[l + 1] as usize];
                let hit = if p < n {
                    row.binary_search(&(k as u32)).ok()
                } else {
                    mirror_image(lists, row, k, p)
                };
                match hit {
                    Some(q) => self.mirror[e] = start[l] + q as u32,
                    None => found = false,
                }
            }
        }
        self.symmetric = found && up == down;
        self.terms.clear();
        self.terms.resize(up, PairTerms::default());
        self.index.clear();
        self.index.resize(list.len(), NONE);
        self.own.clear();
        self.own.resize(n, PairTerms::default());
        self.layout = Some(key);
    }
}

/// In `row` (the list of slot l), the entry of the image of slot `k` that mirrors k's image
/// partner `p` (a ghost of l): the ghost of k with the opposite shift.
fn mirror_image(lists: &NeighbourLists, row: &[u32], k: usize, p: usize) -> Option<usize> {
    let n = lists.len();
    let s = lists.ghosts[p - n].shift;
    let back = [-s[0], -s[1], -s[2]];
    row.iter().position(|&q| {
        (q as usize) >= n && {
            let g = &lists.ghosts[q as usize - n];
            g.slot as usize == k && g.shift == back
        }
    })
}

/// What the first sweep reads of a slot's particle, packed (one or two cache lines per
/// partner instead of one per array).
#[derive(Debug, Clone, Copy, Default)]
struct Rec {
    /// Position, velocity p/m, r ω.
    x: Vector3<f64>,
    v: Vector3<f64>,
    spin: Vector3<f64>,
    /// q = (P + q_visc) V0, and K V0.
    q: f64,
    kv: f64,
    /// Radius and material.
    r: f64,
    material: u32,
}

/// The first sweep: the law of one pair, and the whole-row loop over a chunk of slots.
struct Sweep<'a> {
    friction: &'a Friction,
    input: &'a PassInput<'a>,
    lists: &'a NeighbourLists,
    recs: &'a [Rec],
    advance: Option<f64>,
}

impl Sweep<'_> {
    /// One chunk of slots: every entry to a higher slot gets its pair's record (or none),
    /// every slot its own sums. Returns the stored energy and the heat of the chunk. When
    /// advancing, the touching frictional pairs go through the law four at a time
    /// ([`Batch`]).
    fn rows(&self, part: Part) -> (f64, f64) {
        let lists = self.lists;
        let Part {
            slots,
            xi,
            terms,
            index,
            own,
            ..
        } = part;
        let (k0, e0) = (slots.start, lists.start[slots.start] as usize);
        let mut out = Out {
            terms,
            index,
            own,
            t0: part.t0,
            count: 0,
            stored: 0.0,
            heat: 0.0,
        };
        let (recs, geom) = (self.recs, self.input.geom);
        let n = lists.len();
        let mut b = Batch::default();
        for k in slots {
            out.own[k - k0] = PairTerms::default();
            let ri = &recs[k];
            for e in lists.start[k] as usize..lists.start[k + 1] as usize {
                let l = lists.list[e] as usize;
                // A periodic image's pair is taken from its real slots' lower one.
                if l <= k || (l >= n && lists.real_slot(l as u32) <= k) {
                    continue;
                }
                // Out of contact by the volume pass and without a spring: no record, and no
                // need to read the partner.
                if !geom.is_empty() && geom[e] == 0.0 && xi[e - e0] == Vector3::zeros() {
                    out.index[e - e0] = NONE;
                    continue;
                }
                let rj = &recs[l];
                let dx = ri.x - rj.x;
                let d2 = dx.norm_squared();
                let rs = ri.r + rj.r;
                let mu = self.friction.pair_mu(ri.material, rj.material);
                let Some(h) = self.advance.filter(|_| d2 < rs * rs && mu > 0.0) else {
                    let i = lists.order[k] as usize;
                    let j = lists.order[lists.real_slot(l as u32)] as usize;
                    match self.pair(i, j, dx, &mut xi[e - e0]) {
                        Some((s, t)) => out.put(k - k0, e - e0, s, t),
                        None => out.index[e - e0] = NONE,
                    }
                    continue;
                };
                let n = b.len;
                b.lane_of(n, (k - k0, e - e0), dx, d2);
                Batch::set(&mut b.v, n, ri.v - rj.v);
                Batch::set(&mut b.spin, n, ri.spin + rj.spin);
                Batch::set(&mut b.old, n, xi[e - e0]);
                b.rs[n] = rs;
                b.q[n] = ri.q + rj.q;
                b.mu[n] = mu;
                b.ratio[n] = self.friction.pair_ratio(ri.material, rj.material);
                b.kv[n] = ri.kv + rj.kv;
                b.len += 1;
                if b.len == LANES {
                    out.flush(&mut b, (h, self.back(h)), xi);
                }
            }
        }
        if let (Some(h), true) = (self.advance, b.len > 0) {
            out.flush(&mut b, (h, self.back(h)), xi);
        }
        (out.stored, out.heat)
    }

    /// How far behind the positions the middle of the step's drift lies, in units of the
    /// relative velocity: h/2 after a drift of h, 0 when the positions did not move
    /// ([`PassInput::mid_drift`]).
    #[inline(always)]
    fn back(&self, h: f64) -> f64 {
        if self.input.mid_drift {
            0.5 * h
        } else {
            0.0
        }
    }

    /// Pair (i, j) with spring `spring` (ξ of i against j), for what the batches do not
    /// take: a pair out of contact (whose spring, if any, gives its energy up as heat when
    /// advancing), a frictionless pair, and without `advance` the forces of the current
    /// springs (`dx`: c_i − c_j as the pass sees them). The pair's stored energy and record,
    /// `None` for a pair without either.
    #[inline(always)]
    fn pair(
        &self,
        i: usize,
        j: usize,
        dx: Vector3<f64>,
        spring: &mut Vector3<f64>,
    ) -> Option<(f64, PairTerms)> {
        let input = self.input;
        let props = input.props;
        let (ri, rj) = (props.radius[i], props.radius[j]);
        let d2 = dx.norm_squared();
        let rs = ri + rj;
        let old = *spring;
        if old == Vector3::zeros() {
            return None;
        }
        if d2 >= rs * rs {
            // Not touching: a spring left from a contact that ended gives its energy up.
            self.advance?;
            *spring = Vector3::zeros();
            let k_t = pair_stiffness(self.friction, props, i, j, 1.0 / rs);
            let heat = 0.5 * k_t * old.norm_squared();
            return Some((
                0.0,
                PairTerms {
                    heat,
                    ..PairTerms::default()
                },
            ));
        }
        if self.friction.pair_mu(props.material[i], props.material[j]) <= 0.0 {
            return None;
        }
        // Without advancing: the force of the spring as it is.
        let inv_rs = 1.0 / rs;
        let k_t = pair_stiffness(self.friction, props, i, j, inv_rs);
        let force = old * -k_t;
        let arm = dx.cross(&force) * inv_rs;
        let terms = PairTerms {
            force,
            arm,
            heat: 0.0,
        };
        Some((0.5 * k_t * old.norm_squared(), terms))
    }
}

/// A chunk of slots and its share of the first sweep's arrays.
struct Part<'s> {
    slots: Range<usize>,
    /// The chunk's first record in `Work::terms`.
    t0: usize,
    /// The springs, records and indices of the chunk's entries, and its slots' own sums.
    xi: &'s mut [Vector3<f64>],
    terms: &'s mut [PairTerms],
    index: &'s mut [u32],
    own: &'s mut [PairTerms],
}

/// Where the first sweep writes a chunk's records.
struct Out<'s> {
    terms: &'s mut [PairTerms],
    index: &'s mut [u32],
    own: &'s mut [PairTerms],
    /// The chunk's first record, and the records written so far.
    t0: usize,
    count: usize,
    stored: f64,
    heat: f64,
}

impl Out<'_> {
    /// The record `t` (stored energy `s`) of the pair at the chunk's entry `e` of its slot
    /// `k` (both counted from the chunk's first).
    #[inline(always)]
    fn put(&mut self, k: usize, e: usize, s: f64, t: PairTerms) {
        self.terms[self.count] = t;
        self.index[e] = (self.t0 + self.count) as u32;
        self.count += 1;
        let own = &mut self.own[k];
        own.force += t.force;
        own.arm += t.arm;
        own.heat += t.heat;
        self.stored += s;
        self.heat += t.heat;
    }

    /// Runs the law over batch `b` (step `h`, the drift's middle `back` behind, as
    /// [`Batch::run`]) and writes its lanes' springs and records.
    #[inline(always)]
    fn flush(&mut self, b: &mut Batch, (h, back): (f64, f64), xi: &mut [Vector3<f64>]) {
        b.pad();
        let d = b.run(h, back);
        for m in 0..b.len {
            let (k, e) = b.entry[m];
            xi[e] = Done::get(&d.xi, m);
            let t = PairTerms {
                force: Done::get(&d.force, m),
                arm: Done::get(&d.arm, m),
                heat: d.heat[m],
            };
            self.put(k, e, d.stored[m], t);
        }
        b.len = 0;
    }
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
    work.recs.resize(n, Rec::default());
    let props = input.props;
    let offset = &lists.offset;
    on_pool(input.pool, par, || {
        par::chunks1(
            par,
            &mut work.recs,
            |o, chunk| {
                for (m, rec) in chunk.iter_mut().enumerate() {
                    let i = lists.order[o + m] as usize;
                    let (r, material) = (props.radius[i], props.material[i]);
                    // With periodic axes, the position wrapped as at the list build (as the
                    // model's pair passes see it, `model/slots.rs`).
                    let x = match offset.get(o + m) {
                        Some(s) => input.position[i] - Vector3::from(*s),
                        None => input.position[i],
                    };
                    *rec = Rec {
                        x,
                        v: input.momentum[i] * props.inv_mass[i],
                        spin: input.angular_velocity[i] * r,
                        q: input.q(i),
                        kv: friction.bulk_modulus(material) * props.rest_volume[i],
                        r,
                        material,
                    };
                }
            },
            || (),
            |_, _| (),
        )
    });
    // The periodic images: their real slot's record, shifted by whole boxes.
    work.recs.truncate(n);
    for g in &lists.ghosts {
        let mut rec = work.recs[g.slot as usize];
        rec.x += Vector3::from(g.shift);
        work.recs.push(rec);
    }
    let sweep = Sweep {
        friction,
        input,
        lists,
        recs: &work.recs,
        advance,
    };
    // First sweep, over fixed chunks of slots with their entries.
    let parts = split(
        &lists.start,
        &mut springs.pair_xi,
        &mut work.terms,
        &mut work.index,
        &mut work.own,
        &work.chunk_up,
    );
    let sums: Vec<(f64, f64)> = on_pool(input.pool, par, || {
        use rayon::prelude::*;
        if par {
            parts.into_par_iter().map(|p| sweep.rows(p)).collect()
        } else {
            parts.into_iter().map(|p| sweep.rows(p)).collect()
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
        index,
        own,
        force,
        torque,
        heat,
        ..
    } = work;
    if !*symmetric {
        let records = Records { terms, index };
        scatter(
            lists,
            records,
            &input.props.radius,
            out.force,
            out.torque,
            u,
        );
        return energy;
    }
    let identity = lists.identity && out.force.len() == n;
    heat.resize(n, 0.0);
    let rows = Rows {
        lists,
        mirror,
        records: Records { terms, index },
        own,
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
                    let q = heat[if identity {
                        o + m
                    } else {
                        slot[o + m] as usize
                    }];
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

/// The first sweep's records and their index by list entry.
#[derive(Clone, Copy)]
struct Records<'a> {
    terms: &'a [PairTerms],
    index: &'a [u32],
}

impl Records<'_> {
    /// The record of the pair at entry `e` (of its lower slot's row), if it has one.
    #[inline(always)]
    fn of(&self, e: usize) -> Option<&PairTerms> {
        let r = self.index[e];
        (r != NONE).then(|| &self.terms[r as usize])
    }
}

/// The first sweep's chunks of [`CHUNK`] slots, each with its share of the springs `xs`,
/// the records `ts` (`chunk_up` of them a chunk), the indices `is` and the own sums `os`.
fn split<'s>(
    start: &[u32],
    mut xs: &'s mut [Vector3<f64>],
    mut ts: &'s mut [PairTerms],
    mut is: &'s mut [u32],
    mut os: &'s mut [PairTerms],
    chunk_up: &[u32],
) -> Vec<Part<'s>> {
    let n = os.len();
    let mut parts = Vec::with_capacity(n.div_ceil(CHUNK));
    let mut t0 = 0;
    for (c, k0) in (0..n).step_by(CHUNK).enumerate() {
        let k1 = (k0 + CHUNK).min(n);
        let len = (start[k1] - start[k0]) as usize;
        let up = chunk_up[c] as usize;
        let (xi, xb) = std::mem::take(&mut xs).split_at_mut(len);
        let (terms, tb) = std::mem::take(&mut ts).split_at_mut(up);
        let (index, ib) = std::mem::take(&mut is).split_at_mut(len);
        let (own, ob) = std::mem::take(&mut os).split_at_mut(k1 - k0);
        parts.push(Part {
            slots: k0..k1,
            t0,
            xi,
            terms,
            index,
            own,
        });
        (xs, ts, is, os) = (xb, tb, ib, ob);
        t0 += up;
    }
    parts
}

/// What the second sweep reads.
struct Rows<'a> {
    lists: &'a NeighbourLists,
    mirror: &'a [u32],
    records: Records<'a>,
    own: &'a [PairTerms],
    radius: &'a [f64],
}

impl Rows<'_> {
    /// Each slot's tangential force, torque and heat into slot-ordered `force`, `torque` and
    /// `heat`: its own sums, then the records of its row's lower partners in row order.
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
                    let own = &self.own[k];
                    let (mut sf, mut sa, mut sq) = (own.force, own.arm, own.heat);
                    let row = start[k] as usize..start[k + 1] as usize;
                    for e in row.clone() {
                        if list[e] as usize >= k {
                            break;
                        }
                        if let Some(p) = self.records.of(self.mirror[e] as usize) {
                            sf -= p.force;
                            sa += p.arm;
                            sq += p.heat;
                        }
                    }
                    // Periodic images (the row's tail, slots ≥ n) of lower real slots.
                    if !self.lists.ghosts.is_empty() {
                        let n = order.len();
                        for e in row {
                            let p = list[e];
                            if (p as usize) < n || self.lists.real_slot(p) >= k {
                                continue;
                            }
                            if let Some(p) = self.records.of(self.mirror[e] as usize) {
                                sf -= p.force;
                                sa += p.arm;
                                sq += p.heat;
                            }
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
    records: Records,
    radius: &[f64],
    force: &mut [Vector3<f64>],
    torque: &mut [Vector3<f64>],
    u: &mut [f64],
) {
    for k in 0..lists.len() {
        let i = lists.order[k] as usize;
        for e in lists.start[k] as usize..lists.start[k + 1] as usize {
            let l = lists.real_slot(lists.list[e]);
            if l <= k {
                continue;
            }
            let j = lists.order[l] as usize;
            let Some(p) = records.of(e) else {
                continue;
            };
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
