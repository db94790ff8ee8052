"""The layout of ``f16/`` (docs/layout.md): rooms whose imports run one way, no circle, no
import inside a function to reach another f16 module, no private name across modules.

The checks read the source (``ast``), so they hold for every module, imported or not.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("f16", "robustlmi")

MAY_IMPORT = {
    "aircraft": set(),
    "control": {"aircraft"},
    "sim": {"control", "aircraft"},
    "paper": {"sim", "control", "aircraft", "driver"},
    "study": {"sim", "control", "aircraft", "driver"},
    "driver": set(),
}
"""Per room, the other rooms its modules may import (DESIGN.md's layout table)."""


def _modules(package: str) -> dict[str, Path]:
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = {name: path for pkg in PACKAGES for name, path in _modules(pkg).items()}


def _absolute(module: str, node: ast.ImportFrom, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str) -> list[tuple[str, list[str], bool]]:
    """``(target module, imported names, inside a function)`` of every import of ``module``."""
    path = MODULES[module]
    tree = ast.parse(path.read_text("utf-8"))
    is_package = path.name == "__init__.py"
    out = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.ImportFrom):
                target = _absolute(module, child, is_package)
                names = [a.name for a in child.names]
                subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
                out.append((target, [n for n in names if f"{target}.{n}" not in MODULES],
                            in_function))
                out.extend((s, [], in_function) for s in subs)
            elif isinstance(child, ast.Import):
                out.extend((a.name, [], in_function) for a in child.names)
            visit(child, inner)

    visit(tree, False)
    return out


def _room(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "f16" and len(parts) > 1 and parts[1] in MAY_IMPORT else None


F16 = sorted(m for m in MODULES if m.startswith("f16"))


def test_the_rooms_exist():
    for room in MAY_IMPORT:
        init = ROOT / "f16" / room / "__init__.py"
        assert init.exists(), f"f16/{room}/__init__.py is missing"
        assert ast.get_docstring(ast.parse(init.read_text("utf-8"))), (
            f"f16/{room}/__init__.py must say what the room holds")


@pytest.mark.parametrize("module", [m for m in F16 if _room(m)])
def test_imports_run_down_the_rooms(module):
    room = _room(module)
    for target, _, _ in _imports(module):
        other = _room(target)
        if target.startswith("f16") and target != "f16":
            assert other is not None, f"{module} imports {target}, which is in no room"
        assert target != "f16", f"{module} imports the f16 package from inside it"
        if other is not None and other != room:
            assert other in MAY_IMPORT[room], (
                f"{module} (room {room}) imports {target} (room {other}): not allowed")


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_private_name_crosses_a_module(module):
    for target, names, _ in _imports(module):
        if target.split(".")[0] in PACKAGES:
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            assert not private, f"{module} imports private {private} from {target}"


@pytest.mark.parametrize("module", F16)
def test_no_f16_import_inside_a_function(module):
    inside = [t for t, _, fn in _imports(module) if fn and t.split(".")[0] == "f16"]
    assert not inside, f"{module} imports {inside} inside a function"


def test_robustlmi_never_imports_f16():
    for module in (m for m in MODULES if m.startswith("robustlmi")):
        assert not [t for t, _, _ in _imports(module) if t.split(".")[0] == "f16"], module


def test_no_import_circle():
    graph = {m: {t for t, _, _ in _imports(m) if t in MODULES and t != m} for m in F16}
    # a package's __init__ re-exports its modules: the edge into a package is an edge into
    # the modules it names, so circles through __init__ files are real circles too
    state: dict[str, int] = {}

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if nxt in graph and nxt.startswith(node + "."):
                continue  # a package importing its own modules is not a circle
            if state.get(nxt) == 1 and not node.startswith(nxt + "."):
                raise AssertionError("import circle: " + " -> ".join([*path, nxt]))
            if nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = 2

    for m in F16:
        if m not in state:
            visit(m, [m])


def test_the_toolkits_tests_never_import_f16():
    for path in sorted((ROOT / "tests" / "robustlmi").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text("utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level
                     else [])
            assert not [n for n in names if n.split(".")[0] == "f16"], (
                f"{path.relative_to(ROOT)} imports f16")
