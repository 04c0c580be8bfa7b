//! Heat conduction through contacts (`docs/MODEL.md` §Conduction).
//!
//! Touching spheres exchange heat at the Batchelor–O'Brien conductance
//!
//! ```text
//! H_ij = 4 a / (1/k_i + 1/k_j)          a sphere at a wall:  H = 4 a / (1/k_i + 1/k_w)
//! Q_ij = H_ij (T_j − T_i)               the heat flow into i [W]
//! ```
//!
//! with a the model's own contact radius ([`crate::contact::contact_radius`], the one the
//! tangential law uses) and T the EOS's own temperature T_s = θ(μ) T0 + (U − U_s0(V))/(m c_p)
//! ([`crate::state::Properties::entropy_temperature`]). At fixed volume T_s is affine in U with
//! slope 1/(m c_p), so each exchange raises the entropy of `Properties::entropy` by
//! Q (1/T_cold − 1/T_hot) ≥ 0; the reported T = T0 + U/(m c_p) counts the cold energy U_s0 as
//! heat and would let heat run from a compressed cold sphere into a relaxed warm one.
//!
//! The symplectic steppers apply the exchange as a sub-flow ([`Conduction::exchange`]): pair
//! by pair (a sweep and its reverse, each over h/2), each pair's own flow in closed form,
//! ΔT ← ΔT exp(−H h (1/C_i + 1/C_j)), which moves
//! Q = ΔT (1 − e^(−x))/(1/C_i + 1/C_j) from the hotter to the colder sphere. Every pair's step
//! conserves U_i + U_j to round-off and never overshoots the common temperature, at any h, so
//! the thermal time never limits the step. RK4 takes the rates ([`Conduction::rates`]) into
//! its right-hand side. The touching pairs come from the volume pass's pair geometry (an entry
//! is non-zero only for a pair in contact), not from a scan of their own.
//!
//! A scene without `conduction = true` builds none of this ([`Conduction::of_scene`] returns
//! `None`) and runs the engine's path without it, bit for bit.

use crate::contact::{contact_radius, normal_compliance, onset_stiffness, Wall};
use crate::error::{Error, Result};
use crate::neighbours::NeighbourLists;
use crate::scene::Scene;
use crate::state::Properties;
use nalgebra::Vector3;
use temperature::{temperature, EosFit};

mod temperature;

/// The constants of the conductance law.
#[derive(Debug, Clone)]
pub struct Conduction {
    /// 1/k of each material [m K/W].
    inv_k: Vec<f64>,
    /// (1 − ν²)/E of each material [1/Pa], its share of 1/E*.
    compliance: Vec<f64>,
    /// Reference bulk modulus K0 = ρ0 c0² of each material [Pa].
    bulk: Vec<f64>,
    /// Each wall's bath (T_w [K], 1/k_w [m K/W]), `None` for an adiabatic wall.
    baths: Vec<Option<(f64, f64)>>,
    /// Each material's θ(μ) and U_s0/V0 for T_s ([`temperature`]).
    fits: Vec<EosFit>,
    /// The one pair conductance of a scene of equal spheres of one material [W/K].
    uniform: Option<f64>,
}

/// The contacts the exchange runs over: the volume pass's outputs at one set of positions.
pub struct Contacts<'a> {
    /// The neighbour lists the pass ran over.
    pub lists: &'a NeighbourLists,
    /// Its pair geometry per list entry, non-zero for a pair in contact
    /// ([`crate::model::Model::pair_geometry`]).
    pub geom: &'a [f64],
    /// Volumes V and contact counts, in the particles' numbering.
    pub volume: &'a [f64],
    pub contacts: &'a [u32],
    /// Positions, in the particles' numbering, and the walls where they are now.
    pub position: &'a [Vector3<f64>],
    pub walls: &'a [Wall],
}

/// Work buffers of the exchange.
#[derive(Debug, Default, Clone)]
pub struct Work {
    /// T_s per particle, moved with the heat during a sweep.
    t: Vec<f64>,
    /// 1/(m c_p) per particle.
    inv_c: Vec<f64>,
}

