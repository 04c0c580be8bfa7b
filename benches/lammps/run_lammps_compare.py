#!/usr/bin/env python3
"""thermodem and LAMMPS side by side on the same fcc lattice of spheres, in one run.

    python3 benches/lammps/run_lammps_compare.py [--cells 20] [--steps 1000] [--repeats 3]
        [--case bed|rest|dilute|poly|dense|gas] [--hooke] [--friction MU] [--gas]
        [--speed V] [--overlap X]
    python3 benches/lammps/run_lammps_compare.py --table [--repeats 3]

`--case` picks the scene (`CASES`): `bed` (below), `rest` (the lattice with a 0.4 um gap at
rest: neighbours inside the skin, no pair touching), `dilute` (a granular gas of 1 % volume
fraction at 20 m/s rms: few neighbours within the skin), `poly` (the fast polydisperse gas:
radii r (1 +- 0.1), 10 % volume fraction, 300 m/s rms, contacts sparse), `dense` (the lattice
with nearest neighbours 1.0001 d apart, 10 m/s per sphere), `gas` (as `--gas`). The gases
come from `fcc_bed_bench --gas-fraction` (`scenes::GranularGas`, seed 1). `--hooke` adds
LAMMPS `gran/hooke` (Hertz's stiffness linearised at an overlap of 1e-4 d); `--table` runs
bed, rest, dilute, poly and dense with both LAMMPS styles and prints one markdown table of
the medians (CPU ns per particle-step; thermodem's two-thread column is wall time).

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


def pair_style(style, radius):
    """The LAMMPS pair style line: `hertz` (gran/hertz/history) or `hooke` (gran/hooke)."""
    # Hertzian normal stiffness of steel on steel, 4/3 E* with E = 205 GPa, nu = 0.29
    # (LAMMPS's Kn for hertz is a pressure). Tangential 2/7 of it; no damping, friction 0.5.
    e_star = 205e9 / (2.0 * (1.0 - 0.29**2))
    kn = 4.0 / 3.0 * e_star
    if style == "hooke":
        # The linear spring with Hertz's stiffness at an overlap of 1e-4 d on R_eff = r/2:
        # Kn sqrt(R_eff delta) = Kn r 1e-2 [N/m].
        kn *= radius * 1e-2
        return f"pair_style      gran/hooke {kn!r} {2.0 / 7.0 * kn!r} 0.0 0.0 0.5 1"
    return f"pair_style      gran/hertz/history {kn!r} {2.0 / 7.0 * kn!r} 0.0 0.0 0.5 1"


def lammps_input(cells, radius, overlap, dt, steps, skin, style="hertz"):
    a = 2.0 * math.sqrt(2.0) * radius * (1.0 - overlap)
    lo, hi = -0.25, cells - 0.25
    return f"""# Written by benches/lammps/run_lammps_compare.py: the fcc bed of thermodem's
# scenes::fcc_bed ({4 * cells**3} spheres, r = {radius} m, nearest neighbours at
# 2r(1 - {overlap})), stepped {steps} times with {pair_style(style, radius).split()[1]} + nve/sphere.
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
{pair_style(style, radius)}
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


