//! Ready-made many-particle scenes: a packed bed, an impact into it, Newton's cradle and a
//! granular gas.
//!
//! Each builder is a plain struct of parameters with a `Default` and a `build()` (also the free
//! functions [`fcc_bed`], [`projectile_into_bed`], [`chain`], [`granular_gas`]), returns a
//! validated [`Scene`] with sensible run settings (velocity Verlet, automatic step) and
//! documents what a user sees when running it. All are deterministic: the granular gas takes
//! a seed. SI units throughout; z is "up" where a direction matters.
//!
//! A note that applies to all of them: the model is conservative (no dissipation yet), so the
//! internal energy that contact puts into a sphere is given back when the contact opens — U
//! moves along each sphere's isentrope. Temperatures rise where and while spheres are
//! compressed and fall back when they separate; hot spots are compressed spheres, not
//! permanent scars.

use crate::error::{require_finite, require_positive, Error, Result};
use crate::material::Material;
use crate::scene::{rest_volume, Scene, DEFAULT_TEMPERATURE};
use crate::settings::RunSettings;
use crate::settings::StepperKind;
use nalgebra::Vector3;

/// Linearised contact half-period t_c = π r / (3 c) of a sphere (see [`crate::run::auto_dt`]).
fn contact_time(radius: f64, m: &Material) -> f64 {
    std::f64::consts::PI * radius / (3.0 * m.sound_speed)
}

/// Verlet with the automatic step, a frame every `record_every` steps, until `t_end`.
fn verlet_run(t_end: f64, record_every: u64) -> RunSettings {
    RunSettings {
        stepper: StepperKind::Verlet,
        dt: None,
        t_end,
        record_every,
        ..RunSettings::default()
    }
}

/// Sites of an fcc lattice of `cells` cubic cells with lattice constant `a`, lower corner at
/// `origin`, in lattice order (z slowest, then y, then x, then the 4-site basis): neighbours
/// in space are close in index, which is the locality the cell list would otherwise restore.
fn fcc_sites(cells: [usize; 3], a: f64, origin: Vector3<f64>) -> Vec<Vector3<f64>> {
    let basis = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 0.0, 0.5],
        [0.0, 0.5, 0.5],
    ];
    let mut out = Vec::with_capacity(4 * cells[0] * cells[1] * cells[2]);
    for k in 0..cells[2] {
        for j in 0..cells[1] {
            for i in 0..cells[0] {
                for b in &basis {
                    out.push(
                        origin
                            + a * Vector3::new(i as f64 + b[0], j as f64 + b[1], k as f64 + b[2]),
                    );
                }
            }
        }
    }
    out
}

/// Most spheres a builder makes: particle indices are `u32` in the neighbour lists.
const MAX_BED_SPHERES: usize = u32::MAX as usize / 2;

fn require_cells(field: &str, cells: [usize; 3]) -> Result<()> {
    for (a, &c) in cells.iter().enumerate() {
        if c == 0 {
            return Err(Error::invalid(format!("{field}[{a}]"), 0, "must be >= 1"));
        }
    }
    let spheres = cells
        .iter()
        .try_fold(4usize, |acc, &c| acc.checked_mul(c))
        .filter(|&n| n <= MAX_BED_SPHERES);
    if spheres.is_none() {
        return Err(Error::invalid(
            field,
            format!("{cells:?}"),
            format!("gives more than {MAX_BED_SPHERES} spheres (4 per cell)"),
        ));
    }
    Ok(())
}

/// A face-centred cubic bed of equal spheres, optionally in a six-wall box.
///
/// `4 · cells[0] · cells[1] · cells[2]` spheres. Nearest neighbours (12 in the interior) sit
/// at d = 2r(1 − overlap): with `overlap > 0` every nearest-neighbour pair starts in contact
/// (the scene sets `allow_initial_overlap`), with `overlap ≤ 0` they start apart by
/// −overlap·2r. The walls, when present, sit at r(1 − overlap) from the outermost centres,
/// so a sphere against a wall is compressed like one against a neighbour.
///
/// **What you see.** With the default 10⁻⁴ overlap every interior sphere carries 12 contacts,
/// μ ≈ 36·overlap ≈ 0.36 % and a pressure of about 0.6 GPa, while spheres on faces, edges and
/// corners have fewer contacts and less pressure. That imbalance launches elastic waves from
/// the boundary inwards: kinetic energy grows from zero as internal energy falls, the bed
/// "breathes", and the temperature field shows the cooler boundary layer and the waves
/// crossing it (fractions of a kelvin at this overlap). With walls the energy stays in the
/// box; without, the outer layers drift off slowly.
#[derive(Debug, Clone, PartialEq)]
pub struct FccBed {
    /// Cubic fcc cells along x, y, z (4 spheres each).
    pub cells: [usize; 3],
    /// Sphere radius [m].
    pub radius: f64,
    /// Nearest-neighbour overlap as a fraction of the diameter (negative: a gap).
    pub overlap: f64,
    /// Enclose the bed in a six-wall box.
    pub walls: bool,
    /// Material of every sphere.
    pub material: Material,
    /// Reference temperature T0 [K].
    pub temperature: f64,
}

