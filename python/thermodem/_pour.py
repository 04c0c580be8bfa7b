"""Poured beds: random insertion above a box floor, settling under gravity with
dissipation until the kinetic energy falls below a threshold (`docs/SCENES.md` §Poured bed).

The settling is a run of the core (`thermodem.simulate`, continued with `thermodem.resume`
from a checkpoint between rest checks), so it lives here above the core rather than in the
Rust scene builders, which only place particles.
"""

from __future__ import annotations

import math
import os
import tempfile
import time as _time
from dataclasses import dataclass
from dataclasses import field as _field
from typing import Dict, Optional, Union

import numpy as np

from . import _core
from ._core import DEFAULT_TEMPERATURE, Material, RunSettings, Scene

_MaterialLike = Union[Material, str]

#: The default bulk viscosity of the pour [C_l, C_q] (`docs/MODEL.md` §Dissipation): the
#: linear term damps every contact from its onset, so that a bed comes to rest within a few
#: of its settling times.
DEFAULT_POUR_DISSIPATION: Dict[str, float] = {"linear": 1.0, "quadratic": 1.5}


@dataclass
class Pour:
    """A poured bed and what its pour took."""

    scene: Scene  #: the settled bed, at rest (velocities 0), open-topped box, gravity on
    steps: int  #: steps of the settling, both stages
    time: float  #: simulated settling time, both stages [s]
    wall_time: float  #: wall-clock time of the settling [s]
    kinetic_energy: float  #: kinetic energy at the end [J]
    rest_energy: float  #: the threshold it fell below [J]
    packing_fraction: float  #: solid fraction of the bed's interior (`packing_fraction`)
    height: float  #: the bed's height, the highest sphere top above the floor [m]
    dt: float  #: the pour stage's step [s]
    checkpoint: Optional[str]  #: the last checkpoint of the settling, when kept
    rest_dt: float = math.nan  #: the rest stage's step [s]
    pour_steps: int = 0  #: steps of the pour stage (the rest are the rest stage's)
    fall_time: float = math.nan  #: √(2 z_top/g) from the highest inserted sphere [s]
    #: CPU time of the settling, all threads of the process [s] (on a shared machine the
    #: wall time also counts the other jobs)
    cpu_time: float = math.nan
    #: One row per check: time [s], kinetic energy [J], the largest displacement of a sphere
    #: since the previous check over the smallest radius, the step [s], wall time [s].
    history: np.ndarray = _field(default_factory=lambda: np.empty((0, 5)))


def _error(field: str, value: object, why: str) -> Exception:
    err = _core.SceneError(f"invalid {field} = {value!r}: {why}")
    err.field, err.value = field, repr(value)
    return err


