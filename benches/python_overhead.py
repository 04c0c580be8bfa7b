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

    python benches/python_overhead.py --one-step [--samples 15]

The fixed cost of a call, in parts: `td.simulate(scene, t_end=dt, dt=dt)` of the paper's scene
for one RK4 step (dt = 1 ns), end to end, and what it is made of, each the median of
1000 x --samples single calls (GC off): `RunSettings.replace` of
the two keywords, `_core.run` (the extension: the run plus the numpy arrays and the summary
dict), the wrapper (the rest of `td.simulate`: keywords, `Run`); and from Rust
(`paper_timing --one-step`, the same release build): `Model::new`, the run into a
`NoObserver`, and into a `Recorder`. The bindings' share is `_core.run` less the Rust run into
a `Recorder`.

    python benches/python_overhead.py --abi3 [--rounds 5] [--samples 7]     # make bench-abi3

What the stable ABI costs per call: the extension is built twice with maturin in release, as the
`cp39-abi3` wheel (pyo3's `abi3-py39`, the default) and for this interpreter only
(`--no-default-features`), each installed with the same numpy into its own venv under
target/bench-abi3/. A worker in each venv times OPS (small calls that cross the boundary:
strings, pyclass getters and constructors, keyword parsing, numpy arrays out and in, a short
run), each as the median of --samples timeit samples of about 20 ms; the two workers alternate
over --rounds rounds (the order swapped each round) so that both see the same load. Reported
per call: the median over all samples of each build, and abi3/version-specific.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
import timeit
from pathlib import Path
from typing import Callable, Dict, List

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
    import thermodem as td

    scene = td.Scene.paper()
    td.simulate(scene)  # warm-up, as the Rust side does
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run = td.simulate(scene)
        times.append(time.perf_counter() - t0)
        assert run.n_frames == 2501
    return times


def ops() -> Dict[str, Callable[[], object]]:
    """The calls timed by --abi3, each crossing the Python/Rust boundary in its own way."""
    import numpy as np

    import thermodem as td

    steel = td.Material.named("steel-4340")
    paper = td.Scene.paper()
    pos = np.arange(300, dtype=float).reshape(100, 3) * 1e-2
    short = td.Scene.paper()
    dt = 1e-9

    def add_100() -> object:
        s = td.Scene()
        return s.add_particles(pos, radii=1e-3, material=steel)

    return {
        "Material.named(str)": lambda: td.Material.named("steel-4340"),
        "Material.density (getter)": lambda: steel.density,
        "Scene.paper()": td.Scene.paper,
        "Scene.positions (numpy out)": lambda: paper.positions,
        "RunSettings(**kw)": lambda: td.RunSettings(stepper="verlet", dt=dt, t_end=1e-6),
        "td.materials() (list of str)": td.materials,
        "Scene + add_particles(100) (numpy in)": add_100,
        "simulate(paper, 10 steps)": lambda: td.simulate(short, t_end=10 * dt, dt=dt),
    }


def worker(samples: int) -> int:
    """Per-call seconds of each of OPS: `samples` samples of about 20 ms each."""
    import thermodem as td

    out: Dict[str, List[float]] = {}
    for name, f in ops().items():
        timer = timeit.Timer(f)
        number, t = timer.autorange()  # also the warm-up
        number = max(1, int(number * 0.02 / max(t, 1e-9)))
        out[name] = [t / number for t in timer.repeat(repeat=samples, number=number)]
    print(json.dumps({"core": td._core.__file__, "per_call_s": out}))
    return 0


def build_pair(base: Path) -> Dict[str, Path]:
    """The two builds, each installed into its own venv; returns their interpreters."""
    import importlib.metadata

    numpy = importlib.metadata.version("numpy")
    pythons = {}
    for kind, extra in (("abi3", []), ("version-specific", ["--no-default-features"])):
        venv, wheels = base / f"venv-{kind}", base / f"wheels-{kind}"
        if not (venv / "bin" / "python").exists():
            subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        py = venv / "bin" / "python"
        shutil.rmtree(wheels, ignore_errors=True)
        cmd = [sys.executable, "-m", "maturin", "build", "--release", "--interpreter", str(py)]
        subprocess.run(cmd + ["--out", str(wheels)] + extra, cwd=ROOT, check=True)
        (wheel,) = wheels.glob("*.whl")
        pip = [str(py), "-m", "pip", "install", "--quiet", "--disable-pip-version-check"]
        subprocess.run(pip + [f"numpy=={numpy}"], check=True)
        subprocess.run(pip + ["--force-reinstall", "--no-deps", str(wheel)], check=True)
        print(f"{kind}: {wheel.name}", flush=True)
        pythons[kind] = py
    return pythons


def abi3_main(rounds: int, samples: int) -> int:
    pythons = build_pair(ROOT / "target" / "bench-abi3")
    pooled: Dict[str, Dict[str, List[float]]] = {k: {} for k in pythons}
    cores = {}
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    for r in range(rounds):
        order = list(pythons) if r % 2 == 0 else list(reversed(list(pythons)))
        for kind in order:
            cmd = [str(pythons[kind]), __file__, "--worker", "--samples", str(samples)]
            got = json.loads(
                subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
            )
            cores[kind] = Path(got["core"]).name
            for name, ts in got["per_call_s"].items():
                pooled[kind].setdefault(name, []).extend(ts)
    a, v = pooled["abi3"], pooled["version-specific"]
    n = len(next(iter(a.values())))
    print(
        f"\nper-call time, median of {n} samples per build ({rounds} alternating rounds), "
        f"{sys.version.split()[0]}: abi3 = {cores['abi3']}, "
        f"version-specific = {cores['version-specific']}\n"
    )
    print("| call | abi3 | version-specific | abi3 / version-specific |")
    print("| --- | ---: | ---: | ---: |")
    ratios = {}
    for name in a:
        ma, mv = statistics.median(a[name]), statistics.median(v[name])
        ratios[name] = ma / mv
        print(f"| {name} | {ma * 1e6:.3f} μs | {mv * 1e6:.3f} μs | {ma / mv:.3f} |")
    geo = statistics.geometric_mean(ratios.values())
    worst = max(ratios, key=ratios.__getitem__)
    print(f"\ngeometric mean of the ratios: {geo:.3f}; largest: {ratios[worst]:.3f} ({worst})")
    print(json.dumps({"ratios": ratios, "geometric_mean": geo}))
    return 0


def per_call(f: Callable[[], object], calls: int) -> float:
    """The median time of `calls` single calls of f (after calls/10 untimed ones): on a
    loaded machine, a call that a preemption lands in is an outlier the median drops."""
    for _ in range(calls // 10):
        f()
    times = []
    clock = time.perf_counter
    for _ in range(calls):
        t0 = clock()
        f()
        times.append(clock() - t0)
    return statistics.median(times)


def one_step_main(samples: int) -> int:
    import thermodem as td
    from thermodem import _core

    scene = td.Scene.paper()
    dt = 1e-9
    settings = scene.run.replace(t_end=dt, dt=dt)
    parts = {
        "td.simulate (1 RK4 step, end to end)": lambda: td.simulate(scene, t_end=dt, dt=dt),
        "RunSettings.replace(t_end, dt)": lambda: scene.run.replace(t_end=dt, dt=dt),
        "_core.run (extension)": lambda: _core.run(scene, settings),
    }
    import gc

    gc.disable()
    try:
        got = {name: per_call(f, 1000 * samples) for name, f in parts.items()}
    finally:
        gc.enable()
    names = list(parts)
    got["wrapper (simulate - replace - _core.run)"] = got[names[0]] - got[names[1]] - got[names[2]]
    binary = rust_binary()
    out = subprocess.run([str(binary), "--one-step"], check=True, capture_output=True, text=True)
    rust = json.loads(out.stdout)
    got["Rust: Model::new"] = rust["model_new_s"]
    got["Rust: simulate into NoObserver"] = rust["simulate_no_observer_s"]
    got["Rust: simulate into Recorder"] = rust["simulate_recorder_s"]
    got["bindings (_core.run - Rust with Recorder)"] = (
        got["_core.run (extension)"] - rust["simulate_recorder_s"])
    print(f"one RK4 step of the paper's scene, median of {1000 * samples} calls each:")
    print("| part | μs |")
    print("| --- | ---: |")
    for name, t in got.items():
        print(f"| {name} | {t * 1e6:.2f} |")
    print(json.dumps({k: v for k, v in got.items()}))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=21, help="runs per side per round")
    ap.add_argument("--rounds", type=int, default=5, help="alternating rounds")
    ap.add_argument("--max-ratio", type=float, default=1.2)
    ap.add_argument("--abi3", action="store_true", help="abi3 against a version-specific build")
    ap.add_argument("--samples", type=int, default=7, help="--abi3: samples per call per round")
    ap.add_argument("--one-step", action="store_true", help="the fixed cost of a call, in parts")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one_step:
        return one_step_main(args.samples)
    if args.worker:
        return worker(args.samples)
    if args.abi3:
        return abi3_main(args.rounds, args.samples)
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
