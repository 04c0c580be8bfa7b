"""The work-precision benchmark: run time against error for every stepper, and the peers.

    thermodem bench work-precision [--out DIR] [--quick] [--peers DIR]

Two cases: the paper's example (`Scene.paper()`: two spheres, ±250 m/s, 25 μs; the force has a
kink at contact onset) and `chain3_close` of `benches/peers/model_ref.py` (three spheres in a
row, the middle one touching both neighbours at once; the force jumps when the already
compressed middle sphere touches the third).

Every thermodem configuration is swept:

* `rk4`, `verlet`, `yoshida4` with a fixed `dt` and no events;
* the same with `events=True`, over `dt` (for the orders) and over `rtol` with `dt=None`
  (the step per contact episode from the tolerance);
* `dopri5`, `dop853` over `rtol` (adaptive, event-driven), and `dop853` over a fixed `dt`
  with events (its order).

Errors are measured against the independent reference shipped with the package
(`thermodem/data/reference.json`: scipy DOP853 with event restarts at rtol = 1e-13, written by
the repository's `benches/peers/model_ref.py`), never against thermodem itself:

* `dv`: final-velocity error, max over particles of |v_i - v_ref,i|, relative to the impact
  speed (the largest initial particle speed, 250 m/s in both cases);
* `dP`: relative error of the peak pressure;
* `dE`: the run's max |E - E0|/E0 (tracked at every step, from the run summary).

The time is the whole `thermodem.simulate` call from Python (scene copy, settings, stepping,
the returned arrays), the median over repeats after one untimed warm-up call; frames are
recorded only at the start and the end (`record_every` = 10⁹) so recording is not what is
timed. The peers, when their directory is given (`--peers DIR` or $THERMODEM_PEERS: the
repository's `benches/peers`), run in the same process on the same cases, timed the same way
around their whole `run(case, ...)` call: a numba-jitted RK4 over dt (JIT compilation excluded
by a warm-up) and scipy's `solve_ivp` DOP853 with a Python right-hand side over rtol. They need
numba and scipy (`pip install 'thermodem[bench]'`); without them the thermodem part still runs.

Outputs in DIR: `work_precision_paper.png`, `work_precision_chain.png` (log-log, run time
against final-velocity error, one curve per method; needs matplotlib), `work_precision.csv`
(every point) and `work_precision.json` (headline, orders, environment).
"""

from __future__ import annotations

import argparse
import csv
import gc
import importlib
import importlib.resources
import json
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import _core
from ._core import Scene, ThermodemError
from ._run import simulate

#: The headline's thresholds: final-velocity error and max energy error.
GOAL_ERROR = 1e-8
GOAL_ENERGY = 1e-10
#: Errors below this are at the reference's and round-off's level: excluded from order fits.
ORDER_FLOOR = 1e-11
#: Frames are recorded every this many steps (plus the first and last): i.e. never.
RECORD_EVERY = 10**9

#: The reference solution, package data (`thermodem/data/reference.json`).
REFERENCE = "data/reference.json"
#: The cases of the reference that the benchmark uses.
REFERENCE_CASES = ("paper", "chain3_close")
#: The peers' modules, in their directory (`--peers DIR`).
PEER_MODULES = ("numba_rk4", "scipy_dop853", "model_ref")


# ------------------------------------------------------------------------------------ cases
@dataclass(frozen=True)
class Case:
    key: str  # file suffix and CSV key
    peer_case: str  # key of model_ref.CASES and reference.json
    title: str

    def scene(self) -> Scene:
        if self.key == "paper":
            return Scene.paper()
        # model_ref.CASES["chain3_close"]
        s = Scene()
        for x, v in ((0.0, 250.0), (0.045, 0.0), (0.0852, 0.0)):
            s.add_particle([x, 0.0, 0.0], [v, 0.0, 0.0], 0.02, "steel-4340", 293.15)
        s.run = s.run.replace(t_end=40e-6)
        return s


CASES = (
    Case("paper", "paper", "paper's example: 2 spheres, ±250 m/s, 25 μs (force kink at onset)"),
    Case(
        "chain",
        "chain3_close",
        "chain3_close: 3 spheres, 250 m/s onto two at rest, 40 μs (force jump at the 2nd onset)",
    ),
)


