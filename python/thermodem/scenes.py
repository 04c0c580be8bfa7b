"""Ready-made many-particle scenes: a packed bed, an impact into it, Newton's cradle and a
granular gas.

Each function returns a `thermodem.Scene` with run settings to go with it (velocity Verlet,
automatic step); `td.simulate(scene)` runs it as built, and any keyword of `simulate`
overrides them. SI units throughout; z is "up" where a direction matters. The defaults are
the Rust core's (`thermodem_core::scenes`); bad arguments raise `SceneError` naming the
argument and its value, a wrong Python type (a str for a radius) a `TypeError`.

>>> import thermodem as td
>>> len(td.scenes.fcc_bed(cells=(2, 2, 2)))
32

What each shows when run is in docs/SCENES.md, with the numbers of real runs.
The model is elastic (no dissipation by default): the internal energy contact puts into a
sphere is given back when the contact opens, so hot spots are compressed spheres, not
permanent scars.
"""

from __future__ import annotations

from typing import Dict, Optional, Sequence, Union

from . import _core, _pour
from ._core import DEFAULT_TEMPERATURE, Material, RunSettings, Scene
from ._pour import DEFAULT_POUR_DISSIPATION, Pour, packing_fraction, pour

__all__ = [
    "fcc_bed",
    "projectile_into_bed",
    "chain",
    "granular_gas",
    "poured_bed",
    "pour",
    "Pour",
    "packing_fraction",
]

_MaterialLike = Union[Material, str]


def fcc_bed(
    *,
    cells: Sequence[int] = (5, 5, 5),
    radius: float = 1e-3,
    overlap: float = 1e-4,
    walls: bool = True,
    material: _MaterialLike = "steel-4340",
    temperature: float = DEFAULT_TEMPERATURE,
    initial_state: str = "cold",
) -> Scene:
    """A face-centred cubic bed of 4·cells[0]·cells[1]·cells[2] equal spheres.

    Nearest neighbours (12 in the interior) sit at d = 2r(1 − overlap): with `overlap` > 0
    every nearest-neighbour pair starts in contact (pre-compressed; the scene allows initial
    overlap), with `overlap` ≤ 0 they start −overlap·2r apart. With `walls` the bed is in a
    six-wall box whose walls compress the outer spheres like a neighbour would. Runs for 20
    contact times, a frame every 200 steps.

    What you see: the spheres on faces, edges and corners carry fewer contacts and less
    pressure than the interior (≈ 0.6 GPa at the default overlap); the imbalance launches
    elastic waves inwards, kinetic energy grows from zero as internal energy falls, and the
    temperature field shows the cooler boundary layer (fractions of a kelvin).

    `initial_state` is the spheres' internal energy at t = 0 (docs/MODEL.md §Initial state):
    "cold" (U = 0) or "isentrope" (compressed reversibly from the reference state, entropy 0).
    A cold start deeper than about 0.3 % overlap in steel lies below absolute zero and is
    refused with a SceneError that names the particle.
    """
    return _core.fcc_bed(
        cells=cells,
        radius=radius,
        overlap=overlap,
        walls=walls,
        material=material,
        temperature=temperature,
        initial_state=initial_state,
    )


def projectile_into_bed(
    *,
    bed_cells: Sequence[int] = (14, 14, 13),
    radius: float = 1e-3,
    projectile_radius: float = 3e-3,
    speed: float = 750.0,
    gap: float = 1e-6,
    walls: bool = True,
    material: _MaterialLike = "steel-4340",
    projectile_material: _MaterialLike = "steel-4340",
    temperature: float = DEFAULT_TEMPERATURE,
    bed: Optional[Scene] = None,
) -> Scene:
    """A sphere of radius `projectile_radius` fired straight down (−z) at `speed` into an fcc
    bed of 4·bed_cells[0]·bed_cells[1]·bed_cells[2] spheres (10 192 by default), or into
    `bed`, a scene such as `poured_bed` returns.

    Into a given `bed` (its spheres, walls and gravity are copied; `bed_cells`, `radius`,
    `walls` and `material` are then unused): the projectile starts on the bed's centre line
    `gap`·2·projectile_radius above the height where it would first touch a sphere, and the
    run lasts until it would have moved one of its radii, a frame every 500 steps, Verlet at
    the automatic step.

    Bed spheres start `gap`·2r apart (nothing pre-stressed); the projectile, the last
    particle, starts `gap`·2r above the top-layer sphere nearest the centre of the top face.
    With `walls` the bed sits in an open-topped box (floor and four sides); without, it floats
    free and total momentum is conserved. Runs until the projectile would have moved one of
    its radii, a frame every 500 steps.

    What you see (the default, measured in docs/SCENES.md): within 0.5 μs 160 of the 248 J
    of kinetic energy are internal energy; the sphere under the projectile is the hot spot
    (49 GPa and +1060 K then, 69.6 GPa and +1774 K at most), and the front spreads down and
    sideways in a cone; as spheres separate the internal energy flows back into motion
    (15 J left at 4 μs) and the temperature field fades.
    """
    if bed is not None:
        return _into(bed, projectile_radius, speed, gap, projectile_material, temperature)
    return _core.projectile_into_bed(
        bed_cells=bed_cells,
        radius=radius,
        projectile_radius=projectile_radius,
        speed=speed,
        gap=gap,
        walls=walls,
        material=material,
        projectile_material=projectile_material,
        temperature=temperature,
    )


