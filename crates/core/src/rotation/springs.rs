//! The tangential springs ξ of the contacts: created at onset (ξ = 0), carried from step to
//! step, dropped at separation.

use nalgebra::Vector3;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A multiplicative hash of a 64-bit key (the two particle indices): the keys are small,
/// distinct integers, so the default SipHash's protection against chosen keys buys nothing
/// and costs a third of the pass.
#[derive(Debug, Default, Clone, Copy)]
pub struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x100_0000_01b3);
        }
    }
    fn write_u64(&mut self, k: u64) {
        // Fibonacci hashing; the high bits carry the mix, folded down for the table index.
        let h = k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        self.0 = h ^ (h >> 29);
    }
    fn write_u128(&mut self, k: u128) {
        // A pair key: its low half as `write_u64`, its image counts (high half, 0 without
        // periodic axes) mixed in with a second odd multiplier.
        let (lo, hi) = (k as u64, (k >> 64) as u64);
        let h = lo.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ hi.wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
        self.0 = h ^ (h >> 29);
    }
}

/// Springs by [`key`] (walls).
pub type Map = HashMap<u64, Vector3<f64>, BuildHasherDefault<KeyHasher>>;
/// Springs by [`pair_key`] (pairs).
pub type PairMap = HashMap<u128, Vector3<f64>, BuildHasherDefault<KeyHasher>>;

/// The key of pair (i, j), i < j, or of particle i at wall w.
#[inline]
pub(crate) fn key(i: usize, j: usize) -> u64 {
    ((i as u64) << 32) | j as u64
}

/// Bits per axis of a pair key's image count: counts in ±2²⁰ boxes are distinct.
const IMAGE_BITS: u32 = 21;

/// The key of pair (a, b) across `image` whole periodic boxes: the contact of a with the
/// image of b at x_b + image · L (`[0; 3]` without periodic axes, which leaves the key and
/// its hash those of [`key`]). Two images of one pair are two contacts.
#[inline]
pub(crate) fn pair_key(a: usize, b: usize, image: [i32; 3]) -> u128 {
    let mask = (1u64 << IMAGE_BITS) - 1;
    let packed = image.iter().enumerate().fold(0u64, |acc, (k, &c)| {
        acc | ((c as i64 as u64) & mask) << (IMAGE_BITS * k as u32)
    });
    u128::from(key(a, b)) | u128::from(packed) << 64
}

/// The pair and image of a [`pair_key`].
#[inline]
pub(crate) fn pair_of(k: u128) -> (usize, usize, [i32; 3]) {
    let (lo, hi) = (k as u64, (k >> 64) as u64);
    let shift = 64 - IMAGE_BITS;
    let count = |a: u32| (((hi >> (IMAGE_BITS * a)) << shift) as i64 >> shift) as i32;
    (
        (lo >> 32) as usize,
        (lo & 0xffff_ffff) as usize,
        [count(0), count(1), count(2)],
    )
}

/// The neighbour lists' layout the pair springs are stored in: the lists' build count, and a
/// copy of their slot order and rows, to carry the springs over to the next layout. With
/// periodic axes also the real slot of each ghost partner slot N + g and, per entry, the
/// whole boxes between the entry's two particles (`NeighbourLists::image_shift` counted in
/// boxes); both empty without.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Layout {
    pub(crate) builds: u64,
    pub(crate) order: Vec<u32>,
    pub(crate) start: Vec<u32>,
    pub(crate) list: Vec<u32>,
    pub(crate) ghost_slot: Vec<u32>,
    pub(crate) image: Vec<[i32; 3]>,
}

impl Layout {
    /// Calls `f(e, key, sign)` for every entry e that carries a spring: the entry of slot k
    /// whose partner's real slot is above k (each contact once). `key` is the pair's
    /// [`pair_key`], lower particle first; `sign` is 1 when the entry's ξ is that particle's
    /// against the other, −1 when the other way round.
    fn each_key(&self, mut f: impl FnMut(usize, u128, f64)) {
        let n = self.order.len();
        for k in 0..n {
            for e in self.start[k] as usize..self.start[k + 1] as usize {
                let p = self.list[e] as usize;
                let m = p.checked_sub(n).map_or(p, |g| self.ghost_slot[g] as usize);
                if m <= k {
                    continue;
                }
                let img = self.image.get(e).copied().unwrap_or([0; 3]);
                let (a, b) = (self.order[k] as usize, self.order[m] as usize);
                if a < b {
                    f(e, pair_key(a, b, img), 1.0);
                } else {
                    f(e, pair_key(b, a, img.map(|c| -c)), -1.0);
                }
            }
        }
    }
}

/// The springs of the pair contacts and of the wall contacts.
///
/// A pair's spring sits beside its entry in the neighbour lists (`pair_xi[e]` for the entry e
/// of slot k's row that names slot l > k; ξ is the displacement of slot k's particle against
/// slot l's), so the pass reads and writes it without a lookup; a zero spring is a pair
/// without contact. When the lists are rebuilt, [`Springs::align`] moves the springs to the
/// new entries. Wall springs are few (spheres at a wall) and sit in a map keyed by particle
/// and wall; the pass reads last step's from `walls` and writes this step's into
/// `next_walls`, so a contact that no longer touches is not written, which drops it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Springs {
    pub(crate) pair_xi: Vec<Vector3<f64>>,
    layout: Layout,
    pub(crate) walls: Map,
    pub(crate) next_walls: Map,
}

