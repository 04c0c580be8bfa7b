"""The sdist (`maturin sdist`, `make wheel`) holds exactly what `pip install thermodem-*.tar.gz`
compiles: the workspace and crate manifests, the lock file, the two crates' sources (less the
core's unit-test modules), the core's material library, the Python package and its metadata; no
test, bench, example, doc or tool file. Building it from scratch in a fresh venv is
`make sdist-check` (a release build, too slow for here)."""

from __future__ import annotations

import subprocess
import sys
import tarfile
from pathlib import Path
from typing import Set

import pytest

from conftest import ROOT

#: Files outside the two `src/` folders and the Python package.
FIXED = {
    "PKG-INFO",
    "pyproject.toml",
    "README.md",
    "Cargo.toml",
    "Cargo.lock",
    "crates/core/Cargo.toml",
    "crates/core/build.rs",
    "crates/core/data/materials.toml",
    "crates/py/Cargo.toml",
}
#: What nothing in the sdist may be or lie under.
FORBIDDEN_DIRS = ("tests/", "benches/", "examples/", "docs/", "tools/", ".ci/", "target/", "dist/")


def source_files() -> Set[str]:
    """What the sdist must hold, from the source tree."""
    out = set(FIXED)
    for crate in ("core", "py"):
        for p in (ROOT / "crates" / crate / "src").rglob("*.rs"):
            if p.name != "tests.rs":  # `#[cfg(test)] mod tests;`: not compiled by a build
                out.add(p.relative_to(ROOT).as_posix())
    for p in (ROOT / "python" / "thermodem").rglob("*"):
        if p.is_file() and "__pycache__" not in p.parts and p.suffix not in {".pyc", ".so"}:
            out.add(p.relative_to(ROOT).as_posix())
    return out


@pytest.fixture(scope="module")
def sdist(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sdist")
    proc = subprocess.run(
        [sys.executable, "-m", "maturin", "sdist", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, f"maturin sdist failed:\n{proc.stdout}\n{proc.stderr}"
    found = sorted(out.glob("thermodem-*.tar.gz"))
    assert len(found) == 1, found
    return found[0]


def members(sdist: Path) -> Set[str]:
    with tarfile.open(sdist) as tar:
        names = [m.name for m in tar.getmembers() if m.isfile()]
    top = {n.split("/", 1)[0] for n in names}
    assert len(top) == 1, f"the sdist has more than one top folder: {top}"
    return {n.split("/", 1)[1] for n in names}


def test_sdist_holds_exactly_the_build_files(sdist: Path) -> None:
    got, want = members(sdist), source_files()
    assert not got - want, f"stray files in the sdist: {sorted(got - want)}"
    assert not want - got, f"files the build needs, missing from the sdist: {sorted(want - got)}"


def test_sdist_has_no_test_bench_or_doc_file(sdist: Path) -> None:
    got = members(sdist)
    stray = sorted(n for n in got if n.startswith(FORBIDDEN_DIRS) or Path(n).name == "tests.rs")
    assert not stray, stray


def test_sdist_workspace_manifest_builds_only_the_extension(sdist: Path) -> None:
    """maturin rewrites the workspace manifest: the two crates, without the facade package whose
    benches, examples and dev-dependencies are not in the sdist."""
    with tarfile.open(sdist) as tar:
        top = tar.getnames()[0].split("/", 1)[0]
        f = tar.extractfile(f"{top}/Cargo.toml")
        assert f is not None
        manifest = f.read().decode()
    assert '[workspace]\nmembers = ["crates/core", "crates/py"]' in manifest, manifest
    assert "[package]" not in manifest and "[[bench]]" not in manifest, manifest
    with tarfile.open(sdist) as tar:
        f = tar.extractfile(f"{top}/crates/py/Cargo.toml")
        assert f is not None
        py = f.read().decode()
    assert 'abi3 = ["pyo3/abi3-py39"]' in py and 'default = ["abi3"]' in py, py