def chain(
    *,
    n: int = 5,
    radius: float = 0.01,
    speed: float = 1.0,
    gap: float = 1e-3,
    material: _MaterialLike = "steel-4340",
    temperature: float = DEFAULT_TEMPERATURE,
) -> Scene:
    """Newton's cradle: `n` equal spheres in a row along x, `gap`·2r apart, the first (the
    striker) moving at `speed` towards the others at rest. Runs until the pulse has crossed
    the chain and the last sphere has left (n + 10 contact times plus the gaps' closing time).

    What you see: with the default gaps a sequence of binary collisions, each handing the
    striker's velocity on; the last sphere leaves at the striker's speed (to ≈ 1e-7), the
    others rest, and each sphere's temperature blips up and back down during its contacts.
    With touching spheres (`gap` ≈ 1e-9) the pulse disperses (for n = 5 the striker bounces
    back at −0.40 v and the last two leave together at 0.645 v).
    """
    return _core.chain(
        n=n, radius=radius, speed=speed, gap=gap, material=material, temperature=temperature
    )


def granular_gas(
    *,
    n: int = 1000,
    radius_min: float = 0.5e-3,
    radius_max: float = 1e-3,
    volume_fraction: float = 0.1,
    rms_speed: float = 20.0,
    seed: int = 1,
    material: _MaterialLike = "steel-4340",
    temperature: float = DEFAULT_TEMPERATURE,
) -> Scene:
    """A granular gas: `n` spheres, radii uniform in [radius_min, radius_max], at random
    non-overlapping positions in a cube of six walls filled to `volume_fraction` (≤ 0.3),
    with Gaussian velocities of zero total momentum scaled to `rms_speed`. Deterministic for
    a given `seed`. Runs until a typical sphere has crossed a tenth of the box.

    What you see: spheres fly straight between collisions; each collision flashes both
    spheres' temperature up for the microseconds of contact and back down (elastic: the gas
    does not cool); total energy stays constant while kinetic energy dips by the internal
    energy of the contacts open at any instant.
    """
    return _core.granular_gas(
        n=n,
        radius_min=radius_min,
        radius_max=radius_max,
        volume_fraction=volume_fraction,
        rms_speed=rms_speed,
        seed=seed,
        material=material,
        temperature=temperature,
    )


