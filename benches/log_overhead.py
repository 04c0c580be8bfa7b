"""Logging overhead seen from Python: `td.simulate(scene, log="x.mcap")` against the same
`td.simulate` without a log (which records the same frames in memory), for the paper's example
recording 1000 frames (RK4, 1 ns, a frame every 25 steps).

    python benches/log_overhead.py [REPEATS]

Alternates plain and logged calls REPEATS times (default 30) and prints medians and minima of
the wall time and the process CPU time, the median of the ratios of each logged call to the
plain call before it, and the load average (the logger's writer thread runs beside the stepping
thread). The Rust side, with the 32 000-sphere bed: `cargo run --release --example log_overhead`.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time

import thermodem as td


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 30
    scene = td.Scene.paper()
    path = os.path.join(tempfile.mkdtemp(), "paper.mcap")
    load_before = os.getloadavg()[0]
    plain, logged, plain_cpu, logged_cpu = [], [], [], []
    frames = 0
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        td.simulate(scene, record_every=25)
        plain.append(time.perf_counter() - t)
        plain_cpu.append(time.process_time() - c)
        if os.path.exists(path):
            os.remove(path)  # a fresh file each time, like the first run
        t, c = time.perf_counter(), time.process_time()
        run = td.simulate(scene, record_every=25, log=path)
        logged.append(time.perf_counter() - t)
        logged_cpu.append(time.process_time() - c)
        frames = run.n_frames
    size = os.path.getsize(path)

    def line(name: str, p: list, l: list) -> str:
        mp, ml = statistics.median(p), statistics.median(l)
        bp, bl = min(p), min(l)
        # Each logged call against the plain call just before it: robust to the load drifting.
        paired = statistics.median(b / a for a, b in zip(p, l) if a > 0)
        return (
            f"  {name}: median plain {mp * 1e3:.2f} ms, logged {ml * 1e3:.2f} ms "
            f"({100 * (ml / mp - 1):+.1f} %); median of paired ratios {100 * (paired - 1):+.1f} %; "
            f"best plain {bp * 1e3:.2f} ms, logged {bl * 1e3:.2f} ms ({100 * (bl / bp - 1):+.1f} %)"
        )

    print(
        f"paper, {frames} frames, file {size / 1e3:.0f} kB, {repeats} repeats, "
        f"load average {load_before:.2f} -> {os.getloadavg()[0]:.2f}"
    )
    print(line("wall", plain, logged))
    print(line("cpu ", plain_cpu, logged_cpu))


if __name__ == "__main__":
    main()
