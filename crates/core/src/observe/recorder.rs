//! [`Recorder`]: every recorded frame in memory, as flat arrays.

use super::{Frame, Observer};
use crate::error::Result;
use serde::{Deserialize, Serialize};

/// Keeps every recorded frame in memory as flat arrays (frame-major, particle-minor).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Recorder {
    /// Number of particles.
    pub n: usize,
    /// Recorded times [s], length T.
    pub time: Vec<f64>,
    /// Step index of each frame.
    pub step: Vec<u64>,
    /// Positions, T × N × 3 [m].
    pub position: Vec<f64>,
    /// Velocities, T × N × 3 [m/s].
    pub velocity: Vec<f64>,
    /// Densities, T × N [kg/m³].
    pub density: Vec<f64>,
    /// Pressures, T × N [Pa].
    pub pressure: Vec<f64>,
    /// Internal energies, T × N [J].
    pub internal_energy: Vec<f64>,
    /// Temperatures, T × N [K].
    pub temperature: Vec<f64>,
    /// Entropies relative to the reference state, T × N [J/K].
    pub entropy: Vec<f64>,
    /// Kinetic energy, T [J].
    pub kinetic_energy: Vec<f64>,
    /// Internal energy total, T [J].
    pub internal_energy_total: Vec<f64>,
    /// Total energy, T [J].
    pub total_energy: Vec<f64>,
}

impl Recorder {
    /// Number of recorded frames.
    pub fn frames(&self) -> usize {
        self.time.len()
    }
}

impl Observer for Recorder {
    fn frame(&mut self, f: &Frame<'_>) -> Result<()> {
        let n = f.state.len();
        self.n = n;
        self.time.push(f.time);
        self.step.push(f.step);
        for i in 0..n {
            self.position
                .extend_from_slice(f.state.position[i].as_slice());
            self.velocity.extend_from_slice(f.velocity(i).as_slice());
            self.density.push(f.density(i));
            self.pressure.push(f.eval.pressure[i]);
            self.internal_energy.push(f.state.internal_energy[i]);
            self.temperature.push(f.temperature(i));
            self.entropy.push(f.entropy(i));
        }
        self.kinetic_energy.push(f.energy.kinetic);
        self.internal_energy_total.push(f.energy.internal);
        self.total_energy.push(f.energy.total);
        Ok(())
    }
}
