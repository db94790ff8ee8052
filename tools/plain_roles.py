"""Replace Sphinx cross-reference roles in docstrings and docs by plain code spans.

The mkdocs site renders docstrings as Markdown (mkdocstrings), where a role (``:func:``
followed by a name in backticks) shows as literal text. This rewrites every ``:func:``,
``:class:``, ``:meth:``, ``:attr:``, ``:data:``, ``:mod:``, ``:exc:``, ``:obj:`` and
``:const:`` role to a code span: the target as written, or its last component where it starts
with ``~`` (Sphinx's "short name").

Usage: ``python tools/plain_roles.py [FILE ...]`` (default: every tracked ``.py`` and ``.md``
file). Re-runnable: a second run changes nothing. Prints the files it changed.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROLE = re.compile(r":(?:py:)?(?:func|class|meth|attr|data|mod|exc|obj|const):`(~?)([^`\n]+)`")


def plain(text: str) -> str:
    """``text`` with every role replaced by a code span."""
    def span(m: re.Match) -> str:
        target = m.group(2).strip()
        if m.group(1):
            target = target.rsplit(".", 1)[-1]
        return f"`{target}`"

    return ROLE.sub(span, text)


def main(argv: list[str]) -> int:
    """Rewrite the files in ``argv`` (or every tracked .py / .md file)."""
    files = argv or subprocess.run(["git", "ls-files", "*.py", "*.md"], capture_output=True,
                                   text=True, check=True).stdout.split()
    for name in files:
        path = Path(name)
        text = path.read_text("utf-8")
        new = plain(text)
        if new != text:
            path.write_text(new, "utf-8")
            print(name)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
