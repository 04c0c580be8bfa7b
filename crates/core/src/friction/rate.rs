//! The tangential law in rate form, for the Runge–Kutta stepper, which carries the springs in
//! its right-hand side (`docs/MODEL.md` §Friction, "RK4"):
//!
//! ```text
//! stick:  dξ/dt = v_t − n (ξ·ṅ)                       (v_t the contact points' relative
//!                                                      tangential velocity; the second term
//!                                                      turns ξ with the tangent plane)
//! slip:   dξ/dt = ż − ξ̂ (ξ̂·ż),  ż = v_t − n (ξ·ṅ)     when k_t |ξ| ≥ μ F_n and ξ·ż > 0
//!         dU/dt = k_t |ξ| (ξ̂·ż) = μ F_n |v_slip|      (half to each sphere, all of it to a
//!                                                      sphere at a wall)
//! ```
//!
//! with ṅ = (v_ij − n (n·v_ij))/d for a pair and 0 at a wall. In slip the spring keeps its
//! length and only turns; the work the particles do on it, k_t ξ·ż, becomes heat. Then
//! d/dt (kinetic + rotational + internal + ½ k_t |ξ|²) = power of the moving walls, exactly
//! (with ξ ⊥ n). The springs' state is a map by contact ([`KeyedSprings`]), so that a
//! neighbour-list rebuild between stages does not move them.

use super::pass::{pair_stiffness, wall_stiffness};
use super::{Friction, PassInput};
use crate::rotation::{key, pair_key, pair_of, PairMap, SpringMap};
use nalgebra::Vector3;
use std::collections::HashMap;
use std::hash::{BuildHasher, Hash};

/// The springs of every frictional contact by key: pairs [`pair_key`] (the lower particle
/// first, ξ of it against the other, with the whole periodic boxes between them), walls
/// `key(i, w)`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct KeyedSprings {
    /// Pair springs.
    pub pairs: PairMap,
    /// Wall springs.
    pub walls: SpringMap,
}

/// `mine = base + h * rate` over the union of the contacts.
fn stage_of<K: Copy + Eq + Hash, S: BuildHasher>(
    mine: &mut HashMap<K, Vector3<f64>, S>,
    base: &HashMap<K, Vector3<f64>, S>,
    rate: &HashMap<K, Vector3<f64>, S>,
    h: f64,
) {
    mine.extend(base.iter().map(|(&k, &x)| (k, x)));
    add_scaled(mine, rate, h);
}

/// `mine += w * rate` (a spring absent from `mine` is 0 there).
fn add_scaled<K: Copy + Eq + Hash, S: BuildHasher>(
    mine: &mut HashMap<K, Vector3<f64>, S>,
    rate: &HashMap<K, Vector3<f64>, S>,
    w: f64,
) {
    for (&k, &dx) in rate {
        *mine.entry(k).or_insert_with(Vector3::zeros) += dx * w;
    }
}

impl KeyedSprings {
    /// Empties both maps, keeping their memory.
    pub fn clear(&mut self) {
        self.pairs.clear();
        self.walls.clear();
    }

    /// `self = base + h * rate` over the union of the contacts (a spring absent from one map
    /// is 0 there).
    pub fn set_stage(&mut self, base: &KeyedSprings, rate: &KeyedSprings, h: f64) {
        self.clear();
        stage_of(&mut self.pairs, &base.pairs, &rate.pairs, h);
        stage_of(&mut self.walls, &base.walls, &rate.walls, h);
    }

    /// `self += w * rate`.
    pub fn accumulate(&mut self, rate: &KeyedSprings, w: f64) {
        add_scaled(&mut self.pairs, &rate.pairs, w);
        add_scaled(&mut self.walls, &rate.walls, w);
    }
}

/// c_a − c_b − image · L: the displacement of the contact of pair (a, b) across `image`
/// whole periodic boxes (the particles' own positions are unwrapped).
#[inline]
fn displacement(input: &PassInput, a: usize, b: usize, image: [i32; 3]) -> Vector3<f64> {
    let d = input.position[a] - input.position[b];
    if image == [0; 3] {
        return d;
    }
    d - input.periodic.shift(image)
}