impl Default for FccBed {
    fn default() -> Self {
        FccBed {
            cells: [5, 5, 5],
            radius: 1e-3,
            overlap: 1e-4,
            walls: true,
            material: Material::steel_4340(),
            temperature: DEFAULT_TEMPERATURE,
        }
    }
}

impl FccBed {
    /// The lattice constant a = 2√2 r (1 − overlap).
    pub fn lattice_constant(&self) -> f64 {
        2.0 * std::f64::consts::SQRT_2 * self.radius * (1.0 - self.overlap)
    }
    /// Number of spheres.
    pub fn len(&self) -> usize {
        4 * self.cells.iter().product::<usize>()
    }
    /// True for a bed without spheres (never, once validated).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Builds the scene.
    pub fn build(&self) -> Result<Scene> {
        fcc_bed(self)
    }
}

/// Builds an [`FccBed`].
pub fn fcc_bed(p: &FccBed) -> Result<Scene> {
    require_cells("cells", p.cells)?;
    require_positive("radius", p.radius)?;
    require_finite("overlap", p.overlap)?;
    if !(p.overlap < 0.5 && p.overlap > -1.0) {
        return Err(Error::invalid("overlap", p.overlap, "must be in (-1, 0.5)"));
    }
    let a = p.lattice_constant();
    let wall_gap = p.radius * (1.0 - p.overlap);
    let origin = Vector3::repeat(wall_gap);
    let mut s = Scene::new();
    for x in fcc_sites(p.cells, a, origin) {
        s.add_particle(x.into(), [0.0; 3], p.radius, &p.material, p.temperature)?;
    }
    if p.walls {
        let hi: Vec<f64> = (0..3)
            .map(|k| origin[k] + a * (p.cells[k] as f64 - 0.5) + wall_gap)
            .collect();
        s.add_box([0.0; 3], [hi[0], hi[1], hi[2]])?;
    }
    s.allow_initial_overlap = p.overlap > 0.0;
    let tc = contact_time(p.radius, &p.material);
    s.run = verlet_run(20.0 * tc, 200);
    Ok(s)
}

/// A sphere fired straight down (−z) into an fcc bed of at least 10⁴ spheres.
///
/// The bed is an [`FccBed`] whose spheres start just apart (`gap`, a fraction of the diameter)
/// so nothing is pre-stressed; the projectile starts `gap`·2r above the top-layer sphere
/// nearest the centre of the top face. With `walls` the bed sits in an open-topped box (floor
/// and four sides, so the projectile enters freely); without, the bed floats free and total
/// momentum is conserved, which is how the test suite uses it.
///
/// **What you see.** A compaction front runs from the impact point into the bed at roughly
/// the sound speed; behind it spheres are squeezed by several neighbours at once. The
/// hottest spheres are the first few under the projectile: with the defaults (3 mm steel at
/// 750 m/s into 1 mm steel spheres) the target sphere passes 12 GPa and +100 K within 70 ns
/// and about 48 GPa and +1000 K by 0.25 μs, in a hot spot that spreads sideways into a cone.
/// Kinetic energy drops as the projectile decelerates and internal energy peaks; as spheres
/// separate the internal energy flows back into motion (the model is elastic), so the
/// temperature field fades behind the front while the bed is sprayed apart — with walls the
/// side and floor walls throw the compression back up through the bed.
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectileIntoBed {
    /// The bed's fcc cells along x, y, z.
    pub bed_cells: [usize; 3],
    /// Bed sphere radius [m].
    pub radius: f64,
    /// Projectile radius [m].
    pub projectile_radius: f64,
    /// Impact speed [m/s] (500–1000 m/s is the intended range).
    pub speed: f64,
    /// Initial gap between bed neighbours and between projectile and bed, as a fraction of
    /// the bed spheres' diameter (> 0).
    pub gap: f64,
    /// Floor and four side walls around the bed.
    pub walls: bool,
    /// Bed material.
    pub material: Material,
    /// Projectile material.
    pub projectile_material: Material,
    /// Reference temperature T0 [K].
    pub temperature: f64,
}

