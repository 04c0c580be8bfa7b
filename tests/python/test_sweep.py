"""`td.sweep` and `thermodem sweep`: parameter sweeps on dask.distributed.

The same small sweep (the paper's example at dt = 10 ns, 6 points) runs on a real two-worker
LocalCluster (worker processes), on a separately started `dask scheduler` + `dask worker` pair on
127.0.0.1, and on the embedded default cluster; the tables must be identical (but wall_time)
and equal to plain `td.simulate` runs. Plus restart, failing points, per-run logs, the CLI, and
the parameter and scene-path parsing.
"""

from __future__ import annotations

import json
import logging
import math
import os
import pickle
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Iterator, List

import numpy as np
import pytest

pd = pytest.importorskip("pandas")
distributed = pytest.importorskip("distributed")

import thermodem as td  # noqa: E402
from thermodem.sweep import ScenePaths, points_of, read_log_parameters  # noqa: E402
from thermodem._sweep_cli import parse_vary  # noqa: E402

from conftest import EXAMPLES, ROOT, cli  # noqa: E402

DT = 1e-8  # s: 2500 RK4 steps for the paper's 25 μs, ~1 ms a run
VX = "particles.0.velocity.x"
R1 = "particles.1.radius"
PARAMS = {VX: [150.0, 250.0, 400.0], R1: [0.02, 0.018]}
VOLATILE = ["wall_time"]  # the only column that differs between two runs of the same point


def same_table(a: "pd.DataFrame", b: "pd.DataFrame", ignore: List[str] = VOLATILE) -> None:
    pd.testing.assert_frame_equal(a.drop(columns=ignore), b.drop(columns=ignore))


def paper_at(velocity: float) -> td.Scene:
    """The paper's example with the spheres at ±velocity [m/s]."""
    base = td.Scene.paper()
    scene = td.Scene()
    for x, sign in zip(base.positions, (1.0, -1.0)):
        scene.add_particle(position=x, velocity=(sign * velocity, 0, 0), radius=0.02,
                           material="steel-4340")
    scene.run = base.run
    return scene


def broken(velocity: float) -> td.Scene:
    raise RuntimeError(f"broken scene_fn called with velocity = {velocity}")


@pytest.fixture(scope="module")
def two_workers() -> Iterator["distributed.Client"]:
    """A real LocalCluster: two single-threaded worker processes on 127.0.0.1."""
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR,
    )
    client = distributed.Client(cluster, set_as_default=False)
    try:
        client.wait_for_workers(2, timeout=60)
        yield client
    finally:
        client.close()
        cluster.close()


@pytest.fixture(scope="module")
def local_table(two_workers: "distributed.Client") -> "pd.DataFrame":
    with distributed.get_task_stream(client=two_workers) as ts:
        table = td.sweep(td.Scene.paper(), PARAMS, client=two_workers, dt=DT, progress=False)
    table.attrs["workers_used"] = len({t["worker"] for t in ts.data})
    return table


# --------------------------------------------------------------------------------------------
# Clusters


def test_two_worker_local_cluster_gives_the_runs_of_simulate(local_table: "pd.DataFrame") -> None:
    t = local_table
    assert list(t.columns[:5]) == ["point", VX, R1, "status", "error"]
    assert list(t["point"]) == list(range(6))
    # The cartesian product, the last parameter varying fastest.
    assert list(zip(t[VX], t[R1])) == [(v, r) for v in PARAMS[VX] for r in PARAMS[R1]]
    assert (t["status"] == "ok").all() and t["error"].isna().all()
    assert not t["cached"].any()
    assert t.attrs["workers_used"] == 2
    base = td.Scene.paper()
    for row in t.to_dict("records"):
        scene = ScenePaths(base)(**{VX: row[VX], R1: row[R1]})
        assert scene.velocities[0, 0] == row[VX] and scene.radii[1] == row[R1]
        s = td.simulate(scene, dt=DT).summary()
        for key in ("peak_pressure", "max_temperature_rise", "contact_duration", "steps"):
            assert row[key] == s[key], key
        assert row["final_velocities"] == s["final_velocities"]
    # Faster and smaller sphere: more pressure; the paper's own point is the paper's figure.
    paper = t[(t[VX] == 250.0) & (t[R1] == 0.02)].iloc[0]
    assert paper["peak_pressure"] == pytest.approx(9.82e9, rel=2e-3)
    assert paper["contact_duration"] == pytest.approx(4.41e-6, rel=1e-2)


