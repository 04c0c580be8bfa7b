#!/usr/bin/env python3
"""Installs the built wheel (or sdist) into fresh venvs and runs it there, away from the source.

    python tools/wheel_check.py [--dist dist] [--python 3.9 --python 3.13]   # make wheel-check
    python tools/wheel_check.py --sdist [--dist dist] [--python 3.11]        # make sdist-check

Wheel mode: for each CPython version, the interpreter is taken from pyenv
($PYENV_ROOT/versions/X.Y.*, else `pythonX.Y` on PATH); a fresh venv in a temporary folder
gets the one wheel of --dist plus pytest, hypothesis, numpy and tqdm, all as binary wheels
(`--only-binary :all:`), with PATH stripped of every folder that holds cargo or rustc (and of
pyenv's shims) and the CARGO_*/RUSTUP_* variables unset, so that nothing can be compiled. Then,
with the temporary folder as the working directory, it checks that `thermodem` and
`thermodem._core` are imported from the venv's site-packages (the abi3 extension), runs
`thermodem paper`, and runs pytest on SUBSET of tests/python (`-m "not slow"`): the tests
import the installed package, since pytest puts tests/python, not python/, on sys.path.

Sdist mode: the one sdist of --dist is copied out of the repository and installed with pip into
a fresh venv (build isolation: pip fetches maturin; cargo compiles from the sdist alone, into the
build's own target folder), then `thermodem paper` runs. It needs only a Rust toolchain and
Python; it takes as long as a release build from scratch.

Every command is echoed with `+`; the exit code is 1 when any step fails.
"""

from __future__ import annotations

import argparse
import glob
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List

ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests" / "python"
#: The pytest subset run against each installed wheel: the paper's numbers, the run and scene
#: API, the scene library, errors, the stubs against the extension, the package's layout and
#: the property tests (the numpy arrays in and out); they need only pytest, hypothesis, numpy
#: and tqdm.
SUBSET = [
    "test_paper.py",
    "test_run.py",
    "test_scene.py",
    "test_scenes.py",
    "test_errors.py",
    "test_stubs.py",
    "test_package_layout.py",
    "test_properties.py",
]
TEST_DEPS = ["pytest>=7", "hypothesis>=6.80", "numpy>=1.21", "tqdm>=4.60"]


def find_python(version: str) -> str:
    root = Path(os.environ.get("PYENV_ROOT", Path.home() / ".pyenv"))
    found = sorted(
        glob.glob(str(root / "versions" / f"{version}.*" / "bin" / f"python{version}")),
        key=lambda p: [int(x) for x in Path(p).parents[1].name.split(".") if x.isdigit()],
    )
    if found:
        return found[-1]
    on_path = shutil.which(f"python{version}")
    if on_path:
        return on_path
    sys.exit(f"wheel_check: no CPython {version}: neither {root}/versions/{version}.* nor python{version} on PATH")


def no_rust_env() -> Dict[str, str]:
    """The environment less every PATH folder that holds cargo or rustc, pyenv's shims and the
    Rust variables."""
    keep = []
    for d in os.environ.get("PATH", "").split(os.pathsep):
        if not d or "shims" in Path(d).parts or "/.pyenv/" in d + "/":
            continue
        if any(os.access(os.path.join(d, t), os.X_OK) for t in ("cargo", "rustc", "rustup")):
            continue
        keep.append(d)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("CARGO", "RUSTUP", "PYO3", "VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME"))}
    env["PATH"] = os.pathsep.join(keep)
    for tool in ("cargo", "rustc"):
        if shutil.which(tool, path=env["PATH"]):
            sys.exit(f"wheel_check: {tool} is still on the stripped PATH {env['PATH']}")
    return env


def run(cmd: List[str], env: Dict[str, str], cwd: Path) -> None:
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, env=env, cwd=cwd, check=True)


def one(dist: Path, pattern: str) -> Path:
    files = sorted(dist.glob(pattern))
    if len(files) != 1:
        sys.exit(f"wheel_check: expected one {pattern} in {dist}, found {[f.name for f in files]} (make wheel)")
    return files[0]


def check_wheel(wheel: Path, version: str) -> float:
    t0 = time.perf_counter()
    python = find_python(version)
    with tempfile.TemporaryDirectory(prefix=f"thermodem-wheel-{version}-") as tmp:
        work = Path(tmp)
        venv = work / "venv"
        env = no_rust_env()
        run([python, "-m", "venv", str(venv)], env, work)
        env["PATH"] = str(venv / "bin") + os.pathsep + env["PATH"]
        env["VIRTUAL_ENV"] = str(venv)
        py = str(venv / "bin" / "python")
        print(f"== CPython {version} ({python}), PATH={env['PATH']}", flush=True)
        run(["sh", "-c", "command -v cargo rustc || echo 'no cargo, no rustc on PATH'"], env, work)
        pip = [py, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--only-binary", ":all:"]
        run(pip + [str(wheel)] + TEST_DEPS, env, work)
        probe = (
            "import sys; sys.path.insert(0, %r); import thermodem, thermodem._core as c; "
            "print(sys.version.split()[0], thermodem.__file__, c.__file__); "
            "assert '/site-packages/' in thermodem.__file__ and c.__file__.endswith('.abi3.so')"
        ) % str(TESTS)
        run([py, "-c", probe], env, work)
        run(["thermodem", "paper"], env, work)
        tests = [str(TESTS / t) for t in SUBSET]
        run([py, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not slow", *tests], env, work)
    return time.perf_counter() - t0


def check_sdist(sdist: Path, version: str) -> float:
    t0 = time.perf_counter()
    python = find_python(version)
    with tempfile.TemporaryDirectory(prefix="thermodem-sdist-") as tmp:
        work = Path(tmp)
        copy = work / sdist.name
        shutil.copy(sdist, copy)
        venv = work / "venv"
        env = {k: v for k, v in os.environ.items() if not k.startswith(("CARGO_TARGET", "VIRTUAL_ENV", "PYO3"))}
        run([python, "-m", "venv", str(venv)], env, work)
        env["PATH"] = str(venv / "bin") + os.pathsep + env["PATH"]
        py = str(venv / "bin" / "python")
        run([py, "-m", "pip", "install", "--disable-pip-version-check", "--no-cache-dir", str(copy)], env, work)
        run(["thermodem", "paper"], env, work)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dist", type=Path, default=ROOT / "dist")
    ap.add_argument("--python", action="append", help="CPython X.Y (repeatable)")
    ap.add_argument("--sdist", action="store_true", help="build and check the sdist instead")
    args = ap.parse_args()
    args.dist = args.dist.resolve()
    times = {}
    try:
        if args.sdist:
            sdist = one(args.dist, "thermodem-*.tar.gz")
            for v in args.python or ["3.11"]:
                times[v] = check_sdist(sdist, v)
            what = sdist.name
        else:
            wheel = one(args.dist, "thermodem-*.whl")
            print(f"wheel: {wheel.name}, {wheel.stat().st_size / 1e6:.2f} MB", flush=True)
            for v in args.python or ["3.9", "3.13"]:
                times[v] = check_wheel(wheel, v)
            what = wheel.name
    except subprocess.CalledProcessError as e:
        print(f"wheel_check: failed: {' '.join(map(str, e.cmd))} exited {e.returncode}", file=sys.stderr)
        return 1
    for v, t in times.items():
        print(f"wheel_check: {what} on CPython {v}: passed in {t:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