impl Default for ProjectileIntoBed {
    fn default() -> Self {
        ProjectileIntoBed {
            bed_cells: [14, 14, 13],
            radius: 1e-3,
            projectile_radius: 3e-3,
            speed: 750.0,
            gap: 1e-6,
            walls: true,
            material: Material::steel_4340(),
            projectile_material: Material::steel_4340(),
            temperature: DEFAULT_TEMPERATURE,
        }
    }
}

impl ProjectileIntoBed {
    /// Builds the scene.
    pub fn build(&self) -> Result<Scene> {
        projectile_into_bed(self)
    }
}

/// Builds a [`ProjectileIntoBed`]; the projectile is the last particle.
pub fn projectile_into_bed(p: &ProjectileIntoBed) -> Result<Scene> {
    require_positive("gap", p.gap)?;
    if p.gap >= 1.0 {
        return Err(Error::invalid("gap", p.gap, "must be < 1"));
    }
    require_positive("projectile_radius", p.projectile_radius)?;
    require_positive("speed", p.speed)?;
    let bed = FccBed {
        cells: p.bed_cells,
        radius: p.radius,
        overlap: -p.gap,
        walls: false,
        material: p.material.clone(),
        temperature: p.temperature,
    };
    let mut s = fcc_bed(&bed)?;
    let a = bed.lattice_constant();
    let wall_gap = p.radius * (1.0 + p.gap);
    let pos = s.positions().to_vec();
    let z_top = pos.iter().map(|x| x.z).fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = pos.iter().fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), x| (lo.inf(x), hi.sup(x)),
    );
    let centre = 0.5 * (lo + hi);
    let target = pos
        .iter()
        .filter(|x| x.z == z_top)
        .min_by(|x, y| {
            let dx = (x.xy() - centre.xy()).norm_squared();
            let dy = (y.xy() - centre.xy()).norm_squared();
            dx.total_cmp(&dy)
        })
        .copied()
        .expect("the bed has a top layer");
    let z0 = target.z + (p.radius + p.projectile_radius) + p.gap * 2.0 * p.radius;
    s.add_particle(
        [target.x, target.y, z0],
        [0.0, 0.0, -p.speed],
        p.projectile_radius,
        &p.projectile_material,
        p.temperature,
    )?;
    if p.walls {
        let hi: Vec<f64> = (0..3)
            .map(|k| wall_gap + a * (p.bed_cells[k] as f64 - 0.5) + wall_gap)
            .collect();
        s.add_wall([0.0; 3], [0.0, 0.0, 1.0])?;
        s.add_wall([0.0; 3], [1.0, 0.0, 0.0])?;
        s.add_wall([0.0; 3], [0.0, 1.0, 0.0])?;
        s.add_wall([hi[0], 0.0, 0.0], [-1.0, 0.0, 0.0])?;
        s.add_wall([0.0, hi[1], 0.0], [0.0, -1.0, 0.0])?;
    }
    s.allow_initial_overlap = false;
    // Long enough for the projectile to travel one of its radii at its initial speed.
    s.run = verlet_run(p.projectile_radius / p.speed, 500);
    Ok(s)
}

/// Newton's cradle: `n` equal spheres in a row along x, the first (the striker) moving at
/// `speed` towards the others, which are at rest.
///
/// Neighbours start `gap` (a fraction of the diameter) apart. The peak overlap of a binary
/// collision is about v r/(3c) (0.7 μm at the default 1 m/s and r = 1 cm, against a default
/// gap of 20 μm), so by default the contacts never overlap in time.
///
/// **What you see.** With the default gaps the pulse is a sequence of binary collisions: each
/// one stops the incoming sphere and sends the next one off with its velocity, exactly in
/// this elastic, symmetric model up to the stepper's error (≈ 1e-7 of the speed, measured in
/// `tests/many_particles.rs`); the last sphere leaves at the striker's speed and all others
/// rest. Each sphere's temperature blips up and back down during its two contacts. With
/// touching spheres (`gap` ≈ 1e-9) the contacts overlap in time, and this model's contact is a
/// linear spring at small overlaps (force ∝ overlap, where Hertz gives overlap^3/2), so the
/// pulse disperses like in a chain of linear springs: for n = 5 the striker bounces back at
/// −0.40 v, the last two leave together at 0.645 v and the middle pair drifts at 0.056 v.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// Number of spheres, striker included (≥ 2).
    pub n: usize,
    /// Sphere radius [m].
    pub radius: f64,
    /// Striker speed [m/s].
    pub speed: f64,
    /// Gap between neighbours as a fraction of the diameter (≥ 0).
    pub gap: f64,
    /// Material of every sphere.
    pub material: Material,
    /// Reference temperature T0 [K].
    pub temperature: f64,
}

