"""`simulate`, the `Run` it returns, and run files (`Run.save` / `load_run`)."""

from __future__ import annotations

import copy
import io
import json
import os
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Union

import numpy as np

from . import _core
from ._cli_common import sigterm_as_interrupt
from ._core import RunSettings, Scene, SceneError
from ._progress import Progress

PathLike = Union[str, "os.PathLike[str]"]

#: Arrays of a run: name -> (axes, unit).
ARRAYS: Dict[str, tuple] = {
    "time": ("(T,)", "s"),
    "step": ("(T,)", "-"),
    "position": ("(T, N, 3)", "m"),
    "velocity": ("(T, N, 3)", "m/s"),
    "density": ("(T, N)", "kg/m^3"),
    "pressure": ("(T, N)", "Pa"),
    "internal_energy": ("(T, N)", "J"),
    "temperature": ("(T, N)", "K"),
    "entropy": ("(T, N)", "J/K"),
    "kinetic_energy": ("(T,)", "J"),
    "internal_energy_total": ("(T,)", "J"),
    "total_energy": ("(T,)", "J"),
}

#: Arrays of a run with friction or spin (a run without them reads zeros: identity
#: orientations, no spin, no tangential energy or heat): name -> (axes, unit).
ROTATION_ARRAYS: Dict[str, tuple] = {
    "angular_velocity": ("(T, N, 3)", "rad/s"),
    "orientation": ("(T, N, 4)", "unit quaternion (x, y, z, w)"),
    "rotational_energy": ("(T,)", "J"),
    "tangential_energy": ("(T,)", "J"),
    "frictional_heat": ("(T,)", "J"),
}

#: Gravity and walls: arrays of every run (a run read from a log that has none
#: reads zeros, no walls): name -> (axes, unit).
WALL_ARRAYS: Dict[str, tuple] = {
    "wall_force": ("(T, n_walls, 3)", "N"),
    "wall_position": ("(T, n_walls, 3)", "m"),
    "potential_energy": ("(T,)", "J"),
    "wall_work": ("(T,)", "J"),
}

#: Suffixes `simulate(..., log=PATH)` and `Run.save` write.
LOG_FORMATS = (".npz", ".mcap")

_NPZ_FORMAT = "thermodem-run-npz/1"


def _warn_melted(summary: Any) -> None:
    """One MeltWarning for the particles that passed their melting temperature (on_melt =
    "warn"): how many, the first, and the largest T/T_m. `summary`: a dict, or the
    extension's summary object (`_core._Summary`), converted only when something melted."""
    if not isinstance(summary, dict):
        if not summary.melted:
            return
        summary = summary.to_dict()
    melted = summary.get("melted") or []
    if not melted:
        return
    import warnings

    first = melted[0]
    skipped = summary.get("melt_unwatched") or []
    note = f"; materials without a melting curve, not watched: {', '.join(skipped)}" if skipped else ""
    warnings.warn(
        _core.MeltWarning(
            f"{len(melted)} particle(s) passed their melting temperature (the model does not "
            f"melt; its solid EOS no longer describes them): first particle {first['particle']} "
            f"at t = {first['time']:.6e} s, T = {first['temperature']:.1f} K against "
            f"T_m = {first['melting_temperature']:.1f} K; max T/T_m = "
            f"{summary['max_homologous_temperature']:.4f}{note}. Summary 'melted' lists "
            "them all; on_melt = \"stop\" stops at the first, \"ignore\" watches nothing"),
        stacklevel=3,
    )


class _FromScene:
    """Default of `simulate`'s run keywords: take the value stored in the scene."""

    _instance: Optional["_FromScene"] = None

    def __new__(cls) -> "_FromScene":
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "SCENE"

    def __reduce__(self) -> str:
        return "SCENE"


#: Sentinel default of `simulate`'s keywords: "use the scene's stored setting".
SCENE: Any = _FromScene()