# ------------------------------------------------------------------------------------ series
@dataclass
class Series:
    """One curve: a method swept over one parameter."""

    method: str  # label in the table, CSV and legend
    family: str  # "thermodem" or "peer"
    param: str  # "dt" or "rtol"
    values: Dict[str, List[float]]  # per case key
    stepper: Optional[str] = None
    events: bool = False
    mode: str = ""  # "fixed", "events-dt", "events-rtol", "adaptive", "peer"

    def call(self, value: float) -> str:
        """The exact call of one point, for the report."""
        if self.family == "peer":
            mod = "numba_rk4" if "numba" in self.method else "scipy_dop853"
            return f"{mod}.run(case, {value:g})"
        kw = [f'stepper="{self.stepper}"']
        if self.param == "dt":
            kw.append(f"dt={value:g}")
        else:
            kw += ["dt=None", f"rtol={value:g}"]
        if self.events and self.stepper not in ("dopri5", "dop853"):
            kw.append("events=True")
        elif not self.events:
            kw.append("events=False")
        kw += [f"record_every={RECORD_EVERY:.0e}".replace("+0", ""), "energy_tolerance=None"]
        return f"td.simulate(scene, {', '.join(kw)})"


def _series(quick: bool) -> List[Series]:
    def pick(full: Sequence[float], short: Sequence[float]) -> List[float]:
        return list(short if quick else full)

    fixed = pick([2e-8, 1e-8, 5e-9, 2e-9, 1e-9, 5e-10, 2e-10, 1e-10], [1e-8, 5e-9, 2e-9])
    fixed_v = pick([1e-8, 5e-9, 2e-9, 1e-9, 5e-10, 2e-10, 1e-10, 5e-11], [1e-8, 5e-9, 2e-9])
    ev_dt = pick([2e-7, 1e-7, 5e-8, 2e-8, 1e-8, 5e-9, 2e-9], [1e-7, 5e-8, 2e-8])
    ev_dt_v = pick([2e-8, 1e-8, 5e-9, 2e-9, 1e-9, 5e-10, 2e-10], [1e-8, 5e-9, 2e-9])
    dop_dt = pick([1.2e-6, 1e-6, 8e-7, 6e-7, 4e-7, 3e-7, 2e-7], [1e-6, 6e-7, 4e-7])
    rtols = pick([10.0 ** -k for k in range(4, 14)], [1e-5, 1e-7, 1e-9])
    rtols_v = pick([10.0 ** -k for k in range(4, 12)], [1e-5, 1e-6, 1e-7])
    numba_dt = pick(
        [1e-8, 5e-9, 2e-9, 1e-9, 5e-10, 2e-10, 1e-10, 5e-11, 2e-11], [1e-8, 5e-9, 2e-9]
    )
    scipy_rtol = pick([10.0 ** -k for k in range(5, 15)], [1e-6, 1e-8, 1e-10])

    def both(v: List[float]) -> Dict[str, List[float]]:
        return {c.key: list(v) for c in CASES}

    out: List[Series] = []
    for st in ("rk4", "verlet", "yoshida4"):
        out.append(Series(f"{st} (fixed dt)", "thermodem", "dt",
                          both(fixed_v if st == "verlet" else fixed), st, False, "fixed"))
    for st in ("rk4", "verlet", "yoshida4"):
        out.append(Series(f"{st} + events (dt)", "thermodem", "dt",
                          both(ev_dt_v if st == "verlet" else ev_dt), st, True, "events-dt"))
    for st in ("rk4", "verlet", "yoshida4"):
        out.append(Series(f"{st} + events (rtol)", "thermodem", "rtol",
                          both(rtols_v if st == "verlet" else rtols), st, True, "events-rtol"))
    for st in ("dopri5", "dop853"):
        out.append(Series(f"{st} (rtol)", "thermodem", "rtol", both(rtols), st, True, "adaptive"))
    out.append(Series("dop853 + events (dt)", "thermodem", "dt", both(dop_dt), "dop853", True,
                      "events-dt"))
    out.append(Series("numba RK4 (dt)", "peer", "dt", both(numba_dt), mode="peer"))
    out.append(Series("scipy DOP853 (rtol)", "peer", "rtol", both(scipy_rtol), mode="peer"))
    return out


# ------------------------------------------------------------------------------------ points
@dataclass
class Point:
    case: str
    method: str
    family: str
    mode: str
    param: str
    value: float
    status: str = "ok"  # "ok" or the error's one-line message
    time_s: float = math.nan  # median of the timed repeats on the run's clock (`clock`)
    time_min_s: float = math.nan
    repeats: int = 0
    clock: str = "wall"  # "wall" (time.perf_counter) or "cpu" (time.process_time)
    wall_s: float = math.nan  # median wall time
    cpu_s: float = math.nan  # median CPU time of the process
    loop_s: float = math.nan  # thermodem: the stepping loop (summary wall_time); scipy: solve_ivp
    steps: int = 0
    evaluations: int = 0
    dv: float = math.nan
    dP: float = math.nan
    dE: float = math.nan
    call: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "ok"


@dataclass
class Budget:
    seconds: float  # keep repeating while the timed repeats add up to less than this
    min_repeats: int
    max_repeats: int


