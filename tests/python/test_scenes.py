"""`thermodem.scenes`: the core's ready-made scenes from Python (counts, geometry, speeds,
defaults equal to the Rust core's, named errors) and a short run of each."""

from __future__ import annotations

import inspect
import math
import warnings
from typing import Any, Callable, Dict

import numpy as np
import pytest

import thermodem as td
from thermodem import _core

from conftest import ROOT

SCENES: Dict[str, Callable[..., td.Scene]] = {
    "fcc_bed": td.scenes.fcc_bed,
    "projectile_into_bed": td.scenes.projectile_into_bed,
    "chain": td.scenes.chain,
    "granular_gas": td.scenes.granular_gas,
}


#: Keywords of the Python functions that the core's builders do not have (firing
#: into a poured bed, which the Python package makes).
PYTHON_ONLY = {"projectile_into_bed": {"bed"}}


@pytest.mark.parametrize("name", sorted(SCENES))
def test_python_defaults_are_the_cores(name: str) -> None:
    sig = inspect.signature(SCENES[name])
    extra = PYTHON_ONLY.get(name, set())
    ours = {k: p.default for k, p in sig.parameters.items() if k not in extra}
    assert all(p.kind is p.KEYWORD_ONLY for p in sig.parameters.values())
    core = _core.scene_defaults(name)
    assert set(ours) == set(core)
    for k, v in core.items():
        if isinstance(v, td.Material):
            assert td.Material.named(ours[k]) == v, k
        elif isinstance(v, list):
            assert list(ours[k]) == v, k
        else:
            assert ours[k] == v and type(ours[k]) is type(v), k
    # and the built scene is the same whether the defaults come from Python or from Rust
    assert SCENES[name]() == getattr(_core, name)()


def test_fcc_bed_counts_and_geometry() -> None:
    s = td.scenes.fcc_bed()
    assert len(s) == 4 * 5 * 5 * 5 and len(s.walls) == 6
    assert s.allow_initial_overlap and s.run.stepper == "verlet" and s.run.dt is None
    s = td.scenes.fcc_bed(cells=(3, 2, 1), radius=2e-3, overlap=-0.01, walls=False)
    assert len(s) == 24 and s.walls == [] and not s.allow_initial_overlap
    assert np.all(s.radii == 2e-3)
    x = s.positions
    d = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(-1))
    d[np.diag_indices(len(s))] = np.inf
    assert d.min() == pytest.approx(2 * 2e-3 * 1.01, rel=1e-12)
    assert np.all(s.velocities == 0.0)


def test_projectile_into_bed_counts_and_speed() -> None:
    s = td.scenes.projectile_into_bed()
    assert len(s) == 4 * 14 * 14 * 13 + 1 >= 10_000 and len(s.walls) == 5
    v, x, r = s.velocities, s.positions, s.radii
    assert v[-1].tolist() == [0.0, 0.0, -750.0]
    assert np.all(v[:-1] == 0.0) and r[-1] == 3e-3 and np.all(r[:-1] == 1e-3)
    # above the bed, just out of contact with the top layer
    assert x[-1, 2] > x[:-1, 2].max()
    gaps = np.sqrt(((x[:-1] - x[-1]) ** 2).sum(-1)) - (r[:-1] + r[-1])
    assert gaps.min() == pytest.approx(1e-6 * 2e-3, rel=1e-6)
    s = td.scenes.projectile_into_bed(bed_cells=(3, 3, 2), speed=600.0, walls=False)
    assert len(s) == 73 and s.walls == [] and s.velocities[-1, 2] == -600.0


def test_chain_counts() -> None:
    s = td.scenes.chain(n=7, speed=2.5)
    assert len(s) == 7 and s.walls == []
    assert s.velocities[0].tolist() == [2.5, 0.0, 0.0] and np.all(s.velocities[1:] == 0)
    assert np.allclose(np.diff(s.positions[:, 0]), 2 * 0.01 * (1 + 1e-3), rtol=1e-12)


def test_granular_gas_has_no_initial_overlap() -> None:
    s = td.scenes.granular_gas(n=1000, seed=7)
    assert len(s) == 1000 and len(s.walls) == 6
    x, r, v, m = s.positions, s.radii, s.velocities, s.masses
    assert r.min() >= 0.5e-3 and r.max() <= 1e-3
    d = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(-1))
    gap = d - (r[:, None] + r[None, :])
    gap[np.diag_indices(len(s))] = np.inf
    assert gap.min() > 0.0
    lo = np.array([w[0] for w in s.walls]).min(0)
    hi = np.array([w[0] for w in s.walls]).max(0)
    assert np.all(x - r[:, None] > lo) and np.all(x + r[:, None] < hi)
    # the box holds the requested solid fraction
    solid = (4 / 3 * math.pi * r**3).sum()
    assert solid / np.prod(hi - lo) == pytest.approx(0.1, rel=1e-9)
    # zero total momentum, the requested rms speed
    p = (m[:, None] * v).sum(0)
    assert np.abs(p).max() <= 1e-12 * (m * np.linalg.norm(v, axis=1)).sum()
    assert math.sqrt((v**2).sum(1).mean()) == pytest.approx(20.0, rel=1e-12)


