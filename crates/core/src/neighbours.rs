//! Candidate contact partners of each particle.
//!
//! The pair loop in [`crate::model`] gathers over a per-particle list of candidates (CSR form:
//! `start[k]..start[k+1]` indexes `list`). Each particle sees its partners from its own side,
//! so the passes parallelise per particle without atomics and give the same result for any
//! thread count. A candidate is only a candidate: the pair loop checks the actual overlap.
//!
//! # Slots: particles sorted for locality
//!
//! The lists are kept in *slot* space. A search sorts the particles into an order of its own
//! ([`NeighbourLists::order`]: slot k holds particle `order[k]`; [`NeighbourLists::slot`] is
//! the inverse), and `start`/`list` index slots. The cell list sorts by grid cell, so a
//! particle's partners sit next to it in memory and the pair loop, which runs over slots on
//! copies of the particle data laid out in slot order, streams through cache. Within a cell
//! (and for brute force, over all particles) the order is by position, x then y then z, so the
//! slot order is a function of the geometry alone: permuting the scene's particles permutes
//! nothing that the pair loop sums, and results are bitwise independent of particle order
//! (only particles at exactly the same position fall back to their index to break the tie).
//!
//! # Strategies
//!
//! * [`BruteForce`]: every other particle is a candidate; no rebuilds, O(N²) per pass.
//! * [`CellList`]: a uniform grid whose cell edge is the largest contact range plus a Verlet
//!   skin; lists hold pairs within r_i + r_j + skin and are rebuilt only when some particle
//!   has moved more than half the skin since the last build. O(N) per pass.
//! * [`auto`] picks brute force below [`BRUTE_FORCE_BELOW`] particles, the cell list above
//!   (the crossover is measured by `benches/scaling.rs`, see `docs/PERFORMANCE.md`).

mod cell_list;
mod images;

pub use cell_list::{CellList, DEFAULT_SKIN_FRACTION};

use crate::periodic::Periodic;
use nalgebra::Vector3;
use std::cmp::Ordering;

/// Per-particle candidate lists in compressed-sparse-row form, over slots.
#[derive(Debug, Clone, Default)]
pub struct NeighbourLists {
    /// `order[k]` is the particle in slot k; len = N.
    pub order: Vec<u32>,
    /// `slot[i]` is the slot of particle i (the inverse of `order`); len = N.
    pub slot: Vec<u32>,
    /// `start[k]..start[k+1]` is the range of slot k's partners in `list`; len = N + 1.
    pub start: Vec<u32>,
    /// Partner slots, in increasing slot order within each range.
    pub list: Vec<u32>,
    /// Whether `order` is the identity: the particles are numbered in slot order (after
    /// [`NeighbourSearch::relabel_as_slots`]), so the pair passes read and write the
    /// particle arrays in place, without gathers.
    pub identity: bool,
    /// Periodic boundaries (empty without periodic axes). `ghosts[g]` is partner
    /// slot N + g: the image of real slot `ghosts[g].slot` shifted by whole boxes.
    pub ghosts: Vec<Ghost>,
    /// Per real slot, the whole boxes taken off its position at the list build: the pair
    /// passes see `c − offset[k]`, the position wrapped into the box then. Empty without
    /// periodic axes.
    pub offset: Vec<[f64; 3]>,
}

/// A periodic image of a real slot, a partner slot beyond the N real ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ghost {
    /// The real slot it is an image of.
    pub slot: u32,
    /// Its position minus the real slot's (as the pair passes see it) [m].
    pub shift: [f64; 3],
}

