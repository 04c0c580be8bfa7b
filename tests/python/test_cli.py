"""The `thermodem` command: paper and run, JSON, plots, logs, and one-line user errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import thermodem as td

from conftest import cli, thermodem_command


def assert_one_line_error(p: subprocess.CompletedProcess, *needles: str) -> str:
    assert p.returncode == 1, (p.returncode, p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert lines[0].startswith("thermodem: error: ") and "Traceback" not in p.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def test_version_and_help() -> None:
    p = cli("--version")
    assert p.returncode == 0 and p.stdout.strip() == f"thermodem {td.__version__}"
    p = subprocess.run([sys.executable, "-m", "thermodem", "paper", "--help"],
                       capture_output=True, text=True)
    assert p.returncode == 0 and "--plot DIR" in p.stdout and "--stepper" in p.stdout


def test_run_examples(examples: Path) -> None:
    for name in ("paper", "oblique", "chain"):
        p = cli("run", str(examples / f"{name}.toml"), "--json")
        assert p.returncode == 0, p.stderr
        s = json.loads(p.stdout)
        assert s["contact_start"] is not None and s["max_energy_error"] < 1e-6
    p = cli("run", str(examples / "oblique.toml"))
    assert p.returncode == 0 and "peak pressure" in p.stdout and "kbar" in p.stdout


def test_run_overrides(examples: Path) -> None:
    p = cli("run", str(examples / "paper.toml"), "--json", "--stepper", "verlet",
            "--dt", "2e-9", "--t-end", "1e-6")
    s = json.loads(p.stdout)
    assert (s["stepper"], s["dt"], s["steps"]) == ("verlet", 2e-9, 500)
    p = cli("paper", "--json", "--dt", "auto")
    assert json.loads(p.stdout)["dt"] == pytest.approx(td.Scene.paper().auto_dt())


def test_log_file(tmp_path: Path) -> None:
    f = tmp_path / "paper.npz"
    p = cli("paper", "--log", str(f))
    assert p.returncode == 0 and f"wrote {f}" in p.stdout
    assert td.load_run(f).summary()["steps"] == 25_000


@pytest.mark.slow
def test_plot_writes_the_papers_figures(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    out = tmp_path / "figs"
    p = cli("paper", "--plot", str(out))
    assert p.returncode == 0, p.stderr
    names = ["fig2_velocity.png", "fig3_pressure.png", "fig4_temperature.png", "fig5_energy.png"]
    for n in names:
        data = (out / n).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, n
        assert f"wrote {out / n}" in p.stdout


def test_plot_without_matplotlib_is_one_line(tmp_path: Path) -> None:
    code = ("import sys; sys.modules['matplotlib'] = None\n"
            "from thermodem.cli import main\n"
            f"sys.exit(main(['paper', '--plot', {str(tmp_path)!r}]))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert_one_line_error(p, "matplotlib", "thermodem[plot]")


def test_user_errors_are_one_line(tmp_path: Path) -> None:
    assert_one_line_error(cli("run", str(tmp_path / "missing.toml")), "missing.toml",
                          "No such file")
    bad = tmp_path / "bad.toml"
    bad.write_text("[[particles]]\nposition = [0.0, 0.0, 0.0]\nradius = '2 cm'\n"
                   "material = 'steel-4340'\n")
    assert_one_line_error(cli("run", str(bad)), str(bad), "line 3", "expected f64", "radius = '2 cm'")
    bad.write_text("[[particles]\n")
    assert_one_line_error(cli("run", str(bad)), "line 1", "invalid table header")
    bad.write_text("[run]\ncolour = 1\n")
    assert_one_line_error(cli("run", str(bad)), "unknown field `colour`")
    assert_one_line_error(cli("paper", "--dt", "0"), "dt = 0")
    assert_one_line_error(cli("paper", "--dt", "1e-7", "--stepper", "verlet"),
                          "relative energy error")
    assert_one_line_error(cli("paper", "--log", str(tmp_path / "run.csv")), "log", ".npz", ".mcap")
    overlap = tmp_path / "overlap.toml"
    overlap.write_text("[[particles]]\nposition = [0.0, 0.0, 0.0]\nradius = 0.01\nmaterial = 'steel-4340'\n"
                       "[[particles]]\nposition = [0.015, 0.0, 0.0]\nradius = 0.01\nmaterial = 'steel-4340'\n")
    assert_one_line_error(cli("run", str(overlap)), "initial overlap")


def test_bad_command_line_exits_2() -> None:
    p = cli("paper", "--stepper", "euler")
    assert p.returncode == 2 and "invalid choice" in p.stderr and "Traceback" not in p.stderr
    p = cli("paper", "--dt", "fast")
    assert p.returncode == 2 and "'fast'" in p.stderr
    p = cli()
    assert p.returncode == 2


def test_ctrl_c_exits_130_with_one_line(tmp_path: Path) -> None:
    long = tmp_path / "long.toml"
    long.write_text(td.Scene.paper().to_toml().replace("t_end = 0.000025", "t_end = 1.0")
                    .replace("record_every = 10", "record_every = 1000000000"))
    assert "t_end = 1.0" in long.read_text()
    p = subprocess.Popen(thermodem_command() + ["run", str(long)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    time.sleep(1.5)
    assert p.poll() is None, "the run ended by itself"
    t0 = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    assert time.perf_counter() - t0 < 2.0
    assert p.returncode == 130 and err.strip() == "thermodem: interrupted", err
