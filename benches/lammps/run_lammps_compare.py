#!/usr/bin/env python3
"""thermodem and LAMMPS side by side on the same fcc lattice of spheres, in one run.

    python3 benches/lammps/run_lammps_compare.py [--cells 20] [--steps 1000] [--repeats 3]
        [--friction MU] [--gas] [--speed V] [--overlap X]

The bed (default): 4·cells³ steel spheres of radius r = 1 mm on an fcc lattice whose nearest
neighbours sit at d = 2r(1 - overlap), overlap = 1e-4, so every nearest-neighbour pair is a
contact (6 contact pairs per particle in the interior; 5.70 counted over the 32 000-sphere
block, surfaces included), no walls. The gas (`--gas`): the same lattice with a gap,
overlap = -2e-4 (0.4 μm between neighbours), every sphere moving at 5 m/s in a direction of
its own, 2000 steps by default: no pair touches at the start, contacts open as neighbours
meet and close again as they part (the touching pairs per particle are printed at five times
of the run for both codes). Both codes step with the same time step (thermodem's automatic
one), the same Verlet skin (0.2 mm) and the same number of steps:

* thermodem: `cargo run --release --example fcc_bed_bench` (velocity Verlet, its cell list),
  on 1 and on 2 threads. Its "loop_time_s" covers the stepping loop only.
* LAMMPS (`/usr/bin/lmp`, Debian's package): `pair_style gran/hertz/history` with
  `fix nve/sphere`, one MPI rank, OMP_NUM_THREADS=1. At rest (the frictionless bed) its
  input builds the lattice itself: `benches/lammps/in.fcc_bed` for the default arguments
  (checked in; other arguments write it to a temporary directory). With velocities (the gas,
  or `--friction`, which gives each sphere 0.1 m/s so that the springs load, or `--speed`)
  it reads the spheres, their positions and velocities from a data file that
  `fcc_bed_bench --dump-lammps` writes, so both codes start from the same state. LAMMPS's
  "Loop time" likewise excludes setup. LAMMPS's side always has friction (0.5) and its
  tangential history; `--friction MU` turns on thermodem's and adds a row for thermodem at
  μ = 0 on the same spheres and velocities.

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


def lammps_data_input(data, dt, steps, skin, thermo):
    """The LAMMPS input for spheres read from `data` (written by fcc_bed_bench --dump-lammps)."""
    e_star = 205e9 / (2.0 * (1.0 - 0.29**2))
    kn = 4.0 / 3.0 * e_star
    kt = 2.0 / 7.0 * kn
    return f"""# Written by benches/lammps/run_lammps_compare.py: the spheres of {data.name}