@dataclass
class Times:
    """Wall and process-CPU times of repeated calls."""

    wall: List[float] = field(default_factory=list)
    cpu: List[float] = field(default_factory=list)

    def add(self, fn: Callable[[], Any]) -> None:
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        c1, w1 = time.process_time(), time.perf_counter()
        self.wall.append(w1 - w0)
        self.cpu.append(c1 - c0)

    def set(self, p: "Point", clock: str, per_call: int = 1) -> None:
        p.clock = clock
        p.wall_s = statistics.median(self.wall)
        p.cpu_s = statistics.median(self.cpu)
        chosen = self.cpu if clock == "cpu" else self.wall
        p.time_s = statistics.median(chosen)
        p.time_min_s = min(chosen)
        p.repeats = len(chosen) * per_call


def _timed(fn: Callable[[], Any], budget: Budget) -> Tuple[Any, Times]:
    """One untimed warm-up call (its result is returned), then timed repeats, GC off."""
    result = fn()
    times = Times()
    enabled = gc.isenabled()
    gc.disable()
    try:
        while len(times.wall) < budget.max_repeats and (
            len(times.wall) < budget.min_repeats or sum(times.wall) < budget.seconds
        ):
            times.add(fn)
    finally:
        if enabled:
            gc.enable()
    return result, times


def _errors(v: Any, peak: float, ref: Dict[str, Any], v_impact: float) -> Tuple[float, float]:
    v = np.asarray(v, dtype=float).reshape(-1, 3)
    vr = np.asarray(ref["final_velocities"], dtype=float).reshape(-1, 3)
    dv = float(np.max(np.linalg.norm(v - vr, axis=1)) / v_impact)
    dP = abs(float(peak) / float(ref["peak_pressure"]) - 1.0)
    return dv, dP


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}"[:200]


def _thermodem_call(case: Case, s: Series, value: float) -> Callable[[], Any]:
    scene = case.scene()
    kw: Dict[str, Any] = dict(stepper=s.stepper, events=s.events, record_every=RECORD_EVERY,
                              energy_tolerance=None)
    if s.param == "dt":
        kw.update(dt=value, rtol=None)
    else:
        kw.update(dt=None, rtol=value)
    return lambda: simulate(scene, **kw)


def _thermodem_point(case: Case, s: Series, value: float, ref: Dict[str, Any],
                     budget: Budget, clock: str) -> Point:
    scene = case.scene()
    p = Point(case.key, s.method, s.family, s.mode, s.param, value, call=s.call(value))
    try:
        run, times = _timed(_thermodem_call(case, s, value), budget)
    except (ThermodemError, ValueError) as e:
        p.status = _one_line(e)
        return p
    sm = run.summary()
    v_impact = float(np.max(np.linalg.norm(scene.velocities, axis=1)))
    p.dv, p.dP = _errors(sm["final_velocities"], sm["peak_pressure"], ref, v_impact)
    p.dE = float(sm["max_energy_error"])
    p.steps = int(sm["steps"])
    p.evaluations = int(sm.get("evaluations", 0))
    p.loop_s = float(sm["wall_time"])
    times.set(p, clock)
    return p


class Peers:
    """The peer solvers of `benches/peers`, imported if their dependencies are there."""

    def __init__(self, peers_dir: Optional[Path]) -> None:
        self.numba: Any = None
        self.scipy: Any = None
        self.model_ref: Any = None
        self.missing: Dict[str, str] = {}
        msg = None
        if peers_dir is None:
            msg = "no peers directory given: --peers DIR or $THERMODEM_PEERS, the repository's benches/peers"
        elif not all((peers_dir / f"{m}.py").is_file() for m in PEER_MODULES):
            msg = (f"benches/peers not found: {peers_dir} lacks one of "
                   f"{', '.join(m + '.py' for m in PEER_MODULES)}")
        if msg is not None:
            self.missing = {"numba RK4 (dt)": msg, "scipy DOP853 (rtol)": msg}
            return
        if str(peers_dir) not in sys.path:
            sys.path.insert(0, str(peers_dir))
        for label, mod in (("scipy DOP853 (rtol)", "scipy_dop853"), ("numba RK4 (dt)", "numba_rk4")):
            try:
                m = importlib.import_module(mod)
            except ImportError as e:
                self.missing[label] = str(e)
                continue
            if mod == "numba_rk4":
                self.numba = m
                m.warmup()  # JIT compilation, excluded from every timing
            else:
                self.scipy = m
        try:
            self.model_ref = importlib.import_module("model_ref")
        except ImportError:
            pass

    def available(self, method: str) -> bool:
        return method not in self.missing

    def call(self, case: Case, s: Series, value: float) -> Callable[[], Any]:
        if "numba" in s.method:
            return lambda: self.numba.run(case.peer_case, value)
        return lambda: self.scipy.run(case.peer_case, value)

    def point(self, case: Case, s: Series, value: float, ref: Dict[str, Any],
              budget: Budget, clock: str) -> Point:
        p = Point(case.key, s.method, s.family, s.mode, s.param, value, call=s.call(value))
        v_impact = float(np.max(np.linalg.norm(case.scene().velocities, axis=1)))
        t_end = float(case.scene().run.t_end)
        try:
            if "numba" in s.method:
                (v, peak, de), times = _timed(lambda: self.numba.run(case.peer_case, value), budget)
                p.steps = max(1, int(round(t_end / value)))
                p.evaluations = 4 * p.steps
                p.loop_s = math.nan
            else:
                (v, peak, de, sol), times = _timed(
                    lambda: self.scipy.run(case.peer_case, value, return_solution=True), budget
                )
                p.steps = int(len(sol.t) - 1)
                p.evaluations = int(sol.nfev)
                p.loop_s = float(sol.wall_solve)
        except Exception as e:  # a peer failing at some setting is a result, not a crash
            p.status = _one_line(e)
            return p
        p.dv, p.dP = _errors(v, peak, ref, v_impact)
        p.dE = float(de)
        times.set(p, clock)
        return p


