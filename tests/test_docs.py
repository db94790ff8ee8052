"""Every ```python block of README.md and docs/**/*.md runs as printed.

Convention: a fenced block labelled
``python`` is code a reader can paste, and runs here, in order, one namespace per
file, in an empty working folder.  Anything that is deliberately not runnable
(pseudocode, output, shell commands) is fenced with another label: ``text``,
``bash``, ``console``, ``json``.  Every opening fence must carry a label, and
``py`` / ``python3`` are refused, so that no Python block escapes the test.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = sorted([ROOT / "README.md", *(ROOT / "docs").rglob("*.md")])
NOT_RUN = {"text", "bash", "console", "json", "toml", "yaml"}
FENCE = re.compile(r"^(\s*)```(.*)$")


def code_blocks(text: str) -> list[tuple[str, int, str]]:
    """``(label, first line number, code)`` of every fenced block of a Markdown text."""
    blocks, label, start, lines, indent = [], None, 0, [], ""
    for number, line in enumerate(text.splitlines(), start=1):
        match = FENCE.match(line)
        if match is None:
            if label is not None:
                lines.append(line[len(indent):] if line.startswith(indent) else line)
            continue
        if label is None:
            indent, label, start, lines = match.group(1), match.group(2).strip(), number, []
        else:
            blocks.append((label, start, "\n".join(lines) + "\n"))
            label = None
    assert label is None, f"unclosed ``` fence opened on line {start}"
    return blocks


def test_the_documents_are_found_and_hold_python():
    names = {p.relative_to(ROOT).as_posix() for p in DOCUMENTS}
    assert {"README.md", "docs/tutorial.md", "docs/index.md"} <= names
    python = {p.name: sum(b[0] == "python" for b in code_blocks(p.read_text("utf-8")))
              for p in DOCUMENTS}
    assert python["README.md"] >= 1 and python["tutorial.md"] >= 5


@pytest.mark.parametrize("path", DOCUMENTS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_fence_is_labelled(path):
    for label, line, _ in code_blocks(path.read_text("utf-8")):
        assert label == "python" or label in NOT_RUN, (
            f"{path.name}:{line}: fence label {label!r}; use python (runs) or one of "
            f"{sorted(NOT_RUN)} (does not run)")


@pytest.mark.parametrize(
    "path",
    [p for p in DOCUMENTS if any(b[0] == "python" for b in code_blocks(p.read_text("utf-8")))],
    ids=lambda p: p.relative_to(ROOT).as_posix())
def test_python_blocks_run_as_printed(path, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the snippets may write files (res.save("run.npz"))
    namespace: dict = {"__name__": "__main__"}  # as in a script, a notebook or a REPL
    for label, line, code in code_blocks(path.read_text("utf-8")):
        if label == "python":
            exec(compile(code, f"{path.name}:{line}", "exec"), namespace)
