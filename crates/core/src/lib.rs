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

// Each module uses only the modules below it in the layers of docs/ARCHITECTURE.md, bottom
// up: error, settings, eos, material, contact, periodic, clump, scene, rotation, state, parallel, neighbours,
// friction, conduction, simd, model, stepper, observe, run, log (`tools/check_layers.py` checks it).
pub mod clump;
pub mod conduction;
pub mod contact;
pub mod eos;
pub mod error;
pub mod friction;
#[cfg(feature = "mcap")]
pub mod log;
pub mod material;
pub mod model;
pub mod neighbours;
pub mod observe;
pub mod parallel;
pub mod periodic;
pub mod rotation;
pub mod run;
pub mod scene;
pub mod settings;
mod simd;
pub mod state;
pub mod stepper;

// Paths of earlier layouts, kept importable.
pub use run::events;
pub use scene::builders as scenes;

pub use error::{Error, ErrorKind, Result};
pub use material::Material;
pub use observe::{Frame, NoObserver, Observer, Recorder, Summary, Tee};
pub use run::{
    auto_dt, auto_dt_for, precompressed_divisor, resume, simulate, simulate_with, Checkpoint,
};
pub use scene::Scene;
pub use settings::{OnMelt, RunSettings, StepperKind};

/// The crate version, recorded in logs.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
