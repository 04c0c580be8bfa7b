//! Pass 3: the forces and volume rates ([`Model::forces`]), and the kicks and drift.

use super::near::runs;
use super::slots::{fill_ghosts, pack_positions, Slots};
use super::walls::{walls_touched, WallCandidates};
use super::{Eval, IsentropeCache, Model, ROW_BLOCK};
use crate::contact::{wall_volume_change, Wall};
use crate::error::Result;
use crate::neighbours::NeighbourLists;
use crate::parallel::chunks as par;
use crate::parallel::on_pool;
use crate::simd::{pair_rows, Simd};
use nalgebra::Vector3;

impl Model {
    /// The symplectic steppers' isentrope step, pressures and forces after a drift:
    /// [`Model::advance_isentropic_pressures`] then [`Model::forces`] without rates, with the
    /// same results. When the particles are numbered as slots and the pair geometry of `pos`
    /// is cached (a volume pass at `pos` came last), the isentrope pass also writes q = P V0
    /// into the packed records, so the force pass makes no pass of its own for them.
    #[allow(clippy::too_many_arguments)]
    pub fn isentrope_forces(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &[Vector3<f64>],
        v_old: &[f64],
        cache: &mut IsentropeCache,
        u: &mut [f64],
        time: f64,
        ev: &mut Eval,
    ) -> Result<()> {
        let q_in_records = self.isentrope_pressures(pos, v_old, cache, u, time, ev)?;
        self.forces_after_isentrope(pos, mom, q_in_records, ev);
        Ok(())
    }

    /// The first half of [`Model::isentrope_forces`]: the isentrope step and its pressures.
    /// Returns whether it wrote q = P V0 into the packed records, which
    /// [`Model::forces_after_isentrope`] then takes. A frictional sub-step runs its tangential
    /// pass between the two halves, so that the normal forces are computed once, after the
    /// slip's heat.
    pub fn isentrope_pressures(
        &mut self,
        pos: &[Vector3<f64>],
        v_old: &[f64],
        cache: &mut IsentropeCache,
        u: &mut [f64],
        time: f64,
        ev: &mut Eval,
    ) -> Result<bool> {
        let n = self.props.len();
        let lists = self.search.lists();
        let q_in_records = lists.identity
            && lists.len() == n
            && self.slots.geom_for == Some((pos.as_ptr() as usize, pos.len()))
            && self.slots.geom.len() == lists.list.len()
            && self.slots.xr.len() == n + lists.ghosts.len()
            && self.slots.v0.len() == n + lists.ghosts.len()
            && ev.force.len() == n;
        self.isentrope_pass(v_old, cache, u, time, ev, q_in_records)?;
        Ok(q_in_records)
    }

    /// The second half of [`Model::isentrope_forces`]: the normal forces at `pos` from the
    /// pressures in `ev`; `q_in_records` as [`Model::isentrope_pressures`] returned it, or
    /// false when the pressures changed since (a [`Model::pressures`] call).
    pub fn forces_after_isentrope(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &[Vector3<f64>],
        q_in_records: bool,
        ev: &mut Eval,
    ) {
        self.force_pass(pos, mom, false, q_in_records, ev);
    }

    /// The symplectic steppers' kick and drift in one sweep: p ← p + (F + m g) h_kick, then
    /// c ← c + p h_drift/m (in parallel for large scenes; each particle on its own).
    pub fn kick_drift(
        &self,
        pos: &mut [Vector3<f64>],
        mom: &mut [Vector3<f64>],
        force: &[Vector3<f64>],
        h_kick: f64,
        h_drift: f64,
    ) {
        let par = self.parallel(pos.len());
        let (inv_m, props) = (&self.props.inv_mass, &self.props);
        on_pool(&self.pool, par, || {
            par::chunks2(
                par,
                pos,
                mom,
                |o, xs, ps| {
                    for (m, (x, p)) in xs.iter_mut().zip(ps.iter_mut()).enumerate() {
                        *p += props.with_gravity(o + m, force[o + m]) * h_kick;
                        *x += *p * (inv_m[o + m] * h_drift);
                    }
                },
                || (),
                |_, _| (),
            )
        });
    }

