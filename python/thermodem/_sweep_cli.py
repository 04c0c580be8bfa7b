"""`thermodem sweep SCENE.toml --vary PATH=SPEC ...`: a scene file over a grid of parameters,
on dask (thermodem.sweep). Registered by cli.py; imports nothing of it."""

from __future__ import annotations

import argparse
import math
import re
import sys
from typing import Any, Dict, List, Tuple

import numpy as np

from . import _core
from ._cli_common import UserError, dt_arg, seconds_arg
from ._run import SCENE

_INT = re.compile(r"^[+-]?\d+$")


def _scalar(text: str) -> Any:
    t = text.strip()
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    if _INT.match(t):
        return int(t)
    try:
        return float(t)
    except ValueError:
        return t  # a name: a material, a stepper, ...


def parse_vary(text: str) -> Tuple[str, List[Any]]:
    """PATH=start:stop:count (count evenly spaced values, both ends included) or PATH=a,b,c."""
    name, sep, spec = text.partition("=")
    name, spec = name.strip(), spec.strip()
    if not sep or not name or not spec:
        raise argparse.ArgumentTypeError(
            f"expected PATH=start:stop:count or PATH=a,b,c (e.g. particles.0.velocity.x=100:1000:10), "
            f"got {text!r}"
        )
    if ":" in spec:
        parts = spec.split(":")
        try:
            if len(parts) != 3:
                raise ValueError
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name}: expected start:stop:count (two numbers and a whole count), got {spec!r}"
            ) from None
        if count < 1 or not (math.isfinite(start) and math.isfinite(stop)):
            raise argparse.ArgumentTypeError(
                f"{name}: expected finite start and stop and a count >= 1, got {spec!r}"
            )
        return name, np.linspace(start, stop, count).tolist()
    values = [v for v in spec.split(",")]
    if any(not v.strip() for v in values):
        raise argparse.ArgumentTypeError(f"{name}: empty value in the list {spec!r}")
    return name, [_scalar(v) for v in values]


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a scene file over a grid of parameters (on dask)",
        description="Runs SCENE.toml once per parameter point and prints a table of the runs' "
        "summaries. Each --vary sets a field of the scene file by its path (particles.0."
        "velocity.x, particles.1.radius, materials.0.density, run.dt; indices from 0, x/y/z "
        "for vector components) to start:stop:count evenly spaced values (both ends "
        "included) or a comma list; several --vary give their cartesian product. Runs on an "
        "embedded dask LocalCluster sized to this machine, or on --scheduler. Needs "
        "thermodem[sweep].",
    )
    p.add_argument("scene", metavar="SCENE.toml", help="the scene file")
    p.add_argument(
        "--vary",
        action="append",
        type=parse_vary,
        required=True,
        metavar="PATH=SPEC",
        help="a parameter: PATH=start:stop:count or PATH=a,b,c (repeat for a product)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="address of a running dask scheduler, e.g. tcp://10.0.0.5:8786 "
        "(default: an embedded LocalCluster)",
    )
    p.add_argument(
        "--workers", type=int, metavar="N", help="workers of the embedded cluster (default: cores)"
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help="one result file per point in DIR; points whose file exists are skipped (restart)",
    )
    p.add_argument("--log", action="store_true", help="also one run log per point in --out")
    p.add_argument(
        "--retry-failed", action="store_true", help="re-run the points that failed before"
    )
    p.add_argument(
        "--stepper", choices=_core.steppers(), default=SCENE, help="time stepper (default: the scene's)"
    )
    p.add_argument(
        "--dt", type=dt_arg, default=SCENE, metavar="DT", help="step size [s] or 'auto' (default: the scene's)"
    )
    p.add_argument(
        "--t-end", type=seconds_arg, default=SCENE, metavar="T", help="end time [s] (default: the scene's)"
    )
    p.add_argument("--csv", metavar="FILE", help="write the whole table as CSV (- for stdout)")
    p.add_argument(
        "--no-progress", action="store_true", help="no progress bar (default: on a terminal)"
    )
    p.set_defaults(func=run)


_SHOWN = ("status", "peak_pressure", "max_temperature_rise", "contact_duration", "error")
_UNITS = {"peak_pressure": "Pa", "max_temperature_rise": "K", "contact_duration": "s"}


def run(args: argparse.Namespace) -> int:
    from importlib.util import find_spec

    from .sweep import sweep

    missing = [m for m in ("distributed", "pandas") if find_spec(m) is None]
    if missing:
        raise UserError(
            f"sweep needs {' and '.join(missing)}: pip install 'thermodem[sweep]'"
        )
    params: Dict[str, List[Any]] = {}
    for name, values in args.vary:
        if name in params:
            raise UserError(f"--vary {name} is given twice")
        params[name] = values
    if args.log and args.out is None:
        raise UserError("--log needs --out DIR")
    kw = {k: getattr(args, k) for k in ("stepper", "dt", "t_end") if getattr(args, k) is not SCENE}
    try:
        table = sweep(
            args.scene,
            params,
            client=args.scheduler,
            workers=args.workers,
            out=args.out,
            log=args.log,
            retry_failed=args.retry_failed,
            progress=False if args.no_progress else None,
            **kw,
        )
    except TypeError as e:
        raise UserError(str(e)) from None
    if args.csv == "-":
        table.to_csv(sys.stdout, index=False)
    else:
        if args.csv is not None:
            table.to_csv(args.csv, index=False)
        cols = ["point", *params, *(c for c in _SHOWN if c in table.columns)]
        shown = table[cols].copy()
        shown["error"] = shown["error"].map(lambda e: "" if e is None else e)
        shown = shown.rename(columns={c: f"{c} [{u}]" for c, u in _UNITS.items()})
        print(shown.to_string(index=False, float_format=lambda x: f"{x:.6g}"))
    failed = int((table["status"] != "ok").sum())
    cached = int(table["cached"].sum())
    note = f"{len(table)} points: {len(table) - failed} ok, {failed} failed"
    if args.out is not None:
        note += f"; {cached} from existing results in {args.out}"
    if args.csv not in (None, "-"):
        note += f"; table in {args.csv}"
    print(note, file=sys.stderr if args.csv == "-" else sys.stdout)
    return 0