def test_granular_gas_is_deterministic() -> None:
    a = td.scenes.granular_gas(n=50, seed=3)
    assert a == td.scenes.granular_gas(n=50, seed=3)
    assert a != td.scenes.granular_gas(n=50, seed=4)


def test_material_by_object_or_name() -> None:
    steel = td.Material.named("steel-4340")
    assert td.scenes.chain(material=steel) == td.scenes.chain(material="steel-4340")
    soft = steel.replace(name="soft", sound_speed=2000.0)
    s = td.scenes.projectile_into_bed(bed_cells=(2, 2, 2), projectile_material=soft)
    assert [m.name for m in s.materials] == ["steel-4340", "soft"]
    assert s.material_indices[-1] == 1 and np.all(s.material_indices[:-1] == 0)


BAD = [
    ("fcc_bed", {"cells": (0, 2, 2)}, "cells[0]", "0"),
    ("fcc_bed", {"cells": (2, -1, 2)}, "cells[1]", "-1"),
    ("fcc_bed", {"cells": (2, 2)}, "cells", "(2, 2)"),
    ("fcc_bed", {"cells": (True, 2, 2)}, "cells[0]", "True"),
    ("fcc_bed", {"cells": (10**6, 10**6, 10**6)}, "cells", None),
    ("fcc_bed", {"radius": -1e-3}, "radius", "-0.001"),
    ("fcc_bed", {"radius": math.nan}, "radius", "NaN"),
    ("fcc_bed", {"overlap": 0.6}, "overlap", "0.6"),
    ("fcc_bed", {"temperature": 0.0}, "temperature", "0"),
    ("fcc_bed", {"material": "unobtainium"}, "material", '"unobtainium"'),
    ("projectile_into_bed", {"bed_cells": (1, 0, 1)}, "bed_cells[1]", "0"),
    ("projectile_into_bed", {"speed": 0.0}, "speed", "0"),
    ("projectile_into_bed", {"speed": math.inf}, "speed", "inf"),
    ("projectile_into_bed", {"gap": 0.0}, "gap", "0"),
    ("projectile_into_bed", {"gap": 1.5}, "gap", "1.5"),
    ("projectile_into_bed", {"projectile_radius": -1.0}, "projectile_radius", "-1"),
    ("projectile_into_bed", {"projectile_material": "x"}, "projectile_material", '"x"'),
    ("chain", {"n": 1}, "n", "1"),
    ("chain", {"n": -5}, "n", "-5"),
    ("chain", {"gap": -0.1}, "gap", "-0.1"),
    ("chain", {"speed": -1.0}, "speed", "-1"),
    ("granular_gas", {"n": 0}, "n", "0"),
    ("granular_gas", {"volume_fraction": 0.5}, "volume_fraction", "0.5"),
    ("granular_gas", {"radius_max": 0.1e-3}, "radius_max", "0.0001"),
    ("granular_gas", {"seed": -1}, "seed", "-1"),
    ("granular_gas", {"rms_speed": math.nan}, "rms_speed", "NaN"),
    ("granular_gas", {"temperature": -3.0}, "temperature", "-3"),
]


@pytest.mark.parametrize("name,kwargs,field,value", BAD)
def test_bad_arguments_name_the_argument(
    name: str, kwargs: Dict[str, Any], field: str, value: Any
) -> None:
    with pytest.raises(td.SceneError) as e:
        SCENES[name](**kwargs)
    assert e.value.field == field, str(e.value)
    assert field in str(e.value)
    if value is not None:
        assert e.value.value == value


@pytest.mark.parametrize(
    "name,kwargs",
    [
        ("fcc_bed", {"radius": "1mm"}),
        ("fcc_bed", {"cells": "555"}),
        ("fcc_bed", {"cells": (2.0, 2, 2)}),
        ("fcc_bed", {"walls": 1}),
        ("chain", {"n": 5.0}),
        ("granular_gas", {"material": 3}),
    ],
)
def test_wrong_python_types_are_type_errors(name: str, kwargs: Dict[str, Any]) -> None:
    # and no warning on the way (CPython 3.9 under abi3 would truncate a float with a
    # DeprecationWarning if the count were extracted before checking `__index__`)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(TypeError):
            SCENES[name](**kwargs)
    assert not caught, [str(w.message) for w in caught]


