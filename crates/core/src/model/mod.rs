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
//!
//! # Parallel, deterministic passes
//!
//! The pair passes ([`Model::volumes`], [`Model::forces`]) run over *slots*, the neighbour
//! search's cell order ([`crate::neighbours`]): their inputs are first gathered into
//! slot-ordered copies (position packed with radius; pressure times rest volume), the pair
//! loop streams over those, and its per-slot outputs are gathered back into particle order.
//! When the particles are numbered as their slots ([`Model::relabel`], which the symplectic
//! run loop does), the outputs go straight into the particle arrays, and
//! [`Model::drift_volumes`] packs the positions in the drift's own pass.
//! Each particle's sum runs over its own candidate list, in a fixed order, on one thread, so
//! the result is bitwise the same for any number of threads and, since the slot order
//! depends on the positions only, for any ordering of the scene's particles. The
//! per-particle passes ([`Model::pressures`], [`Model::advance_isentropic`]) run over chunks
//! of particles. Everything runs on the model's own rayon pool ([`Model::set_threads`]) when
//! it has more than one thread and the scene has at least [`PARALLEL_MIN_PARTICLES`]
//! particles, and on the calling thread otherwise.
//!
//! Both pair passes test the walls only for the spheres that were within reach of one at the
//! last list build (`WallCandidates`): the others cannot touch a wall before the next
//! build, so the result is the same.
//!
//! With g = (dΔV/dd)/V0 = 3 d²/(r_i + r_j)³ (the same for both partners) and q = P V0, the
//! pair force on i is `dx * (g * (q_i + q_j) / d)` with dx = c_i - c_j. For j the same
//! expression is evaluated with dx negated, which IEEE arithmetic does exactly, so the two
//! pair forces cancel bitwise and momentum is conserved to the round-off of the per-particle
//! sums.

mod dissipation;
mod eval;
mod force;
mod heat;
mod near;
mod pressure;
mod slots;
#[cfg(test)]
mod tests;
mod volume;
mod walls;

pub use crate::parallel::PARALLEL_MIN_PARTICLES;
pub(crate) use dissipation::apply_dissipation;
pub use eval::{Eval, IsentropeCache};
pub(crate) use pressure::Fault;
pub use walls::wall_reactions;

use crate::contact::Wall;
use crate::eos::MieGruneisen;
use crate::error::{Error, Result};
use crate::material::Dissipation;
use crate::neighbours::{self, NeighbourSearch};
use crate::parallel;
use crate::scene::Scene;
use crate::simd::Simd;
use crate::state::Properties;
use nalgebra::Vector3;
use slots::{uniform_pair, Slots};
use std::sync::Arc;
use walls::WallCandidates;

/// Slots per block of a pair pass's chunk: the vector rows run over a block, then the
/// per-particle work that follows them (volume totals and faults, wall contacts) runs over
/// the same block while its rows' data (≈ 230 B per slot: records, entries, geometry,
/// outputs) are still in the core's cache. Run over a whole chunk instead (one chunk is the
/// whole scene on one thread), that second loop read every array again from DRAM at 10⁶
/// spheres. Blocking changes no value: each slot's sums are its own.
const ROW_BLOCK: usize = 512;

