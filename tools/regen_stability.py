#!/usr/bin/env python3
"""Regenerates docs/STABILITY.md and its figures (docs/img/stability_*.png) with the installed
thermodem's stress suite (`thermodem.stress`), stamped with this checkout's commit.

    python tools/regen_stability.py [--quick] [--long-steps N] [--no-plots]
    make docs-stability

The suite is `thermodem stress` (what a user runs on an installed package); this tool adds
what only the repository knows: where the page lives, the commit it describes and which
tests run fast subsets of it. Needs the package installed from this checkout (`make install`),
or the commit in the stamp would not describe the code that ran. Takes about 15-25 minutes on
2 cores.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "STABILITY.md"
IMG = ROOT / "docs" / "img"


def revision() -> str:
    """The checkout's commit (short), with `+dirty` when tracked files differ from it."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True,
                              check=True, timeout=30).stdout.strip()

    try:
        rev = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return rev + ("+dirty" if dirty else "")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="regen_stability.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="the quick suite (not for the committed page)")
    p.add_argument("--long-steps", type=int, default=None, metavar="N")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--out", type=Path, default=OUT, help=f"the page (default: {OUT.relative_to(ROOT)})")
    p.add_argument("--img", type=Path, default=IMG, help=f"its figures (default: {IMG.relative_to(ROOT)})")
    args = p.parse_args(argv)

    from thermodem import stress

    rev = revision()
    results = stress.run_suite(quick=args.quick, long_steps=args.long_steps)
    intro = (
        f"Written by `make docs-stability` (`tools/regen_stability.py`, which runs the stress suite "
        f"of `thermodem stress`, `python/thermodem/stress.py`) at commit {rev}: "
        f"{stress.run_note(results)}. Every number below is measured by that command; rerun it to "
        "regenerate this page. Fast subsets run as tests (`tests/stress.rs`, "
        "`tests/python/test_stress.py`); the input fuzzers are `tests/fuzz_scene.rs` and "
        "`tests/python/test_fuzz_api.py`."
    )
    for f in stress.write_report(results, args.out, args.img, plots=not args.no_plots, intro=intro):
        print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
