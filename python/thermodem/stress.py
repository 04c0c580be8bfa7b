"""`thermodem stress`: the numerical stress suite (issue 7) and its report, docs/STABILITY.md.

    thermodem stress [--out docs/STABILITY.md] [--img docs/img] [--quick] [--long-steps N]

Sections, each a function returning plain data (the tests call them in quick mode):

* `dt_sweep`: every stepper (fixed step, event-driven, adaptive with a fixed dt) over dt/t_c
  on the paper's example and on a pre-compressed fcc bed, with the default energy tolerance
  (where is the limit, which error stops a run past it) and without it (what the integrator
  does when nothing watches the energy); the automatic step's margin to the limit.
* `velocity_sweep`, `eos_edge`: the paper's spheres at 100–5000 m/s each (peak pressure,
  density, temperature rise, energy error, the dt limit against the automatic dt), and the
  speed at which the EOS's physical range ends (`EosRangeError`).
* `long_bounce`: 10⁷ steps of a sphere bouncing between two walls (energy error against
  time: bounded for the symplectic steppers, a drift for RK4).
* `roundoff`: momentum and energy error growth on a many-particle impact, and what
  compensated (Neumaier) summation of the energy buys over naive and pairwise sums.
* `extremes`: grazing contacts, 1 μm and 1 m spheres, a mass ratio of 10⁶, 12 simultaneous
  contacts, steel on copper, a sphere pre-compressed against a wall, 10⁶ m from the origin,
  t_end = 0, one particle, 10⁶ particles in free flight.
* `bad_input`: random malformed input to the scene loader and the Python API, and failing
  runs with logs (no half-written output).

Times t_c are the linearised contact half-period π r/(3 c_s0) (`docs/MODEL.md`); every number
is SI. Figures need matplotlib (`pip install 'thermodem[plot]'`); without it the report is
written without them.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import _core
from ._core import EosRangeError, Material, NumericalError, Scene, SceneError
from ._run import simulate

#: Record only the first and the last frame: the summary is tracked at every step anyway.
NO_FRAMES = 1 << 62
#: The engine's default energy tolerance (RunSettings.energy_tolerance).
TOLERANCE = 1e-3

STEEL = Material.named("steel-4340")
#: OFHC copper, Steinberg's coefficients (UCRL-MA-106439, 1996); c_p from handbook tables.
COPPER = Material(
    name="copper-ofhc",
    density=8930.0,
    sound_speed=3940.0,
    gamma0=2.02,
    b=0.47,
    s1=1.489,
    specific_heat=385.0,
    source="Steinberg, UCRL-MA-106439 (1996), OFHC copper; c_p 385 J/(kg K) (handbook)",
)

#: (label, stepper, events) of the dt sweep. A given dt fixes the step of every method,
#: including the embedded pairs (which are always event-driven).
CONFIGS: List[Tuple[str, str, bool]] = [
    ("rk4", "rk4", False),
    ("verlet", "verlet", False),
    ("yoshida4", "yoshida4", False),
    ("rk4 + events", "rk4", True),
    ("verlet + events", "verlet", True),
    ("yoshida4 + events", "yoshida4", True),
    ("dopri5", "dopri5", True),
    ("dop853", "dop853", True),
]

FULL_FACTORS = [1e-4, 3e-4, 1e-3, 3e-3, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 1.5, 2.0]
QUICK_FACTORS = [1e-3, 0.01, 0.1, 0.5, 2.0]


def contact_time(radius: float, material: Material = STEEL) -> float:
    """Linearised contact half-period t_c = π r/(3 c_s0) [s] (`docs/MODEL.md`)."""
    return math.pi * radius / (3.0 * material.sound_speed)


# -- scenes ---------------------------------------------------------------------------------------


def pair_scene(
    speed: float,
    radius: float = 0.02,
    gap: float = 5e-4,
    materials: Tuple[Material, Material] = (STEEL, STEEL),
    speeds: Optional[Tuple[float, float]] = None,
) -> Scene:
    """Two spheres on the x axis `gap` apart, meeting head-on at ±`speed` (or `speeds`), run
    until a contact half-period after they would have separated."""
    s = Scene()
    va, vb = speeds if speeds is not None else (speed, -speed)
    s.add_particle((-radius - gap / 2, 0, 0), (va, 0, 0), radius, materials[0])
    s.add_particle((radius + gap / 2, 0, 0), (vb, 0, 0), radius, materials[1])
    closing = max(va - vb, 1e-300)
    tc = max(contact_time(radius, m) for m in materials)
    s.run = s.run.replace(t_end=gap / closing + 3.0 * tc, dt=None, record_every=NO_FRAMES)
    return s


def fcc_bed(
    cells: Tuple[int, int, int] = (3, 3, 3),
    radius: float = 1e-3,
    overlap: float = 1e-4,
    walls: bool = True,
    t_end_tc: float = 4.0,
) -> Scene:
    """A face-centred cubic bed of steel spheres, nearest neighbours at 2r(1 - overlap), in a
    six-wall box at r(1 - overlap) from the outermost centres: the geometry of the core's
    `scenes::FccBed` (the Python package has no scene builders). Pre-compressed for
    overlap > 0: interior spheres carry 12 contacts, μ ≈ 36·overlap."""
    a = 2.0 * math.sqrt(2.0) * radius * (1.0 - overlap)
    gap = radius * (1.0 - overlap)
    basis = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    sites = [
        gap + a * (np.array([i, j, k]) + b)
        for k in range(cells[2])
        for j in range(cells[1])
        for i in range(cells[0])
        for b in basis
    ]
    s = Scene()
    s.add_particles(np.array(sites), radii=radius, material=STEEL)
    if walls:
        hi = [gap + a * (c - 0.5) + gap for c in cells]
        s.add_box((0, 0, 0), hi)
    s.allow_initial_overlap = overlap > 0
    s.run = s.run.replace(
        stepper="verlet", dt=None, t_end=t_end_tc * contact_time(radius), record_every=NO_FRAMES
    )
    return s


# -- running --------------------------------------------------------------------------------------


def _finite_summary(s: Dict[str, Any]) -> bool:
    """Whether every number of a summary is finite (None is fine: 'no contact')."""

    def ok(x: Any) -> bool:
        if isinstance(x, float):
            return math.isfinite(x)
        if isinstance(x, (list, tuple)):
            return all(ok(y) for y in x)
        return True

    return all(ok(v) for v in s.values())


def attempt(scene: Scene, **kw: Any) -> Dict[str, Any]:
    """Runs `scene` (only first and last frame recorded) and returns what happened: the
    summary, or the NumericalError with where, when and what. Never raises for a numerical
    failure; a NaN in a successful summary is flagged as `nan_escaped`."""
    kw.setdefault("record_every", NO_FRAMES)
    t0 = time.perf_counter()
    try:
        run = simulate(scene, **kw)
    except NumericalError as e:
        _slow(t0, kw, str(e)[:60])
        return {
            "ok": False,
            "error": type(e).__name__,
            "quantity": getattr(e, "quantity", None),
            "particle": getattr(e, "particle", None),
            "time": getattr(e, "time", None),
            "message": str(e),
            "wall": time.perf_counter() - t0,
        }
    s = run.summary()
    _slow(t0, kw, f"ok, {s['steps']} steps")
    return {
        "ok": True,
        "summary": s,
        "run": run,
        "nan_escaped": not _finite_summary(s),
        "wall": time.perf_counter() - t0,
    }


#: Runs slower than this [s] are reported on stderr while the suite runs (`THERMODEM_STRESS_SLOW`).
SLOW = float(os.environ.get("THERMODEM_STRESS_SLOW", "10"))


def _slow(t0: float, kw: Dict[str, Any], what: str) -> None:
    wall = time.perf_counter() - t0
    if wall > SLOW:
        args = ", ".join(f"{k}={v!r}" for k, v in kw.items() if k != "record_every")
        print(f"  slow run: {wall:.1f} s ({args}): {what}", file=sys.stderr, flush=True)


def _named(out: Dict[str, Any]) -> bool:
    """Whether a failed attempt's error names the particle, the time and the cause."""
    return (
        not out["ok"]
        and isinstance(out.get("particle"), int)
        and isinstance(out.get("time"), float)
        and math.isfinite(out["time"])
        and out["time"] >= 0.0
        and bool(out.get("quantity"))
    )


def _outcome_text(out: Dict[str, Any]) -> str:
    if out["ok"]:
        return f"ok, max ΔE/E = {out['summary']['max_energy_error']:.1e}"
    return f"{out['error']} ({out['quantity']}, particle {out['particle']}, t = {out['time']:.3g} s)"


# -- dt sweep -------------------------------------------------------------------------------------


