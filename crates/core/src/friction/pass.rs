//! The tangential pass: springs, Coulomb return map, tangential forces and torques of every
//! frictional contact (`docs/MODEL.md` §Friction has the equations).

use super::Friction;
use crate::contact::Wall;
use crate::neighbours::NeighbourLists;
use crate::rotation::{key, Springs, TangentialEnergy};
use crate::state::Properties;
use nalgebra::Vector3;

/// What the pass reads.
pub struct PassInput<'a> {
    /// Positions c [m].
    pub position: &'a [Vector3<f64>],
    /// Momenta p [kg m/s]: with `advance`, the ones the springs move with.
    pub momentum: &'a [Vector3<f64>],
    /// Angular velocities ω [rad/s], likewise.
    pub angular_velocity: &'a [Vector3<f64>],
    /// EOS pressures P [Pa] at `position`.
    pub pressure: &'a [f64],
    /// Viscous pressures q [Pa] (the normal force is (P + q) dV/dd), or empty.
    pub viscous: &'a [f64],
    /// The neighbour candidates (every pair that can touch).
    pub lists: &'a NeighbourLists,
    /// The walls.
    pub walls: &'a [Wall],
    /// The particles' constants.
    pub props: &'a Properties,
}

/// What the pass writes: per particle, the tangential forces and torques, overwritten.
pub struct PassOutput<'a> {
    /// Force [N].
    pub force: &'a mut [Vector3<f64>],
    /// Torque [N m].
    pub torque: &'a mut [Vector3<f64>],
}

/// One contact's normal, law and Coulomb cap, shared by pairs and walls.
struct Contact {
    /// Unit normal, from the partner (or wall) to the particle.
    n: Vector3<f64>,
    /// Tangential stiffness k_t [N/m].
    k_t: f64,
    /// The Coulomb cap μ F_n [N] (0 for a contact in tension).
    cap: f64,
}

impl Contact {
    /// Moves the old spring into the current tangent plane (keeping its length), adds the
    /// relative tangential displacement `h v_rel`, and applies the Coulomb limit. Returns the
    /// spring and the heat of the slip [J].
    #[inline]
    fn advance(
        &self,
        old: Vector3<f64>,
        v_rel: Vector3<f64>,
        h: Option<f64>,
    ) -> (Vector3<f64>, f64) {
        let Some(h) = h else {
            return (old, 0.0);
        };
        let n = self.n;
        let len = old.norm();
        let mut xi = old - n * n.dot(&old);
        let projected = xi.norm();
        if projected > 0.0 {
            xi *= len / projected;
        }
        xi += (v_rel - n * n.dot(&v_rel)) * h;
        let stretch = xi.norm();
        let limit = self.cap / self.k_t;
        if stretch > limit {
            let heat = 0.5 * self.k_t * (stretch * stretch - limit * limit);
            xi *= limit / stretch;
            return (xi, heat);
        }
        (xi, 0.0)
    }
}

