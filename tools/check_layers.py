#!/usr/bin/env python3
"""Checks that the code's dependencies run one way (docs/ARCHITECTURE.md §Layers).

* crates/core/src: every module may use only the modules below it in LAYERS. A module is the
  first path component under src/ (src/model/force.rs is `model`). A dependency is a path
  `crate::NAME` in code (comments and string literals are skipped), including each name of a
  `use crate::{a, b::c}` group; a name the crate root re-exports (`crate::simulate`) counts as
  the module it comes from. Test code may reach up: a file named tests.rs or *_tests.rs, and everything
  from a `#[cfg(test)]` line to the end of a file (test modules stand last), are skipped.
* crates/py/src and python/thermodem: the modules' imports (Rust `use crate::x`, Python
  `from .x import`, `from . import x`, at any depth of a function) form no cycle.

Exit status 1 with one line per offending import; `--self-test` plants a back-import and an
import cycle in a scratch copy and checks that both are caught.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# Bottom first. A module may depend on any module earlier in this list, never on a later one.
LAYERS = [
    "error",
    "settings",
    "eos",
    "material",
    "contact",
    "periodic",
    "clump",
    "scene",
    "rotation",
    "state",
    "parallel",
    "neighbours",
    "friction",
    "conduction",
    "simd",
    "model",
    "stepper",
    "observe",
    "run",
    "log",
]


def strip_comments_and_strings(text: str) -> str:
    """Rust source with comments and string literals blanked (line structure kept)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif text.startswith("/*", i):
            depth, i = 1, i + 2
            while i < n and depth:
                if text.startswith("/*", i):
                    depth, i = depth + 1, i + 2
                elif text.startswith("*/", i):
                    depth, i = depth - 1, i + 2
                else:
                    if text[i] == "\n":
                        out.append("\n")
                    i += 1
        elif c == "r" and re.match(r'r#*"', text[i:]):
            m = re.match(r'r(#*)"', text[i:])
            end = text.find('"' + m.group(1), i + len(m.group(0)))
            end = n if end < 0 else end + 1 + len(m.group(1))
            out.append("\n" * text.count("\n", i, end))
            i = end
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append("\n" * text.count("\n", i, j))
            i = j + 1
        elif c == "'" and re.match(r"'(\\.|[^\\'])'", text[i:]):
            i += len(re.match(r"'(\\.|[^\\'])'", text[i:]).group(0))
        else:
            out.append(c)
            i += 1
    return "".join(out)


def non_test_code(path: Path) -> str:
    if path.name == "tests.rs" or path.name.endswith("_tests.rs"):
        return ""
    code = strip_comments_and_strings(path.read_text())
    m = re.search(r"^\s*#\[cfg\(test\)\]", code, re.M)
    return code[: m.start()] if m else code


def crate_paths(code: str):
    """(line number, first name) of every `crate::NAME` in code, `use crate::{..}` groups too."""
    for m in re.finditer(r"\bcrate::(\{)?", code):
        line = code.count("\n", 0, m.start()) + 1
        if m.group(1):
            depth, j = 1, m.end()
            while j < len(code) and depth:
                depth += {"{": 1, "}": -1}.get(code[j], 0)
                j += 1
            group = code[m.end() : j - 1]
            # Top-level names of the group: strip nested groups first.
            while "{" in group:
                group = re.sub(r"\{[^{}]*\}", "", group)
            for item in group.split(","):
                name = item.strip().split("::")[0].split(" ")[0]
                if name:
                    yield line, name
        else:
            name = re.match(r"[A-Za-z_][A-Za-z0-9_]*", code[m.end() :])
            if name:
                yield line, name.group(0)


def root_reexports(lib: Path) -> dict[str, str]:
    """name -> module for the crate root's `pub use module::...` items."""
    code = strip_comments_and_strings(lib.read_text())
    found: dict[str, str] = {}
    for m in re.finditer(r"pub use (\w+)::(\{[^;]*\}|[^;]*);", code):
        module, items = m.group(1), m.group(2).strip("{}")
        items = re.sub(r"\{[^{}]*\}", "", items)
        for item in items.split(","):
            item = item.strip()
            if not item:
                continue
            name = item.split(" as ")[-1].split("::")[-1].strip()
            found[name] = module
    for m in re.finditer(r"pub use (\w+)::(\w+) as (\w+);", code):
        found[m.group(3)] = m.group(1)
    return found


def check_core(src: Path) -> list[str]:
    rank = {name: k for k, name in enumerate(LAYERS)}
    reexports = root_reexports(src / "lib.rs")
    problems = []
    for path in sorted(src.rglob("*.rs")):
        rel = path.relative_to(src)
        if rel.parts == ("lib.rs",):
            continue
        module = rel.parts[0].removesuffix(".rs")
        if module not in rank:
            problems.append(f"{rel}: module `{module}` has no place in LAYERS (tools/check_layers.py)")
            continue
        for line, name in crate_paths(non_test_code(path)):
            target = name if name in rank else reexports.get(name)
            if target is None:
                if name in ("VERSION",):
                    continue
                problems.append(f"{rel}:{line}: crate::{name} is not a module known to LAYERS")
                continue
            if target != module and rank[target] > rank[module]:
                problems.append(
                    f"{rel}:{line}: `{module}` uses `{target}` (crate::{name}), which is above it"
                )
    return problems


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(u: str) -> list[str] | None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return stack[stack.index(v) :] + [v]
            if v not in state:
                found = visit(v)
                if found:
                    return found
        stack.pop()
        state[u] = 2
        return None

    for u in sorted(graph):
        if u not in state:
            found = visit(u)
            if found:
                return found
    return None


