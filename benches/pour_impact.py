"""A projectile fired into the bed a pour's checkpoint holds (docs/SCENES.md §Poured bed).

    python benches/pour_impact.py CHECKPOINT [--t-end T] [--threads N] [--material NAME]

CHECKPOINT is a checkpoint of a pour (`td.scenes.pour(checkpoint=PATH)`, or one written while
it runs). The spheres are taken where it holds them, at rest and in their initial state
(velocities and internal energies 0), in `--material` (default steel-4340, without the pour's
viscosity), in the pour's open box under its gravity; a 3 mm steel sphere at 750 m/s is fired
down the centre line (`projectile_into_bed(bed=...)`) and run with Verlet at 1.14e-10 s
(t_c/2000 for 1 mm steel) to `--t-end` (default 4 μs). Prints the run's cost, peak pressure,
temperature rise and energy error.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import thermodem as td
from thermodem import _pour


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--t-end", type=float, default=4e-6)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--material", default="steel-4340")
    a = ap.parse_args()
    d = td.read_checkpoint(a.checkpoint)
    scene = d["scene"]
    width = float(scene.walls[2][0][0])
    g = -float(scene.gravity[2])
    mat = td.Material.named(a.material)
    bed = _pour._bed_scene(
        d["position"], None, np.asarray(scene.radii), mat, td.DEFAULT_TEMPERATURE, width, g
    )
    shot = td.scenes.projectile_into_bed(bed=bed, speed=750.0)
    t0, c0 = time.perf_counter(), time.process_time()
    run = td.simulate(
        shot, threads=a.threads, energy_tolerance=None, dt=1.14e-10, t_end=a.t_end,
        record_every=10**9,
    )
    s = run.summary()
    print("| spheres | wall time [s] | CPU time [s] | steps | simulated [μs] | peak pressure [GPa] | max T rise [K] | max energy error |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    print(
        f"| {len(bed)} | {time.perf_counter() - t0:.1f} | {time.process_time() - c0:.1f} | "
        f"{s['steps']} | {a.t_end * 1e6:g} | {s['peak_pressure'] / 1e9:.1f} | "
        f"{s['max_temperature_rise']:.0f} | {s['max_energy_error']:.2e} |"
    )


if __name__ == "__main__":
    main()