@pytest.fixture
def dask_pair(tmp_path: Path) -> Iterator[str]:
    """A `dask scheduler` and a `dask worker` process on 127.0.0.1 (ports chosen by the OS),
    stopped afterwards. Yields the scheduler's address."""
    dask = Path(sys.executable).parent / "dask"
    assert dask.exists(), "the `dask` command is not installed next to the interpreter"
    sched_file = tmp_path / "scheduler.json"
    logs = [open(tmp_path / f"{n}.log", "w") for n in ("scheduler", "worker")]
    procs: List[subprocess.Popen] = []
    try:
        procs.append(subprocess.Popen(
            [str(dask), "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(sched_file),
             "--idle-timeout", "300"],
            stdout=logs[0], stderr=subprocess.STDOUT, cwd=tmp_path,
        ))
        deadline = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert procs[0].poll() is None, (tmp_path / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "the dask scheduler did not start in 60 s"
            time.sleep(0.1)
        time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen(
            [str(dask), "worker", address, "--nthreads", "2", "--no-nanny", "--host", "127.0.0.1",
             "--dashboard-address", "127.0.0.1:0", "--death-timeout", "60",
             "--local-directory", str(tmp_path / "worker")],
            stdout=logs[1], stderr=subprocess.STDOUT, cwd=tmp_path,
        ))
        with distributed.Client(address, timeout=30, set_as_default=False) as c:
            c.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for p in reversed(procs):  # the worker first, then the scheduler, each in turn
            p.terminate()
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=15)
        for f in logs:
            f.close()
    assert all(p.returncode is not None for p in procs)


