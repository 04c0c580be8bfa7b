# Type stubs of the extension module `thermodem._core` (crates/py). SI units throughout.
# tests/python/test_stubs.py checks that every public name of the module is here and vice versa.

import os
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
DEFAULT_TEMPERATURE: float
"""Reference temperature T0 of a particle when none is given [K] (25 °C)."""

_Vec3 = Union[Sequence[float], npt.NDArray[np.float64]]
_PathLike = Union[str, os.PathLike[str]]
_ArrayLike = Union[float, Sequence[float], Sequence[Sequence[float]], npt.NDArray[Any]]

class ThermodemError(Exception):
    """Base class of every error thermodem raises."""

class SceneError(ThermodemError, ValueError):
    """Bad input: a scene, material, run setting or scene file; names the field and value."""

    field: str
    value: str

class NumericalError(ThermodemError, RuntimeError):
    """A run that went unstable: a non-finite value, an energy error past the tolerance, or a
    step that would move a particle by more than its radius. `particle`, `time` [s] and
    `quantity` ("energy", "displacement", "position", "momentum", "internal energy",
    "pressure", "volume", "density") say where, when and what."""

    particle: int
    time: float
    quantity: str

class EosRangeError(NumericalError):
    """Compression past the equation of state's physical range (or a volume compressed to 0)."""

    density: float

class FileError(ThermodemError, OSError):
    """Reading or writing a file failed; `filename` names it."""

class MeltError(ThermodemError, RuntimeError):
    """A particle passed its melting temperature in a run with on_melt = "stop"."""

    particle: int
    time: float
    quantity: str
    temperature: float
    melting_temperature: float

class MeltWarning(UserWarning):
    """Particles passed their melting temperature in a run with on_melt = "warn"."""

class Material:
    """Steinberg's Mie–Grüneisen coefficients and the specific heat, SI units. Immutable."""

    def __init__(
        self,
        *,
        name: str,
        density: float,
        sound_speed: float,
        gamma0: float,
        b: float,
        s1: float,
        s2: float = 0.0,
        s3: float = 0.0,
        specific_heat: float,
        source: Optional[str] = None,
        dissipation: Optional[Dict[str, float]] = None,
        shear_modulus: Optional[float] = None,
        poisson_ratio: Optional[float] = None,
        thermal_conductivity: Optional[float] = None,
        melt_temperature: Optional[float] = None,
        melt_a: Optional[float] = None,
        friction: float = 0.0,
    ) -> None: ...
    @staticmethod
    def named(name: str) -> Material:
        """A material of the shipped library (see `materials()`); SceneError if unknown."""
    def replace(self, **changes: Any) -> Material:
        """A copy with some fields changed, checked like the constructor."""
    def to_dict(self) -> Dict[str, Any]: ...
    @property
    def name(self) -> str: ...
    @property
    def density(self) -> float:
        """Reference density rho0 [kg/m³]."""
    @property
    def sound_speed(self) -> float:
        """Bulk sound speed c_s0 [m/s]."""
    @property
    def gamma0(self) -> float:
        """Grüneisen gamma γ0 [-]."""
    @property
    def b(self) -> float:
        """Volume coefficient of gamma [-]."""
    @property
    def s1(self) -> float: ...
    @property
    def s2(self) -> float: ...
    @property
    def s3(self) -> float: ...
    @property
    def specific_heat(self) -> float:
        """Specific heat c_p [J/(kg K)]."""
    @property
    def source(self) -> Optional[str]: ...
    @property
    def dissipation(self) -> Optional[Dict[str, float]]:
        """Bulk viscosity {'linear': ..., 'quadratic': ...}, or None (off)."""
    @property
    def shear_modulus(self) -> Optional[float]:
        """Shear modulus G0 [Pa], or None."""
    @property
    def poisson_ratio(self) -> Optional[float]:
        """Poisson's ratio [-], or None."""
    @property
    def thermal_conductivity(self) -> Optional[float]:
        """Thermal conductivity [W/(m K)], or None."""
    @property
    def melt_temperature(self) -> Optional[float]:
        """Steinberg's melting temperature at the reference density T_m0 [K], or None."""
    @property
    def melt_a(self) -> Optional[float]:
        """Steinberg's melting-curve parameter a [-], or None."""
    @property
    def friction(self) -> float:
        """Coulomb friction coefficient [-]; 0 is frictionless."""
    @property
    def bulk_modulus(self) -> float:
        """rho0 c_s0² [Pa]."""
    @property
    def mu_max(self) -> float:
        """Largest compression mu = rho/rho0 - 1 at which the EOS is physical [-]."""
    @property
    def aliases(self) -> List[str]:
        """Other names the shipped library accepts for this material ([] if not in it)."""
    @property
    def hugoniot_up_max(self) -> float:
        """Particle velocity [m/s] at which Steinberg's Us-up fit reaches mu_max."""
    def hugoniot(self, up: float) -> Dict[str, float]:
        """The principal Hugoniot at particle velocity up [m/s]: Steinberg's fit (up, us,
        pressure, compression) and the EOS's pressure there (eos_pressure)."""
    def __eq__(self, other: object) -> bool: ...
    def __getnewargs_ex__(self) -> Tuple[Tuple[()], Dict[str, Any]]: ...

