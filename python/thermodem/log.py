"""MCAP run logs: `read_mcap` (a logged run back as the `Run` that `simulate` returned),
`inspect` (what a file holds, for `thermodem inspect FILE`) and `recover` (a log cut short by a
kill or a full disk rewritten as a closed one, for `thermodem recover IN OUT`).

A run is logged with `simulate(scene, log="run.mcap", log_channels=[...])`, `thermodem paper
--log run.mcap` or `thermodem run SCENE.toml --log run.mcap`. The file layout (channels
`/particles`, `/energy`, `/scene`, the `run`/`summary`/`error` metadata records and the
`scene.toml` attachment) is in docs/LOG_FORMAT.md; the README says how to open a run in Foxglove.
Reading uses the engine's own MCAP reader (Rust, GIL released): no extra Python dependency, and
every float comes back bit for bit.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

from . import _core
from ._core import Scene

PathLike = Union[str, "os.PathLike[str]"]

#: Channel names `log_channels` accepts.
CHANNELS = ("particles", "energy", "scene")


class TruncatedLogWarning(UserWarning):
    """A log was cut short (the run was killed, the disk filled): `read_mcap` read its complete
    frames; the message says how many and where the file ends."""


def _arrays(data: Dict[str, Any]) -> Dict[str, Any]:
    from ._run import ARRAYS, ROTATION_ARRAYS

    arrays = {k: data[k] for k in ARRAYS}
    # Rotation: ω and orientations from /particles of a run with rotation.
    arrays.update({k: data[k] for k in ROTATION_ARRAYS if k in data})
    return arrays


def read_mcap(path: PathLike) -> "Run":  # noqa: F821 (Run is imported lazily)
    """Reads an MCAP run log into the `Run` that `simulate(..., log=path)` returned: the same
    arrays, bit for bit, the same summary, scene and settings, plus `run.metadata` (every
    metadata record of the file: `run`, and `summary` or `error`) and `run.error` (the `error`
    record when the run stopped early, else None).

    A run that stopped early (an error, Ctrl-C) reads back with every frame written before it
    stopped; its `summary()` then holds only `stepper`, `dt`, `t_end`, `steps` (the last frame's
    step) and `error`. A file cut short (SIGKILL, a full disk) reads back with every complete
    frame and a `TruncatedLogWarning` saying how many and where the file ends; `run.truncated`
    then holds the same as a dict ("at", "file_size", "frames", "reason"), else None. A damaged
    file (a CRC that does not match, a record that does not parse) raises FileError naming the
    byte offset.
    """
    from ._run import Run

    p = os.fspath(path)
    data = _core.read_mcap(p)
    truncated = data["truncated"]
    if truncated is not None:
        warnings.warn(truncated["warning"], TruncatedLogWarning, stacklevel=2)
    scene = Scene.from_toml_str(data["scene_toml"])
    summary = data["summary"]
    error = data["error"]
    if summary is None:
        run_md = data["metadata"].get("run", {})
        summary = {
            "stepper": run_md.get("stepper"),
            "dt": run_md.get("dt"),
            "t_end": run_md.get("t_end"),
            "steps": (error or {}).get("last_step", int(data["step"][-1]) if len(data["step"]) else 0),
            "error": error,
        }
    run = Run(_arrays(data), summary, scene, data["settings"])
    run.metadata = data["metadata"]
    run.error = error
    run.truncated = truncated
    return run


def recover(input: PathLike, output: PathLike) -> Dict[str, Any]:
    """Rewrites the log `input`, cut short by a kill or a full disk (or damaged), as a closed
    log `output`: every complete frame, the metadata records and the scene, a summary section,
    and an `error` record saying where the input ends when the run never wrote one. Returns
    "frames", "messages" (per topic), "metadata" (record names), "truncated" (where the input
    ends, None if it was closed) and "bytes". `output` must differ from `input`; a log that a
    running process still writes is refused."""
    return _core.recover_mcap(os.fspath(input), os.fspath(output))


def recover_text(input: PathLike, output: PathLike) -> str:
    """The report `thermodem recover IN OUT` prints."""
    r = recover(input, output)
    msgs = ", ".join(f"{t} {n}" for t, n in sorted(r["messages"].items())) or "no messages"
    t = r["truncated"]
    if t is None:
        where = f"{os.fspath(input)} was closed; rewritten whole"
    else:
        where = (
            f"{os.fspath(input)} ends at byte {t['at']} of {t['file_size']} ({t['reason']})"
        )
    return "\n".join([
        where,
        f"wrote {os.fspath(output)}: {_fmt_bytes(r['bytes'])}, {r['frames']} complete frames "
        f"({msgs}), metadata: {', '.join(r['metadata']) or 'none'}, with a summary section",
    ])


def inspect(path: PathLike) -> Dict[str, Any]:
    """What an MCAP run log holds, from its summary section (no message is decoded): library,
    channels with message counts, attachments, metadata records, summary, and "truncated"
    (None, or where a file cut short ends: its counts are then those of the complete frames,
    read chunk by chunk)."""
    return _core.inspect_mcap(os.fspath(path))


def _fmt_bytes(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n} B"  # pragma: no cover


def inspect_text(path: PathLike) -> str:
    """The report `thermodem inspect FILE` prints."""
    info = inspect(path)
    md = info["metadata"]
    run = md.get("run", {})
    lines: List[str] = [
        f"{os.fspath(path)}: {_fmt_bytes(info['file_size'])}, {info['message_count']} messages "
        f"in {info['chunk_count']} chunks",
        f"  header: library {info['library']!r}" + (f", profile {info['profile']!r}" if info["profile"] else ""),
    ]
    lo, hi = info["log_time_range"]
    scale = run.get("time_scale")
    if scale:
        lines.append(
            f"  log time: {lo / 1e9:g} .. {hi / 1e9:g} s (sim time × {scale:g}: "
            f"{lo / 1e9 / scale:g} .. {hi / 1e9 / scale:g} s)"
        )
    lines.append("  channels:")
    w = max((len(c["topic"]) for c in info["channels"]), default=0)
    for c in info["channels"]:
        lines.append(
            f"    {c['topic'].ljust(w)}  {c['message_count']:>7} messages  "
            f"{c['schema_name']} ({c['schema_encoding']} schema, {c['message_encoding']})"
        )
    for name, media, size in info["attachments"]:
        lines.append(f"  attachment: {name} ({media}, {_fmt_bytes(size)})")
    lines.append(f"  metadata: {', '.join(md) or 'none'}")
    if run:
        lines.append(
            f"  run: thermodem {run.get('version')} (git {run.get('git_revision') or 'unknown'}), "
            f"{run.get('particle_count')} particles, {run.get('stepper')} at dt = {run.get('dt'):g} s "
            f"({run.get('dt_source')}), t_end = {run.get('t_end'):g} s, a frame every "
            f"{run.get('record_every')} steps"
        )
    truncated = info.get("truncated")
    if truncated is not None:
        lines.append(f"  warning: {truncated['warning']}")
    summary: Optional[Dict[str, Any]] = info["summary"]
    err = md.get("error")
    if summary is not None:
        lines.append("  summary:")
        keys = [
            ("steps", 1.0, ""),
            ("contact_start", 1e6, "μs"),
            ("contact_duration", 1e6, "μs"),
            ("peak_pressure", 1e-8, "kbar"),
            ("peak_density", 1.0, "kg/m³"),
            ("max_temperature", 1.0, "K"),
            ("max_temperature_rise", 1.0, "K"),
            ("max_energy_error", 1.0, ""),
            ("wall_time", 1.0, "s"),
        ]
        kw = max(len(k) for k, _, _ in keys)
        for k, scale_k, unit in keys:
            v = summary.get(k)
            shown = "none" if v is None else f"{v * scale_k:.6g} {unit}".rstrip()
            lines.append(f"    {k.ljust(kw)}  {shown}")
    if err is not None:
        lines.append(
            f"  stopped early ({err.get('kind')}): {err.get('message')}; "
            f"{err.get('frames_written')} frames written"
        )
    return "\n".join(lines)
