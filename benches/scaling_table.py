#!/usr/bin/env python3
"""Prints the cost per particle-step from `cargo bench --bench scaling` (criterion's output).

    python3 benches/scaling_table.py [--criterion-dir target/criterion]

For each group (fcc_bed_verlet, crossover/...) and size N: the mean time of one Verlet step
and that time divided by N, with criterion's 95 % confidence interval.
"""
import argparse
import json
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main():
    default = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "criterion"
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--criterion-dir", type=Path, default=default)
    args = ap.parse_args()
    rows = []
    for est in sorted(args.criterion_dir.glob("**/new/estimates.json")):
        bench = est.parent.parent.relative_to(args.criterion_dir)
        parts = bench.parts
        if parts[0] not in ("fcc_bed_verlet", "crossover"):
            continue
        try:
            n = int(parts[-1])
        except ValueError:
            continue
        e = json.loads(est.read_text())["mean"]
        rows.append(("/".join(parts[:-1]), n, e["point_estimate"], e["confidence_interval"]))
    rows.sort()
    print(f"{'benchmark':<28}{'N':>10}{'step [ms]':>12}{'ns/particle-step':>18}{'95% CI':>20}")
    for name, n, t, ci in rows:
        lo, hi = ci["lower_bound"] / n, ci["upper_bound"] / n
        print(f"{name:<28}{n:>10}{t / 1e6:>12.4f}{t / n:>18.1f}{f'{lo:.1f}-{hi:.1f}':>20}")
    series = [(n, t / n) for name, n, t, _ in rows if name == "fcc_bed_verlet"]
    if series:
        per = [p for _, p in series]
        print(f"fcc_bed_verlet: max/min cost per particle-step = {max(per) / min(per):.2f} (goal <= 1.5)")


if __name__ == "__main__":
    main()
