#!/usr/bin/env python3
"""thermodem and LAMMPS side by side on the same pre-compressed fcc bed, in one run.

    python3 benches/lammps/run_lammps_compare.py [--cells 20] [--steps 1000] [--repeats 3]
        [--friction MU]

The bed: 4·cells³ steel spheres of radius r = 1 mm on an fcc lattice whose nearest
neighbours sit at d = 2r(1 - overlap), overlap = 1e-4, so every nearest-neighbour pair is a
contact (6 contact pairs per particle in the interior; 5.70 counted over the 32 000-sphere
block, surfaces included), at rest, no walls. Both codes step it with the same time step
(thermodem's automatic one), the same Verlet skin (0.2 mm) and the same number of steps:

* thermodem: `cargo run --release --example fcc_bed_bench` (velocity Verlet, its cell list),
  on 1 and on 2 threads. Its "loop_time_s" covers the stepping loop only.
* LAMMPS (`/usr/bin/lmp`, Debian's package): `pair_style gran/hertz/history` with
  `fix nve/sphere`, one MPI rank, OMP_NUM_THREADS=1; the input the script writes is
  `benches/lammps/in.fcc_bed` for the default arguments (checked in; other arguments write
  it to a temporary directory). LAMMPS's "Loop time" likewise excludes setup. LAMMPS's
  side always has friction (0.5) and its tangential history; `--friction MU` turns on
  thermodem's (with a 0.1 m/s velocity per sphere, so that its springs load; LAMMPS updates
  its history for every touching pair either way).

The contact laws differ (Hertz with history and damping vs. thermodem's EOS contact volumes);
the comparison is of the cost of the same neighbour-pair work on the same geometry. Each code
runs `--repeats` times in alternating rounds; medians (and the best run) are reported, with
the load average before and after (the machine is shared). Prints wall and CPU time per
particle-step and the ratios of the medians.
"""

import argparse
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent

STEEL_DENSITY = 7810.0  # kg/m³, as thermodem's steel-4340


def lammps_input(cells, radius, overlap, dt, steps, skin):
    a = 2.0 * math.sqrt(2.0) * radius * (1.0 - overlap)
    # Hertzian normal stiffness of steel on steel, 4/3 E* with E = 205 GPa, nu = 0.29
    # (LAMMPS's Kn for hertz is a pressure). Tangential 2/7 of it; no damping, friction 0.5.
    e_star = 205e9 / (2.0 * (1.0 - 0.29**2))
    kn = 4.0 / 3.0 * e_star
    kt = 2.0 / 7.0 * kn
    lo, hi = -0.25, cells - 0.25
    return f"""# Written by benches/lammps/run_lammps_compare.py: the fcc bed of thermodem's
# scenes::fcc_bed ({4 * cells**3} spheres, r = {radius} m, nearest neighbours at
# 2r(1 - {overlap})), stepped {steps} times with gran/hertz/history + nve/sphere.
units           si
atom_style      sphere
dimension       3
boundary        s s s
newton          off
comm_modify     vel yes
lattice         fcc {a!r}
region          bed block {lo} {hi} {lo} {hi} {lo} {hi} units lattice
create_box      1 bed
create_atoms    1 region bed
set             type 1 diameter {2.0 * radius!r}
set             type 1 density {STEEL_DENSITY!r}
velocity        all set 0.0 0.0 0.0
pair_style      gran/hertz/history {kn!r} {kt!r} 0.0 0.0 0.5 1
pair_coeff      * *
neighbor        {skin!r} bin
neigh_modify    delay 0 every 1 check yes
fix             integrate all nve/sphere
timestep        {dt!r}
compute         nc all contact/atom
compute         contacts all reduce sum c_nc
thermo_style    custom step atoms c_contacts ke
thermo          {steps}
run             0
run             {steps}
"""