class RunSettings:
    """How to run a scene. Immutable: `replace(...)` returns a changed copy."""

    def __init__(
        self,
        *,
        stepper: str = "rk4",
        dt: Optional[float] = None,
        t_end: float = 25e-6,
        record_every: int = 10,
        energy_tolerance: Optional[float] = 1e-3,
        events: bool = False,
        rtol: Optional[float] = None,
        threads: Optional[int] = None,
        max_steps: Optional[int] = None,
        checkpoint: Optional[str] = None,
        checkpoint_every: Optional[int] = None,
    ) -> None: ...
    def replace(
        self,
        *,
        stepper: str = ...,
        dt: Optional[float] = ...,
        t_end: float = ...,
        record_every: int = ...,
        energy_tolerance: Optional[float] = ...,
        events: bool = ...,
        rtol: Optional[float] = ...,
        threads: Optional[int] = ...,
        max_steps: Optional[int] = ...,
        checkpoint: Optional[str] = ...,
        checkpoint_every: Optional[int] = ...,
    ) -> RunSettings: ...
    @property
    def events(self) -> bool:
        """Whether contact events are located (always for dopri5/dop853, and with rtol and dt=None)."""
    @property
    def rtol(self) -> Optional[float]:
        """Relative tolerance of event-driven runs; None = 1e-9 there."""
    @property
    def stepper(self) -> str: ...
    @property
    def dt(self) -> Optional[float]:
        """Step size [s]; None = automatic (`auto_dt`)."""
    @property
    def t_end(self) -> float:
        """End time [s]."""
    @property
    def record_every(self) -> int:
        """A frame every this many steps, plus the first and the last state."""
    @property
    def energy_tolerance(self) -> Optional[float]:
        """NumericalError once |E - E0|/E0 exceeds this; None disables the check."""
    @property
    def threads(self) -> Optional[int]:
        """Threads of the pair loop (at most 256); None = RAYON_NUM_THREADS, else one per logical CPU."""
    @property
    def max_steps(self) -> Optional[int]:
        """Step budget; an event-driven run that reaches it stops with NumericalError (None = 1e8 there)."""
    @property
    def checkpoint(self) -> Optional[str]:
        """Path a fixed-step run writes its checkpoint to: at the end, on Ctrl-C/SIGTERM, every `checkpoint_every` steps."""
    @property
    def checkpoint_every(self) -> Optional[int]:
        """Steps between two checkpoints (with `checkpoint`)."""
    @property
    def on_melt(self) -> str:
        """"warn" (default), "stop" or "ignore": what a particle passing T_m does (docs/MODEL.md §Melting)."""
    def to_dict(self) -> Dict[str, Any]: ...
    def __eq__(self, other: object) -> bool: ...
    def __getnewargs_ex__(self) -> Tuple[Tuple[()], Dict[str, Any]]: ...

