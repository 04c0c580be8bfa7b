//! Slot-ordered working copies of the pair passes (`Slots`) and their packing.

use crate::neighbours::NeighbourLists;
use crate::parallel::chunks as par;
use nalgebra::Vector3;

/// Slot-ordered working copies for the pair passes (see the module docs).
#[derive(Debug, Default)]
pub(super) struct Slots {
    /// (x, y, z, r) per slot.
    pub(super) xr: Vec<[f64; 4]>,
    /// Rest volume per slot (refreshed on each list rebuild).
    pub(super) v0: Vec<f64>,
    /// Pressure × rest volume per slot, for the force pass.
    pub(super) q: Vec<f64>,
    /// Velocity per slot (only for passes that compute volume rates).
    pub(super) vel: Vec<Vector3<f64>>,
    /// Per-slot outputs.
    pub(super) volume: Vec<f64>,
    pub(super) contacts: Vec<u32>,
    pub(super) force: Vec<Vector3<f64>>,
    pub(super) rate: Vec<f64>,
    /// Per list entry: 3 d/(r_i + r_j)³, the pair's (dΔV/dd)/(V0 d), or 0 when the pair is
    /// not in contact; written by the volume pass, read by the force pass.
    pub(super) geom: Vec<f64>,
    /// The positions (address, length) `xr` and `geom` were computed from.
    pub(super) geom_for: Option<(usize, usize)>,
}

impl Slots {
    pub(super) fn heap_bytes(&self) -> usize {
        8 * self.geom.capacity()
            + 32 * self.xr.capacity()
            + 8 * (self.v0.capacity()
                + self.q.capacity()
                + self.volume.capacity()
                + self.rate.capacity())
            + 24 * (self.vel.capacity() + self.force.capacity())
            + 4 * self.contacts.capacity()
    }
}

/// (2r)² and 1/(2r)³ when every radius is `r` (bitwise), else `None`.
pub(super) fn uniform_pair(radii: &[f64]) -> Option<(f64, f64)> {
    let r = *radii.first()?;
    if radii.iter().any(|&x| x.to_bits() != r.to_bits()) {
        return None;
    }
    let r_sum = r + r;
    let inv = 1.0 / r_sum;
    Some((r_sum * r_sum, inv * inv * inv))
}

/// `xr[k] = (pos, radius)` of the particle in slot k; with periodic axes (`offset` not
/// empty) the position is wrapped as at the list build, pos − offset[k].
pub(super) fn pack_positions(
    par: bool,
    xr: &mut Vec<[f64; 4]>,
    pos: &[Vector3<f64>],
    radius: &[f64],
    order: &[u32],
    offset: &[[f64; 3]],
) {
    xr.resize(order.len(), [0.0; 4]);
    if !offset.is_empty() {
        par::chunks1(
            par,
            xr,
            |o, chunk| {
                for (m, x) in chunk.iter_mut().enumerate() {
                    let i = order[o + m] as usize;
                    let (p, s) = (&pos[i], &offset[o + m]);
                    *x = [p.x - s[0], p.y - s[1], p.z - s[2], radius[i]];
                }
            },
            || (),
            |_, _| (),
        );
        return;
    }
    par::chunks1(
        par,
        xr,
        |o, chunk| {
            for (m, x) in chunk.iter_mut().enumerate() {
                let i = order[o + m] as usize;
                let p = &pos[i];
                *x = [p.x, p.y, p.z, radius[i]];
            }
        },
        || (),
        |_, _| (),
    );
}

// Periodic boundaries.
/// The ghost slots N.. of the slot copies (`NeighbourLists::ghosts`): each a copy of its real
/// slot's record, with the position shifted by its whole boxes. `xr` and `v0` always; `q`
/// and `vel` when they hold the real slots (the force pass's inputs). A no-op without
/// periodic axes.
pub(super) fn fill_ghosts(slots: &mut Slots, lists: &NeighbourLists) {
    if lists.ghosts.is_empty() {
        return;
    }
    let n = lists.len();
    let ghosts = &lists.ghosts;
    let xr = &mut slots.xr;
    xr.truncate(n);
    for g in ghosts {
        let [x, y, z, r] = xr[g.slot as usize];
        xr.push([x + g.shift[0], y + g.shift[1], z + g.shift[2], r]);
    }
    fn copy<T: Copy>(v: &mut Vec<T>, n: usize, ghosts: &[crate::neighbours::Ghost]) {
        if v.len() >= n {
            v.truncate(n);
            for g in ghosts {
                v.push(v[g.slot as usize]);
            }
        }
    }
    copy(&mut slots.v0, n, ghosts);
    copy(&mut slots.q, n, ghosts);
    copy(&mut slots.vel, n, ghosts);
}
