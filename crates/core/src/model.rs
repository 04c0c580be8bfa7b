//! The right-hand side of Hamilton's equations: the neighbour-pair loop.
//!
//! `docs/MODEL.md` §Dynamics. With V_k(c) the contact volume of particle k and P_k its EOS
//! pressure,
//!
//! ```text
//! c_i' = p_i / m_i
//! p_i' = -∂(Σ_k U_k)/∂c_i = Σ_k P_k ∂V_k/∂c_i        (central, equal and opposite per pair)
//! U_k' = -P_k V_k'                                   (first law)
//! ```
//!
//! For a pair (i, j) at distance d with unit normal n_ij = (c_i - c_j)/d the force on i is
//! (P_i dV_i/dd + P_j dV_j/dd) n_ij. The evaluation runs in passes over particles: volumes,
//! pressures, then forces and dU/dt; particles without contact skip the EOS's cold curve.

use crate::contact::{pair_volume_change, wall_volume_change, Wall};
use crate::eos::MieGruneisen;
use crate::error::{Error, Result};
use crate::neighbours::{BruteForce, NeighbourSearch};
use crate::scene::Scene;
use crate::state::Properties;
use nalgebra::Vector3;

/// Results of one evaluation of the right-hand side, reused across steps (no allocation).
#[derive(Debug, Clone, Default)]
pub struct Eval {
    /// Current (contact) volume V [m³].
    pub volume: Vec<f64>,
    /// EOS pressure P [Pa].
    pub pressure: Vec<f64>,
    /// Force p' [N].
    pub force: Vec<Vector3<f64>>,
    /// Volume rate V' [m³/s] (only filled when requested).
    pub volume_rate: Vec<f64>,
    /// Number of contacts (particles and walls) of each particle.
    pub contacts: Vec<u32>,
    /// Number of particles with at least one contact.
    pub particles_in_contact: usize,
}

impl Eval {
    /// Buffers for `n` particles, in the contact-free reference state.
    pub fn new(props: &Properties) -> Eval {
        let n = props.len();
        Eval {
            volume: props.rest_volume.clone(),
            pressure: vec![0.0; n],
            force: vec![Vector3::zeros(); n],
            volume_rate: vec![0.0; n],
            contacts: vec![0; n],
            particles_in_contact: 0,
        }
    }
}

/// Everything constant during a run plus the neighbour search: evaluates the dynamics.
pub struct Model {
    /// Per-particle constants.
    pub props: Properties,
    eos: Vec<MieGruneisen>,
    mu_max: Vec<f64>,
    material_names: Vec<String>,
    walls: Vec<Wall>,
    search: Box<dyn NeighbourSearch>,
}

impl Model {
    /// Builds the model of `scene` with the brute-force neighbour search.
    pub fn new(scene: &Scene) -> Model {
        Model::with_search(scene, Box::new(BruteForce::default()))
    }

    /// Builds the model of `scene` with a given neighbour search.
    pub fn with_search(scene: &Scene, search: Box<dyn NeighbourSearch>) -> Model {
        let eos: Vec<MieGruneisen> = scene.materials().iter().map(|m| m.eos()).collect();
        Model {
            props: Properties::from_scene(scene),
            mu_max: eos.iter().map(|e| e.mu_max()).collect(),
            eos,
            material_names: scene.materials().iter().map(|m| m.name.clone()).collect(),
            walls: scene.walls().to_vec(),
            search,
        }
    }

    /// The EOS of particle `i`.
    #[inline]
    pub fn eos_of(&self, i: usize) -> &MieGruneisen {
        &self.eos[self.props.material[i] as usize]
    }