/// The tangential pass over every frictional contact. With `advance = Some(h)` the springs
/// move on by `h` times the relative tangential velocity of the contact points (from
/// `momentum` and `angular_velocity`), are held to the Coulomb limit, and the slip's heat is
/// added to `u` (half to each sphere of a pair, all to a sphere at a wall); contacts that no
/// longer touch lose their spring, new ones start at ξ = 0. With `None` the forces of the
/// current springs are evaluated and nothing changes.
pub fn tangential_pass(
    friction: &Friction,
    springs: &mut Springs,
    input: &PassInput,
    advance: Option<f64>,
    u: &mut [f64],
    out: PassOutput,
) -> TangentialEnergy {
    let PassInput {
        position: x,
        momentum: p,
        angular_velocity: w,
        pressure,
        viscous,
        lists,
        walls,
        props,
    } = *input;
    out.force.fill(Vector3::zeros());
    out.torque.fill(Vector3::zeros());
    let q = |i: usize| {
        let visc = viscous.get(i).copied().unwrap_or(0.0);
        (pressure[i] + visc) * props.rest_volume[i]
    };
    let mut energy = TangentialEnergy::default();
    let mut write = |springs: &mut Springs, wall: bool, k: u64, xi: Vector3<f64>, c: &Contact| {
        energy.stored += 0.5 * c.k_t * xi.norm_squared();
        if advance.is_some() {
            if wall {
                springs.next_walls.insert(k, xi);
            } else {
                springs.next_pairs.insert(k, xi);
            }
        }
    };
    let mut heat = 0.0;
    for (i, j) in lists.pairs() {
        let (mi, mj) = (props.material[i], props.material[j]);
        let mu = friction.pair_mu(mi, mj);
        if mu <= 0.0 {
            continue;
        }
        let (ri, rj) = (props.radius[i], props.radius[j]);
        let dx = x[i] - x[j];
        let d2 = dx.norm_squared();
        let rs = ri + rj;
        if d2 >= rs * rs {
            continue;
        }
        let d = d2.sqrt();
        let g0 = 3.0 / rs;
        let k_n = g0
            * g0
            * (friction.bulk_modulus(mi) * props.rest_volume[i]
                + friction.bulk_modulus(mj) * props.rest_volume[j]);
        let f_n = 3.0 * d2 / (rs * rs * rs) * (q(i) + q(j));
        let c = Contact {
            n: dx / d,
            k_t: friction.stiffness_ratio(mi, Some(mj)) * k_n,
            cap: mu * f_n.max(0.0),
        };
        // Lever arms to the point where the shrunk spheres touch.
        let li = ri * d / rs;
        let lj = d - li;
        let v_rel = p[i] * props.inv_mass[i]
            - p[j] * props.inv_mass[j]
            - (w[i] * li + w[j] * lj).cross(&c.n);
        let k = key(i, j);
        let old = springs
            .pairs
            .get(&k)
            .copied()
            .unwrap_or_else(Vector3::zeros);
        let (xi, dq) = c.advance(old, v_rel, advance);
        if dq > 0.0 {
            u[i] += 0.5 * dq;
            u[j] += 0.5 * dq;
            heat += dq;
        }
        let f_t = xi * -c.k_t;
        out.force[i] += f_t;
        out.force[j] -= f_t;
        let arm = c.n.cross(&f_t);
        out.torque[i] -= arm * li;
        out.torque[j] -= arm * lj;
        write(springs, false, k, xi, &c);
    }
    for (wi, wall) in walls.iter().enumerate() {
        let mu = friction.wall_mu(wi);
        if mu <= 0.0 {
            continue;
        }
        for i in 0..x.len() {
            let r = props.radius[i];
            let h = wall.distance(&x[i]);
            if h >= r || h <= 0.0 {
                continue;
            }
            let mi = props.material[i];
            let g0 = 3.0 / r;
            let k_n = g0 * g0 * friction.bulk_modulus(mi) * props.rest_volume[i];
            let f_n = 3.0 * h * h / (r * r * r) * q(i);
            let n = wall.normal.into_inner();
            let c = Contact {
                n,
                k_t: friction.stiffness_ratio(mi, None) * k_n,
                cap: mu * f_n.max(0.0),
            };
            let v_rel = p[i] * props.inv_mass[i] - (w[i] * h).cross(&n);
            let k = key(i, wi);
            let old = springs
                .walls
                .get(&k)
                .copied()
                .unwrap_or_else(Vector3::zeros);
            let (xi, dq) = c.advance(old, v_rel, advance);
            if dq > 0.0 {
                u[i] += dq;
                heat += dq;
            }
            let f_t = xi * -c.k_t;
            out.force[i] += f_t;
            out.torque[i] -= n.cross(&f_t) * h;
            write(springs, true, k, xi, &c);
        }
    }
    if advance.is_some() {
        springs.commit();
    }
    energy.heat = heat;
    energy
}