def lammps_data_input(data, dt, steps, skin, thermo, style="hertz", radius=1e-3):
    """The LAMMPS input for spheres read from `data` (written by fcc_bed_bench --dump-lammps)."""
    return f"""# Written by benches/lammps/run_lammps_compare.py: the spheres of {data.name}
# (written by fcc_bed_bench --dump-lammps), stepped {steps} times with {pair_style(style, radius).split()[1]}.
units           si
atom_style      sphere
dimension       3
boundary        s s s
newton          off
comm_modify     vel yes
read_data       {data.name}
{pair_style(style, radius)}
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


# The scenes of `--case` (and of `--table`, which runs them all): fcc_bed_bench's arguments,
# the default steps, and each sphere's speed (0: at rest, LAMMPS builds the lattice itself).
CASES = {
    # the pre-compressed bed: every nearest-neighbour pair in contact
    "bed": {"overlap": 1e-4, "speed": 0.0, "steps": 1000, "extra": []},
    # a bed at rest with a 0.4 um gap: neighbours inside the skin, no pair touches
    "rest": {"overlap": -2e-4, "speed": 0.0, "steps": 1000, "extra": []},
    # a dilute gas: volume fraction 1 %, 20 m/s rms, few neighbours within the skin
    "dilute": {"overlap": 0.0, "speed": None, "steps": 1000,
               "extra": ["--gas-fraction", "0.01", "--rms", "20"]},
    # the fast polydisperse gas: radii r (1 +- 0.1), volume fraction 10 %, 300 m/s rms
    "poly": {"overlap": 0.0, "speed": None, "steps": 1000,
             "extra": ["--gas-fraction", "0.1", "--spread", "0.1", "--rms", "300"]},
    # the dense gas: nearest neighbours 1.0001 d apart, 10 m/s in a direction of its own
    "dense": {"overlap": -1e-4, "speed": 10.0, "steps": 1000, "extra": []},
    # the lattice with a 0.4 um gap at 5 m/s (the friction comparison's gas)
    "gas": {"overlap": -2e-4, "speed": 5.0, "steps": 2000, "extra": []},
}


def run_case(args, case):
    """Runs one case in alternating rounds; returns its medians, ratios and contact counts."""
    c = CASES[case]
    steps = args.steps if args.steps is not None else c["steps"]
    overlap = args.overlap if args.overlap is not None else c["overlap"]
    speed = args.speed if args.speed is not None else c["speed"]
    if speed is None:
        speed = 0.0
    if speed == 0.0 and args.friction > 0 and not c["extra"]:
        speed = 0.1
    extra = c["extra"]
    n = 4 * args.cells**3
    tmp = Path(tempfile.mkdtemp())
    data = tmp / "spheres.data"
    # thermodem's own numbers fix the step and the skin for both codes; with velocities (or
    # a gas's random positions) the probe writes the spheres for LAMMPS.
    from_data = speed != 0 or bool(extra)
    dump = ["--dump-lammps", str(data)] if from_data else []
    probe = run_thermodem(args.cells, 1, 1, args.radius, overlap, 0.0, speed, dump + extra)
    dt = probe["dt"]
    skin = 0.1 * 2.0 * args.radius * (1.1 if "--spread" in extra else 1.0)  # 0.1 x 2 r_max
    styles = ["hertz"] + (["hooke"] if args.hooke or args.table else [])
    inputs = {}
    for style in styles:
        if from_data:
            inp = tmp / f"in.spheres.{style}"
            inp.write_text(lammps_data_input(data, dt, steps, skin, max(steps // 4, 1), style,
                                             args.radius))
        else:
            default = (args.cells, steps, args.radius, overlap, style) == (20, 1000, 1e-3, 1e-4, "hertz")
            inp = HERE / "in.fcc_bed" if default else tmp / f"in.fcc_bed.{style}"
            inp.write_text(lammps_input(args.cells, args.radius, overlap, dt, steps, skin, style))
        inputs[style] = inp

    # The thermodem rows: (threads, μ); with friction also μ = 0 on the same spheres.
    runs = [(1, args.friction), (2, args.friction)]
    if args.friction > 0:
        runs.insert(0, (1, 0.0))
    td = {r: [] for r in runs}
    lmp = {style: [] for style in styles}
    load0 = os.getloadavg()
    # Alternating rounds, so that both codes see the same load.
    for _ in range(args.repeats):
        for t, mu in runs:
            td[(t, mu)].append(run_thermodem(args.cells, steps, t, args.radius, overlap, mu, speed,
                                             extra))
        for style in styles:
            lmp[style].append(run_lammps(args.lmp, inputs[style], n))
    # One more, untimed, run of thermodem for its touching pairs over time.
    counted = run_thermodem(args.cells, steps, 1, args.radius, overlap, args.friction, speed,
                            ["--contact-frames", "4"] + extra)
    load1 = os.getloadavg()
    per = lambda t: t / (n * steps) * 1e9
    med = statistics.median
    rows, names = {}, {}
    for style in styles:
        key = "lammps" if style == "hertz" else "lammps_hooke"
        rows[key] = {
            "loop_s": [x["loop_time_s"] for x in lmp[style]],
            "wall_ns": [per(x["loop_time_s"]) for x in lmp[style]],
            "cpu_ns": [per(x["cpu_s"]) for x in lmp[style]],
        }
        names[key] = f"LAMMPS {pair_style(style, args.radius).split()[1]}, 1 core"
    for t, mu in runs:
        key = f"thermodem_{t}" + (f"_mu{mu:g}" if args.friction > 0 else "")
        rows[key] = {
            "loop_s": [x["loop_time_s"] for x in td[(t, mu)]],
            "wall_ns": [x["ns_per_particle_step"] for x in td[(t, mu)]],
            # all threads' CPU time, the whole simulate call (setup and first list build too)
            "cpu_ns": [x["cpu_ns_per_particle_step"] for x in td[(t, mu)]],
        }
        names[key] = f"thermodem verlet, mu {mu:g}, {t} thread{'s' if t > 1 else ''}"
    print(f"{case}: {n} spheres, overlap {overlap:g}, speed {speed:g} m/s {' '.join(extra)}, "
          f"{steps} steps of {dt:.4e} s, skin {skin:g} m, {args.repeats} alternating rounds; "
          f"load average {load0[0]:.1f} before, {load1[0]:.1f} after, on {os.cpu_count()} CPUs")
    print(f"{'code':<44}{'loop [s]':>10}{'wall ns/p-step':>16}{'CPU ns/p-step':>15}    (median; best)")
    for key, r in rows.items():
        print(f"{names[key]:<44}{med(r['loop_s']):>10.3f}{med(r['wall_ns']):>16.1f}{med(r['cpu_ns']):>15.1f}"
              f"    ({min(r['wall_ns']):.1f}; {min(r['cpu_ns']):.1f})")
    keys = [k for k in rows if not k.startswith("lammps")]
    ratios = {}
    for lkey in [k for k in rows if k.startswith("lammps")]:
        lw, lc = med(rows[lkey]["wall_ns"]), med(rows[lkey]["cpu_ns"])
        for key in keys:
            c_, w = med(rows[key]["cpu_ns"]), med(rows[key]["wall_ns"])
            ratios[f"{lkey}/{key}"] = {"cpu": lc / c_, "wall": lw / w}
            print(f"{names[lkey][7:]} / {names[key][10:]}: CPU {lc / c_:.2f}x, wall {lw / w:.2f}x")
    one, two = keys[-2], keys[-1]
    t12 = med(rows[one]["wall_ns"]) / med(rows[two]["wall_ns"])
    print(f"thermodem 1 thread / 2 threads at mu {args.friction:g}, wall = {t12:.2f}x")
    first = td[runs[0]][0]
    print(f"pairs per particle at the start: LAMMPS {lmp['hertz'][0]['contact_pairs_per_particle']:.3f}, "
          f"thermodem {first['contact_pairs_per_particle']:.3f}")
    fmt = lambda xs: ", ".join(f"{x:.3f}" for x in xs)
    print(f"touching pairs per particle over the run: LAMMPS [{fmt(lmp['hertz'][0]['touching_pairs_per_particle'])}], "
          f"thermodem [{fmt(counted['touching_pairs_per_particle'])}]")
    out = {"case": case, "particles": n, "steps": steps, "dt": dt, "overlap": overlap,
           "speed": speed, "extra": extra, "friction": args.friction, "load_average": [load0, load1],
           "rows": rows, "ratios": ratios, "ratio_wall_td1_over_td2": t12,
           "touching_lammps": lmp["hertz"][0]["touching_pairs_per_particle"],
           "touching_thermodem": counted["touching_pairs_per_particle"]}
    print(json.dumps(out))
    return out


def print_table(results):
    """One line per case: CPU ns per particle-step (medians) and the ratios."""
    med = statistics.median
    print()
    print("| case | touching pairs per particle (start; end) | thermodem 1 thread | 2 threads (wall) "
          "| 1 / 2 threads | LAMMPS hertz/history | LAMMPS hooke | hertz / thermodem | hooke / thermodem |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in results:
        rows = r["rows"]
        t1, l1, h1 = (med(rows[k]["cpu_ns"]) for k in ("thermodem_1", "lammps", "lammps_hooke"))
        t2 = med(rows["thermodem_2"]["wall_ns"])
        touch = r["touching_thermodem"]
        print(f"| {r['case']} | {touch[0]:.3f}; {touch[-1]:.3f} | {t1:.1f} | {t2:.1f} "
              f"| {r['ratio_wall_td1_over_td2']:.2f}x | {l1:.1f} | {h1:.1f} | **{l1 / t1:.2f}x** "
              f"| **{h1 / t1:.2f}x** |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", type=int, default=20, help="fcc cells per side (4 cells³ spheres)")
    ap.add_argument("--steps", type=int, default=None, help="steps (the case's: 1000; 2000 for gas)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--radius", type=float, default=1e-3)
    ap.add_argument("--overlap", type=float, default=None, help="the case's (bed: 1e-4)")
    ap.add_argument("--case", choices=sorted(CASES), default="bed", help="the scene (see CASES)")
    ap.add_argument("--gas", action="store_true", help="= --case gas")
    ap.add_argument("--table", action="store_true",
                    help="every case of the table (bed, rest, dilute, poly, dense), with gran/hooke")
    ap.add_argument("--hooke", action="store_true", help="also LAMMPS gran/hooke")
    ap.add_argument("--speed", type=float, default=None,
                    help="each sphere's speed [m/s]: the case's (0.1 with --friction at rest)")
    ap.add_argument("--lmp", default="/usr/bin/lmp")
    ap.add_argument("--friction", type=float, default=0.0, help="thermodem's friction coefficient")
    ap.add_argument("--no-build", action="store_true", help="skip cargo build")
    args = ap.parse_args()
    if not args.no_build:
        subprocess.run(["cargo", "build", "--release", "--example", "fcc_bed_bench"], check=True, cwd=ROOT)
    if args.table:
        results = [run_case(args, case) for case in ("bed", "rest", "dilute", "poly", "dense")]
        print_table(results)
        return
    run_case(args, "gas" if args.gas else args.case)


if __name__ == "__main__":
    main()