# ------------------------------------------------------------------------------------ analysis
def fit_order(points: Sequence[Point], attr: str) -> Optional[Tuple[float, float, float, int]]:
    """Least-squares slope of log(error) on log(dt) over the points with floor < error < 1e-2:
    (order, dt_min, dt_max, points used), or None with fewer than 3 such points."""
    use = [p for p in points if p.ok and ORDER_FLOOR < getattr(p, attr) < 1e-2]
    if len(use) < 3:
        return None
    x = np.log([p.value for p in use])
    y = np.log([getattr(p, attr) for p in use])
    slope = float(np.polyfit(x, y, 1)[0])
    return slope, min(p.value for p in use), max(p.value for p in use), len(use)


def time_at_error(points: Sequence[Point], goal: float = GOAL_ERROR,
                  energy: Optional[float] = None) -> Dict[str, Any]:
    """A series' time at final-velocity error `goal`: the cheapest measured point meeting it
    (and `energy`, when given), and the time interpolated on the log-log curve (points in
    order of refinement: dt or rtol decreasing) between the last point above `goal` and the
    first one meeting it."""
    pts = sorted((p for p in points if p.ok), key=lambda p: -p.value)
    meets = [p for p in pts if p.dv <= goal and (energy is None or p.dE <= energy)]
    out: Dict[str, Any] = {"cheapest": None, "interpolated_s": None, "bracket": []}
    if not meets:
        return out
    best = min(meets, key=lambda p: p.time_s)
    out["cheapest"] = best
    first = next(k for k, p in enumerate(pts) if p.dv <= goal and (energy is None or p.dE <= energy))
    out["bracket"] = pts[max(first - 1, 0):first + 1]
    if best not in out["bracket"]:
        out["bracket"].append(best)
    if first == 0:
        out["interpolated_s"] = pts[0].time_s
    else:
        a, b = pts[first - 1], pts[first]
        la, lb = math.log(max(a.dv, 1e-300)), math.log(max(b.dv, 1e-300))
        if la == lb:
            out["interpolated_s"] = b.time_s
        else:
            w = (math.log(goal) - la) / (lb - la)
            out["interpolated_s"] = math.exp(
                math.log(a.time_s) + w * (math.log(b.time_s) - math.log(a.time_s))
            )
    return out


def headline(points: Sequence[Point], case: str = "paper") -> Dict[str, Any]:
    """The fastest thermodem configuration at dv ≤ 1e-8 with dE ≤ 1e-10 on `case`, against the
    peers' time at dv = 1e-8 (interpolated on their curves, and their cheapest point)."""
    mine = [p for p in points if p.case == case and p.family == "thermodem"]
    best = time_at_error(mine, GOAL_ERROR, GOAL_ENERGY)["cheapest"]
    by_tol = time_at_error([p for p in mine if p.param == "rtol"], GOAL_ERROR,
                           GOAL_ENERGY)["cheapest"]
    out: Dict[str, Any] = {"case": case, "goal_dv": GOAL_ERROR, "goal_dE": GOAL_ENERGY,
                           "thermodem": None, "thermodem_rtol": None, "peers": {}}
    if best is None:
        return out
    out["thermodem"] = asdict(best)
    out["thermodem_rtol"] = None if by_tol is None else asdict(by_tol)
    meets = sorted((p for p in mine if p.ok and p.dv <= GOAL_ERROR and p.dE <= GOAL_ENERGY),
                   key=lambda p: p.time_s)
    out["candidates"] = [asdict(p) for p in meets[:3]]
    for method in ("numba RK4 (dt)", "scipy DOP853 (rtol)"):
        pts = [p for p in points if p.case == case and p.method == method]
        if not pts:
            continue
        t = time_at_error(pts)
        c = t["cheapest"]
        out["peers"][method] = {
            "interpolated_s": t["interpolated_s"],
            "cheapest": None if c is None else asdict(c),
            "ratio_interpolated": None if t["interpolated_s"] is None
            else t["interpolated_s"] / best.time_s,
            "ratio_cheapest": None if c is None else c.time_s / best.time_s,
            "bracket": [asdict(p) for p in t["bracket"]],
        }
    return out


