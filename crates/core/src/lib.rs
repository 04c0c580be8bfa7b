//! # thermodem-core
//!
//! Colliding spheres that carry a thermodynamic state. Each particle has a position, a
//! momentum and an internal energy U; contact compresses it, its pressure follows Steinberg's
//! Mie–Grüneisen EOS, and the forces are Hamilton's equations for the total energy
//! H = Σ (p²/2m + U). Model and equations: `docs/MODEL.md`.
//!
//! ```
//! use thermodem_core::{simulate, NoObserver, Scene};
//! let scene = Scene::paper();
//! let summary = simulate(&scene, &scene.run, &mut NoObserver).unwrap();
//! assert!((summary.peak_density - 8239.0).abs() < 5.0);
//! ```

// Structure-of-arrays passes index several parallel arrays with one particle index; the
// iterator rewrites clippy suggests would zip four or five slices and read worse.
#![allow(clippy::needless_range_loop)]

pub mod contact;
pub mod eos;
pub mod error;
pub mod events;
#[cfg(feature = "mcap")]
pub mod log;
pub mod material;
pub mod model;
pub mod neighbours;
pub mod parallel;
pub mod run;
pub mod scene;
pub mod scenes;
mod simd;
pub mod state;
pub mod stepper;

pub use error::{Error, ErrorKind, Result};
pub use material::Material;
pub use run::{
    auto_dt, auto_dt_for, precompressed_divisor, simulate, simulate_with, Frame, NoObserver,
    Observer, Recorder, RunSettings, Summary, Tee,
};
pub use scene::Scene;
pub use stepper::StepperKind;

/// The crate version, recorded in logs.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
