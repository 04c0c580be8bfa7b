//! The cell list's build for a periodic box (`docs/MODEL.md` §Periodic boundaries).
//!
//! 1. Each particle is wrapped into the box on the periodic axes: the whole boxes taken off
//!    (`offset`, kept per slot until the next build) make c − offset lie in [lo, hi).
//! 2. Every particle within one contact range 2 r_max + skin of a periodic face gets an image
//!    one box across it (and across each pair of faces, and the corner, when near several):
//!    the ghosts. They are partner slots N, N + 1, … after the N real slots; the pair passes
//!    see a ghost at its real slot's position plus its whole-box shift.
//! 3. The grid covers the real particles and the ghosts; real slots are sorted as in the
//!    open build (by cell, then by position), ghosts the same way among themselves. A real
//!    slot's list holds its real partners, then its ghost partners, each in increasing
//!    slot order. The box is at least two cells long (`periodic::MIN_BOX_PER_RANGE`), so a
//!    slot meets at most one image of any other slot and never its own: every pair in the
//!    lists is the minimum image.
//!
//! While no particle has moved half the skin, the images stay the minimum ones for every
//! pair that can touch, as the open lists stay complete.

use super::cell_list::CellList;
use super::{geometric_cmp, to_u32, Ghost};
use crate::parallel::chunks as par;
use nalgebra::Vector3;

impl CellList {
    /// Rebuilds the grid, the slot order, the ghosts and the lists for `pos` in the periodic
    /// box.
    pub(super) fn build_periodic(&mut self, pos: &[Vector3<f64>], radius: &[f64], parallel: bool) {
        let n = pos.len();
        to_u32(n);
        let box_ = self.periodic;
        let r_max = radius.iter().copied().fold(0.0, f64::max);
        let range = 2.0 * r_max + self.skin;
        let (off, all, ghost_of) = wrap_with_ghosts(&box_, pos, range);
        let g = ghost_of.len();
        to_u32(n + g);
        // 3. The grid over real particles and ghosts, and each one's cell.
        self.grid(&all, radius);
        let [nx, ny, nz] = self.dims;
        let (lo, h) = (self.origin, self.cell_size);
        let coord =
            |x: f64, o: f64, m: usize| -> usize { (((x - o) / h).floor() as usize).min(m - 1) };
        let cell: Vec<u32> = all
            .iter()
            .map(|p| {
                let (cx, cy, cz) = (
                    coord(p.x, lo.x, nx),
                    coord(p.y, lo.y, ny),
                    coord(p.z, lo.z, nz),
                );
                to_u32((cz * ny + cy) * nx + cx)
            })
            .collect();
        let cells = nx * ny * nz;
        // Counting sort by cell, then by position within each cell, of the entries `ids`.
        let sort = |ids: std::ops::Range<usize>| -> (Vec<u32>, Vec<u32>) {
            let mut start = vec![0u32; cells + 1];
            for e in ids.clone() {
                start[cell[e] as usize + 1] += 1;
            }
            for c in 0..cells {
                start[c + 1] += start[c];
            }
            let mut order = vec![0u32; ids.len()];
            let mut fill = start.clone();
            for e in ids {
                let f = &mut fill[cell[e] as usize];
                order[*f as usize] = e as u32;
                *f += 1;
            }
            for c in 0..cells {
                let (a, b) = (start[c] as usize, start[c + 1] as usize);
                if b - a > 1 {
                    order[a..b].sort_unstable_by(|&p, &q| geometric_cmp(&all, p, q));
                }
            }
            (start, order)
        };
        let (cell_start, order) = sort(0..n);
        let (ghost_start, ghost_order) = sort(n..n + g);
        self.cell_start = cell_start;
        let l = &mut self.lists;
        l.order = order;
        l.invert_order();
        l.ghosts.clear();
        l.ghosts.extend(ghost_order.iter().map(|&e| {
            let (i, shift) = ghost_of[e as usize - n];
            Ghost {
                slot: l.slot[i as usize],
                shift,
            }
        }));
        l.offset.clear();
        l.offset.extend(l.order.iter().map(|&i| off[i as usize]));
        let record = |e: u32| -> [f64; 4] {
            let p = all[e as usize];
            let src = if (e as usize) < n {
                e
            } else {
                ghost_of[e as usize - n].0
            };
            [p.x, p.y, p.z, radius[src as usize]]
        };
        let packed: Vec<[f64; 4]> = l.order.iter().map(|&e| record(e)).collect();
        let ghost_packed: Vec<[f64; 4]> = ghost_order.iter().map(|&e| record(e)).collect();
        let slot_cell: Vec<u32> = l.order.iter().map(|&i| cell[i as usize]).collect();
        // 4. The scan: real partners, then ghost partners (slots N + s), over 3 × 3 × 3 cells.
        let grid = Grid {
            dims: self.dims,
            cell_start: &self.cell_start,
            ghost_start: &ghost_start,
            packed: &packed,
            ghost_packed: &ghost_packed,
            slot_cell: &slot_cell,
            skin: self.skin,
        };
        grid.scan_into(l, parallel);
        self.x_build.clear();
        self.x_build.extend_from_slice(pos);
        self.builds += 1;
    }
}