# -- short runs ----------------------------------------------------------------------------------


def test_fcc_bed_runs_and_breathes() -> None:
    s = td.scenes.fcc_bed(cells=(3, 3, 3))
    # 200 of Verlet's automatic steps (a tenth of auto_dt on a pre-compressed scene):
    # the energy error is Verlet's bounded (ω dt)², below (π/2000)² = 2.5e-6 of the energy
    dt = td.auto_dt(s, "verlet")
    assert dt < s.auto_dt()
    run = td.simulate(s, t_end=200 * dt, record_every=50)
    summ = run.summary()
    assert summ["steps"] == 200 and summ["max_energy_error"] < 1e-5
    # starts at rest, pre-compressed: the boundary imbalance turns internal energy into motion
    assert run.kinetic_energy[0] == 0.0 and run.kinetic_energy[-1] > 0.0
    assert run.internal_energy_total[-1] < run.internal_energy_total[0]
    assert 0.3e9 < summ["peak_pressure"] < 1e9


def test_projectile_into_bed_runs() -> None:
    s = td.scenes.projectile_into_bed(bed_cells=(4, 4, 3), walls=False)
    run = td.simulate(s, t_end=300 * s.auto_dt(), record_every=100)
    summ = run.summary()
    assert summ["max_energy_error"] < 1e-6 and summ["max_momentum_error"] < 1e-12
    assert summ["peak_pressure"] > 1e9 and summ["max_temperature_rise"] > 1.0
    # the projectile has slowed down and handed its momentum to the bed
    assert -750.0 < run.velocity[-1, -1, 2] < -700.0
    hottest = int(np.argmax(run.temperature[-1]))
    assert hottest == len(s) - 1 or run.position[0, hottest, 2] > run.position[0, :-1, 2].max() - 2e-3


def test_chain_passes_the_pulse_on() -> None:
    s = td.scenes.chain(n=4)
    run = td.simulate(s)  # the scene's own run: until the last sphere has left
    v = run.velocity[-1, :, 0]
    assert v[-1] == pytest.approx(1.0, abs=1e-5)
    assert np.abs(v[:-1]).max() < 1e-5
    assert run.summary()["max_temperature_rise"] > 0.0


def test_granular_gas_runs() -> None:
    s = td.scenes.granular_gas(n=200, rms_speed=50.0)
    run = td.simulate(s, t_end=3000 * s.auto_dt(), record_every=1000)
    summ = run.summary()
    assert summ["steps"] == 3000 and summ["max_energy_error"] < 1e-6
    assert run.internal_energy_total[0] == 0.0


# -- the scene files -----------------------------------------------------------------------------


def test_scene_files_are_their_builders_output() -> None:
    """examples/{fcc_bed,projectile_into_bed,granular_gas}.toml are exactly what
    examples/make_scene_tomls.py writes from `td.scenes` (regenerate them after a change)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_scene_tomls", ROOT / "examples" / "make_scene_tomls.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for name, (kwargs, run, about) in mod.SCENES.items():
        path = ROOT / "examples" / f"{name}.toml"
        assert td.Scene.from_toml(path) == mod.build(name, kwargs, run), name
        assert path.read_text() == mod.text(name, kwargs, run, about), name


def test_fcc_bed_initial_state() -> None:
    # A cold start at 0.5 % overlap is below absolute zero: refused by name. On the
    # isentrope the same bed runs at zero entropy and above T0.
    with pytest.raises(td.SceneError) as e:
        td.simulate(td.scenes.fcc_bed(cells=(2, 2, 2), overlap=5e-3), t_end=1e-7)
    assert e.value.field == "scene.initial_state" and "below absolute zero" in str(e.value)
    bed = td.scenes.fcc_bed(cells=(2, 2, 2), overlap=5e-3, initial_state="isentrope")
    assert bed.initial_state == "isentrope"
    run = td.simulate(bed, t_end=1e-7)
    assert np.isfinite(run.entropy).all() and np.abs(run.entropy[0]).max() < 1e-12
    assert run.temperature.min() > 298.0
    assert td.Scene.from_toml_str(bed.to_toml()).initial_state == "isentrope"
    with pytest.raises(td.SceneError) as e:
        td.scenes.fcc_bed(initial_state="warm")
    assert e.value.field == "scene.initial_state" and e.value.value == "warm"
    with pytest.raises(TypeError, match="initial_state"):
        td.scenes.fcc_bed(initial_state=1)
