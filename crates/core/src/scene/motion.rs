//! Gravity and moving walls (`docs/MODEL.md` §Body force and moving walls): the scene's
//! uniform body force and each wall's prescribed motion, with their validation.

use super::Scene;
use crate::error::{require_finite, Error, Result};
use nalgebra::Vector3;

/// How a wall moves. The plane keeps its normal; its point moves with the wall's velocity.
#[derive(Debug, Clone, PartialEq)]
pub enum WallMotion {
    /// A constant velocity [m/s].
    Velocity(Vector3<f64>),
    /// A piecewise-linear velocity history: knots (t [s], v [m/s]) with increasing times; the
    /// first velocity holds before the first knot and the last after the last. `offset[k]` is
    /// the displacement from t = 0 to knot k, precomputed.
    History {
        /// The knots (t, v).
        knots: Vec<(f64, Vector3<f64>)>,
        /// The displacement at each knot from t = 0 [m].
        offset: Vec<Vector3<f64>>,
    },
    /// A piston: a wall of mass M under an external force, whose velocity follows
    /// M du/dt = F(t) + M g + R, R the particles' reaction. Its displacement and velocity are
    /// state ([`crate::state::State::pistons`]); `velocity` and `displacement` below are 0.
    Piston(Piston),
}

/// A piston wall: its mass and the external force on it (`docs/MODEL.md` §Pistons).
#[derive(Debug, Clone, PartialEq)]
pub struct Piston {
    /// Mass M [kg].
    pub mass: f64,
    /// The external force F(t) [N], a constant or a piecewise-linear history (the same
    /// piecewise-linear machinery as a velocity history: its "velocity" is the force and its
    /// "displacement" the impulse ∫F dt).
    force: Box<WallMotion>,
}

impl Piston {
    /// The external force at time `t` [N] (without gravity).
    pub fn force(&self, t: f64) -> Vector3<f64> {
        self.force.velocity(t)
    }

    /// The impulse ∫₀ᵗ F dt of the external force [N s] (without gravity).
    pub fn impulse(&self, t: f64) -> Vector3<f64> {
        self.force.displacement(t)
    }

    /// The force's knots [t, Fx, Fy, Fz] (a constant force: one knot at t = 0).
    pub fn force_knots(&self) -> Vec<[f64; 4]> {
        self.force.knots()
    }

    /// Whether the force is a constant one.
    pub fn constant_force(&self) -> bool {
        matches!(*self.force, WallMotion::Velocity(_))
    }
}

/// A piston's state: its displacement from the wall's point at t = 0 and its velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PistonState {
    /// Displacement x [m].
    pub displacement: Vector3<f64>,
    /// Velocity u [m/s].
    pub velocity: Vector3<f64>,
}

impl WallMotion {
    /// A history from its knots (validated by [`Scene::set_wall_velocity_history`]).
    fn history(knots: Vec<(f64, Vector3<f64>)>) -> WallMotion {
        // Displacement from the first knot to each knot, then shifted so that it is 0 at t = 0.
        let mut from_first = Vec::with_capacity(knots.len());
        let mut d = Vector3::zeros();
        for (k, &(t, v)) in knots.iter().enumerate() {
            if k > 0 {
                let (t0, v0) = knots[k - 1];
                d += (v0 + v) * (0.5 * (t - t0));
            }
            from_first.push(d);
        }
        let mut m = WallMotion::History {
            knots,
            offset: from_first,
        };
        let at_zero = m.displacement(0.0);
        if let WallMotion::History { offset, .. } = &mut m {
            for o in offset.iter_mut() {
                *o -= at_zero;
            }
        }
        m
    }

    /// The wall's velocity at time `t` [m/s] (0 for a piston: its velocity is state).
    pub fn velocity(&self, t: f64) -> Vector3<f64> {
        match self {
            WallMotion::Velocity(v) => *v,
            WallMotion::Piston(_) => Vector3::zeros(),
            WallMotion::History { knots, .. } => {
                let k = knots.partition_point(|&(tk, _)| tk <= t);
                if k == 0 {
                    return knots[0].1;
                }
                if k == knots.len() {
                    return knots[k - 1].1;
                }
                let ((t0, v0), (t1, v1)) = (knots[k - 1], knots[k]);
                v0 + (v1 - v0) * ((t - t0) / (t1 - t0))
            }
        }
    }