impl NeighbourLists {
    /// Number of particles covered.
    pub fn len(&self) -> usize {
        self.order.len()
    }
    /// True when the lists cover no particle.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }
    /// The candidate slots of slot `k`.
    #[inline]
    pub fn of_slot(&self, k: usize) -> &[u32] {
        &self.list[self.start[k] as usize..self.start[k + 1] as usize]
    }
    /// The real slot of partner slot `l`: itself, or the slot a ghost is an image of.
    #[inline]
    pub fn real_slot(&self, l: u32) -> usize {
        match (l as usize).checked_sub(self.order.len()) {
            Some(g) => self.ghosts[g].slot as usize,
            None => l as usize,
        }
    }
    /// The whole boxes S between slot `k` and its partner slot `p` as the pair passes see
    /// them: c_k − c_p = (x_i − x_j) − S for the particles' own (unwrapped) positions, S =
    /// offset_k − offset_l + the ghost's shift (l the real slot of p). Zero without periodic
    /// axes.
    #[inline]
    pub fn image_shift(&self, k: usize, p: u32) -> [f64; 3] {
        if self.offset.is_empty() {
            return [0.0; 3];
        }
        let l = self.real_slot(p);
        let g = (p as usize)
            .checked_sub(self.order.len())
            .map_or([0.0; 3], |g| self.ghosts[g].shift);
        let (a, b) = (self.offset[k], self.offset[l]);
        [a[0] - b[0] + g[0], a[1] - b[1] + g[1], a[2] - b[2] + g[2]]
    }
    /// The candidate partners (particle indices) of particle `i`; a periodic image counts
    /// as the particle it is an image of.
    pub fn partners(&self, i: usize) -> impl Iterator<Item = usize> + '_ {
        self.of_slot(self.slot[i] as usize)
            .iter()
            .map(|&l| self.order[self.real_slot(l)] as usize)
    }
    /// Every candidate pair once, as particle indices (i, j) with i < j, in increasing i.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.len()).flat_map(move |i| {
            self.partners(i)
                .filter(move |&j| j > i)
                .map(move |j| (i, j))
        })
    }
    /// Heap memory held by the lists [bytes].
    pub fn heap_bytes(&self) -> usize {
        4 * (self.order.capacity()
            + self.slot.capacity()
            + self.start.capacity()
            + self.list.capacity())
            + 32 * self.ghosts.capacity()
            + 24 * self.offset.capacity()
    }
    /// Fills `slot` as the inverse of `order`, and `identity`.
    fn invert_order(&mut self) {
        self.slot.clear();
        self.slot.resize(self.order.len(), 0);
        for (k, &i) in self.order.iter().enumerate() {
            self.slot[i as usize] = k as u32;
        }
        self.identity = self.order.iter().enumerate().all(|(k, &i)| i as usize == k);
    }

    /// Renumbers the particles as their slots: returns the old `order` (new particle k is old
    /// particle `order[k]`) and makes `order` and `slot` the identity. `start` and `list`
    /// index slots, so they stay as they are. `None` when the order is the identity already.
    fn relabel_as_slots(&mut self) -> Option<Vec<u32>> {
        if self.identity {
            return None;
        }
        let old = std::mem::take(&mut self.order);
        self.order.extend(0..to_u32(old.len()));
        self.slot.clear();
        self.slot.extend_from_slice(&self.order);
        self.identity = true;
        Some(old)
    }
}

/// A strategy that keeps [`NeighbourLists`] valid as the particles move.
pub trait NeighbourSearch: Send + Sync {
    /// Brings the lists up to date for `position`; returns true when they were rebuilt (then
    /// the slot order may have changed). With `parallel`, a rebuild may use the current rayon
    /// pool; the lists are the same either way. Radii must not change between calls.
    fn update(&mut self, position: &[Vector3<f64>], radius: &[f64], parallel: bool) -> bool;
    /// The current lists.
    fn lists(&self) -> &NeighbourLists;
    /// Human-readable name of the strategy.
    fn name(&self) -> &'static str;
    /// How many times the lists were built.
    fn builds(&self) -> u64;
    /// Heap memory held by the search, lists included [bytes].
    fn heap_bytes(&self) -> usize {
        self.lists().heap_bytes()
    }
    /// The positions the lists were built for (in the current numbering), for a search that
    /// rebuilds when a particle has moved too far from them; `None` for one that does not
    /// look at displacements. A caller that moves the particles can measure the largest
    /// displacement as it moves them and pass it to [`NeighbourSearch::update_measured`].
    fn built_at(&self) -> Option<&[Vector3<f64>]> {
        None
    }
    /// How far, at most, any particle is from where it was at the last list build while the
    /// lists are current (after an [`NeighbourSearch::update`] that kept them): the cell
    /// list rebuilds once a particle has moved half its skin, so that is its bound. `None`
    /// for a search that bounds nothing (brute force never rebuilds). The model uses it to
    /// skip the wall test for spheres that were far from every wall at the build, so a
    /// search that gives a bound must also count every build in
    /// [`NeighbourSearch::builds`] (the model finds its wall candidates again when the count
    /// changes) and give the positions of the last build in
    /// [`NeighbourSearch::built_at`]; the radii must not change between builds.
    fn displacement_bound(&self) -> Option<f64> {
        None
    }
    /// [`NeighbourSearch::update`] given the largest squared displacement `max_d2` from
    /// [`NeighbourSearch::built_at`] (exactly the maximum of |x_i − x_build,i|²), measured by
    /// the caller: the same lists, without the search's own pass over the positions.
    fn update_measured(
        &mut self,
        position: &[Vector3<f64>],
        radius: &[f64],
        parallel: bool,
        max_d2: f64,
    ) -> bool {
        let _ = max_d2;
        self.update(position, radius, parallel)
    }
    /// Renumbers the particles as the current slots (the run loop's relabelling,
    /// `crate::run`): returns the old order (new particle k is old particle `order[k]`), after
    /// which `order` is the identity and the search's own per-particle data follow the new
    /// numbers; `None` when the order is the identity already. The caller must renumber every
    /// per-particle array it passes in later the same way.
    fn relabel_as_slots(&mut self) -> Option<Vec<u32>>;
    /// The search's state, for a checkpoint: the lists, the build count, and the positions
    /// of the last build when the search keeps them.
    fn snapshot(&self) -> SearchSnapshot {
        SearchSnapshot {
            order: self.lists().order.clone(),
            start: self.lists().start.clone(),
            list: self.lists().list.clone(),
            ghosts: self.lists().ghosts.clone(),
            offset: self.lists().offset.clone(),
            builds: self.builds(),
            built_at: self.built_at().map(<[_]>::to_vec),
        }
    }
    /// Takes the state of a [`NeighbourSearch::snapshot`] of a search of the same kind and
    /// parameters (a resumed run, `crate::run`), so that it keeps the same lists and rebuilds
    /// when the original would have. The snapshot must be [`SearchSnapshot::check`]ed. A
    /// search that cannot resume says why (the default).
    fn restore(&mut self, snapshot: SearchSnapshot) -> std::result::Result<(), String> {
        let _ = snapshot;
        Err(format!(
            "the {} search cannot resume from a checkpoint",
            self.name()
        ))
    }
    /// Sets the periodic box before the first update; returns false when the
    /// search cannot take one (then only a box without periodic axes is accepted).
    fn set_periodic(&mut self, periodic: Periodic) -> bool {
        periodic.is_none()
    }
}

