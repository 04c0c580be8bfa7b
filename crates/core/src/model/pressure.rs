//! Pass 2: the EOS pressures ([`Model::pressures`]), the symplectic steppers' isentrope
//! pass ([`Model::advance_isentropic_pressures`]), and the passes' faults with their one
//! mapping to errors ([`Model::pressure_fault`]).

use super::near::runs;
use super::{Eval, IsentropeCache, Model};
use crate::eos::{ColdPoint, MieGruneisen};
use crate::error::{Error, Result};
use crate::parallel::chunks as par;
use crate::parallel::on_pool;
use crate::simd::isentrope::{self, CachedCold};
use crate::simd::Simd;
use crate::state::Properties;

/// The first failure of a pass, kept by particle index so that parallel runs report the
/// same particle as a sequential one; [`Model::pressure_fault`] makes it an [`Error`].
#[derive(Debug, Clone, Copy)]
pub(crate) enum Fault {
    NonFiniteVolume(f64),
    Collapse(f64),
    NonFinitePressure(f64),
    EosRange { mu: f64 },
}

/// The fault of the lowest particle index, in the model's numbering: the scene's, or, once
/// [`Model::relabel`] has renumbered the particles (the symplectic run loop), the slot order,
/// which depends on the positions alone. Either way the same particle for any thread count;
/// when several fail in one pass, a relabelled run may name another of them than RK4 does.
pub(super) fn first_fault(
    a: Option<(usize, Fault)>,
    b: Option<(usize, Fault)>,
) -> Option<(usize, Fault)> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if y.0 < x.0 { y } else { x }),
        (x, None) => x,
        (None, y) => y,
    }
}

impl Model {
    /// Pass 2: EOS pressures from the volumes in `ev` and internal energies `u`.
    /// Particles out of contact sit at mu = 0, where P = γ0 U/V0 and the cold curve is skipped.
    pub fn pressures(&self, u: &[f64], time: f64, ev: &mut Eval) -> Result<()> {
        let p = &self.props;
        let par = self.parallel(p.len());
        let (eos, mu_max) = (&self.eos, &self.mu_max);
        let Eval {
            volume,
            pressure,
            contacts,
            ..
        } = ev;
        let (volume, contacts) = (&*volume, &*contacts);
        let fault = on_pool(&self.pool, par, || {
            par::chunks1(
                par,
                pressure,
                |o, chunk| {
                    for (m, out) in chunk.iter_mut().enumerate() {
                        let i = o + m;
                        let mat = p.material[i] as usize;
                        // U (1/V0), as the fused pass (with its cached 1/V0) computes it.
                        let e = u[i] * (1.0 / p.rest_volume[i]);
                        let pr = if contacts[i] == 0 {
                            eos[mat].gamma0 * e
                        } else {
                            let mu = p.rest_volume[i] / volume[i] - 1.0;
                            if mu > mu_max[mat] {
                                return Some((i, Fault::EosRange { mu }));
                            }
                            eos[mat].pressure(mu, e)
                        };
                        if !pr.is_finite() {
                            return Some((i, Fault::NonFinitePressure(pr)));
                        }
                        *out = pr;
                    }
                    None
                },
                || None,
                first_fault,
            )
        });
        self.pressure_fault(fault, time, ev)
    }

    /// The error of a pass's first fault, or `Ok` without one: the one mapping from the
    /// passes' faults to [`Error`]s, for the volume and pressure passes here and any other
    /// integrator that evaluates the EOS. `time` is the time of the evaluation and `ev` holds
    /// its volumes (for the density of an [`Error::EosRange`]); `fault` names the particle in
    /// the model's numbering.
    pub(crate) fn pressure_fault(
        &self,
        fault: Option<(usize, Fault)>,
        time: f64,
        ev: &Eval,
    ) -> Result<()> {
        let p = &self.props;
        let Some((particle, fault)) = fault else {
            return Ok(());
        };
        Err(match fault {
            Fault::Collapse(volume) => Error::VolumeCollapse {
                particle,
                time,
                volume,
            },
            Fault::NonFiniteVolume(value) => Error::NonFinite {
                particle,
                time,
                quantity: "volume",
                value,
            },
            Fault::EosRange { mu } => {
                let m = p.material[particle] as usize;
                Error::EosRange {
                    particle,
                    time,
                    density: p.mass[particle] / ev.volume[particle],
                    mu,
                    mu_max: self.mu_max[m],
                    material: self.material_names[m].clone(),
                }
            }
            Fault::NonFinitePressure(value) => Error::NonFinite {
                particle,
                time,
                quantity: "pressure",
                value,
            },
        })
    }

