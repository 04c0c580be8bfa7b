#!/usr/bin/env python3
"""What calling thermodem from Python costs: a whole paper run from Python against the same
run from Rust.

    python benches/python_overhead.py [--repeats 21] [--rounds 5] [--max-ratio 1.2]

Python: `td.simulate(td.Scene.paper())` (RK4, dt = 1 ns, 25 μs, a frame every 10 steps, the
arrays returned as numpy), wall time around the call. Rust: `benches/bin/paper_timing.rs`, the same
`simulate(&Scene::paper(), ...)` into an in-memory `Recorder`, wall time around the call, built
with `cargo build --release` (the profile the extension is built with). The two alternate in
rounds so that both see the same machine load; each side's median over all its runs is
reported with the ratio, and the script exits 1 when the ratio exceeds --max-ratio.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import thermodem as td

ROOT = Path(__file__).resolve().parents[1]


def rust_binary() -> Path:
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "--example", "paper_timing"],
        cwd=ROOT,
        check=True,
    )
    meta = json.loads(
        subprocess.run(
            ["cargo", "metadata", "--format-version", "1", "--no-deps"],
            cwd=ROOT,
            check=True,
            capture_output=True,
            text=True,
        ).stdout
    )
    return Path(meta["target_directory"]) / "release" / "examples" / "paper_timing"


def rust_times(binary: Path, repeats: int) -> list:
    out = subprocess.run(
        [str(binary), str(repeats), "--all"], check=True, capture_output=True, text=True
    ).stdout
    return json.loads(out)["times_s"]


def python_times(repeats: int) -> list:
    scene = td.Scene.paper()
    td.simulate(scene)  # warm-up, as the Rust side does
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run = td.simulate(scene)
        times.append(time.perf_counter() - t0)
        assert run.n_frames == 2501
    return times


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=21, help="runs per side per round")
    ap.add_argument("--rounds", type=int, default=5, help="alternating rounds")
    ap.add_argument("--max-ratio", type=float, default=1.2)
    args = ap.parse_args()
    binary = rust_binary()
    rust, py = [], []
    for _ in range(args.rounds):
        rust += rust_times(binary, args.repeats)
        py += python_times(args.repeats)
    r_med, p_med = statistics.median(rust), statistics.median(py)
    ratio = p_med / r_med
    result = {
        "runs_per_side": len(rust),
        "rust_median_s": r_med,
        "python_median_s": p_med,
        "ratio": ratio,
        "rust_min_s": min(rust),
        "python_min_s": min(py),
        "ratio_of_minima": min(py) / min(rust),
        "max_ratio": args.max_ratio,
    }
    print(
        f"paper run (25 000 RK4 steps, 2501 frames), {len(rust)} runs per side:\n"
        f"  Rust   median {r_med * 1e3:8.3f} ms   (min {min(rust) * 1e3:.3f} ms)\n"
        f"  Python median {p_med * 1e3:8.3f} ms   (min {min(py) * 1e3:.3f} ms)\n"
        f"  ratio Python/Rust: {ratio:.3f} (medians), {min(py) / min(rust):.3f} (minima); "
        f"limit {args.max_ratio}"
    )
    print(json.dumps(result))
    return 0 if ratio <= args.max_ratio else 1


if __name__ == "__main__":
    sys.exit(main())
