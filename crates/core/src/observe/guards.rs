//! The checks of a state between steps: finite, an energy error under the tolerance, and a
//! next step short enough that no contact can be stepped over.

use crate::error::{Error, Result};
use crate::model::Eval;
use crate::state::{Properties, State};

/// Checks that the state is finite; names the first bad particle and quantity.
pub(crate) fn check_finite(st: &State, time: f64) -> Result<()> {
    for i in 0..st.len() {
        let bad = |q: &'static str, v: f64| {
            Err(Error::NonFinite {
                particle: i,
                time,
                quantity: q,
                value: v,
            })
        };
        for v in st.position[i].iter() {
            if !v.is_finite() {
                return bad("position", *v);
            }
        }
        for v in st.momentum[i].iter() {
            if !v.is_finite() {
                return bad("momentum", *v);
            }
        }
        if !st.internal_energy[i].is_finite() {
            return bad("internal energy", st.internal_energy[i]);
        }
    }
    Ok(())
}

/// The energy-error stop: names the particle in the stiffest contact (highest pressure),
/// whose contact sets the step's stability limit (the first particle of the run's numbering,
/// [`Relabelling`], when nothing is in contact).
pub(crate) fn energy_drift(ev: &Eval, time: f64, error: f64, tolerance: f64, dt: f64) -> Error {
    let mut particle = 0;
    let mut pressure = f64::NEG_INFINITY;
    for i in 0..ev.pressure.len() {
        if ev.contacts[i] > 0 && ev.pressure[i] > pressure {
            particle = i;
            pressure = ev.pressure[i];
        }
    }
    Error::EnergyDrift {
        particle,
        time,
        error,
        tolerance,
        dt,
        pressure: if pressure.is_finite() {
            pressure
        } else {
            ev.pressure.first().copied().unwrap_or(0.0)
        },
    }
}

/// Checks that the next fixed step of size `dt` from `st` moves no particle by more than its
/// radius. A longer step can jump two approaching spheres past each other between two
/// evaluations, so that the contact is never seen: a silently wrong result with a perfect
/// energy balance, which no energy check can catch. Scenes with a single particle and no
/// walls have nothing to step over.
pub(crate) fn check_step_length(
    st: &State,
    props: &Properties,
    has_walls: bool,
    time: f64,
    dt: f64,
) -> Result<()> {
    if st.len() < 2 && !has_walls {
        return Ok(());
    }
    for i in 0..st.len() {
        let s = st.momentum[i].norm_squared() * props.inv_mass[i] * props.inv_mass[i] * dt * dt;
        let r = props.radius[i];
        if s > r * r {
            return Err(Error::StepTooLong {
                particle: i,
                time,
                dt,
                distance: s.sqrt(),
                radius: r,
            });
        }
    }
    Ok(())
}
