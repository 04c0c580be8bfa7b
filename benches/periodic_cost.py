"""Cost of periodic boundaries over walls on the same fcc bed, per particle-step.

    python3 benches/periodic_cost.py [--cells 20] [--steps 200] [--repeats 5] [--threads 1]
        [--friction MU]

Runs `fcc_bed_bench` (velocity Verlet, a pre-compressed fcc bed of 4·cells³ spheres)
alternately with `--walls` (a six-wall box) and `--periodic` (periodic along x, y and z),
`repeats` times each, and prints the median cost per particle-step of each (wall time of the
stepping loop and CPU time) and their ratio, periodic / walls. The periodic bed has no
surface, so every sphere has 12 neighbours where a walled bed's surface spheres have fewer:
the ratio includes that extra contact work, as a user comparing the two boxes sees it.
`--friction MU` gives both beds Coulomb friction (`fcc_bed_bench --friction`: the spheres
and the walls, steel's G0 and nu, a 0.1 m/s jitter that loads the springs).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=20)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--friction", type=float, default=0.0)
    a = ap.parse_args()
    subprocess.run(["cargo", "build", "--release", "--example", "fcc_bed_bench"],
                   cwd=ROOT, check=True)
    exe = ROOT / "target" / "release" / "examples" / "fcc_bed_bench"
    common = ["--cells", str(a.cells), "--steps", str(a.steps), "--threads", str(a.threads)]
    if a.friction > 0:
        common += ["--friction", str(a.friction)]
    runs: dict = {"walls": [], "periodic": []}
    for _ in range(a.repeats):
        for mode in runs:
            out = subprocess.run([str(exe), *common, f"--{mode}"], capture_output=True,
                                 text=True, check=True).stdout
            runs[mode].append(json.loads(out.strip().splitlines()[-1]))
    med = {m: {k: statistics.median(r[k] for r in rs)
               for k in ("ns_per_particle_step", "cpu_ns_per_particle_step",
                         "contacts_per_particle")}
           for m, rs in runs.items()}
    result = {
        "particles": runs["walls"][0]["particles"],
        "steps": a.steps,
        "repeats": a.repeats,
        "friction": a.friction,
        "walls": med["walls"],
        "periodic": med["periodic"],
        "ratio_wall_time": med["periodic"]["ns_per_particle_step"]
        / med["walls"]["ns_per_particle_step"],
        "ratio_cpu_time": med["periodic"]["cpu_ns_per_particle_step"]
        / med["walls"]["cpu_ns_per_particle_step"],
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