/// The right-hand side of the tangential law at one state, with [`rate_pass`]'s output.
#[derive(Debug, Clone, Default)]
pub struct Rates {
    /// Tangential force on each particle [N].
    pub force: Vec<Vector3<f64>>,
    /// Torque on each particle [N m].
    pub torque: Vec<Vector3<f64>>,
    /// Heat rate into each particle's U [W].
    pub heat: Vec<f64>,
    /// dξ/dt of every contact that touches [m/s].
    pub springs: KeyedSprings,
    /// Σ ½ k_t |ξ|² over the touching contacts [J].
    pub stored: f64,
    /// The total heat rate [W].
    pub heat_rate: f64,
    /// Σ F_t·v_w, the power of the walls' tangential forces [W].
    pub wall_power: f64,
}

impl Rates {
    fn reset(&mut self, n: usize) {
        self.force.clear();
        self.force.resize(n, Vector3::zeros());
        self.torque.clear();
        self.torque.resize(n, Vector3::zeros());
        self.heat.clear();
        self.heat.resize(n, 0.0);
        self.springs.clear();
        self.stored = 0.0;
        self.heat_rate = 0.0;
        self.wall_power = 0.0;
    }
}

/// The spring rate of one contact: stick or slip (module doc), and the slip's heat rate.
#[inline]
fn spring_rate(xi: Vector3<f64>, z: Vector3<f64>, k_t: f64, cap: f64) -> (Vector3<f64>, f64) {
    let len = xi.norm();
    if len > 0.0 && k_t * len >= cap {
        let hat = xi / len;
        let s = hat.dot(&z);
        if s > 0.0 {
            return (z - hat * s, k_t * len * s);
        }
    }
    (z, 0.0)
}

/// The tangential forces, torques, heat rates and spring rates at the state in `input`
/// (its `momentum` and `angular_velocity` are the state's), the springs `xi`. Only contacts
/// that touch are in `out.springs`; a spring in `xi` whose contact has opened has rate 0.
pub fn rate_pass(friction: &Friction, xi: &KeyedSprings, input: &PassInput, out: &mut Rates) {
    let PassInput {
        position: x,
        momentum: p,
        angular_velocity: w,
        lists,
        walls,
        props,
        ..
    } = *input;
    out.reset(x.len());
    for k in 0..lists.len() {
        let i = lists.order[k] as usize;
        for e in lists.start[k] as usize..lists.start[k + 1] as usize {
            // A periodic image's contact is taken from its real slots' lower one.
            let l = lists.real_slot(lists.list[e]);
            if l <= k {
                continue;
            }
            let j = lists.order[l] as usize;
            let image = input
                .periodic
                .image_count(&lists.image_shift(k, lists.list[e]));
            let (ri, rj) = (props.radius[i], props.radius[j]);
            let dx = displacement(input, i, j, image);
            let d2 = dx.norm_squared();
            let rs = ri + rj;
            if d2 >= rs * rs {
                continue;
            }
            let mu = friction.pair_mu(props.material[i], props.material[j]);
            if mu <= 0.0 {
                continue;
            }
            // The spring is kept as ξ of the lower-numbered particle against the other.
            let (kk, sign) = if i < j {
                (pair_key(i, j, image), 1.0)
            } else {
                (pair_key(j, i, image.map(|c| -c)), -1.0)
            };
            let s = xi.pairs.get(&kk).copied().unwrap_or_else(Vector3::zeros) * sign;
            let d = d2.sqrt();
            let (inv_d, inv_rs) = (1.0 / d, 1.0 / rs);
            let f_n = 3.0 * d2 * (inv_rs * inv_rs * inv_rs) * (input.q(i) + input.q(j));
            let n = dx * inv_d;
            let k_t = pair_stiffness(friction, props, i, j, inv_rs);
            let cap = mu * f_n.max(0.0);
            let li = ri * d * inv_rs;
            let lj = d - li;
            let v_ij = p[i] * props.inv_mass[i] - p[j] * props.inv_mass[j];
            let v_rel = v_ij - (w[i] * li + w[j] * lj).cross(&n);
            let v_t = v_rel - n * n.dot(&v_rel);
            let n_dot = (v_ij - n * n.dot(&v_ij)) * inv_d;
            let z = v_t - n * s.dot(&n_dot);
            let (rate, q) = spring_rate(s, z, k_t, cap);
            let f_t = s * -k_t;
            out.force[i] += f_t;
            out.force[j] -= f_t;
            let arm = n.cross(&f_t);
            out.torque[i] -= arm * li;
            out.torque[j] -= arm * lj;
            out.heat[i] += 0.5 * q;
            out.heat[j] += 0.5 * q;
            out.heat_rate += q;
            out.stored += 0.5 * k_t * s.norm_squared();
            out.springs.pairs.insert(kk, rate * sign);
        }
    }
    for (wi, wall) in walls.iter().enumerate() {
        let mu = friction.wall_mu(wi);
        if mu <= 0.0 {
            continue;
        }
        let n = wall.normal.into_inner();
        for i in 0..x.len() {
            let r = props.radius[i];
            let h = wall.distance(&x[i]);
            if h >= r || h <= 0.0 {
                continue;
            }
            let kk = key(i, wi);
            let s = xi.walls.get(&kk).copied().unwrap_or_else(Vector3::zeros);
            let f_n = 3.0 * h * h / (r * r * r) * input.q(i);
            let k_t = wall_stiffness(friction, props, i);
            let v_rel = p[i] * props.inv_mass[i] - wall.velocity - (w[i] * h).cross(&n);
            let v_t = v_rel - n * n.dot(&v_rel);
            let (rate, q) = spring_rate(s, v_t, k_t, mu * f_n.max(0.0));
            let f_t = s * -k_t;
            out.force[i] += f_t;
            out.torque[i] -= n.cross(&f_t) * h;
            out.heat[i] += q;
            out.heat_rate += q;
            out.stored += 0.5 * k_t * s.norm_squared();
            out.wall_power += f_t.dot(&wall.velocity);
            out.springs.walls.insert(kk, rate);
        }
    }
}