/// Everything constant during a run plus the neighbour search: evaluates the dynamics.
pub struct Model {
    /// Per-particle constants.
    pub props: Properties,
    eos: Vec<MieGruneisen>,
    mu_max: Vec<f64>,
    material_names: Vec<String>,
    walls: Vec<Wall>,
    search: Box<dyn NeighbourSearch>,
    /// Bulk viscosity per material (`None`: conservative).
    dissipation: Vec<Option<Dissipation>>,
    /// P + q, the pressure the dissipative force pass uses.
    total_pressure: Vec<f64>,
    slots: Slots,
    wall_candidates: WallCandidates,
    /// The slots that may touch something before the next filter (`near.rs`).
    near: near::Near,
    /// For a scene of equal spheres: (2r)² and 1/(2r)³, so that the volume pass needs no
    /// division (the same bits as computing them per pair).
    uniform: Option<(f64, f64)>,
    /// The instruction set the pair loops run with (`simd::pair_rows`): speed only, same bits.
    simd: Simd,
    pool: Option<Arc<rayon::ThreadPool>>,
    threads: usize,
    /// Set by [`Model::relabel`].
    renumbered: bool,
    /// The caller renumbers after list builds ([`Model::relabel`] was called: the symplectic
    /// run loop) and [`Model::use_whole_passes`] was not: the near filter may be used.
    near_ok: bool,
    near_off: bool,
    /// The tangential law, for a scene with friction or spin ([`crate::friction`]).
    friction: Option<crate::friction::Friction>,
    /// Periodic boundaries: the search refused the scene's box.
    periodic_refused: bool,
    /// The scene's periodic box (no axes without periodic boundaries).
    periodic: crate::periodic::Periodic,
    // Moving walls.
    /// Each wall's motion (empty: every wall fixed).
    wall_motion: Vec<Option<crate::scene::WallMotion>>,
    /// The walls' points at t = 0.
    wall_points0: Vec<Vector3<f64>>,
    /// Work buffer of [`Model::wall_power`].
    wall_reaction: Vec<Vector3<f64>>,
    /// The pistons (wall index, piston), in wall order.
    pistons: Vec<(usize, crate::scene::Piston)>,
    /// The conductance law, for a scene with heat conduction ([`crate::conduction`]).
    conduction: Option<crate::conduction::Conduction>,
    /// The exchange's work buffers.
    heat_work: crate::conduction::Work,
}

impl Model {
    /// Builds the model of `scene` with the automatic neighbour search
    /// ([`neighbours::auto`]: brute force for small scenes, a cell list otherwise), running on
    /// the calling thread until [`Model::set_threads`] is called.
    pub fn new(scene: &Scene) -> Model {
        Model::with_search(
            scene,
            neighbours::auto_periodic(scene.radii(), *scene.periodic()),
        )
    }

    /// Builds the model of `scene` with a given neighbour search.
    pub fn with_search(scene: &Scene, mut search: Box<dyn NeighbourSearch>) -> Model {
        // Periodic boundaries: a search that cannot take the box is refused by
        // the run (`Model::periodic_refused`).
        let periodic = *scene.periodic();
        let periodic_refused = !periodic.is_none() && !search.set_periodic(periodic);
        let eos: Vec<MieGruneisen> = scene.materials().iter().map(|m| m.eos()).collect();
        Model {
            props: Properties::from_scene(scene),
            mu_max: eos.iter().map(|e| e.mu_max()).collect(),
            eos,
            material_names: scene.materials().iter().map(|m| m.name.clone()).collect(),
            walls: scene.walls().to_vec(),
            search,
            dissipation: scene.materials().iter().map(|m| m.dissipation).collect(),
            total_pressure: Vec::new(),
            slots: Slots::default(),
            wall_candidates: WallCandidates::default(),
            near: near::Near::default(),
            uniform: uniform_pair(scene.radii()),
            simd: Simd::detect(),
            pool: None,
            threads: 1,
            renumbered: false,
            near_ok: false,
            near_off: false,
            friction: None,
            conduction: None,
            heat_work: Default::default(),
            periodic_refused,
            periodic,
            wall_motion: scene.wall_motion.clone(),
            wall_points0: scene.walls().iter().map(|w| w.point).collect(),
            wall_reaction: Vec::new(),
            pistons: crate::scene::pistons_of(&scene.wall_motion)
                .into_iter()
                .map(|(w, p)| (w, p.clone()))
                .collect(),
        }
    }

    /// True when the scene has a periodic box that the model's neighbour search cannot take
    /// (brute force): the run refuses the model.
    pub fn periodic_refused(&self) -> bool {
        self.periodic_refused
    }