    /// The wall's displacement from its position at t = 0, at time `t` [m] (0 for a
    /// piston: its displacement is state).
    pub fn displacement(&self, t: f64) -> Vector3<f64> {
        match self {
            WallMotion::Velocity(v) => v * t,
            WallMotion::Piston(_) => Vector3::zeros(),
            WallMotion::History { knots, offset } => {
                let k = knots.partition_point(|&(tk, _)| tk <= t);
                if k == 0 {
                    // Before the first knot: its velocity, back from its displacement.
                    let (t0, v0) = knots[0];
                    return offset[0] + v0 * (t - t0);
                }
                let (t0, v0) = knots[k - 1];
                let v = self.velocity(t);
                offset[k - 1] + (v0 + v) * (0.5 * (t - t0))
            }
        }
    }

    /// The knots of a history, or the constant velocity as one knot at t = 0.
    pub(super) fn knots(&self) -> Vec<[f64; 4]> {
        match self {
            WallMotion::Velocity(v) => vec![[0.0, v.x, v.y, v.z]],
            WallMotion::History { knots, .. } => {
                knots.iter().map(|(t, v)| [*t, v.x, v.y, v.z]).collect()
            }
            WallMotion::Piston(p) => p.force_knots(),
        }
    }

    /// The piston of a piston wall.
    pub fn piston(&self) -> Option<&Piston> {
        match self {
            WallMotion::Piston(p) => Some(p),
            _ => None,
        }
    }
}

fn require_finite_vec(field: &str, v: [f64; 3]) -> Result<()> {
    for (c, x) in v.iter().enumerate() {
        require_finite(format!("{field}[{c}]"), *x)?;
    }
    Ok(())
}

impl Scene {
    /// Sets a uniform gravity g [m/s²] on every particle (`[0, 0, 0]` removes it). Its
    /// potential −Σ m g·c is part of the energy budget.
    pub fn set_gravity(&mut self, g: [f64; 3]) -> Result<()> {
        require_finite_vec("scene.gravity", g)?;
        let g = Vector3::from(g);
        self.gravity = (g != Vector3::zeros()).then_some(g);
        Ok(())
    }

    /// The gravity g [m/s²], `None` without.
    pub fn gravity(&self) -> Option<Vector3<f64>> {
        self.gravity
    }

    fn check_wall(&self, w: usize) -> Result<()> {
        if w >= self.walls.len() {
            return Err(Error::invalid(
                "walls",
                w,
                format!("no such wall: the scene has {}", self.walls.len()),
            ));
        }
        Ok(())
    }

    fn set_motion(&mut self, w: usize, m: Option<WallMotion>) {
        self.wall_motion.resize(self.walls.len(), None);
        self.walls[w].velocity = m.as_ref().map_or(Vector3::zeros(), |m| m.velocity(0.0));
        self.wall_motion[w] = m;
        if self.wall_motion.iter().all(|m| m.is_none()) {
            self.wall_motion.clear();
        }
    }

    /// Moves wall `w` at the constant velocity `v` [m/s] (zero: fixed).
    pub fn set_wall_velocity(&mut self, w: usize, v: [f64; 3]) -> Result<()> {
        self.check_wall(w)?;
        require_finite_vec(&format!("walls[{w}].velocity"), v)?;
        let v = Vector3::from(v);
        self.set_motion(
            w,
            (v != Vector3::zeros()).then_some(WallMotion::Velocity(v)),
        );
        Ok(())
    }

    /// Moves wall `w` with the piecewise-linear velocity history `knots` = [t, vx, vy, vz]
    /// (times strictly increasing, at least one knot).
    pub fn set_wall_velocity_history(&mut self, w: usize, knots: &[[f64; 4]]) -> Result<()> {
        self.check_wall(w)?;
        let m = validated_history(&format!("walls[{w}].velocity_history"), knots)?;
        self.set_motion(w, Some(m));
        Ok(())
    }

    // Pistons.
    /// Makes wall `w` a piston of mass `mass` [kg] under the constant external force `force`
    /// [N] (and the scene's gravity, M g), starting at rest where the wall is.
    pub fn set_wall_piston(&mut self, w: usize, mass: f64, force: [f64; 3]) -> Result<()> {
        self.check_wall(w)?;
        require_finite_vec(&format!("walls[{w}].force"), force)?;
        let force = WallMotion::Velocity(Vector3::from(force));
        self.set_piston(w, mass, force)
    }

