"""MCAP run logs (docs/LOG_FORMAT.md): files that external clients read, exact round trip,
channel selection, a real interrupted process, the CLI.

External clients: the official `mcap` reader, `mcap-protobuf-support` (decoding through the
schemas embedded in the file, no thermodem code), `foxglove-schemas-protobuf` and `jsonschema`.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

import thermodem as td

from conftest import cli

# The paper's example recording 1000 frames (and the initial state).
FRAMES = 1001


@pytest.fixture(scope="module")
def logged(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("mcap") / "paper.mcap"
    run = td.simulate(td.Scene.paper(), record_every=25, log=path)
    return path, run


def reader(path: Path):
    f = open(path, "rb")
    return f, make_reader(f, decoder_factories=[DecoderFactory()])


def test_official_reader_iterates_every_message_and_record(logged) -> None:
    path, run = logged
    f, r = reader(path)
    with f:
        header = r.get_header()
        assert header.library == f"thermodem {td.__version__}"
        summary = r.get_summary()
        assert summary is not None, "the file has a summary section"
        topics = {c.id: c.topic for c in summary.channels.values()}
        assert sorted(topics.values()) == ["/energy", "/particles", "/scene"]
        counts = {t: 0 for t in topics.values()}
        last = -1
        for schema, channel, message in r.iter_messages(log_time_order=False):
            counts[channel.topic] += 1
            assert message.log_time >= last or channel.topic != "/particles"
            if channel.topic == "/particles":
                last = message.log_time
        assert counts == {"/particles": FRAMES, "/energy": FRAMES, "/scene": FRAMES}
        stats = summary.statistics
        assert stats.message_count == 3 * FRAMES
        assert {topics[k]: v for k, v in stats.channel_message_counts.items()} == counts
        # Log time = sim time × 1e5 (2.5 s of playback for the 25 μs run).
        assert (stats.message_start_time, stats.message_end_time) == (0, 2_500_000_000)
        meta = {m.name: m.metadata for m in r.iter_metadata()}
        assert set(meta) == {"run", "summary"}
        assert json.loads(meta["run"]["time_scale"]) == 1e5
        assert json.loads(meta["run"]["stepper"]) == "rk4"
        assert json.loads(meta["summary"]["peak_pressure"]) == run.summary()["peak_pressure"]
        attachments = list(r.iter_attachments())
        assert [a.name for a in attachments] == ["scene.toml"]
        assert td.Scene.from_toml_str(attachments[0].data.decode()) == td.Scene.paper()
        assert all(c.compression == "zstd" for c in summary.chunk_indexes)


def test_particles_decode_through_their_embedded_schema(logged) -> None:
    path, run = logged
    f, r = reader(path)
    with f:
        msgs = list(r.iter_decoded_messages(topics=["/particles"]))
    assert len(msgs) == FRAMES
    schema = msgs[0].schema
    assert (schema.name, schema.encoding) == ("thermodem.Particles", "protobuf")
    for k, m in enumerate(msgs):
        p = m.decoded_message
        assert p.DESCRIPTOR.full_name == "thermodem.Particles"
        assert p.step == run.step[k] and p.time == run.time[k] and p.count == 2
        np.testing.assert_array_equal(np.reshape(p.position, (-1, 3)), run.position[k])
        np.testing.assert_array_equal(np.reshape(p.velocity, (-1, 3)), run.velocity[k])
        for name in ("density", "pressure", "internal_energy", "temperature", "entropy"):
            if hasattr(run, name):
                np.testing.assert_array_equal(np.array(getattr(p, name)), getattr(run, name)[k])
        assert len(p.entropy) == 2


def test_scene_decodes_as_foxglove_scene_update(logged) -> None:
    path, run = logged
    radius = 0.02
    f, r = reader(path)
    with f:
        decoded = list(r.iter_decoded_messages(topics=["/scene"]))
    assert len(decoded) == FRAMES
    assert decoded[0].schema.name == "foxglove.SceneUpdate"
    # The embedded schema is Foxglove's own: the package's precompiled class parses the bytes.
    for k in (0, FRAMES // 2, FRAMES - 1):
        dynamic = decoded[k].decoded_message
        official = SceneUpdate.FromString(decoded[k].message.data)
        assert dynamic.SerializeToString(deterministic=True) == official.SerializeToString(
            deterministic=True
        )
        (entity,) = official.entities
        assert entity.frame_id == "world" and entity.id == "particles"
        assert len(entity.spheres) == run.n_particles == 2
        for i, s in enumerate(entity.spheres):
            assert (s.size.x, s.size.y, s.size.z) == (2 * radius,) * 3
            p = s.pose.position
            assert (p.x, p.y, p.z) == tuple(run.position[k, i])
            assert s.pose.orientation.w == 1.0
            assert 0.0 <= min(s.color.r, s.color.g, s.color.b) and s.color.a == 1.0
        stamp = entity.timestamp.seconds * 10**9 + entity.timestamp.nanos
        assert stamp == decoded[k].message.log_time


def test_scene_colour_follows_temperature(logged) -> None:
    path, run = logged
    f, r = reader(path)
    with f:
        msgs = [m.message.data for m in r.iter_decoded_messages(topics=["/scene"])]
    hottest = int(np.argmax(run.temperature[:, 0]))
    cold = SceneUpdate.FromString(msgs[0]).entities[0].spheres[0].color
    hot = SceneUpdate.FromString(msgs[hottest]).entities[0].spheres[0].color
    # viridis: cold is dark purple (#440154), the top of the range yellow (#FDE725).
    assert (round(cold.r * 255), round(cold.g * 255), round(cold.b * 255)) == (0x44, 0x01, 0x54)
    assert hot.g > 0.8 and hot.r > 0.8 and hot.b < 0.3


@pytest.mark.slow
def test_energy_validates_against_its_jsonschema(logged) -> None:
    path, run = logged
    f, r = reader(path)
    with f:
        schema = None
        totals = []
        for sch, ch, msg in r.iter_messages(topics=["/energy"]):
            assert (sch.name, sch.encoding, ch.message_encoding) == (
                "thermodem.Energy",
                "jsonschema",
                "json",
            )
            schema = json.loads(sch.data)
            doc = json.loads(msg.data)
            jsonschema.validate(doc, schema)
            totals.append(doc["total"])
    np.testing.assert_array_equal(totals, run.total_energy)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"time": 0.0, "total": 1.0}, schema)


def test_read_mcap_returns_the_run_exactly(logged) -> None:
    path, run = logged
    back = td.read_mcap(path)
    assert back == run
    for name in ("time", "step", "position", "velocity", "density", "pressure",
                 "internal_energy", "temperature", "kinetic_energy",
                 "internal_energy_total", "total_energy"):
        a, b = getattr(back, name), getattr(run, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert a.tobytes() == b.tobytes(), name
    assert back.summary() == run.summary()  # wall_time included
    assert back.settings == run.settings and back.scene == run.scene
    assert back.error is None
    assert set(back.metadata) == {"run", "summary"} and run.metadata == back.metadata


def test_settings_overrides_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "verlet.mcap"
    scene = td.Scene.paper()
    run = td.simulate(scene, stepper="verlet", dt=None, t_end=15e-6, record_every=500, log=path)
    back = td.read_mcap(path)
    assert back == run
    assert back.settings.stepper == "verlet" and back.scene == scene
    assert back.metadata["run"]["dt_source"] == "auto"


def test_log_channels_select_what_is_written(tmp_path: Path) -> None:
    path = tmp_path / "energy.mcap"
    run = td.simulate(td.Scene.paper(), record_every=250, log=path, log_channels=["energy"])
    f, r = reader(path)
    with f:
        topics = [c.topic for c in r.get_summary().channels.values()]
        schemas = [s.name for s in r.get_summary().schemas.values()]
    assert topics == ["/energy"] and schemas == ["thermodem.Energy"]
    back = td.read_mcap(path)
    np.testing.assert_array_equal(back.total_energy, run.total_energy)
    np.testing.assert_array_equal(back.time, run.time)
    assert back.position.shape == (run.n_frames, 0, 3)
    with pytest.raises(td.SceneError, match="unknown channel"):
        td.simulate(td.Scene.paper(), log=tmp_path / "x.mcap", log_channels=["pressure"])


def test_unwritable_log_fails_before_stepping(tmp_path: Path) -> None:
    calls = []
    with pytest.raises(td.FileError):
        td.simulate(
            td.Scene.paper(),
            log=tmp_path / "missing" / "run.mcap",
            progress=lambda done, total: calls.append(done),
        )
    assert all(c == 0 for c in calls), "no step was taken"


INTERRUPTED = textwrap.dedent(
    """
    import sys, thermodem as td
    def progress(done, total):
        if done > 0:
            print("stepping", flush=True)
    # 2.5 ms of the paper's collision: 2.5 million steps, far more than the test waits for.
    td.simulate(td.Scene.paper(), t_end=2.5e-3, record_every=2000, log=sys.argv[1],
                progress=progress)
    """
)


def test_a_process_interrupted_with_sigint_leaves_a_valid_file(tmp_path: Path) -> None:
    path = tmp_path / "interrupted.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-c", INTERRUPTED, str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert line.strip() == "stepping", proc.stderr.read()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode != 0 and "KeyboardInterrupt" in err, err
    f, r = reader(path)
    with f:
        summary = r.get_summary()
        assert summary is not None, "the interrupted file was closed with a summary section"
        counts = {}
        for _, ch, _ in r.iter_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
        meta = {m.name: m.metadata for m in r.iter_metadata()}
    assert set(meta) == {"run", "error"}
    error = {k: json.loads(v) for k, v in meta["error"].items()}
    assert error["kind"] == "Interrupted"
    assert error["frames_written"] >= 1
    assert counts == {t: error["frames_written"] for t in ("/particles", "/energy", "/scene")}
    back = td.read_mcap(path)
    assert back.n_frames == error["frames_written"]
    assert back.error["kind"] == "Interrupted" and back.summary()["error"] == back.error
    assert back.step[-1] == error["last_step"] < 2_500_000
    # The frames are the run's own: the first is the initial state.
    np.testing.assert_array_equal(back.position[0], td.Scene.paper().positions)


def test_cli_logs_and_inspects(tmp_path: Path) -> None:
    path = tmp_path / "cli.mcap"
    done = cli("paper", "--log", str(path))
    assert done.returncode == 0, done.stderr
    assert path.exists()
    shown = cli("inspect", str(path))
    assert shown.returncode == 0, shown.stderr
    out = shown.stdout
    assert f"library 'thermodem {td.__version__}'" in out
    for topic in ("/particles", "/energy", "/scene"):
        assert topic in out
    assert "2501 messages" in out  # the paper's default: a frame every 10 steps, plus t = 0
    assert "foxglove.SceneUpdate" in out and "scene.toml" in out
    assert "peak_pressure" in out and "kbar" in out
    assert "log time: 0 .. 2.5 s" in out

    scene = tmp_path / "paper.toml"
    td.Scene.paper().to_toml(str(scene))
    path2 = tmp_path / "run.mcap"
    done = cli("run", str(scene), "--t-end", "5e-6", "--log", str(path2), "--log-channels", "energy")
    assert done.returncode == 0, done.stderr
    info = td.log.inspect(path2)
    assert [c["topic"] for c in info["channels"]] == ["/energy"]

    bad = cli("inspect", str(tmp_path / "nope.mcap"))
    assert bad.returncode == 1 and "nope.mcap" in bad.stderr


def test_run_metadata_is_read_lazily_and_never_from_another_run(tmp_path: Path) -> None:
    path = tmp_path / "lazy.mcap"
    first = td.simulate(td.Scene.paper(), t_end=2e-6, log=path)
    assert first.metadata["run"]["t_end"] == 2e-6 and "summary" in first.metadata
    second = td.simulate(td.Scene.paper(), t_end=3e-6, log=path)
    # The same path rewritten by another run: the second run reads its own file...
    third = td.simulate(td.Scene.paper(), t_end=4e-6, log=tmp_path / "other.mcap")
    assert third.metadata["run"]["t_end"] == 4e-6
    # ...and a run whose file was replaced says so rather than return the other run's records.
    stale = td.simulate(td.Scene.paper(), t_end=5e-6, log=tmp_path / "stale.mcap")
    td.simulate(td.Scene.paper(), t_end=6e-6, log=tmp_path / "stale.mcap")
    with pytest.raises(td.FileError, match="changed since this run wrote it"):
        stale.metadata
    assert second.metadata["run"]["t_end"] == 3e-6