def dt_sweep(
    scene: Scene,
    tc: float,
    factors: Sequence[float] = FULL_FACTORS,
    configs: Sequence[Tuple[str, str, bool]] = CONFIGS,
    refine: int = 5,
    reference: Optional[Dict[str, Any]] = None,
) -> Dict[str, Any]:
    """Runs each config at dt = f·t_c for every f, with the default energy tolerance and
    without one. The limit is the largest dt below which every run of the grid passes,
    refined by `refine` bisections (geometric) towards the first failure."""
    results: Dict[str, Any] = {"tc": tc, "factors": list(factors), "configs": {}}
    if reference is None:
        reference = attempt(scene, stepper="dop853", rtol=1e-11, dt=None)
    v_ref = np.array(reference["summary"]["final_velocities"]) if reference["ok"] else None
    results["reference"] = reference
    for label, stepper, events in configs:
        rows = []
        for f in factors:
            guarded = attempt(scene, stepper=stepper, events=events, dt=f * tc, energy_tolerance=TOLERANCE)
            bare = attempt(scene, stepper=stepper, events=events, dt=f * tc, energy_tolerance=None)
            if bare["ok"] and v_ref is not None:
                v = np.array(bare["summary"]["final_velocities"])
                bare["velocity_error"] = float(np.max(np.abs(v - v_ref)) / max(np.max(np.abs(v_ref)), 1e-300))
            rows.append({"factor": f, "guarded": guarded, "bare": bare})
        # The largest passing grid point below the first failure, then bisection.
        first_fail = next((k for k, r in enumerate(rows) if not r["guarded"]["ok"]), None)
        if first_fail is None:
            lo, hi = factors[-1], None
        elif first_fail == 0:
            lo, hi = None, factors[0]
        else:
            lo, hi = factors[first_fail - 1], factors[first_fail]
        if lo is not None and hi is not None:
            for _ in range(refine):
                mid = math.sqrt(lo * hi)
                out = attempt(scene, stepper=stepper, events=events, dt=mid * tc, energy_tolerance=TOLERANCE)
                if out["ok"]:
                    lo = mid
                else:
                    hi = mid
        auto = attempt(scene, stepper=stepper, events=events, dt=None, energy_tolerance=TOLERANCE)
        # The automatic step: auto_dt for fixed steps, the rtol-derived contact step (the
        # summary's dt) for event-driven runs; None when the automatic run itself fails.
        auto_dt = auto["summary"]["dt"] if auto["ok"] else None
        results["configs"][label] = {
            "stepper": stepper,
            "events": events,
            "rows": rows,
            "limit_factor": lo,
            "first_failure_factor": hi,
            "auto": auto,
            "auto_dt": auto_dt,
            "margin": (lo * tc / auto_dt) if (lo is not None and auto_dt) else None,
            "past_limit": rows[first_fail] if first_fail is not None else None,
        }
    return results


# -- velocity sweep -------------------------------------------------------------------------------

SPEEDS = [100.0, 250.0, 500.0, 750.0, 1000.0, 1500.0, 2000.0, 3000.0, 4000.0, 5000.0]


def _limit_dt(scene: Scene, stepper: str, start: float, iters: int = 10) -> Optional[float]:
    """Largest fixed dt (bisection, geometric) that runs through with the default tolerance,
    starting from a `start` that passes."""
    if not attempt(scene, stepper=stepper, dt=start, energy_tolerance=TOLERANCE)["ok"]:
        return None
    lo, hi = start, start
    while True:
        hi *= 4.0
        if not attempt(scene, stepper=stepper, dt=hi, energy_tolerance=TOLERANCE)["ok"]:
            break
        lo = hi
        if hi > scene.run.t_end:
            return lo
    for _ in range(iters):
        mid = math.sqrt(lo * hi)
        if attempt(scene, stepper=stepper, dt=mid, energy_tolerance=TOLERANCE)["ok"]:
            lo = mid
        else:
            hi = mid
    return lo


def velocity_sweep(
    speeds: Sequence[float] = SPEEDS, limits: Sequence[str] = ("rk4", "verlet")
) -> List[Dict[str, Any]]:
    """The paper's spheres head-on at ±v: RK4 with the automatic dt, DOP853 at rtol 1e-10 as
    the reference, and the largest bounded fixed dt of `limits` against the automatic one."""
    rows = []
    for v in speeds:
        scene = pair_scene(v)
        auto = attempt(scene, stepper="rk4", dt=None)
        ref = attempt(scene, stepper="dop853", rtol=1e-10, dt=None)
        row: Dict[str, Any] = {"speed": v, "auto_dt": scene.auto_dt(), "rk4": auto, "dop853": ref}
        for st in limits:
            lim = _limit_dt(scene, st, scene.auto_dt())
            row[f"limit_{st}"] = lim
            row[f"margin_{st}"] = None if lim is None else lim / scene.auto_dt()
        rows.append(row)
    return rows


def eos_edge(lo: float = 5000.0, hi: float = 40000.0, iters: int = 24) -> Dict[str, Any]:
    """The head-on speed at which the EOS's physical range ends: bisection between a speed
    that runs through and one that stops with EosRangeError (DOP853, rtol 1e-10, events),
    then the error each stepper raises just past it."""
    def fails(v: float) -> bool:
        out = attempt(pair_scene(v), stepper="dop853", rtol=1e-10, dt=None)
        if not out["ok"] and out["error"] != "EosRangeError":
            raise RuntimeError(f"at {v} m/s: unexpected {out['message']}")
        return not out["ok"]

    if fails(lo) or not fails(hi):
        raise RuntimeError(f"the EOS edge is not between {lo} and {hi} m/s")
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if fails(mid):
            hi = mid
        else:
            lo = mid
    below = attempt(pair_scene(lo), stepper="dop853", rtol=1e-10, dt=None)
    past = {
        st: attempt(pair_scene(hi * 1.01), stepper=st, dt=None)
        for st in ("rk4", "verlet", "yoshida4", "dop853")
    }
    mu_max = STEEL.mu_max
    return {
        "speed_ok": lo,
        "speed_fail": hi,
        "below": below,
        "past": past,
        "mu_max": mu_max,
        "density_max": STEEL.density * (1.0 + mu_max),
    }


# -- long runs ------------------------------------------------------------------------------------


def bounce_scene(steps: int, dt: float = 2e-9, play: float = 1e-3, speed: float = 250.0) -> Scene:
    """A steel sphere (r = 2 cm) bouncing at `speed` between two walls `play` apart beyond its
    diameter: about one wall contact every (play/speed + t_c)."""
    r = 0.02
    s = Scene()
    s.add_particle((r + play / 2, 0, 0), (speed, 0, 0), r, STEEL)
    s.add_wall((0, 0, 0), (1, 0, 0))
    s.add_wall((2 * r + play, 0, 0), (-1, 0, 0))
    s.run = s.run.replace(t_end=steps * dt, dt=dt, energy_tolerance=None)
    return s


