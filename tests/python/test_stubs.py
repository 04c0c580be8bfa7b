"""`_core.pyi` matches the extension module: every public name of `thermodem._core` is in the
stubs and vice versa, class members alike, and the parameter names agree."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path
from typing import Dict, Set

import thermodem
from thermodem import _core

PKG = Path(thermodem.__file__).parent
STUB = PKG / "_core.pyi"


def public(names) -> Set[str]:  # type: ignore[no-untyped-def]
    return {n for n in names if not n.startswith("_")}


def stub_tree() -> ast.Module:
    return ast.parse(STUB.read_text())


def stub_top_level() -> Dict[str, ast.AST]:
    out: Dict[str, ast.AST] = {}
    for node in stub_tree().body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            out[node.name] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = node
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    out[t.id] = node
    return out


def test_stub_and_marker_are_installed() -> None:
    assert STUB.is_file() and (PKG / "py.typed").is_file()


def test_module_names_match_the_stub() -> None:
    stub = public(stub_top_level())
    runtime = public(dir(_core))
    assert runtime - stub == set(), "in _core but not in _core.pyi"
    assert stub - runtime == set(), "in _core.pyi but not in _core"
    assert "__version__" in stub_top_level()


def test_class_members_match_the_stub() -> None:
    for name, node in stub_top_level().items():
        if not isinstance(node, ast.ClassDef):
            continue
        cls = getattr(_core, name)
        stub_members = {
            n.name for n in node.body if isinstance(n, ast.FunctionDef)
        } | {n.target.id for n in node.body if isinstance(n, ast.AnnAssign)
             and isinstance(n.target, ast.Name)}
        if issubclass(cls, BaseException):
            # the stub lists the attributes set on instances; the classes add no methods
            assert public(set(vars(cls))) == set(), name
            continue
        runtime = public(vars(cls))
        assert runtime - stub_members == set(), f"{name}: missing from the stub"
        assert public(stub_members) - runtime == set(), f"{name}: not in the module"
        dunders = {n for n in stub_members if n.startswith("__") and n != "__init__"}
        for d in dunders:
            assert hasattr(cls, d), f"{name}.{d}"


def _params(fn: ast.FunctionDef) -> list:
    a = fn.args
    names = [p.arg for p in a.posonlyargs + a.args]
    if names and names[0] in ("self", "cls"):
        names = names[1:]
    star = ["*" + a.vararg.arg] if a.vararg else []
    kw = ["**" + a.kwarg.arg] if a.kwarg else []
    return names + star + [p.arg for p in a.kwonlyargs] + kw


def _runtime_params(obj) -> "list | None":  # type: ignore[no-untyped-def]
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return None
    out = []
    for p in sig.parameters.values():
        if p.name in ("self", "cls", "$self", "$cls"):
            continue
        out.append({p.VAR_POSITIONAL: "*", p.VAR_KEYWORD: "**"}.get(p.kind, "") + p.name)
    return out


def test_signatures_match_the_stub() -> None:
    checked = 0
    for name, node in stub_top_level().items():
        targets = []
        if isinstance(node, ast.FunctionDef):
            targets.append((getattr(_core, name), node, name))
        elif isinstance(node, ast.ClassDef) and not issubclass(getattr(_core, name), BaseException):
            cls = getattr(_core, name)
            for fn in node.body:
                if isinstance(fn, ast.FunctionDef) and not fn.decorator_list and (
                    not fn.name.startswith("__") or fn.name == "__init__"
                ):
                    target = cls if fn.name == "__init__" else getattr(cls, fn.name)
                    targets.append((target, fn, f"{name}.{fn.name}"))
                elif isinstance(fn, ast.FunctionDef) and any(
                    isinstance(d, ast.Name) and d.id == "staticmethod" for d in fn.decorator_list
                ):
                    targets.append((getattr(cls, fn.name), fn, f"{name}.{fn.name}"))
        for obj, fn, label in targets:
            rt = _runtime_params(obj)
            if rt is None:
                continue
            if any(p.startswith("**") for p in rt):
                # **kwargs at run time (RunSettings, replace): the stub spells out the keywords
                continue
            assert rt == _params(fn), label
            checked += 1
    assert checked >= 15, checked
