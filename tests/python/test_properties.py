"""Property tests over random two- and three-sphere scenes: momentum is conserved; the results
do not change under a Galilean boost, a rotation of the whole scene, or a reordering of the
particles; nothing is NaN.

The transformed scene is integrated with the same dt, so the two runs take the same steps and
differ only by round-off: the invariances are checked to a tolerance many orders of magnitude
below any physical difference (TOL of each field's own scale)."""

from __future__ import annotations

import math
from typing import List, Sequence, Tuple

import numpy as np
from hypothesis import assume, given, note
from hypothesis import strategies as st

import thermodem as td

STEEL = td.Material.named("steel-4340")
# Steinberg's OFHC copper (as in examples/oblique.toml): a second, lighter-and-softer material.
COPPER = td.Material(
    name="copper-ofhc", density=8930.0, sound_speed=3940.0, gamma0=2.02, b=0.47, s1=1.489,
    specific_heat=385.0,
)
T_END = 30e-6
# Relative to each field's physical scale (see `scales`). The runs differ by round-off in the
# positions (~1e-13 m after 10⁵ steps), which shifts a contact's onset by ~1e-15 s and so the
# internal energy by ~1e-9 of the total at worst (seen: 5e-10 over 400 random scenes). A real
# breach of an invariance (an axis- or frame-dependent term) shows at O(1).
TOL = 1e-7

Spec = Tuple[List[np.ndarray], List[np.ndarray], List[float], List[td.Material]]


def unit(v: Sequence[float]) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    return a / np.linalg.norm(a)


directions = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: np.linalg.norm(v) > 0.1)


@st.composite
def scenes(draw: st.DrawFn) -> Spec:
    """2 or 3 spheres a short gap apart, aimed at their centroid (so that they collide)."""
    n = draw(st.sampled_from([2, 3]))
    radii = [draw(st.floats(0.005, 0.02)) for _ in range(n)]
    mats = [draw(st.sampled_from([STEEL, COPPER])) for _ in range(n)]
    pos = [np.zeros(3)]
    for k in range(1, n):
        anchor = pos[draw(st.integers(0, k - 1))]
        gap = draw(st.floats(1e-4, 3e-3))
        j = int(np.argmin([np.linalg.norm(p - anchor) for p in pos]))
        pos.append(anchor + unit(draw(directions)) * (radii[j] + radii[k] + gap))
    for a in range(n):
        for b in range(a):
            assume(np.linalg.norm(pos[a] - pos[b]) > radii[a] + radii[b] + 5e-5)
    centroid = np.mean(pos, axis=0)
    vel = []
    for k in range(n):
        speed = draw(st.floats(50.0, 400.0))
        jitter = np.array(draw(st.tuples(*[st.floats(-0.3, 0.3)] * 3)))
        vel.append(speed * (unit(centroid - pos[k]) + jitter))
    return pos, vel, radii, mats


def build(spec: Spec) -> td.Scene:
    pos, vel, radii, mats = spec
    s = td.Scene()
    for p, v, r, m in zip(pos, vel, radii, mats):
        s.add_particle(p, v, r, m)
    return s


def run(scene: td.Scene, dt: float) -> td.Run:
    r = td.simulate(scene, t_end=T_END, dt=dt, stepper="rk4", record_every=25)
    assert_no_nan(r)
    return r


def assert_no_nan(r: td.Run) -> None:
    for name in td._run.ARRAYS:
        a = getattr(r, name)
        assert np.all(np.isfinite(a)), f"{name} has non-finite values"
    for k, v in r.summary().items():
        if isinstance(v, float):
            assert math.isfinite(v), f"summary {k} = {v}"
    assert all(math.isfinite(x) for v in r.summary()["final_velocities"] for x in v)


def close(a: np.ndarray, b: np.ndarray, what: str, scale: "float | None" = None) -> None:
    s = float(np.max(np.abs(a))) if scale is None else scale
    err = float(np.max(np.abs(a - b))) if a.size else 0.0
    assert err <= TOL * max(s, 1e-300), f"{what}: max |diff| {err:.3e} vs scale {s:.3e}"


def scales(scene: td.Scene) -> dict:
    """Each field's physical scale: the stiffest bulk modulus for pressure, the densest rho0
    for density, the total energy for energies, the hottest T0 for temperature."""
    e0 = 0.5 * float(scene.masses @ np.sum(scene.velocities**2, axis=1))
    return {
        "pressure": max(m.bulk_modulus for m in scene.materials),
        "density": max(m.density for m in scene.materials),
        "internal_energy": e0,
        "temperature": float(np.max(scene.temperatures)),
    }


