"""The stress suite's fast subset (`thermodem stress --quick`) and the behaviour it relies on.

The quick suite runs once per session (about 30 s); each test checks one promise of
docs/STABILITY.md on its results: every stop past a stability limit is a named
NumericalError, no NaN escapes into a finished run, the automatic step sits inside every
stepper's bounded range, the extremes pass, and the report is written whole.
"""

import math
import subprocess
import sys

import numpy as np
import pytest

import thermodem as td
from thermodem import stress


@pytest.fixture(scope="module")
def quick():
    return stress.run_suite(quick=True, long_steps=20_000, log=lambda m: None)


def _sweeps(res):
    return {"paper": res["dt_paper"], "bed": res["dt_bed"]}


def test_every_failure_past_the_limit_is_named(quick):
    failures = 0
    for name, sweep in _sweeps(quick).items():
        for label, c in sweep["configs"].items():
            for row in c["rows"]:
                for key in ("guarded", "bare"):
                    out = row[key]
                    if out["ok"]:
                        assert not out["nan_escaped"], (name, label, row["factor"], key)
                    else:
                        failures += 1
                        assert out["error"] in ("NumericalError", "EosRangeError"), out
                        assert stress._named(out), (name, label, row["factor"], out)
                        assert 0.0 <= out["time"] <= 1.001 * sweep["reference"]["summary"]["t_end"]
    # The grids do go past the limits: there is something to check.
    assert failures > 20


def test_each_stepper_has_a_limit_and_the_automatic_step_is_inside_it(quick):
    for name, sweep in _sweeps(quick).items():
        for label, c in sweep["configs"].items():
            assert c["auto"]["ok"], (name, label, c["auto"])
            assert c["limit_factor"] is not None, (name, label)
            # The grid reaches past every stepper's limit on the bed and on the paper
            # (dop853's limit on the paper lies past the grid's last point only if it is > 2 t_c).
            assert c["first_failure_factor"] is not None, (name, label)
            assert c["margin"] is not None and c["margin"] > 2.0, (name, label, c["margin"])


def test_guarded_runs_stop_where_unguarded_ones_drift(quick):
    """Past the limit, the default tolerance turns a finished-but-wrong run into an error."""
    c = quick["dt_paper"]["configs"]["rk4"]
    past = c["past_limit"]
    assert not past["guarded"]["ok"]
    assert past["guarded"]["quantity"] == "energy"
    assert past["bare"]["ok"]
    assert past["bare"]["summary"]["max_energy_error"] > stress.TOLERANCE


def test_velocity_sweep_and_the_eos_edge(quick):
    rows = quick["velocity"]
    speeds = [r["speed"] for r in rows]
    assert speeds[0] == 100.0 and speeds[-1] == 5000.0
    peaks = [r["rk4"]["summary"]["peak_pressure"] for r in rows]
    assert all(a < b for a, b in zip(peaks, peaks[1:]))
    for r in rows:
        s = r["rk4"]["summary"]
        assert s["max_energy_error"] < 1e-9
        ref = r["dop853"]["summary"]["peak_pressure"]
        assert abs(s["peak_pressure"] / ref - 1) < 1e-5
    edge = quick["eos_edge"]
    # Quick mode bisects 8 times from [5000, 40000] m/s: a bracket of a few per cent.
    assert 5000.0 < edge["speed_ok"] < edge["speed_fail"] < 1.05 * edge["speed_ok"]
    assert edge["below"]["ok"]
    assert edge["below"]["summary"]["peak_density"] <= edge["density_max"]
    for st, out in edge["past"].items():
        assert not out["ok"] and out["error"] == "EosRangeError", (st, out)


def test_long_bounce_symplectic_bounded_rk4_drifts(quick):
    runs = quick["long"]["runs"]
    for st in ("verlet", "yoshida4"):
        r = runs[st]
        # Bounded: the second half's maximum is not above the first half's (same contacts).
        assert r["max_second_half"] <= 1.05 * r["max_first_half"], (st, r)
        assert r["max_error"] < 1e-5
    assert runs["rk4"]["max_error"] < 1e-11


def test_extremes_all_pass(quick):
    rows = quick["extremes"]
    assert len(rows) > 25
    failed = [(r["case"], r["detail"]) for r in rows if not r["passed"]]
    assert not failed, failed