    /// The kick p ← p + (F + m g) h (in parallel for large scenes).
    pub fn kick(&self, mom: &mut [Vector3<f64>], force: &[Vector3<f64>], h: f64) {
        let par = self.parallel(mom.len());
        let props = &self.props;
        on_pool(&self.pool, par, || {
            par::chunks1(
                par,
                mom,
                |o, ps| {
                    for (m, p) in ps.iter_mut().enumerate() {
                        *p += props.with_gravity(o + m, force[o + m]) * h;
                    }
                },
                || (),
                |_, _| (),
            )
        });
    }

    /// Pass 3: forces and, when `with_rate`, the volume rates V' for momenta `mom`.
    ///
    /// `ev` must hold the volumes, contacts and pressures at `pos`, so `pos` are the positions
    /// of the last [`Model::volumes`] call; when they are that very slice, the pair geometry
    /// computed there (packed positions, 3 d/(r_i + r_j)³ per pair) is reused rather than
    /// recomputed: no square root or division here.
    ///
    /// Non-conservative forces (paper eq. 5's f(t)) enter here as an extra pressure that acts
    /// only in compression; see the dissipation issue. The conservative model has none.
    pub fn forces(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &[Vector3<f64>],
        with_rate: bool,
        ev: &mut Eval,
    ) {
        self.force_pass(pos, mom, with_rate, false, ev)
    }

    /// [`Model::forces`]; `q_in_records` when the isentrope pass has written q = P V0 into
    /// the packed records already ([`Model::isentrope_forces`]).
    ///
    /// The mode is chosen once, here: with the pair geometry of `pos` cached by the volume
    /// pass and no rates (the symplectic steppers) the vector rows of
    /// [`pair_rows::force_rows`] run; otherwise the scalar pair loop
    /// ([`ForceInputs::pairs`]), compiled once per combination of cached geometry, rates and
    /// walls.
    pub(super) fn force_pass(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &[Vector3<f64>],
        with_rate: bool,
        q_in_records: bool,
        ev: &mut Eval,
    ) {
        let n = self.props.len();
        let par = self.parallel(n);
        let Model {
            props,
            walls,
            search,
            slots,
            wall_candidates,
            pool,
            simd,
            near,
            ..
        } = self;
        let simd = *simd;
        // Candidates found for other lists than the current ones would be wrong: then every
        // slot tests every wall.
        let every_slot = WallCandidates::default();
        let wall_candidates = if wall_candidates.current(&**search, walls) {
            &*wall_candidates
        } else {
            &every_slot
        };
        on_pool(pool, par, || {
            let lists = search.lists();
            let cached = slots.geom_for == Some((pos.as_ptr() as usize, pos.len()))
                && slots.geom.len() == lists.list.len();
            // The symplectic steppers' case: geometry from the volume pass, no rates.
            let symplectic = cached && !with_rate;
            // Particles numbered as slots (`Model::relabel`): the pass reads the counts from
            // `ev` and writes the forces (and rates) there, without gathers.
            let identity = lists.identity && ev.force.len() == n;
            let inputs = ForceSetup {
                par,
                pos,
                mom,
                radius: &props.radius,
                rest_volume: &props.rest_volume,
                inv_mass: &props.inv_mass,
                pressure: &ev.pressure,
                contacts: &ev.contacts,
                order: &lists.order,
                offset: &lists.offset,
                ghosts: lists.ghosts.len(),
                cached,
                with_rate,
                q_in_records,
                identity,
            };
            inputs.prepare(slots);
            fill_ghosts(slots, lists);
            let Eval {
                force: ev_force,
                volume_rate: ev_rate,
                contacts: ev_contacts,
                ..
            } = ev;
            let (force_out, cnt) = if identity {
                (&mut *ev_force, &*ev_contacts)
            } else {
                slots.force.resize(n, Vector3::zeros());
                (&mut slots.force, &slots.contacts)
            };
            // After the near filter's pass a slot that is not near keeps the zero force that
            // pass wrote (`near.rs`).
            let skip = near.live && near.passes > 0 && identity;
            let k = ForceInputs {
                near: skip.then_some(&near.flags[..]),
                walls,
                radius: &props.radius,
                lists,
                wall_candidates,
                xr: &slots.xr,
                q: &slots.q,
                v0s: &slots.v0,
                vel: &slots.vel,
                geom: &slots.geom,
                cnt,
                simd,
            };
            if symplectic {
                k.symplectic(par, force_out);
            } else if with_rate {
                // Without `with_rate` the rates are not kept (`Eval::volume_rate`).
                let rate_out = if identity {
                    &mut *ev_rate
                } else {
                    slots.rate.resize(n, 0.0);
                    &mut slots.rate
                };
                match cached {
                    true => k.pairs::<true, true>(par, force_out, rate_out),
                    false => k.pairs::<false, true>(par, force_out, rate_out),
                }
            } else {
                // Not cached: a symplectic pass would have taken the rows above.
                k.pairs::<false, false>(par, force_out, &mut []);
            }
            if identity {
                return;
            }
            par::gather(par, ev_force, &slots.force, &lists.slot);
            // Without rates `ev.volume_rate` keeps what it held (it is "only filled when
            // requested"): zeroing it was a pass over 8 B per particle that no reader needs.
            if with_rate {
                par::gather(par, ev_rate, &slots.rate, &lists.slot);
            }
        });
    }
}

