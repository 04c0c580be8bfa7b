//! Pass 3: the forces and volume rates ([`Model::forces`]), and the kicks and drift.

use super::slots::pack_positions;
use super::walls::{walls_touched, WallCandidates};
use super::{Eval, IsentropeCache, Model, ROW_BLOCK};
use crate::contact::wall_volume_change;
use crate::error::Result;
use crate::parallel::chunks as par;
use crate::parallel::on_pool;
use crate::simd::pair_rows;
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
        let n = self.props.len();
        let lists = self.search.lists();
        let q_in_records = lists.identity
            && lists.len() == n
            && self.slots.geom_for == Some((pos.as_ptr() as usize, pos.len()))
            && self.slots.geom.len() == lists.list.len()
            && self.slots.xr.len() == n
            && self.slots.v0.len() == n
            && ev.force.len() == n;
        self.isentrope_pass(v_old, cache, u, time, ev, q_in_records)?;
        self.force_pass(pos, mom, false, q_in_records, ev);
        Ok(())
    }

    /// The symplectic steppers' kick and drift in one sweep: p ← p + F h_kick, then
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
        let inv_m = &self.props.inv_mass;
        on_pool(&self.pool, par, || {
            par::chunks2(
                par,
                pos,
                mom,
                |o, xs, ps| {
                    for (m, (x, p)) in xs.iter_mut().zip(ps.iter_mut()).enumerate() {
                        *p += force[o + m] * h_kick;
                        *x += *p * (inv_m[o + m] * h_drift);
                    }
                },
                || (),
                |_, _| (),
            )
        });
    }

    /// The kick p ← p + F h (in parallel for large scenes).
    pub fn kick(&self, mom: &mut [Vector3<f64>], force: &[Vector3<f64>], h: f64) {
        let par = self.parallel(mom.len());
        on_pool(&self.pool, par, || {
            par::chunks1(
                par,
                mom,
                |o, ps| {
                    for (m, p) in ps.iter_mut().enumerate() {
                        *p += force[o + m] * h;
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
            ..
        } = self;
        let simd = *simd;
        // Candidates found for other lists than the current ones would be wrong: then every
        // slot tests every wall.
        let every_slot = WallCandidates::default();
        let wall_candidates = if wall_candidates.current(&**search) {
            &*wall_candidates
        } else {
            &every_slot
        };
        on_pool(pool, par, || {
            let lists = search.lists();
            let order = &lists.order;
            if slots.v0.len() != n {
                slots.v0.resize(n, 0.0);
                par::gather(par, &mut slots.v0, &props.rest_volume, order);
            }
            let cached = slots.geom_for == Some((pos.as_ptr() as usize, pos.len()))
                && slots.geom.len() == lists.list.len();
            if !cached {
                pack_positions(par, &mut slots.xr, pos, &props.radius, order);
            }
            // q = P V0 per slot. The symplectic steppers' force rows read it from the fourth
            // lane of the packed positions (`pair_rows::force_rows`), where the radius was:
            // every volume pass packs the radii again.
            let symplectic = cached && !with_rate;
            let (pr, v0s) = (&ev.pressure, &slots.v0);
            if symplectic {
                // With `q_in_records` the isentrope pass wrote them, from these pressures.
                if !q_in_records {
                    par::chunks1(
                        par,
                        &mut slots.xr,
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
            // Particles numbered as slots (`Model::relabel`): the pass reads the counts from
            // `ev` and writes the forces (and rates) there, without gathers.
            let identity = lists.identity && ev.force.len() == n;
            if !cached && !identity {
                // With the geometry cached, `slots.contacts` holds this evaluation's counts
                // already: the volume pass wrote them (and `ev.contacts` from them).
                slots.contacts.resize(n, 0);
                par::gather(par, &mut slots.contacts, &ev.contacts, order);
            }
            if with_rate {
                slots.vel.resize(n, Vector3::zeros());
                let inv_mass = &props.inv_mass;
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
            // Without `with_rate` the rates are not kept (`Eval::volume_rate`).
            let rate_out = if identity && with_rate {
                &mut *ev_rate
            } else {
                slots.rate.resize(n, 0.0);
                &mut slots.rate
            };
            let (xr, q, v0s, vel, geom) = (&slots.xr, &slots.q, &slots.v0, &slots.vel, &slots.geom);
            let start = &lists.start;
            par::chunks2(
                par,
                force_out,
                rate_out,
                |o_chunk, force_chunk, rate_chunk| {
                    let blocks = force_chunk
                        .chunks_mut(ROW_BLOCK)
                        .zip(rate_chunk.chunks_mut(ROW_BLOCK));
                    for (b, (force, rate)) in blocks.enumerate() {
                        let o = o_chunk + b * ROW_BLOCK;
                        if symplectic {
                            // The symplectic steppers' case: geometry from the volume pass.
                            let list = &lists.list;
                            let rows = pair_rows::Rows { start, list, xr };
                            pair_rows::force_rows(simd, rows, o, geom, cnt, force);
                            // The walls' terms, for the candidates in contact (`rate` is not
                            // read without `with_rate`).
                            if walls.is_empty() {
                                continue;
                            }
                            let mut near = wall_candidates.cursor_at(o);
                            while let Some((k, mask)) = near.next_below(o + force.len()) {
                                if cnt[k] == 0 {
                                    continue;
                                }
                                let [xi, yi, zi, qi] = xr[k];
                                let ri = props.radius[order[k] as usize];
                                let x = Vector3::new(xi, yi, zi);
                                for (w, h) in walls_touched(walls, mask, &x, ri) {
                                    let a = wall_volume_change(1.0, ri, h).1;
                                    force[k - o] += w.normal.into_inner() * (qi * a);
                                }
                            }
                            continue;
                        }
                        let mut near = wall_candidates.cursor_at(o);
                        for (m, (fk, rk)) in force.iter_mut().zip(rate.iter_mut()).enumerate() {
                            let k = o + m;
                            let mut f = Vector3::zeros();
                            let mut r = 0.0;
                            let mask = if walls.is_empty() {
                                0
                            } else {
                                near.walls_of(k)
                            };
                            if cnt[k] > 0 {
                                // The records' fourth lane holds q in the symplectic steppers'
                                // pass (and may still hold it from one in a later pass on the same
                                // positions), so the radius comes from the constants.
                                let [xi, yi, zi, lane3] = xr[k];
                                let ri = props.radius[order[k] as usize];
                                let qi = if symplectic { lane3 } else { q[k] };
                                let vi = if with_rate { vel[k] } else { Vector3::zeros() };
                                let partners = lists.of_slot(k);
                                let es = start[k] as usize;
                                let gs = &geom[es..es + partners.len()];
                                if symplectic {
                                    f = *fk;
                                } else {
                                    for (&l, &g) in partners.iter().zip(gs) {
                                        let l = l as usize;
                                        let [xj, yj, zj, rj] = xr[l];
                                        let dx = Vector3::new(xi - xj, yi - yj, zi - zj);
                                        if cached {
                                            if g != 0.0 {
                                                f += dx * (g * (qi + q[l]));
                                                if with_rate {
                                                    r += v0s[k] * g * dx.dot(&(vi - vel[l]));
                                                }
                                            }
                                            continue;
                                        }
                                        let d2 = dx.x * dx.x + dx.y * dx.y + dx.z * dx.z;
                                        let r_sum = ri + rj;
                                        if d2 < r_sum * r_sum {
                                            // (dΔV/dd)/(V0 d) = 3 d/(r_i + r_j)³: one division, one
                                            // root, and the same bits for i and for j.
                                            let inv = 1.0 / r_sum;
                                            let c3 = 3.0 * d2.sqrt() * (inv * inv * inv);
                                            f += dx * (c3 * (qi + q[l]));
                                            if with_rate {
                                                r += v0s[k] * c3 * dx.dot(&(vi - vel[l]));
                                            }
                                        }
                                    }
                                }
                                if mask != 0 {
                                    let x = Vector3::new(xi, yi, zi);
                                    for (w, h) in walls_touched(walls, mask, &x, ri) {
                                        let a = wall_volume_change(1.0, ri, h).1;
                                        f += w.normal.into_inner() * (qi * a);
                                        if with_rate {
                                            r += v0s[k] * a * w.normal.dot(&vi);
                                        }
                                    }
                                }
                            }
                            *fk = f;
                            // Without rates `rate` is scratch that nothing reads.
                            if with_rate {
                                *rk = r;
                            }
                        }
                    }
                },
                || (),
                |_, _| (),
            );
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
