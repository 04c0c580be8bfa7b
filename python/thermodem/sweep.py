"""Parameter sweeps on `dask.distributed`: `sweep` runs one simulation per parameter point and
returns a tidy pandas DataFrame, one row per point (its parameters, then its run's summary).

    import numpy as np, thermodem as td
    table = td.sweep(td.Scene.paper(), {"particles.0.velocity.x": np.linspace(100, 1000, 10)})
    table[["particles.0.velocity.x", "peak_pressure", "max_temperature_rise"]]

Execution is dask's: with `client=None` an embedded `LocalCluster` sized to the machine, else
the `distributed.Client`, scheduler address or cluster object given, used as it is. Nothing in
this module schedules or distributes work itself. See docs/SWEEPS.md.

Needs the `sweep` extra: `pip install 'thermodem[sweep]'` (dask[distributed], pandas; mcap for
the parameters in each MCAP log's metadata).
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import io
import itertools
import json
import logging
import math
import os
import re
import signal
import sys
import threading
import time
import uuid
import warnings
import zipfile
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _core
from . import _partials, _run
from ._cli_common import one_line
from ._core import Scene, SceneError

PathLike = Union[str, "os.PathLike[str]"]

#: Format tag of a point's result file (`OUT/point-<key>.json`).
RESULT_FORMAT = "thermodem-sweep-point/1"

#: Whether the embedded cluster (`client=None`) runs its workers as processes (True) or as
#: threads of this process (False). Measured by benches/sweep_bench.py on the 2-core reference
#: machine (docs/SWEEPS.md): threads win, because the engine releases the GIL while it steps (200
#: paper runs on 2 workers: 0.75 s as threads, 1.01 s as processes), and an in-process cluster
#: starts in 0.03 s against 0.56 s and serialises no task or result.
DEFAULT_PROCESSES = False

#: Columns of the table besides the parameters and the summary.
BOOKKEEPING = ("point", "status", "error", "error_type", "cached", "file", "log")

#: `simulate`'s keywords that `sweep` does not forward (it sets them itself).
_NOT_FORWARDED = {"scene", "log", "progress"}


def _scene_error(message: str, field: str, value: Any) -> SceneError:
    err = SceneError(message)
    err.field, err.value = field, str(value)
    return err


# --------------------------------------------------------------------------------------------
# Parameter points


def _plain(value: Any, name: str) -> Any:
    """`value` as plain JSON data (numpy scalars and arrays, tuples become Python values)."""
    if isinstance(value, np.generic):
        value = value.item()
    elif isinstance(value, np.ndarray):
        value = value.tolist()
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value
    if isinstance(value, (list, tuple)):
        return [_plain(v, name) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v, name) for k, v in value.items()}
    raise TypeError(
        f"params: {name} = {value!r} is a {type(value).__name__}; parameter values must be "
        "numbers, strings, booleans, None or lists of them (they are stored as JSON)"
    )


def points_of(params: Any) -> List[Dict[str, Any]]:
    """The parameter points of `params`, each a dict name -> value.

    - a mapping name -> values: the cartesian product, the last name varying fastest (a value
      that is a string or not iterable counts as one value);
    - a sequence of mappings: these points, in order;
    - a pandas DataFrame: one point per row.
    """
    if hasattr(params, "columns") and hasattr(params, "to_dict"):
        rows = list(params.to_dict(orient="records"))
    elif isinstance(params, Mapping):
        names = list(params)
        values = []
        for name in names:
            v = params[name]
            if isinstance(v, (str, bytes)) or not hasattr(v, "__iter__"):
                v = [v]
            v = list(v)
            if not v:
                raise _scene_error(f"invalid params[{name!r}] = []: no values", name, "[]")
            values.append(v)
        rows = [dict(zip(names, combo)) for combo in itertools.product(*values)]
    elif isinstance(params, (str, bytes)) or not hasattr(params, "__iter__"):
        raise TypeError(
            "params: expected a mapping name -> values, a sequence of mappings or a DataFrame, "
            f"got {type(params).__name__}"
        )
    else:
        rows = []
        for i, p in enumerate(params):
            if not isinstance(p, Mapping):
                raise TypeError(f"params[{i}]: expected a mapping name -> value, got {type(p).__name__}")
            rows.append(dict(p))
    out = []
    for row in rows:
        point = {}
        for k, v in row.items():
            if not isinstance(k, str) or not k:
                raise TypeError(f"params: parameter names must be non-empty strings, got {k!r}")
            if k in BOOKKEEPING:
                raise _scene_error(
                    f"invalid parameter name {k!r}: it is one of the table's own columns "
                    f"({', '.join(BOOKKEEPING)})",
                    "params",
                    k,
                )
            point[k] = _plain(v, k)
        out.append(point)
    return out


def _names(points: Sequence[Mapping[str, Any]]) -> List[str]:
    names: Dict[str, None] = {}
    for p in points:
        for k in p:
            names.setdefault(k, None)
    return list(names)


# --------------------------------------------------------------------------------------------
# A base scene whose fields are parameters: "particles.0.velocity.x" etc.


def _toml_loads(text: str) -> Dict[str, Any]:
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        import tomli as tomllib  # type: ignore[no-redef]
    return tomllib.loads(text)


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} ({type(v).__name__}) to TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _toml_dumps(data: Mapping[str, Any]) -> str:
    """TOML for the nested tables / arrays of tables / values of a scene file."""
    lines: List[str] = []

    def table(prefix: str, tbl: Mapping[str, Any]) -> None:
        for k, v in tbl.items():
            if v is not None and not isinstance(v, dict) and not _is_table_array(v):
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in tbl.items():
            name = prefix + _toml_key(k)
            if isinstance(v, dict):
                lines.extend(["", f"[{name}]"])
                table(name + ".", v)
            elif _is_table_array(v):
                for item in v:
                    lines.extend(["", f"[[{name}]]"])
                    table(name + ".", item)

    table("", data)
    return "\n".join(lines) + "\n"


_AXES = {"x": 0, "y": 1, "z": 2}


def _set_path(data: Dict[str, Any], path: str, value: Any) -> None:
    """Sets `path` ("particles.0.velocity.x", "run.dt", "materials.0.density") in a scene
    file's data. Indices count from 0; x/y/z name a vector's components."""
    parts = path.split(".")
    node: Any = data
    trail: List[str] = []
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(trail) or "the scene"
        if isinstance(node, list):
            if part in _AXES and len(node) == 3 and all(isinstance(x, (int, float)) for x in node):
                idx = _AXES[part]
            elif part.isdigit():
                idx = int(part)
            else:
                raise _scene_error(
                    f"invalid parameter {path!r}: {where} is an array, so {part!r} must be an "
                    "index from 0" + (" or x, y, z" if len(node) == 3 else ""),
                    path,
                    value,
                )
            if idx >= len(node):
                raise _scene_error(
                    f"invalid parameter {path!r}: {where} has {len(node)} entries "
                    f"(indices 0..{len(node) - 1}), no {idx}",
                    path,
                    value,
                )
            if last:
                node[idx] = _coerce(node[idx], value)
            else:
                node = node[idx]
        elif isinstance(node, dict):
            if last:
                node[part] = _coerce(node.get(part), value)
            elif part not in node:
                raise _scene_error(
                    f"invalid parameter {path!r}: {where} has no {part!r} "
                    f"(it has {', '.join(map(repr, node)) or 'nothing'})",
                    path,
                    value,
                )
            else:
                node = node[part]
        else:
            raise _scene_error(
                f"invalid parameter {path!r}: {where} is a value ({node!r}), not a table or array",
                path,
                value,
            )
        trail.append(part)


def _has_path(data: Any, path: str) -> bool:
    node = data
    for part in path.split("."):
        if isinstance(node, list):
            idx = _AXES.get(part, int(part) if part.isdigit() else len(node))
            if idx >= len(node):
                return False
            node = node[idx]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return False
    return True


def _coerce(old: Any, new: Any) -> Any:
    if isinstance(old, float) and isinstance(new, int) and not isinstance(new, bool):
        return float(new)
    return new


class ScenePaths:
    """The scene function of a base scene: each parameter is a path into the scene's TOML form
    (`particles.0.velocity.x`, `particles.1.radius`, `materials.0.density`, `run.dt`; indices
    from 0, x/y/z for a vector's components). `ScenePaths(scene)(**point)` is the scene with
    those fields set. Picklable (it holds the scene's TOML), so any dask worker can run it."""

    def __init__(self, scene: Scene) -> None:
        if not isinstance(scene, Scene):
            raise TypeError(f"scene: expected a thermodem.Scene, got {type(scene).__name__}")
        self.toml = scene.to_toml()

    @classmethod
    def _from_toml(cls, text: str) -> "ScenePaths":
        self = cls.__new__(cls)
        self.toml = text
        return self

    def __reduce__(self) -> Tuple[Any, Tuple[str]]:
        return (ScenePaths._from_toml, (self.toml,))

    def __call__(self, **params: Any) -> Scene:
        data = _toml_loads(self.toml)
        for path, value in params.items():
            _set_path(data, path, value)
        return Scene.from_toml_str(_toml_dumps(data))

    def check(self, point: Mapping[str, Any]) -> None:
        """Raises SceneError for a path that is not in the scene, nor a field the scene file
        may have (values are not checked here: a bad value fails its own point only)."""
        base = _toml_loads(self.toml)
        for path, value in point.items():
            data = _toml_loads(self.toml)
            _set_path(data, path, value)  # a missing table or index raises here
            if _has_path(base, path):
                continue
            try:  # a key the scene file leaves out: is it a field at all?
                Scene.from_toml_str(_toml_dumps(data))
            except SceneError as e:
                if "unknown field" in str(e):
                    raise _scene_error(
                        f"invalid parameter {path!r}: {one_line(e)}", path, value
                    ) from None

    def __repr__(self) -> str:
        return f"ScenePaths(<scene, {len(self.toml)} characters of TOML>)"


# --------------------------------------------------------------------------------------------
# One point, on a worker


def log_format(log: Any) -> Optional[str]:
    """The per-run log's suffix for `sweep(..., log=...)`: False/None -> no log; True -> MCAP
    (".mcap") where `simulate` writes it, else ".npz"; "mcap"/".mcap" or "npz"/".npz"."""
    if log is None or log is False:
        return None
    if log is True:
        return ".mcap" if ".mcap" in _run.LOG_FORMATS else ".npz"
    if isinstance(log, str) and ("." + log.lstrip(".")).lower() in _run.LOG_FORMATS:
        return "." + log.lstrip(".").lower()
    raise _scene_error(
        f"invalid log = {log!r}: expected True, False or a format: "
        + ", ".join(f.lstrip(".") for f in _run.LOG_FORMATS),
        "log",
        log,
    )


def _partial(path: Path) -> Path:
    return path.with_name(f".{path.stem}.{uuid.uuid4().hex[:8]}.partial{path.suffix}")


def _mcap_with_metadata(src: Path, dst: Path, name: str, record: Dict[str, str]) -> None:
    """Copies the MCAP file `src` to `dst` with one more metadata record `name`, using the
    official `mcap` package (schemas, channels, messages in file order, attachments and
    metadata records are carried over as they are; chunks are zstd-compressed again)."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    with open(src, "rb") as f, open(dst, "wb") as g:
        _partials.lock(g)
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None:
            raise _scene_error(f"{src}: MCAP file without a summary section", "log", src)
        w = Writer(g, compression=CompressionType.ZSTD)
        w.start(profile=header.profile, library=header.library)
        schema_ids = {0: 0}
        for sid, sc in sorted(summary.schemas.items()):
            schema_ids[sid] = w.register_schema(sc.name, sc.encoding, sc.data)
        channel_ids = {}
        for cid, ch in sorted(summary.channels.items()):
            channel_ids[cid] = w.register_channel(
                ch.topic, ch.message_encoding, schema_ids[ch.schema_id], dict(ch.metadata)
            )
        for a in reader.iter_attachments():
            w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        for m in reader.iter_metadata():
            w.add_metadata(m.name, dict(m.metadata))
        w.add_metadata(name, record)
        for _schema, ch, msg in reader.iter_messages(log_time_order=False):
            w.add_message(channel_ids[ch.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
        w.finish()


def _sweep_record(meta: Mapping[str, Any]) -> Dict[str, str]:
    """The `sweep` metadata record: every value JSON text, like the engine's records."""
    return {k: json.dumps(v, sort_keys=True) for k, v in meta.items()}


def _finish_log(tmp: Path, path: Path, meta: Mapping[str, Any]) -> None:
    """Moves the run's log `tmp` to `path`, with the sweep's record (parameters, key, simulate
    keywords) added to its metadata: an MCAP `sweep` metadata record, or an npz `sweep` entry
    (a JSON string)."""
    if path.suffix == ".mcap":
        tmp2 = _partial(path)
        try:
            _mcap_with_metadata(tmp, tmp2, "sweep", _sweep_record(meta))
            os.replace(tmp2, path)
        finally:
            if tmp2.exists():
                tmp2.unlink()
    else:
        buf = io.BytesIO()
        np.save(buf, np.array(json.dumps(meta, sort_keys=True)), allow_pickle=False)
        with zipfile.ZipFile(tmp, "a", compression=zipfile.ZIP_DEFLATED) as z:
            z.writestr("sweep.npy", buf.getvalue())
        os.replace(tmp, path)


def read_log_parameters(path: PathLike) -> Dict[str, Any]:
    """The sweep's record in a per-run log file: {"parameters": {...}, "key": ...,
    "simulate": {...}, "thermodem": version}. MCAP: the `sweep` metadata record (read from the
    summary section; no message is decoded); npz: the `sweep` entry."""
    p = Path(os.fspath(path))
    if p.suffix.lower() == ".mcap":
        md = _core.inspect_mcap(os.fspath(p))["metadata"]
        if "sweep" not in md:
            raise _scene_error(f"{p}: not a sweep's run log (no `sweep` metadata)", "path", p)
        return dict(md["sweep"])
    with np.load(p, allow_pickle=False) as z:
        if "sweep" not in z.files:
            raise _scene_error(f"{p}: not a sweep's run log (no `sweep` entry)", "path", p)
        return json.loads(str(z["sweep"]))


def run_point(
    scene_fn: Callable[..., Scene],
    point: Dict[str, Any],
    log_path: Optional[str],
    *,
    simulate_kwargs: Dict[str, Any],
    run_threads: Optional[int],
    meta: Optional[Dict[str, Any]] = None,
) -> Dict[str, Any]:
    """Runs one point: `simulate(scene_fn(**point), **simulate_kwargs)`, logging to `log_path`
    (.mcap or .npz) when given. Never raises for an error of the point's own (a bad value, an
    unstable run, ...): returns it as the result. A run that stopped on an error still leaves
    its MCAP log (the frames so far and the error record)."""
    result: Dict[str, Any] = {
        "status": "ok", "error": None, "error_type": None, "summary": None, "log": None
    }
    path = None if log_path is None else Path(log_path)
    tmp = None if path is None else _partial(path)
    # The engine locks an MCAP log itself; an npz one is locked here (see `_partials`).
    held = _partials.held(tmp) if tmp is not None and tmp.suffix != ".mcap" else contextlib.nullcontext()
    try:
        with held:
            try:
                scene = scene_fn(**point)
                if not isinstance(scene, Scene):
                    raise TypeError(
                        f"scene_fn returned a {type(scene).__name__}, expected a thermodem.Scene"
                    )
                kw = dict(simulate_kwargs)
                if run_threads is not None:
                    base = kw.get("settings") or scene.run
                    kw["settings"] = base.replace(threads=run_threads)
                run = _run.simulate(scene, log=tmp, **kw)
                result["summary"] = run.summary()
            except (KeyboardInterrupt, SystemExit):
                raise
            except BaseException as e:  # noqa: BLE001 - pyo3's PanicException is a BaseException
                result.update(status="error", error=one_line(e), error_type=type(e).__name__)
            if tmp is not None and path is not None and tmp.exists() and tmp.stat().st_size > 0:
                _finish_log(tmp, path, meta or {})
                result["log"] = path.name
    finally:
        if tmp is not None and tmp.exists():
            tmp.unlink()
    return result


# --------------------------------------------------------------------------------------------
# Result files


def _key(point: Mapping[str, Any], simulate_json: Mapping[str, Any], scene_toml: Optional[str]) -> str:
    text = json.dumps(
        {"parameters": point, "simulate": simulate_json, "scene": scene_toml},
        sort_keys=True,
        allow_nan=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _simulate_json(kw: Mapping[str, Any]) -> Dict[str, Any]:
    out = {}
    for k, v in kw.items():
        if isinstance(v, _core.RunSettings):
            v = v.to_dict()
        out[k] = _plain(v, k)
    return out


def _read_result(path: Path, point: Mapping[str, Any]) -> Optional[Dict[str, Any]]:
    """The stored result of `point`, or None when there is none (or it is unreadable)."""
    if not path.is_file():
        return None
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        warnings.warn(f"sweep: ignoring unreadable result file {path} ({e}); re-running its point")
        return None
    if not isinstance(rec, dict) or rec.get("format") != RESULT_FORMAT or rec.get("parameters") != point:
        warnings.warn(f"sweep: {path} is not this point's result file; re-running its point")
        return None
    return rec


def _write_json(path: Path, rec: Mapping[str, Any]) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.partial")
    try:
        with open(tmp, "w") as f:
            _partials.lock(f.buffer)
            f.write(json.dumps(rec, indent=1, sort_keys=True) + "\n")
            f.flush()
            os.replace(tmp, path)
    except OSError as e:
        raise _run._file_error(path, e) from e
    finally:
        # Also on a KeyboardInterrupt between the open and the rename (Ctrl-C or SIGINT lands
        # in the main thread, which writes the result files): an interrupted sweep leaves no
        # partial. After the rename `tmp` no longer exists.
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


# --------------------------------------------------------------------------------------------
# The cluster


def machine_cores() -> int:
    """Cores this process may use (the embedded cluster's default worker count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))  # type: ignore[attr-defined]
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def max_embedded_workers() -> int:
    """The most workers the embedded cluster starts: 4 per core, at least 8."""
    return max(8, 4 * machine_cores())


def embedded_cluster_options(workers: int, processes: bool) -> Dict[str, Any]:
    """`LocalCluster` keywords of the embedded cluster: `workers` single-threaded workers, as
    processes or as threads of this process; everything on the loopback (threads talk
    in-process, with no socket at all), the dashboard (if bokeh is installed) on a free port."""
    kw: Dict[str, Any] = {
        "n_workers": workers,
        "threads_per_worker": 1,
        "processes": processes,
        "dashboard_address": "127.0.0.1:0",
        "silence_logs": logging.ERROR,
    }
    if processes:
        kw["host"] = "127.0.0.1"
    return kw


@contextlib.contextmanager
def _connect(client: Any, workers: Optional[int], processes: Optional[bool]) -> Iterator[Any]:
    """A `distributed.Client`: an embedded LocalCluster's (closed afterwards) for None, the given
    one as it is, or one connected to a scheduler address or cluster object (closed afterwards;
    the cluster itself is left running)."""
    from distributed import Client

    if client is None:
        from distributed import LocalCluster

        n = machine_cores() if workers is None else int(workers)
        if n < 1:
            raise _scene_error(f"invalid workers = {workers}: must be >= 1", "workers", workers)
        most = max_embedded_workers()
        if n > most:
            raise _scene_error(
                f"invalid workers = {workers}: the embedded cluster runs on this machine's "
                f"{machine_cores()} cores, and more than {most} workers only queue for them "
                "(dask's start of 200 took minutes); pass client= a scheduler address for a "
                "bigger cluster", "workers", workers)
        procs = DEFAULT_PROCESSES if processes is None else bool(processes)
        cluster = LocalCluster(**embedded_cluster_options(n, procs))
        try:
            c = Client(cluster, set_as_default=False)
            try:
                yield c
            finally:
                c.close()
        finally:
            cluster.close()
        return
    if workers is not None or processes is not None:
        raise TypeError(
            "workers= and processes= size the embedded cluster (client=None); a given client, "
            "scheduler address or cluster is used as it is"
        )
    if isinstance(client, Client):
        yield client
    elif isinstance(client, str) or hasattr(client, "scheduler_address"):
        c = Client(client, set_as_default=False)
        try:
            yield c
        finally:
            c.close()
    else:
        raise TypeError(
            "client: expected None, a distributed.Client, a scheduler address (str) or a cluster, "
            f"got {type(client).__name__}"
        )


# --------------------------------------------------------------------------------------------
# Progress over points


class _PointBar:
    """tqdm over points when installed, else a plain line on stderr; or a callable
    f(points_done, points_total)."""

    def __init__(self, spec: Any, total: int, done: int) -> None:
        self.total, self.done = total, done
        self.call: Optional[Callable[[int, int], Any]] = None
        self.bar: Any = None
        self.text = False
        self.last = 0.0
        if spec is None:
            spec = sys.stderr.isatty()
        if callable(spec):
            self.call = spec
        elif spec is True:
            try:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, initial=done, unit="point", desc="sweep", dynamic_ncols=True)
            except ImportError:
                self.text = True
        elif spec is not False:
            raise TypeError(f"progress: expected a bool, None or a callable, got {type(spec).__name__}")
        self._show(force=True)

    def _show(self, force: bool = False) -> None:
        if self.call is not None:
            self.call(self.done, self.total)
        elif self.text:
            now = time.perf_counter()
            if force or now - self.last >= 0.1 or self.done == self.total:
                self.last = now
                sys.stderr.write(f"\rsweep: {self.done}/{self.total} points")
                sys.stderr.flush()

    def step(self) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
        self._show()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.text:
            sys.stderr.write("\n")


# --------------------------------------------------------------------------------------------
# The table


def _table(
    points: Sequence[Dict[str, Any]],
    results: Sequence[Dict[str, Any]],
    files: Optional[Sequence[Path]],
) -> Any:
    import pandas as pd

    names = _names(points)
    summary_keys: Dict[str, None] = {}
    for r in results:
        for k in r.get("summary") or {}:
            summary_keys.setdefault(k, None)
    column_of = {k: (f"summary.{k}" if k in names else k) for k in summary_keys}
    columns = ["point", *names, "status", "error", "error_type", *column_of.values(), "cached"]
    with_log = any(r.get("log") for r in results)
    if files is not None:
        columns.append("file")
    if with_log:
        columns.append("log")
    rows = []
    for i, (p, r) in enumerate(zip(points, results)):
        row: Dict[str, Any] = {"point": i}
        row.update({n: p.get(n) for n in names})
        row.update(status=r["status"], error=r.get("error"), error_type=r.get("error_type"))
        for k, v in (r.get("summary") or {}).items():
            row[column_of[k]] = v
        row["cached"] = bool(r.get("cached", False))
        if files is not None:
            row["file"] = str(files[i])
        if with_log:
            row["log"] = r.get("log")
        rows.append(row)
    df = pd.DataFrame(rows, columns=columns)
    # Column types that depend on the fields, not on which rows failed: integer and boolean
    # summary fields are nullable Int64 / boolean, the bookkeeping strings Python objects.
    for key, name in column_of.items():
        present = [r["summary"][key] for r in results if (r.get("summary") or {}).get(key) is not None]
        if present and all(isinstance(v, bool) for v in present):
            df[name] = df[name].astype("boolean")
        elif present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
            df[name] = df[name].astype("Int64")
        elif all(isinstance(v, float) for v in present):
            # Float fields, and optional ones that no row has (None in every summary, e.g.
            # max_homologous_temperature without a melting curve): float64, None as NaN.
            df[name] = df[name].astype(float)
    for name in ("status", "error", "error_type", "file", "log"):
        if name in df.columns:
            df[name] = pd.Series([r[name] for r in rows], index=df.index, dtype=object)
    return df


# --------------------------------------------------------------------------------------------
# sweep


def sweep(
    scene_fn: Union[Callable[..., Scene], Scene, PathLike],
    params: Any,
    *,
    client: Any = None,
    out: Optional[PathLike] = None,
    log: Union[bool, str] = False,
    retry_failed: bool = False,
    progress: Any = None,
    workers: Optional[int] = None,
    processes: Optional[bool] = None,
    run_threads: Optional[int] = 1,
    batch_size: Optional[int] = None,
    **simulate_kwargs: Any,
) -> Any:
    """Runs `simulate(scene_fn(**point), **simulate_kwargs)` for every parameter point on dask
    and returns a pandas DataFrame with one row per point, in the points' order.

    - `scene_fn`: a function of the parameters returning a `Scene` (it must pickle for the
      workers: a module-level function, or anything cloudpickle takes); or a base `Scene` or the
      path of a scene file, whose parameters are then paths into it (`particles.0.velocity.x`,
      `particles.1.radius`, `materials.0.density`, `run.dt`; see `ScenePaths`).
    - `params`: a mapping name -> values (their cartesian product), a sequence of mappings
      name -> value (these points) or a DataFrame (its rows). Values must be JSON-able.
    - `client`: None starts an embedded `LocalCluster` of `workers` (default: this machine's
      cores) single-threaded workers, threads of this process unless `processes=True` (threads
      measured faster, docs/SWEEPS.md), closed afterwards. A `distributed.Client`, a scheduler
      address ("tcp://host:8786") or a cluster object is used as it is.
    - `out`: a folder (created) for one result file per point, `point-<key>.json` (parameters,
      status, error, summary; the key hashes the parameters, the simulate keywords and a base
      scene). Points whose result file exists are skipped, so an interrupted sweep restarts
      where it stopped; `retry_failed=True` re-runs the points that failed.
    - `log=True` (needs `out`): also one run log per point, `point-<key>.mcap` (openable in
      Foxglove, read back with `td.read_mcap`), with the point's parameters in its `sweep`
      metadata record (`read_log_parameters`); a run that failed keeps the log of its frames
      so far. `log="npz"` writes `.npz` run files instead (`td.load_run`; a `sweep` entry
      holds the parameters). Workers write the logs, so on a multi-machine cluster `out` must
      be a shared file system.
    - `progress`: a bar over points (tqdm when installed); None shows it when stderr is a
      terminal; a callable f(points_done, points_total) is called instead.
    - `run_threads`: pair-loop threads of each run (default 1: the sweep runs points in
      parallel); None keeps the scene's setting.
    - `batch_size`: points per dask task; None picks about 8 tasks per worker thread, at most
      16 points each (`auto_batch_size`). Results are stored as each task ends, so for runs
      of minutes pass 1: an interrupted sweep then loses only the runs in progress.
    - `simulate_kwargs`: `simulate`'s keywords (t_end, dt, stepper, record_every,
      energy_tolerance, settings, ...), the same for every point.

    A point that fails (its scene_fn or simulate raises) gets `status == "error"` with the
    message and exception type in `error`, `error_type`, and NaN summary columns; the others go
    on. Columns: `point`, the parameters, `status`, `error`, `error_type`, the run's summary
    keys (a summary key equal to a parameter name becomes `summary.<key>`), `cached` (the row
    came from an existing result file), and with `out` the `file` and (with `log`) `log` paths.
    """
    sig = inspect.signature(_run.simulate).parameters
    settings_fields = set(_core.RunSettings().to_dict())
    allowed = {k for k, p in sig.items() if p.kind is not p.VAR_KEYWORD} - _NOT_FORWARDED
    if any(p.kind is p.VAR_KEYWORD for p in sig.values()):  # simulate takes any RunSettings field
        allowed |= settings_fields
    for k in simulate_kwargs:
        if k not in allowed:
            raise TypeError(
                f"sweep() got an unexpected keyword argument {k!r} (simulate's keywords: "
                f"{', '.join(sorted(allowed))})"
            )
    if "log_channels" in simulate_kwargs and log_format(log) != ".mcap":
        raise TypeError("log_channels: only with MCAP logs (log=True or log='mcap')")
    early = {k: v for k, v in simulate_kwargs.items() if k in settings_fields and k != "rtol"}
    if early:
        _core.RunSettings().replace(**early)  # bad values fail here, naming the field
    if batch_size is not None and (not isinstance(batch_size, int) or batch_size < 1):
        raise _scene_error(f"invalid batch_size = {batch_size!r}: must be >= 1 or None", "batch_size", batch_size)
    if run_threads is not None and (not isinstance(run_threads, int) or run_threads < 1):
        raise _scene_error(f"invalid run_threads = {run_threads!r}: must be >= 1 or None", "run_threads", run_threads)

    base_toml: Optional[str] = None
    if isinstance(scene_fn, (str, os.PathLike)):
        scene_fn = Scene.from_toml(scene_fn)
    if isinstance(scene_fn, Scene):
        scene_fn = ScenePaths(scene_fn)
    if isinstance(scene_fn, ScenePaths):
        base_toml = scene_fn.toml
    elif not callable(scene_fn):
        raise TypeError(
            f"scene_fn: expected a function returning a Scene, a Scene or a scene file, got "
            f"{type(scene_fn).__name__}"
        )

    points = points_of(params)
    if isinstance(scene_fn, ScenePaths):
        seen: Dict[str, Any] = {}
        for p in points:
            for k, v in p.items():
                seen.setdefault(k, v)
        scene_fn.check(seen)
        clash = [k for k in seen if k.startswith("run.") and k[4:] in simulate_kwargs]
        if clash:
            raise TypeError(
                f"parameter {clash[0]!r} would be overridden by sweep(..., {clash[0][4:]}=...)"
            )

    if log_format(log) is not None and out is None:
        raise _scene_error(f"invalid log = {log!r}: per-run logs need an out= folder", "log", log)
    out_dir: Optional[Path] = None
    if out is not None:
        out_dir = Path(os.fspath(out))
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise _run._file_error(out_dir, e) from e
        # Partials a killed sweep left behind (no process holds their lock: `_partials`).
        _partials.remove_stale(out_dir)

    sim_json = _simulate_json(simulate_kwargs)
    keys = [_key(p, sim_json, base_toml) for p in points]
    suffix = log_format(log)
    if suffix == ".mcap":
        try:
            import mcap  # noqa: F401  (adds the parameters to each log's metadata)
        except ImportError:
            raise ImportError(
                "sweep(..., log=True) writes MCAP logs with the `mcap` package: "
                "pip install 'thermodem[sweep]' (or log='npz')"
            ) from None
    files = None if out_dir is None else [out_dir / f"point-{k}.json" for k in keys]
    results: List[Optional[Dict[str, Any]]] = [None] * len(points)
    todo: Dict[str, List[int]] = {}  # key -> indices of the points (duplicates run once)
    for i, k in enumerate(keys):
        if files is not None:
            rec = _read_result(files[i], points[i])
            if rec is not None and not (retry_failed and rec.get("status") != "ok"):
                log_ok = suffix is None or rec.get("status") != "ok" or bool(
                    rec.get("log")
                    and rec["log"].endswith(suffix)
                    and (out_dir / rec["log"]).is_file()  # type: ignore[operator]
                )
                if log_ok:
                    results[i] = dict(rec, cached=True)
                    continue
        todo.setdefault(k, []).append(i)

    bar = _PointBar(progress, len(points), len(points) - sum(len(v) for v in todo.values()))
    try:
        if todo:
            _compute(scene_fn, points, todo, results, files, out_dir, suffix, sim_json,
                     simulate_kwargs, run_threads, client, workers, processes, batch_size, bar)
    finally:
        bar.close()
    return _table(points, results, files)  # type: ignore[arg-type]


def auto_batch_size(n_points: int, n_threads: int) -> int:
    """Points per dask task when `batch_size=None`: about 8 tasks per worker thread, at most
    16 points each. A task costs dask about a millisecond of scheduling, as much as a short run
    (the paper's example at dt = 10 ns); batching keeps that off the sweep's time, while enough
    tasks per thread keep the workers evenly loaded."""
    return max(1, min(16, n_points // (8 * max(1, n_threads))))


@contextlib.contextmanager
def _sigint_latch() -> Iterator[Callable[[], bool]]:
    """Yields a function that says whether Ctrl-C came while the block ran. Python raises the
    KeyboardInterrupt of a SIGINT in whatever code the main thread runs at that moment; when that
    is a finaliser or a callback (a dask future released, a weakref collected), Python prints
    "Exception ignored" and drops it, and the sweep would go on to the end and exit 0. The latch
    remembers the signal so the result loop raises it at the next result. A handler the user
    installed (anything but Python's default) is left alone, as is a sweep run off the main
    thread, where no signal handler runs."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield lambda: False
        return
    hit = [False]

    def handler(signum: int, frame: Any) -> None:
        hit[0] = True
        signal.default_int_handler(signum, frame)

    signal.signal(signal.SIGINT, handler)
    try:
        yield lambda: hit[0]
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def _compute(
    scene_fn: Callable[..., Scene],
    points: List[Dict[str, Any]],
    todo: Dict[str, List[int]],
    results: List[Optional[Dict[str, Any]]],
    files: Optional[List[Path]],
    out_dir: Optional[Path],
    suffix: Optional[str],
    sim_json: Dict[str, Any],
    simulate_kwargs: Dict[str, Any],
    run_threads: Optional[int],
    client: Any,
    workers: Optional[int],
    processes: Optional[bool],
    batch_size: Optional[int],
    bar: _PointBar,
) -> None:
    from distributed import as_completed

    order = list(todo)

    def job(k: str) -> Tuple[Dict[str, Any], Optional[str], Dict[str, Any]]:
        i = todo[k][0]
        log_path = str(out_dir / f"point-{k}{suffix}") if (suffix and out_dir is not None) else None
        meta = {"parameters": points[i], "key": k, "simulate": sim_json, "thermodem": _core.__version__}
        return points[i], log_path, meta

    def store(k: str, res: Dict[str, Any], persist: bool) -> None:
        i0 = todo[k][0]
        if persist and files is not None:
            rec = {
                "format": RESULT_FORMAT,
                "thermodem": _core.__version__,
                "key": k,
                "parameters": points[i0],
                "simulate": sim_json,
                "status": res["status"],
                "error": res["error"],
                "error_type": res["error_type"],
                "summary": res["summary"],
                "log": res.get("log"),
            }
            _write_json(files[i0], rec)
        for i in todo[k]:
            results[i] = dict(res, cached=False)
            bar.step()

    token = uuid.uuid4().hex[:8]
    with _connect(client, workers, processes) as c:
        if batch_size is None:
            batch_size = auto_batch_size(len(order), sum(c.nthreads().values()))
        n_tasks = -(-len(order) // batch_size)
        # Strided batches: each mixes points from the whole sweep, so tasks cost about the same.
        batches = [order[j::n_tasks] for j in range(n_tasks)]
        futures = c.map(
            _run_points_task,
            [[job(k) for k in b] for b in batches],
            key=[f"thermodem-sweep-{b[0]}-{len(b)}-{token}" for b in batches],
            scene_fn=scene_fn,
            simulate_kwargs=simulate_kwargs,
            run_threads=run_threads,
        )
        batch_of = {f.key: b for f, b in zip(futures, batches)}
        try:
            with _sigint_latch() as interrupted:
                for fut in as_completed(futures, loop=c.loop):
                    if interrupted():
                        raise KeyboardInterrupt
                    batch = batch_of[fut.key]
                    try:
                        got = fut.result()
                    except Exception as e:  # the task itself failed on the cluster (e.g. KilledWorker)
                        err = {
                            "status": "error", "error": one_line(e), "error_type": type(e).__name__,
                            "summary": None, "log": None,
                        }
                        for k in batch:  # not the points' own failure: a restart tries them again
                            store(k, err, persist=False)
                    else:
                        for k, res in zip(batch, got):
                            store(k, res, persist=True)
                    fut.release()
                if interrupted():
                    raise KeyboardInterrupt
        except BaseException:
            c.cancel(futures)
            raise


def _run_points_task(
    jobs: List[Tuple[Dict[str, Any], Optional[str], Dict[str, Any]]],
    *,
    scene_fn: Callable[..., Scene],
    simulate_kwargs: Dict[str, Any],
    run_threads: Optional[int],
) -> List[Dict[str, Any]]:
    """One dask task: a batch of points, (point, log path, log metadata) each."""
    return [
        run_point(scene_fn, point, log_path, simulate_kwargs=simulate_kwargs,
                  run_threads=run_threads, meta=meta)
        for point, log_path, meta in jobs
    ]
