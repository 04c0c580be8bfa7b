//! The internal energy a fresh run starts with, and the check that this start is a state the
//! model's thermodynamics covers (`docs/MODEL.md` §Initial state).

use crate::error::{Error, Result};
use crate::model::Eval;
use crate::scene::{InitialState, Scene};
use crate::state::{Properties, State};

/// Puts every compressed particle of a scene that starts on the isentrope
/// ([`InitialState::Isentrope`]) at U = U_s0(V), V being the volume in `ev`. Returns whether
/// any internal energy changed, in which case the caller evaluates the pressures again.
pub(super) fn start_energies(scene: &Scene, props: &Properties, st: &mut State, ev: &Eval) -> bool {
    if scene.initial_state() != InitialState::Isentrope {
        return false;
    }
    let mut changed = false;
    for (i, u) in st.internal_energy.iter_mut().enumerate() {
        let v = ev.volume[i];
        if v < props.rest_volume[i] {
            *u = props.isentrope_energy(i, v);
            changed = true;
        }
    }
    changed
}

/// Refuses a start below absolute zero: a particle compressed at t = 0 whose temperature on
/// the EOS's scale ([`Properties::entropy_temperature`]) is ≤ 0 K, so that its entropy, and
/// the temperature it reaches as it expands, are out of the thermodynamics' range
/// ([`Error::BelowAbsoluteZero`]). Only compressed particles are looked at: one at its rest
/// volume has T_s = T0 + U/(m c_p).
pub(super) fn check_start(props: &Properties, st: &State, ev: &Eval) -> Result<()> {
    for (i, &u) in st.internal_energy.iter().enumerate() {
        let (v, v0) = (ev.volume[i], props.rest_volume[i]);
        if v >= v0 {
            continue;
        }
        // A cheap sufficient test first, so that a large bed does not pay a quadrature per
        // particle: within the EOS's range P_c grows with μ and θ ≥ 1, so
        // U_s0/θ ≤ V0 ∫₀^μ P_c dm ≤ V0 μ P_c(μ), and T_s > 0 whenever U ≥ 0 and that bound
        // is below m c_p T0.
        let mu = v0 / v - 1.0;
        let eos = &props.material_eos[props.material[i] as usize];
        let reserve = props.mass[i] * props.specific_heat[i] * props.t0[i];
        if u >= 0.0 && v0 * mu * eos.cold(mu).0 < reserve {
            continue;
        }
        let temperature = props.entropy_temperature(i, v, u);
        // A NaN (an EOS evaluated out of its range) is refused as well.
        if temperature <= 0.0 || temperature.is_nan() {
            return Err(Error::BelowAbsoluteZero {
                particle: i,
                mu,
                internal_energy: u,
                isentrope_energy: props.isentrope_energy(i, v),
                temperature,
            });
        }
    }
    Ok(())
}
