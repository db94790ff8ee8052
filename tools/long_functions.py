"""List functions longer than a limit, in lines of code (docstring, comments and blank lines
not counted), e.g. ``python tools/long_functions.py f16 robustlmi --max 80``."""

from __future__ import annotations

import argparse
import ast
from pathlib import Path


def code_lines(source: str, node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines of ``node`` holding code: not blank, not only a comment, not its docstring."""
    lines = set(range(node.lineno, node.end_lineno + 1))
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None),
                                                             ast.Constant) \
            and isinstance(body[0].value.value, str):
        lines -= set(range(body[0].lineno, body[0].end_lineno + 1))
    text = source.splitlines()
    keep = set()
    for n in lines:
        stripped = text[n - 1].strip()
        if stripped and not stripped.startswith("#"):
            keep.add(n)
    return len(keep)


def main() -> int:
    """Print ``path:line name lines`` for every function over ``--max`` lines of code."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("paths", nargs="+")
    parser.add_argument("--max", type=int, default=80)
    args = parser.parse_args()
    found = 0
    for root in args.paths:
        files = [Path(root)] if root.endswith(".py") else sorted(Path(root).rglob("*.py"))
        for path in files:
            source = path.read_text("utf-8")
            for node in ast.walk(ast.parse(source)):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    n = code_lines(source, node)
                    if n > args.max:
                        found += 1
                        print(f"{path}:{node.lineno} {node.name} {n}")
    return 1 if found else 0


if __name__ == "__main__":
    raise SystemExit(main())
