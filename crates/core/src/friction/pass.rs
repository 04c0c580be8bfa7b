//! The tangential pass: springs, Coulomb return map, tangential forces and torques of every
//! frictional contact (`docs/MODEL.md` §Friction has the equations).

use super::gather::{pair_pass, Work};
use super::Friction;
use crate::contact::Wall;
use crate::neighbours::NeighbourLists;
use crate::periodic::Periodic;
use crate::rotation::{key, Layout, Springs, TangentialEnergy};
use crate::state::Properties;
use nalgebra::Vector3;
use rayon::ThreadPool;
use std::sync::Arc;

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
    /// How many times the lists were built ([`crate::neighbours::NeighbourSearch::builds`]).
    pub builds: u64,
    /// The walls.
    pub walls: &'a [Wall],
    /// The particles' constants.
    pub props: &'a Properties,
    /// [`crate::model::Model::pair_geometry`] at `position` (0 per entry out of contact), or
    /// empty: the pair sweep skips the entries out of contact without a spring on it.
    pub geom: &'a [f64],
    /// The model's thread pool ([`crate::parallel`]): the pair contacts run on it.
    pub pool: &'a Option<Arc<ThreadPool>>,
    /// The periodic box (no axes without periodic boundaries): a spring is kept by its pair
    /// and the whole boxes between them.
    pub periodic: &'a Periodic,
    /// Whether `position` is the end of a drift of the step `advance` with `momentum` (the
    /// relative tangential velocity is then taken at the drift's middle), or positions that
    /// did not move over the step (the tangential flow of Yoshida4's splitting).
    pub mid_drift: bool,
}

impl PassInput<'_> {
    /// q = (P + q_visc) V0 of particle `i`: the normal force of a contact is q times dV/dd / V0.
    #[inline]
    pub(super) fn q(&self, i: usize) -> f64 {
        let visc = self.viscous.get(i).copied().unwrap_or(0.0);
        (self.pressure[i] + visc) * self.props.rest_volume[i]
    }
}

