"""The installed package's shape: its modules import each other in one direction (no cycle,
function-level imports included), no library module imports the command line (`cli`), and
nothing in it reaches for the repository's files (benches/, docs/, git), so every command
works from an installed wheel outside the repository."""

from __future__ import annotations

import ast
import importlib.resources
import json
import subprocess
from pathlib import Path
from typing import Dict, List, Optional, Set

import pytest

import thermodem

from conftest import ROOT, thermodem_command

SOURCE = ROOT / "python" / "thermodem"
PACKAGE = "thermodem"


def modules(root: Path) -> Dict[str, Path]:
    return {p.stem: p for p in sorted(root.glob("*.py"))}


def imports(path: Path, names: Set[str]) -> Set[str]:
    """The package's modules that `path` imports, at any depth of the file (functions,
    `if TYPE_CHECKING:` blocks included). `from . import x` names module x; `from .x import y`
    and `import thermodem.x` name x; `import thermodem` and `from thermodem import y` (y not a
    module) name the package's `__init__`."""
    out: Set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == PACKAGE:
                    out.add(parts[1] if len(parts) > 1 else "__init__")
        elif isinstance(node, ast.ImportFrom):
            if node.level > 1:
                raise AssertionError(f"{path.name}: an import above the package: {ast.dump(node)}")
            if node.level == 1:
                base = node.module
            elif node.module and node.module.split(".")[0] == PACKAGE:
                base = node.module.split(".", 1)[1] if "." in node.module else None
            else:
                continue
            if base:
                out.add(base.split(".")[0])
            else:
                for a in node.names:
                    out.add(a.name if a.name in names else "__init__")
    out.discard(path.stem)
    return out


def graph(root: Path) -> Dict[str, Set[str]]:
    mods = modules(root)
    names = set(mods) | {"_core"}
    return {m: imports(p, names) for m, p in mods.items()}


def find_cycle(g: Dict[str, Set[str]]) -> Optional[List[str]]:
    state: Dict[str, int] = {}
    stack: List[str] = []

    def visit(m: str) -> Optional[List[str]]:
        state[m] = 1
        stack.append(m)
        for n in sorted(g.get(m, ())):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(g):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_the_checks_can_fail() -> None:
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_cycle(g) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_the_source_is_what_is_installed() -> None:
    installed = Path(thermodem.__file__).parent
    assert set(modules(SOURCE)) == set(modules(installed))
    for name, path in modules(SOURCE).items():
        assert path.read_bytes() == (installed / path.name).read_bytes(), f"{name}.py: reinstall"


def test_imports_form_no_cycle() -> None:
    g = graph(SOURCE)
    assert g["_cli_common"] <= {"_core"}, g["_cli_common"]
    cycle = find_cycle(g)
    assert cycle is None, " -> ".join(cycle or [])


def test_only_the_entry_points_import_cli() -> None:
    g = graph(SOURCE)
    users = sorted(m for m, deps in g.items() if "cli" in deps)
    assert users == ["__main__"], users


def _docstrings(tree: ast.AST) -> Set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


#: The repository's top directories: a literal "d/..." names a file in one; a literal "benches"
#: (as in `root / "benches"`) one of those that no other word is spelled like.
REPO_DIRS = ("benches", "docs", "tests", "examples", "crates", "tools", "python")
REPO_ONLY = ("benches", "docs", "crates", "tools")


def layout_references(path: Path) -> List[str]:
    """What in `path` reaches for files outside the package: `__file__` (and so its parents),
    `.parents`, `Path.cwd()`, a subprocess (git), or a path literal into the repository (a
    string without spaces naming one of its top directories, such as "docs/STABILITY.md").
    Messages and docstrings may name repository files; code may not open them."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    docs = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        where = f"{path.name}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Name) and node.id == "__file__":
            found.append(f"{where}: __file__")
        elif isinstance(node, ast.Attribute) and node.attr in ("parents", "cwd", "getcwd"):
            found.append(f"{where}: .{node.attr}")
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
            if any(m.split(".")[0] == "subprocess" for m in mods):
                found.append(f"{where}: subprocess")
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            s = node.value.strip()
            if " " not in s and (s in REPO_ONLY or any(s.startswith(d + "/") for d in REPO_DIRS)):
                found.append(f"{where}: {s!r}")
    return found


def test_layout_check_can_fail(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text(
        "from pathlib import Path\n"
        "ROOT = Path(__file__).resolve().parents[2]\n"
        "OUT = 'docs/STABILITY.md'\n"
        "import subprocess\n"
        "def f(p):\n    return p.parents\n"
    )
    found = layout_references(bad)
    assert len(found) == 5, found
    ok = tmp_path / "ok.py"
    ok.write_text('"""Regenerated by docs/STABILITY.md"""\nMSG = "see docs/MODEL.md"\n')
    assert layout_references(ok) == []


def test_nothing_reaches_for_repository_files() -> None:
    found = [f for p in modules(SOURCE).values() for f in layout_references(p)]
    assert found == [], found


def test_the_reference_is_one_copy_in_the_package_data() -> None:
    from thermodem import bench

    installed = json.loads(
        importlib.resources.files("thermodem").joinpath(bench.REFERENCE).read_text(encoding="utf-8")
    )
    assert installed == json.loads((SOURCE / bench.REFERENCE).read_text(encoding="utf-8"))
    refs, source = bench.load_reference()
    assert refs == {k: installed[k] for k in bench.REFERENCE_CASES}
    assert source == "thermodem/data/reference.json"
    # benches/peers/model_ref.py reads and rewrites that file; there is no other copy.
    assert not (ROOT / "benches" / "peers" / "reference.json").exists()
    src = (ROOT / "benches" / "peers" / "model_ref.py").read_text(encoding="utf-8")
    assert '"python", "thermodem", "data", "reference.json"' in src


def _outside(*args: str, tmp_path: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    """`thermodem ARGS` run from a directory outside the repository."""
    return subprocess.run(thermodem_command() + list(args), capture_output=True, text=True,
                          timeout=timeout, cwd=tmp_path)


@pytest.mark.parametrize("command", [["stress", "--help"], ["bench", "work-precision", "--help"]])
def test_commands_start_outside_the_repository(command: List[str], tmp_path: Path) -> None:
    p = _outside(*command, tmp_path=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "--out" in p.stdout
    assert "docs/STABILITY.md" not in p.stdout
