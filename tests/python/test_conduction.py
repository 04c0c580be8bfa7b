"""Heat conduction through contacts through the Python API (docs/MODEL.md §Conduction)."""

import math

import numpy as np
import pytest

import thermodem as td

# Two spheres held between two walls, every contact 1e-4 of the radius into the other, on
# their isentropes; a test material with a small specific heat (a thermal time of tens of μs).
SCENE = """
allow_initial_overlap = true

[scene]
initial_state = "isentrope"
conduction = true

[run]
stepper = "verlet"
dt = 1e-9
t_end = 4e-5
record_every = 1000

[[materials]]
name = "conducting-test"
density = 7810.0
sound_speed = 4578.0
gamma0 = 1.67
b = 0.43
s1 = 1.33
specific_heat = 0.448
shear_modulus = 8e10
poisson_ratio = 0.29
thermal_conductivity = 4450.0

[[particles]]
position = [0.009999, 0.0, 0.0]
radius = 0.01
material = "conducting-test"
temperature = 300.0

[[particles]]
position = [0.029997, 0.0, 0.0]
radius = 0.01
material = "conducting-test"
temperature = 400.0

[[walls]]
point = [0.0, 0.0, 0.0]
normal = [1.0, 0.0, 0.0]

[[walls]]
point = [0.039996, 0.0, 0.0]
normal = [-1.0, 0.0, 0.0]
"""


def test_a_held_pair_exchanges_heat_and_keeps_its_energy() -> None:
    scene = td.Scene.from_toml_str(SCENE)
    assert scene.conduction
    run = td.simulate(scene)
    t = run.temperature
    assert t[-1, 0] > t[0, 0] + 10 and t[-1, 1] < t[0, 1] - 10
    e = run.total_energy
    # Kinetic + internal energy is conserved to 1e-9 of the heat moved, as the core's held-pair
    # test asks of Verlet (whose own error there is the motion the heat's pressure starts).
    moved = abs(run.internal_energy[-1, 0] - run.internal_energy[0, 0])
    assert moved > 0.5 and np.abs(e - e[0]).max() < 1e-9 * moved
    s = run.summary()
    assert s["min_temperature"] <= t.min() + 1e-9 and s["max_temperature"] >= t.max() - 1e-9
    assert s["heat_flow"] == [0.0, 0.0] and s["heat_to_walls"] == 0.0
    # The total entropy only grows.
    assert np.all(np.diff(run.entropy.sum(axis=1)) >= -1e-15)


def test_an_isothermal_wall_takes_heat_into_the_budget() -> None:
    scene = td.Scene.from_toml_str(SCENE)
    scene.set_wall_temperature(1, 200.0)
    run = td.simulate(scene)
    q = run.heat_flow
    assert q.shape == (2,) and q[0] == 0.0 and q[1] > 0.0
    assert run.summary()["heat_to_walls"] == q.sum()
    budget = run.total_energy - run.wall_work
    assert abs(budget[-1] - budget[0]) < 1e-9 * q[1]
    assert run.wall_work[-1] == pytest.approx(-q[1], rel=1e-12)


def test_bad_conduction_input_names_the_field() -> None:
    scene = td.Scene.from_toml_str(SCENE)
    for temperature, conductivity, field in [
        (0.0, math.inf, "walls[0].temperature"),
        (-1.0, math.inf, "walls[0].temperature"),
        (math.nan, math.inf, "walls[0].temperature"),
        (300.0, -2.0, "walls[0].conductivity"),
        (300.0, math.nan, "walls[0].conductivity"),
    ]:
        with pytest.raises(td.SceneError, match=field.replace("[", r"\[").replace("]", r"\]")):
            scene.set_wall_temperature(0, temperature, conductivity)
    bad = SCENE.replace("thermal_conductivity = 4450.0", "thermal_conductivity = -1.0")
    with pytest.raises(td.SceneError, match="thermal_conductivity"):
        td.Scene.from_toml_str(bad)
    missing = SCENE.replace("thermal_conductivity = 4450.0\n", "")
    with pytest.raises(td.SceneError, match="thermal_conductivity"):
        td.simulate(td.Scene.from_toml_str(missing))
    off = td.Scene.from_toml_str(SCENE)
    off.set_conduction(False)
    assert not off.conduction
    off.set_wall_temperature(0, 300.0)
    with pytest.raises(td.SceneError, match="scene.conduction"):
        td.simulate(off)
