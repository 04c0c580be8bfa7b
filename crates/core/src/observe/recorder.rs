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
    /// Angular velocities, T × N × 3 [rad/s]; empty for a run without rotation.
    pub angular_velocity: Vec<f64>,
    /// Orientations as unit quaternions (x, y, z, w), T × N × 4; empty without rotation.
    pub orientation: Vec<f64>,
    /// Rotational energy Σ ½ I ω², T [J]; empty without rotation.
    pub rotational_energy: Vec<f64>,
    /// Energy stored in the tangential springs, T [J]; empty without rotation.
    pub tangential_energy: Vec<f64>,
    /// Heat made by slip since t = 0, T [J]; empty without rotation.
    pub frictional_heat: Vec<f64>,
    /// Periodic boundaries: the image counters, T × N × 3 (whole boxes crossed
    /// per axis), with `position` wrapped into the box; empty without periodic axes.
    #[serde(default)]
    pub image: Vec<i64>,
    // Gravity and walls.
    /// Number of walls.
    #[serde(default)]
    pub n_walls: usize,
    /// The force each wall feels from the particles, T × n_walls × 3 [N].
    #[serde(default)]
    pub wall_force: Vec<f64>,
    /// A point of each wall (the scene's point, moved with the wall), T × n_walls × 3 [m].
    #[serde(default)]
    pub wall_position: Vec<f64>,
    /// Potential energy −Σ m g·c, T [J]; empty without gravity.
    #[serde(default)]
    pub potential_energy: Vec<f64>,
    /// Work done by the walls on the particles since t = 0, T [J]; empty without walls.
    #[serde(default)]
    pub wall_work: Vec<f64>,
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
        let periodic = !f.periodic.is_none();
        for i in 0..n {
            if periodic {
                let (w, image) = f.wrapped(i);
                self.position.extend_from_slice(w.as_slice());
                self.image.extend_from_slice(&image);
            } else {
                self.position
                    .extend_from_slice(f.state.position[i].as_slice());
            }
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
        // Only for a scene with walls (and with gravity), so that a run without them keeps
        // the recorder a log reads back (the MCAP log has no channel for them).
        self.n_walls = f.walls.len();
        if !f.walls.is_empty() {
            for (w, force) in f.walls.iter().zip(f.wall_force) {
                self.wall_force.extend_from_slice(force.as_slice());
                self.wall_position.extend_from_slice(w.point.as_slice());
            }
            self.wall_work.push(f.energy.wall_work);
        }
        if f.props.gravity.is_some() {
            self.potential_energy.push(f.energy.potential);
        }
        if let Some(r) = &f.state.rotation {
            for (w, q) in r.angular_velocity.iter().zip(&r.orientation) {
                self.angular_velocity.extend_from_slice(w.as_slice());
                self.orientation.extend_from_slice(q.coords.as_slice());
            }
            self.rotational_energy.push(f.energy.rotational);
            self.tangential_energy.push(f.energy.tangential);
            self.frictional_heat.push(r.heat);
        }
        Ok(())
    }
}