    /// Sets the number of threads of the passes: `Some(n)` for n threads, `None` for
    /// `RAYON_NUM_THREADS` if set, else one per logical CPU. The model owns its pool (it does
    /// not use rayon's global one). Results do not depend on the choice. Scenes below
    /// [`PARALLEL_MIN_PARTICLES`] always run on the calling thread and start no pool.
    pub fn set_threads(&mut self, threads: Option<usize>) -> Result<()> {
        if threads == Some(0) {
            return Err(Error::invalid("threads", 0, "must be >= 1"));
        }
        if threads == Some(1) || self.props.len() < PARALLEL_MIN_PARTICLES {
            self.pool = None;
            self.threads = 1;
            return Ok(());
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.unwrap_or(0))
            .thread_name(|k| format!("thermodem-{k}"))
            .build()
            .map_err(|e| Error::invalid("threads", format!("{threads:?}"), e.to_string()))?;
        self.threads = pool.current_num_threads();
        self.pool = (self.threads > 1).then(|| Arc::new(pool));
        Ok(())
    }

    /// Runs the pair rows and the isentrope pass with their copies for any CPU rather than
    /// the AVX2 ones (`simd/`), as `THERMODEM_SIMD=scalar` does for a whole process. The
    /// results are the same bits either way; this is for comparing them.
    pub fn use_scalar_copies(&mut self) {
        self.simd = Simd::SCALAR;
    }

    /// Runs every slot in every pass, as if each were near something (`model/near.rs`). The
    /// results are the same bits either way; this is for comparing them.
    pub fn use_whole_passes(&mut self) {
        self.near_off = true;
    }

    /// The model's thread pool (`None`: the calling thread), for [`parallel::in_pool`] and
    /// [`parallel::map_chunks`].
    pub(crate) fn pool(&self) -> &Option<Arc<rayon::ThreadPool>> {
        &self.pool
    }

    /// The number of threads the passes use (1 until [`Model::set_threads`]).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Whether passes over `n` particles run in parallel ([`parallel::runs_parallel`]).
    #[inline]
    fn parallel(&self, n: usize) -> bool {
        parallel::runs_parallel(&self.pool, n)
    }

    /// The EOS of particle `i`.
    #[inline]
    pub fn eos_of(&self, i: usize) -> &MieGruneisen {
        &self.eos[self.props.material[i] as usize]
    }

