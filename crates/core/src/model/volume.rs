//! Pass 1: the contact volumes ([`Model::volumes`], [`Model::drift_volumes`]).

use super::near::{runs, scan, Plan};
use super::pressure::{first_fault, Fault};
use super::slots::{fill_ghosts, pack_positions};
use super::walls::{walls_touched, WallCandidates};
use super::{Eval, Model, ROW_BLOCK};
use crate::contact::{wall_volume_change, Wall};
use crate::error::Result;
use crate::neighbours::NeighbourLists;
use crate::parallel::chunks as par;
use crate::parallel::on_pool;
use crate::simd::{pair_rows, Simd};
use nalgebra::Vector3;

/// The fused kick, drift and packing sweep of [`Model::drift_volumes`].
struct Drift<'a> {
    /// The constants, for the weight m g of a scene with gravity.
    props: &'a crate::state::Properties,
    force: &'a [Vector3<f64>],
    inv_m: &'a [f64],
    radius: &'a [f64],
    built_at: &'a [Vector3<f64>],
    /// Periodic boundaries: the slots' whole-box offsets (empty without).
    offset: &'a [[f64; 3]],
    h_kick: f64,
    h_drift: f64,
}

impl Drift<'_> {
    /// One chunk from particle `o` on; returns its largest squared displacement since the
    /// list build and, with `STEP`, its largest squared step (for the near filter, else 0).
    /// `PERIODIC`: the records take the positions less their offsets, as the list build
    /// wrapped them (chosen once per sweep, so the open sweep is unchanged).
    #[inline]
    fn chunk<const PERIODIC: bool, const STEP: bool>(
        &self,
        o: usize,
        xs: &mut [Vector3<f64>],
        ps: &mut [Vector3<f64>],
        xr: &mut [[f64; 4]],
    ) -> (f64, f64) {
        let (force, inv_m, radius, built_at) = (self.force, self.inv_m, self.radius, self.built_at);
        // Four running maxima, as the search's own check keeps them.
        let mut m = [0.0f64; 4];
        let mut s = 0.0f64;
        for (j, ((x, p), r)) in xs.iter_mut().zip(ps.iter_mut()).zip(xr).enumerate() {
            let i = o + j;
            *p += self.props.with_gravity(i, force[i]) * self.h_kick;
            let dx = *p * (inv_m[i] * self.h_drift);
            *x += dx;
            if STEP {
                s = s.max(dx.norm_squared());
            }
            *r = if PERIODIC {
                let s = self.offset[i];
                [x.x - s[0], x.y - s[1], x.z - s[2], radius[i]]
            } else {
                [x.x, x.y, x.z, radius[i]]
            };
            m[j % 4] = m[j % 4].max((*x - built_at[i]).norm_squared());
        }
        (m[0].max(m[1]).max(m[2].max(m[3])), s)
    }
}

impl Model {
    /// Pass 1: contact volumes V_i = V0_i + Σ ΔV_i at positions `pos`.
    pub fn volumes(&mut self, pos: &[Vector3<f64>], time: f64, ev: &mut Eval) -> Result<()> {
        self.volume_pass(pos, None, time, ev)
    }

    /// The symplectic steppers' kick, drift and volume pass: [`Model::kick_drift`] then
    /// [`Model::volumes`] at the new positions, with the same results. When the particles
    /// are numbered as slots ([`Model::relabel`]) and the search measures displacements
    /// ([`NeighbourSearch::built_at`]), the drift's sweep also packs the positions for the
    /// pair loop and measures how far they moved since the list build: two passes over the
    /// positions fewer (`docs/PERFORMANCE.md` §Scaling).
    #[allow(clippy::too_many_arguments)]
    pub fn drift_volumes(
        &mut self,
        pos: &mut [Vector3<f64>],
        mom: &mut [Vector3<f64>],
        force: &[Vector3<f64>],
        h_kick: f64,
        h_drift: f64,
        time: f64,
        ev: &mut Eval,
    ) -> Result<()> {
        let n = self.props.len();
        let fused = self.search.lists().identity
            && self.search.lists().len() == n
            && self.search.built_at().is_some_and(|x| x.len() == n)
            && pos.len() == n
            && mom.len() == n
            && force.len() == n;
        if !fused {
            self.kick_drift(pos, mom, force, h_kick, h_drift);
            return self.volume_pass(pos, None, time, ev);
        }
        let par = self.parallel(n);
        let near_allowed = self.near_allowed();
        let Model {
            props,
            search,
            slots,
            pool,
            near,
            ..
        } = self;
        let (inv_m, radius) = (&props.inv_mass, &props.radius);
        slots.xr.resize(n, [0.0; 4]);
        let built_at = search.built_at().expect("checked above");
        // Periodic boundaries: the records hold the positions wrapped as at the
        // list build; without periodic axes `offset` is empty and the sweep is the open one.
        let offset = &search.lists().offset;
        let sweep = Drift {
            props,
            force,
            inv_m,
            radius,
            built_at,
            offset,
            h_kick,
            h_drift,
        };
        // The near filter's step measure, when the filter may be used (`near.rs`).
        let steps = near_allowed && near.wants_steps(search.builds());
        let max = |a: (f64, f64), b: (f64, f64)| (a.0.max(b.0), a.1.max(b.1));
        let (max_d2, step2) = on_pool(pool, par, || {
            let xr = &mut slots.xr;
            if !offset.is_empty() {
                let f = |o, x: &mut _, p: &mut _, r: &mut _| sweep.chunk::<true, false>(o, x, p, r);
                par::chunks3(par, pos, mom, xr, f, || (0.0, 0.0), max)
            } else if steps {
                let f = |o, x: &mut _, p: &mut _, r: &mut _| sweep.chunk::<false, true>(o, x, p, r);
                par::chunks3(par, pos, mom, xr, f, || (0.0, 0.0), max)
            } else {
                let f =
                    |o, x: &mut _, p: &mut _, r: &mut _| sweep.chunk::<false, false>(o, x, p, r);
                par::chunks3(par, pos, mom, xr, f, || (0.0, 0.0), max)
            }
        });
        let drifted = Drifted {
            max_d2,
            step2: steps.then_some(step2),
        };
        self.volume_pass(pos, Some(drifted), time, ev)
    }

