#!/usr/bin/env python3
"""Cost per particle-step of whole runs on fcc beds of 10^3 ... 10^6 spheres, in alternating rounds.

    python3 benches/scaling_runs.py [--rounds 5] [--walls] [--no-build]

The criterion series (`cargo bench --bench scaling -- fcc_bed`, `scaling_table.py`) times one
`Verlet::step` per size, one size after the other; on a shared machine whose speed drifts by
10-30 % over minutes, the sizes then see different machines, and the max/min ratio says more
about the drift than about the code. This script runs `benches/bin/fcc_bed_bench.rs` (the whole run
loop: steps, tracking, one thread) for every size in each round, rounds alternating, and
prints each size's median and best and the max/min ratio of the medians, so that the ratio
compares sizes measured under the same conditions.

Sizes are fcc cells per side c (4 c^3 spheres): 6 (864), 14 (10 976), 29 (97 556), 63
(1 000 188); steps are chosen so that each run's loop takes one to four seconds.
"""
import argparse
import json
import os
import statistics
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# (cells per side, steps)
SIZES = [(6, 20000), (14, 1500), (29, 160), (63, 40)]


def run(exe, cells, steps, walls):
    cmd = [str(exe), "--cells", str(cells), "--steps", str(steps), "--threads", "1"]
    if walls:
        cmd.append("--walls")
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--walls", action="store_true", help="the bed in a six-wall box, as in the criterion series")
    ap.add_argument("--no-build", action="store_true", help="skip cargo build")
    args = ap.parse_args()
    if args.rounds < 1:
        ap.error("--rounds must be >= 1")
    if not args.no_build:
        subprocess.run(["cargo", "build", "--release", "--example", "fcc_bed_bench"], check=True, cwd=ROOT)
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    exe = target / "release" / "examples" / "fcc_bed_bench"
    wall = {c: [] for c, _ in SIZES}
    cpu = {c: [] for c, _ in SIZES}
    n_of = {}
    load0 = os.getloadavg()
    for _ in range(args.rounds):
        for cells, steps in SIZES:
            d = run(exe, cells, steps, args.walls)
            n_of[cells] = d["particles"]
            wall[cells].append(d["ns_per_particle_step"])
            cpu[cells].append(d["cpu_ns_per_particle_step"])
    load1 = os.getloadavg()
    print(f"fcc bed{' in a box' if args.walls else ''}, velocity Verlet, one thread, {args.rounds} alternating rounds; "
          f"load average {load0[0]:.1f} before, {load1[0]:.1f} after")
    print(f"{'N':>10}{'steps':>8}{'wall ns/p-step':>16}{'best':>8}{'all rounds':>40}")
    med = {}
    for cells, steps in SIZES:
        w = wall[cells]
        med[cells] = statistics.median(w)
        rounds = " ".join(f"{x:.1f}" for x in w)
        print(f"{n_of[cells]:>10}{steps:>8}{med[cells]:>16.1f}{min(w):>8.1f}   {rounds}")
    ratio = max(med.values()) / min(med.values())
    print(f"max/min of the medians = {ratio:.2f} (goal <= 1.5)")
    print(json.dumps({"walls": args.walls, "rounds": args.rounds, "load_average": [load0, load1],
                      "particles": n_of, "wall_ns": wall, "cpu_ns": cpu, "ratio": ratio}))


if __name__ == "__main__":
    main()
