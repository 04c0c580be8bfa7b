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

use crate::contact::{wall_volume_change, Wall};
use crate::eos::{ColdPoint, MieGruneisen};
use crate::error::{Error, Result};
use crate::material::Dissipation;
use crate::neighbours::{self, par, NeighbourSearch};
use crate::scene::Scene;
use crate::simd::isentrope::{self, CachedCold};
use crate::simd::{pair_rows, Simd};
use crate::state::Properties;
use nalgebra::Vector3;
use std::sync::Arc;

/// Scenes with fewer particles run every pass on the calling thread: below this a pass takes
/// a few tens of microseconds and handing it to a pool costs more than it saves.
pub const PARALLEL_MIN_PARTICLES: usize = 2048;

/// Slots per block of a pair pass's chunk: the vector rows run over a block, then the
/// per-particle work that follows them (volume totals and faults, wall contacts) runs over
/// the same block while its rows' data (≈ 230 B per slot: records, entries, geometry,
/// outputs) are still in the core's cache. Run over a whole chunk instead (one chunk is the
/// whole scene on one thread), that second loop read every array again from DRAM at 10⁶
/// spheres. Blocking changes no value: each slot's sums are its own.
const ROW_BLOCK: usize = 512;

/// Results of one evaluation of the right-hand side, reused across steps (no allocation).
#[derive(Debug, Clone, Default)]
pub struct Eval {
    /// Current (contact) volume V [m³].
    pub volume: Vec<f64>,
    /// EOS pressure P [Pa].
    pub pressure: Vec<f64>,
    /// Force p' [N].
    pub force: Vec<Vector3<f64>>,
    /// Volume rate V' [m³/s], from the last force pass that computed rates (`Model::forces`
    /// with `with_rate`: RK4, the event stepper); a pass without rates leaves it as it was,
    /// so in a symplectic run, whose passes have none, it stays at its initial zeros.
    pub volume_rate: Vec<f64>,
    /// Number of contacts (particles and walls) of each particle.
    pub contacts: Vec<u32>,
    /// Number of particles with at least one contact.
    pub particles_in_contact: usize,
    /// Viscous pressure q [Pa] of the optional dissipation (zero when off or in expansion).
    pub viscous: Vec<f64>,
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
            viscous: vec![0.0; n],
        }
    }

    /// Renumbers the particles: new particle k is old particle `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        use crate::neighbours::permuted;
        self.volume = permuted(&self.volume, order);
        self.pressure = permuted(&self.pressure, order);
        self.force = permuted(&self.force, order);
        self.volume_rate = permuted(&self.volume_rate, order);
        self.contacts = permuted(&self.contacts, order);
        self.viscous = permuted(&self.viscous, order);
    }

    /// Heap memory held by the buffers [bytes].
    pub fn heap_bytes(&self) -> usize {
        8 * (self.volume.capacity()
            + self.pressure.capacity()
            + self.volume_rate.capacity()
            + self.viscous.capacity())
            + 24 * self.force.capacity()
            + 4 * self.contacts.capacity()
    }
}

/// Per particle, for [`Model::advance_isentropic_pressures`]: the volume of the last
/// cold-curve evaluation and its result (the next step's start) as [V, mu, P_c, dP_c/dmu],
/// and 1/V0. 40 B per particle, owned by the symplectic steppers.
#[derive(Debug, Clone, Default)]
pub struct IsentropeCache {
    cold: Vec<CachedCold>,
    inv_v0: Vec<f64>,
}

impl IsentropeCache {
    /// Renumbers the particles: new particle k is old particle `order[k]`.
    pub(crate) fn permute(&mut self, order: &[u32]) {
        use crate::neighbours::permuted;
        if self.cold.len() == order.len() {
            self.cold = permuted(&self.cold, order);
            self.inv_v0 = permuted(&self.inv_v0, order);
        }
    }

    /// Heap memory [bytes].
    pub fn heap_bytes(&self) -> usize {
        32 * self.cold.capacity() + 8 * self.inv_v0.capacity()
    }
}

/// Slot-ordered working copies for the pair passes (see the module docs).
#[derive(Debug, Default)]
struct Slots {
    /// (x, y, z, r) per slot.
    xr: Vec<[f64; 4]>,
    /// Rest volume per slot (refreshed on each list rebuild).
    v0: Vec<f64>,
    /// Pressure × rest volume per slot, for the force pass.
    q: Vec<f64>,
    /// Velocity per slot (only for passes that compute volume rates).
    vel: Vec<Vector3<f64>>,
    /// Per-slot outputs.
    volume: Vec<f64>,
    contacts: Vec<u32>,
    force: Vec<Vector3<f64>>,
    rate: Vec<f64>,
    /// Per list entry: 3 d/(r_i + r_j)³, the pair's (dΔV/dd)/(V0 d), or 0 when the pair is
    /// not in contact; written by the volume pass, read by the force pass.
    geom: Vec<f64>,
    /// The positions (address, length) `xr` and `geom` were computed from.
    geom_for: Option<(usize, usize)>,
}

impl Slots {
    fn heap_bytes(&self) -> usize {
        8 * self.geom.capacity()
            + 32 * self.xr.capacity()
            + 8 * (self.v0.capacity()
                + self.q.capacity()
                + self.volume.capacity()
                + self.rate.capacity())
            + 24 * (self.vel.capacity() + self.force.capacity())
            + 4 * self.contacts.capacity()
    }
}

/// The slots that may touch a wall before the next list build, and which walls
/// (`docs/PERFORMANCE.md` §Design, "Walls near the spheres"). While the lists are current,
/// every particle is within the search's displacement bound δ of where it was at the build
/// (half the cell list's skin), and a wall's distance h changes by no more than the particle
/// moves, so slot k can touch wall w (h < r_k) only if h_w < r_k + δ at the build. The
/// passes run the wall test for those alone: for any other it finds no contact and adds
/// nothing, so skipping it changes no value. In a bed in a box only the outer layer is a
/// candidate (4.9 % of the spheres at 10⁶).
#[derive(Debug, Default)]
struct WallCandidates {
    /// Candidate slots, increasing.
    slots: Vec<u32>,
    /// Per candidate slot, bit w set when wall w is a candidate.
    walls: Vec<u64>,
    /// The search's build these were found for; `None` when every slot tests every wall (a
    /// search without a displacement bound, more walls than bits, or not yet found).
    build: Option<u64>,
}

/// Whether a sphere of radius `r` whose centre was at `x_build` may touch `wall` once it
/// has moved up to `bound` from there: h < r + bound at the build, with margins for rounding.
/// The computed h = (x − p)·n is off by a few ulps of Σ |x_i − p_i| |n_i| (which grows with
/// the distance from the wall's point along a tilted wall), at the build and again when the
/// passes test the contact; the displacement test by a few ulps of `bound`. 64 ε of the first
/// and 1e-9 of r + bound cover both many times over. A NaN position may touch every wall.
fn may_touch(wall: &Wall, x_build: &Vector3<f64>, r: f64, bound: f64) -> bool {
    let scale = (x_build - wall.point).abs().dot(&wall.normal.abs());
    let reach = (r + bound) * (1.0 + 1e-9) + 64.0 * f64::EPSILON * (scale + r + bound);
    let h = wall.distance(x_build);
    h < reach || h.is_nan()
}

/// Every wall, as a mask (for up to 64 walls).
const ALL_WALLS: u64 = u64::MAX;

impl WallCandidates {
    /// Finds the candidates for the search's current lists, from the positions it built them
    /// at, or marks every slot as one. `radius` is in the model's numbering.
    fn find(&mut self, walls: &[Wall], search: &dyn NeighbourSearch, radius: &[f64]) {
        self.slots.clear();
        self.walls.clear();
        self.build = None;
        let (Some(bound), Some(x_build)) = (search.displacement_bound(), search.built_at()) else {
            return;
        };
        let order = &search.lists().order;
        if walls.len() > 64 || !bound.is_finite() || x_build.len() != order.len() {
            return;
        }
        for (k, &i) in order.iter().enumerate() {
            let (x, r) = (&x_build[i as usize], radius[i as usize]);
            let mask = walls.iter().enumerate().fold(0u64, |m, (w, wall)| {
                if may_touch(wall, x, r, bound) {
                    m | 1 << w
                } else {
                    m
                }
            });
            if mask != 0 {
                self.slots.push(k as u32);
                self.walls.push(mask);
            }
        }
        self.build = Some(search.builds());
    }