class Scene:
    """Particles (spheres), walls and default run settings. Mutable."""

    def __init__(self) -> None: ...
    @staticmethod
    def paper() -> Scene:
        """The paper's example (Son et al., Table I)."""
    @staticmethod
    def from_toml(path: _PathLike) -> Scene:
        """Reads a scene file; unknown keys and wrong types are SceneErrors naming the key."""
    @staticmethod
    def from_toml_str(text: str) -> Scene: ...
    def to_toml(self, path: Optional[_PathLike] = None) -> str:
        """The scene as TOML (also written to `path` when given)."""
    def add_particle(
        self,
        position: _Vec3,
        velocity: _Vec3,
        radius: float,
        material: Union[Material, str],
        temperature: Optional[float] = None,
    ) -> int:
        """Adds a sphere [m, m/s, m, -, K (default DEFAULT_TEMPERATURE)]; returns its index."""
    def add_particles(
        self,
        positions: _ArrayLike,
        velocities: Optional[_ArrayLike] = None,
        *,
        radii: _ArrayLike,
        material: Union[Material, str],
        temperatures: Optional[_ArrayLike] = None,
    ) -> range:
        """Adds N spheres from (N, 3), (N, 3), (N,) or scalar, (N,) or scalar arrays; all or
        none. Returns the range of the new indices."""
    def add_wall(self, point: _Vec3, normal: _Vec3) -> int:
        """Adds a rigid plane through `point` with inward `normal`; returns its index."""
    def add_box(self, lo: _Vec3, hi: _Vec3) -> None:
        """Adds the six inward-facing walls of the box [lo, hi]."""
    def set_angular_velocity(self, i: int, omega: _Vec3) -> None:
        """Sets particle `i`'s initial angular velocity [rad/s]."""
    def set_periodic(self, axis: Union[int, str], lo: float, hi: float) -> None:
        """Makes `axis` (0, 1, 2 or "x", "y", "z") periodic over [lo, hi) [m]."""
    @property
    def periodic(self) -> Dict[str, Tuple[float, float]]:
        """The periodic axes, {"x": (lo, hi), ...}; empty when none is."""
    def set_wall_friction(self, w: int, friction: float) -> None:
        """Sets wall `w`'s Coulomb friction coefficient (0 by default)."""
    def set_conduction(self, on: bool) -> None:
        """Switches heat conduction through contacts on or off (off by default)."""
    @property
    def conduction(self) -> bool:
        """Whether heat flows through the contacts."""
    def set_wall_temperature(
        self, w: int, temperature: float, conductivity: float = ...
    ) -> None:
        """Holds wall `w` at `temperature` [K] with conductivity [W/(m K)] (inf, the default: isothermal)."""
    # Gravity and moving walls.
    def set_gravity(self, g: Sequence[float]) -> None:
        """Sets a uniform gravity g [m/s²] on every particle ([0, 0, 0] removes it)."""
    @property
    def gravity(self) -> Optional[Tuple[float, float, float]]:
        """The gravity g [m/s²], or None."""
    def set_initial_state(self, state: str) -> None:
        """Sets the internal energy at t = 0: "cold" (U = 0) or "isentrope" (a pre-compressed particle starts on its reference isentrope)."""
    @property
    def initial_state(self) -> str:
        """The internal energy at t = 0: "cold" or "isentrope"."""
    def set_wall_velocity(self, w: int, velocity: Sequence[float]) -> None:
        """Moves wall `w` at a constant velocity [m/s]."""
    def set_wall_velocity_history(self, w: int, history: Sequence[Sequence[float]]) -> None:
        """Moves wall `w` with a piecewise-linear velocity history, rows [t, vx, vy, vz]."""
    # Pistons.
    def set_wall_piston(self, w: int, mass: float, force: Sequence[float]) -> None:
        """Makes wall `w` a piston of mass `mass` [kg] under a constant force [N] (plus M g)."""
    def set_wall_piston_history(
        self, w: int, mass: float, history: Sequence[Sequence[float]]
    ) -> None:
        """Makes wall `w` a piston under a piecewise-linear force history [t, Fx, Fy, Fz]."""
    def set_pair_friction(self, a: Material, b: Material, friction: float) -> None:
        """Sets the Coulomb coefficient between materials `a` and `b`."""
    def auto_dt(self) -> float:
        """The automatic step [s]: t_c/2000, t_c = π r/(3 c_s0), and ≤ 1e-4 r/|v|."""
    def copy(self) -> Scene: ...
    def __copy__(self) -> Scene: ...
    def __deepcopy__(self, memo: Any) -> Scene: ...
    def __getstate__(self) -> str: ...
    def __setstate__(self, state: str) -> None: ...
    def __len__(self) -> int: ...
    def __eq__(self, other: object) -> bool: ...
    @property
    def n_particles(self) -> int: ...
    @property
    def positions(self) -> npt.NDArray[np.float64]:
        """(N, 3) [m], a copy."""
    @property
    def velocities(self) -> npt.NDArray[np.float64]:
        """(N, 3) [m/s], a copy."""
    @property
    def radii(self) -> npt.NDArray[np.float64]:
        """(N,) [m]."""
    @property
    def temperatures(self) -> npt.NDArray[np.float64]:
        """(N,) reference temperatures T0 [K]."""
    @property
    def masses(self) -> npt.NDArray[np.float64]:
        """(N,) [kg]."""
    @property
    def material_indices(self) -> npt.NDArray[np.uint32]:
        """(N,) index into `materials`."""
    @property
    def materials(self) -> List[Material]: ...
    @property
    def walls(self) -> List[Tuple[Tuple[float, float, float], Tuple[float, float, float]]]:
        """(point, unit inward normal) of each wall."""
    @property
    def allow_initial_overlap(self) -> bool: ...
    @allow_initial_overlap.setter
    def allow_initial_overlap(self, value: bool) -> None: ...
    @property
    def run(self) -> RunSettings:
        """The settings stored with the scene; `simulate`'s keywords override them."""
    @run.setter
    def run(self, value: RunSettings) -> None: ...

