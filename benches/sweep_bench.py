#!/usr/bin/env python3
"""Sweeps on dask: 200 points of the paper's example over impact velocity, timed on 1 and 2
workers, as threads and as processes, and the plot of the sweep.

    python benches/sweep_bench.py [--points 200] [--repeats 5] [--plot docs/img/sweep_velocity.png]
                                  [--json FILE]

Each point is `td.Scene.paper()` (two 4340-steel spheres, r = 2 cm, 5 mm apart, RK4 at
dt = 1 ns) with the spheres at ±v, v from 100 to 1000 m/s (the paper's example is v = 250 m/s;
the closing speed is 2v), run until 10 μs after first contact (t_end = 5 mm / 2v + 10 μs).

Four embedded LocalClusters are started side by side — {1, 2} workers x {threads, processes},
one thread per worker — and each repeat sweeps the 200 points once on every cluster, in turn,
so that all four see the same machine load (plus once more on 2 threads with one point per
dask task, to show what td.sweep's batching of points saves); the median over the repeats is
reported. Also
timed: the same 200 runs in a plain loop without dask (the floor), and the start-up of each
kind of cluster (what `td.sweep(..., client=None)` pays on top). All tables must be equal but
for the wall_time column, else the script exits 1.

The speedup needs free cores: on a machine busy with other work (the load average is printed
before and after) every configuration times about the same. docs/SWEEPS.md has the figures and
how they were taken.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Dict, List

import numpy as np

import thermodem as td

ROOT = Path(__file__).resolve().parents[1]
GAP = 0.005  # m between the paper's spheres


def paper_at(velocity: float) -> td.Scene:
    """The paper's example with the spheres at ±velocity [m/s], to 10 μs after contact."""
    base = td.Scene.paper()
    scene = td.Scene()
    for x, r, T, sign in zip(base.positions, base.radii, base.temperatures, (1.0, -1.0)):
        scene.add_particle(
            position=x, velocity=(sign * velocity, 0, 0), radius=r, material=base.materials[0],
            temperature=T,
        )
    scene.run = base.run.replace(t_end=GAP / (2 * velocity) + 10e-6)
    return scene