    /// The symplectic steppers' pass after a drift: each particle's U moved along its
    /// isentrope from `v_old` to the volume in `ev`, then its pressure there — the same
    /// pressures, bit for bit, as [`Model::advance_isentropic`] followed by
    /// [`Model::pressures`] give from the same U, but with one cold-curve evaluation per
    /// particle instead of three: the one at the new volume is the isentrope's end, gives
    /// the pressure, and is kept as the next step's start
    /// ([`MieGruneisen::isentrope_between`]) in `cache`, which belongs to the stepper (a
    /// fresh one is filled on first use; one that does not match is only slower). Errors as
    /// [`Model::pressures`].
    pub fn advance_isentropic_pressures(
        &mut self,
        v_old: &[f64],
        cache: &mut IsentropeCache,
        u: &mut [f64],
        time: f64,
        ev: &mut Eval,
    ) -> Result<()> {
        self.isentrope_pass(v_old, cache, u, time, ev, false)
    }

    /// [`Model::advance_isentropic_pressures`]; with `q_in_records` (particles numbered as
    /// slots) also q = P V0 into the fourth lane of each packed record.
    pub(super) fn isentrope_pass(
        &mut self,
        v_old: &[f64],
        cache: &mut IsentropeCache,
        u: &mut [f64],
        time: f64,
        ev: &mut Eval,
        q_in_records: bool,
    ) -> Result<()> {
        let n = self.props.len();
        let par = self.parallel(n);
        if cache.cold.len() != n {
            cache.cold = vec![[f64::NAN; 4]; n];
            cache.inv_v0 = self.props.rest_volume.iter().map(|v0| 1.0 / v0).collect();
        }
        let IsentropeCache { cold, inv_v0 } = cache;
        let inv_v0 = &*inv_v0;
        let Model {
            props: p,
            eos,
            mu_max,
            pool,
            simd,
            slots,
            near,
            ..
        } = self;
        let simd = *simd;
        // After the near filter's own pass, a slot that is not near has had V = V0, no
        // contact and the pressure γ0 U/V0 of its unchanged U since: it is skipped
        // (`near.rs`), and its record keeps its radius, which no pair in contact reads.
        let skip = (q_in_records && near.live && near.passes > 0).then_some(&near.flags[..]);
        let Eval {
            volume,
            pressure,
            contacts,
            ..
        } = ev;
        let (volume, contacts) = (&*volume, &*contacts);
        let k = Isentropes {
            p,
            eos,
            mu_max,
            inv_v0,
            v_old,
            volume,
            contacts,
            simd,
        };
        // With q written into the records or without, chosen once per pass.
        let fault = on_pool(pool, par, || {
            if q_in_records {
                let v0s = &slots.v0;
                // The particles, then q = P V0 into their records while the pressures are in
                // cache (the force pass's q, the same bits).
                let run = |o: usize,
                           us: &mut [f64],
                           prs: &mut [f64],
                           cache: &mut [CachedCold],
                           records: &mut [[f64; 4]]| {
                    let fault = k.chunk(o, us, prs, cache);
                    if fault.is_none() {
                        for (m, x) in records.iter_mut().enumerate() {
                            x[3] = prs[m] * v0s[o + m];
                        }
                    }
                    fault
                };
                let chunk = |o: usize,
                             us: &mut [f64],
                             prs: &mut [f64],
                             cache: &mut [CachedCold],
                             records: &mut [[f64; 4]]| {
                    let Some(flags) = skip else {
                        return run(o, us, prs, cache, records);
                    };
                    for r in runs(&flags[o..o + us.len()]) {
                        let (u, pr) = (&mut us[r.clone()], &mut prs[r.clone()]);
                        let (c, x) = (&mut cache[r.clone()], &mut records[r.clone()]);
                        if let Some(f) = run(o + r.start, u, pr, c, x) {
                            return Some(f);
                        }
                    }
                    None
                };
                let records = &mut slots.xr[..n];
                par::chunks4(par, u, pressure, cold, records, chunk, || None, first_fault)
            } else {
                let chunk = |o, us: &mut _, prs: &mut _, cache: &mut _| k.chunk(o, us, prs, cache);
                par::chunks3(par, u, pressure, cold, chunk, || None, first_fault)
            }
        });
        self.pressure_fault(fault, time, ev)
    }