def run(
    scene: Scene,
    settings: Optional[RunSettings] = None,
    progress: Optional[Callable[[int, int], Any]] = None,
    log: Optional[str] = None,
    log_channels: Optional[List[str]] = None,
) -> Dict[str, Any]:
    """Runs `scene` with the GIL released; returns "frames" (the recorded frames, made numpy
    arrays by their `get(name)` when first asked for), "summary" (its `to_dict()` makes the
    dict) and "settings". `log` streams the run to an MCAP file. The public entry point is
    `thermodem.simulate`."""

def resume(
    path: str,
    settings: Optional[RunSettings] = None,
    progress: Optional[Callable[[int, int], Any]] = None,
    log: Optional[str] = None,
    log_channels: Optional[List[str]] = None,
    changes: Optional[Dict[str, Any]] = None,
) -> Dict[str, Any]:
    """Continues the run that wrote the checkpoint at `path`, with `settings` (default: the
    checkpoint's) changed by `changes`; returns `run`'s dict plus "scene". The public entry
    point is `thermodem.resume`."""

def read_checkpoint(path: str) -> Dict[str, Any]:
    """A checkpoint's "scene", "settings", "step", "time", and "position", "momentum",
    "internal_energy" in the scene's numbering. The public entry point is
    `thermodem.read_checkpoint`."""

def read_mcap(path: str) -> Dict[str, Any]:
    """Reads an MCAP run log: `run`'s dict plus "scene_toml", "metadata", "error",
    "relative_error", "library", "message_counts", "truncated". Public: `thermodem.read_mcap`."""

def inspect_mcap(path: str) -> Dict[str, Any]:
    """An MCAP run log's header, channels, attachments, metadata, summary and "truncated"."""

def recover_mcap(input: str, output: str) -> Dict[str, Any]:
    """Rewrites a log cut short as a closed one: "frames", "messages", "metadata",
    "truncated", "bytes". Public: `thermodem.log.recover`, `thermodem recover`."""

def steppers() -> List[str]:
    """Names of the time steppers."""

def materials() -> List[str]:
    """Names of the shipped library's materials."""

def homologous_temperature(scene: Scene, density: Any, temperature: Any) -> Any:
    """T/T_m(ρ) of (T, N) density and temperature arrays of a run of `scene`; NaN where a
    particle's material has no melting curve."""

def auto_dt(scene: Scene, stepper: Optional[str] = None) -> float:
    """The automatic step size of `scene` [s]; with `stepper`, that stepper's (Verlet and
    Yoshida4 take a 10 and 20 times smaller one on scenes that may start compressed)."""

# Ready-made scenes; the public API with the defaults spelled out is `thermodem.scenes`.
# `None` means the core's default (`scene_defaults(name)`).

def fcc_bed(
    *,
    cells: Optional[Sequence[int]] = None,
    radius: Optional[float] = None,
    overlap: Optional[float] = None,
    walls: Optional[bool] = None,
    material: Optional[Union[Material, str]] = None,
    temperature: Optional[float] = None,
    initial_state: Optional[str] = None,
) -> Scene:
    """A face-centred cubic bed of equal spheres (`thermodem.scenes.fcc_bed`)."""

def projectile_into_bed(
    *,
    bed_cells: Optional[Sequence[int]] = None,
    radius: Optional[float] = None,
    projectile_radius: Optional[float] = None,
    speed: Optional[float] = None,
    gap: Optional[float] = None,
    walls: Optional[bool] = None,
    material: Optional[Union[Material, str]] = None,
    projectile_material: Optional[Union[Material, str]] = None,
    temperature: Optional[float] = None,
) -> Scene:
    """A sphere fired down into an fcc bed (`thermodem.scenes.projectile_into_bed`)."""

def chain(
    *,
    n: Optional[int] = None,
    radius: Optional[float] = None,
    speed: Optional[float] = None,
    gap: Optional[float] = None,
    material: Optional[Union[Material, str]] = None,
    temperature: Optional[float] = None,
) -> Scene:
    """Newton's cradle (`thermodem.scenes.chain`)."""

def granular_gas(
    *,
    n: Optional[int] = None,
    radius_min: Optional[float] = None,
    radius_max: Optional[float] = None,
    volume_fraction: Optional[float] = None,
    rms_speed: Optional[float] = None,
    seed: Optional[int] = None,
    material: Optional[Union[Material, str]] = None,
    temperature: Optional[float] = None,
) -> Scene:
    """A granular gas in a box (`thermodem.scenes.granular_gas`)."""

def scene_defaults(name: str) -> Dict[str, Any]:
    """The core's default arguments of a ready-made scene."""
