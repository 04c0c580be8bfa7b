"""Shared fixtures of the Python tests. They test the installed package (`pip install .`)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import List

import pytest
from hypothesis import settings

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"

# Property tests: no per-example deadline (a run takes milliseconds to tens of them, more on a
# loaded machine); on CI the examples are derandomised so that a run is reproducible.
# THERMODEM_EXAMPLES=N runs N examples per property instead of 30.
_N = int(os.environ.get("THERMODEM_EXAMPLES", "30"))
settings.register_profile("default", deadline=None, max_examples=_N)
settings.register_profile("ci", deadline=None, max_examples=_N, derandomize=True)
settings.load_profile("ci" if os.environ.get("CI") else "default")


#: What `make quick` (`pytest -m "not slow"`) leaves out, marked `slow` here: the tests on the
#: stress suite's quick run (fixture `quick`, test_stress.py), on a dask cluster (`two_workers`,
#: `dask_pair`, test_sweep.py), the work-precision benchmark (test_bench.py), and the single
#: tests marked `@pytest.mark.slow` in their files. `make test` runs everything.
SLOW_FIXTURES = {"quick", "two_workers", "dask_pair", "local_table"}
SLOW_FILES = {"test_bench.py"}


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "slow: takes tens of seconds or more on 2 cores; left out of `make quick`"
    )


@pytest.hookimpl(tryfirst=True)  # before `-m` deselects
def pytest_collection_modifyitems(config: pytest.Config, items: List[pytest.Item]) -> None:
    for item in items:
        fixtures = set(getattr(item, "fixturenames", ()))
        if item.path.name in SLOW_FILES or fixtures & SLOW_FIXTURES:
            item.add_marker(pytest.mark.slow)


def thermodem_command() -> List[str]:
    """The installed `thermodem` console script (next to this interpreter)."""
    exe = Path(sys.executable).parent / "thermodem"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("thermodem")
    if found is None:
        pytest.fail("the `thermodem` console script is not installed next to the interpreter")
    return [found]


def cli(*args: str, timeout: float = 300, env: "dict | None" = None) -> subprocess.CompletedProcess:
    """Runs `thermodem ARGS...` and returns the completed process (text output)."""
    return subprocess.run(
        thermodem_command() + list(args),
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


@pytest.fixture
def examples() -> Path:
    return EXAMPLES
