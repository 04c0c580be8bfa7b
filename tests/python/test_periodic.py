"""Periodic boundaries from Python: `Scene.set_periodic`, the `[periodic]` table,
`Run.image` and `Run.unwrapped_positions`, and the errors that name the field."""

from __future__ import annotations

import numpy as np
import pytest

import thermodem as td


def head_on(x_contact: float) -> td.Scene:
    """The paper's pair meeting at `x_contact` in a box periodic along x, y, z over [0, 0.2),
    drifting at 1000 m/s along y from y = 0.19 m (both cross the face y = 0.2 m)."""
    s = td.Scene()
    steel = td.Material.named("steel-4340")
    for dx, v in ((-0.0225, 250.0), (0.0225, -250.0)):
        s.add_particle([(x_contact + dx) % 0.2, 0.19, 0.1], [v, 1000.0, 0.0], 0.02, steel)
    for axis in "xyz":
        s.set_periodic(axis, 0.0, 0.2)
    return s


def test_a_collision_across_the_face_equals_one_in_the_middle() -> None:
    kw = dict(stepper="rk4", dt=1e-9, t_end=25e-6, record_every=500)
    mid, edge = td.simulate(head_on(0.1), **kw), td.simulate(head_on(0.0), **kw)
    a, b = mid.summary(), edge.summary()
    assert a["peak_pressure"] > 1e9
    assert b["peak_pressure"] == pytest.approx(a["peak_pressure"], rel=1e-12)
    np.testing.assert_allclose(edge.velocity, mid.velocity, rtol=0, atol=1e-9 * 250)
    np.testing.assert_allclose(edge.total_energy, mid.total_energy, rtol=1e-12)
    for run in (mid, edge):
        assert run.image.shape == run.position.shape and run.image.dtype == np.int64
        assert ((run.position >= 0.0) & (run.position < 0.2)).all()
        assert run.image[-1].tolist() == [[0, 1, 0], [0, 1, 0]]
        y = run.unwrapped_positions[-1, :, 1]
        np.testing.assert_allclose(y, 0.19 + 1000.0 * 25e-6, atol=1e-9)
    # Without periodic axes: zeros, and the positions as they are.
    plain = td.simulate(td.Scene.paper(), t_end=1e-6, record_every=500)
    assert not plain.image.any()
    np.testing.assert_array_equal(plain.unwrapped_positions, plain.position)


def test_the_box_round_trips_through_toml_and_pickle(tmp_path) -> None:
    import pickle

    s = head_on(0.1)
    assert s.periodic == {"x": (0.0, 0.2), "y": (0.0, 0.2), "z": (0.0, 0.2)}
    text = s.to_toml()
    assert "[periodic]" in text
    assert td.Scene.from_toml_str(text).periodic == s.periodic
    assert pickle.loads(pickle.dumps(s)).periodic == s.periodic
    run = td.simulate(s, stepper="verlet", t_end=2e-6, record_every=1000)
    path = run.save(tmp_path / "run.npz")
    np.testing.assert_array_equal(td.load_run(path).image, run.image)


@pytest.mark.parametrize(
    "setup, field",
    [
        (lambda s: s.set_periodic("x", 0.2, 0.1), "periodic.x"),
        (lambda s: s.set_periodic(1, 0.0, float("nan")), "periodic.y"),
        (lambda s: s.set_periodic("w", 0.0, 1.0), "periodic.axis"),
        (lambda s: s.set_periodic(7, 0.0, 1.0), "periodic.axis"),
    ],
)
def test_bad_bounds_are_scene_errors_naming_the_field(setup, field) -> None:
    with pytest.raises(td.SceneError, match=field.replace(".", r"\.")):
        setup(head_on(0.1))


@pytest.mark.parametrize(
    "setup, field",
    [
        (lambda s: s.set_periodic("z", 0.0, 0.08), "periodic.z"),
        (lambda s: s.set_periodic("y", 0.0, 0.1), r"particles\[0\]\.position\[1\]"),
        (lambda s: s.add_wall([0, 0, 0], [1, 0, 0]), r"walls\[0\]\.normal"),
    ],
)
def test_a_box_that_does_not_fit_is_a_scene_error_at_run_time(setup, field) -> None:
    s = head_on(0.1)
    setup(s)
    with pytest.raises(td.SceneError, match=field):
        td.simulate(s, stepper="verlet", t_end=1e-6)


def test_event_driven_runs_refuse_a_periodic_box() -> None:
    with pytest.raises(td.SceneError, match="periodic"):
        td.simulate(head_on(0.1), events=True, t_end=1e-6)
    with pytest.raises(td.SceneError, match="periodic"):
        td.simulate(head_on(0.1), stepper="dopri5", t_end=1e-6)


def oblique(at: tuple[float, float, float]) -> td.Scene:
    """A frictional oblique impact (steel, mu = 0.3, the first sphere spun) with the second
    sphere's centre at `at`, in a box periodic along x, y, z over [0, 0.1)."""
    steel = td.Material.named("steel-4340").replace(
        name="steel-mu0.3", shear_modulus=77e9, poisson_ratio=0.29, friction=0.3)
    s = td.Scene()
    a = (at[0] - 0.0201, at[1] + 0.004, at[2])
    s.add_particle([c % 0.1 for c in a], [200.0, 0.0, 30.0], 0.01, steel)
    s.add_particle([c % 0.1 for c in at], [-100.0, 20.0, 0.0], 0.01, steel)
    s.set_angular_velocity(0, [3e3, -2e3, 1e3])
    for axis in "xyz":
        s.set_periodic(axis, 0.0, 0.1)
    return s


def test_a_frictional_impact_across_the_faces_equals_one_in_the_middle() -> None:
    kw = dict(stepper="verlet", dt=1e-9, t_end=1e-5, record_every=1000)
    mid = td.simulate(oblique((0.06, 0.05, 0.05)), **kw)
    edge = td.simulate(oblique((0.01, 0.098, 0.1 - 6e-5)), **kw)
    assert edge.frictional_heat[-1] > 0 and edge.tangential_energy.max() > 0
    np.testing.assert_allclose(edge.velocity, mid.velocity, rtol=0, atol=1e-9 * 200)
    np.testing.assert_allclose(edge.angular_velocity, mid.angular_velocity, rtol=0,
                               atol=1e-9 * 1e5)
    scale = mid.total_energy[0]
    for name in ("frictional_heat", "tangential_energy", "rotational_energy", "total_energy"):
        np.testing.assert_allclose(getattr(edge, name), getattr(mid, name), rtol=0,
                                   atol=1e-9 * scale, err_msg=name)
    # The first sphere crossed the face z = 0.1 while the two touched.
    assert edge.image[-1, 0].tolist()[2] == 1