def test_separate_scheduler_and_worker_give_the_identical_table(
    dask_pair: str, local_table: "pd.DataFrame", tmp_path: Path
) -> None:
    # The sweep runs in its own process, bounded in time, as a user's script would.
    script = textwrap.dedent(f"""
        import thermodem as td
        t = td.sweep(td.Scene.paper(), {PARAMS!r}, client={dask_pair!r}, dt={DT!r},
                     progress=False)
        t.to_pickle({str(tmp_path / "remote.pkl")!r})
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    remote = pd.read_pickle(tmp_path / "remote.pkl")
    same_table(remote, local_table)
    # The points ran on the separate worker (6 here, plus none of anything else).
    with distributed.Client(dask_pair, timeout=30, set_as_default=False) as c:
        executed = c.run(lambda dask_worker: dask_worker.state.executed_count)
    assert sum(executed.values()) == 6
    # The command line on the same cluster.
    r = cli("sweep", str(EXAMPLES / "paper.toml"), "--vary", f"{VX}=150,250,400",
            "--vary", f"{R1}=0.02,0.018", "--dt", str(DT), "--scheduler", dask_pair,
            "--csv", str(tmp_path / "cli.csv"), timeout=120)
    assert r.returncode == 0, r.stderr
    from_cli = pd.read_csv(tmp_path / "cli.csv")
    assert list(from_cli["peak_pressure"]) == pytest.approx(list(local_table["peak_pressure"]), rel=1e-12)


def test_embedded_default_cluster_gives_the_identical_table(local_table: "pd.DataFrame") -> None:
    table = td.sweep(td.Scene.paper(), PARAMS, dt=DT, progress=False)  # client=None
    same_table(table, local_table)


# --------------------------------------------------------------------------------------------
# Failing points, restart, logs


def test_a_failing_point_is_recorded_and_the_others_run(two_workers: "distributed.Client") -> None:
    points = [
        {VX: 250.0, "particles.0.radius": 0.02, "run.energy_tolerance": 1e-3},
        {VX: 250.0, "particles.0.radius": -1.0, "run.energy_tolerance": 1e-3},  # bad value
        {VX: 250.0, "particles.0.radius": 0.02, "run.energy_tolerance": 1e-14},  # unstable
        {VX: 300.0, "particles.0.radius": 0.02, "run.energy_tolerance": 1e-3},
    ]
    t = td.sweep(td.Scene.paper(), points, client=two_workers, dt=DT, progress=False)
    assert list(t["status"]) == ["ok", "error", "error", "ok"]
    assert list(t["error_type"].fillna("")) == ["", "SceneError", "NumericalError", ""]
    assert "particles[0].radius" in t["error"][1] and "-1" in t["error"][1]
    assert "energy" in t["error"][2]
    assert math.isnan(t["peak_pressure"][1]) and math.isnan(t["peak_pressure"][2])
    assert t["peak_pressure"][3] > t["peak_pressure"][0] > 0
    assert t["steps"].dtype == "Int64" and t["steps"][0] == 2500
    # In one dask task (a batch of all four points) the failures stay the points' own.
    same_table(td.sweep(td.Scene.paper(), points, client=two_workers, dt=DT, batch_size=4,
                        progress=False), t)


def test_batches_of_points_give_the_same_table(two_workers: "distributed.Client") -> None:
    from thermodem.sweep import auto_batch_size

    params = {"velocity": list(np.linspace(100.0, 1000.0, 7))}
    one = td.sweep(paper_at, params, client=two_workers, dt=DT, batch_size=1, progress=False)
    for n in (2, 3, 7):
        same_table(td.sweep(paper_at, params, client=two_workers, dt=DT, batch_size=n,
                            progress=False), one)
    assert [auto_batch_size(n, 2) for n in (1, 15, 16, 200, 10**5)] == [1, 1, 1, 12, 16]
    with pytest.raises(td.SceneError, match="batch_size"):
        td.sweep(paper_at, params, batch_size=0)


def test_scene_fn_errors_and_wrong_return_types_are_recorded(two_workers: "distributed.Client") -> None:
    t = td.sweep(broken, {"velocity": [1.0, 2.0]}, client=two_workers, progress=False)
    assert list(t["error_type"]) == ["RuntimeError"] * 2
    assert t["error"][1] == "broken scene_fn called with velocity = 2.0"
    t = td.sweep(lambda velocity: velocity, {"velocity": [1.0]}, client=two_workers,
                 progress=False)
    assert t["error_type"][0] == "TypeError" and "returned a float" in t["error"][0]


def test_restart_skips_points_whose_result_file_exists(two_workers: "distributed.Client",
                                                       tmp_path: Path) -> None:
    params = {"velocity": [100.0, 200.0, 300.0, 400.0]}
    first = td.sweep(paper_at, params, client=two_workers, out=tmp_path, dt=DT, progress=False)
    files = sorted(tmp_path.glob("point-*.json"))
    assert len(files) == 4 and list(first["file"].map(lambda f: Path(f).exists())) == [True] * 4
    rec = json.loads(Path(first["file"][2]).read_text())
    assert rec["parameters"] == {"velocity": 300.0} and rec["status"] == "ok"
    assert rec["summary"]["peak_pressure"] == first["peak_pressure"][2]
    Path(first["file"][1]).unlink()
    # A scene_fn that fails everywhere: only the point without a result file runs again.
    again = td.sweep(broken, params, client=two_workers, out=tmp_path, dt=DT, progress=False)
    assert list(again["cached"]) == [True, False, True, True]
    assert list(again["status"]) == ["ok", "error", "ok", "ok"]
    cached = again["cached"].to_numpy()
    same_table(again[cached].drop(columns=["cached"]), first[cached].drop(columns=["cached"]), [])
    # The failure is a result too: skipped on the next restart, re-run with retry_failed.
    assert td.sweep(paper_at, params, client=two_workers, out=tmp_path, dt=DT,
                    progress=False)["status"][1] == "error"
    fixed = td.sweep(paper_at, params, client=two_workers, out=tmp_path, dt=DT,
                     retry_failed=True, progress=False)
    assert list(fixed["cached"]) == [True, False, True, True]
    same_table(fixed.drop(columns=["cached"]), first.drop(columns=["cached"]))
    # Other simulate keywords are other points: nothing is reused.
    other = td.sweep(paper_at, params, client=two_workers, out=tmp_path, dt=2 * DT, progress=False)
    assert not other["cached"].any() and len(list(tmp_path.glob("point-*.json"))) == 8


def test_per_run_mcap_logs_carry_the_parameters(two_workers: "distributed.Client",
                                                tmp_path: Path) -> None:
    from mcap.reader import make_reader

    points = [{VX: 200.0, "run.energy_tolerance": 1e-3}, {VX: 300.0, "run.energy_tolerance": 1e-3},
              {VX: 300.0, "run.energy_tolerance": 1e-14}]  # the last one stops on its energy error
    t = td.sweep(td.Scene.paper(), points, client=two_workers, out=tmp_path, log=True, dt=DT,
                 progress=False)
    assert list(t["status"]) == ["ok", "ok", "error"]
    for p, row in zip(points, t.to_dict("records")):
        path = tmp_path / row["log"]
        assert path.suffix == ".mcap" and path.is_file()
        meta = read_log_parameters(path)
        assert meta["parameters"] == p and meta["simulate"] == {"dt": DT}
        assert meta["key"] == Path(row["file"]).stem[len("point-"):]
        # The official reader sees every record, the parameters among the metadata.
        with open(path, "rb") as f:
            reader = make_reader(f)
            records = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            topics = {ch.topic for _, ch, _ in reader.iter_messages()}
        assert json.loads(records["sweep"]["parameters"]) == p
        assert {"run", "sweep"} <= set(records) and topics == {"/particles", "/energy", "/scene"}
        run = td.read_mcap(path)
        assert run.metadata["sweep"]["parameters"] == p
        if row["status"] == "ok":
            assert "summary" in records and run.summary()["peak_pressure"] == row["peak_pressure"]
            # The copy with the `sweep` record reads back as the engine's own log of the run.
            direct = tmp_path / f"direct-{row['point']}.mcap"
            td.simulate(ScenePaths(td.Scene.paper())(**p), dt=DT, settings=run.settings,
                        log=direct)
            assert run == td.read_mcap(direct)
        else:
            assert "error" in records and run.error is not None and run.n_frames > 1
    assert not list(tmp_path.glob(".*partial*"))  # no temporary file left
    # A result without its log is re-run when logs are asked for.
    (tmp_path / t["log"][0]).unlink()
    again = td.sweep(td.Scene.paper(), points, client=two_workers, out=tmp_path, log=True,
                     dt=DT, progress=False)
    assert list(again["cached"]) == [False, True, True] and (tmp_path / t["log"][0]).is_file()


def test_log_channels_select_what_each_mcap_log_holds(two_workers: "distributed.Client",
                                                      tmp_path: Path) -> None:
    from mcap.reader import make_reader

    t = td.sweep(td.Scene.paper(), {VX: [200.0]}, client=two_workers, out=tmp_path, log=True,
                 log_channels=["energy"], dt=DT, progress=False)
    with open(tmp_path / t["log"][0], "rb") as f:
        assert {ch.topic for _, ch, _ in make_reader(f).iter_messages()} == {"/energy"}
    assert read_log_parameters(tmp_path / t["log"][0])["simulate"] == {
        "dt": DT, "log_channels": ["energy"]
    }


def test_per_run_npz_logs_carry_the_parameters(two_workers: "distributed.Client",
                                               tmp_path: Path) -> None:
    t = td.sweep(td.Scene.paper(), {VX: [200.0]}, client=two_workers, out=tmp_path, log="npz",
                 dt=DT, progress=False)
    path = tmp_path / t["log"][0]
    assert path.suffix == ".npz"
    assert read_log_parameters(path)["parameters"] == {VX: 200.0}
    run = td.load_run(path)
    fresh = td.simulate(ScenePaths(td.Scene.paper())(**{VX: 200.0}), dt=DT)
    assert np.array_equal(run.pressure, fresh.pressure) and run.n_frames == fresh.n_frames == 251
    assert run.summary()["peak_pressure"] == fresh.summary()["peak_pressure"] == t["peak_pressure"][0]


def test_progress_over_points(two_workers: "distributed.Client") -> None:
    seen: list = []
    td.sweep(paper_at, {"velocity": [100.0, 200.0, 300.0]}, client=two_workers, dt=DT,
             progress=lambda done, total: seen.append((done, total)))
    assert seen[0] == (0, 3) and seen[-1] == (3, 3)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_bad_arguments_name_the_field() -> None:
    with pytest.raises(TypeError, match="'dtt'"):
        td.sweep(paper_at, {"velocity": [1.0]}, dtt=1e-9)
    with pytest.raises(td.SceneError, match="stepper"):
        td.sweep(paper_at, {"velocity": [1.0]}, stepper="euler")
    with pytest.raises(td.SceneError, match="out="):
        td.sweep(paper_at, {"velocity": [1.0]}, log=True)
    with pytest.raises(td.SceneError, match=r"'particles\.2\.radius'.*2 entries") as e:
        td.sweep(td.Scene.paper(), {"particles.2.radius": [0.01]})
    assert e.value.field == "particles.2.radius"
    with pytest.raises(td.SceneError, match="unknown field `dtt`"):
        td.sweep(td.Scene.paper(), {"run.dtt": [1e-9]})
    with pytest.raises(TypeError, match="overridden"):
        td.sweep(td.Scene.paper(), {"run.dt": [1e-9]}, dt=1e-9)
    with pytest.raises(td.SceneError, match="'status'"):
        td.sweep(paper_at, {"status": [1]})
    with pytest.raises(TypeError, match="client"):
        td.sweep(paper_at, {"velocity": [1.0]}, client=42)
    with pytest.raises(TypeError, match="embedded"):
        td.sweep(paper_at, {"velocity": [1.0]}, client="tcp://127.0.0.1:1", workers=2)
    with pytest.raises(TypeError, match="log_channels"):
        td.sweep(paper_at, {"velocity": [1.0]}, log_channels=["energy"])
    with pytest.raises(td.SceneError, match="threads"):
        td.sweep(paper_at, {"velocity": [1.0]}, threads=0)  # a RunSettings field, checked early
    with pytest.raises(TypeError, match="velocity = <object"):
        td.sweep(paper_at, {"velocity": [object()]})


# --------------------------------------------------------------------------------------------
# Parameters and scene paths


def test_points_forms() -> None:
    assert points_of({"a": [1, 2], "b": ["x", "y"]}) == [
        {"a": 1, "b": "x"}, {"a": 1, "b": "y"}, {"a": 2, "b": "x"}, {"a": 2, "b": "y"}
    ]
    assert points_of({"a": np.array([1.5, 2.5]), "b": "steel"}) == [
        {"a": 1.5, "b": "steel"}, {"a": 2.5, "b": "steel"}
    ]
    assert type(points_of({"a": np.arange(2)})[0]["a"]) is int
    assert points_of([{"a": (1, 2)}, {"b": None}]) == [{"a": [1, 2]}, {"b": None}]
    assert points_of(pd.DataFrame({"a": [1.0, 2.0]})) == [{"a": 1.0}, {"a": 2.0}]
    with pytest.raises(td.SceneError, match="no values"):
        points_of({"a": []})


def test_parse_vary() -> None:
    assert parse_vary("particles.0.velocity.x=100:1000:10") == (
        VX, list(np.linspace(100, 1000, 10))
    )
    name, values = parse_vary("a=100:1000:10")
    assert values[0] == 100.0 and values[-1] == 1000.0 and values[1] == 200.0
    assert parse_vary("a=5:5:1") == ("a", [5.0])
    assert parse_vary("run.stepper=rk4,verlet") == ("run.stepper", ["rk4", "verlet"])
    assert parse_vary("x=1,2.5,true") == ("x", [1, 2.5, True])
    for bad in ("novalue", "a=", "a=1:2", "a=1:2:0", "a=1:x:3", "a=1,,2", "a=1:2:2.5"):
        with pytest.raises(Exception) as e:
            parse_vary(bad)
        assert type(e.value).__name__ == "ArgumentTypeError", bad


@pytest.mark.parametrize("name", ["paper.toml", "oblique.toml", "chain.toml"])
def test_scene_paths_round_trip_every_example(name: str) -> None:
    scene = td.Scene.from_toml(EXAMPLES / name)
    assert ScenePaths(scene)() == scene
    assert pickle.loads(pickle.dumps(ScenePaths(scene)))() == scene


def test_scene_paths_set_fields() -> None:
    f = ScenePaths(td.Scene.paper())
    s = f(**{"particles.1.velocity.y": 5, "particles.0.position.0": -0.03, "run.dt": 2e-9,
             "particles.0.temperature": 400, "particles.1.material": "steel-4340"})
    assert s.velocities[1].tolist() == [-250.0, 5.0, 0.0]
    assert s.positions[0, 0] == -0.03 and s.run.dt == 2e-9 and s.temperatures[0] == 400.0
    auto = td.Scene.paper()
    auto.run = auto.run.replace(dt=None)
    assert ScenePaths(auto)(**{"run.dt": 3e-9}).run.dt == 3e-9  # a key the file leaves out
    with pytest.raises(td.SceneError, match="x, y, z"):
        f(**{"particles.0.velocity.w": 1.0})
    with pytest.raises(td.SceneError, match="has no 'walls'"):
        f(**{"walls.0.point.x": 1.0})
    with pytest.raises(td.SceneError, match="is a value"):
        f(**{"particles.0.radius.x": 1.0})


# --------------------------------------------------------------------------------------------
# The command line


@pytest.mark.slow
def test_cli_sweep_writes_the_product_and_restarts(tmp_path: Path) -> None:
    args = ["sweep", str(EXAMPLES / "paper.toml"), "--vary", f"{VX}=100:300:3",
            "--vary", f"{R1}=0.02,0.019", "--dt", str(DT), "--out", str(tmp_path / "out"),
            "--csv", str(tmp_path / "t.csv"), "--workers", "2"]
    r = cli(*args, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "6 points: 6 ok, 0 failed; 0 from existing results" in r.stdout
    t = pd.read_csv(tmp_path / "t.csv")
    assert list(zip(t[VX], t[R1])) == [(v, r) for v in (100.0, 200.0, 300.0) for r in (0.02, 0.019)]
    assert (t["status"] == "ok").all() and (t["peak_pressure"] > 0).all()
    assert len(list((tmp_path / "out").glob("point-*.json"))) == 6
    r = cli(*args, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "6 points: 6 ok, 0 failed; 6 from existing results" in r.stdout


@pytest.mark.slow
def test_cli_sweep_interrupted_then_restarted(tmp_path: Path) -> None:
    import signal

    from conftest import thermodem_command

    out = tmp_path / "out"
    args = ["sweep", str(EXAMPLES / "paper.toml"), "--vary", f"{VX}=100:1000:120",
            "--out", str(out), "--no-progress"]  # dt = 1 ns: ~15 ms a point
    p = subprocess.Popen(thermodem_command() + args, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while len(list(out.glob("point-*.json"))) < 20:
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline, "no result file in 60 s"
            time.sleep(0.02)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    done = len(list(out.glob("point-*.json")))
    assert p.returncode == 130 and "interrupted" in err, (p.returncode, done, err[-2000:])
    assert 20 <= done < 120 and not list(out.glob(".*partial*"))
    r = cli(*args, timeout=120)
    assert r.returncode == 0, r.stderr
    assert f"120 points: 120 ok, 0 failed; {done} from existing results" in r.stdout


def test_a_result_file_interrupted_mid_write_leaves_no_partial(tmp_path: Path, monkeypatch) -> None:
    # The main thread writes the result files, so Ctrl-C can land between the open of the
    # partial and its rename: the partial must go with the KeyboardInterrupt.
    import importlib

    sw = importlib.import_module("thermodem.sweep")  # `thermodem.sweep` is also the function

    def interrupted(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(sw.os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        sw._write_json(tmp_path / "point-x.json", {"a": 1})
    assert list(tmp_path.iterdir()) == []


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the drop itself
def test_sigint_latch_remembers_an_interrupt_python_dropped() -> None:
    # A KeyboardInterrupt raised inside a finaliser is printed and dropped by Python; the
    # sweep's result loop asks the latch, so Ctrl-C still stops it.
    import gc
    import signal

    from thermodem.sweep import _sigint_latch

    class Finalised:
        def __del__(self) -> None:
            signal.raise_signal(signal.SIGINT)

    with _sigint_latch() as interrupted:
        assert not interrupted()
        try:
            Finalised()
            gc.collect()
        except KeyboardInterrupt:
            pass
        assert interrupted()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_cli_sweep_bad_input() -> None:
    paper = str(EXAMPLES / "paper.toml")
    r = cli("sweep", paper, "--vary", f"{VX}=1:2")
    assert r.returncode == 2 and "start:stop:count" in r.stderr
    r = cli("sweep", paper, "--vary", "particles.7.radius=0.01")
    assert r.returncode == 1
    assert r.stderr.strip().splitlines() == [
        "thermodem: error: invalid parameter 'particles.7.radius': particles has 2 entries "
        "(indices 0..1), no 7"
    ]
    r = cli("sweep", paper, "--vary", f"{VX}=1", "--vary", f"{VX}=2")
    assert r.returncode == 1 and "given twice" in r.stderr
    r = cli("sweep", str(ROOT / "no-such.toml"), "--vary", f"{VX}=1")
    assert r.returncode == 1 and "no-such.toml" in r.stderr