def run_thermodem(cells, steps, threads, radius, overlap, friction=0.0):
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    exe = target / "release" / "examples" / "fcc_bed_bench"
    cmd = [str(exe), "--cells", str(cells), "--steps", str(steps), "--threads", str(threads),
           "--radius", repr(radius), "--overlap", repr(overlap), "--friction", repr(friction)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def run_lammps(lmp, input_path, n_expected):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run([lmp, "-in", str(input_path), "-log", "none", "-nocite"],
                         check=True, capture_output=True, text=True, env=env,
                         cwd=input_path.parent).stdout
    m = re.search(r"Created (\d+) atoms", out)
    if not m or int(m.group(1)) != n_expected:
        sys.exit(f"LAMMPS created {m and m.group(1)} atoms, expected {n_expected}:\n{out}")
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", out)
    t, procs, steps, atoms = loops[-1]
    # LAMMPS reports the CPU share of its loop ("NN% CPU use"); on a shared machine the CPU
    # time it implies is steadier than the wall time.
    cpu = re.findall(r"([0-9.]+)% CPU use", out)
    cpu_s = float(t) * float(cpu[-1]) / 100.0 if cpu else float("nan")
    # Contacts at step 0 (first thermo line after the header of "run 0").
    rows = re.findall(r"^\s*0\s+(\d+)\s+([0-9.eE+-]+)\s+", out, re.M)
    contacts = float(rows[0][1]) if rows else float("nan")
    return {"loop_time_s": float(t), "cpu_s": cpu_s, "procs": int(procs), "steps": int(steps),
            "atoms": int(atoms), "contact_pairs_per_particle": contacts / 2.0 / int(atoms)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", type=int, default=20, help="fcc cells per side (4 cells³ spheres)")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--radius", type=float, default=1e-3)
    ap.add_argument("--overlap", type=float, default=1e-4)
    ap.add_argument("--lmp", default="/usr/bin/lmp")
    ap.add_argument("--friction", type=float, default=0.0, help="thermodem's friction coefficient")
    ap.add_argument("--no-build", action="store_true", help="skip cargo build")
    args = ap.parse_args()
    n = 4 * args.cells**3
    if not args.no_build:
        subprocess.run(["cargo", "build", "--release", "--example", "fcc_bed_bench"], check=True, cwd=ROOT)
    # thermodem's own numbers fix the step and the skin for both codes.
    probe = run_thermodem(args.cells, 1, 1, args.radius, args.overlap)
    dt = probe["dt"]
    skin = 0.1 * 2.0 * args.radius  # thermodem's DEFAULT_SKIN_FRACTION of 2 r_max
    default = (args.cells, args.steps, args.radius, args.overlap) == (20, 1000, 1e-3, 1e-4)
    inp = HERE / "in.fcc_bed" if default else Path(tempfile.mkdtemp()) / "in.fcc_bed"
    inp.write_text(lammps_input(args.cells, args.radius, args.overlap, dt, args.steps, skin))

    td = {1: [], 2: []}
    lmp = []
    load0 = os.getloadavg()
    # Alternating rounds, so that both codes see the same load.
    for _ in range(args.repeats):
        for t in (1, 2):
            td[t].append(run_thermodem(args.cells, args.steps, t, args.radius, args.overlap,
                                       args.friction))
        lmp.append(run_lammps(args.lmp, inp, n))
    load1 = os.getloadavg()
    per = lambda t: t / (n * args.steps) * 1e9
    med = statistics.median
    rows = {
        "lammps": {
            "loop_s": [x["loop_time_s"] for x in lmp],
            "wall_ns": [per(x["loop_time_s"]) for x in lmp],
            "cpu_ns": [per(x["cpu_s"]) for x in lmp],
        },
    }
    for t in (1, 2):
        rows[f"thermodem_{t}"] = {
            "loop_s": [x["loop_time_s"] for x in td[t]],
            "wall_ns": [x["ns_per_particle_step"] for x in td[t]],
            # all threads' CPU time, the whole simulate call (setup and first list build too)
            "cpu_ns": [x["cpu_ns_per_particle_step"] for x in td[t]],
        }
    print(f"fcc bed: {n} spheres, {args.steps} steps of {dt:.4e} s, skin {skin:g} m, {args.repeats} "
          f"alternating rounds; load average {load0[0]:.1f} before, {load1[0]:.1f} after, on "
          f"{os.cpu_count()} CPUs")
    print(f"{'code':<36}{'loop [s]':>10}{'wall ns/p-step':>16}{'CPU ns/p-step':>15}    (median; best)")
    fr = f", mu {args.friction:g}" if args.friction > 0 else ""
    names = {"lammps": "LAMMPS gran/hertz/history, 1 core", "thermodem_1": f"thermodem verlet{fr}, 1 thread",
             "thermodem_2": f"thermodem verlet{fr}, 2 threads"}
    for key, r in rows.items():
        print(f"{names[key]:<36}{med(r['loop_s']):>10.3f}{med(r['wall_ns']):>16.1f}{med(r['cpu_ns']):>15.1f}"
              f"    ({min(r['wall_ns']):.1f}; {min(r['cpu_ns']):.1f})")
    lw, lc = med(rows["lammps"]["wall_ns"]), med(rows["lammps"]["cpu_ns"])
    t1w, t1c = med(rows["thermodem_1"]["wall_ns"]), med(rows["thermodem_1"]["cpu_ns"])
    t2w = med(rows["thermodem_2"]["wall_ns"])
    print(f"LAMMPS / thermodem, 1 thread, CPU   = {lc / t1c:.2f}x   (goal >= 3; medians)")
    print(f"LAMMPS / thermodem, 1 thread, wall  = {lw / t1w:.2f}x")
    print(f"thermodem 1 thread / 2 threads, wall = {t1w / t2w:.2f}x   (goal >= 1.7)")
    print(f"LAMMPS / thermodem, 2 threads, wall = {lw / t2w:.2f}x")
    print(f"pairs per particle: LAMMPS {lmp[0]['contact_pairs_per_particle']:.3f}, "
          f"thermodem {td[1][0]['contact_pairs_per_particle']:.3f}")
    print(json.dumps({"particles": n, "steps": args.steps, "dt": dt, "load_average": [load0, load1],
                      "rows": rows, "ratio_cpu_lammps_over_td1": lc / t1c,
                      "ratio_wall_lammps_over_td1": lw / t1w, "ratio_wall_td1_over_td2": t1w / t2w}))


if __name__ == "__main__":
    main()
