//! The step size: the automatic fixed step from the scene, and the number of steps a run
//! takes.

use crate::error::{Error, Result};
use crate::scene::Scene;
use crate::settings::{RunSettings, StepperKind};

impl RunSettings {
    /// The fixed step of a fixed-step run: `dt`, or [`auto_dt_for`] the scene and stepper.
    pub fn step_size(&self, scene: &Scene) -> f64 {
        self.dt.unwrap_or_else(|| auto_dt_for(scene, self.stepper))
    }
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
