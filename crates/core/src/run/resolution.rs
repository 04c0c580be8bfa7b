//! Whether the scene's coordinates resolve its contacts and its steps.
//!
//! Positions are absolute f64 coordinates. Far from the origin a coordinate's ulp grows with
//! it: at 1e9 m it is 1.2e-7 m, and the overlap of two 2 cm spheres, computed from the
//! difference of their centres, keeps only a few digits (the paper's peak pressure comes out
//! 7.5e-4 off); at 1e12 m a step's displacement v·dt rounds away and nothing moves. A run
//! refuses such a scene with [`Error::Invalid`] naming the particle, before its first step
//! (`docs/MODEL.md` §Coordinates).

use crate::error::{echo_f64, Error, Result};
use crate::scene::Scene;
use nalgebra::Vector3;

/// The coarsest coordinate resolution a run accepts, relative to the smallest radius: an ulp
/// of the largest coordinate at most 1e-8 r_min. With r = 2 cm that is coordinates up to
/// 2^20 m ≈ 1000 km, where the paper's figures keep their printed digits.
pub const MAX_ULP_PER_RADIUS: f64 = 1e-8;

/// The spacing of f64 values at `x`.
fn ulp(x: f64) -> f64 {
    let a = x.abs();
    if a < f64::MIN_POSITIVE {
        return f64::MIN_POSITIVE * f64::EPSILON;
    }
    let next = f64::from_bits(a.to_bits() + 1);
    next - a
}

fn show(v: &Vector3<f64>) -> String {
    format!("[{}, {}, {}]", echo_f64(v.x), echo_f64(v.y), echo_f64(v.z))
}

/// Checks that every coordinate resolves the contacts ([`MAX_ULP_PER_RADIUS`]) and, for a
/// fixed step `dt`, that no particle that would move by 1e-6 of its radius over the run moves
/// by less than half an ulp per step (its position would never change).
pub(crate) fn check_resolution(scene: &Scene, dt: Option<f64>, t_end: f64) -> Result<()> {
    let r_min = scene.radii().iter().copied().fold(f64::INFINITY, f64::min);
    let finest = MAX_ULP_PER_RADIUS * r_min;
    let far = |v: &Vector3<f64>| ulp(v.amax());
    for (i, x) in scene.positions().iter().enumerate() {
        let u = far(x);
        if u > finest {
            return Err(Error::invalid(
                format!("particles[{i}].position"),
                show(x),
                format!(
                    "is so far from the origin that its coordinates resolve only {u:e} m, \
                     {:e} of the smallest radius {r_min:e} m (at most {MAX_ULP_PER_RADIUS:e}): \
                     contact overlaps would lose their digits; place the scene near the origin",
                    u / r_min
                ),
            ));
        }
        if let Some(dt) = dt {
            let v = scene.velocities()[i];
            let speed = v.amax();
            let r = scene.radii()[i];
            if speed * t_end >= 1e-6 * r && speed * dt < 0.5 * u {
                return Err(Error::invalid(
                    format!("particles[{i}].position"),
                    show(x),
                    format!(
                        "resolves {u:e} m, and a step of dt = {dt:e} s at its velocity {} moves \
                         it less than half of that: its position would never change (place \
                         the scene near the origin, or set events = true for long free \
                         flights)",
                        show(&v)
                    ),
                ));
            }
        }
    }
    for (k, w) in scene.walls().iter().enumerate() {
        let u = far(&w.point);
        if u > finest {
            return Err(Error::invalid(
                format!("walls[{k}].point"),
                show(&w.point),
                format!(
                    "is so far from the origin that its coordinates resolve only {u:e} m, \
                     {:e} of the smallest radius {r_min:e} m (at most {MAX_ULP_PER_RADIUS:e}): \
                     wall overlaps would lose their digits; place the scene near the origin",
                    u / r_min
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Material;

    fn pair_at(x0: f64) -> Scene {
        let mut s = Scene::new();
        let steel = Material::steel_4340();
        for (x, v) in [(-0.0225, 250.0), (0.0225, -250.0)] {
            s.add_particle([x0 + x, 0.0, 0.0], [v, 0.0, 0.0], 0.02, &steel, 298.15)
                .unwrap();
        }
        s
    }

    #[test]
    fn far_scenes_are_refused_near_ones_kept() {
        assert!(check_resolution(&pair_at(0.0), Some(1e-9), 25e-6).is_ok());
        assert!(check_resolution(&pair_at(1e5), Some(1e-9), 25e-6).is_ok());
        for x0 in [1e9, 1e12] {
            let e = check_resolution(&pair_at(x0), Some(1e-9), 25e-6).unwrap_err();
            assert!(e.to_string().contains("particles[0].position"), "{e}");
        }
        assert_eq!(ulp(1.0), f64::EPSILON);
    }
}
