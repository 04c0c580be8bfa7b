"""Fuzzing the Python API: every argument of a scene, a material and the run settings
rejects NaN, ±inf, negative, zero and subnormal values, wrong shapes and wrong dtypes with a
`SceneError` whose `field` names the argument; valid values are taken exactly as given.

A wrong *Python* type (a str for a radius) stays a TypeError, as everywhere in Python; a value
of the wrong kind that Python or numpy would silently turn into a float (a bool, a complex or
object array) is a SceneError, since accepting it would give a silently wrong scene.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import thermodem as td

STEEL = td.Material.named("steel-4340")
TINY = sys.float_info.min  # the smallest normal double

#: Any double, NaN and infinities included.
any_float = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True)


def positive_normal(x: float) -> bool:
    return math.isfinite(x) and x >= TINY


def radius_ok(x: float) -> bool:
    """A radius whose rest volume, steel mass and heat capacity are normal doubles."""
    x = float(x)
    if not positive_normal(x):
        return False
    v0 = 4.0 / 3.0 * math.pi * x * x * x
    m = STEEL.density * v0
    return all(positive_normal(q) for q in (v0, m, m * STEEL.specific_heat))


def shown(x: float) -> str:
    """How the core prints a rejected f64 (Rust's Display): NaN, inf, -inf, or digits that
    parse back to the same double."""
    return "NaN" if math.isnan(x) else ("inf" if x == math.inf else ("-inf" if x == -math.inf else ""))


def assert_names(e: td.SceneError, field: str, x: float) -> None:
    assert e.field == field, (e.field, str(e))
    assert field in str(e)
    if math.isfinite(x):
        assert float(e.value) == x, (e.value, x)
    else:
        assert e.value == shown(x), e.value


# -- scalar arguments ----------------------------------------------------------------------------


@given(x=any_float)
def test_radius(x: float) -> None:
    s = td.Scene()
    if radius_ok(x):
        s.add_particle((0, 0, 0), (0, 0, 0), x, STEEL)
        assert s.radii[0] == x
        return
    with pytest.raises(td.SceneError) as e:
        s.add_particle((0, 0, 0), (0, 0, 0), x, STEEL)
    if positive_normal(x):
        # Finite and normal, but r³ (or the mass, or the heat capacity) leaves the float
        # range: named with the radius (and the material fields involved).
        assert "particles[0].radius" in e.value.field and "floating-point range" in str(e.value)
    else:
        assert_names(e.value, "particles[0].radius", x)
    assert len(s) == 0


@given(x=any_float)
def test_temperature(x: float) -> None:
    s = td.Scene()
    if positive_normal(x):
        s.add_particle((0, 0, 0), (0, 0, 0), 0.01, STEEL, temperature=x)
        assert s.temperatures[0] == x
        return
    with pytest.raises(td.SceneError) as e:
        s.add_particle((0, 0, 0), (0, 0, 0), 0.01, STEEL, temperature=x)
    assert_names(e.value, "particles[0].temperature", x)


@given(k=st.integers(0, 2), x=any_float, which=st.sampled_from(["position", "velocity"]))
def test_vector_components(k: int, x: float, which: str) -> None:
    v = [0.0, 0.0, 0.0]
    v[k] = x
    args = {"position": (0, 0, 0), "velocity": (0, 0, 0)}
    args[which] = tuple(v)
    s = td.Scene()
    if math.isfinite(x):
        s.add_particle(args["position"], args["velocity"], 0.01, STEEL)
        got = s.positions if which == "position" else s.velocities
        assert got[0, k] == x
        return
    with pytest.raises(td.SceneError) as e:
        s.add_particle(args["position"], args["velocity"], 0.01, STEEL)
    assert_names(e.value, f"particles[0].{which}[{k}]", x)


MATERIAL_FIELDS = ["density", "sound_speed", "specific_heat", "gamma0", "b", "s1", "s2", "s3"]


@given(field=st.sampled_from(MATERIAL_FIELDS), x=any_float)
def test_material_coefficients(field: str, x: float) -> None:
    try:
        m = STEEL.replace(**{field: x})
    except td.SceneError as e:
        # Rejected: either the value itself (named with its field) or, for a value legal on
        # its own, the combination (named with every field it involves).
        assert field in e.field, (field, str(e))
        if "(" not in e.field:
            assert_names(e, f'material "steel-4340": {field}', x)
        return
    assert getattr(m, field) == x
    assert math.isfinite(x)
    if field in ("density", "sound_speed", "specific_heat"):
        assert x >= TINY
    if field == "gamma0":
        assert x >= 0


@given(x=any_float, field=st.sampled_from(["dt", "t_end", "energy_tolerance", "rtol"]))
def test_run_settings(x: float, field: str) -> None:
    ok = {
        "dt": positive_normal(x),
        "t_end": math.isfinite(x) and x >= 0,
        "energy_tolerance": positive_normal(x),
        # At least 100 ulps of 1 (settings.rs RTOL_MIN): below that no step meets it.
        "rtol": math.isfinite(x) and 100 * sys.float_info.epsilon <= x < 1,
    }[field]
    if ok:
        assert getattr(td.RunSettings(**{field: x}), field) == x
        return
    for make in (lambda: td.RunSettings(**{field: x}), lambda: td.simulate(td.Scene.paper(), **{field: x})):
        with pytest.raises(td.SceneError) as e:
            make()
        assert e.value.field == field, str(e.value)
        if math.isfinite(x):
            assert float(e.value.value) == x
        else:
            assert e.value.value == shown(x)


@given(n=st.integers(-5, 5))
def test_integer_settings(n: int) -> None:
    for field in ("record_every", "threads"):
        if n >= 1:
            assert getattr(td.RunSettings(**{field: n}), field) == n
        else:
            with pytest.raises((td.SceneError, OverflowError)) as e:
                td.RunSettings(**{field: n})
            if isinstance(e.value, td.SceneError):
                assert e.value.field == field


# -- wrong kinds of value ---------------------------------------------------------------------------


@pytest.mark.parametrize("value", [True, False, np.True_, np.bool_(False)])
def test_bools_are_not_numbers(value: Any) -> None:
    with pytest.raises(td.SceneError, match="radius") as e:
        td.Scene().add_particle((0, 0, 0), (0, 0, 0), value, STEEL)
    assert e.value.field.startswith("particles[0].radius")
    with pytest.raises(td.SceneError) as e:
        STEEL.replace(density=value)
    assert "density" in e.value.field
    with pytest.raises(td.SceneError) as e:
        td.RunSettings(dt=value)
    assert e.value.field.startswith("dt")
    with pytest.raises(td.SceneError) as e:
        td.Scene().add_particle((value, 0, 0), (0, 0, 0), 0.01, STEEL)
    assert e.value.field.startswith("particles[0].position")


BAD_DTYPES = [np.complex128, np.bool_, np.str_, object]


@pytest.mark.parametrize("dtype", BAD_DTYPES)
def test_wrong_dtypes_name_the_argument(dtype: Any) -> None:
    ones = np.ones((2, 3)).astype(dtype) if dtype is not np.str_ else np.full((2, 3), "1")
    s = td.Scene()
    with pytest.raises(td.SceneError) as e:
        s.add_particles(ones, radii=0.01, material=STEEL)
    assert e.value.field == "positions.dtype", str(e.value)
    with pytest.raises(td.SceneError) as e:
        s.add_particles(np.zeros((2, 3)), ones, radii=0.01, material=STEEL)
    assert e.value.field == "velocities.dtype"
    with pytest.raises(td.SceneError) as e:
        s.add_particles(np.zeros((2, 3)), radii=ones[:, 0], material=STEEL)
    assert e.value.field == "radii.dtype"
    with pytest.raises(td.SceneError) as e:
        s.add_particles(np.zeros((2, 3)), radii=0.01, material=STEEL, temperatures=ones[:, 0])
    assert e.value.field == "temperatures.dtype"
    with pytest.raises(td.SceneError) as e:
        s.add_particle(ones[0], (0, 0, 0), 0.01, STEEL)
    assert e.value.field == "particles[0].position.dtype"
    with pytest.raises(td.SceneError) as e:
        s.add_wall((0, 0, 0), ones[0])
    assert e.value.field == "walls[0].normal.dtype"
    assert len(s) == 0


def test_complex_values_are_not_silently_truncated() -> None:
    """numpy drops an imaginary part with a mere warning; the API refuses instead."""
    s = td.Scene()
    for bad in (np.array([1j, 0, 0]), [np.complex128(1 + 2j), 0, 0]):
        with pytest.raises(td.SceneError, match="particles\\[0\\].position"):
            s.add_particle(bad, (0, 0, 0), 0.01, STEEL)
    with pytest.raises(td.SceneError, match="radius"):
        s.add_particle((0, 0, 0), (0, 0, 0), np.complex128(0.01), STEEL)
    assert len(s) == 0


@given(
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=4),
    dtype=st.sampled_from([np.float64, np.float32, np.int64, np.int32, np.uint8]),
)
@settings(suppress_health_check=[HealthCheck.too_slow])
def test_shapes(shape: tuple, dtype: Any) -> None:
    """(N, 3) positions with N ≥ 0 of any real dtype are taken; every other shape is a
    SceneError naming positions.shape. Radii: a scalar or shape (N,)."""
    a = np.arange(int(np.prod(shape)), dtype=dtype).reshape(shape) * 3 if shape else np.array(1, dtype=dtype)
    s = td.Scene()
    good = len(shape) == 2 and shape[1] == 3
    if good:
        r = s.add_particles(a.astype(np.float64) * 0.1, radii=0.01, material=STEEL)
        assert len(r) == shape[0]
        np.testing.assert_array_equal(s.positions, (a.astype(np.float64) * 0.1).reshape(-1, 3))
    else:
        with pytest.raises(td.SceneError) as e:
            s.add_particles(a, radii=0.01, material=STEEL)
        assert e.value.field == "positions.shape", str(e.value)
        assert len(s) == 0
    # Radii of the wrong length.
    n = 2
    for radii in (np.full(n + 1, 0.01), np.full((n, 1), 0.01)):
        with pytest.raises(td.SceneError) as e:
            td.Scene().add_particles(np.zeros((n, 3)), radii=radii, material=STEEL)
        assert e.value.field == "radii.shape"


@given(arr=hnp.arrays(np.float64, st.integers(1, 6), elements=any_float))
def test_radii_arrays_all_or_nothing(arr: np.ndarray) -> None:
    n = len(arr)
    pos = np.arange(3 * n, dtype=float).reshape(n, 3) * 10  # far apart
    s = td.Scene()
    bad = [i for i, x in enumerate(arr) if not radius_ok(x)]
    if not bad:
        s.add_particles(pos, radii=arr, material=STEEL)
        np.testing.assert_array_equal(s.radii, arr)
        return
    with pytest.raises(td.SceneError) as e:
        s.add_particles(pos, radii=arr, material=STEEL)
    assert e.value.field == f"particles[{bad[0]}].radius"
    assert len(s) == 0


@given(text=st.text(max_size=200))
def test_scene_text_is_scene_error_or_scene(text: str) -> None:
    try:
        s = td.Scene.from_toml_str(text)
    except td.SceneError as e:
        assert str(e)
        return
    assert isinstance(s, td.Scene)


@given(normal=st.tuples(any_float, any_float, any_float))
def test_wall_normals(normal: tuple) -> None:
    s = td.Scene()
    finite = all(math.isfinite(c) for c in normal)
    if finite and any(c != 0 for c in normal):
        s.add_wall((0, 0, 0), normal)
        n = np.array(s.walls[0][1])
        assert abs(np.linalg.norm(n) - 1) < 1e-15
        return
    with pytest.raises(td.SceneError) as e:
        s.add_wall((0, 0, 0), normal)
    assert e.value.field.startswith("walls[0].normal"), str(e.value)


# Issue 17 class 10: any positive specific heat, however small, either runs to a finite
# entropy and a positive temperature in every frame, or stops with the heat-capacity error;
# never NaN. The paper's impact (RK4 at the automatic step).
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(log_cp=st.floats(min_value=-12.0, max_value=3.0))
def test_tiny_specific_heat_never_gives_nan(log_cp: float) -> None:
    cp = 10.0 ** log_cp
    soft = STEEL.replace(name="fuzzed-cp", specific_heat=cp)
    paper = td.Scene.paper()
    s = td.Scene()
    for k in range(2):
        s.add_particle(paper.positions[k], paper.velocities[k], 0.02, soft)
    try:
        run = td.simulate(s, on_melt="ignore")
    except td.NumericalError as e:
        assert "heat capacity" in str(e) and e.quantity == "temperature", str(e)
        return
    assert np.isfinite(run.entropy).all() and (run.temperature > 0).all(), cp
    assert np.isfinite(run.temperature).all()


# Issue 17 class 10, pre-compressed starts: a pair pressed together by any overlap, with any
# specific heat, starting cold or on the isentrope, either runs to finite entropies and
# positive temperatures in every frame or is refused by name (a cold start below absolute
# zero: SceneError on scene.initial_state; a heat capacity below the run's error in U:
# NumericalError; past the EOS's range: EosRangeError). A start on the isentrope is never
# refused for its temperature.
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    log_overlap=st.floats(min_value=-5.0, max_value=-2.0),
    log_cp=st.floats(min_value=-3.0, max_value=3.0),
    start=st.sampled_from(["cold", "isentrope"]),
)
def test_precompressed_starts_never_give_nan(log_overlap: float, log_cp: float, start: str) -> None:
    soft = STEEL.replace(name="fuzzed-cp", specific_heat=10.0**log_cp)
    r = 1e-3
    half = r * (1.0 - 10.0**log_overlap)
    s = td.Scene()
    s.allow_initial_overlap = True
    s.add_particle((-half, 0, 0), (0, 0, 0), r, soft)
    s.add_particle((half, 0, 0), (0, 0, 0), r, soft)
    s.set_initial_state(start)
    try:
        run = td.simulate(s, t_end=2e-7, on_melt="ignore")
    except td.SceneError as e:
        assert start == "cold" and e.field == "scene.initial_state", str(e)
        assert e.particle in (0, 1) and "below absolute zero" in str(e)
        return
    except td.NumericalError as e:
        assert "heat capacity" in str(e), str(e)
        return
    except td.EosRangeError:
        return
    assert np.isfinite(run.entropy).all() and np.isfinite(run.temperature).all()
    assert (run.temperature > 0).all(), (start, log_overlap, log_cp)
    if start == "isentrope":
        assert abs(run.entropy[0]).max() < 1e-12
