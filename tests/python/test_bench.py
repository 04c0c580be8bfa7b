"""`thermodem bench work-precision --quick`: a smoke test of the benchmark (no timing is
asserted). The thermodem part always runs; the peers' checks are skipped without numba and
scipy (`pip install 'thermodem[bench]'`)."""

from __future__ import annotations

import importlib.util
import json
import os
from pathlib import Path
from typing import Dict, List, Tuple

import pytest

from thermodem import bench

from conftest import ROOT, cli

PEERS = ROOT / "benches" / "peers"
HAVE_PEERS = all(importlib.util.find_spec(m) is not None for m in ("numba", "scipy"))
HAVE_MPL = importlib.util.find_spec("matplotlib") is not None


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> Tuple[str, Path]:
    out = tmp_path_factory.mktemp("work-precision")
    env = dict(os.environ, THERMODEM_PEERS=str(PEERS))
    p = cli("bench", "work-precision", "--quick", "--out", str(out), timeout=600, env=env)
    assert p.returncode == 0, (p.stdout, p.stderr)
    return p.stdout, out


def series(out: Path) -> Dict[Tuple[str, str], List[bench.Point]]:
    by: Dict[Tuple[str, str], List[bench.Point]] = {}
    for p in bench.read_csv(out / "work_precision.csv"):
        by.setdefault((p.case, p.method), []).append(p)
    return by


def falls_with_cost(pts: List[bench.Point]) -> bool:
    """The error at the finest dt (or tightest rtol) is below the one at the coarsest, unless
    both are already at the reference's and round-off's level. The nominal cost, not the
    measured evaluations: with events at a coarse fixed dt, locating the events can cost more
    evaluations than the steps (dop853 on the chain: 768 evaluations at 1.2 μs, 732 at 0.4 μs)."""
    pts = sorted(pts, key=lambda p: -p.value)
    first, last = max(pts[0].dv, pts[0].dP), max(pts[-1].dv, pts[-1].dP)
    return last < first or max(first, last) < bench.ORDER_FLOOR


def methods(family: str) -> List[str]:
    return [s.method for s in bench._series(quick=True) if s.family == family]


def test_the_reference_is_the_stored_one() -> None:
    """The benchmark measures against the one stored reference, package data written by
    benches/peers/model_ref.py."""
    data = json.loads((ROOT / "python" / "thermodem" / "data" / "reference.json").read_text())
    refs, _ = bench.load_reference()
    assert set(refs) == {c.peer_case for c in bench.CASES}
    for case, ref in refs.items():
        for key in ("final_velocities", "peak_pressure"):
            assert ref[key] == data[case][key], (case, key)


def test_every_thermodem_method_runs_and_converges(quick: Tuple[str, Path]) -> None:
    stdout, out = quick
    by = series(out)
    assert len(methods("thermodem")) == 12  # 3 fixed, 3 events-dt, 3 events-rtol, 2 adaptive, dop853 dt
    for case in bench.CASES:
        assert f"== {case.key}:" in stdout
        for m in methods("thermodem"):
            pts = by.get((case.key, m))
            assert pts, f"{case.key}: {m} missing from the CSV"
            assert m in stdout
            assert all(p.ok for p in pts), [(p.value, p.status) for p in pts]
            assert all(p.time_s > 0 and p.evaluations > 0 for p in pts)
            assert falls_with_cost(pts), (case.key, m, [(p.value, p.dv, p.dP) for p in pts])
    assert "Convergence orders" in stdout and "Headline (paper" in stdout
    summary = json.loads((out / "work_precision.json").read_text())
    assert summary["quick"] is True and summary["orders"]
    # With events RK4 is 4th order on the chain (jumping force) in the quick dt range too.
    rk4 = next(o for o in summary["orders"]
               if o["case"] == "chain" and o["method"] == "rk4 + events (dt)")
    assert abs(rk4["order_dv"] - 4.0) < 0.5, rk4


@pytest.mark.skipif(not HAVE_MPL, reason="matplotlib is not installed")
def test_figures_are_written(quick: Tuple[str, Path]) -> None:
    _, out = quick
    for case in bench.CASES:
        png = out / f"work_precision_{case.key}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.skipif(not HAVE_PEERS, reason="numba and scipy are not installed")
def test_peers_run_on_both_cases(quick: Tuple[str, Path]) -> None:
    stdout, out = quick
    by = series(out)
    for case in bench.CASES:
        for m in methods("peer"):
            pts = by.get((case.key, m))
            assert pts and all(p.ok for p in pts), (case.key, m)
            assert m in stdout
            assert falls_with_cost(pts), (case.key, m, [(p.value, p.dv) for p in pts])
    # the peers' errors are measured the same way: numba RK4 at 10 ns on the paper's example
    # (benches/peers/README.md: dv_rel 2.207e-07)
    p = next(p for p in by[("paper", "numba RK4 (dt)")] if p.value == 1e-8)
    assert abs(p.dv / 2.207e-7 - 1.0) < 1e-3, p.dv


def test_without_peers_the_thermodem_part_still_runs(tmp_path: Path) -> None:
    env = dict(os.environ, THERMODEM_PEERS=str(tmp_path / "nowhere"))
    p = cli("bench", "work-precision", "--quick", "--out", str(tmp_path), timeout=600, env=env)
    assert p.returncode == 0, (p.stdout, p.stderr)
    assert "skipped (benches/peers not found" in p.stdout
    assert "numba RK4 (dt)  " not in p.stdout
    assert {pt.family for pt in bench.read_csv(tmp_path / "work_precision.csv")} == {"thermodem"}
