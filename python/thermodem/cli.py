"""The `thermodem` command.

    thermodem paper [--stepper S] [--dt DT] [--json] [--plot DIR] [--log FILE]
    thermodem run SCENE.toml [--stepper S] [--dt DT] [--t-end T] [--json] [--log FILE]
    thermodem inspect FILE.mcap
    thermodem recover IN.mcap OUT.mcap
    thermodem bench work-precision [--out DIR] [--quick] [--peers DIR]
    thermodem sweep SCENE.toml --vary PATH=start:stop:count|a,b,c ... [--scheduler ADDR] [--out DIR]
    thermodem stress [--out FILE] [--img DIR] [--quick] [--long-steps N]

User errors (bad input, missing files, unstable runs, Ctrl-C) print one line on stderr and exit
non-zero without a traceback: 1 for an error, 2 for a bad command line, 130 for Ctrl-C, 143
for SIGTERM (which stops a run as Ctrl-C does, closing its log).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, Dict, List, Optional, Sequence

from . import _core
from ._cli_common import Terminated, UserError, dt_arg, one_line, seconds_arg, sigterm_as_interrupt
from ._paper import failed as paper_failed
from ._paper import render as render_paper
from ._run import SCENE, Run, resume, simulate


# The shared helpers live in the leaf `_cli_common`; the old names stay importable from here.
_UserError = UserError
_dt = dt_arg
_seconds = seconds_arg


def _add_run_options(p: argparse.ArgumentParser, dt_help: str) -> None:
    p.add_argument(
        "--stepper",
        choices=_core.steppers(),
        default=SCENE,
        help="time stepper (default: the scene's)",
    )
    p.add_argument("--dt", type=dt_arg, default=SCENE, metavar="DT", help=dt_help)
    p.add_argument("--json", action="store_true", help="print the run's summary as JSON")
    p.add_argument(
        "--log",
        metavar="FILE",
        help="also write the run to FILE (format by suffix: .npz, or .mcap streamed while "
        "stepping, for Foxglove and thermodem.read_mcap)",
    )
    p.add_argument(
        "--log-channels",
        metavar="CH,...",
        type=lambda s: [c for c in s.split(",") if c],
        default=None,
        help="channels of an .mcap log: particles,energy,scene (default: all)",
    )
    p.add_argument(
        "--progress", action="store_true", help="show a progress bar on stderr"
    )


def _add_checkpoint_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--checkpoint",
        metavar="FILE",
        default=SCENE,
        help="write a checkpoint to FILE at the end, on Ctrl-C/SIGTERM and every "
        "--checkpoint-every steps (docs/CHECKPOINTS.md)",
    )
    p.add_argument(
        "--checkpoint-every", type=int, default=SCENE, metavar="N", help="steps between checkpoints"
    )


def _checkpoint_settings(args: argparse.Namespace) -> Dict[str, Any]:
    return {
        k: v
        for k, v in (("checkpoint", args.checkpoint), ("checkpoint_every", args.checkpoint_every))
        if v is not SCENE
    }


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="thermodem",
        description="Colliding spheres that carry internal energy (Mie–Grüneisen EOS, "
        "Hamilton's equations). SI units.",
    )
    parser.add_argument("--version", action="version", version=f"thermodem {_core.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    paper = sub.add_parser(
        "paper",
        help="run the paper's example and print our figures beside the paper's",
        description="Runs the paper's example (Son et al., Table I: two 4340-steel spheres, "
        "r = 2 cm, ±250 m/s, RK4 at dt = 1 ns for 25 μs) and prints thermodem's figures "
        "beside the paper's.",
    )
    _add_run_options(paper, "step size [s], or 'auto' (default: 1e-9, the paper's)")
    paper.add_argument(
        "--plot",
        metavar="DIR",
        help="write the paper's Figs. 2–5 as PNGs into DIR (needs thermodem[plot])",
    )
    paper.set_defaults(func=_cmd_paper)

    run = sub.add_parser(
        "run",
        help="run a scene file",
        description="Runs a scene file (TOML; see examples/*.toml) and prints its summary.",
    )
    run.add_argument("scene", metavar="SCENE.toml", help="the scene file")
    _add_run_options(run, "step size [s], or 'auto' (default: the scene's)")
    run.add_argument(
        "--t-end", type=seconds_arg, default=SCENE, metavar="T", help="end time [s] (default: the scene's)"
    )
    _add_checkpoint_options(run)
    run.set_defaults(func=_cmd_run)

    resume_p = sub.add_parser(
        "resume",
        help="continue a run from its checkpoint",
        description="Continues the run that wrote CHECKPOINT (run --checkpoint, or [run] "
        "checkpoint in the scene file) bit for bit, to --t-end, and prints the summary of the "
        "whole run (docs/CHECKPOINTS.md).",
    )
    resume_p.add_argument("checkpoint", metavar="CHECKPOINT", help="the checkpoint file")
    resume_p.add_argument(
        "--t-end", type=seconds_arg, default=SCENE, metavar="T",
        help="end time [s] (default: the original run's)",
    )
    resume_p.add_argument("--json", action="store_true", help="print the run's summary as JSON")
    resume_p.add_argument("--log", metavar="FILE", help="also write the resumed part to FILE (.npz or .mcap)")
    resume_p.add_argument("--progress", action="store_true", help="show a progress bar on stderr")
    _add_checkpoint_options(resume_p)
    resume_p.set_defaults(func=_cmd_resume, log_channels=None)

    inspect = sub.add_parser(
        "inspect",
        help="print what an MCAP run log holds",
        description="Prints an MCAP run log's header, channels with their message counts, "
        "attachments, metadata and the run's summary (or the error that stopped it).",
    )
    inspect.add_argument("file", metavar="FILE.mcap", help="the run log")
    inspect.set_defaults(func=_cmd_inspect)
    recover = sub.add_parser(
        "recover",
        help="rewrite a log cut short (killed run, full disk) as a closed one",
        description="Rewrites an MCAP run log that was cut short (SIGKILL, a full disk) or "
        "damaged as a closed log: every complete frame, the metadata and the scene, a summary "
        "section, and an `error` record saying where the input ends.",
    )
    recover.add_argument("input", metavar="IN.mcap", help="the log cut short")
    recover.add_argument("output", metavar="OUT.mcap", help="the closed log to write")
    recover.set_defaults(func=_cmd_recover)
    from .bench import add_parser as add_bench_parser  # `thermodem bench work-precision`

    add_bench_parser(sub)
    from ._sweep_cli import add_parser as add_sweep_parser  # `thermodem sweep` (thermodem.sweep)

    add_sweep_parser(sub)
    from .stress import add_parser as add_stress_parser  # `thermodem stress`

    add_stress_parser(sub)
    from ._materials_cli import add_parser as add_materials_parser  # `thermodem materials`

    add_materials_parser(sub)
    return parser


def _cmd_inspect(args: argparse.Namespace) -> int:
    from .log import inspect_text

    print(inspect_text(args.file))
    return 0


def _cmd_recover(args: argparse.Namespace) -> int:
    from .log import recover_text

    print(recover_text(args.input, args.output))
    return 0


def _simulate(scene: _core.Scene, args: argparse.Namespace) -> Run:
    _check_log_options(args)
    return simulate(
        scene,
        stepper=args.stepper,
        dt=args.dt,
        t_end=getattr(args, "t_end", SCENE),
        log=args.log,
        log_channels=args.log_channels,
        progress=args.progress,
        **(_checkpoint_settings(args) if hasattr(args, "checkpoint") else {}),
    )


def _print_json(summary: Dict[str, Any]) -> None:
    print(json.dumps(summary, indent=2, allow_nan=False))


def _cmd_paper(args: argparse.Namespace) -> int:
    if args.plot is not None:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise UserError(
                "--plot needs matplotlib: pip install 'thermodem[plot]'"
            ) from None
    run = _simulate(_core.Scene.paper(), args)
    summary = run.summary()
    if args.json:
        _print_json(summary)
    else:
        print(render_paper(summary, _core.__version__))
    if args.plot is not None:
        from ._plot import paper_figures

        for p in paper_figures(run, args.plot):
            print(f"wrote {p}", file=sys.stderr if args.json else sys.stdout)
    if args.log is not None and not args.json:
        print(f"wrote {args.log}")
    bad = [] if args.json else paper_failed(summary)
    if bad:
        # The table is the point of the command: a requirement that does not hold fails it.
        print(f"thermodem: error: the paper's requirements do not hold for {', '.join(bad)} "
              "(marked ✗; they are set for RK4 at dt = 1 ns)", file=sys.stderr)
        return 1
    return 0


def _fmt(x: Any, scale: float = 1.0, unit: str = "", digits: int = 6) -> str:
    if x is None:
        return "none"
    if isinstance(x, float) and not math.isfinite(x):
        return str(x)
    return f"{x * scale:.{digits}g} {unit}".rstrip()


#: `thermodem run` lists every final velocity up to this many particles; a larger scene gets
#: the first and last few and the range of speeds (`--json` has them all).
LIST_PARTICLES_UP_TO = 20


def _print_velocities(vel: List[List[float]]) -> None:
    def row(i: int) -> str:
        v = vel[i]
        return f"    {i}: ({v[0]:.6g}, {v[1]:.6g}, {v[2]:.6g})"

    n = len(vel)
    if n <= LIST_PARTICLES_UP_TO:
        print("  final velocities [m/s]:")
        for i in range(n):
            print(row(i))
        return
    speeds = [math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2) for v in vel]
    print(f"  final speeds [m/s]: min {min(speeds):.6g}, max {max(speeds):.6g}, "
          f"mean {math.fsum(speeds) / n:.6g} over {n} particles")
    print("  final velocities [m/s] (first and last 5; --json prints all):")
    for i in range(5):
        print(row(i))
    print(f"    ... {n - 10} more ...")
    for i in range(n - 5, n):
        print(row(i))


def _check_log_options(args: argparse.Namespace) -> None:
    if args.log_channels is not None and (args.log is None or not args.log.lower().endswith(".mcap")):
        raise UserError("--log-channels: only for an .mcap log (--log FILE.mcap)")


def _melt_rows(s: Dict[str, Any]) -> List[tuple]:
    """The melting watch's rows (docs/MODEL.md §Melting)."""
    h, melted, skipped = s.get("max_homologous_temperature"), s.get("melted") or [], s.get("melt_unwatched") or []
    rows: List[tuple] = []
    if h is not None:
        rows.append(("max T/T_m", f"{h:.4f}"))
        if melted:
            first = melted[0]
            rows.append(("passed T_m", f"{len(melted)} particle(s), first {first['particle']} at "
                         f"{first['time'] * 1e6:.4g} μs ({first['temperature']:.0f} K > "
                         f"T_m {first['melting_temperature']:.0f} K)"))
        else:
            rows.append(("passed T_m", "none"))
    if skipped:
        rows.append(("not melt-watched", ", ".join(skipped) + " (no melting curve)"))
    return rows


