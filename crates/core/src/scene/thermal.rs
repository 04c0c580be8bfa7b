//! The scene's heat conduction data (`docs/MODEL.md` §Conduction): the scene-wide switch and
//! each wall's bath (a fixed temperature and a conductivity). The materials' conductivities
//! are in [`crate::material::Material`].

use super::Scene;
use crate::error::{require_positive, Error, Result};

/// A wall held at a fixed temperature: heat flows between it and the spheres touching it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallBath {
    /// The wall's temperature T_w [K].
    pub temperature: f64,
    /// The wall's thermal conductivity k_w [W/(m K)]; infinite for a perfectly conducting
    /// (isothermal) wall.
    pub conductivity: f64,
}

impl Scene {
    /// Switches heat conduction through contacts on or off (off by default: a scene without
    /// it runs none of it).
    pub fn set_conduction(&mut self, on: bool) {
        self.conduction = on;
    }

    /// Whether heat flows through the contacts.
    pub fn conduction(&self) -> bool {
        self.conduction
    }

    /// Holds wall `w` at `temperature` T_w [K] (> 0) with thermal conductivity `conductivity`
    /// k_w [W/(m K)] (> 0; `f64::INFINITY` for an isothermal wall). A wall without a bath is
    /// adiabatic.
    pub fn set_wall_temperature(
        &mut self,
        w: usize,
        temperature: f64,
        conductivity: f64,
    ) -> Result<()> {
        if w >= self.walls.len() {
            return Err(Error::invalid(
                "wall",
                w,
                format!("the scene has {} walls", self.walls.len()),
            ));
        }
        require_positive(format!("walls[{w}].temperature"), temperature)?;
        let positive = conductivity > 0.0;
        if !positive || (conductivity.is_finite() && !conductivity.is_normal()) {
            return Err(Error::invalid(
                format!("walls[{w}].conductivity"),
                conductivity,
                "must be > 0 (inf for an isothermal wall; leave the wall without a temperature \
                 for an adiabatic one)",
            ));
        }
        self.wall_bath.resize(self.walls.len(), None);
        self.wall_bath[w] = Some(WallBath {
            temperature,
            conductivity,
        });
        Ok(())
    }

    /// The bath of wall `w`, `None` for an adiabatic wall.
    pub fn wall_bath(&self, w: usize) -> Option<WallBath> {
        self.wall_bath.get(w).copied().flatten()
    }
}