def confirm(points: Sequence[Point], h: Dict[str, Any], series: Sequence[Series],
            peers: "Peers", rounds: int, inner: int, clock: str) -> Dict[str, Any]:
    """Re-times the headline's points in alternating rounds, so that thermodem and the peers
    see the same machine load: per round, each thermodem point `inner` times (median kept)
    and each peer point once. Returns the headline recomputed from the medians over rounds."""
    if h["thermodem"] is None:
        return h
    case = next(c for c in CASES if c.key == h["case"])
    by_method = {s.method: s for s in series}
    wanted = list(h["candidates"]) + ([h["thermodem_rtol"]] if h["thermodem_rtol"] else [])
    for r in h["peers"].values():
        wanted += r["bracket"]
    keys = []
    for d in wanted:
        k = (d["method"], d["value"])
        if k not in keys:
            keys.append(k)
    calls = {}
    for m, v in keys:
        s = by_method[m]
        calls[(m, v)] = peers.call(case, s, v) if s.family == "peer" else \
            _thermodem_call(case, s, v)
    times: Dict[Tuple[str, float], Times] = {k: Times() for k in keys}
    enabled = gc.isenabled()
    gc.disable()
    try:
        for f in calls.values():
            f()  # warm-up
        for _ in range(rounds):
            for k, f in calls.items():
                n = 1 if by_method[k[0]].family == "peer" else inner
                inner_times = Times()
                for _ in range(n):
                    inner_times.add(f)
                times[k].wall.append(statistics.median(inner_times.wall))
                times[k].cpu.append(statistics.median(inner_times.cpu))
    finally:
        if enabled:
            gc.enable()
    new_points = []
    for p in points:
        k = (p.method, p.value)
        if p.case == case.key and k in times:
            q = Point(**asdict(p))
            times[k].set(q, clock, 1 if p.family == "peer" else inner)
            new_points.append(q)
    # Only the re-timed points take part: the fastest thermodem point and the peers' brackets.
    out = headline(new_points, case.key)
    for m, r in h["peers"].items():
        out["peers"].setdefault(m, r)  # a peer that never met the goal: nothing to re-time
    out["confirmed"] = {"rounds": rounds, "inner": inner, "clock": clock}
    other = "cpu" if clock == "wall" else "wall"
    alt = headline(with_clock(new_points, other), case.key)
    out["other_clock"] = {
        "clock": other,
        "thermodem_s": None if alt["thermodem"] is None else alt["thermodem"]["time_s"],
        "ratios_interpolated": {m: r["ratio_interpolated"] for m, r in alt["peers"].items()},
        "ratios_cheapest": {m: r["ratio_cheapest"] for m, r in alt["peers"].items()},
    }
    return out


def with_clock(points: Sequence[Point], clock: str) -> List[Point]:
    """Copies of `points` timed on the other clock."""
    out = []
    for p in points:
        q = Point(**asdict(p))
        q.clock, q.time_s = clock, (p.cpu_s if clock == "cpu" else p.wall_s)
        out.append(q)
    return out


# ------------------------------------------------------------------------------------ output
def _e(x: float) -> str:
    return "      -" if not math.isfinite(x) else f"{x:9.2e}"


def format_table(points: Sequence[Point], case: Case) -> str:
    rows = [p for p in points if p.case == case.key]
    w = max([len(p.method) for p in rows] + [6])
    clock = rows[0].clock if rows else "wall"
    head = (f"{'method':<{w}}  {'param':>12}  {'steps':>8}  {'evals':>8}  {clock + ' [s]':>9}  "
            f"{'dv_rel':>9}  {'dP_rel':>9}  {'max dE/E':>9}")
    lines = [f"== {case.key}: {case.title}", head, "-" * len(head)]
    for p in rows:
        par = f"{p.param}={p.value:.3g}".replace("e-0", "e-")
        if not p.ok:
            lines.append(f"{p.method:<{w}}  {par:>12}  failed: {p.status}")
            continue
        lines.append(
            f"{p.method:<{w}}  {par:>12}  {p.steps:>8}  {p.evaluations:>8}  {_e(p.time_s)}  "
            f"{_e(p.dv)}  {_e(p.dP)}  {_e(p.dE)}"
        )
    return "\n".join(lines)


