"""Runs a ready-made scene (or a scene file) and prints what docs/SCENES.md quotes: the summary,
then at nine frames the kinetic, internal and total energy, the hottest sphere (index and
height), the spread of the temperature field, the largest pressure, and how many spheres
carry pressure or are more than 1 K above T0.

    python3 examples/scene_report.py fcc_bed                      # td.scenes.fcc_bed()
    python3 examples/scene_report.py projectile_into_bed '{"bed_cells": [6, 6, 5]}'
    python3 examples/scene_report.py examples/granular_gas.toml   # a scene file
    python3 examples/scene_report.py chain '{}' '{"t_end": 5e-5}' # simulate() keywords
"""

import json
import sys
import time

import numpy as np

import thermodem as td


def main() -> None:
    name = sys.argv[1]
    kw = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
    run_kw = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
    if name.endswith(".toml"):
        s = td.Scene.from_toml(name)
    else:
        s = getattr(td.scenes, name)(**kw)
    t = time.process_time()
    run = td.simulate(s, **run_kw)
    cpu = time.process_time() - t
    summ = run.summary()
    print(name, kw, run_kw, "N", len(s), "steps", summ["steps"], "dt", summ["dt"],
          "cpu", round(cpu, 2))
    for k in ["max_energy_error", "max_momentum_error", "peak_pressure", "peak_density",
              "max_temperature_rise", "initial_energy", "final_energy"]:
        print(" ", k, summ[k])
    t0 = s.temperatures
    for f in np.linspace(0, run.n_frames - 1, min(run.n_frames, 9)).astype(int):
        dT = run.temperature[f] - t0
        i = int(np.argmax(dT))
        print(f"  t={run.time[f] * 1e6:8.3f}us KE={run.kinetic_energy[f]:.5g} "
              f"U={run.internal_energy_total[f]:.5g} E={run.total_energy[f]:.8g} "
              f"maxdT={dT.max():.4g}K (i={i} z={run.position[f, i, 2] * 1e3:.2f}mm) "
              f"mindT={dT.min():.4g} meandT={dT.mean():.3g} "
              f"Pmax={run.pressure[f].max() / 1e9:.3g}GPa n(P>0)={(run.pressure[f] > 0).sum()} "
              f"n(dT>1K)={(dT > 1).sum()}")


if __name__ == "__main__":
    main()