impl Conduction {
    /// The conductance law of `scene`, or `None` without `conduction = true`. Every material
    /// of the scene's particles must give its thermal conductivity, shear modulus and
    /// Poisson's ratio (the contact radius needs E*); a SceneError names the material and the
    /// field. A wall bath in a scene without conduction is refused, naming `scene.conduction`.
    pub fn of_scene(scene: &Scene) -> Result<Option<Conduction>> {
        let baths: Vec<Option<(f64, f64)>> = (0..scene.walls().len())
            .map(|w| {
                scene
                    .wall_bath(w)
                    .map(|b| (b.temperature, 1.0 / b.conductivity))
            })
            .collect();
        if !scene.conduction() {
            if let Some(w) = baths.iter().position(|b| b.is_some()) {
                return Err(Error::invalid(
                    "scene.conduction",
                    "false",
                    format!(
                        "walls[{w}] has a temperature, which only acts with heat conduction on \
                         (conduction = true)"
                    ),
                ));
            }
            return Ok(None);
        }
        let mats = scene.materials();
        let mut used = vec![false; mats.len()];
        for &m in scene.material_indices() {
            used[m as usize] = true;
        }
        let mut inv_k = vec![f64::NAN; mats.len()];
        let mut compliance = vec![f64::NAN; mats.len()];
        let missing = |name: &str, field: &str, why: &str| {
            Error::invalid(
                format!("material '{name}' {field}"),
                "None",
                format!("heat conduction (conduction = true) needs {why}"),
            )
        };
        for (k, m) in mats.iter().enumerate().filter(|(k, _)| used[*k]) {
            let Some(kappa) = m.thermal_conductivity else {
                return Err(missing(
                    &m.name,
                    "thermal_conductivity",
                    "the thermal conductivity [W/(m K)] of every material",
                ));
            };
            let Some(g) = m.shear_modulus else {
                return Err(missing(
                    &m.name,
                    "shear_modulus",
                    "the shear modulus G0 [Pa] of every material (the contact radius a = k_n/(2E*))",
                ));
            };
            let Some(nu) = m.poisson_ratio else {
                return Err(missing(
                    &m.name,
                    "poisson_ratio",
                    "the Poisson's ratio of every material (the contact radius a = k_n/(2E*))",
                ));
            };
            inv_k[k] = 1.0 / kappa;
            compliance[k] = normal_compliance(g, nu);
        }
        let mut law = Conduction {
            inv_k,
            compliance,
            bulk: mats.iter().map(|m| m.eos().bulk_modulus()).collect(),
            baths,
            fits: mats.iter().map(|m| EosFit::of(&m.eos())).collect(),
            uniform: None,
        };
        let (m, r) = (scene.material_indices(), scene.radii());
        if !m.is_empty() && m.iter().all(|&x| x == m[0]) && r.iter().all(|&x| x == r[0]) {
            let v0 = crate::scene::rest_volume(r[0]);
            let one = (m[0] as usize, r[0], v0);
            law.uniform = Some(law.conductance(one, one));
        }
        Ok(Some(law))
    }

    /// H = 4a/(1/k_i + 1/k_j) of spheres (material, radius, rest volume) `a` and `b`.
    #[inline]
    fn conductance(&self, a: (usize, f64, f64), b: (usize, f64, f64)) -> f64 {
        let ((mi, ri, vi), (mj, rj, vj)) = (a, b);
        let k_n = onset_stiffness(1.0 / (ri + rj), self.bulk[mi] * vi + self.bulk[mj] * vj);
        let radius = contact_radius(k_n, self.compliance[mi] + self.compliance[mj]);
        4.0 * radius / (self.inv_k[mi] + self.inv_k[mj])
    }

    /// The contact radius a [m] of spheres `i` and `j` ([`contact_radius`]).
    pub fn pair_contact_radius(&self, props: &Properties, i: usize, j: usize) -> f64 {
        let (mi, mj) = (props.material[i] as usize, props.material[j] as usize);
        let kv = self.bulk[mi] * props.rest_volume[i] + self.bulk[mj] * props.rest_volume[j];
        let k_n = onset_stiffness(1.0 / (props.radius[i] + props.radius[j]), kv);
        contact_radius(k_n, self.compliance[mi] + self.compliance[mj])
    }