    /// The walls.
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }

    /// The largest physical compression mu of particle `i`'s material.
    #[inline]
    pub fn mu_max_of(&self, i: usize) -> f64 {
        self.mu_max[self.props.material[i] as usize]
    }

    /// The name of particle `i`'s material.
    pub fn material_name_of(&self, i: usize) -> &str {
        &self.material_names[self.props.material[i] as usize]
    }

    /// The neighbour search in use.
    pub fn search_name(&self) -> &'static str {
        self.search.name()
    }

    /// The neighbour search itself (its lists, build count, memory).
    pub fn search(&self) -> &dyn NeighbourSearch {
        self.search.as_ref()
    }

    /// Heap memory of the model: per-particle constants, the slot-ordered working copies and
    /// the neighbour search [bytes]. Excludes the state and [`Eval`] buffers, which the run
    /// loop and the stepper own.
    pub fn heap_bytes(&self) -> usize {
        let p = &self.props;
        8 * (p.radius.capacity()
            + p.mass.capacity()
            + p.inv_mass.capacity()
            + p.rest_volume.capacity()
            + p.t0.capacity()
            + p.specific_heat.capacity())
            + 4 * p.material.capacity()
            + self.slots.heap_bytes()
            + self.wall_candidates.heap_bytes()
            + self.near.heap_bytes()
            + self.search.heap_bytes()
    }

    /// Renumbers the particles as the neighbour search's slots when they are not numbered so
    /// already (after a list build): returns the old order, new particle k being old particle
    /// `order[k]`. The caller renumbers its own per-particle arrays (state, evaluation,
    /// stepper buffers) with it. Numbered as slots, the pair passes read and write the
    /// particle arrays in place, without gathers; the pair sums and every per-particle
    /// result keep their bits (the slot order is a function of the positions alone).
    ///
    /// The run loop does this for the symplectic steppers; a caller that drives a model and a
    /// stepper itself does it between steps, renumbering its [`State`](crate::state::State),
    /// [`Eval`] and stepper ([`crate::stepper::Stepper::relabel`]) with the order returned.
    pub fn relabel(&mut self) -> Option<Vec<u32>> {
        self.near_ok = true;
        let order = self.search.relabel_as_slots()?;
        self.props.permute(&order);
        self.renumbered = true;
        Some(order)
    }

    /// Takes the numbering and the neighbour lists of a resumed run (`run::checkpoint`):
    /// particle k is the scene's particle `original[k]`, and the search continues from
    /// `search`, a checked snapshot in that numbering.
    pub(crate) fn resume(
        &mut self,
        original: Option<&[u32]>,
        search: crate::neighbours::SearchSnapshot,
    ) -> std::result::Result<(), String> {
        if let Some(original) = original {
            self.props.permute(original);
            self.renumbered = true;
        }
        self.search.restore(search)?;
        self.near.reset();
        // The slot buffers have the restored lists' length, as after a volume pass: a
        // dissipative symplectic run's first pass is a force pass without cached geometry,
        // whose scalar loop walks the (unused) geometry with the lists.
        self.slots.geom.resize(self.search.lists().list.len(), 0.0);
        Ok(())
    }

    /// Whether the symplectic passes may skip the slots that are not near (`near.rs`): the
    /// run loop's relabelled model of a scene without friction, bulk viscosity, conduction
    /// (whose exchange reads the volume pass's geometry of every entry), moving walls, pistons
    /// or periodic axes, with a search that bounds the displacements.
    fn near_allowed(&self) -> bool {
        let lists = self.search.lists();
        self.near_ok
            && !self.near_off
            && self.friction.is_none()
            && self.conduction.is_none()
            && !self.dissipative()
            && !self.has_moving_walls()
            && !self.has_pistons()
            && lists.offset.is_empty()
            && lists.ghosts.is_empty()
            && self.search.displacement_bound().is_some()
    }

    /// Sets the tangential law ([`crate::friction::Friction::of_scene`]).
    pub fn set_friction(&mut self, friction: Option<crate::friction::Friction>) {
        self.friction = friction;
    }

    /// The volume pass's pair geometry 3 d/(r_i + r_j)³ per neighbour-list entry (0 for a
    /// pair out of contact) when it was computed at `pos` for the current lists, else empty.
    pub fn pair_geometry(&self, pos: &[Vector3<f64>]) -> &[f64] {
        let fresh = self.slots.geom_for == Some((pos.as_ptr() as usize, pos.len()))
            && self.slots.geom.len() == self.search.lists().list.len();
        if fresh {
            &self.slots.geom
        } else {
            &[]
        }
    }

    /// The scene's periodic box.
    pub fn periodic(&self) -> &crate::periodic::Periodic {
        &self.periodic
    }

    /// The tangential law, when the scene has friction or spin.
    pub fn friction(&self) -> Option<&crate::friction::Friction> {
        self.friction.as_ref()
    }

    /// Whether [`Model::relabel`] has renumbered the particles: then they are no longer in
    /// the scene's order, and [`crate::simulate_with`] refuses the model.
    pub fn is_renumbered(&self) -> bool {
        self.renumbered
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
        // Runge–Kutta steppers (which need V') take the viscous force in the right-hand side;
        // the symplectic ones apply it as a separate sub-flow (`Model::dissipate`).
        if with_rate {
            self.dynamics(pos, mom, with_rate, ev);
            // RK4 carries the conducted heat in its right-hand side.
            self.heat_rates(pos, u, ev);
        } else {
            self.forces(pos, mom, with_rate, ev);
        }
        Ok(())
    }
}