class Run:
    """The result of `simulate`: recorded frames as numpy arrays, and the run's summary.

    Frames are every `record_every`-th step plus the initial and the final state. With T frames
    and N particles: `time` (T,) [s], `step` (T,), `position`/`velocity` (T, N, 3) [m, m/s],
    `density` [kg/m³], `pressure` [Pa], `internal_energy` [J], `temperature` [K],
    `entropy` [J/K] (T, N; relative to the reference state, zero without dissipation), and
    `kinetic_energy`, `internal_energy_total`, `total_energy` (T,) [J].
    """

    time: np.ndarray
    step: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    density: np.ndarray
    pressure: np.ndarray
    internal_energy: np.ndarray
    temperature: np.ndarray
    entropy: np.ndarray
    kinetic_energy: np.ndarray
    internal_energy_total: np.ndarray
    total_energy: np.ndarray
    scene: Scene
    settings: RunSettings
    _metadata: Optional[Dict[str, Any]] = None
    #: The MCAP log `metadata` is read from when first asked for, and its identity
    #: (inode, size, mtime) when the run closed it.
    _metadata_file: Optional[str] = None
    _metadata_stamp: Optional[tuple] = None
    #: The log's `error` record when its run stopped early (`read_mcap`), else None.
    error: Optional[Dict[str, Any]] = None

    def __init__(
        self,
        arrays: Dict[str, np.ndarray],
        summary: Dict[str, Any],
        scene: Scene,
        settings: RunSettings,
    ) -> None:
        if isinstance(arrays, dict):
            self._set_arrays(arrays)
        else:
            # The extension's frames (`_core._Frames`): the arrays are made when first used
            # (`__getattr__`).
            self._frames: Any = arrays
        # A dict, or the extension's summary (`_core._Summary`), made a dict when first used.
        self._summary_src: Any = summary
        self.scene = scene
        self.settings = settings

    def _set_arrays(self, arrays: Any) -> None:
        """Sets the arrays from `arrays` (a dict, or the extension's frames: `.get(name)`)."""
        take = arrays.__getitem__ if isinstance(arrays, dict) else arrays.get
        for name in ARRAYS:
            setattr(self, name, take(name))
        self._rotation = {k: v for k in ROTATION_ARRAYS if (v := arrays.get(k)) is not None}
        # Periodic boundaries: image counters, present for a periodic run.
        self._image: Optional[np.ndarray] = arrays.get("image")
        self._walls = {k: v for k in WALL_ARRAYS if (v := arrays.get(k)) is not None}

    def __getattr__(self, name: str) -> Any:
        # Only for attributes not set yet: the arrays of a run whose frames are made when
        # first used.
        frames = self.__dict__.get("_frames")
        if frames is None or name not in _LAZY:
            raise AttributeError(f"'Run' object has no attribute {name!r}")
        del self.__dict__["_frames"]
        self._set_arrays(frames)
        return getattr(self, name)

    def __getstate__(self) -> Dict[str, Any]:
        # Copies and pickles carry the arrays and the summary as such.
        if "_frames" in self.__dict__:
            self.time  # noqa: B018 (makes the arrays)
        state = dict(self.__dict__)
        state["_summary_src"] = self._summary
        return state

    @property
    def _summary(self) -> Dict[str, Any]:
        s = self._summary_src
        if not isinstance(s, dict):
            s = self._summary_src = s.to_dict()
        return s

    @property
    def angular_velocity(self) -> np.ndarray:
        """Angular velocities (T, N, 3) [rad/s]."""
        return self._rotation_array("angular_velocity")

    @property
    def orientation(self) -> np.ndarray:
        """Orientations (T, N, 4), unit quaternions (x, y, z, w), identity at t = 0."""
        return self._rotation_array("orientation")

    @property
    def rotational_energy(self) -> np.ndarray:
        """Σ ½ I ω² (T,) [J]."""
        return self._rotation_array("rotational_energy")

    @property
    def tangential_energy(self) -> np.ndarray:
        """Energy stored in the contacts' tangential springs (T,) [J]."""
        return self._rotation_array("tangential_energy")

    @property
    def frictional_heat(self) -> np.ndarray:
        """Heat made by slip since t = 0, already part of `internal_energy` (T,) [J]."""
        return self._rotation_array("frictional_heat")

    # Periodic boundaries.
    @property
    def image(self) -> np.ndarray:
        """Image counters (T, N, 3), int64: the whole periodic boxes each particle has crossed
        per axis since t = 0 (zeros without periodic axes). `position` is wrapped into the box."""
        if self._image is not None:
            return self._image
        return np.zeros(self.position.shape, dtype=np.int64)

    @property
    def unwrapped_positions(self) -> np.ndarray:
        """Positions (T, N, 3) [m] unwrapped across the periodic faces: position + image · L."""
        lengths = np.zeros(3)
        for a, (lo, hi) in self.scene.periodic.items():
            lengths["xyz".index(a)] = hi - lo
        return self.position + self.image * lengths

    # Melting watch.
    @property
    def homologous_temperature(self) -> np.ndarray:
        """T/T_m(ρ) (T, N) [-]: each recorded temperature over its material's Steinberg
        melting temperature at the recorded density (docs/MODEL.md §Melting); NaN for
        particles whose material has no melting curve. Computed from the frames when asked
        for, so runs read back from files have it too."""
        return _core.homologous_temperature(self.scene, self.density, self.temperature)

    # Gravity and walls.
    @property
    def wall_force(self) -> np.ndarray:
        """The force each wall feels from the particles (T, n_walls, 3) [N]; (T, 0, 3)
        without walls."""
        return self._wall_array("wall_force")

    @property
    def wall_position(self) -> np.ndarray:
        """A point of each wall, moving with it (T, n_walls, 3) [m]."""
        return self._wall_array("wall_position")

    @property
    def potential_energy(self) -> np.ndarray:
        """The gravity's potential −Σ m g·c (T,) [J], part of `total_energy`."""
        return self._wall_array("potential_energy")

    @property
    def wall_work(self) -> np.ndarray:
        """Work done on the particles by the moving walls since t = 0, less the heat the
        walls took with conduction (T,) [J]: `total_energy - wall_work` is what is conserved."""
        return self._wall_array("wall_work")

    # Heat conduction (docs/MODEL.md §Conduction).
    @property
    def heat_flow(self) -> np.ndarray:
        """The heat each wall took from the particles over the run (n_walls,) [J]: 0 for an
        adiabatic wall; empty without conduction. Counted in `wall_work` with the opposite
        sign."""
        return np.asarray(self.summary()["heat_flow"], dtype=float)

    def _wall_array(self, name: str) -> np.ndarray:
        got = self._walls.get(name)
        if got is not None:
            return got
        t = self.time.shape[0]
        if name in ("wall_force", "wall_position"):
            return np.zeros((t, 0, 3))
        return np.zeros(t)

    def _rotation_array(self, name: str) -> np.ndarray:
        got = self._rotation.get(name)
        if got is not None:
            return got
        t, n = self.time.shape[0], self.position.shape[1]
        if name == "angular_velocity":
            return np.zeros((t, n, 3))
        if name == "orientation":
            q = np.zeros((t, n, 4))
            q[..., 3] = 1.0
            return q
        return np.zeros(t)

    def summary(self) -> Dict[str, Any]:
        """What the run measured, tracked at every step (SI units), as a new dict.

        Keys include contact_start, contact_end, contact_duration [s] (None when there was no
        contact, or it had not ended), peak_pressure [Pa], peak_density [kg/m³],
        max_temperature, max_temperature_rise [K], final_velocities [m/s] (N lists of 3),
        max_energy_error (largest |E - E0|/E0), max_momentum_error, initial_energy,
        final_energy [J], steps, dt [s], stepper, wall_time [s] (the stepping loop).
        """
        s = self._summary_src
        if not isinstance(s, dict):
            return s.to_dict()  # a new dict each time, as a deep copy would be
        return copy.deepcopy(s)

    @property
    def metadata(self) -> Optional[Dict[str, Any]]:
        """Metadata records of the MCAP log (`read_mcap`, or `simulate(log="x.mcap")`), else None.

        After `simulate(log=...)` they are read from the file when first asked for, so that
        the run does not wait for the read (a tenth of a millisecond, 2 % of the paper's run).
        """
        if self._metadata is None and self._metadata_file is not None:
            path = self._metadata_file
            try:
                stamp = _file_stamp(path)
            except OSError as e:
                raise _file_error(Path(path), e) from None
            if stamp != self._metadata_stamp:
                raise _core.FileError(
                    None, "the log file has changed since this run wrote it "
                    "(read the new one with thermodem.read_mcap)", path)
            self._metadata = _core.inspect_mcap(path)["metadata"]
            self._metadata_file = None
        return self._metadata

    @metadata.setter
    def metadata(self, value: Optional[Dict[str, Any]]) -> None:
        self._metadata, self._metadata_file = value, None

    @property
    def n_particles(self) -> int:
        return int(self.position.shape[1])

    @property
    def n_frames(self) -> int:
        return int(self.time.shape[0])

    def __repr__(self) -> str:
        s = self._summary
        return (
            f"Run({self.n_particles} particles, {self.n_frames} frames, "
            f"t = 0 .. {s['t_end']:g} s, {s['stepper']} at dt = {s['dt']:g} s, "
            f"{s['steps']} steps)"
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Run):
            return NotImplemented
        return (
            all(np.array_equal(getattr(self, k), getattr(other, k)) for k in ARRAYS)
            and _same_summary(self._summary, other._summary)
            and self.scene == other.scene
            and self.settings == other.settings
        )

    __hash__ = None  # type: ignore[assignment]

    def save(self, path: PathLike) -> Path:
        """Writes the run to `path` (`.npz`: every array, the summary, scene and settings)."""
        p = _log_path(path)
        scene = self.scene.copy()
        scene.run = self.settings
        payload = {k: getattr(self, k) for k in ARRAYS}
        payload.update(self._rotation)
        if self._image is not None:
            payload["image"] = self._image
        payload.update(self._walls)
        payload["format"] = np.array(_NPZ_FORMAT)
        payload["version"] = np.array(_core.__version__)
        payload["summary"] = np.array(json.dumps(self._summary))
        payload["scene"] = np.array(scene.to_toml())
        buf = io.BytesIO()
        np.savez_compressed(buf, **payload)
        # Through a temporary file in the same directory and a rename: a full disk, a crash or
        # Ctrl-C mid-write never leaves a half-written run file (nor clobbers an old one).
        tmp = p.with_name(f".{p.name}.{os.getpid()}.tmp")
        try:
            try:
                tmp.write_bytes(buf.getvalue())
                os.replace(tmp, p)
            finally:
                if tmp.exists():
                    tmp.unlink()
        except OSError as e:
            raise _file_error(p, e) from e
        return p


