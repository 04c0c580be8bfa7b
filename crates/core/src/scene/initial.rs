//! The particles' internal energy at t = 0 (`docs/MODEL.md` §Initial state).
//!
//! A particle that starts out of contact sits at its reference state (V0, U = 0, T = T0) in
//! either choice. A pre-compressed one (`allow_initial_overlap`) starts at the volume its
//! overlaps give, and the choice says which thermodynamic state it has there.

use super::Scene;
use crate::error::{Error, Result};

/// Which internal energy a particle has at t = 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InitialState {
    /// U = 0 (the paper's start, and the default). A compressed particle then lies below the
    /// reference isentrope: it has been compressed with its heat taken out, its entropy is
    /// negative, and it cools as it expands. Past a compression whose cold energy exceeds
    /// θ m c_p T0 the state would be below absolute zero, and the run refuses it
    /// (`Error::BelowAbsoluteZero`).
    #[default]
    Cold,
    /// U = U_s0(V): the particle was compressed adiabatically and reversibly from its
    /// reference state, so its entropy is zero and it returns to U = 0, T = T0 when it is
    /// released.
    Isentrope,
}

impl InitialState {
    /// The name in a scene file and in Python.
    pub fn name(self) -> &'static str {
        match self {
            InitialState::Cold => "cold",
            InitialState::Isentrope => "isentrope",
        }
    }

    /// The state called `name` in a scene file or in Python.
    pub fn from_name(name: &str) -> Result<InitialState> {
        match name {
            "cold" => Ok(InitialState::Cold),
            "isentrope" => Ok(InitialState::Isentrope),
            _ => Err(Error::invalid(
                "scene.initial_state",
                name,
                "expected \"cold\" (U = 0) or \"isentrope\" (U on the reference isentrope)",
            )),
        }
    }
}

impl Scene {
    /// Sets the particles' internal energy at t = 0 ([`InitialState`]).
    pub fn set_initial_state(&mut self, state: InitialState) {
        self.initial_state = state;
    }

    /// The particles' internal energy at t = 0.
    pub fn initial_state(&self) -> InitialState {
        self.initial_state
    }
}
