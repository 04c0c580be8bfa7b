//! Captured frames: what the stepping thread copies out of each [`Frame`] (only what the
//! channels that are on need) for the writer thread to encode.

use super::options::Channels;
use super::protobuf::FrameView;
use crate::observe::{Energy, Frame};
use crate::state::Properties;

/// A batch of captured frames grows until it holds at least this many bytes (at most this
/// plus one frame) before the stepping thread waits for the writer thread to take it: with two
/// batches, the bound on what logging holds in memory. Batches are normally handed over much
/// smaller, whenever the writer is free (`log/handoff.rs`); this is the slack for a writer
/// that is late (a VM's idle core can take a millisecond to wake).
pub const BATCH_BYTES: usize = 64 * 1024;

/// Per-frame scalars of a captured frame.
#[derive(Clone, Copy)]
pub(super) struct Head {
    pub(super) step: u64,
    pub(super) time: f64,
    pub(super) log_time: u64,
    pub(super) sequence: u32,
    pub(super) energy: Energy,
}

/// Frames captured on the stepping thread, as struct-of-arrays (frame-major): only what the
/// channels that are on need. The writer thread encodes them.
#[derive(Default)]
pub(super) struct Batch {
    n: usize,
    pub(super) heads: Vec<Head>,
    position: Vec<[f64; 3]>,
    velocity: Vec<[f64; 3]>,
    density: Vec<f64>,
    pressure: Vec<f64>,
    internal_energy: Vec<f64>,
    temperature: Vec<f64>,
    // Rotation: ω (with `/particles`) and orientations (x, y, z, w) of a run with rotation.
    angular_velocity: Vec<[f64; 3]>,
    orientation: Vec<[f64; 4]>,
}

impl Batch {
    /// Appends frame `f`, with its scalars `head`, copying what `channels` need. Returns
    /// `false`, appending nothing, when `f` does not have the particle count of the frames
    /// already held.
    #[must_use]
    pub(super) fn push(&mut self, f: &Frame<'_>, head: Head, channels: Channels) -> bool {
        let n = f.state.len();
        if self.heads.is_empty() {
            self.n = n;
        } else if self.n != n {
            return false;
        }
        self.heads.push(head);
        let c = channels;
        if c.particles || c.scene {
            self.position
                .extend(f.state.position.iter().map(|p| [p.x, p.y, p.z]));
            self.temperature.extend((0..n).map(|i| f.temperature(i)));
            if let Some(r) = &f.state.rotation {
                self.orientation
                    .extend(r.orientation.iter().map(|q| [q.i, q.j, q.k, q.w]));
                if c.particles {
                    self.angular_velocity
                        .extend(r.angular_velocity.iter().map(|w| [w.x, w.y, w.z]));
                }
            }
        }
        if c.particles {
            self.velocity.extend((0..n).map(|i| {
                let v = f.velocity(i);
                [v.x, v.y, v.z]
            }));
            self.density.extend((0..n).map(|i| f.density(i)));
            self.pressure.extend_from_slice(&f.eval.pressure);
            self.internal_energy
                .extend_from_slice(&f.state.internal_energy);
            // Entropy (a logarithm and the EOS's reference isentrope) is computed by the
            // writer thread from the density, as `Frame::entropy` computes it.
        }
        true
    }

    pub(super) fn clear(&mut self) {
        self.heads.clear();
        self.position.clear();
        self.velocity.clear();
        self.density.clear();
        self.pressure.clear();
        self.internal_energy.clear();
        self.temperature.clear();
        self.angular_velocity.clear();
        self.orientation.clear();
    }

    /// Bytes held (length, not capacity).
    pub(super) fn bytes(&self) -> usize {
        self.heads.len() * std::mem::size_of::<Head>()
            + 24 * (self.position.len() + self.velocity.len() + self.angular_velocity.len())
            + 32 * self.orientation.len()
            + 8 * (self.density.len()
                + self.pressure.len()
                + self.internal_energy.len()
                + self.temperature.len())
    }

    /// The entropies of frame `k` into `out` (none when `/particles` is off), from the
    /// recorded density as `Frame::entropy` computes them, so the values match. `props` are
    /// the run's particle constants.
    pub(super) fn entropy(&self, k: usize, props: &Properties, out: &mut Vec<f64>) {
        out.clear();
        if !self.density.is_empty() {
            let n = self.n;
            let (rho, u) = (
                &self.density[k * n..(k + 1) * n],
                &self.internal_energy[k * n..(k + 1) * n],
            );
            out.extend((0..n).map(|i| props.entropy(i, props.mass[i] / rho[i], u[i])));
        }
    }

    /// Frame `k` of the batch; `entropy` is its entropies (empty when `/particles` is off).
    pub(super) fn view<'a>(&'a self, k: usize, entropy: &'a [f64]) -> FrameView<'a> {
        fn part<T>(v: &[T], k: usize, n: usize) -> &[T] {
            if v.is_empty() {
                v
            } else {
                &v[k * n..(k + 1) * n]
            }
        }
        let n = self.n;
        FrameView {
            step: self.heads[k].step,
            time: self.heads[k].time,
            position: part(&self.position, k, n),
            velocity: part(&self.velocity, k, n),
            density: part(&self.density, k, n),
            pressure: part(&self.pressure, k, n),
            internal_energy: part(&self.internal_energy, k, n),
            temperature: part(&self.temperature, k, n),
            entropy,
            angular_velocity: part(&self.angular_velocity, k, n),
            orientation: part(&self.orientation, k, n),
        }
    }
}