    /// Whether the candidates were found for the search's current lists.
    fn current(&self, search: &dyn NeighbourSearch) -> bool {
        self.build == Some(search.builds())
    }

    /// A cursor over the candidates from slot `o` on.
    fn cursor_at(&self, o: usize) -> WallCursor<'_> {
        let all = self.build.is_none();
        WallCursor {
            all,
            next: if all {
                o
            } else {
                self.slots.partition_point(|&k| (k as usize) < o)
            },
            c: self,
        }
    }

    fn heap_bytes(&self) -> usize {
        4 * self.slots.capacity() + 8 * self.walls.capacity()
    }
}

/// Walks the candidates of [`WallCandidates`] in increasing slot order.
struct WallCursor<'a> {
    /// Every slot is a candidate for every wall.
    all: bool,
    /// The next candidate's index in `c` (with `all`: the next slot).
    next: usize,
    c: &'a WallCandidates,
}

impl WallCursor<'_> {
    /// The walls slot `k` must test; slots must be asked for in increasing order.
    #[inline]
    fn walls_of(&mut self, k: usize) -> u64 {
        if self.all {
            return ALL_WALLS;
        }
        match self.c.slots.get(self.next) {
            Some(&s) if s as usize == k => {
                self.next += 1;
                self.c.walls[self.next - 1]
            }
            _ => 0,
        }
    }

    /// The next candidate slot below `end` and its walls.
    #[inline]
    fn next_below(&mut self, end: usize) -> Option<(usize, u64)> {
        let (k, mask) = if self.all {
            (self.next, ALL_WALLS)
        } else {
            let &k = self.c.slots.get(self.next)?;
            (k as usize, self.c.walls[self.next])
        };
        if k >= end {
            return None;
        }
        self.next += 1;
        Some((k, mask))
    }
}

/// The walls of `mask` ([`ALL_WALLS`]: every wall, however many) that a sphere of radius `r`
/// at `x` touches, with its centre's distance h < r from each, in increasing wall index.
#[inline]
fn walls_touched<'a>(
    walls: &'a [Wall],
    mask: u64,
    x: &'a Vector3<f64>,
    r: f64,
) -> impl Iterator<Item = (&'a Wall, f64)> + 'a {
    walls
        .iter()
        .enumerate()
        .filter(move |&(w, _)| mask == ALL_WALLS || (w < 64 && (mask >> w) & 1 != 0))
        .map(move |(_, wall)| (wall, wall.distance(x)))
        .filter(move |&(_, h)| h < r)
}

/// The first failure of a pass, kept by particle index so that parallel runs report the
/// same particle as a sequential one.
#[derive(Debug, Clone, Copy)]
enum Fault {
    NonFiniteVolume(f64),
    Collapse(f64),
    NonFinitePressure(f64),
    EosRange { mu: f64 },
}

/// The fault of the lowest particle index, in the model's numbering: the scene's, or, once
/// [`Model::relabel`] has renumbered the particles (the symplectic run loop), the slot order,
/// which depends on the positions alone. Either way the same particle for any thread count;
/// when several fail in one pass, a relabelled run may name another of them than RK4 does.
fn first_fault(a: Option<(usize, Fault)>, b: Option<(usize, Fault)>) -> Option<(usize, Fault)> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if y.0 < x.0 { y } else { x }),
        (x, None) => x,
        (None, y) => y,
    }
}

/// Runs `f` on `pool` when `par`, else on the calling thread. Called from one of the pool's
/// own threads (inside [`in_pool`]) it runs `f` directly: no hand-off.
fn on_pool<R: Send>(
    pool: &Option<Arc<rayon::ThreadPool>>,
    par: bool,
    f: impl FnOnce() -> R + Send,
) -> R {
    match pool {
        Some(p) if par => p.install(f),
        _ => f(),
    }
}

/// Runs `f` on one of `pool`'s threads (on the calling thread without a pool), waiting for it.
///
/// Every pass hands its work to the pool with [`rayon::ThreadPool::install`] when called from
/// outside it: the calling thread sleeps and a pool thread wakes, twice per pass. On the
/// development VM a wake-up costs ~25 μs to the waker and 50–100 μs before the sleeper runs,
/// and a velocity-Verlet step has five passes, so for a 32 000-sphere bed (1.6 ms a step on
/// two threads) the hand-offs were a quarter of the step. The run loop therefore runs whole
/// batches of steps through this, and the passes inside find themselves on the pool already.
///
/// Inside a batch the other pool threads do not go to sleep between passes: rayon parks a
/// thread that found no work for ~30 μs, and waking it again costs the stepping thread a
/// system call and the pass the sleeper's 50–100 μs wake-up, at each of a step's dozen
/// parallel passes (7.5 % of a two-thread run of the 32 000-sphere bed went to
/// `try_to_wake_up` and the scheduler). So each other thread runs a task that keeps taking
/// work (`rayon::yield_now`) until the batch ends: it spins for at most a batch (~20 ms), on
/// a pool that exists only for scenes large enough to use it (`Model::set_threads`), and
/// only when its threads and those of the process's other running batches fit on the cores.
pub(crate) fn in_pool<R: Send>(
    pool: &Option<Arc<rayon::ThreadPool>>,
    f: impl FnOnce() -> R + Send,
) -> R {
    let Some(p) = pool else {
        return f();
    };
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    // Spinning threads would take cores from stepping threads if there are more threads than
    // cores: a CPU quota, `threads` set above the CPU count, or several runs at once (threads
    // of a Python sweep). So a batch spins only if its pool's threads, with those of every
    // other batch running in the process, fit on the cores.
    static IN_BATCHES: AtomicUsize = AtomicUsize::new(0);
    struct Leave(usize);
    impl Drop for Leave {
        fn drop(&mut self) {
            IN_BATCHES.fetch_sub(self.0, Ordering::Relaxed);
        }
    }
    // Once per process: on Linux the answer reads the cgroup's CPU quota from files, which
    // is no work for every batch.
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    let cores = *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |c| c.get()));
    let threads = p.current_num_threads();
    let others = IN_BATCHES.fetch_add(threads, Ordering::Relaxed);
    let _leave = Leave(threads);
    if threads < 2 || others + threads > cores {
        return p.install(f);
    }
    p.install(|| {
        /// Ends the spinning however `f` ends (a panic included), so the scope can close.
        struct Done<'a>(&'a AtomicBool);
        impl Drop for Done<'_> {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Release);
            }
        }
        let done = AtomicBool::new(false);
        let stepping = rayon::current_thread_index();
        rayon::scope(|s| {
            for _ in 1..rayon::current_num_threads() {
                s.spawn(|_| {
                    // The stepping thread may pick a spinner off its own queue while it
                    // waits in a pass: it must not spin there (nobody would end the batch).
                    if rayon::current_thread_index() == stepping {
                        return;
                    }
                    while !done.load(Ordering::Acquire) {
                        if rayon::yield_now() != Some(rayon::Yield::Executed) {
                            std::hint::spin_loop();
                        }
                    }
                });
            }
            let _done = Done(&done);
            f()
        })
    })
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
    /// Bulk viscosity per material (`None`: conservative).
    dissipation: Vec<Option<Dissipation>>,
    /// P + q, the pressure the dissipative force pass uses.
    total_pressure: Vec<f64>,
    slots: Slots,
    wall_candidates: WallCandidates,
    /// For a scene of equal spheres: (2r)² and 1/(2r)³, so that the volume pass needs no
    /// division (the same bits as computing them per pair).
    uniform: Option<(f64, f64)>,
    /// The instruction set the pair loops run with (`simd::pair_rows`): speed only, same bits.
    simd: Simd,
    pool: Option<Arc<rayon::ThreadPool>>,
    threads: usize,
    /// Set by [`Model::relabel`].
    renumbered: bool,
}

impl Model {
    /// Builds the model of `scene` with the automatic neighbour search
    /// ([`neighbours::auto`]: brute force for small scenes, a cell list otherwise), running on
    /// the calling thread until [`Model::set_threads`] is called.
    pub fn new(scene: &Scene) -> Model {
        Model::with_search(scene, neighbours::auto(scene.radii()))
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
            dissipation: scene.materials().iter().map(|m| m.dissipation).collect(),
            total_pressure: Vec::new(),
            slots: Slots::default(),
            wall_candidates: WallCandidates::default(),
            uniform: uniform_pair(scene.radii()),
            simd: Simd::detect(),
            pool: None,
            threads: 1,
            renumbered: false,
        }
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