# (written by fcc_bed_bench --dump-lammps), stepped {steps} times with gran/hertz/history.
units           si
atom_style      sphere
dimension       3
boundary        s s s
newton          off
comm_modify     vel yes
read_data       {data.name}
pair_style      gran/hertz/history {kn!r} {kt!r} 0.0 0.0 0.5 1
pair_coeff      * *
neighbor        {skin!r} bin
neigh_modify    delay 0 every 1 check yes
fix             integrate all nve/sphere
timestep        {dt!r}
compute         nc all contact/atom
compute         contacts all reduce sum c_nc
thermo_style    custom step atoms c_contacts ke
thermo          {thermo}
run             0
run             {steps}
"""


def run_thermodem(cells, steps, threads, radius, overlap, friction=0.0, speed=None, extra=()):
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    exe = target / "release" / "examples" / "fcc_bed_bench"
    cmd = [str(exe), "--cells", str(cells), "--steps", str(steps), "--threads", str(threads),
           "--radius", repr(radius), "--overlap", repr(overlap), "--friction", repr(friction)]
    if speed is not None:
        cmd += ["--speed", repr(speed)]
    cmd += list(extra)
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def run_lammps(lmp, input_path, n_expected):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run([lmp, "-in", str(input_path), "-log", "none", "-nocite"],
                         check=True, capture_output=True, text=True, env=env,
                         cwd=input_path.parent).stdout
    m = re.search(r"(?:Created|reading atoms \.\.\.\s+) ?(\d+) atoms", out)
    if not m or int(m.group(1)) != n_expected:
        sys.exit(f"LAMMPS created {m and m.group(1)} atoms, expected {n_expected}:\n{out}")
    loops = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", out)
    t, procs, steps, atoms = loops[-1]
    # LAMMPS reports the CPU share of its loop ("NN% CPU use"); on a shared machine the CPU
    # time it implies is steadier than the wall time.
    cpu = re.findall(r"([0-9.]+)% CPU use", out)
    cpu_s = float(t) * float(cpu[-1]) / 100.0 if cpu else float("nan")
    # Contacts at step 0 (first thermo line after the header of "run 0").
    rows = re.findall(r"^\s*(\d+)\s+(\d+)\s+([0-9.eE+-]+)\s+[0-9.eE+-]+\s*$", out, re.M)
    contacts = float(rows[0][2]) if rows else float("nan")
    # The thermo rows of the timed run (after "run 0"'s single row): touching pairs over time.
    series = [float(r[2]) / 2.0 / int(atoms) for r in rows[1:]]
    return {"loop_time_s": float(t), "cpu_s": cpu_s, "procs": int(procs), "steps": int(steps),
            "atoms": int(atoms), "contact_pairs_per_particle": contacts / 2.0 / int(atoms),
            "touching_pairs_per_particle": series}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", type=int, default=20, help="fcc cells per side (4 cells³ spheres)")
    ap.add_argument("--steps", type=int, default=None, help="steps (1000; 2000 for --gas)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--radius", type=float, default=1e-3)
    ap.add_argument("--overlap", type=float, default=None, help="1e-4; -2e-4 (a gap) for --gas")
    ap.add_argument("--gas", action="store_true", help="the lattice with a gap, spheres at --speed")
    ap.add_argument("--speed", type=float, default=None,
                    help="each sphere's speed [m/s]: 0 (0.1 with --friction; 5 for --gas)")
    ap.add_argument("--lmp", default="/usr/bin/lmp")
    ap.add_argument("--friction", type=float, default=0.0, help="thermodem's friction coefficient")
    ap.add_argument("--no-build", action="store_true", help="skip cargo build")
    args = ap.parse_args()
    steps = args.steps if args.steps is not None else (2000 if args.gas else 1000)
    overlap = args.overlap if args.overlap is not None else (-2e-4 if args.gas else 1e-4)
    speed = args.speed
    if speed is None:
        speed = 5.0 if args.gas else (0.1 if args.friction > 0 else 0.0)
    n = 4 * args.cells**3
    if not args.no_build:
        subprocess.run(["cargo", "build", "--release", "--example", "fcc_bed_bench"], check=True, cwd=ROOT)
    tmp = Path(tempfile.mkdtemp())
    data = tmp / "spheres.data"
    # thermodem's own numbers fix the step and the skin for both codes; with velocities the
    # probe writes the spheres for LAMMPS.
    dump = ["--dump-lammps", str(data)] if speed != 0 else []
    probe = run_thermodem(args.cells, 1, 1, args.radius, overlap, 0.0, speed, dump)
    dt = probe["dt"]
    skin = 0.1 * 2.0 * args.radius  # thermodem's DEFAULT_SKIN_FRACTION of 2 r_max
    if speed != 0:
        inp = tmp / "in.spheres"
        inp.write_text(lammps_data_input(data, dt, steps, skin, max(steps // 4, 1)))
    else:
        default = (args.cells, steps, args.radius, overlap) == (20, 1000, 1e-3, 1e-4)
        inp = HERE / "in.fcc_bed" if default else tmp / "in.fcc_bed"
        inp.write_text(lammps_input(args.cells, args.radius, overlap, dt, steps, skin))

    # The thermodem rows: (threads, μ); with friction also μ = 0 on the same spheres.
    runs = [(1, args.friction), (2, args.friction)]
    if args.friction > 0:
        runs.insert(0, (1, 0.0))
    td = {r: [] for r in runs}
    lmp = []
    load0 = os.getloadavg()
    # Alternating rounds, so that both codes see the same load.
    for _ in range(args.repeats):
        for t, mu in runs:
            td[(t, mu)].append(run_thermodem(args.cells, steps, t, args.radius, overlap, mu, speed))
        lmp.append(run_lammps(args.lmp, inp, n))
    # One more, untimed, run of thermodem for its touching pairs over time.
    counted = run_thermodem(args.cells, steps, 1, args.radius, overlap, args.friction, speed,
                            ["--contact-frames", "4"])
    load1 = os.getloadavg()
    per = lambda t: t / (n * steps) * 1e9
    med = statistics.median
    rows = {
        "lammps": {
            "loop_s": [x["loop_time_s"] for x in lmp],
            "wall_ns": [per(x["loop_time_s"]) for x in lmp],
            "cpu_ns": [per(x["cpu_s"]) for x in lmp],
        },
    }
    names = {"lammps": "LAMMPS gran/hertz/history, 1 core"}
    for t, mu in runs:
        key = f"thermodem_{t}" + (f"_mu{mu:g}" if args.friction > 0 else "")
        rows[key] = {
            "loop_s": [x["loop_time_s"] for x in td[(t, mu)]],
            "wall_ns": [x["ns_per_particle_step"] for x in td[(t, mu)]],
            # all threads' CPU time, the whole simulate call (setup and first list build too)
            "cpu_ns": [x["cpu_ns_per_particle_step"] for x in td[(t, mu)]],
        }
        names[key] = f"thermodem verlet, mu {mu:g}, {t} thread{'s' if t > 1 else ''}"
    case = "gas" if args.gas else "bed"
    print(f"fcc {case}: {n} spheres, overlap {overlap:g}, speed {speed:g} m/s, {steps} steps of "
          f"{dt:.4e} s, skin {skin:g} m, {args.repeats} alternating rounds; load average "
          f"{load0[0]:.1f} before, {load1[0]:.1f} after, on {os.cpu_count()} CPUs")
    print(f"{'code':<40}{'loop [s]':>10}{'wall ns/p-step':>16}{'CPU ns/p-step':>15}    (median; best)")
    for key, r in rows.items():
        print(f"{names[key]:<40}{med(r['loop_s']):>10.3f}{med(r['wall_ns']):>16.1f}{med(r['cpu_ns']):>15.1f}"
              f"    ({min(r['wall_ns']):.1f}; {min(r['cpu_ns']):.1f})")
    lw, lc = med(rows["lammps"]["wall_ns"]), med(rows["lammps"]["cpu_ns"])
    keys = [k for k in rows if k != "lammps"]
    ratios = {}
    for key in keys:
        c, w = med(rows[key]["cpu_ns"]), med(rows[key]["wall_ns"])
        ratios[key] = {"cpu": lc / c, "wall": lw / w}
        goal = "   (goal >= 3; medians)" if "_1" in key else ""
        print(f"LAMMPS / {names[key][10:]}: CPU {lc / c:.2f}x, wall {lw / w:.2f}x{goal}")
    one, two = keys[-2], keys[-1]
    t12 = med(rows[one]["wall_ns"]) / med(rows[two]["wall_ns"])
    print(f"thermodem 1 thread / 2 threads at mu {args.friction:g}, wall = {t12:.2f}x")
    first = td[runs[0]][0]
    print(f"pairs per particle at the start: LAMMPS {lmp[0]['contact_pairs_per_particle']:.3f}, "
          f"thermodem {first['contact_pairs_per_particle']:.3f}")
    fmt = lambda xs: ", ".join(f"{x:.3f}" for x in xs)
    print(f"touching pairs per particle over the run: LAMMPS [{fmt(lmp[0]['touching_pairs_per_particle'])}], "
          f"thermodem [{fmt(counted['touching_pairs_per_particle'])}]")
    print(json.dumps({"case": case, "particles": n, "steps": steps, "dt": dt, "overlap": overlap,
                      "speed": speed, "friction": args.friction, "load_average": [load0, load1],
                      "rows": rows, "ratios_lammps_over_thermodem": ratios,
                      "ratio_wall_td1_over_td2": t12,
                      "touching_lammps": lmp[0]["touching_pairs_per_particle"],
                      "touching_thermodem": counted["touching_pairs_per_particle"]}))


if __name__ == "__main__":
    main()