/// The whole boxes taken off each particle (particle order), the wrapped positions followed
/// by the ghosts' positions, and each ghost's (source particle, shift).
#[allow(clippy::type_complexity)]
fn wrap_with_ghosts(
    box_: &crate::periodic::Periodic,
    pos: &[Vector3<f64>],
    range: f64,
) -> (Vec<[f64; 3]>, Vec<Vector3<f64>>, Vec<(u32, [f64; 3])>) {
    let n = pos.len();
    // 1. Wrapped positions and the whole boxes taken off, in particle order.
    let mut off = vec![[0.0f64; 3]; n];
    let mut all: Vec<Vector3<f64>> = Vec::with_capacity(n + n / 4);
    for (i, x) in pos.iter().enumerate() {
        let mut w = *x;
        for a in 0..3 {
            if let Some((lo, hi)) = box_.axes[a] {
                let l = hi - lo;
                let mut k = ((x[a] - lo) / l).floor();
                if !k.is_finite() {
                    k = 0.0;
                }
                let v = x[a] - k * l;
                if v >= hi {
                    k += 1.0;
                } else if v < lo {
                    k -= 1.0;
                }
                off[i][a] = k * l;
                w[a] = x[a] - off[i][a];
            }
        }
        all.push(w);
    }
    // 2. The ghosts, in particle order: (source particle, shift).
    let mut ghost_of: Vec<(u32, [f64; 3])> = Vec::new();
    for i in 0..n {
        let w = all[i];
        let mut options = [[0.0f64; 2]; 3];
        let mut count = [1usize; 3];
        for a in 0..3 {
            if let Some((lo, hi)) = box_.axes[a] {
                let l = hi - lo;
                if w[a] < lo + range {
                    options[a][1] = l;
                    count[a] = 2;
                } else if w[a] >= hi - range {
                    options[a][1] = -l;
                    count[a] = 2;
                }
            }
        }
        for cz in 0..count[2] {
            for cy in 0..count[1] {
                for cx in 0..count[0] {
                    if cx + cy + cz == 0 {
                        continue;
                    }
                    let s = [options[0][cx], options[1][cy], options[2][cz]];
                    ghost_of.push((i as u32, s));
                    all.push(w + Vector3::from(s));
                }
            }
        }
    }
    (off, all, ghost_of)
}

/// What the scan of a periodic build reads.
struct Grid<'a> {
    dims: [usize; 3],
    cell_start: &'a [u32],
    ghost_start: &'a [u32],
    packed: &'a [[f64; 4]],
    ghost_packed: &'a [[f64; 4]],
    slot_cell: &'a [u32],
    skin: f64,
}

impl Grid<'_> {
    /// The lists of every real slot into `l.start` and `l.list`.
    fn scan_into(&self, l: &mut super::NeighbourLists, parallel: bool) {
        let n = self.packed.len();
        let [nx, ny, nz] = self.dims;
        let (packed, ghost_packed, slot_cell) = (self.packed, self.ghost_packed, self.slot_cell);
        let (cell_start, ghost_start, skin) = (self.cell_start, self.ghost_start, self.skin);
        let scan = |range: std::ops::Range<usize>| -> (Vec<u32>, Vec<u32>) {
            let mut count = Vec::with_capacity(range.len());
            let mut list = Vec::with_capacity(range.len() * 16);
            for k in range {
                let [x, y, z, r] = packed[k];
                let c = slot_cell[k] as usize;
                let (cx, cy, cz) = (c % nx, (c / nx) % ny, c / (nx * ny));
                let before = list.len();
                let (x0, x1) = (cx.saturating_sub(1), (cx + 1).min(nx - 1));
                for (starts, recs, base) in
                    [(cell_start, packed, 0usize), (ghost_start, ghost_packed, n)]
                {
                    for zz in cz.saturating_sub(1)..=(cz + 1).min(nz - 1) {
                        for yy in cy.saturating_sub(1)..=(cy + 1).min(ny - 1) {
                            let row = (zz * ny + yy) * nx;
                            let a = starts[row + x0] as usize;
                            let b = starts[row + x1 + 1] as usize;
                            for (m, q) in recs[a..b].iter().enumerate() {
                                let m = base + a + m;
                                let (dx, dy, dz) = (x - q[0], y - q[1], z - q[2]);
                                let d2 = dx * dx + dy * dy + dz * dz;
                                let cut = r + q[3] + skin;
                                if d2 < cut * cut && m != k {
                                    list.push(m as u32);
                                }
                            }
                        }
                    }
                }
                count.push(to_u32(list.len() - before));
            }
            (count, list)
        };
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = if parallel && n > par::MIN_CHUNK {
            use rayon::prelude::*;
            let c = par::chunk_len(n);
            (0..n.div_ceil(c))
                .into_par_iter()
                .map(|k| scan(k * c..((k + 1) * c).min(n)))
                .collect()
        } else {
            vec![scan(0..n)]
        };
        let total: usize = chunks.iter().map(|c| c.1.len()).sum();
        to_u32(total);
        l.start.clear();
        l.start.reserve(n + 1);
        l.start.push(0);
        l.list.clear();
        l.list.reserve(total);
        let mut acc = 0u32;
        for (count, list) in &chunks {
            for &c in count {
                acc += c;
                l.start.push(acc);
            }
            l.list.extend_from_slice(list);
        }
    }
}
