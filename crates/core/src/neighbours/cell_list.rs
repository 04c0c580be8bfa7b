//! A uniform-grid cell list with a Verlet skin.
//!
//! Build (O(N), rare):
//! 1. The grid covers the bounding box of the (finite) positions with cubic cells of edge
//!    h ≥ 2 r_max + skin, the largest contact range plus the skin, so every pair within
//!    r_i + r_j + skin lies in the same or an adjacent cell, whatever the radii. If that would
//!    make more than 2N cells (a sparse, spread-out scene), h grows until it does not.
//! 2. Particles are counting-sorted by cell (x fastest, then y, then z), then by position
//!    within their cell: slot order (see the module docs of [`crate::neighbours`]).
//! 3. For each slot, the 3 × 3 × 3 block of cells around it is scanned; the x-neighbours in a
//!    row of cells are contiguous slots, so this is nine slot ranges. A partner is kept when
//!    d² < (r_i + r_j + skin)². The lists are full (each pair appears in both lists) and come
//!    out in increasing slot order. The scan runs in parallel over chunks of slots.
//!
//! Update (every evaluation, O(N) streaming): the largest displacement since the build is
//! compared with half the skin. While no particle has moved that far, no two have closed
//! their distance by more than a skin, so every pair now closer than r_i + r_j is still in
//! the lists; beyond it the lists are rebuilt.

use super::{geometric_cmp, to_u32, NeighbourLists, NeighbourSearch, SearchSnapshot};
use crate::parallel::chunks as par;
use crate::periodic::Periodic;
use nalgebra::Vector3;

/// Default skin as a fraction of the largest contact range 2 r_max. A thicker skin means
/// rarer rebuilds and longer lists; at 0.1 an fcc bed keeps exactly its 12 nearest
/// neighbours as candidates while its particles may each move 0.1 r_max between builds.
pub const DEFAULT_SKIN_FRACTION: f64 = 0.1;

/// A grid never has more cells than this many per particle (plus a small floor).
const MAX_CELLS_PER_PARTICLE: usize = 2;

/// Uniform-grid cell list with a Verlet skin. See the module docs.
#[derive(Debug, Clone)]
pub struct CellList {
    pub(super) skin: f64,
    pub(super) lists: NeighbourLists,
    /// Positions at the last build, particle order.
    pub(super) x_build: Vec<Vector3<f64>>,
    pub(super) cell_size: f64,
    pub(super) dims: [usize; 3],
    pub(super) origin: Vector3<f64>,
    /// `cell_start[c]..cell_start[c+1]` are the slots in cell c; len = cells + 1.
    pub(super) cell_start: Vec<u32>,
    pub(super) builds: u64,
    /// The periodic box: none by default ([`super::images`]).
    pub(super) periodic: Periodic,
}

impl CellList {
    /// A cell list with the given skin [m] (finite, ≥ 0).
    pub fn new(skin: f64) -> CellList {
        assert!(
            skin.is_finite() && skin >= 0.0,
            "the skin must be finite and >= 0, got {skin}"
        );
        CellList {
            skin,
            lists: NeighbourLists::default(),
            x_build: Vec::new(),
            cell_size: 0.0,
            dims: [0; 3],
            origin: Vector3::zeros(),
            cell_start: Vec::new(),
            builds: 0,
            periodic: Periodic::default(),
        }
    }

    /// A cell list whose skin is [`DEFAULT_SKIN_FRACTION`] of the largest contact range.
    pub fn for_radii(radius: &[f64]) -> CellList {
        let r_max = radius.iter().copied().fold(0.0, f64::max);
        CellList::new(DEFAULT_SKIN_FRACTION * 2.0 * r_max)
    }

    /// The Verlet skin [m].
    pub fn skin(&self) -> f64 {
        self.skin
    }
    /// Edge of the grid's cubic cells at the last build [m].
    pub fn cell_size(&self) -> f64 {
        self.cell_size
    }
    /// Cells along x, y, z at the last build.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }
    /// Lower corner of the grid at the last build [m].
    pub fn origin(&self) -> Vector3<f64> {
        self.origin
    }