def insert_spheres(
    n: int,
    radius: float,
    radius_max: float,
    width: float,
    fill_fraction: float,
    seed: int,
) -> np.ndarray:
    """`n` non-overlapping sphere centres and radii, (n, 4), by random sequential addition in
    the column [0, width]² × [0, H] above a floor at z = 0, H such that the column is filled
    to `fill_fraction`; radii uniform in [radius, radius_max]. Deterministic for a `seed`."""
    rng = np.random.default_rng(seed)
    radii = rng.uniform(radius, radius_max, n) if radius_max > radius else np.full(n, radius)
    volume = float(np.sum(4.0 / 3.0 * math.pi * radii**3))
    height = volume / (fill_fraction * width * width)
    cell = 2.0 * radius_max
    grid: Dict[tuple, list] = {}
    out = np.empty((n, 4))
    for i in range(n):
        r = radii[i]
        for _attempt in range(100_000):
            x = rng.uniform(r, width - r, 2)
            z = rng.uniform(r, max(height, 2.0 * r) + r)
            c = (int(x[0] // cell), int(x[1] // cell), int(z // cell))
            ok = True
            for dx in (-1, 0, 1):
                for dy in (-1, 0, 1):
                    for dz in (-1, 0, 1):
                        for j in grid.get((c[0] + dx, c[1] + dy, c[2] + dz), ()):
                            d2 = (out[j, 0] - x[0]) ** 2 + (out[j, 1] - x[1]) ** 2
                            d2 += (out[j, 2] - z) ** 2
                            if d2 < (out[j, 3] + r) ** 2 * (1.0 + 1e-9):
                                ok = False
                                break
                        if not ok:
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                out[i] = (x[0], x[1], z, r)
                grid.setdefault(c, []).append(i)
                break
        else:  # pragma: no cover - only for fill fractions far above the default
            raise _error("fill_fraction", fill_fraction, "too dense to insert the spheres")
    return out


def packing_fraction(positions: np.ndarray, radii: np.ndarray, width: float) -> float:
    """The solid fraction of a bed in the box [0, width]²: the sphere volume between the
    planes z = 2 r_max and z = top − 3 r_max (each sphere cut exactly by the planes, so the
    layers at the floor and the rough top are left out) over the slab's volume, the walls'
    looser layers included as a measured bulk density includes them."""
    rm = float(np.max(radii))
    lo, hi = 2.0 * rm, float(np.max(positions[:, 2] + radii)) - 3.0 * rm
    if hi <= lo:
        return math.nan
    z, r = positions[:, 2], radii

    def below(p: float) -> np.ndarray:
        h = np.clip(p - (z - r), 0.0, 2.0 * r)
        return math.pi * h * h * (3.0 * r - h) / 3.0

    solid = float(np.sum(below(hi) - below(lo)))
    return solid / (width * width * (hi - lo))


def _material(material: _MaterialLike, dissipation: Optional[Dict[str, float]]) -> Material:
    m = Material.named(material) if isinstance(material, str) else material
    if not isinstance(m, Material):
        raise TypeError(f"material: expected a Material or a name, got {type(m).__name__}")
    if dissipation is not None and dissipation != m.dissipation:
        # Another name: a library material's name stands for its own values.
        m = m.replace(name=f"{m.name}-viscous", dissipation=dissipation)
    if m.dissipation is None and m.friction == 0.0:
        raise _error(
            "dissipation",
            None,
            f"material {m.name!r} has neither a bulk viscosity nor friction: a pour would "
            "never come to rest",
        )
    return m


def _box(scene: Scene, width: float) -> None:
    """The floor and four side walls of the open-topped box [0, width]² × [0, ∞)."""
    scene.add_wall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    scene.add_wall((0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    scene.add_wall((width, 0.0, 0.0), (-1.0, 0.0, 0.0))
    scene.add_wall((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    scene.add_wall((0.0, width, 0.0), (0.0, -1.0, 0.0))


#: The pour's coarse step, a fraction of the contact half-period π r/(3 c_s0): the fall and
#: the bulk of the settling (`docs/SCENES.md` §Poured bed, why 0.2).
POUR_STEP = 0.2
#: The rest stage's step for a bed 20 radii tall; a taller bed takes √(20 r/h) of it, since
#: the step's noise floor in kinetic energy over the threshold grows as dt² g h / r².
REST_STEP = 0.02


def _bed_scene(
    pos: np.ndarray,
    vel: Optional[np.ndarray],
    radii: np.ndarray,
    mat: Material,
    temperature: float,
    width: float,
    gravity: float,
) -> Scene:
    """The spheres at `pos` (moving at `vel`, internal energies 0) in the open box."""
    bed = Scene()
    bed.allow_initial_overlap = True
    bed.add_particles(pos, vel, radii=radii, material=mat, temperatures=temperature)
    _box(bed, width)
    bed.set_gravity((0.0, 0.0, -gravity))
    return bed


@dataclass
class _Stage:
    """One settling run at one step, checked every `every` steps."""

    dt: float
    every: int
    steps: int = 0


def _settle(scene, stepper, stage, checkpoint, common, done, limit, rows, start, r):  # type: ignore[no-untyped-def]
    """Runs `scene` at `stage.dt`, a check every `stage.every` steps, until `done(t, ke,
    moved)` or it has run `limit` [s] (to within half a check); appends a history row per check (its time counted on
    from the last row's). Returns the last run."""
    offset = rows[-1][0] if rows else 0.0
    span = stage.every * stage.dt
    run = _core_simulate(scene, stepper, stage.dt, span, checkpoint, common)
    t0 = float(run.time[0])
    while True:
        t, ke = float(run.time[-1]), float(run.kinetic_energy[-1])
        moved = float(np.max(np.linalg.norm(run.position[-1] - run.position[0], axis=1))) / r
        stage.steps = int(run.summary()["steps"])
        rows.append((offset + t, ke, moved, stage.dt, _time.perf_counter() - start))
        if done(t, ke, moved) or t - t0 >= limit - 0.5 * span:
            return run
        run = _resume(checkpoint, t + span, common)


def pour(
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
) -> Pour:
    """Pours a bed and returns it with its statistics (`poured_bed` returns the scene alone).

    See `thermodem.scenes.poured_bed` for the arguments.
    """
    if not (isinstance(n, int) and n >= 1):
        raise _error("n", n, "must be an integer >= 1")
    for name, v in (("radius", radius), ("gravity", gravity), ("settle_motion", settle_motion)):
        if not (math.isfinite(v) and v > 0.0):
            raise _error(name, v, "must be finite and > 0")
    for name, v in (("dt", dt), ("rest_dt", rest_dt)):
        if v is not None and not (math.isfinite(v) and v > 0.0):
            raise _error(name, v, "must be finite and > 0 [s]")
    r_max = radius if radius_max is None else radius_max
    if not (math.isfinite(r_max) and r_max >= radius):
        raise _error("radius_max", radius_max, f"must be finite and >= radius ({radius})")
    if not (0.0 < fill_fraction <= 0.35):
        raise _error("fill_fraction", fill_fraction, "must be in (0, 0.35]")
    base = Material.named(material) if isinstance(material, str) else material
    mat = _material(base, dissipation)
    volume = n * 4.0 / 3.0 * math.pi * ((radius + r_max) / 2.0) ** 3
    # A bed about as tall as it is wide at random close packing, unless told.
    w = (volume / 0.62) ** (1.0 / 3.0) if width is None else width
    if not (math.isfinite(w) and w > 4.0 * r_max):
        raise _error("width", width, f"must be finite and > 4 radius_max ({4.0 * r_max})")
    spheres = insert_spheres(n, radius, r_max, w, fill_fraction, seed)
    radii = spheres[:, 3]
    top = float(np.max(spheres[:, 2]))
    fall = math.sqrt(2.0 * top / gravity)
    mass = mat.density * 4.0 / 3.0 * math.pi * radii**3
    # At rest: the kinetic energy a millionth of the bed's potential energy from its top.
    rest = 1e-6 * float(np.sum(mass)) * gravity * top if rest_energy is None else rest_energy
    if not (math.isfinite(rest) and rest > 0.0):
        raise _error("rest_energy", rest_energy, "must be finite and > 0 [J]")
    t_c = math.pi * radius / (3.0 * mat.sound_speed)
    coarse = POUR_STEP * t_c if dt is None else dt
    every = fall / 4.0 if check_every is None else check_every
    limit = 40.0 * fall if max_time is None else max_time
    keep = checkpoint is not None
    tmp = tempfile.mkdtemp(prefix="thermodem-pour-")
    ckpt = os.path.join(tmp, "pour.ckpt") if checkpoint is None else checkpoint
    common = dict(record_every=10**12, energy_tolerance=None, threads=threads)
    rows: list = []
    start, cpu = _time.perf_counter(), _time.process_time()
    try:
        # The pour: the fall and the settling at the coarse step, until over a check no
        # sphere moves `settle_motion` of its radius (or the kinetic energy is at rest).
        pour_stage = _Stage(coarse, max(1, int(round(every / coarse))))
        scene = _bed_scene(spheres[:, :3], None, radii, mat, temperature, w, gravity)
        scene.allow_initial_overlap = False
        run = _settle(
            scene, stepper, pour_stage, ckpt, common,
            lambda t, ke, moved: t >= fall and (moved < settle_motion or ke < rest),
            limit, rows, start, radius,
        )
        # The rest: from the pour's positions and velocities, its heat taken out (U = 0),
        # at the fine step, checked every fortieth of the fall time, until at rest.
        pos = np.asarray(run.position[-1])
        height = float(np.max(pos[:, 2] + radii))
        fine = (
            REST_STEP * t_c * min(1.0, math.sqrt(20.0 * radius / height))
            if rest_dt is None
            else rest_dt
        )
        rest_stage = _Stage(fine, max(1, int(round(fall / 40.0 / fine))))
        if float(run.kinetic_energy[-1]) >= rest:
            vel = np.asarray(run.velocity[-1])
            scene = _bed_scene(pos, vel, radii, mat, temperature, w, gravity)
            run = _settle(
                scene, stepper, rest_stage, ckpt, common,
                lambda t, ke, moved: ke < rest,
                max(limit - float(run.time[-1]), 0.0), rows, start, radius,
            )
        wall = _time.perf_counter() - start
        t, ke = float(run.time[-1]), float(run.kinetic_energy[-1])
        if ke >= rest:
            raise _core.NumericalError(
                f"the pour did not come to rest by t = {rows[-1][0]:.3e} s (max_time): kinetic "
                f"energy {ke:.3e} J >= rest_energy {rest:.3e} J"
            )
        pos = np.asarray(run.position[-1])
        return Pour(
            scene=_bed_scene(pos, None, radii, base, temperature, w, gravity),
            steps=pour_stage.steps + rest_stage.steps,
            time=pour_stage.steps * coarse + rest_stage.steps * fine,
            wall_time=wall,
            kinetic_energy=ke,
            rest_energy=rest,
            packing_fraction=packing_fraction(pos, radii, w),
            height=float(np.max(pos[:, 2] + radii)),
            dt=coarse,
            rest_dt=fine,
            pour_steps=pour_stage.steps,
            fall_time=fall,
            cpu_time=_time.process_time() - cpu,
            checkpoint=checkpoint if keep else None,
            history=np.array(rows),
        )
    finally:
        for f in os.listdir(tmp):
            os.remove(os.path.join(tmp, f))
        os.rmdir(tmp)


def _core_simulate(scene, stepper, dt, t_end, checkpoint, common):  # type: ignore[no-untyped-def]
    from ._run import simulate

    return simulate(
        scene, stepper=stepper, dt=dt, t_end=t_end, checkpoint=checkpoint, **common
    )


def _resume(checkpoint, t_end, common):  # type: ignore[no-untyped-def]
    from ._run import resume

    return resume(checkpoint, t_end=t_end, **common)


__all__ = ["Pour", "pour", "insert_spheres", "packing_fraction", "RunSettings"]