    /// The model's thread pool (`None`: the calling thread), for [`in_pool`].
    pub(crate) fn pool(&self) -> Option<Arc<rayon::ThreadPool>> {
        self.pool.clone()
    }

    /// The number of threads the passes use (1 until [`Model::set_threads`]).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Whether passes over `n` particles run in parallel.
    #[inline]
    fn parallel(&self, n: usize) -> bool {
        self.pool.is_some() && n >= PARALLEL_MIN_PARTICLES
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
        let order = self.search.relabel_as_slots()?;
        self.props.permute(&order);
        self.renumbered = true;
        Some(order)
    }

    /// Whether [`Model::relabel`] has renumbered the particles: then they are no longer in
    /// the scene's order, and [`crate::simulate_with`] refuses the model.
    pub fn is_renumbered(&self) -> bool {
        self.renumbered
    }

    /// Pass 1: contact volumes V_i = V0_i + Σ ΔV_i at positions `pos`.
    pub fn volumes(&mut self, pos: &[Vector3<f64>], time: f64, ev: &mut Eval) -> Result<()> {
        self.volume_pass(pos, None, time, ev)
    }

    /// The symplectic steppers' kick, drift and volume pass: [`Model::kick_drift`] then
    /// [`Model::volumes`] at the new positions, with the same results. When the particles
    /// are numbered as slots ([`Model::relabel`]) and the search measures displacements
    /// ([`NeighbourSearch::built_at`]), the drift's sweep also packs the positions for the
    /// pair loop and measures how far they moved since the list build: two passes over the
    /// positions fewer (`docs/PERFORMANCE.md` §Scaling).
    #[allow(clippy::too_many_arguments)]
    pub fn drift_volumes(
        &mut self,
        pos: &mut [Vector3<f64>],
        mom: &mut [Vector3<f64>],
        force: &[Vector3<f64>],
        h_kick: f64,
        h_drift: f64,
        time: f64,
        ev: &mut Eval,
    ) -> Result<()> {
        let n = self.props.len();
        let fused = self.search.lists().identity
            && self.search.lists().len() == n
            && self.search.built_at().is_some_and(|x| x.len() == n)
            && pos.len() == n
            && mom.len() == n
            && force.len() == n;
        if !fused {
            self.kick_drift(pos, mom, force, h_kick, h_drift);
            return self.volume_pass(pos, None, time, ev);
        }
        let par = self.parallel(n);
        let Model {
            props,
            search,
            slots,
            pool,
            ..
        } = self;
        let (inv_m, radius) = (&props.inv_mass, &props.radius);
        slots.xr.resize(n, [0.0; 4]);
        let built_at = search.built_at().expect("checked above");
        let max_d2 = on_pool(pool, par, || {
            par::chunks3(
                par,
                pos,
                mom,
                &mut slots.xr,
                |o, xs, ps, xr| {
                    // Four running maxima, as the search's own check keeps them.
                    let mut m = [0.0f64; 4];
                    for (j, ((x, p), r)) in xs.iter_mut().zip(ps.iter_mut()).zip(xr).enumerate() {
                        let i = o + j;
                        *p += force[i] * h_kick;
                        *x += *p * (inv_m[i] * h_drift);
                        *r = [x.x, x.y, x.z, radius[i]];
                        m[j % 4] = m[j % 4].max((*x - built_at[i]).norm_squared());
                    }
                    m[0].max(m[1]).max(m[2].max(m[3]))
                },
                || 0.0,
                f64::max,
            )
        });
        self.volume_pass(pos, Some(max_d2), time, ev)
    }

    /// The volume pass at `pos`; `drifted = Some(max_d2)` when [`Model::drift_volumes`] has
    /// packed `pos` into the slot records (numbered as slots) and measured the largest squared
    /// displacement since the list build.
    fn volume_pass(
        &mut self,
        pos: &[Vector3<f64>],
        drifted: Option<f64>,
        time: f64,
        ev: &mut Eval,
    ) -> Result<()> {
        let n = self.props.len();
        let par = self.parallel(n);
        let Model {
            props,
            walls,
            search,
            slots,
            wall_candidates,
            pool,
            uniform,
            simd,
            ..
        } = self;
        let (uniform, simd) = (*uniform, *simd);
        let (in_contact, fault) = on_pool(pool, par, || {
            let rebuilt = match drifted {
                Some(max_d2) => search.update_measured(pos, &props.radius, par, max_d2),
                None => search.update(pos, &props.radius, par),
            };
            let lists = search.lists();
            if rebuilt || slots.v0.len() != n {
                slots.v0.resize(n, 0.0);
                par::gather(par, &mut slots.v0, &props.rest_volume, &lists.order);
            }
            // The drift packed them in slot order, unless a rebuild has changed the order.
            if drifted.is_none() || rebuilt {
                pack_positions(par, &mut slots.xr, pos, &props.radius, &lists.order);
            }
            if !walls.is_empty() && !wall_candidates.current(&**search) {
                wall_candidates.find(walls, &**search, &props.radius);
            }
            let wall_candidates = &*wall_candidates;
            slots.geom.resize(lists.list.len(), 0.0);
            // Particles numbered as slots (`Model::relabel`): the outputs go straight to `ev`.
            let identity = lists.identity && ev.volume.len() == n && ev.contacts.len() == n;
            let (volume_out, contacts_out) = if identity {
                (&mut ev.volume, &mut ev.contacts)
            } else {
                slots.volume.resize(n, 0.0);
                slots.contacts.resize(n, 0);
                (&mut slots.volume, &mut slots.contacts)
            };
            let (xr, v0s, order, start) = (&slots.xr, &slots.v0, &lists.order, &lists.start);
            let result = par::chunks_csr(
                par,
                start,
                volume_out,
                contacts_out,
                &mut slots.geom,
                &|o_chunk, vol_chunk, cnt_chunk, geom_chunk| {
                    // Σ ΔV/V0 = Σ [(d/(r_i + r_j))³ - 1] over each row (`contact.rs`), with
                    // one square root per contact and one division (none for equal spheres).
                    let rows = pair_rows::Rows {
                        start,
                        list: &lists.list,
                        xr,
                    };
                    let mut in_contact = 0usize;
                    let mut fault = None;
                    let e_chunk = start[o_chunk] as usize;
                    let blocks = vol_chunk
                        .chunks_mut(ROW_BLOCK)
                        .zip(cnt_chunk.chunks_mut(ROW_BLOCK));
                    for (b, (vol, cnt)) in blocks.enumerate() {
                        let o = o_chunk + b * ROW_BLOCK;
                        let entries =
                            start[o] as usize - e_chunk..start[o + vol.len()] as usize - e_chunk;
                        pair_rows::volume_rows(
                            simd,
                            rows,
                            o,
                            uniform,
                            vol,
                            cnt,
                            &mut geom_chunk[entries],
                        );
                        let mut near = wall_candidates.cursor_at(o);
                        for (m, (vk, ck)) in vol.iter_mut().zip(cnt.iter_mut()).enumerate() {
                            let k = o + m;
                            let (v0, sum, mut c) = (v0s[k], *vk, *ck);
                            let mut v = v0 + v0 * sum;
                            let mask = if walls.is_empty() {
                                0
                            } else {
                                near.walls_of(k)
                            };
                            if mask != 0 {
                                let [xi, yi, zi, ri] = xr[k];
                                let x = Vector3::new(xi, yi, zi);
                                for (_, h) in walls_touched(walls, mask, &x, ri) {
                                    v += wall_volume_change(v0, ri, h).0;
                                    c += 1;
                                }
                            }
                            if c > 0 {
                                in_contact += 1;
                                let f = if !v.is_finite() {
                                    Some(Fault::NonFiniteVolume(v))
                                } else if v <= 0.0 {
                                    Some(Fault::Collapse(v))
                                } else {
                                    None
                                };
                                if let Some(f) = f {
                                    fault = first_fault(fault, Some((order[k] as usize, f)));
                                }
                            }
                            *vk = v;
                            *ck = c;
                        }
                    }
                    (in_contact, fault)
                },
                &|a, b| (a.0 + b.0, first_fault(a.1, b.1)),
            );
            slots.geom_for = Some((pos.as_ptr() as usize, pos.len()));
            if !identity {
                par::gather2(
                    par,
                    &mut ev.volume,
                    &slots.volume,
                    &mut ev.contacts,
                    &slots.contacts,
                    &lists.slot,
                );
            }
            result
        });
        ev.particles_in_contact = in_contact;
        match fault {
            None => Ok(()),
            Some((particle, Fault::Collapse(volume))) => Err(Error::VolumeCollapse {
                particle,
                time,
                volume,
            }),
            Some((particle, f)) => Err(Error::NonFinite {
                particle,
                time,
                quantity: "volume",
                value: match f {
                    Fault::NonFiniteVolume(v) => v,
                    _ => f64::NAN,
                },
            }),
        }
    }