def long_bounce(steps: int = 10**7, frames: int = 1000, steppers: Sequence[str] = ("verlet", "yoshida4", "rk4")) -> Dict[str, Any]:
    """`steps` fixed steps of 2 ns of the bouncing sphere per stepper; energy error against
    time from `frames` recorded frames, the maximum over every step from the summary."""
    out: Dict[str, Any] = {"steps": steps, "dt": 2e-9, "runs": {}}
    scene = bounce_scene(steps)
    every = max(steps // frames, 1)
    # Wall contacts: the run's length over one cycle (flight across the play plus one
    # contact, its duration measured event-driven on a single bounce).
    one = bounce_scene(1)
    # Until 1.5 t_c after the first contact begins: the sphere is then back in free flight,
    # before it reaches the other wall (the flight across the play takes 4 μs > 1.5 t_c - t_c).
    one.run = one.run.replace(t_end=0.5e-3 / 250.0 + 1.5 * contact_time(0.02))
    single = simulate(one, stepper="dop853", rtol=1e-10, dt=None, record_every=NO_FRAMES).summary()
    contacts = int(steps * 2e-9 / (1e-3 / 250.0 + single["contact_duration"]))
    for st in steppers:
        t0 = time.perf_counter()
        run = simulate(scene, stepper=st, record_every=every)
        wall = time.perf_counter() - t0
        e = run.total_energy
        err = np.abs(e - e[0]) / abs(e[0])
        half = len(err) // 2
        s = run.summary()
        out["runs"][st] = {
            "time": run.time,
            "error": err,
            "max_error": s["max_energy_error"],
            "max_first_half": float(err[: half + 1].max()),
            "max_second_half": float(err[half:].max()),
            "final_error": float(err[-1]),
            "contacts": contacts,
            "wall": wall,
            # Least-squares drift rate of the sampled error [1/s].
            "drift_per_s": float(np.polyfit(run.time, (e - e[0]) / abs(e[0]), 1)[0]),
        }
    return out


# -- round-off ------------------------------------------------------------------------------------


def neumaier(values: np.ndarray) -> float:
    """Neumaier's compensated sum, as `run.rs::compensated_sum` computes it."""
    s = 0.0
    c = 0.0
    for x in values.tolist():
        t = s + x
        if abs(s) >= abs(x):
            c += (s - t) + x
        else:
            c += (x - t) + s
        s = t
    return s + c


def naive(values: np.ndarray) -> float:
    """Left-to-right sum in particle order (what a plain loop would do)."""
    return float(np.cumsum(values)[-1]) if len(values) else 0.0


def impact_scene(cells: int = 6, speed: float = 750.0) -> Scene:
    """A steel projectile (r = 3 mm) fired at `speed` into a free fcc bed of 1 mm spheres just
    apart (no walls: momentum is conserved), like the core's `scenes::ProjectileIntoBed`."""
    r = 1e-3
    bed = fcc_bed((cells, cells, cells), radius=r, overlap=-1e-6, walls=False)
    s = bed.copy()
    pos = bed.positions
    top = pos[:, 2].max()
    centre = pos[:, :2].mean(axis=0)
    rp = 3e-3
    s.add_particle((centre[0], centre[1], top + r + rp + 2e-6 * 2 * r), (0, 0, -speed), rp, STEEL)
    s.allow_initial_overlap = False
    s.run = s.run.replace(stepper="verlet", dt=None, energy_tolerance=None)
    return s


def roundoff(steps: int = 20000, frames: int = 100, cells: int = 6, n_sum: int = 10**6) -> Dict[str, Any]:
    """Momentum and energy error growth over a many-particle impact (RK4 and Verlet, automatic
    dt), with the energy re-summed four ways from the recorded per-particle energies; and the
    summation error itself on `n_sum` energies of wide dynamic range."""
    scene = impact_scene(cells)
    dt = scene.auto_dt()
    scene.run = scene.run.replace(t_end=steps * dt)
    out: Dict[str, Any] = {"n": len(scene), "steps": steps, "dt": dt, "runs": {}}
    m = scene.masses
    for st in ("rk4", "verlet"):
        run = simulate(scene, stepper=st, record_every=max(steps // frames, 1))
        s = run.summary()
        ke = 0.5 * m[None, :] * np.sum(run.velocity**2, axis=2)
        per = ke + run.internal_energy
        sums = {
            "exact (fsum)": np.array([math.fsum(row) for row in per]),
            "Neumaier": np.array([neumaier(row) for row in per]),
            "pairwise (numpy)": per.sum(axis=1),
            "naive": np.array([naive(row) for row in per]),
        }
        e0 = sums["exact (fsum)"][0]
        errors = {k: np.abs(v - e0) / abs(e0) for k, v in sums.items()}
        summation = {
            k: float(np.max(np.abs(v - sums["exact (fsum)"])) / abs(e0)) for k, v in sums.items()
        }
        p = m[None, :, None] * run.velocity
        p_scale = math.fsum(np.linalg.norm(p[0], axis=1))
        p_tot = np.array([[math.fsum(p[k, :, a]) for a in range(3)] for k in range(p.shape[0])])
        dp = np.linalg.norm(p_tot - p_tot[0], axis=1) / p_scale
        out["runs"][st] = {
            "time": run.time,
            "step": run.step,
            "energy_error": errors,
            "summation_error": summation,
            "momentum_error": dp,
            "tracked_energy_error": s["max_energy_error"],
            "tracked_momentum_error": s["max_momentum_error"],
        }
    # Where compensation pays: many small energies beside a few large ones.
    rng = np.random.default_rng(7)
    values = np.concatenate(
        [[0.5 * 3.0 * 1000.0**2], 0.5 * 3.3e-5 * rng.uniform(0.5, 1.5, n_sum - 1) ** 2]
    )
    exact = math.fsum(values)
    out["wide"] = {
        "n": n_sum,
        "naive": abs(naive(values) - exact) / exact,
        "pairwise (numpy)": abs(float(values.sum()) - exact) / exact,
        "Neumaier": abs(neumaier(values) - exact) / exact,
    }
    return out


# -- extremes -------------------------------------------------------------------------------------


def _row(name: str, check: str, passed: bool, detail: str) -> Dict[str, Any]:
    return {"case": name, "check": check, "passed": bool(passed), "detail": detail}


def extreme_grazing() -> List[Dict[str, Any]]:
    """Impact parameters within 1e-9 of contact, touching exactly, and just missing."""
    rows = []
    r = 0.02
    for label, delta in [("overlap 1e-9", 1e-9), ("overlap 1e-12", 1e-12), ("touching", 0.0), ("miss by 1e-9", -1e-9)]:
        b = 2 * r * (1 - delta)
        s = Scene()
        s.add_particle((-0.03, 0, 0), (250, 0, 0), r, STEEL)
        s.add_particle((0.03, b, 0), (-250, 0, 0), r, STEEL)
        s.run = s.run.replace(t_end=0.06 / 500 + 3 * contact_time(r), record_every=NO_FRAMES)
        for st, kw in [("rk4", {}), ("verlet", {}), ("dop853", {"rtol": 1e-10})]:
            out = attempt(s, stepper=st, dt=None, **kw)
            if not out["ok"]:
                rows.append(_row(f"grazing, {label}, {st}", "runs through", False, out["message"]))
                continue
            sm = out["summary"]
            v = np.array(sm["final_velocities"])
            deflection = float(np.abs(v[:, 1]).max())
            if delta < 0:
                ok = sm["contact_start"] is None and deflection == 0.0 and sm["max_energy_error"] == 0.0
                check = "no contact, velocities unchanged"
            else:
                ok = sm["max_energy_error"] < 1e-6 and deflection < 1e-3 and not out["nan_escaped"]
                check = "energy kept, deflection tiny"
            rows.append(
                _row(
                    f"grazing, {label}, {st}",
                    check,
                    ok,
                    f"contact {'none' if sm['contact_start'] is None else format(sm['contact_duration'] or 0.0, '.2e') + ' s'}, "
                    f"peak P {sm['peak_pressure']:.2e} Pa, |v_y| {deflection:.1e} m/s, ΔE/E {sm['max_energy_error']:.1e}",
                )
            )
    return rows


def extreme_sizes() -> List[Dict[str, Any]]:
    """The paper's example scaled to 1 μm and 1 m spheres: the model has no length scale
    besides r, so peaks must match and contact times scale with r."""
    rows = []
    base = attempt(pair_scene(250.0), stepper="dop853", rtol=1e-10, dt=None)["summary"]
    for r in (1e-6, 1.0):
        out = attempt(pair_scene(250.0, radius=r, gap=5e-4 * r / 0.02), stepper="dop853", rtol=1e-10, dt=None)
        auto = attempt(pair_scene(250.0, radius=r, gap=5e-4 * r / 0.02), stepper="rk4", dt=None)
        if not (out["ok"] and auto["ok"]):
            rows.append(_row(f"r = {r:g} m", "runs through", False, (out if not out["ok"] else auto)["message"]))
            continue
        s = out["summary"]
        dp = abs(s["peak_pressure"] / base["peak_pressure"] - 1)
        dd = (s["contact_duration"] / base["contact_duration"]) / (r / 0.02) - 1
        rows.append(
            _row(
                f"r = {r:g} m",
                "peak P as for r = 2 cm, contact time ∝ r",
                dp < 1e-8 and abs(dd) < 1e-8 and auto["summary"]["max_energy_error"] < 1e-9,
                f"peak P {s['peak_pressure']:.6e} Pa (rel. diff {dp:.1e}), contact {s['contact_duration']:.3e} s "
                f"(scaled diff {dd:.1e}); RK4 auto dt {auto['summary']['dt']:.2e} s, ΔE/E {auto['summary']['max_energy_error']:.1e}",
            )
        )
    return rows


def extreme_mass_ratio() -> List[Dict[str, Any]]:
    """A 0.2 mm sphere at 250 m/s on a 2 cm one at rest: mass ratio 10⁶."""
    rows = []
    r_small, r_big = 2e-4, 2e-2
    s = Scene()
    s.add_particle((-r_small - 1e-5, 0, 0), (250, 0, 0), r_small, STEEL)
    s.add_particle((r_big, 0, 0), (0, 0, 0), r_big, STEEL)
    s.run = s.run.replace(t_end=1e-5 / 250 + 4 * contact_time(r_small), record_every=NO_FRAMES)
    m = s.masses
    ratio = m[1] / m[0]
    v_elastic = 250 * (m[0] - m[1]) / (m[0] + m[1])
    for st, kw in [("rk4", {}), ("verlet", {}), ("dop853", {"rtol": 1e-10})]:
        out = attempt(s, stepper=st, dt=None, **kw)
        if not out["ok"]:
            rows.append(_row(f"mass ratio {ratio:.0e}, {st}", "runs through", False, out["message"]))
            continue
        sm = out["summary"]
        v = sm["final_velocities"]
        dv = abs(v[0][0] - v_elastic) / 250
        rows.append(
            _row(
                f"mass ratio {ratio:.2e}, {st}",
                "elastic rebound, momentum kept",
                dv < 1e-4 and sm["max_momentum_error"] < 1e-12 and sm["max_energy_error"] < 1e-4,
                f"small sphere {v[0][0]:.6f} m/s (elastic {v_elastic:.6f}), big {v[1][0]:.3e} m/s, "
                f"|Δp|/Σ|p| {sm['max_momentum_error']:.1e}, ΔE/E {sm['max_energy_error']:.1e}",
            )
        )
    return rows


def extreme_twelve() -> List[Dict[str, Any]]:
    """A sphere at rest with its 12 fcc neighbours arriving at once (and touching each other
    at the same instant): 36 simultaneous contacts, 12 of them on the centre."""
    rows = []
    r, v, gap = 0.01, 100.0, 1e-4
    d = 2 * r + gap
    dirs = []
    for a, b in [(0, 1), (0, 2), (1, 2)]:
        for sa in (1, -1):
            for sb in (1, -1):
                u = np.zeros(3)
                u[a], u[b] = sa, sb
                dirs.append(u / math.sqrt(2))
    s = Scene()
    s.add_particle((0, 0, 0), (0, 0, 0), r, STEEL)
    for u in dirs:
        s.add_particle(tuple(d * u), tuple(-v * u), r, STEEL)
    s.run = s.run.replace(t_end=gap / v + 3 * contact_time(r), record_every=NO_FRAMES)
    for st, kw in [("rk4", {}), ("verlet", {}), ("dop853", {"rtol": 1e-10})]:
        out = attempt(s, stepper=st, dt=None, **kw)
        if not out["ok"]:
            rows.append(_row(f"12 simultaneous contacts, {st}", "runs through", False, out["message"]))
            continue
        sm = out["summary"]
        run = out["run"]
        vel = np.array(sm["final_velocities"])
        speeds = np.linalg.norm(vel[1:], axis=1)
        spread = float(speeds.max() - speeds.min()) / v
        centre = float(np.abs(run.position[-1, 0]).max())
        rows.append(
            _row(
                f"12 simultaneous contacts, {st}",
                "centre stays put, symmetric rebound",
                centre < 1e-12 * r and spread < 1e-9 and sm["max_energy_error"] < 1e-4,
                f"centre moved {centre:.1e} m, rebound speeds {speeds.mean():.4f} ± {spread * v:.1e} m/s, "
                f"peak P {sm['peak_pressure']:.3e} Pa, ΔE/E {sm['max_energy_error']:.1e}",
            )
        )
    return rows


def extreme_copper() -> List[Dict[str, Any]]:
    """Steel at 250 m/s on copper at rest, equal radii."""
    rows = []
    s = pair_scene(0.0, materials=(STEEL, COPPER), speeds=(500.0, 0.0))
    for st, kw in [("rk4", {}), ("dop853", {"rtol": 1e-10})]:
        out = attempt(s, stepper=st, dt=None, record_every=20 if st == "rk4" else 1, **kw)
        if not out["ok"]:
            rows.append(_row(f"steel on copper, {st}", "runs through", False, out["message"]))
            continue
        sm, run = out["summary"], out["run"]
        m = s.masses
        v = np.array(sm["final_velocities"])[:, 0]
        p_ok = abs(m @ v - m[0] * 500.0) / (m[0] * 500.0)
        pk = run.pressure.max(axis=0)
        rho = (run.density / np.array([STEEL.density, COPPER.density])).max(axis=0)
        rows.append(
            _row(
                f"steel on copper, {st}",
                "runs through, momentum and energy kept",
                p_ok < 1e-12 and sm["max_energy_error"] < 1e-6,
                f"peak P steel {pk[0]:.3e} / copper {pk[1]:.3e} Pa (sampled), ρ/ρ0 {rho[0]:.4f} / {rho[1]:.4f}, "
                f"ΔT {sm['max_temperature_rise']:.1f} K, final v {v[0]:.2f} / {v[1]:.2f} m/s, ΔE/E {sm['max_energy_error']:.1e}",
            )
        )
    return rows


def extreme_wall() -> List[Dict[str, Any]]:
    """A sphere at rest pre-compressed against a wall (launched: its stored elastic energy
    becomes kinetic), and one pre-compressed between two walls (held: stays at rest)."""
    rows = []
    r, overlap = 0.01, 1e-3
    one = Scene()
    one.add_particle((r * (1 - overlap), 0, 0), (0, 0, 0), r, STEEL)
    one.add_wall((0, 0, 0), (1, 0, 0))
    one.allow_initial_overlap = True
    one.run = one.run.replace(t_end=4 * contact_time(r), record_every=NO_FRAMES)
    two = one.copy()
    two.add_wall((2 * r * (1 - overlap), 0, 0), (-1, 0, 0))
    for st, kw in [("rk4", {}), ("verlet", {}), ("dop853", {"rtol": 1e-10})]:
        out = attempt(one, stepper=st, dt=None, **kw)
        if not out["ok"]:
            rows.append(_row(f"pre-compressed on a wall, {st}", "runs through", False, out["message"]))
        else:
            sm, run = out["summary"], out["run"]
            ke = run.kinetic_energy[-1]
            u_end = run.internal_energy_total[-1]
            rows.append(
                _row(
                    f"pre-compressed on a wall, {st}",
                    "launched off the wall, kinetic energy = stored elastic energy",
                    sm["final_velocities"][0][0] > 0 and sm["max_energy_error"] < 1e-4 and sm["contact_end"] is not None,
                    f"leaves at {sm['final_velocities'][0][0]:.3f} m/s, kinetic {ke:.4e} J, U {u_end:.4e} J, "
                    f"ΔE/E_ref {sm['max_energy_error']:.1e} (E0 = 0: errors are relative to the elastic energy)",
                )
            )
        out = attempt(two, stepper=st, dt=None, **kw)
        if not out["ok"]:
            rows.append(_row(f"pre-compressed between two walls, {st}", "runs through", False, out["message"]))
        else:
            sm = out["summary"]
            vmax = float(np.abs(sm["final_velocities"][0]).max())
            rows.append(
                _row(
                    f"pre-compressed between two walls, {st}",
                    "stays at rest",
                    vmax < 1e-9,
                    f"|v| {vmax:.1e} m/s after {sm['steps']} steps, peak P {sm['peak_pressure']:.3e} Pa",
                )
            )
    return rows


def extreme_offset(offset: float = 1e6) -> List[Dict[str, Any]]:
    """The paper's example moved `offset` from the origin along each axis."""
    rows = []
    here = pair_scene(250.0)
    far = Scene()
    for x, v in zip(here.positions, here.velocities):
        far.add_particle(tuple(x + offset), tuple(v), 0.02, STEEL)
    far.run = here.run
    for st, kw in [("rk4", {}), ("verlet", {}), ("yoshida4", {}), ("dop853", {"rtol": 1e-10})]:
        a = attempt(here, stepper=st, dt=None, **kw)
        b = attempt(far, stepper=st, dt=None, **kw)
        if not (a["ok"] and b["ok"]):
            rows.append(_row(f"{offset:g} m offset, {st}", "runs through", False, (a if not a["ok"] else b)["message"]))
            continue
        sa, sb = a["summary"], b["summary"]
        dv = abs(sb["final_velocities"][0][0] - sa["final_velocities"][0][0]) / 250
        dp = abs(sb["peak_pressure"] / sa["peak_pressure"] - 1)
        rows.append(
            _row(
                f"{offset:g} m offset, {st}",
                "runs through; round-off loss measured (no pass threshold beyond 1e-3)",
                dv < 1e-3 and sb["max_energy_error"] < TOLERANCE,
                f"final v off by {dv:.1e} (rel.), peak P by {dp:.1e}; ΔE/E {sb['max_energy_error']:.1e} "
                f"vs {sa['max_energy_error']:.1e} at the origin",
            )
        )
    return rows


def extreme_trivial() -> List[Dict[str, Any]]:
    """t_end = 0, one particle."""
    rows = []
    out = attempt(Scene.paper(), t_end=0.0)
    ok = out["ok"] and out["summary"]["steps"] == 0 and out["run"].n_frames == 1 and not out["nan_escaped"]
    rows.append(_row("t_end = 0", "one frame, no step, finite summary", ok, _outcome_text(out) if not ok else
                     f"{out['run'].n_frames} frame, {out['summary']['steps']} steps, dt {out['summary']['dt']:.2e} s"))
    one = Scene()
    one.add_particle((0, 0, 0), (123.0, -4.0, 0.5), 0.01, STEEL)
    one.run = one.run.replace(t_end=1e-4, record_every=NO_FRAMES)
    for st, kw in [("rk4", {}), ("verlet", {}), ("dop853", {"rtol": 1e-10})]:
        out = attempt(one, stepper=st, dt=None, **kw)
        if not out["ok"]:
            rows.append(_row(f"one particle, {st}", "runs through", False, out["message"]))
            continue
        x = out["run"].position[-1, 0]
        exact = np.array([123.0, -4.0, 0.5]) * 1e-4
        err = float(np.abs(x - exact).max())
        # n rounded additions x += v dt: at most n half-ulps of |x| (plus the reference's own).
        bound = (out["summary"]["steps"] + 2) * 0.5 * np.finfo(float).eps * float(np.abs(exact).max())
        rows.append(
            _row(
                f"one particle, {st}",
                "straight line to round-off, energy exact",
                err <= bound and out["summary"]["max_energy_error"] == 0.0,
                f"{out['summary']['steps']} steps, position error {err:.1e} m (round-off bound {bound:.1e})",
            )
        )
    return rows


def extreme_million(n_side: int = 100, steps: int = 10) -> List[Dict[str, Any]]:
    """n_side³ particles on a lattice in free flight with random velocities."""
    rng = np.random.default_rng(11)
    n = n_side**3
    g = (np.arange(n_side) * 3e-3).astype(float)
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    vel = rng.uniform(-1.0, 1.0, size=(n, 3))
    s = Scene()
    t0 = time.perf_counter()
    s.add_particles(pos, vel, radii=1e-3, material=STEEL)
    build = time.perf_counter() - t0
    dt = s.auto_dt()
    s.run = s.run.replace(t_end=steps * dt, dt=dt, record_every=NO_FRAMES)
    out = attempt(s, stepper="verlet")
    if not out["ok"]:
        return [_row(f"{n:.0e} particles in free flight", "runs through", False, out["message"])]
    run, sm = out["run"], out["summary"]
    err = float(np.abs(run.position[-1] - (pos + vel * sm["t_end"])).max())
    bound = (steps + 2) * 0.5 * np.finfo(float).eps * float(np.abs(pos).max() + 1e-3)
    return [
        _row(
            f"{n:.0e} particles in free flight",
            "straight lines to round-off, no contact, energy and momentum exact",
            sm["contact_start"] is None and err <= bound and sm["max_energy_error"] == 0.0 and sm["max_momentum_error"] == 0.0,
            f"{steps} Verlet steps in {sm['wall_time']:.2f} s ({sm['neighbour_search']}), scene built in {build:.1f} s, "
            f"position error {err:.1e} m (round-off bound {bound:.1e})",
        )
    ]


def extremes(quick: bool = False) -> List[Dict[str, Any]]:
    rows: List[Dict[str, Any]] = []
    for f in (extreme_grazing, extreme_sizes, extreme_mass_ratio, extreme_twelve, extreme_copper,
              extreme_wall, extreme_offset, extreme_trivial):
        rows += f()
    rows += extreme_million(n_side=20 if quick else 100)
    return rows


# -- bad input ------------------------------------------------------------------------------------


def _garbage(rng: random.Random) -> str:
    pieces = ["[[particles]]", "[run]", "[[walls]]", "[[materials]]", "position = [0, 0, 0]", "radius = ",
              "material = 'steel-4340'", "dt = ", "nan", "inf", "-1", "0", "1e400", "'x'", "[1, 2]", "\"", "=",
              "\n", "velocity = [1, 2", "t_end = -0.0", "stepper = 'rk5'", "normal = [0, 0, 0]", "point = [0,0,0]"]
    return "".join(rng.choice(pieces) + rng.choice(["", " ", "\n"]) for _ in range(rng.randint(0, 12)))


def bad_input(cases: int = 2000) -> Dict[str, Any]:
    """Random malformed scene files and API arguments: each must raise SceneError (or
    TypeError for a wrong Python type) naming its field, never anything else; and failing
    runs with a log must not leave a half-written file."""
    rng = random.Random(1)
    counts = {"toml_ok": 0, "toml_scene_error": 0, "api_scene_error": 0, "other": 0}
    others: List[str] = []
    for _ in range(cases):
        text = _garbage(rng)
        try:
            Scene.from_toml_str(text)
            counts["toml_ok"] += 1
        except SceneError:
            counts["toml_scene_error"] += 1
        except Exception as e:  # noqa: BLE001 - anything else is a finding
            counts["other"] += 1
            others.append(f"{type(e).__name__}: {e}")
    bad_numbers = [math.nan, math.inf, -math.inf, -1.0, 0.0, -0.0, 5e-324]
    for _ in range(cases // 4):
        x = rng.choice(bad_numbers)
        which = rng.randrange(4)
        s = Scene()
        try:
            if which == 0:
                s.add_particle((0, 0, 0), (0, 0, 0), x, STEEL)
            elif which == 1:
                s.add_particle((0, 0, 0), (0, 0, 0), 0.01, STEEL, temperature=x)
            elif which == 2:
                s.add_particles(np.zeros((2, 3)), radii=np.array([0.01, x]), material=STEEL)
            else:
                STEEL.replace(density=x)
            counts["other"] += 1
            others.append(f"accepted {x!r} (case {which})")
        except SceneError as e:
            counts["api_scene_error"] += 1
            if not getattr(e, "field", None):
                counts["other"] += 1
                others.append(f"SceneError without a field: {e}")
        except Exception as e:  # noqa: BLE001
            counts["other"] += 1
            others.append(f"{type(e).__name__}: {e}")
    logs = _failing_logs()
    return {"cases": cases, "counts": counts, "others": others[:10], "logs": logs}


def _failing_logs() -> Dict[str, Any]:
    """A run that stops with NumericalError, logged to .npz and to .mcap."""
    scene = Scene.paper()
    out: Dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as d:
        npz = Path(d) / "fail.npz"
        try:
            simulate(scene, dt=2e-6, log=npz)
            out["npz"] = "the run did not fail"
        except NumericalError:
            out["npz"] = "no file" if not npz.exists() else f"left a file of {npz.stat().st_size} bytes"
        mcap = Path(d) / "fail.mcap"
        try:
            simulate(scene, dt=2e-6, log=mcap)
            out["mcap"] = "the run did not fail"
        except NumericalError as e:
            if not mcap.exists():
                out["mcap"] = "no file"
            else:
                info = _core.inspect_mcap(str(mcap))
                err = info.get("metadata", {}).get("error")
                out["mcap"] = (
                    f"valid MCAP ({mcap.stat().st_size} bytes) with the error recorded"
                    if err
                    else "valid MCAP, but no error record"
                )
                out["mcap_error"] = str(err)[:200]
                out["exception"] = str(e)
    return out


# -- report ---------------------------------------------------------------------------------------


def _atomic_write(path: Path, data: bytes) -> None:
    """Writes `path` via a temporary file in the same directory and a rename, so a crash or a
    full disk never leaves a half-written file in its place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError:
        return None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt: Any, fig: Any, path: Path) -> None:
    import io

    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    _atomic_write(path, buf.getvalue())


def plot_dt_sweep(plt: Any, sweep: Dict[str, Any], title: str, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(8, 5))
    for k, (label, c) in enumerate(sweep["configs"].items()):
        f = np.array([r["factor"] for r in c["rows"]])
        err = np.array([r["bare"]["summary"]["max_energy_error"] if r["bare"]["ok"] else np.nan for r in c["rows"]])
        fail = np.array([not r["bare"]["ok"] for r in c["rows"]])
        style = "-" if not c["events"] else "--"
        line, = ax.loglog(f, np.clip(err, 1e-17, None), style, marker="o", ms=3, label=label)
        if fail.any():
            ax.scatter(f[fail], np.full(fail.sum(), 3e2), marker="x", color=line.get_color(), zorder=3)
        if c["auto_dt"]:
            ax.axvline(c["auto_dt"] / sweep["tc"], color=line.get_color(), lw=0.6, ls=":")
    ax.axhline(TOLERANCE, color="k", lw=0.8)
    ax.text(sweep["factors"][0], TOLERANCE * 1.5, "default energy tolerance", fontsize=8)
    ax.set_xlabel("dt / t_c   (t_c = π r / 3c, the linearised contact half-period)")
    ax.set_ylabel("max |E − E0| / E_ref   (no tolerance)")
    ax.set_title(f"{title}: energy error against step size (× = stopped with an error; dotted = automatic dt)")
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7, ncol=2)
    _save(plt, fig, path)


def plot_velocity(plt: Any, rows: List[Dict[str, Any]], edge: Dict[str, Any], path: Path) -> None:
    v = np.array([r["speed"] for r in rows])
    ok = [r["rk4"]["ok"] for r in rows]
    s = [r["rk4"]["summary"] if r["rk4"]["ok"] else None for r in rows]
    fig, axs = plt.subplots(2, 2, figsize=(9, 6.5))
    axs[0, 0].plot(v[ok], [x["peak_pressure"] / 1e9 for x in s if x], "o-")
    axs[0, 0].set_ylabel("peak pressure [GPa]")
    axs[0, 1].plot(v[ok], [x["peak_density"] / STEEL.density for x in s if x], "o-")
    axs[0, 1].axhline(1 + edge["mu_max"], color="r", lw=0.8)
    axs[0, 1].text(v[0], 1 + edge["mu_max"] - 0.15, "EOS range ends (μ_max)", color="r", fontsize=8)
    axs[0, 1].set_ylabel("peak ρ/ρ0")
    axs[1, 0].semilogy(v[ok], [x["max_temperature_rise"] for x in s if x], "o-")
    axs[1, 0].set_ylabel("max temperature rise [K]")
    for st in ("rk4", "verlet"):
        m = [r.get(f"margin_{st}") for r in rows]
        axs[1, 1].semilogy(v, [x if x else np.nan for x in m], "o-", label=f"{st}: largest bounded dt / automatic dt")
    axs[1, 1].axhline(1, color="k", lw=0.8)
    axs[1, 1].legend(fontsize=7)
    for ax in axs.flat:
        ax.set_xlabel("speed of each sphere [m/s]")
        ax.axvline(edge["speed_fail"], color="r", lw=0.6, ls=":") if ax is not axs[1, 1] else None
    fig.suptitle(f"Head-on steel spheres (r = 2 cm): EosRangeError from {edge['speed_fail']:.0f} m/s each", fontsize=10)
    _save(plt, fig, path)


def plot_long(plt: Any, long: Dict[str, Any], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for st, r in long["runs"].items():
        ax.semilogy(r["time"] * 1e3, np.clip(r["error"], 1e-17, None), lw=0.8, label=f"{st} (max {r['max_error']:.1e})")
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("|E − E0| / E0 (sampled every %d steps)" % max(long["steps"] // 1000, 1))
    ax.set_title(f"Sphere bouncing between two walls: {long['steps']:.0e} steps of {long['dt']:.0e} s", fontsize=10)
    ax.legend(fontsize=8)
    _save(plt, fig, path)


def plot_roundoff(plt: Any, ro: Dict[str, Any], path: Path) -> None:
    fig, axs = plt.subplots(1, 2, figsize=(10, 4.2))
    for st, r in ro["runs"].items():
        for k, e in r["energy_error"].items():
            if k in ("exact (fsum)", "naive"):
                axs[0].semilogy(r["step"], np.clip(e, 1e-17, None), lw=0.9, label=f"{st}, {k}")
        axs[1].semilogy(r["step"], np.clip(r["momentum_error"], 1e-19, None), lw=0.9, label=st)
    axs[0].set_xlabel("step")
    axs[0].set_ylabel("|E − E0| / E0")
    axs[0].set_title(f"Energy error, {ro['n']} particles (projectile into a bed)", fontsize=9)
    axs[0].legend(fontsize=7)
    axs[1].set_xlabel("step")
    axs[1].set_ylabel("|Σp − Σp0| / Σ|p0|")
    axs[1].set_title("Momentum error growth", fontsize=9)
    axs[1].legend(fontsize=7)
    _save(plt, fig, path)


def _fmt_factor(f: Optional[float]) -> str:
    return "—" if f is None else f"{f:.3g}"


def _md_dt_sweep(name: str, sweep: Dict[str, Any], img: Optional[str]) -> List[str]:
    tc = sweep["tc"]
    out = [f"### {name}", ""]
    ref = sweep["reference"]
    out.append(
        f"t_c = {tc:.4g} s. Reference for final-velocity errors: DOP853 at rtol = 1e-11 "
        f"({'max ΔE/E %.1e' % ref['summary']['max_energy_error'] if ref['ok'] else ref['message']})."
    )
    out.append("")
    out.append("| stepper | largest bounded dt / t_c | largest bounded dt [s] | automatic dt [s] | margin | first failure (default tolerance) | without the tolerance, past the limit |")
    out.append("| --- | --- | --- | --- | --- | --- | --- |")
    for label, c in sweep["configs"].items():
        lim = c["limit_factor"]
        past = c["past_limit"]
        g = _outcome_text(past["guarded"]) if past else "none in the sweep"
        if past:
            b = past["bare"]
            bare = (
                f"finishes, max ΔE/E {b['summary']['max_energy_error']:.1e}, final v off by {b.get('velocity_error', float('nan')):.1e}"
                if b["ok"]
                else _outcome_text(b)
            )
        else:
            bare = "—"
        auto = c["auto_dt"]
        margin = c["margin"]
        auto_txt = f"{auto:.3g}" if auto else f"fails: {_outcome_text(c['auto'])}"
        out.append(
            f"| {label} | {_fmt_factor(lim)} | {'—' if lim is None else format(lim * tc, '.3g')} | {auto_txt} | "
            f"{'—' if margin is None else format(margin, '.3g') + '×'} | {g} | {bare} |"
        )
    out.append("")
    if img:
        out += [f"![{name}]({img})", ""]
    return out


def render(results: Dict[str, Any], images: Dict[str, str]) -> str:
    """docs/STABILITY.md from the suite's results."""
    L: List[str] = []
    add = L.extend
    meta = results["meta"]
    add([
        "# Numerical stability and hardening",
        "",
        f"Written by `thermodem stress` (`python/thermodem/stress.py`), thermodem {meta['version']} "
        f"(git {meta.get('revision', 'unknown')}), {'quick mode, ' if meta['quick'] else ''}{meta['wall']:.0f} s "
        f"on this machine (load average {meta.get('load', float('nan')):.1f} at the end). Every number below is "
        "measured by that command; rerun it to regenerate this page. Fast subsets run as tests "
        "(`tests/stress.rs`, `tests/python/test_stress.py`); the input fuzzers are `tests/fuzz_scene.rs` "
        "and `tests/python/test_fuzz_api.py`.",
        "",
        "Conventions. t_c = π r/(3 c_s0) is the linearised contact half-period (4.575 μs for the "
        "paper's spheres); a run is *bounded* when it finishes with the default energy tolerance "
        f"({TOLERANCE:g}): max |E − E0|/E_ref ≤ {TOLERANCE:g} at every step, where E_ref = max(|E0|, K0 + W0) "
        "is the initial energy or, when larger, the initial kinetic energy plus the elastic energy stored in "
        "the initial compression (a pre-compressed bed at rest has E0 = 0). The *largest bounded dt* is "
        "the largest dt below which every dt of the grid is bounded, refined by bisection; the *margin* is "
        "that dt over the automatic one (`auto_dt` for fixed steps, the rtol-derived step of event-driven "
        "runs).",
        "",
    ])
    add(["## Stability limits per stepper", ""])
    add(results["limits_summary"])
    add(["## dt sweeps past the stability limit", ""])
    add([
        "Each stepper runs at dt = f·t_c for every f of the grid twice: with the default energy tolerance "
        "(the guard a user gets), and with `energy_tolerance=None` (what the integrator itself does when "
        "nothing watches the energy). `+ events` is the event-driven variant (`events=True`: contact onsets, "
        "separations and pressure peaks located, free flight exact); `dopri5`/`dop853` are always event-driven "
        "and a given dt fixes their step.",
        "",
    ])
    add(_md_dt_sweep("The paper's example (two 2 cm steel spheres, ±250 m/s)", results["dt_paper"], images.get("dt_paper")))
    add(_md_dt_sweep(results["bed_name"], results["dt_bed"], images.get("dt_bed")))
    add(results["dt_notes"])
    add(["## Velocity sweep", ""])
    add(results["velocity_md"])
    if images.get("velocity"):
        add([f"![velocity sweep]({images['velocity']})", ""])
    add(["## Long runs", ""])
    add(results["long_md"])
    if images.get("long"):
        add([f"![long bounce]({images['long']})", ""])
    add(["## Round-off", ""])
    add(results["roundoff_md"])
    if images.get("roundoff"):
        add([f"![round-off]({images['roundoff']})", ""])
    add(["## Extremes", ""])
    add(["| case | checked | result | measured |", "| --- | --- | --- | --- |"])
    for r in results["extremes"]:
        add([f"| {r['case']} | {r['check']} | {'pass' if r['passed'] else '**FAIL**'} | {r['detail']} |"])
    add([""])
    add(results["extremes_notes"])
    add(["## Bad input", ""])
    add(results["bad_md"])
    add(["## Bugs found by this suite, and fixed", ""])
    add(BUGS)
    add(["## Open", ""])
    add(OPEN)
    return "\n".join(L) + "\n"


#: The bugs the stress suite and the fuzzers found, each fixed at its source with a test.
BUGS = [
    "| bug | symptom | fix | test |",
    "| --- | --- | --- | --- |",
    "| event-driven run hung when one step covered a whole contact | `events=True` with dt ≥ the contact time: the "
    "contact switched on at its onset was toggled off again at the same instant (its gap was ≥ 0 there), and the "
    "free flight switched it straight back on, forever | `events.rs::detect`: an active couple still closing at the "
    "step start is inside its contact; the separation is located in the step | `tests/stress.rs::events_step_longer_than_contact_terminates` |",
    "| event location restarted forever | two pressure peaks at V′ ≈ 0 (symmetric particles of a bed) each found "
    "\"earlier\" than the other at the same landing point | `events.rs::locate`: after a restart that cannot move "
    "the landing point, every flipped event happens there together | `tests/stress.rs::bed_event_driven_terminates` |",
    "| event-driven run made no progress past the limit | Yoshida4 + events at 0.3–0.5 t_c on the 108-sphere bed, "
    "no tolerance: a couple in a sliding mode at zero gap (its contact pushes it apart, its neighbours push it "
    "together) was switched on and off at instants 1e-19 s apart, millions of times | `events.rs` Zeno guard: after "
    "64 steps in a row cut to < 1e-9 of their length, the couples doing it are held in their state until a step of "
    "normal length is taken | `tests/stress.rs::event_chatter_at_zero_gap_terminates` |",
    "| Verlet and Yoshida4's automatic dt past their limit on pre-compressed beds | at `auto_dt` a pre-compressed "
    "bed in a box exceeded the default energy tolerance (force jumps at onsets under pressure, a first-order error "
    "per onset) | `run.rs::auto_dt_for`: dt/10 and dt/20 for them on scenes that may start compressed | "
    "`tests/stress.rs::auto_dt_for_symplectic_steppers_on_a_precompressed_bed` |",
    "| spheres passed through each other silently | a fixed dt longer than r/|v| jumped two approaching spheres past "
    "each other between two evaluations: perfect energy balance, no contact, a wrong result | `run.rs::check_step_length`: "
    "`NumericalError` (quantity `displacement`) when a step would move a particle by more than its radius | "
    "`tests/stress.rs::tunnelling_is_an_error` |",
    "| energy error of a pre-compressed bed was in joules | E0 = 0 (U = 0 at t = 0), so \"relative\" meant absolute: "
    "too strict for centimetre spheres, blind for micrometre ones | `run.rs::energy_reference`: errors relative to "
    "max(|E0|, K0 + W0), W0 the stored elastic energy | `tests/stress.rs::precompressed_energy_error_is_relative` |",
    "| energy-error stop named no particle | `EnergyDrift` carried only a time | it names the particle in the stiffest "
    "contact and its pressure; Python sets `particle`, `time`, `quantity` on every `NumericalError` | "
    "`tests/stress.rs::past_the_limit_errors_are_named`, `tests/python/test_stress.py` |",
    "| negative times in Yoshida4 errors | the triple jump's middle sub-step runs backwards, so a failure at t = 0 "
    "reported t < 0 | failures inside a step report a time in [t, t + dt] (`symplectic.rs`, `events.rs`) | "
    "`tests/stress.rs::past_the_limit_errors_are_named` |",
    "| `dt = NaN` in event-driven energy errors and summaries | `h_prop` is NaN between contact episodes | the step "
    "just taken; the summary's dt is the given dt or the largest step taken in contact | `tests/python/test_stress.py` |",
    "| wrong key blamed for a material without compression range | a large γ0 was reported as `s1 = 1.489` | all five "
    "cold-curve coefficients named with their values | `tests/fuzz_scene.rs` |",
    "| finite numbers whose products leave the float range accepted | sound_speed = 5e-309 (ρc² = 0), radius 1e-103 "
    "(V0 = 0), c_p = 5e-309 (T = U/0): NaN/inf in the run | subnormal values rejected; ρc², V0, m, m c_p checked, "
    "naming the fields | `tests/fuzz_scene.rs` |",
    "| a huge wall normal rejected as \"zero\" | |n| overflowed for components ~1e170 | normalised after scaling by "
    "the largest component | `tests/fuzz_scene.rs` |",
    "",
]

OPEN = [
    "* Positions far from the origin lose digits (see Extremes): at 10⁶ m the ulp is 1.2e-10 m and a 2 ns step "
    "of 250 m/s moves 5.7e-7 m, so each drift is rounded to ~2e-4 of itself. RK4 keeps its energy balance "
    "(the stage values are consistent) but the symplectic steppers' error grows 10–60×. Compensated "
    "(Kahan) position updates, or storing positions relative to a per-scene origin, would cure it; neither "
    "is done: keep scenes near the origin.",
    "* Symplectic steppers lose their advantage wherever forces jump: an already compressed sphere touching a "
    "new partner (dense beds) costs a first-order energy error per onset. Their automatic dt on scenes that may "
    "start compressed is therefore 10× (Verlet) and 20× (Yoshida4) below RK4's (`run.rs::auto_dt_for`), which "
    "puts it inside their bounded range (table above) at 10–20× the steps; RK4, or event-driven runs that land "
    "on the onsets, are the cheaper choice there.",
    "* With `energy_tolerance=None`, a dt past the limit can finish with finite but wrong numbers (and negative "
    "temperatures, U ≪ 0): the tolerance is the guard, and switching it off is the user's choice.",
    "* An absurd material (e.g. b = −3e20) makes the adaptive step collapse without end: the run does not hang "
    "forever in the sense of a loop (each step is progress), but it would take hours; a step-count or "
    "step-size floor relative to t_c would turn that into an error.",
    "",
]


def limits_summary(results: Dict[str, Any]) -> List[str]:
    out = ["| stepper | paper: largest bounded dt / t_c | margin over the automatic dt | bed: largest bounded dt / t_c | margin | past the limit |",
           "| --- | --- | --- | --- | --- | --- |"]
    for label in results["dt_paper"]["configs"]:
        a = results["dt_paper"]["configs"][label]
        b = results["dt_bed"]["configs"].get(label)
        past = a["past_limit"]
        kinds = sorted({
            r["guarded"]["error"] + (f" ({r['guarded']['quantity']})" if r["guarded"]["quantity"] else "")
            for r in a["rows"] + (b["rows"] if b else []) if not r["guarded"]["ok"]
        })
        mb = b["margin"] if b else None
        out.append(
            f"| {label} | {_fmt_factor(a['limit_factor'])} | {'—' if a['margin'] is None else format(a['margin'], '.3g') + '×'} | "
            f"{_fmt_factor(b['limit_factor']) if b else '—'} | {'—' if mb is None else format(mb, '.3g') + '×'} | "
            f"{', '.join(kinds) if kinds else 'none'} |"
        )
    out.append("")
    return out


def run_suite(
    quick: bool = False,
    long_steps: Optional[int] = None,
    log: Callable[[str], None] = lambda m: print(m, file=sys.stderr),
) -> Dict[str, Any]:
    """Runs every section; returns the results (plain data plus Run objects)."""
    t_start = time.perf_counter()
    res: Dict[str, Any] = {}
    factors = QUICK_FACTORS if quick else FULL_FACTORS
    log("dt sweep: the paper's example")
    res["dt_paper"] = dt_sweep(Scene.paper(), contact_time(0.02), factors, refine=2 if quick else 6)
    cells = (2, 2, 2) if quick else (3, 3, 3)
    bed = fcc_bed(cells)
    res["bed_name"] = (
        f"A pre-compressed fcc bed ({len(bed)} steel spheres, r = 1 mm, overlap 1e-4 of the diameter, "
        f"six walls, {bed.run.t_end:.2e} s = 4 t_c)"
    )
    log("dt sweep: " + res["bed_name"])
    # Down to 1e-4 t_c: the symplectic steppers' bounded range on this bed ends below 1e-3 t_c
    # (force jumps at onsets under pressure; their automatic dt is 10-20x below auto_dt).
    bed_factors = [1e-4] + [f for f in factors if f > 1e-4]
    res["dt_bed"] = dt_sweep(bed, contact_time(1e-3), bed_factors, refine=2 if quick else 5)
    res["limits_summary"] = limits_summary(res)
    res["dt_notes"] = dt_notes(res)
    log("velocity sweep")
    speeds = [100.0, 1000.0, 5000.0] if quick else SPEEDS
    res["velocity"] = velocity_sweep(speeds)
    res["eos_edge"] = eos_edge(iters=8 if quick else 24)
    res["velocity_md"] = velocity_md(res["velocity"], res["eos_edge"])
    steps = long_steps if long_steps is not None else (10**5 if quick else 10**7)
    log(f"long runs: {steps:.0e} steps per stepper")
    res["long"] = long_bounce(steps)
    res["long_md"] = long_md(res["long"])
    log("round-off")
    res["roundoff"] = roundoff(steps=2000 if quick else 20000, cells=3 if quick else 6, n_sum=10**4 if quick else 10**6)
    res["roundoff_md"] = roundoff_md(res["roundoff"])
    log("extremes")
    res["extremes"] = extremes(quick)
    res["extremes_notes"] = extremes_notes(res["extremes"])
    log("bad input")
    res["bad"] = bad_input(400 if quick else 4000)
    res["bad_md"] = bad_md(res["bad"])
    res["meta"] = {
        "version": _core.__version__,
        "revision": _git_revision(),
        "quick": quick,
        "wall": time.perf_counter() - t_start,
        "load": os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"),
    }
    return res


def _git_revision() -> str:
    """The source tree's git revision when the suite runs from a checkout, else "unknown"."""
    import subprocess

    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        )
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def dt_notes(res: Dict[str, Any]) -> List[str]:
    out = ["What happens past the limit, in every run of both sweeps:", ""]
    named = True
    nan = False
    kinds: Dict[str, int] = {}
    for sweep in (res["dt_paper"], res["dt_bed"]):
        for c in sweep["configs"].values():
            for r in c["rows"]:
                for key in ("guarded", "bare"):
                    o = r[key]
                    if o["ok"]:
                        nan |= o["nan_escaped"]
                    else:
                        named &= _named(o)
                        k = f"{o['error']} ({o['quantity']})"
                        kinds[k] = kinds.get(k, 0) + 1
    out.append(
        "* every stop is a `NumericalError` (or its subclass `EosRangeError`) naming the particle, a time in "
        f"the run and the quantity at fault: {'yes' if named else '**no**'}; counts: "
        + ", ".join(f"{k} × {v}" for k, v in sorted(kinds.items()))
        + "."
    )
    out.append(f"* a NaN in a finished run's summary: {'**yes**' if nan else 'never'}.")
    out.append(
        "* with the default tolerance, every run past the limit stops with an error; without it, runs either "
        "stop (EOS range, volume collapse, non-finite values, a step longer than a radius) or finish with "
        "finite numbers whose energy error is reported in the summary (`max_energy_error`), as in the last "
        "column of the tables."
    )
    out.append("")
    return out


def velocity_md(rows: List[Dict[str, Any]], edge: Dict[str, Any]) -> List[str]:
    out = [
        "Two 2 cm steel spheres head-on at ±v, 0.5 mm apart at t = 0. RK4 with the automatic dt and the "
        "default tolerance; DOP853 at rtol = 1e-10 (event-driven) as the reference for the peak pressure; "
        "the largest bounded fixed dt of RK4 and Verlet (bisection) against the automatic dt.",
        "",
        "| v [m/s] | peak P [GPa] | peak ρ/ρ0 | max ΔT [K] | contact [μs] | RK4 auto: ΔE/E | peak P vs DOP853 | automatic dt [s] | RK4 limit / auto | Verlet limit / auto |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        a = r["rk4"]
        if not a["ok"]:
            out.append(f"| {r['speed']:.0f} | {_outcome_text(a)} | | | | | | | | |")
            continue
        s = a["summary"]
        ref = r["dop853"]["summary"] if r["dop853"]["ok"] else None
        dp = abs(s["peak_pressure"] / ref["peak_pressure"] - 1) if ref else float("nan")
        out.append(
            f"| {r['speed']:.0f} | {s['peak_pressure'] / 1e9:.4g} | {s['peak_density'] / STEEL.density:.4f} | "
            f"{s['max_temperature_rise']:.4g} | {(s['contact_duration'] or 0) * 1e6:.3f} | {s['max_energy_error']:.1e} | "
            f"{dp:.1e} | {r['auto_dt']:.3g} | {_fmt_factor(r.get('margin_rk4'))} | {_fmt_factor(r.get('margin_verlet'))} |"
        )
    b = edge["below"]["summary"] if edge["below"]["ok"] else None
    out += [
        "",
        f"**Where the EOS's range ends.** Steel's cold curve stops being physical at μ_max = {edge['mu_max']:.6f} "
        f"(ρ = {edge['density_max']:.1f} kg/m³, `Material.mu_max`). Head-on at ±{edge['speed_ok']:.3f} m/s the "
        f"run still finishes (peak ρ = {b['peak_density']:.1f} kg/m³, peak P = {b['peak_pressure'] / 1e9:.1f} GPa); "
        f"from ±{edge['speed_fail']:.3f} m/s on it stops with `EosRangeError` (bisection, DOP853). Just past it "
        f"(1 % faster) every stepper stops cleanly:" if b else "",
        "",
    ]
    for st, o in edge["past"].items():
        out.append(f"* {st}: {'finishes (!)' if o['ok'] else o['error'] + ': ' + o['message']}")
    out += [
        "",
        "The temperature rises above a few thousand kelvin are the model's (T = T0 + U/(c_p m) with constant c_p, "
        "no melting); the numbers show the integration, not steel's physics, at those speeds.",
        "",
    ]
    return out


def long_md(long: Dict[str, Any]) -> List[str]:
    out = [
        f"A 2 cm steel sphere at 250 m/s between two walls 1 mm wider than its diameter, {long['steps']:.0e} fixed "
        f"steps of {long['dt']:g} s ({long['steps'] * long['dt'] * 1e3:.0f} ms), no events, no tolerance. Energy "
        "error sampled 1000 times; the maximum is over every step (the run's summary).",
        "",
        "| stepper | wall contacts | max ΔE/E | max, first half | max, second half | final | fitted drift [1/s] | wall time [s] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for st, r in long["runs"].items():
        out.append(
            f"| {st} | {r['contacts']} | {r['max_error']:.2e} | {r['max_first_half']:.2e} | {r['max_second_half']:.2e} | "
            f"{r['final_error']:.2e} | {r['drift_per_s']:.2e} | {r['wall']:.1f} |"
        )
    out += [
        "",
        "The symplectic steppers' error oscillates within each contact and returns to the same level after "
        "each: its maximum does not grow from the first half of the run to the second. RK4's error is tiny "
        "per contact but systematic, so it accumulates linearly (the fitted drift) — after 10⁷ steps still far "
        "below the symplectic steppers' bounded level at this dt.",
        "",
    ]
    return out


def roundoff_md(ro: Dict[str, Any]) -> List[str]:
    out = [
        f"A 3 mm projectile at 750 m/s into a free fcc bed ({ro['n']} spheres, no walls), {ro['steps']} steps of the "
        f"automatic dt ({ro['dt']:.3g} s). The per-particle energies of 100 recorded frames are summed four ways; "
        "the engine's own tracker uses Neumaier's compensated sum (`run.rs::compensated_sum`).",
        "",
        "| stepper | tracked max ΔE/E | max ΔE/E from the frames (exact sum) | summation error: naive | pairwise | Neumaier | max momentum error (frames) | tracked momentum error |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for st, r in ro["runs"].items():
        se = r["summation_error"]
        out.append(
            f"| {st} | {r['tracked_energy_error']:.2e} | {float(np.max(r['energy_error']['exact (fsum)'])):.2e} | "
            f"{se['naive']:.1e} | {se['pairwise (numpy)']:.1e} | {se['Neumaier']:.1e} | "
            f"{float(np.max(r['momentum_error'])):.1e} | {r['tracked_momentum_error']:.1e} |"
        )
    w = ro["wide"]
    out += [
        "",
        f"Where compensation pays: the kinetic energies of one 3 kg body at 1000 m/s and {w['n'] - 1:.0e} small spheres at "
        f"about 1 m/s, summed in order: naive {w['naive']:.1e}, pairwise {w['pairwise (numpy)']:.1e}, Neumaier "
        f"{w['Neumaier']:.1e} relative error.",
        "",
        f"Reading: at {ro['n']} particles every summation is within a few 1e-15 of exact, far below any "
        "stepper's energy error, so compensation changes nothing visible there. A naive sum's error grows "
        "with the number of terms and with the spread of their sizes (the last line); Neumaier's sum stays "
        "exact to the last bit at the cost of one extra add per term, once per step. Its real payoff is "
        "that the engine's energy error is the integrator's alone: with E0 and every tracked energy summed "
        "the same way, a state that does not change reports exactly 0 (free flight of 10⁶ particles, "
        "Extremes), and the 1e-13–1e-15 errors of DOP853 and small-dt RK4 are not summation noise. "
        "Momentum: pair forces cancel bitwise (`model.rs`), so the total momentum only carries the "
        "round-off of the per-particle force sums and of p += F dt; it grows like a random walk, staying "
        "near 1e-15 of Σ|p|.",
        "",
    ]
    return out


def extremes_notes(rows: List[Dict[str, Any]]) -> List[str]:
    failed = [r["case"] for r in rows if not r["passed"]]
    return [
        f"{len(rows) - len(failed)} of {len(rows)} checks pass" + (f"; failing: {', '.join(failed)}." if failed else "."),
        "",
    ]


def bad_md(bad: Dict[str, Any]) -> List[str]:
    c = bad["counts"]
    out = [
        f"* Scene loader, {bad['cases']} random documents built from scene fragments and malformed numbers: "
        f"{c['toml_scene_error']} rejected with `SceneError`, {c['toml_ok']} valid, {c['other']} anything else"
        + (f" ({'; '.join(bad['others'])})" if bad["others"] else "")
        + ". The proptest fuzzer (`tests/fuzz_scene.rs`: arbitrary text, spliced text, schema-shaped TOML, any "
        "f64 in every numeric key; each loaded scene also run fixed-step, event-driven and adaptive) checks no "
        "panic, no hang, finite summaries and that every rejected number is named by key and value.",
        f"* Python API, NaN/±inf/negative/zero/subnormal radii, temperatures, densities: {c['api_scene_error']} "
        "`SceneError`s, each with `field` set. `tests/python/test_fuzz_api.py` (hypothesis) covers every "
        "argument, wrong shapes and wrong dtypes.",
        f"* A failing run (paper, dt = 2 μs) logged to `.npz`: {bad['logs'].get('npz')}; to `.mcap`: "
        f"{bad['logs'].get('mcap')}. `Run.save` and this report write through a temporary file and a rename.",
        "",
    ]
    return out


def write_report(results: Dict[str, Any], out: Path, img_dir: Path, plots: bool = True) -> List[Path]:
    """Writes the figures (when matplotlib is there) and the markdown; returns the paths."""
    written: List[Path] = []
    images: Dict[str, str] = {}
    plt = _pyplot() if plots else None
    if plt is not None:
        rel = os.path.relpath(img_dir, out.parent)
        figs = [
            ("dt_paper", lambda p: plot_dt_sweep(plt, results["dt_paper"], "Paper's example", p)),
            ("dt_bed", lambda p: plot_dt_sweep(plt, results["dt_bed"], "Pre-compressed fcc bed", p)),
            ("velocity", lambda p: plot_velocity(plt, results["velocity"], results["eos_edge"], p)),
            ("long", lambda p: plot_long(plt, results["long"], p)),
            ("roundoff", lambda p: plot_roundoff(plt, results["roundoff"], p)),
        ]
        for name, draw in figs:
            p = img_dir / f"stability_{name}.png"
            draw(p)
            images[name] = f"{rel}/{p.name}"
            written.append(p)
    _atomic_write(out, render(results, images).encode())
    written.append(out)
    return written


# -- command line ---------------------------------------------------------------------------------


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "stress",
        help="run the numerical stress suite and write docs/STABILITY.md",
        description="Runs the stress suite (dt sweeps past the stability limit, velocity sweep to the "
        "EOS's range, 10^7-step bounce, round-off, extremes, bad input) and writes its report with "
        "figures. Takes about 10-20 minutes; --quick takes about one.",
    )
    p.add_argument("--out", default="docs/STABILITY.md", metavar="FILE", help="the report (default: docs/STABILITY.md)")
    p.add_argument("--img", default=None, metavar="DIR", help="directory of the PNGs (default: img/ beside the report)")
    p.add_argument("--quick", action="store_true", help="coarse grids and short runs (about a minute)")
    p.add_argument("--long-steps", type=int, default=None, metavar="N", help="steps of the long bounce runs (default 1e7, quick 1e5)")
    p.add_argument("--no-plots", action="store_true", help="no figures, even with matplotlib installed")
    p.set_defaults(func=_cmd_stress)


def _cmd_stress(args: argparse.Namespace) -> int:
    out = Path(args.out)
    img = Path(args.img) if args.img else out.parent / "img"
    if args.long_steps is not None and args.long_steps < 1:
        from .cli import _UserError

        raise _UserError(f"--long-steps must be >= 1, got {args.long_steps}")
    results = run_suite(quick=args.quick, long_steps=args.long_steps)
    for p in write_report(results, out, img, plots=not args.no_plots):
        print(f"wrote {p}")
    return 0
