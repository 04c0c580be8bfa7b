//! Heat conduction in the model (`docs/MODEL.md` §Conduction): the symplectic steppers'
//! exchange sub-flow and RK4's heat rates, over the volume pass's touching pairs.

use super::{Eval, Model};
use crate::conduction::{Conduction, Contacts};
use crate::error::Result;
use nalgebra::Vector3;

impl Model {
    /// Sets the conductance law ([`Conduction::of_scene`]).
    pub fn set_conduction(&mut self, conduction: Option<Conduction>) {
        self.conduction = conduction;
    }

    /// The conductance law, when the scene conducts heat.
    pub fn conduction(&self) -> Option<&Conduction> {
        self.conduction.as_ref()
    }

    /// The exchange sub-flow over a time `h` at positions `pos` ([`Conduction::exchange`]):
    /// moves heat between the touching spheres and between the spheres and the baths, adding
    /// each bath's heat to `wall_heat` and taking it off `wall_work` (the walls' work on the
    /// particles). `ev` holds the volumes and contacts at `pos` (the pair geometry is taken
    /// from the volume pass, which runs again only when it is not that of `pos`). Returns
    /// whether any heat moved: the pressures in `ev` are then those of the old U.
    #[allow(clippy::too_many_arguments)]
    pub fn conduct(
        &mut self,
        pos: &[Vector3<f64>],
        u: &mut [f64],
        (wall_heat, wall_work): (&mut [f64], &mut f64),
        h: f64,
        time: f64,
        ev: &mut Eval,
    ) -> Result<bool> {
        if self.conduction.is_none() || ev.particles_in_contact == 0 {
            return Ok(false);
        }
        if self.pair_geometry(pos).is_empty() {
            self.volumes(pos, time, ev)?;
        }
        let Model {
            props,
            search,
            slots,
            walls,
            conduction,
            heat_work,
            ..
        } = self;
        let c = Contacts {
            lists: search.lists(),
            geom: &slots.geom,
            volume: &ev.volume,
            contacts: &ev.contacts,
            position: pos,
            walls,
        };
        let law = conduction.as_ref().expect("checked above");
        let (moved, to_walls) = law.exchange(props, &c, h, u, wall_heat, heat_work);
        *wall_work -= to_walls;
        Ok(moved)
    }

    /// RK4's heat rates at `pos` with internal energies `u` into `ev.heat` and
    /// `ev.wall_heat` ([`Conduction::rates`]), after a volume pass at `pos`; nothing without
    /// conduction.
    pub(super) fn heat_rates(&mut self, pos: &[Vector3<f64>], u: &[f64], ev: &mut Eval) {
        let Model {
            props,
            search,
            slots,
            walls,
            conduction,
            heat_work,
            ..
        } = self;
        let Some(law) = conduction.as_ref() else {
            return;
        };
        let c = Contacts {
            lists: search.lists(),
            geom: &slots.geom,
            volume: &ev.volume,
            contacts: &ev.contacts,
            position: pos,
            walls,
        };
        law.rates(props, &c, u, (&mut ev.heat, &mut ev.wall_heat), heat_work);
    }
}