/// The end of a Runge–Kutta step: every spring is turned into its contact's tangent plane
/// (keeping its length) and held to the Coulomb limit, and a spring whose contact has opened
/// is dropped; the spring energy either loses, ½ k_t (|ξ|² − |ξ_c|²), becomes heat in U (half
/// to each sphere, all to a sphere at a wall). Returns the heat [J].
pub fn project(
    friction: &Friction,
    xi: &mut KeyedSprings,
    input: &PassInput,
    u: &mut [f64],
) -> f64 {
    let PassInput {
        position: x,
        walls,
        props,
        ..
    } = *input;
    let mut heat = 0.0;
    xi.pairs.retain(|&kk, s| {
        let (i, j, image) = pair_of(kk);
        let (ri, rj) = (props.radius[i], props.radius[j]);
        let dx = displacement(input, i, j, image);
        let d2 = dx.norm_squared();
        let rs = ri + rj;
        let inv_rs = 1.0 / rs;
        let k_t = pair_stiffness(friction, props, i, j, inv_rs);
        let mu = friction.pair_mu(props.material[i], props.material[j]);
        let (keep, cap, n) = if d2 < rs * rs && mu > 0.0 {
            let f_n = 3.0 * d2 * (inv_rs * inv_rs * inv_rs) * (input.q(i) + input.q(j));
            (true, mu * f_n.max(0.0), dx / d2.sqrt())
        } else {
            (false, 0.0, dx)
        };
        let dq = limit(s, keep.then_some(n), k_t, cap);
        u[i] += 0.5 * dq;
        u[j] += 0.5 * dq;
        heat += dq;
        keep
    });
    xi.walls.retain(|&kk, s| {
        let (i, wi) = ((kk >> 32) as usize, (kk & 0xffff_ffff) as usize);
        let wall = &walls[wi];
        let r = props.radius[i];
        let h = wall.distance(&x[i]);
        let k_t = wall_stiffness(friction, props, i);
        let keep = h < r && h > 0.0 && friction.wall_mu(wi) > 0.0;
        let cap = if keep {
            friction.wall_mu(wi) * (3.0 * h * h / (r * r * r) * input.q(i)).max(0.0)
        } else {
            0.0
        };
        let dq = limit(s, keep.then(|| wall.normal.into_inner()), k_t, cap);
        u[i] += dq;
        heat += dq;
        keep
    });
    heat
}

/// Turns `s` into the plane of normal `n` keeping its length, and shortens it to the Coulomb
/// limit `cap/k_t`; `n = None` (the contact opened) releases it whole. Returns the spring
/// energy it lost.
#[inline]
fn limit(s: &mut Vector3<f64>, n: Option<Vector3<f64>>, k_t: f64, cap: f64) -> f64 {
    let Some(n) = n else {
        return 0.5 * k_t * s.norm_squared();
    };
    let len2 = s.norm_squared();
    if len2 == 0.0 {
        return 0.0;
    }
    *s -= n * n.dot(s);
    let projected2 = s.norm_squared();
    if projected2 > 0.0 {
        *s *= (len2 / projected2).sqrt();
    }
    let lim = cap / k_t;
    if len2 > lim * lim {
        let len = len2.sqrt();
        *s *= lim / len;
        return 0.5 * k_t * (len2 - lim * lim);
    }
    0.0
}
