"""The README's Python example runs as printed, and its scene-file example parses."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

import thermodem as td

from conftest import ROOT


def blocks(lang: str) -> list:
    text = (ROOT / "README.md").read_text()
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def test_python_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (code,) = blocks("python")
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)
    assert ns["same"] == ns["run"]
    assert ns["s"]["steps"] == 25_000
    assert (tmp_path / "paper.npz").is_file()


def test_scene_file_example_parses() -> None:
    (text,) = blocks("toml")
    scene = td.Scene.from_toml_str(text)
    assert len(scene) == 1 and len(scene.walls) == 1
    assert scene.materials[0].name == "steel-4340"


def test_readme_commands() -> None:
    sh = "\n".join(blocks("sh"))
    assert "python3 -m venv .venv && . .venv/bin/activate && pip install . && thermodem paper" in sh
    assert "make test" in sh
