"""docs/cluster.md's code saved as one file and run as a script, in a fresh interpreter.

Dask's nanny starts workers that import the main script again: without the page's
``if __name__ == "__main__":`` guard each would run the work and start a cluster of its own
(issue 24: ``RuntimeError: Nanny failed to start``). test_docs.py runs the blocks in-process,
where that cannot show; this runs them the way a reader who saves the page would.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "cluster.md"
_spec = importlib.util.spec_from_file_location("_docs_fences", Path(__file__).with_name(
    "test_docs.py"))
_docs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_docs)
code_blocks = _docs.code_blocks  # the same fence reader as test_docs.py


def _script() -> str:
    return "\n".join(code for label, _, code in code_blocks(PAGE.read_text("utf-8"))
                     if label == "python")


def test_the_page_guards_its_work():
    blocks = [c for label, _, c in code_blocks(PAGE.read_text("utf-8")) if label == "python"]
    assert len(blocks) == 2
    assert all('if __name__ == "__main__":' in c for c in blocks)


def test_the_page_runs_as_a_script_with_dask_and_a_process_pool(tmp_path: Path):
    pytest.importorskip("distributed")
    script = tmp_path / "cluster_demo.py"
    script.write_text(_script(), "utf-8")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    run = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "Nanny failed" not in run.stderr
    assert "P(feasible) = " in run.stdout and "smallest γ" in run.stdout
    assert "| nominal" in run.stdout or "nominal" in run.stdout