/// A neighbour search's state in a checkpoint ([`NeighbourSearch::snapshot`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SearchSnapshot {
    pub order: Vec<u32>,
    pub start: Vec<u32>,
    pub list: Vec<u32>,
    /// Periodic images (empty without periodic axes): `NeighbourLists::ghosts`.
    pub ghosts: Vec<Ghost>,
    /// Per slot, the whole boxes taken off at the build (empty without periodic axes).
    pub offset: Vec<[f64; 3]>,
    pub builds: u64,
    pub built_at: Option<Vec<Vector3<f64>>>,
}

impl SearchSnapshot {
    /// Checks that the lists are well formed for `n` particles (`order` a permutation, rows
    /// in range and increasing), so that no pass indexes out of them: the reason if not.
    pub fn check(&self, n: usize) -> std::result::Result<(), String> {
        if self.order.len() != n || self.start.len() != n + 1 {
            return Err(format!(
                "lists of {} slots and {} row starts for {n} particles",
                self.order.len(),
                self.start.len()
            ));
        }
        let mut seen = vec![false; n];
        for &i in &self.order {
            match seen.get_mut(i as usize) {
                Some(s) if !*s => *s = true,
                _ => {
                    return Err(format!(
                        "the slot order is not a permutation (particle {i})"
                    ))
                }
            }
        }
        if self.start[0] != 0 || self.start[n] as usize != self.list.len() {
            return Err("the row starts do not span the list".into());
        }
        // Partner slots N + g are the periodic images.
        let slots = n + self.ghosts.len();
        for k in 0..n {
            let (a, b) = (self.start[k] as usize, self.start[k + 1] as usize);
            if a > b {
                return Err(format!("row {k} ends before it starts"));
            }
            let row = &self.list[a..b];
            if row.iter().any(|&m| m as usize >= slots || m as usize == k) {
                return Err(format!("row {k} names slots out of range"));
            }
        }
        if self.ghosts.iter().any(|g| g.slot as usize >= n) {
            return Err("a periodic image names a slot out of range".into());
        }
        if !(self.offset.is_empty() || self.offset.len() == n) {
            return Err("the periodic offsets are not one per slot".into());
        }
        if self.built_at.as_ref().is_some_and(|x| x.len() != n) {
            return Err("the build positions are not one per particle".into());
        }
        Ok(())
    }

    /// The lists it holds.
    pub(crate) fn lists(&self) -> NeighbourLists {
        let mut lists = NeighbourLists {
            order: self.order.clone(),
            start: self.start.clone(),
            list: self.list.clone(),
            ghosts: self.ghosts.clone(),
            offset: self.offset.clone(),
            ..NeighbourLists::default()
        };
        lists.invert_order();
        lists
    }
}

/// The total order of particles used within cells and by brute force: by position x, then y,
/// then z; the index breaks ties only between coincident particles.
#[inline]
pub(crate) fn geometric_cmp(pos: &[Vector3<f64>], a: u32, b: u32) -> Ordering {
    let (p, q) = (&pos[a as usize], &pos[b as usize]);
    p.x.total_cmp(&q.x)
        .then(p.y.total_cmp(&q.y))
        .then(p.z.total_cmp(&q.z))
        .then(a.cmp(&b))
}

