//! The run loop's numbering of the particles, and the way back to the scene's.

use crate::error::Error;
use crate::model::Eval;
use crate::state::{Properties, State};
use std::sync::Arc;

/// The run loop's numbering of the particles. After a neighbour-list build whose slot order
/// is not the current numbering, the loop renumbers every per-particle array as the slots
/// ([`Model::relabel`]), so that the pair passes read and write them in place instead of
/// gathering copies (`docs/PERFORMANCE.md` §Design, slots and relabelling). Only steppers with
/// [`Stepper::RELABELS`] are renumbered. Frames, errors and the summary are given in the
/// scene's numbering: `original[k]` is the scene index of particle k.
pub(super) struct Relabelling {
    /// The scene's index of each particle, `None` while they are the same.
    pub(super) original: Option<Vec<u32>>,
    /// The constants in the current numbering: the scene's own (one shared copy) until the
    /// first renumbering.
    pub(super) props: Arc<Properties>,
}

impl Relabelling {
    pub(super) fn new(props: &Arc<Properties>) -> Relabelling {
        Relabelling {
            original: None,
            props: Arc::clone(props),
        }
    }

    /// Follows a renumbering: new particle k is old particle `order[k]`.
    pub(super) fn permute(&mut self, order: &[u32]) {
        Arc::make_mut(&mut self.props).permute(order);
        self.original = Some(match &self.original {
            None => order.to_vec(),
            Some(original) => crate::state::permuted(original, order),
        });
    }

    /// `err` with the scene's particle index.
    pub(super) fn error(&self, err: Error) -> Error {
        match &self.original {
            None => err,
            Some(original) => err.renumber_particle(|k| original[k] as usize),
        }
    }

    /// The state and evaluation in the scene's numbering (copies; borrowed when it is the
    /// current one).
    pub(super) fn scene_order<'a>(
        &self,
        st: &'a State,
        ev: &'a Eval,
    ) -> (std::borrow::Cow<'a, State>, std::borrow::Cow<'a, Eval>) {
        use std::borrow::Cow;
        let Some(original) = &self.original else {
            return (Cow::Borrowed(st), Cow::Borrowed(ev));
        };
        fn back<T: Copy + Default>(v: &[T], original: &[u32]) -> Vec<T> {
            let mut out = vec![T::default(); v.len()];
            for (x, &i) in v.iter().zip(original) {
                out[i as usize] = *x;
            }
            out
        }
        let state = State {
            position: back(&st.position, original),
            momentum: back(&st.momentum, original),
            internal_energy: back(&st.internal_energy, original),
            rotation: st.rotation.as_ref().map(|r| {
                // Scene particle i is current particle k with original[k] = i.
                let mut inverse = vec![0u32; original.len()];
                for (k, &i) in original.iter().enumerate() {
                    inverse[i as usize] = k as u32;
                }
                let mut r = r.clone();
                r.permute(&inverse);
                r
            }),
            wall_work: st.wall_work,
            pistons: st.pistons.clone(),
            wall_heat: st.wall_heat.clone(),
        };
        let eval = Eval {
            volume: back(&ev.volume, original),
            pressure: back(&ev.pressure, original),
            force: back(&ev.force, original),
            volume_rate: back(&ev.volume_rate, original),
            contacts: back(&ev.contacts, original),
            particles_in_contact: ev.particles_in_contact,
            viscous: back(&ev.viscous, original),
            heat: back(&ev.heat, original),
            wall_heat: ev.wall_heat.clone(),
        };
        (Cow::Owned(state), Cow::Owned(eval))
    }
}