    /// Pass 2: EOS pressures from the volumes in `ev` and internal energies `u`.
    /// Particles out of contact sit at mu = 0, where P = γ0 U/V0 and the cold curve is skipped.
    pub fn pressures(&self, u: &[f64], time: f64, ev: &mut Eval) -> Result<()> {
        let p = &self.props;
        let par = self.parallel(p.len());
        let (eos, mu_max) = (&self.eos, &self.mu_max);
        let Eval {
            volume,
            pressure,
            contacts,
            ..
        } = ev;
        let (volume, contacts) = (&*volume, &*contacts);
        let fault = on_pool(&self.pool, par, || {
            par::chunks1(
                par,
                pressure,
                |o, chunk| {
                    for (m, out) in chunk.iter_mut().enumerate() {
                        let i = o + m;
                        let mat = p.material[i] as usize;
                        // U (1/V0), as the fused pass (with its cached 1/V0) computes it.
                        let e = u[i] * (1.0 / p.rest_volume[i]);
                        let pr = if contacts[i] == 0 {
                            eos[mat].gamma0 * e
                        } else {
                            let mu = p.rest_volume[i] / volume[i] - 1.0;
                            if mu > mu_max[mat] {
                                return Some((i, Fault::EosRange { mu }));
                            }
                            eos[mat].pressure(mu, e)
                        };
                        if !pr.is_finite() {
                            return Some((i, Fault::NonFinitePressure(pr)));
                        }
                        *out = pr;
                    }
                    None
                },
                || None,
                first_fault,
            )
        });
        self.pressure_fault(fault, time, ev)
    }

    /// The error of a pressure pass's first fault.
    fn pressure_fault(&self, fault: Option<(usize, Fault)>, time: f64, ev: &Eval) -> Result<()> {
        let p = &self.props;
        match fault {
            None => Ok(()),
            Some((i, Fault::EosRange { mu })) => {
                let m = p.material[i] as usize;
                Err(Error::EosRange {
                    particle: i,
                    time,
                    density: p.mass[i] / ev.volume[i],
                    mu,
                    mu_max: self.mu_max[m],
                    material: self.material_names[m].clone(),
                })
            }
            Some((particle, f)) => Err(Error::NonFinite {
                particle,
                time,
                quantity: "pressure",
                value: match f {
                    Fault::NonFinitePressure(v) => v,
                    _ => f64::NAN,
                },
            }),
        }
    }

    /// The symplectic steppers' pass after a drift: each particle's U moved along its
    /// isentrope from `v_old` to the volume in `ev`, then its pressure there — the same
    /// pressures, bit for bit, as [`Model::advance_isentropic`] followed by
    /// [`Model::pressures`] give from the same U, but with one cold-curve evaluation per
    /// particle instead of three: the one at the new volume is the isentrope's end, gives
    /// the pressure, and is kept as the next step's start
    /// ([`MieGruneisen::isentrope_between`]) in `cache`, which belongs to the stepper (a
    /// fresh one is filled on first use; one that does not match is only slower). Errors as
    /// [`Model::pressures`].
    pub fn advance_isentropic_pressures(
        &mut self,
        v_old: &[f64],
        cache: &mut IsentropeCache,
        u: &mut [f64],
        time: f64,
        ev: &mut Eval,
    ) -> Result<()> {
        self.isentrope_pass(v_old, cache, u, time, ev, false)
    }

    /// The symplectic steppers' isentrope step, pressures and forces after a drift:
    /// [`Model::advance_isentropic_pressures`] then [`Model::forces`] without rates, with the
    /// same results. When the particles are numbered as slots and the pair geometry of `pos`
    /// is cached (a volume pass at `pos` came last), the isentrope pass also writes q = P V0
    /// into the packed records, so the force pass makes no pass of its own for them.
    #[allow(clippy::too_many_arguments)]
    pub fn isentrope_forces(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &[Vector3<f64>],
        v_old: &[f64],
        cache: &mut IsentropeCache,
        u: &mut [f64],
        time: f64,
        ev: &mut Eval,
    ) -> Result<()> {
        let n = self.props.len();
        let lists = self.search.lists();
        let q_in_records = lists.identity
            && lists.len() == n
            && self.slots.geom_for == Some((pos.as_ptr() as usize, pos.len()))
            && self.slots.geom.len() == lists.list.len()
            && self.slots.xr.len() == n
            && self.slots.v0.len() == n
            && ev.force.len() == n;
        self.isentrope_pass(v_old, cache, u, time, ev, q_in_records)?;
        self.force_pass(pos, mom, false, q_in_records, ev);
        Ok(())
    }

    /// [`Model::advance_isentropic_pressures`]; with `q_in_records` (particles numbered as
    /// slots) also q = P V0 into the fourth lane of each packed record.
    fn isentrope_pass(
        &mut self,
        v_old: &[f64],
        cache: &mut IsentropeCache,
        u: &mut [f64],
        time: f64,
        ev: &mut Eval,
        q_in_records: bool,
    ) -> Result<()> {
        let n = self.props.len();
        let par = self.parallel(n);
        if cache.cold.len() != n {
            cache.cold = vec![[f64::NAN; 4]; n];
            cache.inv_v0 = self.props.rest_volume.iter().map(|v0| 1.0 / v0).collect();
        }
        let IsentropeCache { cold, inv_v0 } = cache;
        let inv_v0 = &*inv_v0;
        let Model {
            props: p,
            eos,
            mu_max,
            pool,
            simd,
            slots,
            ..
        } = self;
        let simd = *simd;
        let Eval {
            volume,
            pressure,
            contacts,
            ..
        } = ev;
        let (volume, contacts) = (&*volume, &*contacts);
        // The records' slice (empty when q is not written there).
        let v0s = &slots.v0;
        let records = if q_in_records {
            &mut slots.xr[..]
        } else {
            &mut []
        };
        // One particle: the isentrope step from the cached cold curve (when it is at the old
        // volume) and the pressure at the new volume, or the fault.
        let particle = |i: usize, ui: &mut f64, out: &mut f64, cached: &mut CachedCold| {
            let mat = p.material[i] as usize;
            let eos = &eos[mat];
            let (v0, va, vb) = (p.rest_volume[i], v_old[i], volume[i]);
            let pr = if contacts[i] == 0 && va == vb {
                eos.gamma0 * (*ui * inv_v0[i])
            } else {
                let b = eos.cold_point(v0, vb);
                if contacts[i] > 0 && b.mu > mu_max[mat] {
                    return Some((i, Fault::EosRange { mu: b.mu }));
                }
                if va != vb {
                    let [cv, mu, pc, dpc] = *cached;
                    let a = if cv == va {
                        ColdPoint { mu, pc, dpc }
                    } else {
                        eos.cold_point(v0, va)
                    };
                    *ui = eos.isentrope_between_inv(v0, inv_v0[i], va, vb, *ui, &a, &b);
                }
                *cached = [vb, b.mu, b.pc, b.dpc];
                let e = *ui * inv_v0[i];
                if contacts[i] == 0 {
                    eos.gamma0 * e
                } else {
                    b.pc + eos.gruneisen(b.mu) * e
                }
            };
            if !pr.is_finite() {
                return Some((i, Fault::NonFinitePressure(pr)));
            }
            *out = pr;
            None
        };
        // Four consecutive values, in place (a copy would be stored as scalars and loaded as
        // one vector: a store-forwarding stall per block).
        fn four(x: &[f64], i: usize) -> &[f64; 4] {
            x[i..i + 4].try_into().expect("four")
        }
        let chunk_particles = |o: usize,
                               us: &mut [f64],
                               prs: &mut [f64],
                               cache: &mut [CachedCold]|
         -> Option<(usize, Fault)> {
            let mut m = 0;
            while m < us.len() {
                let i = o + m;
                // Four particles of one material, all in contact: try them as one
                // block (`simd::isentrope`), which declines anything uncommon.
                if m + 4 <= us.len()
                    && p.material[i..i + 4].iter().all(|&k| k == p.material[i])
                    && contacts[i..i + 4].iter().all(|&c| c > 0)
                {
                    let mat = p.material[i] as usize;
                    let block = isentrope::Block {
                        eos: &eos[mat],
                        mu_max: mu_max[mat],
                        v0: four(&p.rest_volume, i),
                        inv_v0: four(inv_v0, i),
                        va: four(v_old, i),
                        vb: four(volume, i),
                    };
                    let u4 = (&mut us[m..m + 4]).try_into().expect("four");
                    let p4 = (&mut prs[m..m + 4]).try_into().expect("four");
                    let c4 = (&mut cache[m..m + 4]).try_into().expect("four");
                    if isentrope::block(simd, &block, u4, p4, c4) {
                        m += 4;
                        continue;
                    }
                }
                if let Some(f) = particle(i, &mut us[m], &mut prs[m], &mut cache[m]) {
                    return Some(f);
                }
                m += 1;
            }
            None
        };
        // One chunk: the particles, then q = P V0 into their records while the pressures are
        // in cache (the force pass's q, the same bits).
        let chunk = |o: usize,
                     us: &mut [f64],
                     prs: &mut [f64],
                     cache: &mut [CachedCold],
                     records: &mut [[f64; 4]]|
         -> Option<(usize, Fault)> {
            let fault = chunk_particles(o, us, prs, cache);
            if fault.is_none() {
                for (m, x) in records.iter_mut().enumerate() {
                    x[3] = prs[m] * v0s[o + m];
                }
            }
            fault
        };
        let fault = on_pool(pool, par, || {
            if q_in_records {
                par::chunks4(par, u, pressure, cold, records, chunk, || None, first_fault)
            } else {
                par::chunks3(
                    par,
                    u,
                    pressure,
                    cold,
                    |o, us, prs, cache| chunk(o, us, prs, cache, &mut []),
                    || None,
                    first_fault,
                )
            }
        });
        self.pressure_fault(fault, time, ev)
    }