def rust_module_graph(src: Path) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    modules = {p.relative_to(src).parts[0].removesuffix(".rs") for p in src.rglob("*.rs")}
    modules.discard("lib")
    for path in src.rglob("*.rs"):
        module = path.relative_to(src).parts[0].removesuffix(".rs")
        if module == "lib":
            continue
        deps = {name for _, name in crate_paths(non_test_code(path)) if name in modules}
        graph.setdefault(module, set()).update(deps - {module})
    return graph


def python_module_graph(pkg: Path) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    modules = {p.stem for p in pkg.glob("*.py")}
    for path in pkg.glob("*.py"):
        deps: set[str] = set()
        for line in path.read_text().splitlines():
            s = line.strip()
            m = re.match(r"from \.(\w+)(\.\w+)* import", s)
            if m:
                deps.add(m.group(1))
                continue
            m = re.match(r"from \. import (.+)", s)
            if m:
                for name in m.group(1).strip("()").split(","):
                    name = name.strip().split(" as ")[0].strip()
                    if name in modules:
                        deps.add(name)
            m = re.match(r"from thermodem\.(\w+) import|import thermodem\.(\w+)", s)
            if m:
                deps.add(m.group(1) or m.group(2))
        graph[path.stem] = (deps & modules) - {path.stem}
    # The package's __init__ imports its modules; a module importing the package root
    # (`from . import x` for a submodule) is covered by the names above.
    return graph


def check_cycles(root: Path) -> list[str]:
    problems = []
    for label, graph in [
        ("crates/py/src", rust_module_graph(root / "crates/py/src")),
        ("python/thermodem", python_module_graph(root / "python/thermodem")),
    ]:
        cycle = find_cycle(graph)
        if cycle:
            problems.append(f"{label}: import cycle {' -> '.join(cycle)}")
    return problems


def check(root: Path) -> list[str]:
    return check_core(root / "crates/core/src") + check_cycles(root)


def self_test() -> int:
    """Plants a back-import (state -> model) and a Python cycle in a copy; both must be caught."""
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "repo"
        for part in ["crates/core/src", "crates/py/src", "python/thermodem"]:
            shutil.copytree(ROOT / part, copy / part)
        if check(copy):
            print("self-test: the clean copy already fails", file=sys.stderr)
            return 1
        state = copy / "crates/core/src/state.rs"
        state.write_text("use crate::model::Model;\n" + state.read_text())
        planted = check(copy)
        if not any("`state` uses `model`" in p for p in planted):
            print("self-test: a planted `use crate::model` in state.rs was not caught", file=sys.stderr)
            return 1
        state.write_text(state.read_text().split("\n", 1)[1])
        # A use inside a group and a test module: the group is caught, the test code is not.
        eos = copy / "crates/core/src/eos.rs"
        eos.write_text("use crate::{error::Error, run::simulate};\n" + eos.read_text())
        if not any("`eos` uses `run`" in p for p in check(copy)):
            print("self-test: a back-import inside a `use crate::{..}` group was not caught", file=sys.stderr)
            return 1
        eos.write_text(eos.read_text().split("\n", 1)[1] + "\n#[cfg(test)]\nmod t { use crate::run::simulate; }\n")
        if check(copy):
            print("self-test: test code was counted as a dependency", file=sys.stderr)
            return 1
        leaf = copy / "python/thermodem/_run.py"
        leaf.write_text(leaf.read_text() + "\n\ndef _planted():\n    from .cli import main\n")
        if not any("python/thermodem: import cycle" in p for p in check(copy)):
            # _run may legitimately not be imported by cli; plant the other direction too.
            cli = copy / "python/thermodem/cli.py"
            cli.write_text(cli.read_text() + "\nfrom ._run import simulate as _s\n")
            if not any("python/thermodem: import cycle" in p for p in check(copy)):
                print("self-test: a planted Python import cycle was not caught", file=sys.stderr)
                return 1
    print("check_layers self-test: planted back-imports and an import cycle are caught")
    return 0


def main() -> int:
    if "--self-test" in sys.argv:
        return self_test()
    problems = check(ROOT)
    for p in problems:
        print(p, file=sys.stderr)
    if problems:
        print(f"check_layers: {len(problems)} import(s) run against the layers", file=sys.stderr)
        return 1
    print(f"check_layers: crates/core follows its {len(LAYERS)} layers; no import cycle in crates/py or python/thermodem")
    return 0


if __name__ == "__main__":
    sys.exit(main())