#: What `Run.__getattr__` makes from the frames.
_LAZY = frozenset((*ARRAYS, "_rotation", "_image", "_walls"))


def _same_summary(a: Dict[str, Any], b: Dict[str, Any]) -> bool:
    ignore = {"wall_time"}
    return {k: v for k, v in a.items() if k not in ignore} == {
        k: v for k, v in b.items() if k not in ignore
    }


def _file_error(path: Path, e: OSError) -> Exception:
    return _core.FileError(e.errno, e.strerror or str(e), str(path))


def _file_stamp(path: str) -> tuple:
    """What identifies a file's contents cheaply: inode, size, modification time [ns]."""
    st = os.stat(path)
    return (st.st_ino, st.st_size, st.st_mtime_ns)


def _log_path(path: PathLike) -> Path:
    try:
        p = Path(os.fspath(path))
    except TypeError:
        raise TypeError(f"log: expected a path, got {type(path).__name__}") from None
    if p.suffix.lower() not in LOG_FORMATS:
        err = SceneError(
            f"invalid log = {str(p)!r}: the file's suffix selects its format; "
            f"supported: {', '.join(LOG_FORMATS)}"
        )
        err.field, err.value = "log", str(p)
        raise err
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise _file_error(p, FileNotFoundError(None, f"directory {str(parent)!r} does not exist"))
    if not os.access(parent, os.W_OK):
        raise _file_error(p, PermissionError(None, f"directory {str(parent)!r} is not writable"))
    return p


