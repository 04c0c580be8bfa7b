"""Building scenes: particles, arrays, walls, materials, settings, TOML files and the examples."""

from __future__ import annotations

import copy
import math
import pickle
from pathlib import Path

import numpy as np
import pytest

import thermodem as td

STEEL = td.Material.named("steel-4340")


def test_library() -> None:
    assert "steel-4340" in td.materials()
    assert STEEL.density == 7810.0 and STEEL.sound_speed == 4578.0
    assert STEEL.gamma0 == 1.67 and STEEL.b == 0.43 and STEEL.s1 == 1.33
    assert STEEL.s2 == 0.0 and STEEL.s3 == 0.0 and STEEL.specific_heat == 448.0
    assert STEEL.source and "Steinberg" in STEEL.source
    assert STEEL.bulk_modulus == pytest.approx(7810.0 * 4578.0**2)
    assert 2.0 < STEEL.mu_max < 2.5  # the cold curve peaks near rho = 3.27 rho0
    assert td.steppers() == ["rk4", "verlet", "yoshida4", "dopri5", "dop853"]


def test_material_constructor_replace_and_dict() -> None:
    m = td.Material(**STEEL.to_dict())
    assert m == STEEL
    soft = STEEL.replace(name="soft-steel", sound_speed=3000.0)
    assert soft.sound_speed == 3000.0 and soft.density == STEEL.density and soft != STEEL
    with pytest.raises(TypeError, match="no field"):
        STEEL.replace(colour="red")
    with pytest.raises(TypeError):
        td.Material("steel", 7810.0)  # keywords only