def test_roundoff_momentum_and_compensated_sums(quick):
    ro = quick["roundoff"]
    for st, r in ro["runs"].items():
        assert float(np.max(r["momentum_error"])) < 1e-13, st
        # The frames sample the run, the tracker sees every step: the exactly summed error
        # of the frames cannot exceed the tracked maximum (compensated sums add nothing).
        exact = float(np.max(r["energy_error"]["exact (fsum)"]))
        assert exact <= r["tracked_energy_error"] * (1 + 1e-9) + 1e-15, st
        se = r["summation_error"]
        assert se["Neumaier"] <= se["naive"] and se["Neumaier"] < 1e-15, (st, se)
    w = ro["wide"]
    assert w["Neumaier"] <= w["naive"]
    assert stress.neumaier(np.array([1.0, 1e100, 1.0, -1e100])) == 2.0
    assert stress.naive(np.array([1.0, 1e100, 1.0, -1e100])) == 0.0


def test_bad_input_only_scene_errors(quick):
    bad = quick["bad"]
    assert bad["counts"]["other"] == 0, bad["others"]
    assert bad["counts"]["toml_scene_error"] > 0
    assert bad["logs"]["npz"] == "no file"
    assert bad["logs"]["mcap"].startswith("valid MCAP")


def test_report_is_written_whole(quick, tmp_path):
    out = tmp_path / "STABILITY.md"
    written = stress.write_report(quick, out, tmp_path / "img", plots=False)
    assert written == [out]
    text = out.read_text()
    for heading in (
        "## Stability limits per stepper",
        "## dt sweeps past the stability limit",
        "## Velocity sweep",
        "## Long runs",
        "## Round-off",
        "## Extremes",
        "## Bad input",
    ):
        assert heading in text
    for label, _, _ in stress.CONFIGS:
        assert f"| {label} |" in text
    # No NaN printed as a measured number in any table.
    assert "| nan" not in text.lower() and " nan |" not in text.lower()


def test_cli_prints_the_report_or_writes_it_where_told(quick, tmp_path, monkeypatch, capsys):
    """`thermodem stress` from outside the repository: the report on stdout without --out;
    with --out only that file and its figures' directory, nothing else."""
    from thermodem import cli

    monkeypatch.setattr(stress, "run_suite", lambda **kw: quick)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["stress"]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("# Numerical stability and hardening") and "## Bad input" in printed
    assert list(tmp_path.iterdir()) == []
    assert cli.main(["stress", "--no-plots", "--out", "report.md"]) == 0
    assert capsys.readouterr().out == "wrote report.md\n"
    assert (tmp_path / "report.md").read_text() == printed
    assert sorted(f.name for f in tmp_path.iterdir()) == ["report.md"]
    assert cli.main(["stress", "--img", "figs"]) == 1  # figures need a report to link them from
    assert "--img needs --out" in capsys.readouterr().err


def test_numerical_error_names_particle_time_and_quantity():
    scene = td.Scene.paper()
    with pytest.raises(td.NumericalError) as info:
        td.simulate(scene, dt=2e-6, stepper="verlet", record_every=1 << 40)
    e = info.value
    assert isinstance(e.particle, int) and 0 <= e.particle < 2
    assert math.isfinite(e.time) and 0.0 <= e.time <= scene.run.t_end
    assert e.quantity


def test_event_driven_summary_dt_is_a_number():
    s = td.simulate(td.Scene.paper(), stepper="dop853", rtol=1e-8, dt=None).summary()
    assert math.isfinite(s["dt"]) and s["dt"] > 0


def test_symplectic_auto_dt_is_smaller_on_a_precompressed_scene():
    bed = stress.fcc_bed((2, 2, 2))
    base = td.auto_dt(bed)
    assert td.auto_dt(bed, "rk4") == base
    assert td.auto_dt(bed, "verlet") == pytest.approx(base / 10, rel=1e-15)
    assert td.auto_dt(bed, "yoshida4") == pytest.approx(base / 20, rel=1e-15)
    paper = td.Scene.paper()
    assert td.auto_dt(paper, "verlet") == td.auto_dt(paper)
    with pytest.raises(td.SceneError):
        td.auto_dt(bed, "euler")


def test_cli_rejects_bad_long_steps(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "thermodem", "stress", "--long-steps", "0", "--out", str(tmp_path / "s.md")],
        capture_output=True,
        text=True,
    )
    assert p.returncode != 0
    assert "--long-steps" in p.stderr
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "s.md").exists()
