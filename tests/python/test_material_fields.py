"""Every `Material` field is settable and readable the same way from the constructor, `replace`,
`to_dict`, the getters and the scene file, and round-trips through `Scene.to_toml`."""

from __future__ import annotations

import inspect
import math
from typing import Any, Dict

import pytest

import thermodem as td

STEEL = td.Material.named("steel-4340")

# One non-default value per field; the test fails when a field is added to the core without
# being listed here (the constructor's keywords and to_dict's keys are compared with it).
VALUES: Dict[str, Any] = {
    "name": "walk-steel",
    "density": 7800.0,
    "sound_speed": 4500.0,
    "gamma0": 1.6,
    "b": 0.4,
    "s1": 1.3,
    "s2": 0.01,
    "s3": -0.02,
    "specific_heat": 450.0,
    "source": "test values",
    "dissipation": {"linear": 0.06, "quadratic": 1.5},
    "shear_modulus": 7.7e10,
    "poisson_ratio": 0.29,
    "thermal_conductivity": 44.5,
    "melt_temperature": 1793.0,
    "melt_a": 1.5,
    "friction": 0.3,
}

DEFAULTS: Dict[str, Any] = {
    "s2": 0.0, "s3": 0.0, "source": None, "dissipation": None, "shear_modulus": None,
    "poisson_ratio": None, "thermal_conductivity": None, "melt_temperature": None,
    "melt_a": None, "friction": 0.0,
}

REQUIRED = {k: v for k, v in VALUES.items() if k not in DEFAULTS}


def scene_with(m: td.Material) -> td.Scene:
    s = td.Scene()
    s.add_particle((0, 0, 0), (0, 0, 0), 0.01, m)
    return s


def test_the_field_list_is_complete() -> None:
    assert list(STEEL.to_dict()) == list(VALUES)
    assert list(inspect.signature(td.Material).parameters) == list(VALUES)


def test_every_field_round_trips_through_every_front_end() -> None:
    m = td.Material(**VALUES)
    assert m.to_dict() == VALUES
    for k, v in VALUES.items():
        assert getattr(m, k) == v, k
    # the scene file: inline [[materials]] written by to_toml and read back
    text = scene_with(m).to_toml()
    back = td.Scene.from_toml_str(text).materials[0]
    assert back == m and back.to_dict() == VALUES
    # pickle's path
    assert td.Material(**m.to_dict()) == m


@pytest.mark.parametrize("field", list(VALUES))
def test_each_field_alone(field: str) -> None:
    m = td.Material(**{**REQUIRED, field: VALUES[field]})
    assert getattr(m, field) == VALUES[field]
    # Under its own name: a scene file refuses an inline material that carries a library
    # name with other values.
    r = STEEL.replace(**{"name": "steel-walk", field: VALUES[field]})
    assert getattr(r, field) == VALUES[field]
    assert r.to_dict()[field] == VALUES[field]
    assert td.Scene.from_toml_str(scene_with(r).to_toml()).materials[0] == r
    if field in DEFAULTS:
        d = td.Material(**REQUIRED)
        assert getattr(d, field) == DEFAULTS[field] and d.to_dict()[field] == DEFAULTS[field]
        assert d.replace(**{field: VALUES[field]}).replace(**{field: DEFAULTS[field]}) == d


def test_toml_keys_are_the_python_names() -> None:
    inline = "\n".join(
        f"{k} = {v!r}" if not isinstance(v, (str, dict)) else
        (f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {{ linear = {v['linear']}, quadratic = {v['quadratic']} }}")
        for k, v in VALUES.items()
    )
    text = f"[[materials]]\n{inline}\n[[particles]]\nposition = [0, 0, 0]\nradius = 0.01\nmaterial = 'walk-steel'\n"
    assert td.Scene.from_toml_str(text).materials[0] == td.Material(**VALUES)


@pytest.mark.parametrize(
    "field, value",
    [
        ("shear_modulus", 0.0), ("shear_modulus", -1e9), ("poisson_ratio", 0.5),
        ("poisson_ratio", -0.1), ("thermal_conductivity", 0.0), ("melt_temperature", -1.0),
        ("friction", -0.1), ("friction", math.inf), ("melt_a", math.nan),
    ],
)
def test_bad_values_name_the_field(field: str, value: float) -> None:
    with pytest.raises(td.SceneError, match=field):
        STEEL.replace(**{field: value})
    with pytest.raises(td.SceneError, match=field):
        td.Material(**{**REQUIRED, field: value})


def test_bad_dissipation() -> None:
    with pytest.raises(td.SceneError, match="dissipation.linear"):
        STEEL.replace(dissipation={"linear": -1.0})
    with pytest.raises(TypeError, match="no field"):
        STEEL.replace(dissipation={"cubic": 1.0})
    with pytest.raises(TypeError, match="dissipation"):
        STEEL.replace(dissipation=1.5)
