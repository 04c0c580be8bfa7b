//! Candidate contact partners of each particle.
//!
//! The pair loop in [`crate::model`] gathers over a per-particle list of candidates (CSR form:
//! `start[i]..start[i+1]` indexes `list`). Each particle sees its partners from its own side,
//! so the passes parallelise per particle without atomics and give the same result for any
//! thread count. A candidate is only a candidate: the pair loop checks the actual overlap.

use nalgebra::Vector3;

/// Per-particle candidate lists in compressed-sparse-row form.
#[derive(Debug, Clone, Default)]
pub struct NeighbourLists {
    /// `start[i]..start[i+1]` is the range of particle i's partners in `list`; len = N + 1.
    pub start: Vec<u32>,
    /// Partner indices.
    pub list: Vec<u32>,
}

impl NeighbourLists {
    /// The candidates of particle `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.list[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

/// A strategy that keeps [`NeighbourLists`] valid as the particles move.
pub trait NeighbourSearch: Send + Sync {
    /// Brings the lists up to date for `position`; returns true when they were rebuilt.
    fn update(&mut self, position: &[Vector3<f64>], radius: &[f64]) -> bool;
    /// The current lists.
    fn lists(&self) -> &NeighbourLists;
    /// Human-readable name of the strategy.
    fn name(&self) -> &'static str;
}

/// Every other particle is a candidate: O(N²), fastest for a handful of particles.
#[derive(Debug, Clone, Default)]
pub struct BruteForce {
    lists: NeighbourLists,
    built_for: usize,
}

impl NeighbourSearch for BruteForce {
    fn update(&mut self, position: &[Vector3<f64>], _radius: &[f64]) -> bool {
        let n = position.len();
        if self.built_for == n && !self.lists.start.is_empty() {
            return false;
        }
        self.lists.start.clear();
        self.lists.list.clear();
        self.lists.start.push(0);
        for i in 0..n {
            self.lists
                .list
                .extend((0..n as u32).filter(|&j| j as usize != i));
            self.lists.start.push(self.lists.list.len() as u32);
        }
        self.built_for = n;
        true
    }
    fn lists(&self) -> &NeighbourLists {
        &self.lists
    }
    fn name(&self) -> &'static str {
        "brute-force"
    }
}
