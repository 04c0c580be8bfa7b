//! The step size: the automatic fixed step from the scene, and the number of steps a run
//! takes.

use crate::error::{echo_f64, Error, Result};
use crate::scene::Scene;
use crate::settings::{RunSettings, StepperKind};

impl RunSettings {
    /// The fixed step of a fixed-step run: `dt`, or [`auto_dt_for`] the scene and stepper.
    pub fn step_size(&self, scene: &Scene) -> f64 {
        self.dt.unwrap_or_else(|| auto_dt_for(scene, self.stepper))
    }
}

/// The fixed step of a run and its step count. An automatic step too small to run names its
/// cause rather than a `dt` the user never set: the fastest particle, whose speed limits the
/// step to 1e-4 of its radius per step (a speed so large that |v|² overflows gives a step
/// of 0).
pub(crate) fn fixed_steps(settings: &RunSettings, scene: &Scene) -> Result<(f64, u64)> {
    let dt = settings.step_size(scene);
    let counted = step_count(dt, settings.t_end);
    let n_steps = match (counted, settings.dt) {
        (Ok(n), _) => n,
        (Err(e), Some(_)) => return Err(e),
        (Err(e), None) => return Err(auto_dt_cause(scene, dt, settings.t_end).unwrap_or(e)),
    };
    if let Some(budget) = settings.max_steps {
        if n_steps > budget {
            return Err(Error::invalid(
                "max_steps",
                budget,
                format!("t_end/dt = {n_steps} steps at dt = {dt:e} s is over this budget"),
            ));
        }
    }
    Ok((dt, n_steps))
}

/// Why the automatic step `dt` is too small to reach `t_end`: the fastest particle, if the
/// speed limit is what set it.
fn auto_dt_cause(scene: &Scene, dt: f64, t_end: f64) -> Option<Error> {
    let speed = |i: usize| {
        let v = scene.velocities()[i];
        let m = v.amax();
        if m > 0.0 {
            m * (v / m).norm()
        } else {
            0.0
        }
    };
    let i = (0..scene.len()).max_by(|&a, &b| speed(a).total_cmp(&speed(b)))?;
    let (v, r) = (speed(i), scene.radii()[i]);
    let limit = 1e-4 * r / v;
    if !(v > 0.0 && limit <= dt * (1.0 + 1e-12)) && dt > 0.0 {
        return None;
    }
    let vel = scene.velocities()[i];
    Some(Error::invalid(
        format!("particles[{i}].velocity"),
        format!(
            "[{}, {}, {}]",
            echo_f64(vel.x),
            echo_f64(vel.y),
            echo_f64(vel.z)
        ),
        format!(
            "a speed of {v:e} m/s sets the automatic step (1e-4 of the radius {r:e} m per \
             step) to {limit:e} s, so t_end = {t_end:e} s would take {:e} steps, more than a \
             run can take{}",
            t_end / limit,
            if (v * v).is_finite() {
                ""
            } else {
                " (and its kinetic energy overflows f64)"
            }
        ),
    ))
}

/// Steps of size `dt` to reach `t_end`: t_end/dt rounded when within 1e-9 of an integer,
/// else rounded up (the last step is shortened to land on t_end).
pub(crate) fn step_count(dt: f64, t_end: f64) -> Result<u64> {
    let ratio = t_end / dt;
    let n_steps = if (ratio - ratio.round()).abs() <= 1e-9 * ratio.max(1.0) {
        ratio.round()
    } else {
        ratio.ceil()
    };
    if n_steps > 1e13 {
        return Err(Error::invalid(
            "dt",
            dt,
            format!("t_end/dt = {n_steps:e} steps is more than a run can take"),
        ));
    }
    Ok(n_steps as u64)
}

/// Steps per shortest contact time in the automatic step size.
pub const AUTO_DT_STEPS_PER_CONTACT: f64 = 2000.0;

/// The automatic step: `dt = t_c / 2000` with `t_c = π r / (3 c)` the smallest linearised
/// contact half-period over the particles (`docs/MODEL.md` §Automatic step). For small
/// overlaps a sphere in contact is a linear spring of stiffness 9 K V0 / (2 r²), whose
/// half-period with the reduced mass of two equal spheres is π r / (3 c); it is 4.58 μs for
/// the paper's spheres, whose measured contact lasts 4.41 μs. The step is further limited so
/// that no particle moves more than 1e-4 of its radius per step.
pub fn auto_dt(scene: &Scene) -> f64 {
    let mats = scene.materials();
    let mut dt = f64::INFINITY;
    for i in 0..scene.len() {
        let m = &mats[scene.material_indices()[i] as usize];
        let r = scene.radii()[i];
        let tc = std::f64::consts::PI * r / (3.0 * m.sound_speed);
        dt = dt.min(tc / AUTO_DT_STEPS_PER_CONTACT);
        let v = scene.velocities()[i].norm();
        if v > 0.0 {
            dt = dt.min(1e-4 * r / v);
        }
    }
    if dt.is_finite() {
        dt
    } else {
        1e-9
    }
}

/// How much smaller than [`auto_dt`] the automatic step of the fixed-step symplectic
/// steppers is on a scene that may start compressed (`allow_initial_overlap`): Verlet 10,
/// Yoshida4 20.
///
/// Why: a particle already under pressure that touches a new partner (or a wall) sees its
/// force jump (`docs/MODEL.md`, force jump at onset), and a fixed step that straddles the jump
/// makes an energy error of first order in dt per onset. RK4's four stages average the jump
/// out well enough at `auto_dt`; Verlet's two half-kicks and Yoshida4's oversized sub-steps
/// do not. Measured by `thermodem stress` on pre-compressed fcc beds in a box (32, 108 and
/// 256 spheres, `docs/STABILITY.md`): at `auto_dt` Verlet reaches max ΔE/E_ref 0.7–2.1e-3
/// and Yoshida4 1.9–3.3e-3, over the default tolerance 1e-3; at these divisors they stay at
/// or below about 1.4e-4 and 2.7e-4. Event-driven runs land on the onsets instead and are not
/// affected.
pub fn precompressed_divisor(stepper: StepperKind) -> f64 {
    match stepper {
        StepperKind::Verlet => 10.0,
        StepperKind::Yoshida4 => 20.0,
        _ => 1.0,
    }
}

/// The automatic fixed step for `stepper` on `scene`: [`auto_dt`], divided by
/// [`precompressed_divisor`] when the scene may start compressed.
pub fn auto_dt_for(scene: &Scene, stepper: StepperKind) -> f64 {
    if scene.allow_initial_overlap {
        auto_dt(scene) / precompressed_divisor(stepper)
    } else {
        auto_dt(scene)
    }
}