def format_orders(orders: List[Dict[str, Any]]) -> str:
    w = max([len(o["method"]) for o in orders] + [6])
    lines = [
        f"Convergence orders (least-squares slope of log error on log dt, points with "
        f"{ORDER_FLOOR:.0e} < error < 1e-2)",
        f"{'case':<6}  {'method':<{w}}  {'order(dv)':>9}  {'order(dP)':>9}  dt range",
    ]
    for o in orders:
        def f(k: str) -> str:
            return "      -" if o[k] is None else f"{o[k]:9.2f}"
        lines.append(f"{o['case']:<6}  {o['method']:<{w}}  {f('order_dv')}  {f('order_dP')}  "
                     f"{o['dt_range']}")
    return "\n".join(lines)


def format_headline(h: Dict[str, Any]) -> str:
    if h["thermodem"] is None:
        return (f"Headline ({h['case']}): no thermodem point reached dv ≤ {h['goal_dv']:g} "
                f"with dE ≤ {h['goal_dE']:g} (try without --quick)")
    b = h["thermodem"]
    lines = [
        f"Headline ({h['case']}, dv ≤ {h['goal_dv']:g}, thermodem also dE ≤ {h['goal_dE']:g}):",
        f"  fastest thermodem: {b['method']} at {b['param']} = {b['value']:g}: "
        f"{b['time_s'] * 1e6:.1f} μs (median of {b['repeats']}), dv {b['dv']:.2e}, "
        f"dP {b['dP']:.2e}, dE {b['dE']:.2e}",
        f"    {b['call']}",
    ]
    t = h.get("thermodem_rtol")
    if t is not None and t["call"] != b["call"]:
        lines += [
            f"  fastest tolerance-driven (dt=None): {t['method']} at rtol = {t['value']:g}: "
            f"{t['time_s'] * 1e6:.1f} μs, dv {t['dv']:.2e}, dE {t['dE']:.2e} "
            f"({t['time_s'] / b['time_s']:.2f}x the fastest)",
            f"    {t['call']}",
        ]
    for m, r in h["peers"].items():
        c = r["cheapest"]
        if r["interpolated_s"] is None:
            lines.append(f"  {m}: never reached dv ≤ {h['goal_dv']:g}")
            continue
        lines.append(
            f"  {m}: {r['interpolated_s'] * 1e3:.3f} ms interpolated at dv = {h['goal_dv']:g} "
            f"-> {r['ratio_interpolated']:.0f}x; cheapest point meeting it "
            f"({c['param']} = {c['value']:g}, dv {c['dv']:.2e}): {c['time_s'] * 1e3:.3f} ms "
            f"-> {r['ratio_cheapest']:.0f}x"
        )
    o = h.get("other_clock")
    if o is not None and o["ratios_interpolated"]:
        lines.append(f"  the same calls on the {o['clock']} clock: thermodem "
                     f"{o['thermodem_s'] * 1e6:.1f} μs; " + "; ".join(
                         f"{m} {r:.0f}x interpolated, {o['ratios_cheapest'][m]:.0f}x cheapest"
                         for m, r in o["ratios_interpolated"].items() if r is not None))
    c = h.get("confirmed")
    lines.append(
        f"  {'wall' if b['clock'] == 'wall' else 'process CPU'} times: "
        + ("medians of the sweep" if c is None else
           f"re-measured in {c['rounds']} alternating rounds (thermodem {c['inner']} "
           "calls per round, peers 1), medians")
        + "; interpolated = the peer's time on its log-log curve (dt or rtol decreasing) between "
        "its last point above the goal and its first point meeting it"
    )
    return "\n".join(lines)


_STYLE = {
    "fixed": ":",
    "events-dt": "--",
    "events-rtol": "-",
    "adaptive": "-",
    "peer": "-",
}
_COLOUR = {"rk4": "C0", "verlet": "C1", "yoshida4": "C2", "dopri5": "C3", "dop853": "C4"}


