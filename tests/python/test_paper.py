"""The paper's figures (Son et al., §IV, Table I) through the Python API and through
`thermodem paper --json`, with the tolerances of tests/paper.rs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import thermodem as td

from conftest import cli

RISE = 250.0**2 / (2.0 * 448.0)  # v0²/(2 c_p) [K]


def check_rk4(s: dict) -> None:
    """tests/paper.rs `paper_table_rk4`, assertion for assertion."""
    assert abs(s["contact_start"] - 10e-6) <= 1e-9, s["contact_start"]
    assert abs(s["contact_duration"] - 4.407e-6) <= 0.005e-6, s["contact_duration"]
    kbar = s["peak_pressure"] / 1e8
    assert abs(kbar / 98.2 - 1.0) <= 0.006, kbar
    assert abs(s["peak_density"] / 8239.0 - 1.0) <= 5e-4, s["peak_density"]
    assert abs(s["max_temperature_rise"] / RISE - 1.0) <= 1e-6, s["max_temperature_rise"]
    v = s["final_velocities"]
    assert abs(v[0][0] / -250.0 - 1.0) <= 1e-6, v
    assert abs(v[1][0] / 250.0 - 1.0) <= 1e-6, v
    assert s["max_energy_error"] <= 1e-12, s["max_energy_error"]
    assert s["steps"] == 25_000


def check_symplectic(s: dict) -> None:
    """tests/paper.rs `paper_symplectic_steppers_agree`."""
    assert abs(s["contact_duration"] - 4.407e-6) <= 0.005e-6, s["contact_duration"]
    assert abs(s["peak_pressure"] / 1e8 / 98.2 - 1.0) <= 0.006, s["peak_pressure"]
    assert abs(s["final_velocities"][1][0] / 250.0 - 1.0) <= 1e-5, s["final_velocities"]


@pytest.fixture(scope="module")
def paper_run() -> td.Run:
    return td.simulate(td.Scene.paper())


def test_paper_table_through_the_api(paper_run: td.Run) -> None:
    check_rk4(paper_run.summary())


def test_paper_defaults_are_the_papers(paper_run: td.Run) -> None:
    s = paper_run.summary()
    assert s["stepper"] == "rk4" and s["dt"] == 1e-9 and s["t_end"] == 25e-6
    # The explicit form of the example gives the same run.
    again = td.simulate(
        td.Scene.paper(), t_end=25e-6, dt=1e-9, stepper="rk4", record_every=10, log=None
    )
    assert again == paper_run


@pytest.mark.parametrize("stepper", ["verlet", "yoshida4"])
def test_paper_symplectic_steppers_agree(stepper: str) -> None:
    check_symplectic(td.simulate(td.Scene.paper(), stepper=stepper).summary())


def test_paper_table_through_the_cli_json() -> None:
    p = cli("paper", "--json")
    assert p.returncode == 0, p.stderr
    check_rk4(json.loads(p.stdout))


@pytest.mark.parametrize("stepper", ["verlet", "yoshida4"])
def test_paper_cli_json_symplectic(stepper: str) -> None:
    p = cli("paper", "--json", "--stepper", stepper)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["stepper"] == stepper
    check_symplectic(s)


def test_paper_cli_table_shows_papers_figures_beside_ours(paper_run: td.Run) -> None:
    p = cli("paper")
    assert p.returncode == 0, p.stderr
    out = p.stdout
    for papers in ["10 μs", "4.4 μs", "97.9 kbar", "8237 kg/m³", "95.9 °C"]:
        assert papers in out, papers
    s = paper_run.summary()
    assert f"{s['peak_pressure'] / 1e8:.2f} kbar" in out
    assert f"{s['contact_duration'] * 1e6:.4f} μs" in out
    assert f"{s['peak_density']:.2f} kg/m³" in out


def test_paper_figures_in_the_arrays(paper_run: td.Run) -> None:
    """What Figs. 2–5 plot, read off the recorded arrays."""
    r, s = paper_run, paper_run.summary()
    assert r.n_frames == 25_000 // 10 + 1 and r.n_particles == 2
    assert r.time[0] == 0.0 and r.time[-1] == pytest.approx(25e-6, rel=1e-12)
    # Fig. 2: the velocities exchange, symmetrically.
    np.testing.assert_allclose(r.velocity[0, :, 0], [250.0, -250.0])
    np.testing.assert_allclose(r.velocity[-1, :, 0], [-250.0, 250.0], rtol=1e-6)
    np.testing.assert_allclose(r.velocity[:, 0, 0], -r.velocity[:, 1, 0], rtol=0, atol=1e-9)
    assert np.all(r.velocity[:, :, 1:] == 0.0)
    # Fig. 3: pressure only during contact, peaking at the summary's peak.
    before = r.time < s["contact_start"] - 1e-12
    after = r.time > s["contact_end"] + 1e-12
    assert np.all(r.pressure[before] == 0.0)
    # after separation only the integrator's residual U remains (|P| ≈ 1e-10 of the peak)
    assert np.all(np.abs(r.pressure[after]) <= 1e-6 * s["peak_pressure"])
    assert r.pressure.max() <= s["peak_pressure"]
    assert r.pressure.max() >= s["peak_pressure"] * (1 - 1e-4)
    assert r.density.max() == pytest.approx(s["peak_density"], rel=1e-6)
    # Fig. 4: both spheres heat identically by v0²/(2 c_p) at full compression.
    np.testing.assert_allclose(r.temperature[:, 0], r.temperature[:, 1], rtol=1e-12)
    assert r.temperature[0, 0] == td.DEFAULT_TEMPERATURE
    assert r.temperature.max() - td.DEFAULT_TEMPERATURE == pytest.approx(RISE, rel=1e-5)
    # Fig. 5: kinetic + internal = total, conserved; kinetic -> internal -> kinetic.
    np.testing.assert_allclose(r.kinetic_energy + r.internal_energy_total, r.total_energy, rtol=1e-14)
    e0 = r.total_energy[0]
    assert np.max(np.abs(r.total_energy - e0)) / e0 <= 1e-12
    assert r.kinetic_energy.min() / e0 < 1e-5
    assert r.internal_energy_total.max() / e0 > 1 - 1e-5
    assert math.isclose(r.kinetic_energy[-1], e0, rel_tol=1e-5)
