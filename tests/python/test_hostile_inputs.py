"""Bounds on what a user can ask for, input that must be refused, and messages (issue 17,
classes 6-14): one regression test per class, each a failure of the probe's."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import thermodem as td

from conftest import cli

STEEL = td.Material.named("steel-4340")


def paper_at(x0: float) -> td.Scene:
    s = td.Scene()
    for x, v in [(-0.0225, 250.0), (0.0225, -250.0)]:
        s.add_particle([x0 + x, 0.0, 0.0], [v, 0.0, 0.0], 0.02, STEEL)
    return s


def python(code: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout)


# 6. A tolerance f64 cannot deliver is refused; adaptive runs have a step budget.
def test_class6_rtol_floor_and_step_budget() -> None:
    for rtol in (1e-30, 1e-15):
        with pytest.raises(td.SceneError, match="rtol") as e:
            td.simulate(td.Scene.paper(), stepper="dopri5", rtol=rtol)
        assert e.value.field == "rtol"
    td.simulate(td.Scene.paper(), stepper="dopri5", rtol=1e-13, t_end=1e-6)  # the floor's side
    with pytest.raises(td.NumericalError, match="max_steps = 10") as e:
        td.simulate(td.Scene.paper(), stepper="dopri5", rtol=1e-9, max_steps=10)
    assert e.value.quantity == "max_steps"
    # The progress total of an event-driven run is re-estimated, never below the steps done.
    seen = []
    run = td.simulate(td.Scene.paper(), stepper="dop853", rtol=1e-12,
                      progress=lambda d, t: seen.append((d, t)))
    assert all(d <= t for d, t in seen), seen
    assert seen[-1] == (run.summary()["steps"],) * 2


# 7. A pile of coincident particles is an overlap error found in O(N log N), with no pair list
# (the lists of 10^5 coincident particles took 3.3 GB and aborted the process).
def test_class7_coincident_particles_are_an_overlap_error_not_an_abort() -> None:
    p = python("""
        import resource, numpy as np, thermodem as td
        resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))
        s = td.Scene()
        n = 100_000
        s.add_particles(np.zeros((n, 3)), radii=0.01, material="steel-4340")
        try:
            td.simulate(s, t_end=1e-8, dt=1e-9)
        except td.SceneError as e:
            print("SceneError:", e)
    """, timeout=300)
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])
    assert "SceneError: initial overlap: particles" in p.stdout, p.stdout


# 8. Thread and worker counts past any use are refused, saying why.
def test_class8_threads_and_workers_are_bounded() -> None:
    with pytest.raises(td.SceneError, match="at most 256") as e:
        td.RunSettings(threads=1000)
    assert e.value.field == "threads"
    td.RunSettings(threads=256)
    p = python("""
        import thermodem as td
        def point(velocity):
            return td.Scene.paper()
        try:
            td.sweep(point, {"velocity": [1.0]}, workers=200)
        except td.SceneError as e:
            print("SceneError:", e)
    """, timeout=120)
    assert "SceneError: invalid workers = 200" in p.stdout, (p.stdout, p.stderr[-2000:])


# 9. Coordinates too far from the origin to resolve a contact are refused.
def test_class9_far_from_the_origin_is_refused() -> None:
    for x0 in (1e9, 1e12):
        with pytest.raises(td.SceneError, match="far from the origin") as e:
            td.simulate(paper_at(x0))
        assert e.value.field == "particles[0].position"
    for events in (False, True):
        with pytest.raises(td.SceneError, match="far from the origin"):
            td.simulate(paper_at(1e9), events=events)
    near = td.simulate(paper_at(1e3), t_end=15e-6).summary()
    ref = td.simulate(paper_at(0.0), t_end=15e-6).summary()
    assert near["peak_pressure"] == pytest.approx(ref["peak_pressure"], rel=1e-6)


# 10. A heat capacity too small to resolve a temperature stops the run, never NaN or T < 0.
@pytest.mark.parametrize("cp", [1e-6, 1e-9])
def test_class10_tiny_specific_heat_never_gives_nan(cp: float) -> None:
    s = td.Scene.paper()
    soft = STEEL.replace(name="tiny-cp", specific_heat=cp)
    t = td.Scene()
    for k in range(2):
        t.add_particle(s.positions[k], s.velocities[k], 0.02, soft)
    try:
        run = td.simulate(t)  # RK4 at the automatic step: 928 NaN entropies before the guard
    except td.NumericalError as e:
        assert "heat capacity" in str(e) and e.quantity == "temperature"
        return
    assert np.isfinite(run.entropy).all() and (run.temperature > 0).all()


# 11. TOML vectors of other than 3 numbers, duplicate material names and inline materials
# that would shadow a library one are refused by name.
BASE = """
[[particles]]
position = [0.0, 0.0, 0.0]
radius = 0.01
material = "steel-4340"
"""

INLINE = """
[[materials]]
name = "{name}"
density = 7810.0
sound_speed = 4578.0
gamma0 = 1.67
b = 0.43
s1 = 1.33
specific_heat = {cp}
"""


def test_class11_toml_vectors_and_material_names() -> None:
    for bad in ("position = [0.0, 0.0, 0.0, 1.0]", "position = [0.0, 0.0, 0.0, 'x']",
                "position = [0.0, 0.0]"):
        with pytest.raises(td.SceneError, match="position"):
            td.Scene.from_toml_str(BASE.replace("position = [0.0, 0.0, 0.0]", bad))
    wall = BASE + "[[walls]]\npoint = [0.0, 0.0, -1.0]\nnormal = [0.0, 0.0, 1.0, 5.0]\n"
    with pytest.raises(td.SceneError, match="normal"):
        td.Scene.from_toml_str(wall)
    two = INLINE.format(name="mine", cp=448.0) + INLINE.format(name="mine", cp=500.0)
    with pytest.raises(td.SceneError, match=r"materials\[1\].name"):
        td.Scene.from_toml_str(two + BASE.replace('"steel-4340"', '"mine"'))
    shadow = INLINE.format(name="steel-4340", cp=1.0)
    with pytest.raises(td.SceneError, match="library material"):
        td.Scene.from_toml_str(shadow + BASE)


# 12. --log-channels without an .mcap log is a one-line error; a str is one channel list.
def test_class12_log_channels(tmp_path: Path, examples: Path) -> None:
    p = cli("run", str(examples / "paper.toml"), "--log-channels", "energy", "--t-end", "1e-7")
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    assert p.stderr.startswith("thermodem: error: --log-channels"), p.stderr
    log = tmp_path / "run.mcap"
    td.simulate(td.Scene.paper(), t_end=1e-7, log=log, log_channels="energy")
    topics = {c["topic"] for c in td.log.inspect(log)["channels"]}
    assert topics and all("energy" in t for t in topics), topics


# 13. Messages name the real cause, echo values in short form and say what a file is.
def test_class13_messages(tmp_path: Path, examples: Path) -> None:
    s = td.Scene()
    s.add_particle([0.0, 0.0, 0.0], [1e200, 0.0, 0.0], 0.02, STEEL)
    s.add_particle([1.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.02, STEEL)
    with pytest.raises(td.SceneError) as e:
        td.simulate(s, dt=None)
    assert e.value.field == "particles[0].velocity" and "dt = 0" not in str(e.value), e.value
    with pytest.raises(td.SceneError) as e:
        td.Scene().add_particle([0, 0, 0], [0, 0, 0], 1e300, STEEL)
    assert "1e300" in str(e.value) and len(str(e.value)) < 400, str(e.value)
    with pytest.raises(td.SceneError) as e:
        td.simulate(td.Scene.paper(), stepper="x" * 10**6)
    assert len(str(e.value)) < 1000
    with pytest.raises(td.SceneError) as e:
        td.load_run(examples / "paper.toml")
    assert "not a thermodem run file" in str(e.value) and "pickle" not in str(e.value)
    log = tmp_path / "run.mcap"
    run = td.simulate(td.Scene.paper(), t_end=1e-7, log=log)
    log.write_bytes(log.read_bytes() + b"x")
    with pytest.raises(td.FileError) as e:
        run.metadata
    assert e.value.errno is None and "Errno 0" not in str(e.value), str(e.value)


# 14. `paper` marks requirements that do not hold and fails; `run` summarises large scenes.
def test_class14_paper_requirements_and_large_run_output(tmp_path: Path) -> None:
    p = cli("paper", "--stepper", "yoshida4", "--dt", "2e-9")
    assert p.returncode == 1, (p.stdout, p.stderr)
    assert "✗" in p.stdout and "max ΔE/E during run" in p.stderr
    scene = tmp_path / "gas.toml"
    s = td.Scene()
    for k in range(300):
        s.add_particle([0.1 * k, 0.0, 0.0], [1.0, 0.0, 0.0], 0.01, STEEL)
    s.to_toml(scene)
    p = cli("run", str(scene), "--t-end", "1e-8", "--dt", "1e-9")
    assert p.returncode == 0, p.stderr
    assert len(p.stdout.splitlines()) < 40 and "--json prints all" in p.stdout, p.stdout
    p = cli("run", str(scene), "--t-end", "1e-8", "--dt", "1e-9", "--json")
    import json
    assert len(json.loads(p.stdout)["final_velocities"]) == 300
    assert math.isfinite(json.loads(p.stdout)["final_energy"])