    /// The conductance H_ij = 4a/(1/k_i + 1/k_j) [W/K] of spheres `i` and `j`; the same bits
    /// for (j, i).
    #[inline]
    pub fn pair_conductance(&self, props: &Properties, i: usize, j: usize) -> f64 {
        if let Some(h) = self.uniform {
            return h;
        }
        let of = |i: usize| {
            (
                props.material[i] as usize,
                props.radius[i],
                props.rest_volume[i],
            )
        };
        self.conductance(of(i), of(j))
    }

    /// The contact radius a [m] of sphere `i` at a rigid wall.
    pub fn wall_contact_radius(&self, props: &Properties, i: usize) -> f64 {
        let m = props.material[i] as usize;
        let k_n = onset_stiffness(1.0 / props.radius[i], self.bulk[m] * props.rest_volume[i]);
        contact_radius(k_n, self.compliance[m])
    }

    /// The conductance 4a/(1/k_i + 1/k_w) [W/K] of sphere `i` at wall `w`, `None` for an
    /// adiabatic wall.
    pub fn wall_conductance(&self, props: &Properties, i: usize, w: usize) -> Option<f64> {
        let (_, inv_kw) = self.baths.get(w).copied().flatten()?;
        let m = props.material[i] as usize;
        Some(4.0 * self.wall_contact_radius(props, i) / (self.inv_k[m] + inv_kw))
    }

    /// Whether any wall is a bath.
    pub fn has_baths(&self) -> bool {
        self.baths.iter().any(|b| b.is_some())
    }

    /// The exchange sub-flow over a time `h` at the contacts `c`: a sweep over the touching
    /// pairs in slot order over h/2, each sphere at a bath over h, and the sweep back in
    /// reverse order over h/2. Each pair takes its own flow in closed form from the
    /// temperatures the pairs before it left; the sweep and its reverse make the composition
    /// symmetric, so the exchange is of second order in h (the one-way sweep is of first).
    /// Adds the heat each bath took to `wall_heat` (indexed by wall). Returns whether any heat
    /// moved, and the heat all the baths took [J].
    pub fn exchange(
        &self,
        props: &Properties,
        c: &Contacts,
        h: f64,
        u: &mut [f64],
        wall_heat: &mut [f64],
        work: &mut Work,
    ) -> (bool, f64) {
        temperatures(&self.fits, props, c, u, work);
        let Work { t, inv_c } = work;
        let lists = c.lists;
        let n = props.len();
        let mut moved = false;
        // Entry e of slot k: its pair's own flow over `hh`, once per pair (from the lower slot).
        let pair = |k: usize, e: usize, hh: f64, u: &mut [f64], t: &mut [f64]| -> bool {
            if c.geom[e] == 0.0 {
                return false;
            }
            let q = real_slot(lists, lists.list[e] as usize, n);
            if q <= k {
                return false;
            }
            let (i, j) = (lists.order[k] as usize, lists.order[q] as usize);
            let (ci, cj) = (inv_c[i], inv_c[j]);
            let heat = pair_heat(
                t[i] - t[j],
                ci + cj,
                self.pair_conductance(props, i, j) * hh,
            );
            u[i] -= heat;
            u[j] += heat;
            t[i] -= heat * ci;
            t[j] += heat * cj;
            heat != 0.0
        };
        let row = |k: usize| lists.start[k] as usize..lists.start[k + 1] as usize;
        for k in 0..n {
            for e in row(k) {
                moved |= pair(k, e, 0.5 * h, &mut *u, &mut *t);
            }
        }
        let mut to_walls = 0.0;
        for (w, bath) in self.baths.iter().enumerate() {
            let Some((t_w, _)) = *bath else { continue };
            for i in 0..n {
                let touches = c.walls[w].distance(&c.position[i]) < props.radius[i];
                if c.contacts[i] == 0 || !touches {
                    continue;
                }
                let hc = self.wall_conductance(props, i, w).expect("a bath");
                let heat = pair_heat(t[i] - t_w, inv_c[i], hc * h);
                u[i] -= heat;
                t[i] -= heat * inv_c[i];
                wall_heat[w] += heat;
                to_walls += heat;
                moved |= heat != 0.0;
            }
        }
        for k in (0..n).rev() {
            for e in row(k).rev() {
                moved |= pair(k, e, 0.5 * h, &mut *u, &mut *t);
            }
        }
        (moved, to_walls)
    }