impl Default for Chain {
    fn default() -> Self {
        Chain {
            n: 5,
            radius: 0.01,
            speed: 1.0,
            gap: 1e-3,
            material: Material::steel_4340(),
            temperature: DEFAULT_TEMPERATURE,
        }
    }
}

impl Chain {
    /// Builds the scene.
    pub fn build(&self) -> Result<Scene> {
        chain(self)
    }
}

/// Builds a [`Chain`]. Its run lasts until the pulse has crossed the chain and the last
/// sphere has cleared it: n + 10 contact times plus the time to close the gaps.
pub fn chain(p: &Chain) -> Result<Scene> {
    if p.n < 2 {
        return Err(Error::invalid("n", p.n, "must be >= 2"));
    }
    if p.n > MAX_BED_SPHERES {
        return Err(Error::invalid(
            "n",
            p.n,
            format!("must be <= {MAX_BED_SPHERES}"),
        ));
    }
    require_positive("radius", p.radius)?;
    require_positive("speed", p.speed)?;
    require_finite("gap", p.gap)?;
    if p.gap < 0.0 {
        return Err(Error::invalid("gap", p.gap, "must be >= 0"));
    }
    let d = 2.0 * p.radius * (1.0 + p.gap);
    let mut s = Scene::new();
    for k in 0..p.n {
        let v = if k == 0 { p.speed } else { 0.0 };
        s.add_particle(
            [k as f64 * d, 0.0, 0.0],
            [v, 0.0, 0.0],
            p.radius,
            &p.material,
            p.temperature,
        )?;
    }
    let tc = contact_time(p.radius, &p.material);
    let t_gaps = (p.n - 1) as f64 * (d - 2.0 * p.radius) / p.speed;
    s.run = verlet_run((p.n as f64 + 10.0) * tc + t_gaps, 100);
    Ok(s)
}

/// A granular gas: `n` spheres at random positions in a six-wall box, none overlapping,
/// with random velocities of zero total momentum and the given root-mean-square speed.
///
/// Radii are uniform in `[radius_min, radius_max]` (equal for equal bounds). The box is a
/// cube sized so that the spheres fill `volume_fraction` of it; positions come from random
/// sequential addition (each sphere placed uniformly at random, retried while it would touch
/// an earlier one or a wall), which works up to about 30 % (it jams near 38 %). Velocity
/// components are Gaussian, shifted to zero total momentum and scaled to `rms_speed`.
///
/// **What you see.** Spheres fly straight between collisions; each collision flashes both
/// spheres' temperature up for the few microseconds of contact and back down as they
/// separate (the model is elastic, so the gas does not cool). Total energy stays constant,
/// kinetic energy dips by the internal energy stored in the contacts open at any instant, and
/// the speed distribution relaxes towards Maxwell–Boltzmann as collisions accumulate.
#[derive(Debug, Clone, PartialEq)]
pub struct GranularGas {
    /// Number of spheres.
    pub n: usize,
    /// Smallest radius [m].
    pub radius_min: f64,
    /// Largest radius [m].
    pub radius_max: f64,
    /// Fraction of the box volume filled by spheres, in (0, 0.3].
    pub volume_fraction: f64,
    /// Root-mean-square speed [m/s].
    pub rms_speed: f64,
    /// Seed of the random positions, radii and velocities.
    pub seed: u64,
    /// Material of every sphere.
    pub material: Material,
    /// Reference temperature T0 [K].
    pub temperature: f64,
}

impl Default for GranularGas {
    fn default() -> Self {
        GranularGas {
            n: 1000,
            radius_min: 0.5e-3,
            radius_max: 1e-3,
            volume_fraction: 0.1,
            rms_speed: 20.0,
            seed: 1,
            material: Material::steel_4340(),
            temperature: DEFAULT_TEMPERATURE,
        }
    }
}

impl GranularGas {
    /// Builds the scene.
    pub fn build(&self) -> Result<Scene> {
        granular_gas(self)
    }
}

/// SplitMix64: a small, fast, well-mixed generator; enough for reproducible scene layouts.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Standard normal (Box–Muller).
    fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// Builds a [`GranularGas`].
