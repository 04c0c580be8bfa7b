//! Periodic boundaries along any subset of the axes (`docs/MODEL.md` §Periodic boundaries).
//!
//! A [`Periodic`] box gives, per axis, either nothing (the axis is open, or closed by walls)
//! or an interval [lo, hi) of length L = hi − lo that repeats. The engine's state carries
//! the *unwrapped* positions; the neighbour search ([`crate::neighbours`]) wraps them into
//! the box at each list build, keeps the whole-box offset of each particle until the next
//! build, and hands the pair passes the periodic images of the particles near a face as
//! extra partner slots (ghosts). Every pair displacement c_j − c_i the passes form is then
//! the minimum image. Frames report the positions wrapped into the box with the integer
//! image counter per particle ([`Periodic::wrap`]), from which the unwrapped trajectory is
//! `x + image · L`.

use crate::error::{Error, Result};
use nalgebra::Vector3;

/// The axes' names, as the scene file and the errors spell them.
pub const AXES: [&str; 3] = ["x", "y", "z"];

/// A periodic box is at least this many times the largest contact range 2 r_max long on
/// each periodic axis: two widths of the neighbour search's cells (2 r_max plus the default
/// 10 % skin, `neighbours::DEFAULT_SKIN_FRACTION`), so that a particle meets at most one
/// image of any other and never its own.
pub const MIN_BOX_PER_RANGE: f64 = 2.0 * (1.0 + 0.1);

/// The periodic axes of a scene and their intervals; [`Periodic::default`] has none.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Periodic {
    /// Per axis, `Some((lo, hi))` when the axis is periodic.
    pub axes: [Option<(f64, f64)>; 3],
}

impl Periodic {
    /// True when no axis is periodic.
    #[inline]
    pub fn is_none(&self) -> bool {
        self.axes.iter().all(Option::is_none)
    }

    /// The box length L along axis `a`, or `None` when `a` is not periodic.
    #[inline]
    pub fn length(&self, a: usize) -> Option<f64> {
        self.axes[a].map(|(lo, hi)| hi - lo)
    }