    /// The heat rates at the contacts `c` with internal energies `u`: into each particle
    /// (`heat`, the particles' numbering) and into each wall (`wall_rate`) [W]. A pair's two
    /// terms are each other's negatives, bit for bit.
    pub fn rates(
        &self,
        props: &Properties,
        c: &Contacts,
        u: &[f64],
        (heat, wall_rate): (&mut Vec<f64>, &mut Vec<f64>),
        work: &mut Work,
    ) {
        let n = props.len();
        temperatures(&self.fits, props, c, u, work);
        let t = &work.t;
        heat.clear();
        heat.resize(n, 0.0);
        wall_rate.clear();
        wall_rate.resize(self.baths.len(), 0.0);
        let lists = c.lists;
        for k in 0..n {
            let i = lists.order[k] as usize;
            let row = lists.start[k] as usize..lists.start[k + 1] as usize;
            for e in row {
                if c.geom[e] != 0.0 {
                    let j = lists.order[real_slot(lists, lists.list[e] as usize, n)] as usize;
                    heat[i] += self.pair_conductance(props, i, j) * (t[j] - t[i]);
                }
            }
        }
        for (w, bath) in self.baths.iter().enumerate() {
            let Some((t_w, _)) = *bath else { continue };
            for i in 0..n {
                if c.contacts[i] > 0 && c.walls[w].distance(&c.position[i]) < props.radius[i] {
                    let q = self.wall_conductance(props, i, w).expect("a bath") * (t[i] - t_w);
                    heat[i] -= q;
                    wall_rate[w] += q;
                }
            }
        }
    }
}

/// The heat [J] a pair's own flow moves from its hotter side over a step: ΔT (1 − e^(−x))/s,
/// with `dt` = T_i − T_j, `s` = 1/C_i + 1/C_j (1/C_i at a bath) and `hh` = H h, x = hh s. The
/// exact solution of C_i T_i' = −H (T_i − T_j), C_j T_j' = H (T_i − T_j): ΔT decays as e^(−x).
/// Below x = 1e-5 the series x (1 − x/2 (1 − x/3)) of 1 − e^(−x) is used (its error,
/// x⁴/24, is under 5e-17 of x there), which needs no exponential and no division.
#[inline]
pub fn pair_heat(dt: f64, s: f64, hh: f64) -> f64 {
    let x = hh * s;
    if x < 1e-5 {
        dt * hh * (1.0 - 0.5 * x * (1.0 - x / 3.0))
    } else {
        -dt * (-x).exp_m1() / s
    }
}

/// The real slot of partner slot `p` (a ghost's real slot past the `n` real ones).
#[inline]
fn real_slot(lists: &NeighbourLists, p: usize, n: usize) -> usize {
    if p < n {
        p
    } else {
        lists.ghosts[p - n].slot as usize
    }
}

/// T_s and 1/(m c_p) of every particle into `work` (T0 for one out of contact, at μ = 0).
fn temperatures(fits: &[EosFit], props: &Properties, c: &Contacts, u: &[f64], work: &mut Work) {
    let n = props.len();
    work.t.resize(n, 0.0);
    work.inv_c.resize(n, 0.0);
    for i in 0..n {
        let v = if c.contacts[i] == 0 {
            props.rest_volume[i]
        } else {
            c.volume[i]
        };
        (work.t[i], work.inv_c[i]) = temperature(fits, props, i, v, u[i]);
    }
}

#[cfg(test)]
mod tests;