/// What a force pass reads to fill the slot-ordered inputs of its pair loop.
struct ForceSetup<'a> {
    par: bool,
    pos: &'a [Vector3<f64>],
    mom: &'a [Vector3<f64>],
    radius: &'a [f64],
    rest_volume: &'a [f64],
    inv_mass: &'a [f64],
    pressure: &'a [f64],
    contacts: &'a [u32],
    order: &'a [u32],
    /// Periodic boundaries: `NeighbourLists::offset`, and the ghost count.
    offset: &'a [[f64; 3]],
    ghosts: usize,
    cached: bool,
    with_rate: bool,
    q_in_records: bool,
    identity: bool,
}

impl ForceSetup<'_> {
    /// The slot-ordered inputs: rest volumes, positions (unless cached), q = P V0, the
    /// contact counts (unless the volume pass left them or the pass reads `ev`'s), and with
    /// rates the velocities.
    fn prepare(&self, slots: &mut Slots) {
        let (n, par, order) = (self.order.len(), self.par, self.order);
        if slots.v0.len() != n + self.ghosts {
            slots.v0.resize(n, 0.0);
            par::gather(par, &mut slots.v0, self.rest_volume, order);
        }
        if !self.cached {
            pack_positions(
                par,
                &mut slots.xr,
                self.pos,
                self.radius,
                order,
                self.offset,
            );
        }
        // q = P V0 per slot. The symplectic steppers' force rows read it from the fourth
        // lane of the packed positions (`pair_rows::force_rows`), where the radius was:
        // every volume pass packs the radii again.
        let (pr, v0s) = (self.pressure, &slots.v0);
        if self.cached && !self.with_rate {
            // With `q_in_records` the isentrope pass wrote them, from these pressures.
            if !self.q_in_records {
                par::chunks1(
                    par,
                    &mut slots.xr[..n],
                    |o, chunk| {
                        for (m, x) in chunk.iter_mut().enumerate() {
                            x[3] = pr[order[o + m] as usize] * v0s[o + m];
                        }
                    },
                    || (),
                    |_, _| (),
                );
            }
        } else {
            slots.q.resize(n, 0.0);
            par::chunks1(
                par,
                &mut slots.q,
                |o, chunk| {
                    for (m, q) in chunk.iter_mut().enumerate() {
                        *q = pr[order[o + m] as usize] * v0s[o + m];
                    }
                },
                || (),
                |_, _| (),
            );
        }
        if !self.cached && !self.identity {
            // With the geometry cached, `slots.contacts` holds this evaluation's counts
            // already: the volume pass wrote them (and `ev.contacts` from them).
            slots.contacts.resize(n, 0);
            par::gather(par, &mut slots.contacts, self.contacts, order);
        }
        if self.with_rate {
            slots.vel.resize(n, Vector3::zeros());
            let (mom, inv_mass) = (self.mom, self.inv_mass);
            par::chunks1(
                par,
                &mut slots.vel,
                |o, chunk| {
                    for (m, v) in chunk.iter_mut().enumerate() {
                        let i = order[o + m] as usize;
                        *v = mom[i] * inv_mass[i];
                    }
                },
                || (),
                |_, _| (),
            );
        }
    }
}