impl Springs {
    /// Number of contacts with a non-zero spring.
    pub fn len(&self) -> usize {
        self.pair_xi
            .iter()
            .filter(|x| **x != Vector3::zeros())
            .count()
            + self.walls.len()
    }
    /// True when no contact holds a spring.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The spring of pair (i, j): the displacement of i's contact point against j's, if the
    /// pair is in contact (across any periodic image).
    pub fn pair(&self, i: usize, j: usize) -> Option<Vector3<f64>> {
        let mut found = None;
        self.layout.each_key(|e, k, sign| {
            let (a, b, _) = pair_of(k);
            if self.pair_xi[e] != Vector3::zeros() && found.is_none() {
                if (a, b) == (i, j) {
                    found = Some(self.pair_xi[e] * sign);
                } else if (a, b) == (j, i) {
                    found = Some(-self.pair_xi[e] * sign);
                }
            }
        });
        found
    }
    /// The spring of particle `i` at wall `w`, if in contact.
    pub fn wall(&self, i: usize, w: usize) -> Option<Vector3<f64>> {
        self.walls.get(&key(i, w)).copied()
    }

    /// Moves the pair springs into the layout of lists of `entries` entries built `builds`
    /// times (`layout` makes it) if they are not in it: returns the springs of contacts that
    /// are no longer candidates, as (i, j, ξ), for their energy to be released.
    pub(crate) fn align(
        &mut self,
        builds: u64,
        entries: usize,
        layout: impl FnOnce() -> Layout,
    ) -> Vec<(usize, usize, Vector3<f64>)> {
        let l = &self.layout;
        if l.builds == builds && l.list.len() == entries && self.pair_xi.len() == entries {
            return Vec::new();
        }
        // The old springs by contact (ξ of the lower particle against the other).
        let mut old = PairMap::default();
        self.keyed_pairs(&mut old);
        self.layout = layout();
        self.pair_xi.clear();
        self.pair_xi.resize(entries, Vector3::zeros());
        if !old.is_empty() {
            let xi = &mut self.pair_xi;
            self.layout.each_key(|e, k, sign| {
                if let Some(x) = old.remove(&k) {
                    xi[e] = x * sign;
                }
            });
        }
        old.into_iter()
            .map(|(k, xi)| {
                let (a, b, _) = pair_of(k);
                (a, b, xi)
            })
            .collect()
    }

    /// Makes this step's wall springs the current ones (called by the pass when it has
    /// written them all).
    pub(crate) fn commit(&mut self) {
        std::mem::swap(&mut self.walls, &mut self.next_walls);
        self.next_walls.clear();
    }

    /// The springs' layout, for a checkpoint.
    pub(crate) fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Springs of a checkpoint: `pair_xi` in the layout given as [`Springs::layout`] gives
    /// it, and the wall springs in the order the map gave them. The layout must be well
    /// formed for `pair_xi` (`neighbours::SearchSnapshot::check`).
    pub(crate) fn restored(
        pair_xi: Vec<Vector3<f64>>,
        layout: Layout,
        walls: impl Iterator<Item = (u64, Vector3<f64>)>,
    ) -> Springs {
        Springs {
            pair_xi,
            layout,
            walls: walls.collect(),
            next_walls: Map::default(),
        }
    }

    // The springs by contact key: for a list rebuild (`align`) and for RK4's rate form
    // (`friction::rate`).
    /// The pair springs into `out` by [`pair_key`], lower particle first (ξ of it against
    /// the other).
    pub(crate) fn keyed_pairs(&self, out: &mut PairMap) {
        out.clear();
        let xi = &self.pair_xi;
        self.layout.each_key(|e, k, sign| {
            if xi[e] != Vector3::zeros() {
                out.insert(k, xi[e] * sign);
            }
        });
    }

    /// Replaces the springs by `pairs` (by [`pair_key`]) in the layout of lists of `entries`
    /// entries built `builds` times (`layout` makes it, if the springs are not in it), and
    /// the wall springs by `walls`. Every contact in `pairs` must be a candidate of the
    /// lists.
    pub(crate) fn set_keyed(
        &mut self,
        pairs: &PairMap,
        walls: &Map,
        (builds, entries): (u64, usize),
        layout: impl FnOnce() -> Layout,
    ) {
        if self.layout.builds != builds || self.layout.list.len() != entries {
            self.layout = layout();
        }
        self.pair_xi.clear();
        self.pair_xi.resize(entries, Vector3::zeros());
        if !pairs.is_empty() {
            let xi = &mut self.pair_xi;
            self.layout.each_key(|e, k, sign| {
                if let Some(x) = pairs.get(&k) {
                    xi[e] = x * sign;
                }
            });
        }
        self.walls.clone_from(walls);
        self.next_walls.clear();
    }

    /// Renumbers the particles: new particle k is old particle `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        let mut new_of_old = vec![0u32; order.len()];
        for (k, &old) in order.iter().enumerate() {
            new_of_old[old as usize] = k as u32;
        }
        // The pair springs sit by slot: only the layout's particle numbers change.
        for p in &mut self.layout.order {
            *p = new_of_old[*p as usize];
        }
        self.walls = self
            .walls
            .iter()
            .map(|(&k, &xi)| {
                let (a, w) = ((k >> 32) as usize, (k & 0xffff_ffff) as usize);
                (key(new_of_old[a] as usize, w), xi)
            })
            .collect();
    }
}
