"""Rotation and friction through the Python API."""

import numpy as np
import pytest

import thermodem as td

SCENE = """
[run]
stepper = "verlet"
dt = 1e-9
t_end = 6e-6
record_every = 100

[[materials]]
name = "steel-frictional"
density = 7810.0
sound_speed = 4578.0
gamma0 = 1.67
b = 0.43
s1 = 1.33
specific_heat = 448.0
shear_modulus = 77e9
poisson_ratio = 0.29
friction = 0.1

[[particles]]
position = [0.0, 0.0, 0.0100001]
velocity = [20.0, 0.0, -10.0]
radius = 0.01
material = "steel-frictional"

[[walls]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
friction = 0.1
"""


def test_oblique_impact_spins_and_heats() -> None:
    scene = td.Scene.from_toml_str(SCENE)
    run = td.simulate(scene)
    assert run.angular_velocity.shape == (run.time.size, 1, 3)
    assert run.orientation.shape == (run.time.size, 1, 4)
    w = run.angular_velocity[-1, 0]
    v = run.velocity[-1, 0]
    e = v[2] / 10.0
    want = 0.1 * (1 + e) * 10.0
    assert abs((20.0 - v[0]) / want - 1) < 1e-3
    assert abs(w[1] * 0.01 / (2.5 * want) - 1) < 1e-3
    assert run.frictional_heat[-1] > 0 and run.rotational_energy[-1] > 0
    total = (run.kinetic_energy + run.internal_energy_total + run.rotational_energy
             + run.tangential_energy)
    np.testing.assert_allclose(total, run.total_energy, rtol=1e-12)
    assert np.all(np.diff(run.frictional_heat) >= 0)
    assert np.allclose(np.linalg.norm(run.orientation, axis=-1), 1.0)
    s = run.summary()
    assert s["frictional_heat"] == run.frictional_heat[-1] > 0
    assert s["max_angular_velocity"] >= np.abs(run.angular_velocity).max() > 0


def test_frictionless_run_reads_zeros() -> None:
    run = td.simulate(td.Scene.paper(), t_end=1e-6)
    assert not run.angular_velocity.any() and not run.frictional_heat.any()
    assert (run.orientation[..., 3] == 1.0).all()
    assert run.summary()["frictional_heat"] == 0.0 == run.summary()["max_angular_velocity"]


def test_friction_refuses_event_driven_runs_and_bad_input() -> None:
    scene = td.Scene.from_toml_str(SCENE)
    with pytest.raises(td.SceneError, match="run.stepper"):
        td.simulate(scene, stepper="rk4", events=True)
    with pytest.raises(td.SceneError, match="rk4, verlet or yoshida4"):
        td.simulate(scene, stepper="dopri5")
    with pytest.raises(td.SceneError, match=r"walls\[0\].friction"):
        scene.set_wall_friction(0, -0.1)
    with pytest.raises(td.SceneError, match=r"angular_velocity"):
        scene.set_angular_velocity(0, [float("nan"), 0, 0])


def test_free_spin_turns_the_orientation_at_omega() -> None:
    steel = td.Material.named("steel-4340").replace(name="steel-g", shear_modulus=77e9,
                                                    poisson_ratio=0.29, friction=0.2)
    scene = td.Scene()
    scene.add_particle([0, 0, 0], [1.0, 0, 0], 0.01, steel)
    scene.set_angular_velocity(0, [0.0, 0.0, 1000.0])
    run = td.simulate(scene, stepper="verlet", dt=1e-8, t_end=1e-3, record_every=1000)
    q = run.orientation[:, 0]
    # A rotation by angle a about z is (0, 0, sin(a/2), cos(a/2)).
    angle = 2 * np.arctan2(q[:, 2], q[:, 3])
    want = np.angle(np.exp(1j * 1000.0 * run.time))
    np.testing.assert_allclose(np.angle(np.exp(1j * angle)), want, atol=1e-9)
    np.testing.assert_allclose(run.rotational_energy, 0.5 * 0.4 * scene.masses[0] * 0.01**2 * 1e6,
                               rtol=1e-12)
    np.testing.assert_allclose(run.total_energy, run.total_energy[0], rtol=1e-14)


def test_rk4_carries_friction() -> None:
    """RK4 with the tangential law in its right-hand side: Coulomb's gross-sliding result at a
    wall (tan θ = 2) to 1e-3, and the budget closed."""
    scene = td.Scene.from_toml_str(SCENE)
    run = td.simulate(scene, stepper="rk4", dt=5e-11, record_every=2000)
    w = run.angular_velocity[-1, 0]
    v = run.velocity[-1, 0]
    want = 0.1 * (1 + v[2] / 10.0) * 10.0
    assert abs((20.0 - v[0]) / want - 1) < 1e-3
    assert abs(w[1] * 0.01 / (2.5 * want) - 1) < 1e-3
    assert run.frictional_heat[-1] > 0
    assert abs(run.total_energy[-1] - run.total_energy[0]) < 1e-3 * run.frictional_heat[-1]


def test_spin_reads_back_from_the_log(tmp_path) -> None:
    """MCAP: ω and orientations come back from /particles with td.read_mcap and with the
    official `mcap` reader, and the /scene sphere poses carry the orientations."""
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    path = tmp_path / "spin.mcap"
    run = td.simulate(td.Scene.from_toml_str(SCENE), log=path)
    assert np.abs(run.angular_velocity[-1]).max() > 0
    back = td.read_mcap(path)
    np.testing.assert_array_equal(back.angular_velocity, run.angular_velocity)
    np.testing.assert_array_equal(back.orientation, run.orientation)
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        particles = list(r.iter_decoded_messages(topics=["/particles"]))
        scenes = [m.message.data for m in r.iter_decoded_messages(topics=["/scene"])]
    assert len(particles) == len(scenes) == run.time.size
    for k, m in enumerate(particles):
        p = m.decoded_message
        np.testing.assert_array_equal(np.reshape(p.angular_velocity, (-1, 3)),
                                      run.angular_velocity[k])
        np.testing.assert_array_equal(np.reshape(p.orientation, (-1, 4)), run.orientation[k])
        (sphere,) = SceneUpdate.FromString(scenes[k]).entities[0].spheres
        o = sphere.pose.orientation
        np.testing.assert_array_equal([o.x, o.y, o.z, o.w], run.orientation[k, 0])


def test_frictionless_log_has_no_rotation_fields(tmp_path) -> None:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    path = tmp_path / "still.mcap"
    td.simulate(td.Scene.paper(), t_end=1e-6, log=path)
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        (first, *_) = list(r.iter_decoded_messages(topics=["/particles"]))
    fields = [x.name for x in first.decoded_message.DESCRIPTOR.fields]
    assert "angular_velocity" not in fields and "orientation" not in fields
    assert (td.read_mcap(path).orientation[..., 3] == 1.0).all()