    /// The volume pass at `pos`; `drifted` when [`Model::drift_volumes`] has packed `pos`
    /// into the slot records (numbered as slots) and measured the displacements. Such a pass
    /// of a model that allows it runs only the near slots (`near.rs`).
    fn volume_pass(
        &mut self,
        pos: &[Vector3<f64>],
        drifted: Option<Drifted>,
        time: f64,
        ev: &mut Eval,
    ) -> Result<()> {
        let n = self.props.len();
        let par = self.parallel(n);
        let moving = self.has_moving_walls();
        let near_allowed = self.near_allowed();
        let Model {
            props,
            walls,
            search,
            slots,
            wall_candidates,
            pool,
            uniform,
            simd,
            near,
            ..
        } = self;
        let (uniform, simd) = (*uniform, *simd);
        let (in_contact, fault) = on_pool(pool, par, || {
            let rebuilt = match drifted {
                Some(d) => search.update_measured(pos, &props.radius, par, d.max_d2),
                None => search.update(pos, &props.radius, par),
            };
            let lists = search.lists();
            if rebuilt || slots.v0.len() != n + lists.ghosts.len() {
                slots.v0.resize(n, 0.0);
                par::gather(par, &mut slots.v0, &props.rest_volume, &lists.order);
            }
            // The drift packed them in slot order, unless a rebuild has changed the order.
            if drifted.is_none() || rebuilt {
                let (r, o) = (&props.radius, &lists.order);
                pack_positions(par, &mut slots.xr, pos, r, o, &lists.offset);
            }
            fill_ghosts(slots, lists);
            if !walls.is_empty() && !wall_candidates.current(&**search, walls) {
                wall_candidates.find(walls, moving, &**search, &props.radius);
            }
            let wall_candidates = &*wall_candidates;
            slots.geom.resize(lists.list.len(), 0.0);
            // Particles numbered as slots (`Model::relabel`): the outputs go straight to `ev`.
            let identity = lists.identity && ev.volume.len() == n && ev.contacts.len() == n;
            let plan = match (drifted, search.displacement_bound()) {
                (Some(d), Some(bound)) if near_allowed && identity => {
                    near.plan(d.step2, search.builds(), 2.0 * bound)
                }
                _ => {
                    near.forget();
                    Plan::Whole
                }
            };
            let filtered = match plan {
                Plan::Whole => false,
                Plan::Reuse => true,
                Plan::Filter(margin) => {
                    let out = (&mut near.flags, &mut slots.geom[..]);
                    let (xr, has_walls) = (&slots.xr, !walls.is_empty());
                    let count = scan(par, lists, xr, wall_candidates, has_walls, margin, out);
                    near.filtered(count, n, search.builds(), margin)
                }
            };
            let (volume_out, contacts_out) = if identity {
                (&mut ev.volume, &mut ev.contacts)
            } else {
                slots.volume.resize(n, 0.0);
                slots.contacts.resize(n, 0);
                (&mut slots.volume, &mut slots.contacts)
            };
            let rows = VolumeRows {
                walls,
                lists,
                wall_candidates,
                xr: &slots.xr,
                v0s: &slots.v0,
                uniform,
                simd,
                near: filtered.then_some((&near.flags[..], near.passes < 2)),
            };
            let (start, geom) = (&lists.start, &mut slots.geom);
            let red = |a: Found, b: Found| (a.0 + b.0, first_fault(a.1, b.1));
            // With walls or without, chosen once per pass.
            let result = if walls.is_empty() {
                let f = |o, v: &mut _, c: &mut _, g: &mut _| rows.chunk::<false>(o, v, c, g);
                par::chunks_csr(par, start, volume_out, contacts_out, geom, &f, &red)
            } else {
                let f = |o, v: &mut _, c: &mut _, g: &mut _| rows.chunk::<true>(o, v, c, g);
                par::chunks_csr(par, start, volume_out, contacts_out, geom, &f, &red)
            };
            slots.geom_for = Some((pos.as_ptr() as usize, pos.len()));
            if !identity {
                par::gather2(
                    par,
                    &mut ev.volume,
                    &slots.volume,
                    &mut ev.contacts,
                    &slots.contacts,
                    &lists.slot,
                );
            }
            result
        });
        ev.particles_in_contact = in_contact;
        self.pressure_fault(fault, time, ev)
    }
}

