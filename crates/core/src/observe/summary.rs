//! [`Summary`]: what a run measured.

use super::melt::MeltEvent;
use crate::settings::StepperKind;
use serde::{Deserialize, Serialize};

/// What a run measured, tracked at every step. SI units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Stepper used.
    pub stepper: StepperKind,
    /// Step size [s].
    pub dt: f64,
    /// End time [s].
    pub t_end: f64,
    /// Steps taken (accepted steps, in event-driven runs).
    pub steps: u64,
    /// Right-hand-side evaluations (the cost measure of the work-precision benchmark).
    pub evaluations: u64,
    /// Whether the run was event-driven.
    pub events: bool,
    /// First time any contact exists [s].
    pub contact_start: Option<f64>,
    /// First contact-free time after the last contact [s]; `None` if still in contact.
    pub contact_end: Option<f64>,
    /// contact_end - contact_start [s].
    pub contact_duration: Option<f64>,
    /// Largest pressure of any particle in contact [Pa].
    pub peak_pressure: f64,
    /// Largest density of any particle [kg/m³].
    pub peak_density: f64,
    /// Largest temperature of any particle [K].
    pub max_temperature: f64,
    /// Largest temperature rise T - T0 of any particle [K].
    pub max_temperature_rise: f64,
    /// Velocities at t_end [m/s].
    pub final_velocities: Vec<[f64; 3]>,
    /// Largest |E - E0|/E_ref over all steps, E_ref = max(|E0|, K0 + W0): the initial
    /// energy, or the initial kinetic plus stored elastic energy when that is larger (a
    /// pre-compressed bed at rest has E0 = 0).
    pub max_energy_error: f64,
    /// Largest |Σp - Σp0| over all steps, relative to Σ|p0| [-].
    pub max_momentum_error: f64,
    /// E0 [J].
    pub initial_energy: f64,
    /// E(t_end) [J].
    pub final_energy: f64,
    /// Wall-clock time of the stepping loop [s].
    pub wall_time: f64,
    /// Neighbour search used.
    pub neighbour_search: String,
    /// Largest angular velocity |ω| of any particle over the run [rad/s] (0 without rotation).
    pub max_angular_velocity: f64,
    /// Heat made by frictional slip over the run, part of the internal energy [J].
    pub frictional_heat: f64,
    // Melting watch (`docs/MODEL.md` §Melting).
    /// Largest homologous temperature T/T_m(ρ) of any watched particle over the run [-];
    /// `None` when nothing was watched (`on_melt = "ignore"`, or no material of the scene has
    /// a melting curve).
    #[serde(default)]
    pub max_homologous_temperature: Option<f64>,
    /// Each particle whose temperature passed T_m, at the first time it did, in time order.
    #[serde(default)]
    pub melted: Vec<MeltEvent>,
    /// The scene's materials without a melting curve, which the watch skips (empty with
    /// `on_melt = "ignore"`).
    #[serde(default)]
    pub melt_unwatched: Vec<String>,
    // Walls.
    /// Work done by the walls on the particles over the run [J] (0 with fixed walls).
    #[serde(default)]
    pub wall_work: f64,
    /// Largest |force| any wall felt in a recorded frame [N] (0 without walls).
    #[serde(default)]
    pub peak_wall_force: f64,
    /// Heat conduction (`docs/MODEL.md` §Conduction): its fields sit in the summary's own
    /// level in the serialised form.
    #[serde(flatten)]
    pub conduction: ConductionSummary,
}

/// What a run with heat conduction measured (empty without conduction).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ConductionSummary {
    /// Lowest temperature T0 + U/(m c_p) of any particle over the run [K], tracked at every
    /// step in a scene with conduction (`None` without).
    #[serde(default)]
    pub min_temperature: Option<f64>,
    /// The heat each wall took from the particles over the run [J], in wall order (empty
    /// without conduction; 0 for an adiabatic wall).
    #[serde(default)]
    pub heat_flow: Vec<f64>,
    /// Σ `heat_flow` [J].
    #[serde(default)]
    pub heat_to_walls: f64,
}
