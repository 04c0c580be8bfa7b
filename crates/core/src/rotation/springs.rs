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

/// The springs of the pair contacts and of the wall contacts, each keyed by its two indices.
/// The pass reads last step's springs from `pairs`/`walls` and writes this step's into the
/// spare maps, then swaps them: a contact that is no longer touching is not written, which
/// drops it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Springs {
    pub(crate) pairs: Map,
    pub(crate) walls: Map,
    pub(crate) next_pairs: Map,
    pub(crate) next_walls: Map,
}

impl Springs {
    /// Number of contacts with a spring.
    pub fn len(&self) -> usize {
        self.pairs.len() + self.walls.len()
    }
    /// True when no contact holds a spring.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The spring of pair (i, j) (either order), if the pair is in contact.
    pub fn pair(&self, i: usize, j: usize) -> Option<Vector3<f64>> {
        self.pairs.get(&key(i.min(j), i.max(j))).copied()
    }
    /// The spring of particle `i` at wall `w`, if in contact.
    pub fn wall(&self, i: usize, w: usize) -> Option<Vector3<f64>> {
        self.walls.get(&key(i, w)).copied()
    }

    /// Makes this step's springs the current ones (called by the pass when it has written
    /// them all).
    pub(crate) fn commit(&mut self) {
        std::mem::swap(&mut self.pairs, &mut self.next_pairs);
        std::mem::swap(&mut self.walls, &mut self.next_walls);
        self.next_pairs.clear();
        self.next_walls.clear();
    }

    /// Renumbers the particles: new particle k is old particle `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        let mut new_of_old = vec![0u32; order.len()];
        for (k, &old) in order.iter().enumerate() {
            new_of_old[old as usize] = k as u32;
        }
        let renumber = |m: &Map, pair: bool| -> Map {
            m.iter()
                .map(|(&k, &xi)| {
                    let (a, b) = ((k >> 32) as usize, (k & 0xffff_ffff) as usize);
                    let na = new_of_old[a] as usize;
                    if pair {
                        let nb = new_of_old[b] as usize;
                        // ξ is the displacement of the lower-numbered particle's contact point
                        // relative to the other's: it changes sign when the order flips.
                        if na < nb {
                            (key(na, nb), xi)
                        } else {
                            (key(nb, na), -xi)
                        }
                    } else {
                        (key(na, b), xi)
                    }
                })
                .collect()
        };
        self.pairs = renumber(&self.pairs, true);
        self.walls = renumber(&self.walls, false);
    }
}