/// What [`Model::drift_volumes`] measured: the largest squared displacement since the list
/// build, and the largest squared step of the drift when the near filter asked for it.
#[derive(Clone, Copy)]
struct Drifted {
    max_d2: f64,
    step2: Option<f64>,
}

/// What a chunk of the volume pass finds: the particles in contact and the first fault.
type Found = (usize, Option<(usize, Fault)>);

/// The slot-ordered inputs of the volume pass's pair loop.
struct VolumeRows<'a> {
    walls: &'a [Wall],
    lists: &'a NeighbourLists,
    wall_candidates: &'a WallCandidates,
    xr: &'a [[f64; 4]],
    v0s: &'a [f64],
    uniform: Option<(f64, f64)>,
    simd: Simd,
    /// The near filter's flags: only the near slots' rows run; the others have V = V0 and
    /// no contact (`near.rs`), which is written in the filter's pass and the next (the
    /// stepper swaps two volume buffers) and stays. `None`: every slot.
    near: Option<(&'a [u8], bool)>,
}

impl VolumeRows<'_> {
    /// The volumes and contact counts of slots `o_chunk..o_chunk + vol_chunk.len()`, and the
    /// pair geometry of their entries (`geom_chunk`); with `WALLS` the walls' terms too.
    fn chunk<const WALLS: bool>(
        &self,
        o_chunk: usize,
        vol_chunk: &mut [f64],
        cnt_chunk: &mut [u32],
        geom_chunk: &mut [f64],
    ) -> Found {
        let start = &self.lists.start;
        let mut found = (0usize, None);
        let e_chunk = start[o_chunk] as usize;
        let blocks = vol_chunk
            .chunks_mut(ROW_BLOCK)
            .zip(cnt_chunk.chunks_mut(ROW_BLOCK));
        for (b, (vol, cnt)) in blocks.enumerate() {
            let o = o_chunk + b * ROW_BLOCK;
            let Some((flags, write)) = self.near else {
                self.range::<WALLS>(o, e_chunk, vol, cnt, geom_chunk, &mut found);
                continue;
            };
            let flags = &flags[o..o + vol.len()];
            if write {
                for (m, (vk, ck)) in vol.iter_mut().zip(cnt.iter_mut()).enumerate() {
                    if flags[m] == 0 {
                        (*vk, *ck) = (self.v0s[o + m], 0);
                    }
                }
            }
            for r in runs(flags) {
                let (v, c) = (&mut vol[r.clone()], &mut cnt[r.clone()]);
                self.range::<WALLS>(o + r.start, e_chunk, v, c, geom_chunk, &mut found);
            }
        }
        found
    }

    /// Slots `o..o + vol.len()` of a chunk whose entries start at `e_chunk` in `geom_chunk`;
    /// adds to `found`.
    #[inline(always)]
    fn range<const WALLS: bool>(
        &self,
        o: usize,
        e_chunk: usize,
        vol: &mut [f64],
        cnt: &mut [u32],
        geom_chunk: &mut [f64],
        found: &mut Found,
    ) {
        let (lists, xr, v0s) = (self.lists, self.xr, self.v0s);
        let (start, order) = (&lists.start, &lists.order);
        // Σ ΔV/V0 = Σ [(d/(r_i + r_j))³ - 1] over each row (`contact.rs`), with one square
        // root per contact and one division (none for equal spheres).
        let rows = pair_rows::Rows {
            start,
            list: &lists.list,
            xr,
        };
        let entries = start[o] as usize - e_chunk..start[o + vol.len()] as usize - e_chunk;
        let geom = &mut geom_chunk[entries];
        pair_rows::volume_rows(self.simd, rows, o, self.uniform, vol, cnt, geom);
        let mut near = self.wall_candidates.cursor_at(o);
        for (m, (vk, ck)) in vol.iter_mut().zip(cnt.iter_mut()).enumerate() {
            let k = o + m;
            let (v0, sum, mut c) = (v0s[k], *vk, *ck);
            let mut v = v0 + v0 * sum;
            let mask = if WALLS { near.walls_of(k) } else { 0 };
            if WALLS && mask != 0 {
                let [xi, yi, zi, ri] = xr[k];
                let x = Vector3::new(xi, yi, zi);
                for (_, h) in walls_touched(self.walls, mask, &x, ri) {
                    v += wall_volume_change(v0, ri, h).0;
                    c += 1;
                }
            }
            if c > 0 {
                found.0 += 1;
                let f = if !v.is_finite() {
                    Some(Fault::NonFiniteVolume(v))
                } else if v <= 0.0 {
                    Some(Fault::Collapse(v))
                } else {
                    None
                };
                if let Some(f) = f {
                    found.1 = first_fault(found.1, Some((order[k] as usize, f)));
                }
            }
            *vk = v;
            *ck = c;
        }
    }
}