    /// Makes axis `a` periodic over [lo, hi): lo < hi, both finite. The field named in an
    /// error is `periodic.<axis>`.
    pub fn set(&mut self, a: usize, lo: f64, hi: f64) -> Result<()> {
        let name = AXES.get(a).ok_or_else(|| {
            Error::invalid("periodic.axis", a as f64, "must be 0, 1 or 2 (x, y or z)")
        })?;
        let field = format!("periodic.{name}");
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(Error::invalid(
                field,
                format!("[{lo:e}, {hi:e}]"),
                "both bounds must be finite",
            ));
        }
        if lo >= hi || !(hi - lo).is_normal() {
            return Err(Error::invalid(
                field,
                format!("[{lo:e}, {hi:e}]"),
                "must be [lo, hi] with lo < hi",
            ));
        }
        self.axes[a] = Some((lo, hi));
        Ok(())
    }

    /// The axis index of a name ("x", "y", "z"), or an error naming `field`.
    pub fn axis_of(field: &str, name: &str) -> Result<usize> {
        AXES.iter()
            .position(|&a| a == name)
            .ok_or_else(|| Error::invalid(field, name.to_string(), "must be one of x, y, z"))
    }

    /// `x` wrapped into the box on the periodic axes, and the whole boxes taken off:
    /// x = wrapped + image · L, with lo ≤ wrapped < hi (to round-off: a coordinate that
    /// rounds to hi is taken as the next box's lo).
    #[inline]
    pub fn wrap(&self, x: &Vector3<f64>) -> (Vector3<f64>, [i64; 3]) {
        let mut w = *x;
        let mut image = [0i64; 3];
        for a in 0..3 {
            if let Some((lo, hi)) = self.axes[a] {
                let l = hi - lo;
                let mut k = ((x[a] - lo) / l).floor();
                let mut v = x[a] - k * l;
                if v >= hi {
                    k += 1.0;
                    v = x[a] - k * l;
                }
                if v < lo {
                    k -= 1.0;
                    v = x[a] - k * l;
                }
                w[a] = v.max(lo);
                image[a] = k as i64;
            }
        }
        (w, image)
    }

    /// The minimum image of a displacement d: each periodic component brought into
    /// [−L/2, L/2].
    #[inline]
    pub fn min_image(&self, d: &Vector3<f64>) -> Vector3<f64> {
        let mut d = *d;
        for a in 0..3 {
            if let Some(l) = self.length(a) {
                d[a] -= l * (d[a] / l).round();
            }
        }
        d
    }

    /// The whole boxes in a shift `s` that is a sum of whole boxes (to round-off): the image
    /// count per axis, 0 on the open axes. A contact's tangential spring is kept by its pair
    /// and this count (`docs/MODEL.md` §Periodic boundaries).
    #[inline]
    pub fn image_count(&self, s: &[f64; 3]) -> [i32; 3] {
        let mut n = [0i32; 3];
        for (a, c) in n.iter_mut().enumerate() {
            if let Some(l) = self.length(a) {
                *c = (s[a] / l).round() as i32;
            }
        }
        n
    }

    /// The shift of `image` whole boxes [m]: image · L per axis.
    #[inline]
    pub fn shift(&self, image: [i32; 3]) -> Vector3<f64> {
        let mut s = Vector3::zeros();
        for a in 0..3 {
            if let Some(l) = self.length(a) {
                s[a] = f64::from(image[a]) * l;
            }
        }
        s
    }

    /// The checks of a scene's periodic box against its particles and walls: every periodic
    /// axis at least [`MIN_BOX_PER_RANGE`] contact ranges long, every particle inside the
    /// box, and every wall's normal perpendicular to the periodic axes (a wall across a
    /// periodic axis would cut the box). `r_max` is the largest radius.
    pub fn check(
        &self,
        positions: &[Vector3<f64>],
        r_max: f64,
        wall_normals: impl Iterator<Item = Vector3<f64>>,
    ) -> Result<()> {
        for a in 0..3 {
            let Some((lo, hi)) = self.axes[a] else {
                continue;
            };
            let field = format!("periodic.{}", AXES[a]);
            let need = MIN_BOX_PER_RANGE * 2.0 * r_max;
            if hi - lo < need {
                return Err(Error::invalid(
                    field,
                    format!("[{lo:e}, {hi:e}]"),
                    format!(
                        "the box length {:e} m is below two neighbour cells, {need:e} m \
                         (2.2 × the largest contact range 2 r_max = {:e} m)",
                        hi - lo,
                        2.0 * r_max
                    ),
                ));
            }
            if let Some(i) = positions.iter().position(|p| !(p[a] >= lo && p[a] < hi)) {
                return Err(Error::invalid(
                    format!("particles[{i}].position[{a}]"),
                    positions[i][a],
                    format!("is outside the periodic box {field} = [{lo:e}, {hi:e})"),
                ));
            }
        }
        for (k, n) in wall_normals.enumerate() {
            if let Some(a) = (0..3).find(|&a| self.axes[a].is_some() && n[a] != 0.0) {
                return Err(Error::invalid(
                    format!("walls[{k}].normal"),
                    format!("[{:e}, {:e}, {:e}]", n.x, n.y, n.z),
                    format!(
                        "has a component along the periodic axis {}: a wall must be \
                         perpendicular to every periodic axis",
                        AXES[a]
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_gives_the_box_and_the_image() {
        let mut p = Periodic::default();
        p.set(0, -1.0, 3.0).unwrap();
        for (x, w, k) in [
            (0.5, 0.5, 0),
            (3.5, -0.5, 1),
            (-1.5, 2.5, -1),
            (11.0, -1.0, 3),
        ] {
            let (v, img) = p.wrap(&Vector3::new(x, 7.0, -9.0));
            assert_eq!((v.x, img[0]), (w, k), "x = {x}");
            assert_eq!((v.y, v.z, img[1], img[2]), (7.0, -9.0, 0, 0));
        }
        let d = p.min_image(&Vector3::new(3.5, 3.5, 0.0));
        assert_eq!(d, Vector3::new(-0.5, 3.5, 0.0));
    }

    #[test]
    fn bad_bounds_are_named() {
        let mut p = Periodic::default();
        for (lo, hi) in [
            (1.0, 1.0),
            (2.0, 1.0),
            (f64::NAN, 1.0),
            (0.0, f64::INFINITY),
        ] {
            let e = p.set(1, lo, hi).unwrap_err().to_string();
            assert!(e.contains("periodic.y"), "{e}");
        }
        assert!(p.is_none());
    }

    #[test]
    fn small_box_outside_particles_and_crossing_walls_are_named() {
        let mut p = Periodic::default();
        p.set(0, 0.0, 1.0).unwrap();
        let inside = [Vector3::new(0.5, 0.0, 0.0)];
        assert!(p.check(&inside, 0.1, std::iter::empty()).is_ok());
        let e = p.check(&inside, 0.3, std::iter::empty()).unwrap_err();
        assert!(e.to_string().contains("periodic.x"), "{e}");
        let e = p
            .check(&[Vector3::new(1.0, 0.0, 0.0)], 0.1, std::iter::empty())
            .unwrap_err();
        assert!(e.to_string().contains("particles[0].position[0]"), "{e}");
        let floor = std::iter::once(Vector3::new(0.0, 0.0, 1.0));
        assert!(p.check(&inside, 0.1, floor).is_ok());
        let side = std::iter::once(Vector3::new(1.0, 0.0, 0.0));
        let e = p.check(&inside, 0.1, side).unwrap_err();
        assert!(e.to_string().contains("walls[0].normal"), "{e}");
    }
}