/// The slot-ordered inputs of a force pass's pair loop.
struct ForceInputs<'a> {
    /// The near filter's flags, when the symplectic pass skips the slots that are not near.
    near: Option<&'a [u8]>,
    walls: &'a [Wall],
    /// Radii in the model's numbering.
    radius: &'a [f64],
    lists: &'a NeighbourLists,
    wall_candidates: &'a WallCandidates,
    /// Packed positions; the fourth lane holds the radius, or q in the symplectic pass.
    xr: &'a [[f64; 4]],
    q: &'a [f64],
    v0s: &'a [f64],
    vel: &'a [Vector3<f64>],
    geom: &'a [f64],
    /// Contact counts per slot.
    cnt: &'a [u32],
    simd: Simd,
}

impl ForceInputs<'_> {
    /// The symplectic steppers' pass: the vector rows over the cached geometry with q in the
    /// records, then the walls' terms for the candidates in contact.
    fn symplectic(&self, par: bool, force_out: &mut [Vector3<f64>]) {
        let (lists, xr, cnt, walls) = (self.lists, self.xr, self.cnt, self.walls);
        par::chunks1(
            par,
            force_out,
            |o_chunk, force_chunk| {
                for (b, force) in force_chunk.chunks_mut(ROW_BLOCK).enumerate() {
                    let o = o_chunk + b * ROW_BLOCK;
                    let rows = pair_rows::Rows {
                        start: &lists.start,
                        list: &lists.list,
                        xr,
                    };
                    match self.near {
                        None => pair_rows::force_rows(self.simd, rows, o, self.geom, cnt, force),
                        Some(flags) => {
                            for r in runs(&flags[o..o + force.len()]) {
                                let f = &mut force[r.clone()];
                                pair_rows::force_rows(
                                    self.simd,
                                    rows,
                                    o + r.start,
                                    self.geom,
                                    cnt,
                                    f,
                                );
                            }
                        }
                    }
                    if walls.is_empty() {
                        continue;
                    }
                    let mut near = self.wall_candidates.cursor_at(o);
                    while let Some((k, mask)) = near.next_below(o + force.len()) {
                        if cnt[k] == 0 {
                            continue;
                        }
                        let [xi, yi, zi, qi] = xr[k];
                        let ri = self.radius[lists.order[k] as usize];
                        let x = Vector3::new(xi, yi, zi);
                        for (w, h) in walls_touched(walls, mask, &x, ri) {
                            let a = wall_volume_change(1.0, ri, h).1;
                            force[k - o] += w.normal.into_inner() * (qi * a);
                        }
                    }
                }
            },
            || (),
            |_, _| (),
        );
    }

    /// The scalar pair loop over every slot: with `CACHED` the pair geometry from the volume
    /// pass, else computed here; with `WITH_RATE` also the volume rates into `rate_out`
    /// (which is otherwise not touched and may be empty).
    fn pairs<const CACHED: bool, const WITH_RATE: bool>(
        &self,
        par: bool,
        force_out: &mut [Vector3<f64>],
        rate_out: &mut [f64],
    ) {
        if self.walls.is_empty() {
            self.pairs_walls::<CACHED, WITH_RATE, false>(par, force_out, rate_out)
        } else {
            self.pairs_walls::<CACHED, WITH_RATE, true>(par, force_out, rate_out)
        }
    }

    /// [`ForceInputs::pairs`], with `WALLS` when there are walls to test.
    fn pairs_walls<const CACHED: bool, const WITH_RATE: bool, const WALLS: bool>(
        &self,
        par: bool,
        force_out: &mut [Vector3<f64>],
        rate_out: &mut [f64],
    ) {
        let block = |o_chunk: usize, force_chunk: &mut [Vector3<f64>], rate_chunk: &mut [f64]| {
            for (b, force) in force_chunk.chunks_mut(ROW_BLOCK).enumerate() {
                let o = o_chunk + b * ROW_BLOCK;
                let rate = if WITH_RATE {
                    &mut rate_chunk[b * ROW_BLOCK..b * ROW_BLOCK + force.len()]
                } else {
                    &mut []
                };
                self.pair_block::<CACHED, WITH_RATE, WALLS>(o, force, rate);
            }
        };
        if WITH_RATE {
            par::chunks2(par, force_out, rate_out, block, || (), |_, _| ());
        } else {
            par::chunks1(
                par,
                force_out,
                |o, f| block(o, f, &mut []),
                || (),
                |_, _| (),
            );
        }
    }

    /// One block of [`ForceInputs::pairs_walls`]: slots `o..o + force.len()`.
    #[inline(always)]
    fn pair_block<const CACHED: bool, const WITH_RATE: bool, const WALLS: bool>(
        &self,
        o: usize,
        force: &mut [Vector3<f64>],
        rate: &mut [f64],
    ) {
        let (lists, xr, q, v0s, vel, geom) =
            (self.lists, self.xr, self.q, self.v0s, self.vel, self.geom);
        let start = &lists.start;
        let mut near = self.wall_candidates.cursor_at(o);
        for (m, fk) in force.iter_mut().enumerate() {
            let k = o + m;
            let mut f = Vector3::zeros();
            let mut r = 0.0;
            let mask = if WALLS { near.walls_of(k) } else { 0 };
            if self.cnt[k] > 0 {
                // The records' fourth lane may still hold q from a symplectic pass on the
                // same positions, so the radius comes from the constants.
                let [xi, yi, zi, _] = xr[k];
                let ri = self.radius[lists.order[k] as usize];
                let qi = q[k];
                let vi = if WITH_RATE { vel[k] } else { Vector3::zeros() };
                let partners = lists.of_slot(k);
                let es = start[k] as usize;
                let gs = &geom[es..es + partners.len()];
                for (&l, &g) in partners.iter().zip(gs) {
                    let l = l as usize;
                    let [xj, yj, zj, rj] = xr[l];
                    let dx = Vector3::new(xi - xj, yi - yj, zi - zj);
                    if CACHED {
                        if g != 0.0 {
                            f += dx * (g * (qi + q[l]));
                            if WITH_RATE {
                                r += v0s[k] * g * dx.dot(&(vi - vel[l]));
                            }
                        }
                        continue;
                    }
                    let d2 = dx.x * dx.x + dx.y * dx.y + dx.z * dx.z;
                    let r_sum = ri + rj;
                    if d2 < r_sum * r_sum {
                        // (dΔV/dd)/(V0 d) = 3 d/(r_i + r_j)³: one division, one root, and
                        // the same bits for i and for j.
                        let inv = 1.0 / r_sum;
                        let c3 = 3.0 * d2.sqrt() * (inv * inv * inv);
                        f += dx * (c3 * (qi + q[l]));
                        if WITH_RATE {
                            r += v0s[k] * c3 * dx.dot(&(vi - vel[l]));
                        }
                    }
                }
                if WALLS && mask != 0 {
                    let x = Vector3::new(xi, yi, zi);
                    for (w, h) in walls_touched(self.walls, mask, &x, ri) {
                        let a = wall_volume_change(1.0, ri, h).1;
                        f += w.normal.into_inner() * (qi * a);
                        if WITH_RATE {
                            // dh/dt = (v_i − v_wall)·n: a fixed wall's v is 0, and
                            // v_i − 0 keeps v_i's bits.
                            r += v0s[k] * a * w.normal.dot(&(vi - w.velocity));
                        }
                    }
                }
            }
            *fk = f;
            if WITH_RATE {
                rate[m] = r;
            }
        }
    }
}
