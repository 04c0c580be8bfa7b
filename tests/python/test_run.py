"""`simulate` and its `Run`: recorded frames, arrays, summary, keywords, run files, progress,
and the GIL released while stepping."""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import thermodem as td

SUMMARY_KEYS = {
    "contact_start", "contact_duration", "peak_pressure", "peak_density", "max_temperature",
    "max_temperature_rise", "final_velocities", "max_energy_error", "steps", "wall_time",
}


@pytest.fixture(scope="module")
def short_run() -> td.Run:
    # 12 μs: into the contact, with a record interval that does not divide the step count
    return td.simulate(td.Scene.paper(), t_end=12e-6, record_every=7)


def test_frames_are_every_kth_step_plus_first_and_last(short_run: td.Run) -> None:
    steps = 12_000
    expect = list(range(0, steps + 1, 7)) + [steps]
    assert short_run.step.tolist() == expect
    np.testing.assert_allclose(short_run.time, np.array(expect) * 1e-9, rtol=1e-12, atol=0)
    r = td.simulate(td.Scene.paper(), t_end=1e-6, record_every=10**9)
    assert r.step.tolist() == [0, 1000] and r.n_frames == 2


def test_arrays_are_numpy_with_the_documented_shapes(short_run: td.Run) -> None:
    T, N = short_run.n_frames, 2
    shapes = {
        "time": (T,), "step": (T,), "position": (T, N, 3), "velocity": (T, N, 3),
        "density": (T, N), "pressure": (T, N), "internal_energy": (T, N), "temperature": (T, N),
        "kinetic_energy": (T,), "internal_energy_total": (T,), "total_energy": (T,),
    }
    for name, shape in shapes.items():
        a = getattr(short_run, name)
        assert isinstance(a, np.ndarray) and a.shape == shape, name
        assert a.dtype == (np.int64 if name == "step" else np.float64), name
        assert a.flags["C_CONTIGUOUS"], name
    # the recorded state is the state: positions follow from velocities before contact
    pre = short_run.time < 10e-6
    x = -0.0225 + 250.0 * short_run.time[pre]
    # (10⁴ additions of v dt: round-off up to ~1e4 · eps · |x| ≈ 5e-14 m)
    np.testing.assert_allclose(short_run.position[pre, 0, 0], x, rtol=0, atol=1e-13)
    np.testing.assert_allclose(short_run.internal_energy.sum(axis=1),
                               short_run.internal_energy_total, rtol=1e-12, atol=1e-12)


def test_summary(short_run: td.Run) -> None:
    s = short_run.summary()
    assert SUMMARY_KEYS <= set(s)
    assert s["steps"] == 12_000 and s["stepper"] == "rk4" and s["dt"] == 1e-9
    assert s["contact_start"] == pytest.approx(10e-6, abs=1e-9)
    assert s["contact_end"] is None and s["contact_duration"] is None  # still in contact
    assert len(s["final_velocities"]) == 2 and len(s["final_velocities"][0]) == 3
    assert s["final_velocities"][1] == short_run.velocity[-1, 1].tolist()
    assert s["wall_time"] > 0
    json.dumps(s, allow_nan=False)  # plain JSON types
    s["steps"] = -1
    s["final_velocities"][0][0] = 0.0
    assert short_run.summary()["steps"] == 12_000  # a fresh copy each time
    assert short_run.summary()["final_velocities"][0][0] != 0.0


def test_keywords_override_the_scene_settings() -> None:
    scene = td.Scene.paper()
    scene.run = scene.run.replace(t_end=2e-6, record_every=100)
    r = td.simulate(scene)
    assert r.settings == scene.run and r.summary()["steps"] == 2000 and r.n_frames == 21
    r = td.simulate(scene, dt=2e-9, stepper="verlet", record_every=500)
    assert r.summary()["steps"] == 1000 and r.summary()["stepper"] == "verlet"
    assert r.settings == scene.run.replace(dt=2e-9, stepper="verlet", record_every=500)
    base = td.RunSettings(stepper="yoshida4", dt=1e-9, t_end=1e-6)
    r = td.simulate(scene, settings=base, t_end=5e-7)
    assert r.summary()["stepper"] == "yoshida4" and r.summary()["steps"] == 500
    assert scene.run.t_end == 2e-6  # the scene is not changed
    assert repr(td.SCENE) == "SCENE"


def test_run_keeps_its_own_copy_of_the_scene() -> None:
    scene = td.Scene.paper()
    r = td.simulate(scene, t_end=1e-7)
    scene.add_particle((1, 0, 0), (0, 0, 0), 0.01, "steel-4340")
    assert len(r.scene) == 2 and r.scene == td.Scene.paper()


def test_log_npz_round_trip(tmp_path: Path) -> None:
    f = tmp_path / "paper.npz"
    r = td.simulate(td.Scene.paper(), log=f)
    back = td.load_run(f)
    assert back == r
    for name in td._run.ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name))
    assert back.summary() == r.summary()
    assert back.scene == r.scene and back.settings == r.settings
    with pytest.raises(td.SceneError, match="not a thermodem run file"):
        (tmp_path / "junk.npz").write_bytes(b"not a zip")
        td.load_run(tmp_path / "junk.npz")
    with pytest.raises(td.FileError):
        td.load_run(tmp_path / "missing.npz")


def test_progress_callback_sees_monotone_steps() -> None:
    calls = []
    r = td.simulate(td.Scene.paper(), t_end=2e-3, record_every=10**9,
                    progress=lambda done, total: calls.append((done, total)))
    steps = r.summary()["steps"]
    assert calls[0] == (0, steps) and calls[-1] == (steps, steps)
    assert len(calls) >= 3  # a 2-million-step run takes longer than one 50 ms interval
    done = [c[0] for c in calls]
    assert done == sorted(done)
    # Reports are steps taken, not polls (the engine polls once per batch of steps): 50 ms
    # into a run of 0.2-microsecond steps is ~10^5 steps; fewer than 1000 would mean a report
    # counted something else.
    assert all(d >= 1000 for d in done[1:-1]), done


def test_progress_bar_with_tqdm(capsys: pytest.CaptureFixture) -> None:
    pytest.importorskip("tqdm")
    td.simulate(td.Scene.paper(), t_end=1e-6, progress=True)
    err = capsys.readouterr().err
    assert "100%" in err and "1000/1000" in err


def test_progress_bar_without_tqdm(capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "tqdm", None)
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)
    td.simulate(td.Scene.paper(), t_end=1e-6, progress=True)
    err = capsys.readouterr().err
    assert "100.0%" in err and "1000/1000 steps" in err


def test_the_gil_is_released_while_stepping() -> None:
    count = 0
    stop = threading.Event()
    started = threading.Event()

    def spin() -> None:
        nonlocal count
        started.set()
        while not stop.is_set():
            count += 1

    th = threading.Thread(target=spin)
    th.start()
    started.wait()
    time.sleep(0.05)
    c0 = count
    t0 = time.perf_counter()
    td.simulate(td.Scene.paper(), t_end=1e-3, record_every=10**9)  # a million steps
    elapsed = time.perf_counter() - t0
    c1 = count
    stop.set()
    th.join()
    # With the GIL held for the whole call the other thread would not run at all.
    assert elapsed > 0.05 and c1 - c0 > 1000, (elapsed, c1 - c0)