    /// Sets up the grid for `pos`: origin, cell size and dims.
    pub(super) fn grid(&mut self, pos: &[Vector3<f64>], radius: &[f64]) {
        let n = pos.len();
        let r_max = radius.iter().copied().fold(0.0, f64::max);
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for p in pos.iter().filter(|p| p.iter().all(|c| c.is_finite())) {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if lo.x > hi.x {
            // No finite position: one cell.
            lo = Vector3::zeros();
            hi = Vector3::zeros();
        }
        let ext = hi - lo;
        // The margin keeps |cell_i - cell_j| <= 1 for every pair within range despite the
        // rounding of (x - lo) / h, which is relative to the coordinates' magnitude.
        let scale = lo.abs().max().max(hi.abs().max());
        let range = 2.0 * r_max + self.skin;
        let mut h = range * (1.0 + 1e-9) + 16.0 * f64::EPSILON * scale;
        if h <= 0.0 || !h.is_finite() {
            h = f64::MIN_POSITIVE;
        }
        let cap = (MAX_CELLS_PER_PARTICLE * n).max(64) as f64;
        let count = |h: f64| -> [f64; 3] { [0, 1, 2].map(|a| (ext[a] / h).floor() + 1.0) };
        let mut d = count(h);
        if !(d[0] * d[1] * d[2]).is_finite() || !ext.iter().all(|e| e.is_finite()) {
            // Coordinates near the f64 range: give up on the grid, one cell.
            h = f64::INFINITY;
            d = [1.0; 3];
        } else {
            while d[0] * d[1] * d[2] > cap {
                h *= (d[0] * d[1] * d[2] / cap).cbrt().max(1.01);
                d = count(h);
            }
        }
        self.origin = lo;
        self.cell_size = h;
        self.dims = d.map(|x| x as usize);
    }

    /// Rebuilds the grid, the slot order and the lists for `pos`.
    fn build(&mut self, pos: &[Vector3<f64>], radius: &[f64], parallel: bool) {
        if !self.periodic.is_none() {
            return self.build_periodic(pos, radius, parallel);
        }
        let n = pos.len();
        to_u32(n);
        self.grid(pos, radius);
        let [nx, ny, nz] = self.dims;
        let (lo, h) = (self.origin, self.cell_size);
        let coord = |x: f64, o: f64, m: usize| -> usize {
            // NaN and negative values cast to 0, +inf saturates: both are clamped in range.
            (((x - o) / h).floor() as usize).min(m - 1)
        };
        // 1. Cell of each particle. (Build scratch is allocated per build, which is rare, so
        // that it holds no memory between builds.)
        let cell: Vec<u32> = pos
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
        // 2. Counting sort by cell, then by position within each cell.
        let cells = nx * ny * nz;
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        for &c in &cell {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        let l = &mut self.lists;
        l.order.clear();
        l.order.resize(n, 0);
        {
            let mut fill = self.cell_start.clone();
            for (i, &c) in cell.iter().enumerate() {
                let f = &mut fill[c as usize];
                l.order[*f as usize] = i as u32;
                *f += 1;
            }
        }
        for c in 0..cells {
            let (a, b) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
            if b - a > 1 {
                l.order[a..b].sort_unstable_by(|&p, &q| geometric_cmp(pos, p, q));
            }
        }
        l.invert_order();
        // Slot-order copies for the scan.
        let order = &l.order;
        let packed: Vec<[f64; 4]> = order
            .iter()
            .map(|&i| {
                let (p, r) = (pos[i as usize], radius[i as usize]);
                [p.x, p.y, p.z, r]
            })
            .collect();
        let slot_cell: Vec<u32> = order.iter().map(|&i| cell[i as usize]).collect();
        // 3. The scan, over chunks of slots; each chunk's lists are concatenated in order.
        let skin = self.skin;
        let cell_start = &self.cell_start;
        let scan = |range: std::ops::Range<usize>| -> (Vec<u32>, Vec<u32>) {
            let mut count = Vec::with_capacity(range.len());
            let mut list = Vec::with_capacity(range.len() * 16);
            for k in range {
                let [x, y, z, r] = packed[k];
                let c = slot_cell[k] as usize;
                let (cx, cy, cz) = (c % nx, (c / nx) % ny, c / (nx * ny));
                let before = list.len();
                let (x0, x1) = (cx.saturating_sub(1), (cx + 1).min(nx - 1));
                for zz in cz.saturating_sub(1)..=(cz + 1).min(nz - 1) {
                    for yy in cy.saturating_sub(1)..=(cy + 1).min(ny - 1) {
                        let row = (zz * ny + yy) * nx;
                        let a = cell_start[row + x0] as usize;
                        let b = cell_start[row + x1 + 1] as usize;
                        for (m, q) in packed[a..b].iter().enumerate() {
                            let m = a + m;
                            let (dx, dy, dz) = (x - q[0], y - q[1], z - q[2]);
                            let d2 = dx * dx + dy * dy + dz * dz;
                            let cut = r + q[3] + skin;
                            if d2 < cut * cut && m != k {
                                list.push(m as u32);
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
        self.x_build.clear();
        self.x_build.extend_from_slice(pos);
        self.builds += 1;
    }
}

impl NeighbourSearch for CellList {
    fn update(&mut self, position: &[Vector3<f64>], radius: &[f64], parallel: bool) -> bool {
        debug_assert_eq!(position.len(), radius.len());
        let n = position.len();
        if self.builds == 0 || self.x_build.len() != n {
            self.build(position, radius, parallel);
            return true;
        }
        let x_build = &self.x_build;
        let max_d2 = par::ranges(
            parallel,
            n,
            |r| {
                // Four running maxima, so that the comparisons do not wait on each other.
                let (x, x0) = (&position[r.clone()], &x_build[r]);
                let mut m = [0.0f64; 4];
                let mut blocks = x.chunks_exact(4).zip(x0.chunks_exact(4));
                for (a, b) in &mut blocks {
                    for j in 0..4 {
                        m[j] = m[j].max((a[j] - b[j]).norm_squared());
                    }
                }
                let done = x.len() / 4 * 4;
                for (a, b) in x[done..].iter().zip(&x0[done..]) {
                    m[0] = m[0].max((a - b).norm_squared());
                }
                m[0].max(m[1]).max(m[2].max(m[3]))
            },
            || 0.0,
            f64::max,
        );
        self.update_measured(position, radius, parallel, max_d2)
    }
    fn built_at(&self) -> Option<&[Vector3<f64>]> {
        (self.builds > 0).then_some(&self.x_build[..])
    }
    fn displacement_bound(&self) -> Option<f64> {
        (self.builds > 0).then_some(0.5 * self.skin)
    }
    fn update_measured(
        &mut self,
        position: &[Vector3<f64>],
        radius: &[f64],
        parallel: bool,
        max_d2: f64,
    ) -> bool {
        let half = 0.5 * self.skin;
        if self.builds == 0 || self.x_build.len() != position.len() || max_d2 > half * half {
            self.build(position, radius, parallel);
            true
        } else {
            false
        }
    }
    fn lists(&self) -> &NeighbourLists {
        &self.lists
    }
    fn name(&self) -> &'static str {
        "cell-list"
    }
    fn builds(&self) -> u64 {
        self.builds
    }
    fn heap_bytes(&self) -> usize {
        self.lists.heap_bytes() + 24 * self.x_build.capacity() + 4 * self.cell_start.capacity()
    }
    fn set_periodic(&mut self, periodic: Periodic) -> bool {
        self.periodic = periodic;
        self.builds = 0;
        true
    }
    fn relabel_as_slots(&mut self) -> Option<Vec<u32>> {
        let order = self.lists.relabel_as_slots()?;
        self.x_build = crate::state::permuted(&self.x_build, &order);
        Some(order)
    }
    fn restore(&mut self, snapshot: SearchSnapshot) -> std::result::Result<(), String> {
        self.lists = snapshot.lists();
        self.builds = snapshot.builds;
        self.x_build = snapshot.built_at.unwrap_or_default();
        Ok(())
    }
}
