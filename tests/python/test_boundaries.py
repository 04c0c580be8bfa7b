"""Gravity, moving walls and the walls' forces through the Python API."""

import numpy as np
import pytest

import thermodem as td

PISTON = """
[run]
stepper = "rk4"
dt = 1e-9
t_end = 1e-6
record_every = 100

[scene]
gravity = [0.0, 0.0, -9.81]

[[particles]]
position = [0.0, 0.0, 0.001]
radius = 0.001
material = "steel-4340"

[[walls]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]

[[walls]]
point = [0.0, 0.0, 0.00201]
normal = [0.0, 0.0, -1.0]
velocity = [0.0, 0.0, -20.0]
"""


def test_a_piston_scene_reports_wall_forces_positions_and_work() -> None:
    scene = td.Scene.from_toml_str(PISTON)
    assert scene.gravity == (0.0, 0.0, -9.81)
    run = td.simulate(scene)
    t = run.time.shape[0]
    assert run.wall_force.shape == (t, 2, 3)
    assert run.wall_position.shape == (t, 2, 3)
    # The lid moves at its speed; the sphere, squeezed, pushes it up and the floor down.
    np.testing.assert_allclose(run.wall_position[:, 1, 2], 0.00201 - 20.0 * run.time, atol=1e-15)
    assert run.wall_force[-1, 1, 2] > 0 > run.wall_force[-1, 0, 2]
    s = run.summary()
    assert s["wall_work"] == run.wall_work[-1] > 0
    assert s["peak_wall_force"] >= run.wall_force[-1, 1, 2]
    # E − W is what is conserved (4.5e-5 of W here: the sphere rattles between the walls, and
    # each contact's start and end is a kink that RK4 takes at 1 ns).
    e = run.total_energy - run.wall_work
    assert abs(e[-1] - e[0]) < 1e-4 * s["wall_work"]
    assert s["max_energy_error"] < 1e-4
    assert run.potential_energy[0] == pytest.approx(scene.masses[0] * 9.81 * 0.001, rel=1e-12)
    # The TOML form keeps gravity and the wall's motion.
    back = td.Scene.from_toml_str(scene.to_toml())
    assert back.gravity == scene.gravity
    assert "velocity = [0.0, 0.0, -20.0]" in scene.to_toml()


def test_no_walls_gives_empty_wall_arrays() -> None:
    run = td.simulate(td.Scene.paper(), t_end=1e-7)
    t = run.time.shape[0]
    assert run.wall_force.shape == (t, 0, 3)
    assert run.wall_position.shape == (t, 0, 3)
    assert not run.potential_energy.any() and not run.wall_work.any()
    assert run.summary()["wall_work"] == 0.0 == run.summary()["peak_wall_force"]


def test_setters_and_bad_input_name_the_field() -> None:
    s = td.Scene()
    s.add_wall([0, 0, 0], [0, 0, 1])
    s.set_gravity([0, 0, -9.81])
    s.set_wall_velocity(0, [0, 0, 1.0])
    s.set_wall_velocity_history(0, [[0, 0, 0, 0], [1e-6, 0, 0, 1.0]])
    with pytest.raises(td.SceneError, match=r"scene\.gravity\[2\]"):
        s.set_gravity([0, 0, float("nan")])
    with pytest.raises(td.SceneError, match=r"walls\[0\]\.velocity\[0\]"):
        s.set_wall_velocity(0, [float("inf"), 0, 0])
    with pytest.raises(td.SceneError, match=r"walls\[0\]\.velocity_history\[1\]\[0\]"):
        s.set_wall_velocity_history(0, [[1e-6, 0, 0, 0], [1e-6, 0, 0, 1.0]])
    with pytest.raises(td.SceneError, match=r"scene\.gravity"):
        td.Scene.from_toml_str("[scene]\ngravity = [0, 0, nan]\n")