pub fn granular_gas(p: &GranularGas) -> Result<Scene> {
    if p.n == 0 {
        return Err(Error::invalid("n", 0, "must be >= 1"));
    }
    if p.n > MAX_BED_SPHERES {
        return Err(Error::invalid(
            "n",
            p.n,
            format!("must be <= {MAX_BED_SPHERES}"),
        ));
    }
    require_positive("radius_min", p.radius_min)?;
    require_positive("radius_max", p.radius_max)?;
    if p.radius_max < p.radius_min {
        return Err(Error::invalid(
            "radius_max",
            p.radius_max,
            format!("must be >= radius_min = {}", p.radius_min),
        ));
    }
    if !(p.volume_fraction > 0.0 && p.volume_fraction <= 0.3) {
        return Err(Error::invalid(
            "volume_fraction",
            p.volume_fraction,
            "must be in (0, 0.3]: random sequential addition jams near 0.38",
        ));
    }
    require_finite("rms_speed", p.rms_speed)?;
    let mut rng = SplitMix64(p.seed);
    let mut radii: Vec<f64> = (0..p.n)
        .map(|_| p.radius_min + (p.radius_max - p.radius_min) * rng.uniform())
        .collect();
    // Largest first: big spheres are the hard ones to fit.
    radii.sort_by(|a, b| b.total_cmp(a));
    let solid: f64 = radii.iter().map(|&r| rest_volume(r)).sum();
    let side = (solid / p.volume_fraction)
        .cbrt()
        .max(2.0 * p.radius_max * 1.001);
    // Random sequential addition on a hash grid of cell 2 r_max.
    let h = 2.0 * p.radius_max;
    let m = ((side / h).floor() as usize).max(1);
    let cell_of = |x: &Vector3<f64>| -> [usize; 3] {
        [0, 1, 2].map(|a| ((x[a] / h).floor() as usize).min(m - 1))
    };
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); m * m * m];
    let mut pos: Vec<Vector3<f64>> = Vec::with_capacity(p.n);
    let max_attempts = 10_000usize;
    for (i, &r) in radii.iter().enumerate() {
        let mut placed = false;
        for _ in 0..max_attempts {
            let x = Vector3::new(
                r + (side - 2.0 * r) * rng.uniform(),
                r + (side - 2.0 * r) * rng.uniform(),
                r + (side - 2.0 * r) * rng.uniform(),
            );
            let c = cell_of(&x);
            let mut free = true;
            'scan: for cz in c[2].saturating_sub(1)..=(c[2] + 1).min(m - 1) {
                for cy in c[1].saturating_sub(1)..=(c[1] + 1).min(m - 1) {
                    for cx in c[0].saturating_sub(1)..=(c[0] + 1).min(m - 1) {
                        for &j in &grid[(cz * m + cy) * m + cx] {
                            let rs = r + radii[j as usize];
                            if (x - pos[j as usize]).norm_squared() <= rs * rs {
                                free = false;
                                break 'scan;
                            }
                        }
                    }
                }
            }
            if free {
                grid[(c[2] * m + c[1]) * m + c[0]].push(i as u32);
                pos.push(x);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(Error::invalid(
                "volume_fraction",
                p.volume_fraction,
                format!("could not place sphere {i} of {} without overlap", p.n),
            ));
        }
    }
    // Velocities: Gaussian, zero total momentum (mass-weighted), scaled to the rms speed.
    let mass: Vec<f64> = radii.iter().map(|&r| rest_volume(r)).collect();
    let mut vel: Vec<Vector3<f64>> = (0..p.n)
        .map(|_| Vector3::new(rng.normal(), rng.normal(), rng.normal()))
        .collect();
    if p.n > 1 {
        let m_tot: f64 = mass.iter().sum();
        let v_cm = vel
            .iter()
            .zip(&mass)
            .map(|(v, m)| v * *m)
            .sum::<Vector3<f64>>()
            / m_tot;
        for v in &mut vel {
            *v -= v_cm;
        }
    }
    let rms = (vel.iter().map(|v| v.norm_squared()).sum::<f64>() / p.n as f64).sqrt();
    let scale = if rms > 0.0 { p.rms_speed / rms } else { 0.0 };
    let mut s = Scene::new();
    for i in 0..p.n {
        s.add_particle(
            pos[i].into(),
            (vel[i] * scale).into(),
            radii[i],
            &p.material,
            p.temperature,
        )?;
    }
    s.add_box([0.0; 3], [side; 3])?;
    // Long enough for a typical sphere to cross a tenth of the box.
    let t_end = if p.rms_speed > 0.0 {
        0.1 * side / p.rms_speed
    } else {
        20.0 * contact_time(p.radius_max, &p.material)
    };
    s.run = verlet_run(t_end, 1000);
    Ok(s)
}
