"""Poured beds and pistons from Python."""

import math

import numpy as np
import pytest

import thermodem as td


@pytest.fixture(scope="module")
def small_pour():
    # 200 spheres: about 9e4 steps, ~11 s on a 2-vCPU VM.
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


@pytest.mark.slow
def test_a_pour_settles_at_the_coarse_step_then_comes_to_rest_at_the_fine_one(small_pour):
    p = small_pour
    steel = td.Material.named("steel-4340")
    t_c = math.pi * 1e-3 / (3.0 * steel.sound_speed)
    h = p.history
    assert h.shape[1] == 5 and len(h) >= 3
    assert np.all(np.diff(h[:, 0]) > 0.0) and np.all(np.diff(h[:, 4]) >= 0.0)
    coarse, fine = h[:, 3] == p.dt, h[:, 3] == p.rest_dt
    assert p.dt == pytest.approx(td.scenes._pour.POUR_STEP * t_c, rel=1e-12)
    # A bed under 20 radii tall rests at the base fine step.
    assert p.height < 20e-3
    assert p.rest_dt == pytest.approx(td.scenes._pour.REST_STEP * t_c, rel=1e-12)
    # The pour stage, then the rest stage: no check of one after one of the other.
    assert coarse.sum() + fine.sum() == len(h) and coarse[0] and fine[-1]
    assert np.all(np.diff(fine.astype(int)) >= 0)
    # The pour stage ended when no sphere moved a tenth of its radius over a check, the rest
    # stage when the kinetic energy fell below the threshold, and not before.
    t, ke, moved = h[coarse][:, 0], h[coarse][:, 1], h[coarse][:, 2]
    ends = (t >= p.fall_time) & ((moved < 0.1) | (ke < p.rest_energy))
    assert ends[-1] and not ends[:-1].any()
    assert h[-1, 1] == p.kinetic_energy < p.rest_energy
    assert np.all(h[fine][:-1, 1] >= p.rest_energy)
    assert p.steps > p.pour_steps > 0
    assert p.time == pytest.approx(h[-1, 0], rel=1e-9)


@pytest.mark.slow
def test_the_bed_is_returned_in_the_given_material_without_the_pours_viscosity(small_pour):
    mats = small_pour.scene.materials
    assert [m.name for m in mats] == ["steel-4340"] and mats[0].dissipation is None


def test_a_pours_two_steps_can_be_given():
    steel = td.Material.named("steel-4340")
    t_c = math.pi * 1e-3 / (3.0 * steel.sound_speed)
    p = td.scenes.pour(n=40, seed=2, dt=0.1 * t_c, rest_dt=0.03 * t_c)
    assert p.dt == 0.1 * t_c and p.rest_dt == 0.03 * t_c
    steps = p.history[:, 3]
    assert set(steps) == {0.1 * t_c, 0.03 * t_c} and p.steps > p.pour_steps
    poured = p.history[steps == 0.1 * t_c]
    assert poured[-1, 2] < 0.1 or poured[-1, 1] < p.rest_energy
    assert p.kinetic_energy < p.rest_energy
    assert len(p.scene) == 40 and np.all(p.scene.positions[:, 2] > 0.99e-3)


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
    # It starts gap·2·r_p (gap = 1e-6) above where it first touches a sphere coming down.
    pos, r = scene.positions, scene.radii

    def clearance(drop):
        at = pos[-1] - (0.0, 0.0, drop)
        return np.min(np.linalg.norm(pos[:-1] - at, axis=1) - (r[:-1] + r[-1]))

    assert 0.0 < clearance(0.0) <= 2e-6 * 2e-3
    assert abs(clearance(2e-6 * 2e-3)) < 1e-13, clearance(2e-6 * 2e-3)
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
        (dict(settle_motion=0.0), "settle_motion"),
        (dict(settle_motion=float("nan")), "settle_motion"),
        (dict(dt=-1e-9), "dt"),
        (dict(rest_dt=float("inf")), "rest_dt"),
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