def poured_bed(
    *,
    n: int = 200,
    radius: float = 1e-3,
    radius_max: Optional[float] = None,
    width: Optional[float] = None,
    fill_fraction: float = 0.3,
    gravity: float = 1e5,
    material: _MaterialLike = "steel-4340",
    dissipation: Optional[Dict[str, float]] = DEFAULT_POUR_DISSIPATION,
    rest_energy: Optional[float] = None,
    settle_motion: float = 0.1,
    dt: Optional[float] = None,
    rest_dt: Optional[float] = None,
    stepper: str = "verlet",
    check_every: Optional[float] = None,
    max_time: Optional[float] = None,
    seed: int = 1,
    temperature: float = DEFAULT_TEMPERATURE,
    threads: Optional[int] = None,
    checkpoint: Optional[str] = None,
) -> Scene:
    """A bed poured by the physical route: `n` spheres (radii uniform in [radius,
    radius_max]) inserted at random, without overlap, into the column [0, width]² above a
    floor, filled to `fill_fraction`; then settled under gravity |g| = `gravity` [m/s²] (down
    −z) with `dissipation` (a bulk viscosity {"linear": C_l, "quadratic": C_q} given to the
    material for the pour; None keeps the material's own; friction too when the material
    has it) until the kinetic energy falls below `rest_energy` [J] (default: 1e-6 of
    Σ m g z_top, the energy of the pour). Deterministic for a `seed`.

    The settling has two stages (Verlet, the energy tolerance off). The pour stage runs at
    `dt` (default 0.2 π r/(3 c_s0)) until, over one check (every `check_every` [s], default a
    quarter of the fall time from the top), no sphere moves `settle_motion` (0.1) of its
    radius. The rest stage starts from the pour stage's positions and velocities with the
    pour's heat taken out (U = 0) and runs at `rest_dt` (default 0.02 π r/(3 c_s0), times
    √(20 r/h) for a bed taller than h = 20 r), checked every fortieth of the fall time, until
    the kinetic energy is below `rest_energy`. Past `max_time` [s] (40 fall times) it raises
    a `NumericalError`. `checkpoint=PATH` keeps the last stage's checkpoint there.

    Returns the settled bed at rest: the spheres where they came to rest (velocities and
    internal energies 0) in `material` as given (without the pour's `dissipation`), in an
    open-topped box (a floor and four sides), with the gravity on, ready for
    `projectile_into_bed(bed=...)`. `width` defaults to a bed about as tall as wide.
    `thermodem.scenes.pour(...)` takes the same arguments and returns the scene with the
    pour's steps, time, wall time, final kinetic energy, packing fraction and the history of
    its checks.

    Why the large default g: the time to settle is a few fall times √(2h/g), while the step
    is set by the contact, ~r/c_s0, so the steps grow as c_s0 √(h/g)/r. Under g = 9.81 a
    1 mm sphere bed would take ~10⁹ steps; g is a time scale for a bed at rest (the packing
    depends on g only through the impact speeds √(2 g h) ≪ c_s0 and the weight's
    compression, m g ≪ the contact stiffness). docs/SCENES.md has measured pours.
    """
    return pour(
        n=n,
        radius=radius,
        radius_max=radius_max,
        width=width,
        fill_fraction=fill_fraction,
        gravity=gravity,
        material=material,
        dissipation=dissipation,
        rest_energy=rest_energy,
        settle_motion=settle_motion,
        dt=dt,
        rest_dt=rest_dt,
        stepper=stepper,
        check_every=check_every,
        max_time=max_time,
        seed=seed,
        temperature=temperature,
        threads=threads,
        checkpoint=checkpoint,
    ).scene


def _into(
    bed: Scene,
    projectile_radius: float,
    speed: float,
    gap: float,
    projectile_material: _MaterialLike,
    temperature: float,
) -> Scene:
    """`bed` with a projectile fired down into it (`projectile_into_bed(bed=...)`)."""
    import numpy as np

    if not isinstance(bed, Scene):
        raise TypeError(f"bed: expected a thermodem.Scene, got {type(bed).__name__}")
    if len(bed) == 0:
        raise _pour._error("bed", "empty", "the bed has no spheres")
    for field, v in (("projectile_radius", projectile_radius), ("speed", speed)):
        if not (np.isfinite(v) and v > 0.0):
            raise _pour._error(field, v, "must be finite and > 0")
    s = bed.copy()
    pos, radii = np.asarray(s.positions), np.asarray(s.radii)
    centre = 0.5 * (pos[:, :2].min(axis=0) + pos[:, :2].max(axis=0))
    # The height at which the projectile, coming down the centre line, first touches each
    # sphere whose footprint it crosses; it starts `gap` above the highest of them.
    off = np.hypot(*(pos[:, :2] - centre).T)
    reach = projectile_radius + radii
    near = off < reach
    if near.any():
        touch = float(np.max(pos[near, 2] + np.sqrt(reach[near] ** 2 - off[near] ** 2)))
    else:
        touch = float(np.max(pos[:, 2] + radii)) + projectile_radius
    m = Material.named(projectile_material) if isinstance(projectile_material, str) else projectile_material
    z = touch + 2.0 * gap * projectile_radius
    s.add_particle((centre[0], centre[1], z), (0.0, 0.0, -speed), projectile_radius, m, temperature)
    s.run = RunSettings(
        stepper="verlet", dt=None, t_end=projectile_radius / speed, record_every=500
    )
    return s