    /// `f` over the chunks `0..chunk`, `chunk..2 chunk`, … of `0..n` (at least one, possibly
    /// empty), in parallel on the model's pool for large scenes; the results in chunk order.
    /// The chunks do not depend on the thread count, so neither does anything reduced from
    /// them in that order.
    pub(crate) fn map_chunks<R: Send>(
        &self,
        n: usize,
        chunk: usize,
        f: impl Fn(std::ops::Range<usize>) -> R + Sync + Send,
    ) -> Vec<R> {
        use rayon::prelude::*;
        let k = n.div_ceil(chunk).max(1);
        let range = |c: usize| c * chunk..((c + 1) * chunk).min(n);
        if k == 1 || !self.parallel(n) {
            return (0..k).map(|c| f(range(c))).collect();
        }
        on_pool(&self.pool, true, || {
            (0..k).into_par_iter().map(|c| f(range(c))).collect()
        })
    }

    /// The symplectic steppers' kick and drift in one sweep: p ← p + F h_kick, then
    /// c ← c + p h_drift/m (in parallel for large scenes; each particle on its own).
    pub fn kick_drift(
        &self,
        pos: &mut [Vector3<f64>],
        mom: &mut [Vector3<f64>],
        force: &[Vector3<f64>],
        h_kick: f64,
        h_drift: f64,
    ) {
        let par = self.parallel(pos.len());
        let inv_m = &self.props.inv_mass;
        on_pool(&self.pool, par, || {
            par::chunks2(
                par,
                pos,
                mom,
                |o, xs, ps| {
                    for (m, (x, p)) in xs.iter_mut().zip(ps.iter_mut()).enumerate() {
                        *p += force[o + m] * h_kick;
                        *x += *p * (inv_m[o + m] * h_drift);
                    }
                },
                || (),
                |_, _| (),
            )
        });
    }

    /// The kick p ← p + F h (in parallel for large scenes).
    pub fn kick(&self, mom: &mut [Vector3<f64>], force: &[Vector3<f64>], h: f64) {
        let par = self.parallel(mom.len());
        on_pool(&self.pool, par, || {
            par::chunks1(
                par,
                mom,
                |o, ps| {
                    for (m, p) in ps.iter_mut().enumerate() {
                        *p += force[o + m] * h;
                    }
                },
                || (),
                |_, _| (),
            )
        });
    }

    /// Pass 3: forces and, when `with_rate`, the volume rates V' for momenta `mom`.
    ///
    /// `ev` must hold the volumes, contacts and pressures at `pos`, so `pos` are the positions
    /// of the last [`Model::volumes`] call; when they are that very slice, the pair geometry
    /// computed there (packed positions, 3 d/(r_i + r_j)³ per pair) is reused rather than
    /// recomputed: no square root or division here.
    ///
    /// Non-conservative forces (paper eq. 5's f(t)) enter here as an extra pressure that acts
    /// only in compression; see the dissipation issue. The conservative model has none.
    pub fn forces(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &[Vector3<f64>],
        with_rate: bool,
        ev: &mut Eval,
    ) {
        self.force_pass(pos, mom, with_rate, false, ev)
    }

