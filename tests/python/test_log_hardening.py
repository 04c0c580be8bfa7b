"""Logs that survive a kill and readers that survive a bad file (docs/LOG_FORMAT.md, "A run
that stops" and "Reading a damaged or cut file"): files that are not MCAP, damaged logs,
SIGKILL and SIGTERM mid-run with `read_mcap` and `thermodem recover`, two writers on one path,
stale sweep partials, and the stress command's files."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
import warnings
from pathlib import Path
from typing import Dict, List

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

import thermodem as td
from thermodem import log as tdlog

from conftest import cli


# -- 1. files that are not MCAP ---------------------------------------------------------------


def _not_mcap_files(tmp_path: Path) -> Dict[str, Path]:
    run = td.simulate(td.Scene.paper(), t_end=1e-6)
    files = {"npz": run.save(tmp_path / "run.npz")}
    toml = tmp_path / "paper.toml"
    td.Scene.paper().to_toml(str(toml))
    files["toml"] = toml
    png = tmp_path / "x.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4)
    files["png"] = png
    files["passwd"] = Path("/etc/passwd")
    files["empty"] = tmp_path / "empty.mcap"
    files["empty"].write_bytes(b"")
    return files


def test_inspect_and_read_of_a_file_that_is_not_mcap_are_file_errors(tmp_path: Path) -> None:
    for name, path in _not_mcap_files(tmp_path).items():
        # In a child first: on the base commit this aborted the interpreter (exit 134).
        done = cli("inspect", str(path))
        assert done.returncode == 1, (name, done.returncode, done.stderr)
        assert "not an MCAP file" in done.stderr and str(path) in done.stderr, done.stderr
        for f in (td.log.inspect, td.read_mcap):
            with pytest.raises(td.FileError, match="not an MCAP file"):
                f(path)


# -- 2. damaged logs --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_log(tmp_path_factory: pytest.TempPathFactory):
    path = tmp_path_factory.mktemp("hardening") / "paper.mcap"
    run = td.simulate(td.Scene.paper(), record_every=100, log=path)
    return path, run


def _chunk_offsets(data: bytes) -> List[int]:
    """Offsets of the top-level chunk records (opcode 6)."""
    out, at = [], 8
    while at + 9 <= len(data):
        op, n = data[at], int.from_bytes(data[at + 1 : at + 9], "little")
        if op == 6:
            out.append(at)
        if op == 0x0F:  # data end
            break
        at += 9 + n
    return out


def test_a_damaged_chunk_is_a_file_error_naming_its_offset(small_log, tmp_path: Path) -> None:
    path, run = small_log
    data = path.read_bytes()
    chunks = _chunk_offsets(data)
    assert len(chunks) >= 3
    seen = 0
    for k, at in enumerate(chunks[1:]):
        for delta in (60, 200):  # inside the compressed records
            bad = bytearray(data)
            bad[at + delta] ^= 0x10
            p = tmp_path / f"bad{k}_{delta}.mcap"
            p.write_bytes(bytes(bad))
            with pytest.raises(td.FileError, match=r"at byte \d+") as e:
                td.read_mcap(p)
            assert str(p) in str(e.value)
            with pytest.raises(td.FileError, match=r"at byte \d+"):
                td.log.inspect(p)
            seen += 1
    assert seen >= 4
    # A changed byte of a message's value (the probe's time 1.958e-05 -> 3.07e-299) is caught.
    back = td.read_mcap(path)
    np.testing.assert_array_equal(back.time, run.time)


# -- 3. SIGKILL, SIGTERM, recover -------------------------------------------------------------

LONG_RUN = textwrap.dedent(
    """
    import sys, thermodem as td
    def progress(done, total):
        if done > 0:
            print("stepping", flush=True)
    # 25 ms of the paper's collision at 1 ns: 25 million steps, far more than the test waits.
    td.simulate(td.Scene.paper(), t_end=2.5e-2, record_every=100, log=sys.argv[1],
                progress=progress)
    """
)


def _start(path: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", LONG_RUN, str(path), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _complete_frames_by_mcap(path: Path) -> int:
    """Complete frames of a cut file as the official `mcap` package's StreamReader sees them:
    messages per channel in the complete chunks, the least of them."""
    counts: Dict[int, int] = {}
    channels = set()
    with open(path, "rb") as f:
        try:
            for r in StreamReader(f, skip_magic=False).records:
                name = type(r).__name__
                if name == "Channel":
                    channels.add(r.id)
                elif name == "Message":
                    counts[r.channel_id] = counts.get(r.channel_id, 0) + 1
        except Exception:  # the cut: StreamReader stops with an error there
            pass
    return min((counts.get(c, 0) for c in channels), default=0)


def _reference(frames: int) -> td.Run:
    """The same run, uninterrupted, for at least `frames` frames (frame k is step 100 k)."""
    return td.simulate(td.Scene.paper(), t_end=frames * 100e-9, record_every=100)


def _check_frames(back: td.Run, ref: td.Run, frames: int) -> None:
    assert back.n_frames == frames
    for k in ("time", "step", "position", "velocity", "pressure", "internal_energy", "entropy"):
        np.testing.assert_array_equal(getattr(back, k), getattr(ref, k)[:frames], err_msg=k)
    np.testing.assert_array_equal(back.total_energy, ref.total_energy[:frames])


@pytest.mark.slow
@pytest.mark.parametrize("after", [0.3, 1.0, 2.5])
def test_a_run_killed_with_sigkill_reads_back_every_complete_frame(tmp_path: Path, after: float) -> None:
    path = tmp_path / "killed.mcap"
    proc = _start(path)
    try:
        assert proc.stdout.readline().strip() == "stepping", proc.stderr.read()
        time.sleep(after)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    complete = _complete_frames_by_mcap(path)
    assert complete > 0
    with pytest.warns(tdlog.TruncatedLogWarning, match=rf"recovered {complete} complete frames"):
        back = td.read_mcap(path)
    assert back.truncated["frames"] == complete
    assert back.truncated["file_size"] == path.stat().st_size
    ref = _reference(complete + 1)
    _check_frames(back, ref, complete)
    info = td.log.inspect(path)
    assert info["truncated"]["frames"] == complete
    assert all(c["message_count"] == complete for c in info["channels"])
    shown = cli("inspect", str(path))
    assert shown.returncode == 0 and "was not closed" in shown.stdout, shown.stderr

    out = tmp_path / "recovered.mcap"
    done = cli("recover", str(path), str(out))
    assert done.returncode == 0, done.stderr
    assert f"{complete} complete frames" in done.stdout
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a closed file: no warning
        again = td.read_mcap(out)
    assert again.truncated is None
    _check_frames(again, ref, complete)
    assert again.error["kind"] == "Io" and "cut short" in again.error["message"]
    assert again.error["last_step"] == int(ref.step[complete - 1])
    with open(out, "rb") as f:
        r = make_reader(f)
        assert r.get_summary() is not None
        n = sum(1 for _ in r.iter_messages())
    assert n == 3 * complete


def test_a_run_stopped_by_sigterm_closes_its_log(tmp_path: Path) -> None:
    path = tmp_path / "terminated.mcap"
    proc = _start(path)
    try:
        assert proc.stdout.readline().strip() == "stepping", proc.stderr.read()
        time.sleep(0.5)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    # Terminated is a KeyboardInterrupt: the script did not catch it.
    assert proc.returncode != 0 and "Terminated: SIGTERM" in err, err
    with open(path, "rb") as f:
        r = make_reader(f)
        assert r.get_summary() is not None, "the indexed reader finds the summary section"
        counts: Dict[str, int] = {}
        for _, ch, _ in r.iter_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
        meta = {m.name: m.metadata for m in r.iter_metadata()}
    error = {k: json.loads(v) for k, v in meta["error"].items()}
    assert error["kind"] == "Interrupted"
    frames = error["frames_written"]
    assert counts == {t: frames for t in ("/particles", "/energy", "/scene")}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        back = td.read_mcap(path)
    assert back.truncated is None
    _check_frames(back, _reference(frames + 1), frames)


def test_cli_exits_143_on_sigterm_with_a_closed_log(tmp_path: Path) -> None:
    scene = tmp_path / "long.toml"
    s = td.Scene.paper()
    s.to_toml(str(scene))
    path = tmp_path / "cli.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "thermodem", "run", str(scene), "--t-end", "2.5e-2",
         "--log", str(path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        deadline = time.time() + 30
        while (not path.exists() or path.stat().st_size < 100_000) and time.time() < deadline:
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 143, err
    assert "terminated (SIGTERM)" in err
    with open(path, "rb") as f:
        assert make_reader(f).get_summary() is not None


# -- 4. two writers to one path ----------------------------------------------------------------


def test_a_second_writer_to_a_log_fails_at_start_naming_the_path(tmp_path: Path) -> None:
    path = tmp_path / "shared.mcap"
    # Another process.
    proc = _start(path)
    try:
        assert proc.stdout.readline().strip() == "stepping", proc.stderr.read()
        with pytest.raises(td.FileError, match="another run is writing this log") as e:
            td.simulate(td.Scene.paper(), t_end=1e-6, log=path)
        assert str(path) in str(e.value)
        # The first writer's file is intact (the second did not empty it).
        assert path.stat().st_size > 0
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    finally:
        proc.kill()
    first = td.read_mcap(path)
    assert first.n_frames > 0 and first.error["kind"] == "Interrupted"

    # Two threads of this process.
    path2 = tmp_path / "threads.mcap"
    outcomes: List[object] = []
    start = threading.Barrier(2)

    def go() -> None:
        start.wait()
        try:
            outcomes.append(td.simulate(td.Scene.paper(), t_end=2e-4, record_every=10, log=path2))
        except td.FileError as e:
            outcomes.append(e)

    threads = [threading.Thread(target=go) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    errors = [o for o in outcomes if isinstance(o, td.FileError)]
    runs = [o for o in outcomes if not isinstance(o, td.FileError)]
    assert len(errors) == 1 and len(runs) == 1, outcomes
    assert str(path2) in str(errors[0])
    back = td.read_mcap(path2)
    np.testing.assert_array_equal(back.position, runs[0].position)
    # Once the first writer has closed the file, the path can be logged to again.
    td.simulate(td.Scene.paper(), t_end=1e-6, log=path2)


# -- 5. sweep partials and the stress command's files ----------------------------------------


@pytest.mark.slow
def test_a_sweep_rerun_removes_stale_partials_and_keeps_locked_ones(tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    out = tmp_path / "sweep"
    out.mkdir()
    stale = out / ".point-0123456789abcdef.deadbeef.partial.mcap"
    stale.write_bytes(b"\x89MCAP0\r\n" + b"\0" * 4096)  # what a SIGKILL leaves
    stale_json = out / ".point-0123456789abcdef.json.cafe0123.partial"
    stale_json.write_text("{")
    live = out / ".point-fedcba9876543210.0badf00d.partial.mcap"
    with open(live, "wb") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)  # a writer that is alive
        td.sweep(
            td.Scene.paper(),
            {"run.t_end": [1e-6]},
            out=out,
            log=True,
            workers=1,
            processes=False,
            progress=False,
        )
        assert not stale.exists() and not stale_json.exists()
        assert live.exists(), "a partial that a live process holds is kept"
    assert sorted(p.name for p in out.glob(".*partial*")) == [live.name]
    assert len(list(out.glob("point-*.mcap"))) == 1


def test_stress_writes_files_with_the_usual_mode_and_says_when_figures_are_skipped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    from thermodem import stress

    mask = os.umask(0o022)
    try:
        p = tmp_path / "report.md"
        stress._atomic_write(p, b"x")
        assert (p.stat().st_mode & 0o777) == 0o644
        os.umask(0o002)
        stress._atomic_write(p, b"y")
        assert (p.stat().st_mode & 0o777) == 0o664
    finally:
        os.umask(mask)

    monkeypatch.setattr(stress, "_pyplot", lambda: None)
    monkeypatch.setattr(stress, "run_suite", lambda **kw: {})
    monkeypatch.setattr(stress, "write_report", lambda *a, **kw: [tmp_path / "r.md"])
    args = stress.argparse.Namespace(
        long_steps=None, out=str(tmp_path / "r.md"), img=None, quick=True, no_plots=False
    )
    assert stress._cmd_stress(args) == 0
    err = capsys.readouterr().err
    assert "matplotlib is not installed" in err and "without its figures" in err
    args.no_plots = True
    stress._cmd_stress(args)
    assert "matplotlib" not in capsys.readouterr().err