    /// Moves each particle's U along its isentrope from the volume `v_old` to `ev.volume`:
    /// the exact potential U_s(V) that the symplectic steppers integrate.
    pub fn advance_isentropic(&self, v_old: &[f64], ev: &Eval, u: &mut [f64]) {
        let p = &self.props;
        let par = self.parallel(p.len());
        let (eos, vol) = (&self.eos, &ev.volume);
        on_pool(&self.pool, par, || {
            par::chunks1(
                par,
                u,
                |o, chunk| {
                    for (m, ui) in chunk.iter_mut().enumerate() {
                        let i = o + m;
                        if v_old[i] != vol[i] {
                            *ui = eos[p.material[i] as usize].isentrope(
                                p.rest_volume[i],
                                v_old[i],
                                vol[i],
                                *ui,
                            );
                        }
                    }
                },
                || (),
                |_, _| (),
            )
        });
    }
}

/// Four consecutive values, in place (a copy would be stored as scalars and loaded as one
/// vector: a store-forwarding stall per block).
fn four(x: &[f64], i: usize) -> &[f64; 4] {
    x[i..i + 4].try_into().expect("four")
}

/// The inputs of the isentrope pass ([`Model::advance_isentropic_pressures`]).
struct Isentropes<'a> {
    p: &'a Properties,
    eos: &'a [MieGruneisen],
    mu_max: &'a [f64],
    inv_v0: &'a [f64],
    v_old: &'a [f64],
    volume: &'a [f64],
    contacts: &'a [u32],
    simd: Simd,
}

impl Isentropes<'_> {
    /// One particle: the isentrope step from the cached cold curve (when it is at the old
    /// volume) and the pressure at the new volume, or the fault.
    #[inline(always)]
    fn particle(
        &self,
        i: usize,
        ui: &mut f64,
        out: &mut f64,
        cached: &mut CachedCold,
    ) -> Option<(usize, Fault)> {
        let (p, inv_v0, contacts) = (self.p, self.inv_v0, self.contacts);
        let mat = p.material[i] as usize;
        let eos = &self.eos[mat];
        let (v0, va, vb) = (p.rest_volume[i], self.v_old[i], self.volume[i]);
        let pr = if contacts[i] == 0 && va == vb {
            eos.gamma0 * (*ui * inv_v0[i])
        } else {
            let b = eos.cold_point(v0, vb);
            if contacts[i] > 0 && b.mu > self.mu_max[mat] {
                return Some((i, Fault::EosRange { mu: b.mu }));
            }
            if va != vb {
                let [cv, mu, pc, dpc] = *cached;
                let a = if cv == va {
                    ColdPoint { mu, pc, dpc }
                } else {
                    eos.cold_point(v0, va)
                };
                *ui = eos.isentrope_between_inv(v0, inv_v0[i], va, vb, *ui, &a, &b);
            }
            *cached = [vb, b.mu, b.pc, b.dpc];
            let e = *ui * inv_v0[i];
            if contacts[i] == 0 {
                eos.gamma0 * e
            } else {
                b.pc + eos.gruneisen(b.mu) * e
            }
        };
        if !pr.is_finite() {
            return Some((i, Fault::NonFinitePressure(pr)));
        }
        *out = pr;
        None
    }

    /// The particles `o..o + us.len()`, in blocks of four where they allow it.
    #[inline(always)]
    fn chunk(
        &self,
        o: usize,
        us: &mut [f64],
        prs: &mut [f64],
        cache: &mut [CachedCold],
    ) -> Option<(usize, Fault)> {
        let (p, contacts) = (self.p, self.contacts);
        let mut m = 0;
        while m < us.len() {
            let i = o + m;
            // Four particles of one material, all in contact: try them as one block
            // (`simd::isentrope`), which declines anything uncommon.
            if m + 4 <= us.len()
                && p.material[i..i + 4].iter().all(|&k| k == p.material[i])
                && contacts[i..i + 4].iter().all(|&c| c > 0)
            {
                let mat = p.material[i] as usize;
                let block = isentrope::Block {
                    eos: &self.eos[mat],
                    mu_max: self.mu_max[mat],
                    v0: four(&p.rest_volume, i),
                    inv_v0: four(self.inv_v0, i),
                    va: four(self.v_old, i),
                    vb: four(self.volume, i),
                };
                let u4 = (&mut us[m..m + 4]).try_into().expect("four");
                let p4 = (&mut prs[m..m + 4]).try_into().expect("four");
                let c4 = (&mut cache[m..m + 4]).try_into().expect("four");
                if isentrope::block(self.simd, &block, u4, p4, c4) {
                    m += 4;
                    continue;
                }
            }
            if let Some(f) = self.particle(i, &mut us[m], &mut prs[m], &mut cache[m]) {
                return Some(f);
            }
            m += 1;
        }
        None
    }
}