def test_add_particle_returns_indices_and_stores_si_values() -> None:
    s = td.Scene()
    assert s.add_particle(position=(0, 0, 0), velocity=(250, 0, 0), radius=0.02, material=STEEL,
                          temperature=300.0) == 0
    assert s.add_particle([0.1, 0, 0], np.array([0.0, 0, 0]), 0.01, "steel-4340") == 1
    assert len(s) == 2 == s.n_particles
    np.testing.assert_array_equal(s.positions, [[0, 0, 0], [0.1, 0, 0]])
    np.testing.assert_array_equal(s.velocities, [[250, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(s.radii, [0.02, 0.01])
    np.testing.assert_array_equal(s.temperatures, [300.0, td.DEFAULT_TEMPERATURE])
    np.testing.assert_allclose(s.masses, 7810.0 * 4 / 3 * math.pi * np.array([0.02, 0.01]) ** 3)
    assert s.materials == [STEEL] and list(s.material_indices) == [0, 0]


def test_add_particles_from_numpy() -> None:
    s = td.Scene()
    s.add_particle((-1, 0, 0), (0, 0, 0), 0.01, STEEL)
    n = 50
    P = np.stack([np.arange(n) * 0.03, np.zeros(n), np.zeros(n)], axis=1)
    V = np.tile([1.0, 2.0, 3.0], (n, 1))
    R = np.full(n, 0.01)
    idx = s.add_particles(positions=P, velocities=V, radii=R, material=STEEL)
    assert idx == range(1, n + 1)
    np.testing.assert_array_equal(s.positions[1:], P)
    np.testing.assert_array_equal(s.velocities[1:], V)
    np.testing.assert_array_equal(s.radii[1:], R)
    # lists, float32, a scalar radius, default velocities and temperatures
    idx = s.add_particles(np.array([[5.0, 0, 0]], dtype=np.float32), radii=0.02, material="steel-4340",
                          temperatures=[310.0])
    assert idx == range(n + 1, n + 2)
    assert s.velocities[-1].tolist() == [0, 0, 0] and s.temperatures[-1] == 310.0


@pytest.mark.parametrize(
    "kwargs,message",
    [
        (dict(positions=np.zeros((3, 2))), r"positions\.shape = \(3, 2\): must be \(N, 3\)"),
        (dict(positions=np.zeros(3)), r"positions\.shape = \(3,\): must be \(N, 3\)"),
        (dict(positions=np.zeros((2, 3)), velocities=np.zeros((3, 3))),
         r"velocities\.shape = \(3, 3\): must be \(2, 3\)"),
        (dict(positions=np.zeros((2, 3)), radii=[0.1, 0.2, 0.3]), r"radii\.shape = \(3,\): must be \(2,\)"),
    ],
)
def test_add_particles_shape_errors_name_the_array(kwargs: dict, message: str) -> None:
    kwargs.setdefault("radii", 0.01)
    s = td.Scene()
    with pytest.raises(td.SceneError, match=message):
        s.add_particles(material=STEEL, **kwargs)
    assert len(s) == 0


def test_vector_arguments_are_checked() -> None:
    s = td.Scene()
    with pytest.raises(td.SceneError, match=r"particles\[0\]\.position = \[0\.0, 0\.0\]: must have 3"):
        s.add_particle((0, 0), (0, 0, 0), 0.01, STEEL)
    with pytest.raises(TypeError, match=r"particles\[0\]\.velocity: expected a sequence of 3 numbers"):
        s.add_particle((0, 0, 0), "fast", 0.01, STEEL)
    with pytest.raises(TypeError, match=r"particles\[0\]\.radius: expected a number, got str"):
        s.add_particle((0, 0, 0), (0, 0, 0), "2 cm", STEEL)
    with pytest.raises(TypeError, match="Material or a material name"):
        s.add_particle((0, 0, 0), (0, 0, 0), 0.01, 42)


def test_walls_and_boxes() -> None:
    s = td.Scene()
    assert s.add_wall(point=(0, 0, -1), normal=(0, 0, 2)) == 0
    assert s.walls == [((0.0, 0.0, -1.0), (0.0, 0.0, 1.0))]  # the normal is normalised
    with pytest.raises(td.SceneError, match=r"walls\[1\]\.normal"):
        s.add_wall((0, 0, 0), (0, 0, 0))
    s.add_box(lo=(-1, -1, -1), hi=(1, 1, 1))
    assert len(s.walls) == 7
    with pytest.raises(td.SceneError, match=r"box\.hi\[0\]"):
        s.add_box((1, 0, 0), (0, 1, 1))
    assert len(s.walls) == 7


def test_sphere_bouncing_in_a_box_keeps_its_energy() -> None:
    s = td.Scene()
    s.add_particle((0, 0, 0), (150, -80, 40), 0.01, STEEL)
    s.add_box((-0.02, -0.02, -0.02), (0.02, 0.02, 0.02))
    r = td.simulate(s, t_end=200e-6, dt=None, record_every=100)
    sm = r.summary()
    assert sm["contact_start"] is not None and sm["max_energy_error"] < 1e-6
    speed = np.linalg.norm(r.velocity[-1, 0])
    assert speed == pytest.approx(np.linalg.norm([150, -80, 40]), rel=1e-5)
    assert np.all(np.abs(r.position) < 0.02)


def test_paper_scene() -> None:
    s = td.Scene.paper()
    np.testing.assert_array_equal(s.positions, [[-0.0225, 0, 0], [0.0225, 0, 0]])
    np.testing.assert_array_equal(s.velocities, [[250, 0, 0], [-250, 0, 0]])
    np.testing.assert_array_equal(s.radii, [0.02, 0.02])
    assert s.materials == [STEEL]
    assert s.run == td.RunSettings(stepper="rk4", dt=1e-9, t_end=25e-6, record_every=10)


def test_toml_round_trip(tmp_path: Path) -> None:
    s = td.Scene.paper()
    s.add_particle((0, 0.1, 0), (0, 0, 0), 0.005, STEEL.replace(name="custom", s1=1.5), 280.0)
    s.add_wall((0, 0, -1), (0, 0, 1))
    s.run = s.run.replace(stepper="yoshida4", dt=None)
    assert td.Scene.from_toml_str(s.to_toml()) == s
    f = tmp_path / "scene.toml"
    assert s.to_toml(f) == f.read_text()
    assert td.Scene.from_toml(f) == s
    assert td.Scene.from_toml(str(f)) == s


def test_copy_and_pickle() -> None:
    s = td.Scene.paper()
    c = s.copy()
    c.add_particle((1, 0, 0), (0, 0, 0), 0.01, STEEL)
    assert len(s) == 2 and len(c) == 3
    assert copy.deepcopy(s) == s == copy.copy(s)
    for obj in (s, STEEL, s.run, td.RunSettings(dt=None, energy_tolerance=None)):
        assert pickle.loads(pickle.dumps(obj)) == obj


def test_run_settings() -> None:
    d = td.RunSettings()
    assert (d.stepper, d.dt, d.t_end, d.record_every) == ("rk4", None, 25e-6, 10)
    r = d.replace(stepper="verlet", dt=2e-9)
    assert (r.stepper, r.dt) == ("verlet", 2e-9) and d.stepper == "rk4"
    as_dict = r.to_dict()
    assert list(as_dict)[:5] == ["stepper", "dt", "t_end", "record_every", "energy_tolerance"]
    assert as_dict["stepper"] == "verlet" and as_dict["dt"] == 2e-9
    assert td.RunSettings(**as_dict) == r
    assert td.RunSettings(**d.replace(energy_tolerance=None).to_dict()).energy_tolerance is None
    with pytest.raises(AttributeError):
        r.dt = 1.0  # type: ignore[misc]  # immutable: use replace
    s = td.Scene()
    s.run = r
    assert s.run == r
    with pytest.raises(TypeError):
        s.run = {"dt": 1e-9}  # type: ignore[assignment]


def test_every_core_setting_is_a_keyword() -> None:
    """Settings without an arm of their own go through serde, with the core's types."""
    r = td.RunSettings(threads=2)
    assert r.threads == 2 and r.to_dict()["threads"] == 2
    assert r.replace(threads=None).threads is None
    with pytest.raises(td.SceneError, match="invalid threads = 0"):
        td.RunSettings(threads=0)
    with pytest.raises(td.SceneError) as e:
        td.RunSettings(threads="two")
    assert e.value.field == "threads" and "invalid type" in str(e.value)
    run = td.simulate(td.Scene.paper(), t_end=1e-6, threads=1)
    assert run.settings.threads == 1
    with pytest.raises(TypeError, match='unknown run setting "treads"'):
        td.simulate(td.Scene.paper(), t_end=1e-6, treads=1)


def test_auto_dt_rule() -> None:
    """dt=None: a 2000th of the shortest linearised contact half-period π r/(3 c), and no
    particle moving more than 1e-4 of its radius per step."""
    s = td.Scene.paper()
    tc = math.pi * 0.02 / (3 * 4578.0)
    expect = min(tc / 2000, 1e-4 * 0.02 / 250.0)
    assert td.auto_dt(s) == pytest.approx(expect, rel=1e-12) == s.auto_dt()
    fast = td.Scene()
    fast.add_particle((0, 0, 0), (5000, 0, 0), 0.02, STEEL)
    assert fast.auto_dt() == pytest.approx(1e-4 * 0.02 / 5000, rel=1e-12)
    r = td.simulate(s, dt=None, t_end=1e-6)
    assert r.summary()["dt"] == pytest.approx(expect, rel=1e-12)


def test_example_paper_toml_is_the_paper(examples: Path) -> None:
    assert td.Scene.from_toml(examples / "paper.toml") == td.Scene.paper()


def test_example_oblique(examples: Path) -> None:
    s = td.Scene.from_toml(examples / "oblique.toml")
    assert len(s) == 2 and len({m.name for m in s.materials}) == 2
    assert s.radii[0] != s.radii[1] and s.run.dt is None
    r = td.simulate(s)
    sm = r.summary()
    assert sm["contact_start"] is not None and sm["contact_end"] is not None
    m = s.masses
    p0 = m @ s.velocities
    p1 = m @ np.array(sm["final_velocities"])
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-12 * np.sum(m * 200.0))
    # oblique: momentum is exchanged across the line of centres, so y-velocities appear
    assert abs(sm["final_velocities"][1][1]) > 10.0
    # elastic: the kinetic energy comes back
    assert r.kinetic_energy[-1] == pytest.approx(r.kinetic_energy[0], rel=1e-6)
    assert sm["max_energy_error"] < 1e-9


def test_example_chain(examples: Path) -> None:
    s = td.Scene.from_toml(examples / "chain.toml")
    assert len(s) == 5 and len(s.walls) == 1
    r = td.simulate(s)
    sm = r.summary()
    # the wave goes down the chain, reflects off the wall and throws the striker back
    assert sm["final_velocities"][0][0] < -90.0
    assert sm["max_energy_error"] < 1e-6
    assert r.kinetic_energy[-1] == pytest.approx(r.kinetic_energy[0], rel=1e-3)