    /// [`Model::forces`]; `q_in_records` when the isentrope pass has written q = P V0 into
    /// the packed records already ([`Model::isentrope_forces`]).
    fn force_pass(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &[Vector3<f64>],
        with_rate: bool,
        q_in_records: bool,
        ev: &mut Eval,
    ) {
        let n = self.props.len();
        let par = self.parallel(n);
        let Model {
            props,
            walls,
            search,
            slots,
            wall_candidates,
            pool,
            simd,
            ..
        } = self;
        let simd = *simd;
        // Candidates found for other lists than the current ones would be wrong: then every
        // slot tests every wall.
        let every_slot = WallCandidates::default();
        let wall_candidates = if wall_candidates.current(&**search) {
            &*wall_candidates
        } else {
            &every_slot
        };
        on_pool(pool, par, || {
            let lists = search.lists();
            let order = &lists.order;
            if slots.v0.len() != n {
                slots.v0.resize(n, 0.0);
                par::gather(par, &mut slots.v0, &props.rest_volume, order);
            }
            let cached = slots.geom_for == Some((pos.as_ptr() as usize, pos.len()))
                && slots.geom.len() == lists.list.len();
            if !cached {
                pack_positions(par, &mut slots.xr, pos, &props.radius, order);
            }
            // q = P V0 per slot. The symplectic steppers' force rows read it from the fourth
            // lane of the packed positions (`pair_rows::force_rows`), where the radius was:
            // every volume pass packs the radii again.
            let symplectic = cached && !with_rate;
            let (pr, v0s) = (&ev.pressure, &slots.v0);
            if symplectic {
                // With `q_in_records` the isentrope pass wrote them, from these pressures.
                if !q_in_records {
                    par::chunks1(
                        par,
                        &mut slots.xr,
                        |o, chunk| {
                            for (m, x) in chunk.iter_mut().enumerate() {
                                x[3] = pr[order[o + m] as usize] * v0s[o + m];
                            }
                        },
                        || (),
                        |_, _| (),
                    );
                }
            } else {
                slots.q.resize(n, 0.0);
                par::chunks1(
                    par,
                    &mut slots.q,
                    |o, chunk| {
                        for (m, q) in chunk.iter_mut().enumerate() {
                            *q = pr[order[o + m] as usize] * v0s[o + m];
                        }
                    },
                    || (),
                    |_, _| (),
                );
            }
            // Particles numbered as slots (`Model::relabel`): the pass reads the counts from
            // `ev` and writes the forces (and rates) there, without gathers.
            let identity = lists.identity && ev.force.len() == n;
            if !cached && !identity {
                // With the geometry cached, `slots.contacts` holds this evaluation's counts
                // already: the volume pass wrote them (and `ev.contacts` from them).
                slots.contacts.resize(n, 0);
                par::gather(par, &mut slots.contacts, &ev.contacts, order);
            }
            if with_rate {
                slots.vel.resize(n, Vector3::zeros());
                let inv_mass = &props.inv_mass;
                par::chunks1(
                    par,
                    &mut slots.vel,
                    |o, chunk| {
                        for (m, v) in chunk.iter_mut().enumerate() {
                            let i = order[o + m] as usize;
                            *v = mom[i] * inv_mass[i];
                        }
                    },
                    || (),
                    |_, _| (),
                );
            }
            let Eval {
                force: ev_force,
                volume_rate: ev_rate,
                contacts: ev_contacts,
                ..
            } = ev;
            let (force_out, cnt) = if identity {
                (&mut *ev_force, &*ev_contacts)
            } else {
                slots.force.resize(n, Vector3::zeros());
                (&mut slots.force, &slots.contacts)
            };
            // Without `with_rate` the rates are not kept (`Eval::volume_rate`).
            let rate_out = if identity && with_rate {
                &mut *ev_rate
            } else {
                slots.rate.resize(n, 0.0);
                &mut slots.rate
            };
            let (xr, q, v0s, vel, geom) = (&slots.xr, &slots.q, &slots.v0, &slots.vel, &slots.geom);
            let start = &lists.start;
            par::chunks2(
                par,
                force_out,
                rate_out,
                |o_chunk, force_chunk, rate_chunk| {
                    let blocks = force_chunk
                        .chunks_mut(ROW_BLOCK)
                        .zip(rate_chunk.chunks_mut(ROW_BLOCK));
                    for (b, (force, rate)) in blocks.enumerate() {
                        let o = o_chunk + b * ROW_BLOCK;
                        if symplectic {
                            // The symplectic steppers' case: geometry from the volume pass.
                            let list = &lists.list;
                            let rows = pair_rows::Rows { start, list, xr };
                            pair_rows::force_rows(simd, rows, o, geom, cnt, force);
                            // The walls' terms, for the candidates in contact (`rate` is not
                            // read without `with_rate`).
                            if walls.is_empty() {
                                continue;
                            }
                            let mut near = wall_candidates.cursor_at(o);
                            while let Some((k, mask)) = near.next_below(o + force.len()) {
                                if cnt[k] == 0 {
                                    continue;
                                }
                                let [xi, yi, zi, qi] = xr[k];
                                let ri = props.radius[order[k] as usize];
                                let x = Vector3::new(xi, yi, zi);
                                for (w, h) in walls_touched(walls, mask, &x, ri) {
                                    let a = wall_volume_change(1.0, ri, h).1;
                                    force[k - o] += w.normal.into_inner() * (qi * a);
                                }
                            }
                            continue;
                        }
                        let mut near = wall_candidates.cursor_at(o);
                        for (m, (fk, rk)) in force.iter_mut().zip(rate.iter_mut()).enumerate() {
                            let k = o + m;
                            let mut f = Vector3::zeros();
                            let mut r = 0.0;
                            let mask = if walls.is_empty() {
                                0
                            } else {
                                near.walls_of(k)
                            };
                            if cnt[k] > 0 {
                                // The records' fourth lane holds q in the symplectic steppers'
                                // pass (and may still hold it from one in a later pass on the same
                                // positions), so the radius comes from the constants.
                                let [xi, yi, zi, lane3] = xr[k];
                                let ri = props.radius[order[k] as usize];
                                let qi = if symplectic { lane3 } else { q[k] };
                                let vi = if with_rate { vel[k] } else { Vector3::zeros() };
                                let partners = lists.of_slot(k);
                                let es = start[k] as usize;
                                let gs = &geom[es..es + partners.len()];
                                if symplectic {
                                    f = *fk;
                                } else {
                                    for (&l, &g) in partners.iter().zip(gs) {
                                        let l = l as usize;
                                        let [xj, yj, zj, rj] = xr[l];
                                        let dx = Vector3::new(xi - xj, yi - yj, zi - zj);
                                        if cached {
                                            if g != 0.0 {
                                                f += dx * (g * (qi + q[l]));
                                                if with_rate {
                                                    r += v0s[k] * g * dx.dot(&(vi - vel[l]));
                                                }
                                            }
                                            continue;
                                        }
                                        let d2 = dx.x * dx.x + dx.y * dx.y + dx.z * dx.z;
                                        let r_sum = ri + rj;
                                        if d2 < r_sum * r_sum {
                                            // (dΔV/dd)/(V0 d) = 3 d/(r_i + r_j)³: one division, one
                                            // root, and the same bits for i and for j.
                                            let inv = 1.0 / r_sum;
                                            let c3 = 3.0 * d2.sqrt() * (inv * inv * inv);
                                            f += dx * (c3 * (qi + q[l]));
                                            if with_rate {
                                                r += v0s[k] * c3 * dx.dot(&(vi - vel[l]));
                                            }
                                        }
                                    }
                                }
                                if mask != 0 {
                                    let x = Vector3::new(xi, yi, zi);
                                    for (w, h) in walls_touched(walls, mask, &x, ri) {
                                        let a = wall_volume_change(1.0, ri, h).1;
                                        f += w.normal.into_inner() * (qi * a);
                                        if with_rate {
                                            r += v0s[k] * a * w.normal.dot(&vi);
                                        }
                                    }
                                }
                            }
                            *fk = f;
                            // Without rates `rate` is scratch that nothing reads.
                            if with_rate {
                                *rk = r;
                            }
                        }
                    }
                },
                || (),
                |_, _| (),
            );
            if identity {
                return;
            }
            par::gather(par, ev_force, &slots.force, &lists.slot);
            // Without rates `ev.volume_rate` keeps what it held (it is "only filled when
            // requested"): zeroing it was a pass over 8 B per particle that no reader needs.
            if with_rate {
                par::gather(par, ev_rate, &slots.rate, &lists.slot);
            }
        });
    }

    /// Whether any material has a bulk viscosity.
    pub fn dissipative(&self) -> bool {
        self.dissipation.iter().any(|d| d.is_some())
    }

    /// The bulk viscosity of particle `i`'s material.
    #[inline]
    pub fn dissipation_of(&self, i: usize) -> Option<&Dissipation> {
        self.dissipation[self.props.material[i] as usize].as_ref()
    }

    /// Pass 3 with the optional dissipation (paper eq. 5's non-conservative f(t)): forces from
    /// P + q, where q is the bulk-viscous pressure of each particle in compression
    /// (`docs/MODEL.md` §Dissipation). Conservative scenes go straight to [`Model::forces`];
    /// dissipative ones need the volume rates first, so they run the force pass twice.
    pub fn dynamics(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &[Vector3<f64>],
        with_rate: bool,
        ev: &mut Eval,
    ) {
        if !self.dissipative() {
            self.forces(pos, mom, with_rate, ev);
            return;
        }
        self.forces(pos, mom, true, ev);
        self.viscous_pressures(ev);
        self.total_pressure.clear();
        self.total_pressure
            .extend(ev.pressure.iter().zip(&ev.viscous).map(|(p, q)| p + q));
        std::mem::swap(&mut ev.pressure, &mut self.total_pressure);
        self.forces(pos, mom, true, ev);
        std::mem::swap(&mut ev.pressure, &mut self.total_pressure);
    }

    /// The viscous pressures q of every particle from the volumes, contacts and volume rates
    /// in `ev`, written to `ev.viscous`.
    pub fn viscous_pressures(&self, ev: &mut Eval) {
        let p = &self.props;
        for i in 0..p.len() {
            ev.viscous[i] = match self.dissipation_of(i) {
                Some(d) if ev.contacts[i] > 0 => {
                    let v = ev.volume[i];
                    // Cold-curve sound speed at the current compression.
                    let c = self.eos_of(i).sound_speed(p.rest_volume[i] / v - 1.0, 0.0);
                    d.pressure(p.mass[i] / v, p.radius[i], c, ev.volume_rate[i] / v)
                }
                _ => 0.0,
            };
        }
    }