def serial(velocities: np.ndarray) -> float:
    t = time.perf_counter()
    for v in velocities:
        scene = paper_at(float(v))
        td.simulate(scene, settings=scene.run.replace(threads=1))
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--plot", default=str(ROOT / "docs" / "img" / "sweep_velocity.png"))
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    args = ap.parse_args()

    from distributed import Client, LocalCluster

    from thermodem.sweep import auto_batch_size, embedded_cluster_options, machine_cores

    def name(k: Any) -> str:
        if isinstance(k, str):
            return k
        mode, n, batch = k
        b = auto_batch_size(args.points, n) if batch is None else batch
        return f"{n} worker{'s' if n > 1 else ''}, {mode}, {b} points/task"

    logging.getLogger("distributed").setLevel(logging.ERROR)  # several clusters: no INFO on close

    velocities = np.linspace(100.0, 1000.0, args.points)
    params = {"velocity": velocities}
    cores = machine_cores()
    load0 = os.getloadavg()
    print(f"{args.points} points, v = 100..1000 m/s; {cores} cores; {args.repeats} repeats; "
          f"load average before: {load0[0]:.2f}")

    # (kind of worker, workers, points per task: None = td.sweep's default)
    configs = [(mode, n, None) for mode in ("threads", "processes") for n in (1, 2)]
    configs.append(("threads", 2, 1))  # what batching saves
    clusters: Dict[Any, Any] = {}
    startup: Dict[str, List[float]] = {"threads": [], "processes": []}
    for mode, n in sorted({c[:2] for c in configs}):
        t = time.perf_counter()
        cluster = LocalCluster(**embedded_cluster_options(n, mode == "processes"))
        client = Client(cluster, set_as_default=False)
        client.wait_for_workers(n)
        if n == 2:
            startup[mode].append(time.perf_counter() - t)
        clusters[mode, n] = (cluster, client)
        td.sweep(paper_at, {"velocity": velocities[:4]}, client=client, progress=False)  # warm-up

    times: Dict[Any, List[float]] = {c: [] for c in configs}
    times["serial"] = []
    tables: Dict[Any, Any] = {}
    for r in range(args.repeats):
        times["serial"].append(serial(velocities))
        for c in configs:
            t = time.perf_counter()
            tables[c] = td.sweep(paper_at, params, client=clusters[c[:2]][1], batch_size=c[2],
                                 progress=False)
            times[c].append(time.perf_counter() - t)
        print(f"  repeat {r + 1}: " + ", ".join(f"{name(k)} {v[-1]:.2f} s" for k, v in times.items()))
    for cluster, client in clusters.values():
        client.close()
        cluster.close()
    for mode in ("threads", "processes"):  # start-up again, alone, for the median
        for _ in range(2):
            t = time.perf_counter()
            with LocalCluster(**embedded_cluster_options(2, mode == "processes")) as cl:
                with Client(cl, set_as_default=False) as c:
                    c.wait_for_workers(2)
                    startup[mode].append(time.perf_counter() - t)

    ref = tables[configs[0]].drop(columns=["wall_time"])
    same = all(t.drop(columns=["wall_time"]).equals(ref) for t in tables.values())
    ok = bool((ref["status"] == "ok").all())

    med = {k: statistics.median(v) for k, v in times.items()}
    figs: Dict[str, Any] = {
        "points": args.points, "repeats": args.repeats, "cores": cores,
        "median_s": {name(k): v for k, v in med.items()},
        "startup_2_workers_s": {m: statistics.median(v) for m, v in startup.items()},
        "speedup_threads": med["threads", 1, None] / med["threads", 2, None],
        "speedup_processes": med["processes", 1, None] / med["processes", 2, None],
        "batch_size": {n: auto_batch_size(args.points, n) for n in (1, 2)},
        "tables_equal": same, "all_ok": ok,
    }
    print()
    print(f"{'':34}{'median [s]':>12}{'per point [ms]':>16}")
    for k, v in med.items():
        print(f"{name(k):34}{v:12.3f}{v / args.points * 1e3:16.2f}")
    print(f"speedup 2 workers over 1: threads {figs['speedup_threads']:.2f}x, "
          f"processes {figs['speedup_processes']:.2f}x")
    su = figs["startup_2_workers_s"]
    print(f"cluster start-up (2 workers, median): threads {su['threads']:.2f} s, "
          f"processes {su['processes']:.2f} s")
    print(f"tables equal across clusters (but wall_time): {same}; every point ok: {ok}")
    load1 = os.getloadavg()
    figs["load_average"] = {"before": load0[0], "after_1min": load1[0]}
    print(f"load average (1 min) before {load0[0]:.2f}, after {load1[0]:.2f}: the other "
          "processes on the machine share its cores with the workers")

    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        t = tables["threads", 2, None]
        fig, ax1 = plt.subplots(figsize=(6.4, 4.0), dpi=120)
        ax1.plot(t["velocity"], t["peak_pressure"] / 1e9, color="tab:blue")
        ax1.set_xlabel("impact velocity v of each sphere [m/s] (closing speed 2v)")
        ax1.set_ylabel("peak pressure [GPa]", color="tab:blue")
        ax1.tick_params(axis="y", labelcolor="tab:blue")
        ax2 = ax1.twinx()
        ax2.plot(t["velocity"], t["max_temperature_rise"], color="tab:red")
        ax2.set_ylabel("peak temperature rise [K]", color="tab:red")
        ax2.tick_params(axis="y", labelcolor="tab:red")
        ax1.axvline(250, color="grey", lw=0.8, ls=":")
        ax1.text(255, ax1.get_ylim()[1] * 0.95, "paper", color="grey", va="top", fontsize=8)
        ax1.set_title(f"Two 4340-steel spheres at ±v: {args.points}-point sweep (td.sweep)")
        fig.tight_layout()
        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.plot)
        print(f"wrote {args.plot}")
    if args.json:
        Path(args.json).write_text(json.dumps(figs, indent=2) + "\n")
    return 0 if same and ok else 1


if __name__ == "__main__":
    sys.exit(main())
