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
}

pub type Map = HashMap<u64, Vector3<f64>, BuildHasherDefault<KeyHasher>>;

/// The key of pair (i, j), i < j, or of particle i at wall w.
#[inline]
pub(crate) fn key(i: usize, j: usize) -> u64 {
    ((i as u64) << 32) | j as u64
}

/// The neighbour lists' layout the pair springs are stored in: the lists' build count, and a
/// copy of their slot order and rows, to carry the springs over to the next layout.
#[derive(Debug, Clone, Default, PartialEq)]
struct Layout {
    builds: u64,
    order: Vec<u32>,
    start: Vec<u32>,
    list: Vec<u32>,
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
    /// pair is in contact.
    pub fn pair(&self, i: usize, j: usize) -> Option<Vector3<f64>> {
        let l = &self.layout;
        for k in 0..l.order.len() {
            for e in l.start[k] as usize..l.start[k + 1] as usize {
                let m = l.list[e] as usize;
                if m <= k || self.pair_xi[e] == Vector3::zeros() {
                    continue;
                }
                let (a, b) = (l.order[k] as usize, l.order[m] as usize);
                if (a, b) == (i, j) {
                    return Some(self.pair_xi[e]);
                }
                if (a, b) == (j, i) {
                    return Some(-self.pair_xi[e]);
                }
            }
        }
        None
    }
    /// The spring of particle `i` at wall `w`, if in contact.
    pub fn wall(&self, i: usize, w: usize) -> Option<Vector3<f64>> {
        self.walls.get(&key(i, w)).copied()
    }

    /// Moves the pair springs into the layout of `lists` (built `builds` times) if they are
    /// not in it: returns the springs of pairs that are no longer candidates, as (i, j, ξ),
    /// for their energy to be released.
    pub(crate) fn align(
        &mut self,
        order: &[u32],
        start: &[u32],
        list: &[u32],
        builds: u64,
    ) -> Vec<(usize, usize, Vector3<f64>)> {
        let l = &self.layout;
        if l.builds == builds && l.list.len() == list.len() && self.pair_xi.len() == list.len() {
            return Vec::new();
        }
        // The old springs by particle pair (i < j, ξ of i against j).
        let mut old: Map = Map::default();
        self.keyed_pairs(&mut old);
        self.pair_xi.clear();
        self.pair_xi.resize(list.len(), Vector3::zeros());
        if !old.is_empty() {
            for k in 0..order.len() {
                for e in start[k] as usize..start[k + 1] as usize {
                    let m = list[e] as usize;
                    if m <= k {
                        continue;
                    }
                    let (a, b) = (order[k] as usize, order[m] as usize);
                    if a < b {
                        if let Some(xi) = old.remove(&key(a, b)) {
                            self.pair_xi[e] = xi;
                        }
                    } else if let Some(xi) = old.remove(&key(b, a)) {
                        self.pair_xi[e] = -xi;
                    }
                }
            }
        }
        self.layout = Layout {
            builds,
            order: order.to_vec(),
            start: start.to_vec(),
            list: list.to_vec(),
        };
        old.into_iter()
            .map(|(k, xi)| ((k >> 32) as usize, (k & 0xffff_ffff) as usize, xi))
            .collect()
    }

    /// Makes this step's wall springs the current ones (called by the pass when it has
    /// written them all).
    pub(crate) fn commit(&mut self) {
        std::mem::swap(&mut self.walls, &mut self.next_walls);
        self.next_walls.clear();
    }

    /// The springs' layout for a checkpoint: the build count, slot order, row starts and
    /// partner slots they are stored in.
    pub(crate) fn layout(&self) -> (u64, &[u32], &[u32], &[u32]) {
        let l = &self.layout;
        (l.builds, &l.order, &l.start, &l.list)
    }

    /// Springs of a checkpoint: `pair_xi` in the layout given as [`Springs::layout`] gives
    /// it, and the wall springs in the order the map gave them. The layout must be well
    /// formed for `pair_xi` (`neighbours::SearchSnapshot::check`).
    pub(crate) fn restored(
        pair_xi: Vec<Vector3<f64>>,
        (builds, order, start, list): (u64, Vec<u32>, Vec<u32>, Vec<u32>),
        walls: impl Iterator<Item = (u64, Vector3<f64>)>,
    ) -> Springs {
        Springs {
            pair_xi,
            layout: Layout {
                builds,
                order,
                start,
                list,
            },
            walls: walls.collect(),
            next_walls: Map::default(),
        }
    }

    // The springs by contact key: for a list rebuild (`align`) and for RK4's rate form
    // (`friction::rate`).
    /// The pair springs into `out` by `key(a, b)`, a < b (ξ of a against b).
    pub(crate) fn keyed_pairs(&self, out: &mut Map) {
        out.clear();
        let l = &self.layout;
        for k in 0..l.order.len() {
            for e in l.start[k] as usize..l.start[k + 1] as usize {
                let m = l.list[e] as usize;
                let xi = self.pair_xi[e];
                if m <= k || xi == Vector3::zeros() {
                    continue;
                }
                let (a, b) = (l.order[k] as usize, l.order[m] as usize);
                if a < b {
                    out.insert(key(a, b), xi);
                } else {
                    out.insert(key(b, a), -xi);
                }
            }
        }
    }

    /// Replaces the springs by `pairs` (by `key(a, b)`, a < b) in the layout of the lists
    /// `order`, `start`, `list` (built `builds` times), and the wall springs by `walls`. Every
    /// pair in `pairs` must be a candidate of the lists.
    pub(crate) fn set_keyed(
        &mut self,
        pairs: &Map,
        walls: &Map,
        (order, start, list, builds): (&[u32], &[u32], &[u32], u64),
    ) {
        self.pair_xi.clear();
        self.pair_xi.resize(list.len(), Vector3::zeros());
        if !pairs.is_empty() {
            for k in 0..order.len() {
                for e in start[k] as usize..start[k + 1] as usize {
                    let m = list[e] as usize;
                    if m <= k {
                        continue;
                    }
                    let (a, b) = (order[k] as usize, order[m] as usize);
                    if a < b {
                        if let Some(xi) = pairs.get(&key(a, b)) {
                            self.pair_xi[e] = *xi;
                        }
                    } else if let Some(xi) = pairs.get(&key(b, a)) {
                        self.pair_xi[e] = -xi;
                    }
                }
            }
        }
        if self.layout.builds != builds || self.layout.list.len() != list.len() {
            self.layout = Layout {
                builds,
                order: order.to_vec(),
                start: start.to_vec(),
                list: list.to_vec(),
            };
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