    /// The dissipative sub-flow D(h) of the symplectic steppers' splitting
    /// D(h/2) ∘ Φ_h ∘ D(h/2) (`docs/MODEL.md` §Dissipation): p ← p + h F_q with F_q the
    /// force of the viscous pressures alone, and the kinetic energy this removes handed to the
    /// particles as heat in proportion to their dissipation rates -q V'. Kinetic plus internal
    /// energy is conserved to round-off by construction. `ev` must hold volumes, pressures and
    /// contacts at `pos`; `scratch` is a work buffer. Returns whether anything dissipated.
    pub fn dissipate(
        &mut self,
        pos: &[Vector3<f64>],
        mom: &mut [Vector3<f64>],
        u: &mut [f64],
        h: f64,
        ev: &mut Eval,
        scratch: &mut Eval,
    ) -> bool {
        if !self.dissipative() || ev.particles_in_contact == 0 {
            ev.viscous.fill(0.0);
            return false;
        }
        scratch.volume.clone_from(&ev.volume);
        scratch.pressure.clone_from(&ev.pressure);
        scratch.contacts.clone_from(&ev.contacts);
        scratch.particles_in_contact = ev.particles_in_contact;
        self.forces(pos, mom, true, scratch);
        self.viscous_pressures(scratch);
        ev.viscous.clone_from(&scratch.viscous);
        let rates = std::mem::take(&mut scratch.volume_rate);
        scratch.pressure.clone_from(&scratch.viscous);
        self.forces(pos, mom, false, scratch);
        let done = apply_dissipation(&self.props, mom, u, h, &scratch.force, &ev.viscous, &rates);
        scratch.volume_rate = rates;
        done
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
        } else {
            self.forces(pos, mom, with_rate, ev);
        }
        Ok(())
    }

    /// Moves each particle's U along its isentrope from the volume `v_old` to `ev.volume`:
    /// the exact potential U_s(V) that the symplectic steppers integrate.
    pub fn advance_isentropic(&self, v_old: &[f64], ev: &Eval, u: &mut [f64]) {
        let p = &self.props;
        let par = self.parallel(p.len());
        let (eos, vol) = (&self.eos, &ev.volume);
        on_pool(&self.pool, par, || {
            par::chunks1(
                par,
                u,
                |o, chunk| {
                    for (m, ui) in chunk.iter_mut().enumerate() {
                        let i = o + m;
                        if v_old[i] != vol[i] {
                            *ui = eos[p.material[i] as usize].isentrope(
                                p.rest_volume[i],
                                v_old[i],
                                vol[i],
                                *ui,
                            );
                        }
                    }
                },
                || (),
                |_, _| (),
            )
        });
    }
}

/// (2r)² and 1/(2r)³ when every radius is `r` (bitwise), else `None`.
fn uniform_pair(radii: &[f64]) -> Option<(f64, f64)> {
    let r = *radii.first()?;
    if radii.iter().any(|&x| x.to_bits() != r.to_bits()) {
        return None;
    }
    let r_sum = r + r;
    let inv = 1.0 / r_sum;
    Some((r_sum * r_sum, inv * inv * inv))
}

/// `xr[k] = (pos, radius)` of the particle in slot k.
fn pack_positions(
    par: bool,
    xr: &mut Vec<[f64; 4]>,
    pos: &[Vector3<f64>],
    radius: &[f64],
    order: &[u32],
) {
    xr.resize(order.len(), [0.0; 4]);
    par::chunks1(
        par,
        xr,
        |o, chunk| {
            for (m, x) in chunk.iter_mut().enumerate() {
                let i = order[o + m] as usize;
                let p = &pos[i];
                *x = [p.x, p.y, p.z, radius[i]];
            }
        },
        || (),
        |_, _| (),
    );
}