/// Converts a count to the lists' index type. Lists are indexed with u32 to halve their
/// memory; 4·10⁹ particles or list entries are beyond any machine this runs on.
#[inline]
pub(crate) fn to_u32(x: usize) -> u32 {
    u32::try_from(x).expect("neighbour lists are limited to 2^32 - 1 particles and entries")
}

/// Every other particle is a candidate: O(N²), fastest for a handful of particles.
#[derive(Debug, Clone, Default)]
pub struct BruteForce {
    lists: NeighbourLists,
    builds: u64,
}

impl NeighbourSearch for BruteForce {
    fn update(&mut self, position: &[Vector3<f64>], _radius: &[f64], _parallel: bool) -> bool {
        let n = position.len();
        if self.builds > 0 && self.lists.len() == n {
            return false;
        }
        let l = &mut self.lists;
        l.order.clear();
        l.order.extend(0..to_u32(n));
        l.order
            .sort_unstable_by(|&a, &b| geometric_cmp(position, a, b));
        l.invert_order();
        l.start.clear();
        l.list.clear();
        l.start.push(0);
        for k in 0..n as u32 {
            l.list.extend((0..n as u32).filter(|&m| m != k));
            l.start.push(to_u32(l.list.len()));
        }
        self.builds += 1;
        true
    }
    fn lists(&self) -> &NeighbourLists {
        &self.lists
    }
    fn name(&self) -> &'static str {
        "brute-force"
    }
    fn builds(&self) -> u64 {
        self.builds
    }
    fn relabel_as_slots(&mut self) -> Option<Vec<u32>> {
        self.lists.relabel_as_slots()
    }
    fn restore(&mut self, snapshot: SearchSnapshot) -> std::result::Result<(), String> {
        self.lists = snapshot.lists();
        self.builds = snapshot.builds;
        Ok(())
    }
}

/// Brute force is chosen for scenes with fewer particles than this. Measured with
/// `cargo bench --bench scaling -- crossover` (`docs/PERFORMANCE.md`): brute force is faster
/// per step for 2 and 4 particles (it skips the displacement check), the cell list from 8 on
/// (on a dilute gas and on a dense bed alike), and several times faster by 64.
pub const BRUTE_FORCE_BELOW: usize = 8;

/// The search for a scene with these radii: [`BruteForce`] below [`BRUTE_FORCE_BELOW`]
/// particles, else a [`CellList`] with the default skin.
pub fn auto(radius: &[f64]) -> Box<dyn NeighbourSearch> {
    if radius.len() < BRUTE_FORCE_BELOW {
        Box::new(BruteForce::default())
    } else {
        Box::new(CellList::for_radii(radius))
    }
}

/// [`auto`] for a scene with a periodic box: the cell list at any size, since brute force's
/// one list of every pair cannot follow the images as the particles cross the faces.
pub fn auto_periodic(radius: &[f64], periodic: Periodic) -> Box<dyn NeighbourSearch> {
    if periodic.is_none() {
        return auto(radius);
    }
    let mut c = CellList::for_radii(radius);
    c.set_periodic(periodic);
    Box::new(c)
}

/// Two particles that surely overlap in a crowded scene, found in O(N log N) without any
/// pair list: the centres are binned into cubes of edge 2 r_min / √3 (slightly less), whose
/// diagonal is below r_i + r_j for every pair, so any two centres in one cube overlap. Of
/// the cubes holding two or more, the pair returned is the lowest (i, j) of the first two
/// indices in each. Scenes whose overlaps are sparse may give `None` and still overlap (the
/// candidate lists then stay short, and the full check finds them); a pile of coincident or
/// deeply interpenetrating particles, whose lists would grow as N², never does.
pub fn crowded_pair(position: &[Vector3<f64>], radius: &[f64]) -> Option<(usize, usize)> {
    let r_min = radius.iter().copied().fold(f64::INFINITY, f64::min);
    let h = 2.0 * r_min / 3f64.sqrt() * (1.0 - 1e-9);
    if !(h.is_normal() && h > 0.0) {
        return None;
    }
    // Cube coordinates well inside i64 and exact: |x / h| below 2^52.
    let limit = (1u64 << 52) as f64;
    let mut keys: Vec<([i64; 3], u32)> = position
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let c = [p.x / h, p.y / h, p.z / h];
            c.iter()
                .all(|x| x.abs() < limit)
                .then(|| (c.map(|x| x.floor() as i64), i as u32))
        })
        .collect();
    keys.sort_unstable();
    keys.windows(2)
        .filter(|w| w[0].0 == w[1].0)
        .map(|w| (w[0].1 as usize, w[1].1 as usize))
        .filter(|&(i, j)| (position[i] - position[j]).norm() < radius[i] + radius[j])
        .min()
}
