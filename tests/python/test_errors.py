"""Each error class is raised for its cause, names the field and the value, and sits in the
hierarchy ThermodemError > SceneError(ValueError), NumericalError(RuntimeError) > EosRangeError,
FileError(OSError); an interrupted run raises KeyboardInterrupt."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
import _thread
from pathlib import Path

import numpy as np
import pytest

import thermodem as td

STEEL = "steel-4340"


def particle_toml(**fields: str) -> str:
    base = {"position": "[0.0, 0.0, 0.0]", "radius": "0.01", "material": f"'{STEEL}'"}
    base.update(fields)
    return "[[particles]]\n" + "".join(f"{k} = {v}\n" for k, v in base.items())


def test_hierarchy() -> None:
    assert issubclass(td.SceneError, td.ThermodemError) and issubclass(td.SceneError, ValueError)
    assert issubclass(td.NumericalError, td.ThermodemError)
    assert issubclass(td.NumericalError, RuntimeError)
    assert issubclass(td.EosRangeError, td.NumericalError)
    assert issubclass(td.FileError, td.ThermodemError) and issubclass(td.FileError, OSError)
    assert not issubclass(td.SceneError, RuntimeError)
    assert not issubclass(td.NumericalError, ValueError)
    for cls in (td.ThermodemError, td.SceneError, td.NumericalError, td.EosRangeError, td.FileError):
        assert cls.__module__ == "thermodem" and getattr(td, cls.__name__) is cls


# -- bad radius ---------------------------------------------------------------------------------

BAD_RADII = [(-0.01, "-0.01"), (0.0, "0"), (math.nan, "NaN")]


@pytest.mark.parametrize("radius,shown", BAD_RADII)
def test_bad_radius_add_particle(radius: float, shown: str) -> None:
    s = td.Scene()
    with pytest.raises(td.SceneError) as e:
        s.add_particle((0, 0, 0), (0, 0, 0), radius, STEEL)
    assert isinstance(e.value, ValueError)
    assert e.value.field == "particles[0].radius" and e.value.value == shown
    assert f"particles[0].radius = {shown}" in str(e.value)
    assert len(s) == 0


@pytest.mark.parametrize("radius,shown", BAD_RADII)
def test_bad_radius_add_particles_is_atomic(radius: float, shown: str) -> None:
    s = td.Scene()
    s.add_particle((-1, 0, 0), (0, 0, 0), 0.01, STEEL)
    with pytest.raises(td.SceneError) as e:
        s.add_particles(np.array([[0, 0, 0], [1, 0, 0.0]]), radii=[0.01, radius], material=STEEL)
    assert e.value.field == "particles[2].radius" and e.value.value == shown
    assert len(s) == 1  # none of the batch was added


@pytest.mark.parametrize("radius,shown", [("-0.01", "-0.01"), ("0.0", "0"), ("nan", "NaN")])
def test_bad_radius_in_toml(radius: str, shown: str) -> None:
    with pytest.raises(td.SceneError, match=rf"particles\[0\]\.radius = {shown}"):
        td.Scene.from_toml_str(particle_toml(radius=radius))


# -- NaN velocity -------------------------------------------------------------------------------


def test_nan_velocity() -> None:
    s = td.Scene()
    with pytest.raises(td.SceneError) as e:
        s.add_particle((0, 0, 0), (0, math.nan, 0), 0.01, STEEL)
    assert e.value.field == "particles[0].velocity[1]" and e.value.value == "NaN"
    with pytest.raises(td.SceneError, match=r"particles\[0\]\.velocity\[0\] = NaN"):
        td.Scene.from_toml_str(particle_toml(velocity="[nan, 0.0, 0.0]"))
    with pytest.raises(td.SceneError, match=r"particles\[1\]\.velocity\[2\] = inf"):
        s.add_particles(
            np.zeros((2, 3)) + [[0, 0, 0], [1, 0, 0]],
            np.array([[0, 0, 0], [0, 0, np.inf]]),
            radii=0.01,
            material=STEEL,
        )


# -- dt <= 0 ------------------------------------------------------------------------------------


@pytest.mark.parametrize("dt,shown", [(0.0, "0"), (-1e-9, "-0.000000001"), (math.nan, "NaN")])
def test_bad_dt(dt: float, shown: str) -> None:
    scene = td.Scene.paper()
    with pytest.raises(td.SceneError) as e:
        td.simulate(scene, dt=dt)
    assert e.value.field == "dt" and e.value.value == shown
    assert "dt = " in str(e.value)
    with pytest.raises(td.SceneError, match="dt"):
        td.RunSettings(dt=dt)


def test_bad_dt_in_toml() -> None:
    with pytest.raises(td.SceneError, match=r"invalid dt = 0"):
        td.Scene.from_toml_str("[run]\ndt = 0.0\n" + particle_toml())
    with pytest.raises(td.SceneError, match=r"invalid dt = -1"):
        td.Scene.from_toml_str("[run]\ndt = -1.0\n")


def test_other_bad_settings_name_the_setting() -> None:
    with pytest.raises(td.SceneError, match="t_end"):
        td.RunSettings(t_end=-1.0)
    with pytest.raises(td.SceneError, match="record_every = 0"):
        td.RunSettings(record_every=0)
    with pytest.raises(td.SceneError, match='stepper = "euler".*rk4, verlet, yoshida4'):
        td.simulate(td.Scene.paper(), stepper="euler")
    with pytest.raises(TypeError, match="unknown run setting \"dtt\""):
        td.Scene.paper().run.replace(dtt=1e-9)


# -- unknown material ---------------------------------------------------------------------------


def test_unknown_material() -> None:
    with pytest.raises(td.SceneError) as e:
        td.Material.named("unobtainium")
    assert "unobtainium" in str(e.value) and "thermodem materials" in str(e.value)
    with pytest.raises(td.SceneError, match="nearest library names: titanium") as e:
        td.Material.named("titanum")
    assert e.value.field == "material" and e.value.value == "titanum"
    with pytest.raises(td.SceneError) as e:
        td.Scene().add_particle((0, 0, 0), (0, 0, 0), 0.01, "unobtainium")
    assert e.value.field == "particles[0].material" and e.value.value == '"unobtainium"'
    with pytest.raises(td.SceneError, match=r"particles\[0\]\.material = unobtainium"):
        td.Scene.from_toml_str(particle_toml(material="'unobtainium'"))


def test_bad_material_coefficient_is_named() -> None:
    with pytest.raises(td.SceneError, match='material "soft": density = -1'):
        td.Material(
            name="soft", density=-1.0, sound_speed=1000.0, gamma0=1.0, b=0.0, s1=1.2,
            specific_heat=500.0,
        )
    with pytest.raises(td.SceneError, match="sound_speed = NaN"):
        td.Material.named(STEEL).replace(sound_speed=math.nan)


# -- initial overlap ----------------------------------------------------------------------------


def test_initial_overlap() -> None:
    s = td.Scene()
    s.add_particle((0, 0, 0), (0, 0, 0), 0.01, STEEL)
    s.add_particle((0.019, 0, 0), (0, 0, 0), 0.01, STEEL)
    with pytest.raises(td.SceneError, match=r"initial overlap: particles 0 and 1 overlap by 1(\.\d+)?e-3 m"):
        td.simulate(s, t_end=1e-7)
    s.allow_initial_overlap = True  # pre-compressed start, 5 % of the diameter deep
    # With U = 0 that deep a start is below absolute zero (docs/MODEL.md §Initial state)
    with pytest.raises(td.SceneError, match="particle [01] starts compressed") as e:
        td.simulate(s, t_end=1e-7)
    assert e.value.field == "scene.initial_state"
    s.set_initial_state("isentrope")  # on the isentrope it runs and pushes apart
    r = td.simulate(s, t_end=2e-6)
    assert r.velocity[-1, 1, 0] > 0 > r.velocity[-1, 0, 0]


def test_initial_overlap_with_a_wall() -> None:
    s = td.Scene()
    s.add_particle((0, 0, 0.0099), (0, 0, 0), 0.01, STEEL)
    s.add_wall((0, 0, 0), (0, 0, 1))
    with pytest.raises(td.SceneError, match="particle 0 and wall 0 overlap"):
        td.simulate(s, t_end=1e-7)


# -- malformed TOML -----------------------------------------------------------------------------


def test_malformed_toml(tmp_path: Path) -> None:
    with pytest.raises(td.SceneError, match="TOML parse error at line 1"):
        td.Scene.from_toml_str("[[particles]\nradius = 1.0\n")
    f = tmp_path / "broken.toml"
    f.write_text("[run]\nt_end = \n")
    with pytest.raises(td.SceneError) as e:
        td.Scene.from_toml(f)
    assert str(f) in str(e.value) and "line 2" in str(e.value)


def test_unknown_key_and_wrong_type_name_the_key() -> None:
    with pytest.raises(td.SceneError, match="unknown field `colour`"):
        td.Scene.from_toml_str(particle_toml(colour="1"))
    with pytest.raises(td.SceneError, match="unknown field `dtt`"):
        td.Scene.from_toml_str("[run]\ndtt = 1e-9\n")
    with pytest.raises(td.SceneError) as e:
        td.Scene.from_toml_str(particle_toml(radius="'2 cm'"))
    assert "radius = '2 cm'" in str(e.value) and "expected f64" in str(e.value)


# -- EOS range and numerical failure ------------------------------------------------------------


def head_on(speed: float, material: "str | td.Material" = STEEL, r: float = 0.02) -> td.Scene:
    s = td.Scene()
    s.add_particle((-r - 5e-4, 0, 0), (speed, 0, 0), r, material)
    s.add_particle((r + 5e-4, 0, 0), (-speed, 0, 0), r, material)
    return s


def test_eos_range_error() -> None:
    steel = td.Material.named(STEEL)
    with pytest.raises(td.EosRangeError) as e:
        td.simulate(head_on(10_000.0), t_end=2e-6, dt=None)
    err = e.value
    assert isinstance(err, td.NumericalError) and isinstance(err, RuntimeError)
    assert err.particle in (0, 1) and 0 < err.time < 2e-6
    assert err.density > steel.density * (1 + steel.mu_max)
    assert "past the EOS's physical range" in str(err) and STEEL in str(err)


def test_numerical_error_for_a_step_past_stability() -> None:
    with pytest.raises(td.NumericalError) as e:
        td.simulate(td.Scene.paper(), stepper="verlet", dt=1e-7)
    assert not isinstance(e.value, td.EosRangeError)
    assert isinstance(e.value, RuntimeError)
    assert "relative energy error" in str(e.value) and "reduce dt" in str(e.value)
    assert 10e-6 <= e.value.time <= 25e-6
    # The same step is accepted when the energy check is off (the error is the check's).
    r = td.simulate(td.Scene.paper(), stepper="verlet", dt=1e-7, energy_tolerance=None)
    assert r.summary()["max_energy_error"] > 1e-3


# -- files --------------------------------------------------------------------------------------


def test_missing_scene_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    with pytest.raises(td.FileError) as e:
        td.Scene.from_toml(missing)
    assert isinstance(e.value, OSError) and e.value.filename == str(missing)
    assert str(missing) in str(e.value)


def test_unwritable_outputs(tmp_path: Path) -> None:
    with pytest.raises(td.FileError):
        td.Scene.paper().to_toml(tmp_path / "no" / "such" / "dir.toml")
    with pytest.raises(td.FileError, match="does not exist"):
        td.simulate(td.Scene.paper(), t_end=1e-8, log=tmp_path / "no" / "run.npz")
    with pytest.raises(td.SceneError) as e:
        td.simulate(td.Scene.paper(), t_end=1e-8, log=tmp_path / "run.csv")
    assert e.value.field == "log" and ".npz" in str(e.value)


# -- interruption -------------------------------------------------------------------------------

LONG = dict(t_end=1.0, record_every=10**9)  # 10⁹ steps: minutes, unless interrupted


def test_ctrl_c_in_process_raises_keyboard_interrupt() -> None:
    timer = threading.Timer(0.3, _thread.interrupt_main)
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        td.simulate(td.Scene.paper(), **LONG)
    elapsed = time.perf_counter() - t0
    timer.join()
    assert elapsed < 0.3 + 1.0, f"stopped {elapsed - 0.3:.3f} s after Ctrl-C"


def test_sigint_stops_a_real_process_promptly() -> None:
    code = textwrap.dedent(
        """
        import sys, thermodem as td
        print("started", flush=True)
        td.simulate(td.Scene.paper(), t_end=1.0, record_every=10**9)
        print("finished", flush=True)
        """
    )
    p = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert p.stdout is not None and p.stdout.readline().strip() == "started"
    time.sleep(0.5)  # well inside the run
    t0 = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    elapsed = time.perf_counter() - t0
    assert p.returncode != 0 and "finished" not in out
    assert "KeyboardInterrupt" in err
    assert elapsed < 2.0, f"took {elapsed:.2f} s to stop"


def test_exception_from_progress_callback_stops_the_run() -> None:
    calls = []

    def progress(done: int, total: int) -> None:
        calls.append(done)
        if len(calls) == 3:
            raise ZeroDivisionError("from the callback")

    with pytest.raises(ZeroDivisionError, match="from the callback"):
        td.simulate(td.Scene.paper(), progress=progress, **LONG)
    assert calls[0] == 0 and calls[2] > calls[1] > 0