/// The energy-conserving update of a dissipative sub-step: p ← p + h F_q, and the change of
/// kinetic energy returned as heat, shared in proportion to each particle's dissipation rate
/// w_i = max(-q_i V'_i, 0). Returns false when nothing dissipates.
pub(crate) fn apply_dissipation(
    props: &Properties,
    mom: &mut [Vector3<f64>],
    u: &mut [f64],
    h: f64,
    f_q: &[Vector3<f64>],
    q: &[f64],
    rate: &[f64],
) -> bool {
    let w_sum: f64 = q.iter().zip(rate).map(|(q, r)| (-q * r).max(0.0)).sum();
    if w_sum <= 0.0 {
        return false;
    }
    let mut dke = 0.0;
    for i in 0..mom.len() {
        if f_q[i] != Vector3::zeros() {
            let p_new = mom[i] + f_q[i] * h;
            dke += 0.5 * (p_new.norm_squared() - mom[i].norm_squared()) * props.inv_mass[i];
            mom[i] = p_new;
        }
    }
    for i in 0..u.len() {
        let w = (-q[i] * rate[i]).max(0.0);
        if w > 0.0 {
            u[i] -= dke * w / w_sum;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenes::FccBed;
    use nalgebra::Unit;

    /// The symplectic steppers' fused kick, drift, packing and displacement check
    /// (`Model::drift_volumes`, which runs once the particles are numbered as slots) gives
    /// the separate `kick_drift` and `volumes` bit for bit: positions, momenta, volumes,
    /// contacts and the rebuild decision; and `Model::isentrope_forces` (q written by the
    /// isentrope pass) gives `advance_isentropic_pressures` and `forces`' U, P and forces, on a stirred bed in a box, at a drift short enough
    /// to keep the lists and at one long enough to rebuild them (and renumber again).
    #[test]
    fn the_fused_passes_give_the_separate_passes_values() {
        let scene = FccBed {
            cells: [6, 5, 4],
            walls: true,
            ..Default::default()
        }
        .build()
        .unwrap();
        let n = scene.len();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let vec_bits = |v: &[Vector3<f64>]| {
            v.iter()
                .flat_map(|x| x.iter().map(|c| c.to_bits()))
                .collect::<Vec<_>>()
        };
        // The bed moves almost rigidly at ~34 m/s, each sphere with its own small deviation:
        // 5 μs moves it 170 μm, past half the skin (100 μm), without crushing any contact
        // (the kick is kept short for that, 0.1 ns).
        for (h, rebuilds) in [(2e-9, false), (5e-6, true)] {
            let mut out = Vec::new();
            for fused in [false, true] {
                let mut model = Model::new(&scene);
                let mut pos = scene.positions().to_vec();
                let mut mom: Vec<_> = (0..n)
                    .map(|i| {
                        let f = i as f64;
                        let own = Vector3::new((f * 0.37).sin(), (f * 0.71).cos(), (f * 1.3).sin());
                        Vector3::new(1e-3, 5e-4, 0.0) + own * 1e-6
                    })
                    .collect();
                let u = vec![0.0; n];
                let mut ev = Eval::new(&model.props);
                model.evaluate(&pos, &mom, &u, 0.0, false, &mut ev).unwrap();
                let order = model
                    .relabel()
                    .expect("an fcc bed is not generated in cell order");
                assert!(model.search().lists().identity);
                let perm = |v: &mut Vec<Vector3<f64>>| *v = neighbours::permuted(v, &order);
                perm(&mut pos);
                perm(&mut mom);
                ev.permute(&order);
                let force = ev.force.clone();
                let v_old = ev.volume.clone();
                let builds = model.search().builds();
                if fused {
                    model
                        .drift_volumes(&mut pos, &mut mom, &force, 1e-10, h, 0.0, &mut ev)
                        .unwrap();
                } else {
                    model.kick_drift(&mut pos, &mut mom, &force, 1e-10, h);
                    model.volumes(&pos, 0.0, &mut ev).unwrap();
                }
                assert_eq!(model.search().builds() > builds, rebuilds, "h = {h:e}");
                // Then the isentrope step, pressures and forces: q written by the isentrope
                // pass into the packed records (`isentrope_forces`), or by the force pass.
                let (mut u, mut cache) = (vec![0.0; n], IsentropeCache::default());
                if fused {
                    model
                        .isentrope_forces(&pos, &mom, &v_old, &mut cache, &mut u, 0.0, &mut ev)
                        .unwrap();
                } else {
                    model
                        .advance_isentropic_pressures(&v_old, &mut cache, &mut u, 0.0, &mut ev)
                        .unwrap();
                    model.forces(&pos, &mom, false, &mut ev);
                }
                assert!(u.iter().any(|&x| x != 0.0) && ev.force.iter().any(|f| f.x != 0.0));
                out.push((
                    bits(&u),
                    bits(&ev.pressure),
                    vec_bits(&ev.force),
                    Vec::new(),
                ));
                out.push((
                    vec_bits(&pos),
                    vec_bits(&mom),
                    bits(&ev.volume),
                    ev.contacts.clone(),
                ));
            }
            assert!(out[..2] == out[2..], "h = {h:e}: the fused passes differ");
        }
    }

    /// A force pass with volume rates after a symplectic one on the same positions (the
    /// dissipative half-step of Verlet) sees the radii, not the q = P V0 the symplectic pass
    /// left in the packed records: a sphere pressed into a wall gets the wall's volume rate
    /// and force of a fresh model.
    #[test]
    fn a_rate_pass_after_a_symplectic_pass_reads_the_radii() {
        let steel = crate::Material {
            dissipation: Some(Dissipation {
                linear: 0.06,
                quadratic: 1.5,
            }),
            ..crate::Material::steel_4340()
        };
        let mut scene = Scene::new();
        // Each sphere 1 μm into the wall below it, moving into it; the pair 2 μm apart.
        for x in [0.0, 2.002e-3] {
            scene
                .add_particle([x, 0.0, 0.999e-3], [0.0, 0.0, -10.0], 1e-3, &steel, 298.15)
                .unwrap();
        }
        scene.add_wall([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
        let pos = scene.positions().to_vec();
        let mom: Vec<_> = scene.velocities().iter().map(|v| v * 1.0).collect();
        let u = vec![0.0; pos.len()];
        let rate_pass = |model: &mut Model, symplectic_first: bool| {
            let mut ev = Eval::new(&model.props);
            model.volumes(&pos, 0.0, &mut ev).unwrap();
            model.pressures(&u, 0.0, &mut ev).unwrap();
            if symplectic_first {
                model.forces(&pos, &mom, false, &mut ev);
            }
            model.forces(&pos, &mom, true, &mut ev);
            (ev.force.clone(), ev.volume_rate.clone())
        };
        let (f_fresh, r_fresh) = rate_pass(&mut Model::new(&scene), false);
        let (f, r) = rate_pass(&mut Model::new(&scene), true);
        assert!(
            r_fresh[0] < 0.0 && f_fresh[0].z > 1e3,
            "{r_fresh:?} {f_fresh:?}"
        );
        assert_eq!(f, f_fresh);
        assert_eq!(r, r_fresh);
    }

    /// A sphere that was just within reach of a wall at the list build (h = r + 0.95 δ, δ the
    /// cell list's half skin) and then moves 0.999 δ towards it, with no rebuild, touches
    /// it: both passes must find the contact. Fails for a displacement bound under-estimated
    /// by 10 % or more (the candidates would leave the sphere out).
    #[test]
    fn a_sphere_that_reaches_a_wall_before_the_next_build_is_found() {
        let (r, skin) = (1e-3, 2e-4);
        let delta = 0.5 * skin;
        let steel = crate::Material::steel_4340();
        let mut scene = Scene::new();
        scene
            .add_particle([0.0, 0.0, r + 0.95 * delta], [0.0; 3], r, &steel, 298.15)
            .unwrap();
        scene
            .add_particle([0.0, 0.0, 20.0 * r], [0.0; 3], r, &steel, 298.15)
            .unwrap();
        scene.add_wall([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]).unwrap();
        let mut model = Model::with_search(&scene, Box::new(neighbours::CellList::new(skin)));
        let mut pos = scene.positions().to_vec();
        let mom = vec![Vector3::zeros(); 2];
        let mut ev = Eval::new(&model.props);
        model.volumes(&pos, 0.0, &mut ev).unwrap();
        assert_eq!(ev.contacts[0], 0);
        let builds = model.search().builds();
        pos[0].z -= 0.999 * delta;
        model.volumes(&pos, 0.0, &mut ev).unwrap();
        assert_eq!(
            model.search().builds(),
            builds,
            "the move must not rebuild the lists"
        );
        assert_eq!(ev.contacts[0], 1, "the wall contact was missed");
        assert!(ev.volume[0] < model.props.rest_volume[0]);
        model.pressures(&[0.0; 2], 0.0, &mut ev).unwrap();
        model.forces(&pos, &mom, false, &mut ev);
        assert!(ev.force[0].z > 0.0, "{:?}", ev.force[0]);
    }

    /// The candidate test's margins hold where the rounding of h is largest: tilted walls,
    /// spheres up to 10⁴ m from the wall's point along it, 10 µm to 1 mm in radius. For each,
    /// the build position is put where the computed h is the smallest value at or above
    /// r + δ (+ 1e-9 relative, the margin alone), and the sphere is moved as far towards the
    /// wall as the displacement test allows; wherever that computed h falls below r (a
    /// contact), `may_touch` must have said so at the build. Such contacts exist (the test
    /// counts them), so a margin relative to r + δ alone fails here.
    #[test]
    fn the_wall_candidate_margin_covers_the_rounding_far_along_tilted_walls() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut contacts = 0;
        for (r, skin, lateral) in [(1e-4, 2e-5, 1e3), (1e-5, 2e-6, 1e2), (1e-3, 2e-4, 1e4)] {
            let bound = 0.5 * skin;
            let reach = (r + bound) * (1.0 + 1e-9);
            for _ in 0..4000 {
                let n = Unit::new_normalize(Vector3::new(1.0 + rnd(), 1.0 + rnd(), rnd()));
                let wall = Wall {
                    point: Vector3::zeros(),
                    normal: n,
                };
                let a = Vector3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
                let t = (a - n.into_inner() * a.dot(&n)).normalize() * lateral;
                let mut xb = t + n.into_inner() * reach;
                for _ in 0..200 {
                    if wall.distance(&xb) < reach {
                        break;
                    }
                    xb -= n.into_inner() * (1e-16 * lateral);
                }
                for _ in 0..400 {
                    if wall.distance(&xb) >= reach {
                        break;
                    }
                    xb += n.into_inner() * (2e-17 * lateral);
                }
                let mut x = xb - n.into_inner() * bound;
                for _ in 0..400 {
                    if (x - xb).norm_squared() <= bound * bound {
                        break;
                    }
                    x += n.into_inner() * (2e-17 * lateral);
                }
                if (x - xb).norm_squared() > bound * bound || wall.distance(&x) >= r {
                    continue;
                }
                contacts += 1;
                assert!(
                    may_touch(&wall, &xb, r, bound),
                    "missed: r {r:e}, x_build {xb:?}, x {x:?}, h {:e}",
                    wall.distance(&x)
                );
            }
        }
        assert!(
            contacts > 10,
            "only {contacts} contacts at the margin's edge"
        );
    }

    /// The symplectic steppers' fused pass gives the same U and pressures, bit for bit, as
    /// the separate isentrope and pressure passes, on a cached and an uncached start, with
    /// particles compressing, expanding and leaving contact.
    #[test]
    fn fused_isentrope_pressure_pass_matches_the_separate_passes() {
        let scene = FccBed {
            cells: [3, 3, 3],
            overlap: 2e-4,
            ..FccBed::default()
        }
        .build()
        .unwrap();
        let mut a = Model::new(&scene);
        let mut b = Model::new(&scene);
        let n = scene.len();
        let mut pos = scene.positions().to_vec();
        let mut u: Vec<f64> = (0..n).map(|i| 1e-6 * (i % 7) as f64).collect();
        let mut ev_a = Eval::new(&a.props);
        let mut ev_b = Eval::new(&b.props);
        a.volumes(&pos, 0.0, &mut ev_a).unwrap();
        b.volumes(&pos, 0.0, &mut ev_b).unwrap();
        let mut u_b = u.clone();
        let mut cache = IsentropeCache::default();
        for step in 0..6 {
            // Move the spheres apart and together by amounts up to 1e-6 r, some out of contact.
            for (i, x) in pos.iter_mut().enumerate() {
                let s = ((i * 7 + step * 3) % 11) as f64 - 5.0;
                x.x += 2e-10 * s * if step % 2 == 0 { 1.0 } else { -0.5 };
                if step == 3 && i % 5 == 0 {
                    x.z += 4e-7; // a jump that leaves the Hermite rule's range (RK4 path)
                }
            }
            let (v_old_a, v_old_b) = (ev_a.volume.clone(), ev_b.volume.clone());
            a.volumes(&pos, 0.0, &mut ev_a).unwrap();
            b.volumes(&pos, 0.0, &mut ev_b).unwrap();
            a.advance_isentropic(&v_old_a, &ev_a, &mut u);
            a.pressures(&u, 0.0, &mut ev_a).unwrap();
            b.advance_isentropic_pressures(&v_old_b, &mut cache, &mut u_b, 0.0, &mut ev_b)
                .unwrap();
            for i in 0..n {
                assert_eq!(u[i].to_bits(), u_b[i].to_bits(), "step {step}, U of {i}");
                assert_eq!(
                    ev_a.pressure[i].to_bits(),
                    ev_b.pressure[i].to_bits(),
                    "step {step}, P of {i}"
                );
            }
        }
        assert!(u.iter().any(|&x| x != 0.0));
    }
}