def load_run(path: PathLike) -> Run:
    """Reads a run written by `Run.save` or `simulate(..., log=PATH)`."""
    p = Path(os.fspath(path))
    try:
        with open(p, "rb") as f:
            head = f.read(8)
    except OSError as e:
        raise _file_error(p, e) from e
    if not head.startswith(b"PK\x03\x04"):
        # np.load would take any other file for pickled data and say so.
        if head.startswith(b"\x89MCAP"):
            hint = "it is an MCAP log: read it with thermodem.read_mcap"
        elif p.suffix == ".toml":
            hint = "it looks like a scene file: read it with thermodem.Scene.from_toml"
        else:
            hint = "it is not an .npz archive"
        raise SceneError(f"{p}: not a thermodem run file (the .npz of Run.save or simulate(log=...)); {hint}")
    try:
        with np.load(p, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except OSError as e:
        raise _file_error(p, e) from e
    except ValueError as e:  # not an npz file
        raise SceneError(f"{p}: not a thermodem run file ({e})") from e
    fmt = str(data.get("format", ""))
    if fmt != _NPZ_FORMAT:
        raise SceneError(f"{p}: not a thermodem run file (format {fmt!r}, expected {_NPZ_FORMAT!r})")
    scene = Scene.from_toml_str(str(data["scene"]))
    arrays = {k: data[k] for k in (*ARRAYS, *ROTATION_ARRAYS, *WALL_ARRAYS, "image") if k in data}
    return Run(arrays, json.loads(str(data["summary"])), scene, scene.run)


def simulate(
    scene: Scene,
    *,
    t_end: Any = SCENE,
    dt: Any = SCENE,
    stepper: Any = SCENE,
    record_every: Any = SCENE,
    energy_tolerance: Any = SCENE,
    events: Any = SCENE,
    rtol: Any = SCENE,
    settings: Optional[RunSettings] = None,
    log: Optional[PathLike] = None,
    log_channels: Optional[Any] = None,
    progress: Union[bool, Callable[[int, int], None]] = False,
    **more_settings: Any,
) -> Run:
    """Runs `scene` and returns the recorded `Run`.

    Every run keyword defaults to the value stored in the scene (`scene.run`, or `settings`
    when given); pass one to override it:

    - `t_end` [s]: end time.
    - `dt` [s]: step size; `None` picks one from the scene (`thermodem.auto_dt`): a 2000th of
      the shortest linearised contact half-period π r/(3 c_s0), and no particle moving more
      than 1e-4 of its radius per step; Verlet and Yoshida4 take 10 and 20 times less on a
      scene that may start compressed (`thermodem.auto_dt(scene, stepper)`, `docs/MODEL.md`).
    - `stepper`: one of `thermodem.steppers()` ("rk4", "verlet", "yoshida4", "dopri5", "dop853").
    - `record_every`: record a frame every this many steps (plus the first and last state).
    - `energy_tolerance`: stop with `NumericalError` once |E - E0|/E0 exceeds it (None: never).
    - `events`: locate contact onsets, separations and pressure peaks and land steps on them;
      contact-free stretches become one exact drift (`docs/MODEL.md` §Events).
    - `rtol`: relative tolerance. With `dt=None` it makes the run event-driven and picks the
      step from the tolerance; given without a `stepper`, it also selects "dop853", the
      cheapest configuration at every tolerance in the work-precision benchmark.

    Any other keyword is a field of `RunSettings` (e.g. `threads`), applied the same way; an
    unknown one is a TypeError.

    `log=PATH` also writes the run to a file whose suffix picks the format: `.npz` (saved at
    the end), or `.mcap` (streamed while stepping, openable in Foxglove, read back with
    `thermodem.read_mcap`; docs/LOG_FORMAT.md), whose channels `log_channels` selects among
    "particles", "energy" and "scene" (default: all).
    `progress=True` shows a progress bar (tqdm when installed); a callable
    `f(steps_done, steps_total)` is called instead. The GIL is released while stepping, and
    Ctrl-C stops the run with `KeyboardInterrupt`.
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"scene: expected a thermodem.Scene, got {type(scene).__name__}")
    base = scene.run if settings is None else settings
    if not isinstance(base, RunSettings):
        raise TypeError(f"settings: expected a thermodem.RunSettings, got {type(base).__name__}")
    # The keywords given, in this order (the first bad one is the one reported).
    changes: Dict[str, Any] = {}
    if t_end is not SCENE:
        changes["t_end"] = t_end
    if dt is not SCENE:
        changes["dt"] = dt
    if stepper is not SCENE:
        changes["stepper"] = stepper
    if record_every is not SCENE:
        changes["record_every"] = record_every
    if energy_tolerance is not SCENE:
        changes["energy_tolerance"] = energy_tolerance
    if events is not SCENE:
        changes["events"] = events
    if rtol is not SCENE:
        changes["rtol"] = rtol
    if more_settings:
        changes.update(more_settings)
    if rtol is not SCENE and rtol is not None and dt is SCENE:
        # A tolerance replaces the scene's fixed step (an explicit `dt` still wins).
        changes["dt"] = None
        if stepper is SCENE:
            changes["stepper"] = "dop853"
    run_settings = base.replace(**changes) if changes else base
    if log is None and log_channels is None and progress is False and \
            run_settings.checkpoint is None:
        # The common call, without the options' machinery.
        data = _core.run(scene, run_settings)
        summary = data["summary"]
        run = Run(data["frames"], summary, scene.copy(), data["settings"])
        _warn_melted(summary)
        return run
    return _execute(
        lambda cb, *log_args: _core.run(scene, run_settings, cb, *log_args),
        scene,
        run_settings.checkpoint is not None,
        log,
        log_channels,
        progress,
    )


def _execute(
    call: Callable[..., Dict[str, Any]],
    scene: Optional[Scene],
    checkpointed: bool,
    log: Optional[PathLike],
    log_channels: Optional[Any],
    progress: Union[bool, Callable[[int, int], None]],
) -> Run:
    """Runs `call(progress_callback[, log_path, channels])` (`_core.run` or `_core.resume`)
    with the log and progress options, and wraps what it returns in a Run (of `scene`, or
    the scene the call returns). `checkpointed`: the run writes checkpoints."""
    log_path = None if log is None else _log_path(log)
    mcap = log_path is not None and log_path.suffix.lower() == ".mcap"
    if log_channels is not None and not mcap:
        raise TypeError("log_channels: only for an .mcap log")
    if isinstance(log_channels, str):
        # One name, or several separated by commas, as on the command line: a string is not
        # a list of one-letter channels.
        channels: Optional[List[str]] = [c.strip() for c in log_channels.split(",") if c.strip()]
    else:
        channels = None if log_channels is None else list(log_channels)
    with Progress(progress) as callback:
        if mcap or checkpointed:
            # SIGTERM stops a logged or checkpointed run as Ctrl-C does, so that its file is
            # closed and its checkpoint written.
            with sigterm_as_interrupt():
                if mcap:
                    data = call(callback, str(log_path), channels)
                else:
                    data = call(callback)
        else:
            data = call(callback)
    summary = data["summary"]
    scene = data.get("scene", scene)
    run = Run(data["frames"], summary, scene.copy(), data["settings"])
    _warn_melted(summary)
    if mcap:
        run._metadata_file = str(log_path)
        run._metadata_stamp = _file_stamp(run._metadata_file)
    elif log_path is not None:
        run.save(log_path)
    return run


def resume(
    path: PathLike,
    /,
    *,
    t_end: Any = SCENE,
    record_every: Any = SCENE,
    energy_tolerance: Any = SCENE,
    settings: Optional[RunSettings] = None,
    log: Optional[PathLike] = None,
    log_channels: Optional[Any] = None,
    progress: Union[bool, Callable[[int, int], None]] = False,
    **more_settings: Any,
) -> Run:
    """Continues the run that wrote the checkpoint at `path` (`simulate(..., checkpoint=PATH)`), bit for
    bit: the frames from the checkpoint's state on, and the summary of the whole run.

    The run keeps the checkpoint's settings (`read_checkpoint(path)["settings"]`, or
    `settings` when given) with the keywords applied as in `simulate`: `t_end` is the new end
    time (after the checkpoint's), and `record_every`, `energy_tolerance`, `threads`,
    `checkpoint` and `checkpoint_every` may change; the stepper and `dt` may not. The first
    frame is the checkpoint's state. `docs/CHECKPOINTS.md`.
    """
    path = os.fspath(path)
    if settings is not None and not isinstance(settings, RunSettings):
        raise TypeError(f"settings: expected a thermodem.RunSettings, got {type(settings).__name__}")
    changes = {
        k: v
        for k, v in (
            ("t_end", t_end),
            ("record_every", record_every),
            ("energy_tolerance", energy_tolerance),
        )
        if v is not SCENE
    }
    changes.update(more_settings)
    # The run writes checkpoints to the changed path, else to the given settings', else to
    # the file's own (the checkpoint's settings hold its path).
    if "checkpoint" in changes:
        checkpointed = changes["checkpoint"] is not None
    else:
        checkpointed = settings is None or settings.checkpoint is not None
    return _execute(
        lambda cb, *log_args: _core.resume(path, settings, cb, *log_args, changes=changes),
        None,
        checkpointed,
        log,
        log_channels,
        progress,
    )


def read_checkpoint(path: PathLike) -> Dict[str, Any]:
    """What the checkpoint at `path` holds: "scene" (the scene the run started from),
    "settings" (its run settings, `dt` the step it runs at), "step", "time" [s], and
    "position" [m], "momentum" [kg m/s] (N, 3) and "internal_energy" [J] (N,) as numpy
    arrays in the scene's numbering. A file that is not a checkpoint, or is damaged, is a
    FileError."""
    d = _core.read_checkpoint(os.fspath(path))
    for k in ("position", "momentum", "internal_energy"):
        d[k] = np.asarray(d[k], dtype=float)
    return d