def same_scalars(
    a: td.Run, b: td.Run, scene: td.Scene, perm: "Sequence[int] | None" = None
) -> None:
    idx = list(range(a.n_particles)) if perm is None else list(perm)
    sc = scales(scene)
    for name, scale in sc.items():
        close(getattr(a, name)[:, idx], getattr(b, name), name, scale)
    close(a.internal_energy_total, b.internal_energy_total, "internal_energy_total",
          sc["internal_energy"])
    sa, sb = a.summary(), b.summary()
    dt, t_end = sa["dt"], sa["t_end"]
    starts = (sa["contact_start"], sb["contact_start"])
    if None in starts:
        # a grazing contact that begins in the last steps may begin in one run only
        other = starts[0] if starts[1] is None else starts[1]
        assert other is None or other >= t_end - 2 * dt, starts
    else:
        assert abs(starts[0] - starts[1]) <= 1.5 * dt, starts
    for key, scale in (("peak_pressure", sc["pressure"]), ("peak_density", sc["density"]),
                       ("max_temperature", sc["temperature"])):
        assert abs(sa[key] - sb[key]) <= TOL * scale, (key, sa[key], sb[key])


def had_contact(r: td.Run) -> bool:
    return r.summary()["contact_start"] is not None


@given(scenes())
def test_momentum_is_conserved(spec: Spec) -> None:
    scene = build(spec)
    r = run(scene, scene.auto_dt())
    m = scene.masses
    p = np.einsum("n,tnk->tk", m, r.velocity)
    scale = float(np.sum(m * np.linalg.norm(scene.velocities, axis=1)))
    drift = float(np.max(np.linalg.norm(p - p[0], axis=1)))
    note(f"contact: {had_contact(r)}, drift {drift:.3e} of {scale:.3e}")
    assert drift <= 1e-12 * scale
    assert r.summary()["max_momentum_error"] <= 1e-12
    assert r.summary()["max_energy_error"] <= 1e-6


@given(scenes(), st.tuples(*[st.floats(-300.0, 300.0)] * 3))
def test_galilean_boost_changes_nothing(spec: Spec, boost: Tuple[float, float, float]) -> None:
    u = np.array(boost)
    pos, vel, radii, mats = spec
    a_scene = build(spec)
    b_scene = build((pos, [v + u for v in vel], radii, mats))
    dt = min(a_scene.auto_dt(), b_scene.auto_dt())
    a, b = run(a_scene, dt), run(b_scene, dt)
    same_scalars(a, b, a_scene)
    t = a.time[:, None, None]
    close(a.position, b.position - u * t, "position", scale=float(np.max(np.abs(a.position))))
    close(a.velocity, b.velocity - u, "velocity", scale=float(np.max(np.abs(a.velocity))))


@st.composite
def rotations(draw: st.DrawFn) -> np.ndarray:
    q = unit(draw(st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda v: np.linalg.norm(v) > 0.1)))
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@given(scenes(), rotations())
def test_rotation_changes_nothing(spec: Spec, rot: np.ndarray) -> None:
    pos, vel, radii, mats = spec
    a_scene = build(spec)
    b_scene = build(([rot @ p for p in pos], [rot @ v for v in vel], radii, mats))
    dt = a_scene.auto_dt()
    assert math.isclose(dt, b_scene.auto_dt(), rel_tol=1e-12)
    a, b = run(a_scene, dt), run(b_scene, dt)
    same_scalars(a, b, a_scene)
    close(a.position @ rot.T, b.position, "position")
    close(a.velocity @ rot.T, b.velocity, "velocity")


@given(scenes(), st.randoms(use_true_random=False))
def test_reordering_the_particles_changes_nothing(spec: Spec, rnd) -> None:  # type: ignore[no-untyped-def]
    pos, vel, radii, mats = spec
    perm = list(range(len(pos)))
    rnd.shuffle(perm)
    a_scene = build(spec)
    b_scene = build(tuple([x[k] for k in perm] for x in spec))  # type: ignore[arg-type]
    dt = a_scene.auto_dt()
    a, b = run(a_scene, dt), run(b_scene, dt)
    same_scalars(a, b, a_scene, perm)
    close(a.position[:, perm], b.position, "position")
    close(a.velocity[:, perm], b.velocity, "velocity")
    va = np.array(a.summary()["final_velocities"])[perm]
    close(va, np.array(b.summary()["final_velocities"]), "final_velocities")


def test_the_strategy_produces_collisions() -> None:
    """The properties above are only worth as much as the collisions in their scenes."""
    hits = []

    @given(scenes())
    def sample(spec: Spec) -> None:
        scene = build(spec)
        hits.append(had_contact(run(scene, scene.auto_dt())))

    sample()
    assert len(hits) >= 10 and sum(hits) >= 0.8 * len(hits), hits
