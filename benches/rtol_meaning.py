#!/usr/bin/env python3
"""What `rtol` bounds: the adaptive DOP853 run of the paper's pair over impact speeds, with and
without bulk viscosity, against a converged reference.

    python benches/rtol_meaning.py [--speeds 100,250,500,1000,2000] [--rtols 1e-8,1e-9,1e-10]

Each case is the paper's two steel-4340 spheres (r = 2 cm, 4.5 cm apart) at ±v, run until
20 μs after they meet (the contact lasts 4-5 μs), the material as shipped or with the bulk
viscosity (linear 0.06, quadratic 1.5: LS-DYNA's defaults). The reference is
`stepper="dop853", rtol=1e-13`; its own convergence is shown by `rtol=1e-12` (the `ref` rows)
and by an independent method, RK4 with events at dt = 0.5 ns (the `rk4` rows). Reported per run: the final-velocity error
max |v - v_ref| / v, the restitution's relative error, and the energy error, max |E - E0|/E0
from the summary (E is kinetic plus internal energy, conserved with or without dissipation),
each also over rtol.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import thermodem as td


def scene(v: float, viscous: bool) -> td.Scene:
    steel = td.Material.named("steel-4340")
    if viscous:
        steel = steel.replace(dissipation={"linear": 0.06, "quadratic": 1.5})
    s = td.Scene()
    s.add_particle([-0.0225, 0.0, 0.0], [v, 0.0, 0.0], 0.02, steel, 298.15)
    s.add_particle([0.0225, 0.0, 0.0], [-v, 0.0, 0.0], 0.02, steel, 298.15)
    s.run = s.run.replace(t_end=0.0025 / v + 20e-6)
    return s


def run(s: td.Scene, rtol: float) -> dict:
    if rtol == 0.0:  # the independent check: RK4 with events at a fixed 0.5 ns
        kw = dict(stepper="rk4", dt=5e-10, events=True, rtol=None)
    else:
        kw = dict(stepper="dop853", dt=None, rtol=rtol)
    return td.simulate(s, record_every=10**9, energy_tolerance=None, **kw).summary()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--speeds", default="100,250,500,1000,2000")
    ap.add_argument("--rtols", default="1e-8,1e-9,1e-10")
    args = ap.parse_args()
    speeds = [float(x) for x in args.speeds.split(",")]
    rtols = [float(x) for x in args.rtols.split(",")]
    print("| v [m/s] | viscous | rtol | steps | evals | dv/v | dv/(v rtol) | de/e | dE/E | dE/(E rtol) |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for viscous in (False, True):
        for v in speeds:
            s = scene(v, viscous)
            ref = run(s, 1e-13)
            vr = np.asarray(ref["final_velocities"])
            e_ref = abs(vr[1][0] - vr[0][0]) / (2 * v)
            for rtol in [0.0, 1e-12] + rtols:
                got = run(s, rtol)
                vf = np.asarray(got["final_velocities"])
                dv = float(np.max(np.abs(vf - vr))) / v
                e = abs(vf[1][0] - vf[0][0]) / (2 * v)
                de = abs(e / e_ref - 1.0) if e_ref > 0 else float("nan")
                dE = float(got["max_energy_error"])
                label = "rk4 0.5 ns" if rtol == 0.0 else f"{rtol:.0e}" + (
                    " (ref)" if rtol == 1e-12 else "")
                over = (lambda x: "") if rtol == 0.0 else (lambda x: f"{x / rtol:.2g}")
                print(f"| {v:g} | {'yes' if viscous else 'no'} | {label} | {got['steps']} | "
                      f"{got['evaluations']} | {dv:.2e} | {over(dv)} | {de:.2e} | {dE:.2e} | "
                      f"{over(dE)} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