def plot(points: Sequence[Point], case: Case, series: Sequence[Series], path: Path,
         h: Optional[Dict[str, Any]] = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    floor = 1e-16
    fig, ax = plt.subplots(figsize=(10.0, 6.4))
    for s in series:
        pts = sorted((p for p in points if p.case == case.key and p.method == s.method and p.ok),
                     key=lambda p: -p.value)
        if not pts:
            continue
        x = [max(p.dv, floor) for p in pts]
        y = [p.time_s for p in pts]
        if s.family == "peer":
            colour, marker = ("black", "s") if "numba" in s.method else ("0.55", "D")
            lw = 2.2
        else:
            colour = _COLOUR.get(s.stepper or "", "C7")
            marker = {"fixed": "x", "events-dt": "^", "events-rtol": "o", "adaptive": "o"}[s.mode]
            lw = 2.2 if s.mode == "adaptive" else 1.4
        ax.loglog(x, y, _STYLE[s.mode], color=colour, marker=marker, lw=lw, ms=5,
                  label=s.method)
    if case.key == "paper":
        ax.axvline(GOAL_ERROR, color="0.8", lw=1.0, zorder=0)
        ax.text(GOAL_ERROR, ax.get_ylim()[1], " goal: 1e-8", color="0.5", va="top", fontsize=8)
    ax.set_xlabel("final-velocity error (max over particles, relative to the impact speed)")
    clock = next((p.clock for p in points if p.case == case.key), "wall")
    ax.set_ylabel(f"{'wall' if clock == 'wall' else 'CPU'} time of the whole call from Python "
                  "[s] (median)")
    title = f"Work-precision: {case.title}"
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="major", alpha=0.35)
    ax.grid(True, which="minor", alpha=0.1)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8, frameon=False)
    fig.text(0.01, 0.01, "dotted: fixed dt, no events; dashed: events, fixed dt; solid: "
             "events, step from rtol / adaptive; errors below 1e-16 drawn at 1e-16",
             fontsize=7, color="0.4")
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_csv(points: Sequence[Point], path: Path) -> Path:
    names = [f for f in Point.__dataclass_fields__]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for p in points:
            w.writerow([repr(v) if isinstance(v, float) else v for v in (getattr(p, n) for n in names)])
    return path


def read_csv(path: Path) -> List[Point]:
    """The points of a `work_precision.csv`."""
    out = []
    with open(path, newline="") as fh:
        for row in csv.DictReader(fh):
            kw: Dict[str, Any] = {}
            for name, f in Point.__dataclass_fields__.items():
                t = f.type if isinstance(f.type, str) else f.type.__name__
                v = row[name]
                kw[name] = float(v) if t == "float" else int(v) if t == "int" else v
            out.append(Point(**kw))
    return out


# ------------------------------------------------------------------------------------ driver
def peers_from(arg: Optional[str]) -> Optional[Path]:
    """The peers' directory: `arg` (--peers), else $THERMODEM_PEERS, else None (no peers)."""
    given = arg if arg else os.environ.get("THERMODEM_PEERS")
    return Path(given) if given else None


def load_reference() -> Tuple[Dict[str, Dict[str, Any]], str]:
    """The reference's cases used here, and where they come from (for the report)."""
    text = importlib.resources.files(__package__).joinpath(REFERENCE).read_text(encoding="utf-8")
    data = json.loads(text)
    return {k: data[k] for k in REFERENCE_CASES}, f"thermodem/{REFERENCE}"


