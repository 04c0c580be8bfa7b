"""Poured beds and pistons from Python (issue 21)."""

import math

import numpy as np
import pytest

import thermodem as td


@pytest.fixture(scope="module")
def small_pour():
    # 200 spheres: about 6e5 steps, ~45 s on a 2-vCPU VM.
    return td.scenes.pour(n=200, seed=3)


@pytest.mark.slow
def test_a_small_pour_comes_to_rest_without_overlaps_beyond_the_models(small_pour):
    p = small_pour
    bed = p.scene
    assert len(bed) == 200
    assert p.kinetic_energy < p.rest_energy
    assert np.all(bed.velocities == 0.0)
    pos, r = bed.positions, bed.radii
    # Every sphere is inside the box and on or above the floor (to its compression).
    assert len(bed.walls) == 5
    assert np.all(pos[:, 2] > 0.99 * r)
    # Overlaps are the compression the weight makes: far below a radius (the pour's largest
    # pair overlap is a small fraction of a percent of the diameter).
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    gap = d - (r[:, None] + r[None, :])
    np.fill_diagonal(gap, np.inf)
    assert gap.min() > -0.01 * 2 * r.max(), gap.min()
    # A bed, not a gas: each sphere rests on others.
    contacts = (gap < 1e-3 * r.max()).sum(axis=1)
    assert np.median(contacts) >= 3
    assert 0.45 < p.packing_fraction < 0.66, p.packing_fraction


def test_insertion_is_deterministic_and_without_overlap():
    a = td.scenes._pour.insert_spheres(300, 1e-3, 1.5e-3, 0.02, 0.25, seed=5)
    b = td.scenes._pour.insert_spheres(300, 1e-3, 1.5e-3, 0.02, 0.25, seed=5)
    c = td.scenes._pour.insert_spheres(300, 1e-3, 1.5e-3, 0.02, 0.25, seed=6)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    d = np.linalg.norm(a[:, None, :3] - a[None, :, :3], axis=-1)
    np.fill_diagonal(d, np.inf)
    assert np.all(d >= a[:, None, 3] + a[None, :, 3])
    assert np.all(a[:, 2] >= a[:, 3]) and np.all(a[:, :2] >= a[:, 3:4])
    assert np.all(a[:, :2] <= 0.02 - a[:, 3:4])


@pytest.mark.slow
def test_a_pour_is_deterministic(small_pour):
    again = td.scenes.pour(n=200, seed=3)
    assert np.array_equal(again.scene.positions, small_pour.scene.positions)
    assert again.steps == small_pour.steps


@pytest.mark.slow
def test_a_projectile_is_fired_into_a_poured_bed(small_pour):
    scene = td.scenes.projectile_into_bed(bed=small_pour.scene, speed=200.0, projectile_radius=2e-3)
    assert len(scene) == 201
    assert scene.velocities[-1, 2] == -200.0
    run = td.simulate(scene, t_end=2e-6)
    assert run.summary()["peak_pressure"] > 1e8
    assert run.summary()["max_energy_error"] < 1e-3


def test_bad_pour_input_is_named():
    for kw, field in [
        (dict(n=0), "n"),
        (dict(gravity=float("nan")), "gravity"),
        (dict(radius_max=0.5e-3), "radius_max"),
        (dict(fill_fraction=0.5), "fill_fraction"),
        (dict(dissipation=None), "dissipation"),
        (dict(rest_energy=-1.0), "rest_energy"),
    ]:
        with pytest.raises(td.SceneError) as e:
            td.scenes.pour(**kw)
        assert field in str(e.value), (kw, e.value)


def test_a_piston_from_python():
    s = td.Scene()
    s.add_particle([0, 0, 0], [0, 0, 10.0], 1e-3, "steel-4340")
    s.add_wall([0, 0, 1.01e-3], [0, 0, -1])
    steel = td.Material.named("steel-4340")
    m = steel.density * 4 / 3 * math.pi * 1e-9
    s.set_wall_piston(0, 4 * m, [0, 0, 0])
    run = td.simulate(s, stepper="verlet", dt=1e-9, t_end=4e-6, record_every=50)
    # The piston's momentum from its positions, the sphere's from its velocity.
    z = run.wall_position[:, 0, 2]
    u = np.diff(z)[-1] / np.diff(run.time)[-1]
    v = run.velocity[-1, 0, 2]
    assert abs(m * v + 4 * m * u - m * 10.0) < 1e-3 * m * 10.0
    assert abs(u - 4.0) < 1e-2
    toml = s.to_toml()
    assert "mass" in toml and "force" in toml
    for args, field in [
        ((0, 0.0, [0, 0, 0]), "walls[0].mass"),
        ((0, 1.0, [0, float("inf"), 0]), "walls[0].force[1]"),
    ]:
        with pytest.raises(td.SceneError) as e:
            s.set_wall_piston(*args)
        assert field in str(e.value)
    with pytest.raises(td.SceneError) as e:
        s.set_wall_piston_history(0, 1.0, [[1.0, 0, 0, 0], [0.5, 0, 0, 0]])
    assert "walls[0].force_history[1][0]" in str(e.value)
