"""A poured bed and a projectile fired into it (docs/SCENES.md §Poured bed).

    python benches/pour_bed.py [N] [--threads T] [--impact-dt DT] [--history]

Pours N spheres (default 10 000; r = 1 mm steel, g = 1e5 m/s², the default bulk viscosity),
prints the pour's wall time, steps (pour stage + rest stage), simulated time, final kinetic
energy and the packing fraction of the bed's interior, and writes the bed to
poured_bed_N.toml; then fires a 3 mm steel sphere at 750 m/s into the bed (Verlet; at the
automatic step, or at `--impact-dt`) and prints the impact's cost, peak pressure,
temperature rise and energy error. `--history` prints the pour's checks.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import thermodem as td


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", type=int, nargs="?", default=10_000)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--speed", type=float, default=750.0)
    ap.add_argument("--impact-dt", type=float, default=None)
    ap.add_argument("--history", action="store_true")
    a = ap.parse_args()
    p = td.scenes.pour(n=a.n, seed=a.seed, threads=a.threads)
    print("| spheres | wall time [s] | CPU time [s] | steps (pour + rest) | dt pour, rest [s] | settling time [s] | final K [J] | rest threshold [J] | bed height [m] | packing fraction |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    print(
        f"| {a.n} | {p.wall_time:.1f} | {p.cpu_time:.1f} | {p.pour_steps} + {p.steps - p.pour_steps} | "
        f"{p.dt:.3e}, {p.rest_dt:.3e} | {p.time:.3e} | "
        f"{p.kinetic_energy:.3e} | {p.rest_energy:.3e} | {p.height:.4f} | {p.packing_fraction:.3f} |"
    )
    if a.history:
        print()
        print("| t [s] | K / threshold | largest move / r | dt [s] | wall [s] |")
        print("| --- | --- | --- | --- | --- |")
        for t, ke, moved, dt, wall in p.history:
            print(f"| {t:.3e} | {ke / p.rest_energy:.3e} | {moved:.3e} | {dt:.3e} | {wall:.1f} |")
    print("(packing fraction: the slab between 2 r above the floor and 3 r below the top, walls")
    print(" included; random loose packing ≈ 0.55-0.60, random close packing ≈ 0.64)")
    p.scene.to_toml(f"poured_bed_{a.n}.toml")
    scene = td.scenes.projectile_into_bed(bed=p.scene, speed=a.speed)
    t0, c0 = time.perf_counter(), time.process_time()
    run = td.simulate(scene, threads=a.threads, energy_tolerance=None, dt=a.impact_dt)
    s = run.summary()
    print()
    print("| impact | wall time [s] | CPU time [s] | steps | dt [s] | peak pressure [GPa] | max T rise [K] | max energy error |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    print(
        f"| 3 mm steel at {a.speed:g} m/s | {time.perf_counter() - t0:.1f} | {time.process_time() - c0:.1f} | {s['steps']} | "
        f"{td.auto_dt(scene, 'verlet') if a.impact_dt is None else a.impact_dt:.3e} | "
        f"{s['peak_pressure'] / 1e9:.1f} | {s['max_temperature_rise']:.0f} | {s['max_energy_error']:.2e} |"
    )


if __name__ == "__main__":
    main()