/// What the pass writes: per particle, the tangential forces and torques, overwritten.
pub struct PassOutput<'a> {
    /// Force [N].
    pub force: &'a mut [Vector3<f64>],
    /// Torque [N m].
    pub torque: &'a mut [Vector3<f64>],
    /// The pair sweeps' buffers, kept from pass to pass.
    pub work: &'a mut Work,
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
    /// relative tangential displacement `h v_t` (`v_t`: the contact points' relative
    /// tangential velocity at the middle of the drift, from `tangential_velocity`), and
    /// applies the Coulomb limit. Returns the spring and the heat of the slip [J].
    #[inline]
    fn advance(&self, old: Vector3<f64>, v_t: Vector3<f64>, h: Option<f64>) -> (Vector3<f64>, f64) {
        let Some(h) = h else {
            return (old, 0.0);
        };
        let n = self.n;
        let len2 = old.norm_squared();
        let mut xi = old;
        if len2 > 0.0 {
            xi -= n * n.dot(&old);
            let projected2 = xi.norm_squared();
            if projected2 > 0.0 {
                xi *= (len2 / projected2).sqrt();
            }
        }
        let slide = v_t * h;
        xi += slide - n * n.dot(&slide);
        let stretch2 = xi.norm_squared();
        let limit = self.cap / self.k_t;
        if stretch2 > limit * limit {
            let (len, stretch) = (len2.sqrt(), stretch2.sqrt());
            // The work the particles did against the spring over the step, less what the
            // spring keeps: the kicks apply its force at the old length and at the limit, so
            // the work is k_t (|ξ_old| + |ξ_c|)/2 times the stretch h v_t, and the heat is
            // k_t (|ξ_old| + |ξ_c|)/2 (|ξ| − |ξ_c|). (The spring's own drop,
            // ½ k_t (|ξ|² − |ξ_c|²), counts the predictor's overshoot as heat too: an error
            // of first order in dt in every sliding contact.)
            let heat = 0.5 * self.k_t * (len + limit) * (stretch - limit);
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
    mut out: PassOutput,
) -> TangentialEnergy {
    let PassInput {
        lists,
        builds,
        props,
        ..
    } = *input;
    out.force.fill(Vector3::zeros());
    out.torque.fill(Vector3::zeros());
    let mut energy = TangentialEnergy::default();
    let mut heat = 0.0;
    let release = |u: &mut [f64], i: usize, j: usize, xi: &Vector3<f64>| {
        let inv_rs = 1.0 / (props.radius[i] + props.radius[j]);
        let dq = 0.5 * pair_stiffness(friction, props, i, j, inv_rs) * xi.norm_squared();
        u[i] += 0.5 * dq;
        u[j] += 0.5 * dq;
        dq
    };
    if advance.is_some() {
        let layout = || spring_layout(lists, builds, input.periodic);
        let orphans = springs.align(builds, lists.list.len(), layout);
        for (i, j, xi) in orphans {
            heat += release(u, i, j, &xi);
        }
    }
    let pairs = pair_pass(friction, springs, input, advance, u, &mut out);
    energy.stored += pairs.stored;
    heat += pairs.heat;
    let walls_energy = wall_pass(friction, springs, input, advance, u, &mut out);
    energy.stored += walls_energy.stored;
    heat += walls_energy.heat;
    energy.heat = heat;
    energy
}

/// The springs' layout of `lists` (built `builds` times): with periodic axes, each ghost's
/// real slot and each entry's whole boxes ([`crate::neighbours::NeighbourLists::image_shift`]
/// counted by [`Periodic::image_count`]).
pub(crate) fn spring_layout(lists: &NeighbourLists, builds: u64, periodic: &Periodic) -> Layout {
    let mut image = Vec::new();
    if !lists.offset.is_empty() {
        image.reserve(lists.list.len());
        for k in 0..lists.len() {
            for &p in lists.of_slot(k) {
                image.push(periodic.image_count(&lists.image_shift(k, p)));
            }
        }
    }
    Layout {
        builds,
        order: lists.order.clone(),
        start: lists.start.clone(),
        list: lists.list.clone(),
        ghost_slot: lists.ghosts.iter().map(|g| g.slot).collect(),
        image,
    }
}

/// The spring of key `k` from `map` (zero for a new contact), taken out of it when `remove`
/// so that what is left after the pass are the contacts that ended.
#[inline]
fn take(map: &mut crate::rotation::SpringMap, k: u64, remove: bool) -> Vector3<f64> {
    let got = if remove {
        map.remove(&k)
    } else {
        map.get(&k).copied()
    };
    got.unwrap_or_else(Vector3::zeros)
}

/// k_t of pair (i, j): (4G*/E*) k_n with k_n = (3/(r_i + r_j))² (K_i V0_i + K_j V0_j);
/// `inv_rs` = 1/(r_i + r_j).
#[inline]
pub(super) fn pair_stiffness(
    friction: &Friction,
    props: &Properties,
    i: usize,
    j: usize,
    inv_rs: f64,
) -> f64 {
    let (mi, mj) = (props.material[i], props.material[j]);
    let k_n = crate::contact::onset_stiffness(
        inv_rs,
        friction.bulk_modulus(mi) * props.rest_volume[i]
            + friction.bulk_modulus(mj) * props.rest_volume[j],
    );
    friction.pair_ratio(mi, mj) * k_n
}

/// k_t of particle i at a rigid wall: (4G*/E*) (3/r)² K V0.
#[inline]
pub(super) fn wall_stiffness(friction: &Friction, props: &Properties, i: usize) -> f64 {
    let mi = props.material[i];
    let g0 = 3.0 / props.radius[i];
    friction.wall_ratio(mi) * g0 * g0 * friction.bulk_modulus(mi) * props.rest_volume[i]
}

/// The power the walls' tangential forces put into the particles, Σ F_t·v_w over the wall
/// springs in `springs` (F_t = −k_t ξ on the sphere), the walls at their current velocity:
/// with the normal forces' power ([`crate::model::Model::wall_power`]) it is the rate of the
/// walls' work, so that E − W_wall stays the conserved quantity with friction at a moving
/// wall. 0 when no wall moves.
pub fn wall_tangential_power(
    friction: &Friction,
    springs: &crate::rotation::Springs,
    walls: &[Wall],
    props: &Properties,
) -> f64 {
    let mut power = 0.0;
    for (&k, xi) in &springs.walls {
        let (i, w) = ((k >> 32) as usize, (k & 0xffff_ffff) as usize);
        let v_w = walls[w].velocity;
        if v_w != Vector3::zeros() {
            power -= wall_stiffness(friction, props, i) * xi.dot(&v_w);
        }
    }
    power
}

/// The wall contacts of [`tangential_pass`]: the same law against a rigid wall (lever arm h;
/// the contact point's velocity taken against the wall's), all the heat to the sphere.
fn wall_pass(
    friction: &Friction,
    springs: &mut Springs,
    input: &PassInput,
    advance: Option<f64>,
    u: &mut [f64],
    out: &mut PassOutput,
) -> TangentialEnergy {
    let PassInput {
        position: x,
        momentum: p,
        angular_velocity: w,
        walls,
        props,
        ..
    } = *input;
    let mut energy = TangentialEnergy::default();
    let mut heat = 0.0;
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
            let f_n = 3.0 * h * h / (r * r * r) * input.q(i);
            let n = wall.normal.into_inner();
            let c = Contact {
                n,
                k_t: wall_stiffness(friction, props, i),
                cap: mu * f_n.max(0.0),
            };
            // The contact point's velocity against the wall's (moving walls: the wall's
            // velocity at the drift's end, where the stepper put it).
            let v = p[i] * props.inv_mass[i] - wall.velocity;
            let h_mid = match advance {
                Some(step) if input.mid_drift => h - 0.5 * step * v.dot(&n),
                _ => h,
            };
            let v_rel = v - (w[i] * h_mid).cross(&n);
            let v_t = v_rel - n * n.dot(&v_rel);
            let k = key(i, wi);
            let old = take(&mut springs.walls, k, advance.is_some());
            let (xi, dq) = c.advance(old, v_t, advance);
            if dq > 0.0 {
                u[i] += dq;
                heat += dq;
            }
            let f_t = xi * -c.k_t;
            out.force[i] += f_t;
            out.torque[i] -= n.cross(&f_t) * h;
            energy.stored += 0.5 * c.k_t * xi.norm_squared();
            if advance.is_some() {
                springs.next_walls.insert(k, xi);
            }
        }
    }
    if advance.is_some() {
        // Wall springs of contacts that no longer touch: their stored energy is released as
        // heat (the contact unloads to F_n = 0, and with it the Coulomb limit, within the
        // step), as for pairs above.
        for (&k, xi) in &springs.walls {
            let i = (k >> 32) as usize;
            let dq = 0.5 * wall_stiffness(friction, props, i) * xi.norm_squared();
            u[i] += dq;
            heat += dq;
        }
        springs.commit();
    }
    energy.heat = heat;
    energy
}
