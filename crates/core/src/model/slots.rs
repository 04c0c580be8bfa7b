//! Slot-ordered working copies of the pair passes (`Slots`) and their packing.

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

/// `xr[k] = (pos, radius)` of the particle in slot k.
pub(super) fn pack_positions(
    par: bool,
    xr: &mut Vec<[f64; 4]>,
    pos: &[Vector3<f64>],
    radius: &[f64],
    order: &[u32],
) {
    xr.resize(order.len(), [0.0; 4]);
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