    /// Makes wall `w` a piston of mass `mass` [kg] under the piecewise-linear external force
    /// history `knots` = [t, Fx, Fy, Fz] (times strictly increasing, at least one knot).
    pub fn set_wall_piston_history(
        &mut self,
        w: usize,
        mass: f64,
        knots: &[[f64; 4]],
    ) -> Result<()> {
        self.check_wall(w)?;
        let force = validated_history(&format!("walls[{w}].force_history"), knots)?;
        self.set_piston(w, mass, force)
    }

    fn set_piston(&mut self, w: usize, mass: f64, force: WallMotion) -> Result<()> {
        if !(mass.is_finite() && mass > 0.0) {
            return Err(Error::invalid(
                format!("walls[{w}].mass"),
                mass,
                "a piston's mass must be finite and > 0 [kg]",
            ));
        }
        let piston = Piston {
            mass,
            force: Box::new(force),
        };
        self.set_motion(w, Some(WallMotion::Piston(piston)));
        Ok(())
    }

    /// The walls that are pistons, in wall order, with their pistons.
    pub fn pistons(&self) -> Vec<(usize, &Piston)> {
        pistons_of(&self.wall_motion)
    }
}

/// The pistons among the walls' motions `m`, in wall order, with their wall index.
pub(crate) fn pistons_of(m: &[Option<WallMotion>]) -> Vec<(usize, &Piston)> {
    m.iter()
        .enumerate()
        .filter_map(|(w, m)| Some((w, m.as_ref()?.piston()?)))
        .collect()
}

/// A piecewise-linear history from rows [t, x, y, z], validated: at least one row, finite,
/// times strictly increasing; errors name `field`.
fn validated_history(field: &str, knots: &[[f64; 4]]) -> Result<WallMotion> {
    {
        if knots.is_empty() {
            return Err(Error::invalid(
                field,
                "[]",
                "needs at least one [t, vx, vy, vz]",
            ));
        }
        for (k, row) in knots.iter().enumerate() {
            for (c, x) in row.iter().enumerate() {
                require_finite(format!("{field}[{k}][{c}]"), *x)?;
            }
            if k > 0 && row[0] <= knots[k - 1][0] {
                return Err(Error::invalid(
                    format!("{field}[{k}][0]"),
                    row[0],
                    format!(
                        "times must increase: the knot before is at t = {}",
                        knots[k - 1][0]
                    ),
                ));
            }
        }
        let knots = knots
            .iter()
            .map(|r| (r[0], Vector3::new(r[1], r[2], r[3])))
            .collect();
        Ok(WallMotion::history(knots))
    }
}

impl Scene {
    /// The motion of wall `w`, `None` for a fixed wall.
    pub fn wall_motion(&self, w: usize) -> Option<&WallMotion> {
        self.wall_motion.get(w).and_then(|m| m.as_ref())
    }

    /// Whether any wall moves.
    pub fn has_moving_walls(&self) -> bool {
        !self.wall_motion.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_history_integrates_its_velocity() {
        let m = WallMotion::history(vec![
            (1.0, Vector3::new(0.0, 0.0, 2.0)),
            (3.0, Vector3::new(0.0, 0.0, -2.0)),
        ]);
        // Before the first knot v = 2: displacement 2 t; at t = 1 it is 2, at t = 2 (the
        // middle of the ramp, v = 0) 2 + 1, at t = 3 again 2, then -2 per second.
        for (t, z) in [
            (0.0, 0.0),
            (0.5, 1.0),
            (1.0, 2.0),
            (2.0, 3.0),
            (3.0, 2.0),
            (4.0, 0.0),
        ] {
            assert!((m.displacement(t).z - z).abs() < 1e-14, "t = {t}");
        }
        assert_eq!(m.velocity(2.0).z, 0.0);
        assert_eq!(m.velocity(10.0).z, -2.0);
    }

    #[test]
    fn bad_motion_is_named() {
        let mut s = Scene::new();
        s.add_wall([0.0; 3], [0.0, 0.0, 1.0]).unwrap();
        let e = s.set_gravity([0.0, f64::NAN, 0.0]).unwrap_err();
        assert!(e.to_string().contains("scene.gravity[1]"), "{e}");
        let e = s
            .set_wall_velocity(0, [0.0, 0.0, f64::INFINITY])
            .unwrap_err();
        assert!(e.to_string().contains("walls[0].velocity[2]"), "{e}");
        let e = s
            .set_wall_velocity_history(0, &[[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 2.0]])
            .unwrap_err();
        assert!(
            e.to_string().contains("walls[0].velocity_history[1][0]"),
            "{e}"
        );
        assert!(s.set_wall_velocity(1, [0.0; 3]).is_err());
    }
}