    /// The neighbour search in use.
    pub fn search_name(&self) -> &'static str {
        self.search.name()
    }

    /// Pass 1: contact volumes V_i = V0_i + Σ ΔV_i at positions `pos`.
    pub fn volumes(&mut self, pos: &[Vector3<f64>], time: f64, ev: &mut Eval) -> Result<()> {
        self.search.update(pos, &self.props.radius);
        let lists = self.search.lists();
        let p = &self.props;
        let mut in_contact = 0;
        for i in 0..p.len() {
            let (ri, v0) = (p.radius[i], p.rest_volume[i]);
            let mut v = v0;
            let mut k = 0u32;
            for &j in lists.of(i) {
                let j = j as usize;
                let r_sum = ri + p.radius[j];
                let d2 = (pos[i] - pos[j]).norm_squared();
                if d2 < r_sum * r_sum {
                    v += pair_volume_change(v0, r_sum, d2.sqrt()).0;
                    k += 1;
                }
            }
            for w in &self.walls {
                let h = w.distance(&pos[i]);
                if h < ri {
                    v += wall_volume_change(v0, ri, h).0;
                    k += 1;
                }
            }
            if k > 0 {
                in_contact += 1;
                if !v.is_finite() {
                    return Err(Error::NonFinite {
                        particle: i,
                        time,
                        quantity: "volume",
                        value: v,
                    });
                }
                if v <= 0.0 {
                    return Err(Error::VolumeCollapse {
                        particle: i,
                        time,
                        volume: v,
                    });
                }
            }
            ev.volume[i] = v;
            ev.contacts[i] = k;
        }
        ev.particles_in_contact = in_contact;
        Ok(())
    }

    /// Pass 2: EOS pressures from the volumes in `ev` and internal energies `u`.
    /// Particles out of contact sit at mu = 0, where P = γ0 U/V0 and the cold curve is skipped.
    pub fn pressures(&self, u: &[f64], time: f64, ev: &mut Eval) -> Result<()> {
        let p = &self.props;
        for i in 0..p.len() {
            let m = p.material[i] as usize;
            let e = u[i] / p.rest_volume[i];
            let pr = if ev.contacts[i] == 0 {
                self.eos[m].gamma0 * e
            } else {
                let mu = p.rest_volume[i] / ev.volume[i] - 1.0;
                if mu > self.mu_max[m] {
                    return Err(Error::EosRange {
                        particle: i,
                        time,
                        density: p.mass[i] / ev.volume[i],
                        mu,
                        mu_max: self.mu_max[m],
                        material: self.material_names[m].clone(),
                    });
                }
                self.eos[m].pressure(mu, e)
            };
            if !pr.is_finite() {
                return Err(Error::NonFinite {
                    particle: i,
                    time,
                    quantity: "pressure",
                    value: pr,
                });
            }
            ev.pressure[i] = pr;
        }
        Ok(())
    }

    /// Pass 3: forces and, when `with_rate`, the volume rates V' for momenta `mom`.
    ///
    /// Non-conservative forces (paper eq. 5's f(t)) enter here as an extra pressure that acts
    /// only in compression; see the dissipation issue. The conservative model has none.
    pub fn forces(
        &self,
        pos: &[Vector3<f64>],
        mom: &[Vector3<f64>],
        with_rate: bool,
        ev: &mut Eval,
    ) {
        let lists = self.search.lists();
        let p = &self.props;
        for i in 0..p.len() {
            let mut f = Vector3::zeros();
            let mut rate = 0.0;
            if ev.contacts[i] > 0 {
                let (ri, v0i, pi) = (p.radius[i], p.rest_volume[i], ev.pressure[i]);
                let vi = mom[i] * p.inv_mass[i];
                for &j in lists.of(i) {
                    let j = j as usize;
                    let r_sum = ri + p.radius[j];
                    let dx = pos[i] - pos[j];
                    let d2 = dx.norm_squared();
                    if d2 < r_sum * r_sum {
                        let d = d2.sqrt();
                        let n = dx / d;
                        let ai = pair_volume_change(v0i, r_sum, d).1;
                        let aj = pair_volume_change(p.rest_volume[j], r_sum, d).1;
                        f += n * (pi * ai + ev.pressure[j] * aj);
                        if with_rate {
                            rate += ai * n.dot(&(vi - mom[j] * p.inv_mass[j]));
                        }
                    }
                }
                for w in &self.walls {
                    let h = w.distance(&pos[i]);
                    if h < ri {
                        let a = wall_volume_change(v0i, ri, h).1;
                        f += w.normal.into_inner() * (pi * a);
                        if with_rate {
                            rate += a * w.normal.dot(&vi);
                        }
                    }
                }
            }
            ev.force[i] = f;
            ev.volume_rate[i] = rate;
        }
    }

    /// All three passes: the full right-hand side at (pos, mom, u).
    pub fn evaluate(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &[Vector3<f64>],
        u: &[f64],
        time: f64,
        with_rate: bool,
        ev: &mut Eval,
    ) -> Result<()> {
        self.volumes(pos, time, ev)?;
        self.pressures(u, time, ev)?;
        self.forces(pos, mom, with_rate, ev);
        Ok(())
    }

    /// Moves each particle's U along its isentrope from the volume `v_old` to `ev.volume`:
    /// the exact potential U_s(V) that the symplectic steppers integrate.
    pub fn advance_isentropic(&self, v_old: &[f64], ev: &Eval, u: &mut [f64]) {
        let p = &self.props;
        for i in 0..p.len() {
            if v_old[i] != ev.volume[i] {
                u[i] = self
                    .eos_of(i)
                    .isentrope(p.rest_volume[i], v_old[i], ev.volume[i], u[i]);
            }
        }
    }
}