def environment() -> Dict[str, Any]:
    env: Dict[str, Any] = {
        "thermodem": _core.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    env["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    for mod in ("numba", "scipy", "matplotlib"):
        try:
            env[mod] = importlib.import_module(mod).__version__
        except ImportError:
            env[mod] = None
    return env


def run(out: Path, quick: bool = False, peers_dir: Optional[Path] = None,
        log: Callable[[str], None] = print, clock: str = "wall") -> Dict[str, Any]:
    """Runs the benchmark, writes its files into `out` and returns what it found. The peers
    run when `peers_dir` (the repository's `benches/peers`) is given. `clock` is what
    `time_s` (table, plots, headline) measures: "wall" (perf_counter) or "cpu" (process_time,
    for a machine shared with other work); both are in the CSV."""
    if clock not in ("wall", "cpu"):
        raise ValueError(f"clock: expected 'wall' or 'cpu', got {clock!r}")
    out.mkdir(parents=True, exist_ok=True)
    refs, ref_source = load_reference()
    budget = Budget(0.02, 1, 3) if quick else Budget(0.5, 5, 201)
    peer_budget = Budget(0.02, 1, 3) if quick else Budget(1.0, 3, 21)
    peers = Peers(peers_dir)
    series = _series(quick)
    points: List[Point] = []
    log(f"thermodem {_core.__version__} work-precision benchmark{' (quick)' if quick else ''}; "
        f"reference: {ref_source}; clock: {clock}"
        + (f"; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs"
           if hasattr(os, "getloadavg") else ""))
    for m, why in peers.missing.items():
        log(f"  {m}: skipped ({why})")
    t_start = time.perf_counter()
    for case in CASES:
        ref = refs[case.peer_case]
        for s in series:
            if s.family == "peer" and not peers.available(s.method):
                continue
            for value in s.values[case.key]:
                if s.family == "peer":
                    p = peers.point(case, s, value, ref, peer_budget, clock)
                else:
                    p = _thermodem_point(case, s, value, ref, budget, clock)
                points.append(p)
        log("")
        log(format_table(points, case))
    orders = []
    for case in CASES:
        for s in series:
            if s.param != "dt":
                continue
            pts = [p for p in points if p.case == case.key and p.method == s.method]
            if not pts:
                continue
            fv, fp = fit_order(pts, "dv"), fit_order(pts, "dP")
            rng = [f for f in (fv, fp) if f is not None]
            orders.append({
                "case": case.key,
                "method": s.method,
                "order_dv": None if fv is None else fv[0],
                "order_dP": None if fp is None else fp[0],
                "dt_range": "-" if not rng else
                f"{min(f[1] for f in rng):.0e} .. {max(f[2] for f in rng):.0e} s",
            })
    log("")
    log(format_orders(orders))
    h = h_sweep = headline(points, "paper")
    if h["thermodem"] is not None and h["peers"]:
        h = confirm(points, h, series, peers, rounds=1 if quick else 15,
                    inner=1 if quick else 21, clock=clock)
    log("")
    log(format_headline(h))
    files = [write_csv(points, out / "work_precision.csv")]
    try:
        import matplotlib  # noqa: F401

        for case in CASES:
            files.append(plot(points, case, series, out / f"work_precision_{case.key}.png", h))
    except ImportError:
        log("matplotlib is not installed: no PNG (pip install 'thermodem[bench]')")
    result = {
        "quick": quick,
        "clock": clock,
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "reference": ref_source,
        "environment": environment(),
        "headline": h,
        "headline_sweep": h_sweep,
        "orders": orders,
        "skipped_peers": peers.missing,
        "elapsed_s": time.perf_counter() - t_start,
    }
    with open(out / "work_precision.json", "w") as fh:
        json.dump(result, fh, indent=1, default=float)
    files.append(out / "work_precision.json")
    log("")
    for f in files:
        log(f"wrote {f}")
    return {"points": points, "orders": orders, "headline": h, "files": files}


# ------------------------------------------------------------------------------------ CLI
def add_parser(sub: Any) -> None:
    """Registers `thermodem bench work-precision` on the CLI's subparsers."""
    bench = sub.add_parser("bench", help="benchmarks", description="Benchmarks.")
    which = bench.add_subparsers(dest="benchmark", metavar="BENCHMARK")
    which.required = True
    wp = which.add_parser(
        "work-precision",
        help="run time against error of every stepper, with the numba and scipy peers",
        description="Sweeps every stepper over dt or rtol on the paper's example and a "
        "3-sphere chain, measures errors against the independent reference shipped with the "
        "package, times each whole call from Python, and prints a table, the convergence "
        "orders and the headline; writes PNGs, a CSV and a JSON. With --peers DIR (the "
        "repository's benches/peers) the numba and scipy peers run beside it; they need "
        "`pip install 'thermodem[bench]'`.",
    )
    wp.add_argument("--out", metavar="DIR", default="work-precision",
                    help="output directory (default: ./work-precision)")
    _common_options(wp, None)
    wp.set_defaults(func=_cmd_work_precision)


def _common_options(p: argparse.ArgumentParser, default_peers: Optional[str]) -> None:
    p.add_argument("--peers", metavar="DIR", default=default_peers,
                   help="directory of the peer solvers (the repository's benches/peers; default: "
                   + (default_peers if default_peers else "$THERMODEM_PEERS, else no peers") + ")")
    p.add_argument("--quick", action="store_true",
                   help="a few points per curve and one repeat: a smoke test, not a measurement")
    p.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                   help="what the table, plots and headline time: wall-clock (default) or the "
                   "process's CPU time (for a machine shared with other work); the CSV has both")


def _cmd_work_precision(args: argparse.Namespace) -> int:
    run(Path(args.out), quick=args.quick, peers_dir=peers_from(args.peers), clock=args.clock)
    sys.stdout.flush()
    return 0


def main(argv: Optional[Sequence[str]] = None, default_out: str = "work-precision",
         default_peers: Optional[str] = None, prog: str = "work_precision.py") -> int:
    """The benchmark as a script of its own (the repository's `benches/work_precision.py`
    passes its output and peers directories as the defaults)."""
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    p.add_argument("--out", metavar="DIR", default=default_out,
                   help=f"output directory (default: {default_out})")
    _common_options(p, default_peers)
    args = p.parse_args(argv)
    run(Path(args.out), quick=args.quick, peers_dir=peers_from(args.peers), clock=args.clock)
    return 0