def _cmd_run(args: argparse.Namespace) -> int:
    scene = _core.Scene.from_toml(args.scene)
    return _report(args.scene, _simulate(scene, args), args)


def _cmd_resume(args: argparse.Namespace) -> int:
    kw = _checkpoint_settings(args)
    if args.t_end is not SCENE:
        kw["t_end"] = args.t_end
    run = resume(args.checkpoint, log=args.log, progress=args.progress, **kw)
    return _report(f"{args.checkpoint} (resumed at step {int(run.step[0])})", run, args)


def _report(title: str, run: Run, args: argparse.Namespace) -> int:
    """Prints a run's summary: as JSON with --json, else a table and the final velocities."""
    s = run.summary()
    if args.json:
        _print_json(s)
        return 0
    rows: List[tuple] = [
        ("particles", str(run.n_particles)),
        ("stepper", f"{s['stepper']}, dt = {s['dt']:g} s, {s['steps']} steps"),
        ("t_end", _fmt(s["t_end"], 1e6, "μs")),
        ("contact start", _fmt(s["contact_start"], 1e6, "μs")),
        ("contact duration", _fmt(s["contact_duration"], 1e6, "μs")),
        ("peak pressure", _fmt(s["peak_pressure"], 1e-8, "kbar")),
        ("peak density", _fmt(s["peak_density"], 1.0, "kg/m³")),
        ("max temperature", _fmt(s["max_temperature"], 1.0, "K")),
        ("max temperature rise", _fmt(s["max_temperature_rise"], 1.0, "K")),
        ("max |ΔE/E|", f"{s['max_energy_error']:.2e}"),
        ("wall time", _fmt(s["wall_time"], 1e3, "ms", 4)),
    ]
    rows[-1:-1] = _melt_rows(s)  # melting watch
    w = max(len(r[0]) for r in rows)
    print(f"{title}:")
    for k, v in rows:
        print(f"  {k.ljust(w)}  {v}")
    _print_velocities(s["final_velocities"])
    if args.log is not None:
        print(f"wrote {args.log}")
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = _parser().parse_args(argv)
    try:
        with sigterm_as_interrupt():
            return int(args.func(args))
    except Terminated:
        print("thermodem: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("thermodem: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
    except (_core.ThermodemError, OSError, UserError) as e:
        print(f"thermodem: error: {one_line(e)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
