"""Progress bars where stderr is not a terminal (issue 24): a log gets a few whole lines, not
hundreds of ``\\r`` redraws; a terminal keeps tqdm's live bar."""

from __future__ import annotations

import io
import sys

import cvxpy as cp
import numpy as np
import pytest

import robustlmi as rl
from robustlmi import progress


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _problem():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    d = cp.Parameter(name="d")
    A = np.array([[-1.0, 0.5], [0.0, -2.0]]) + d * np.array([[0.3, 0.0], [0.0, 0.0]])
    return rl.RobustLMI([A.T @ P + P @ A + np.eye(2) << 0, P >> np.eye(2)],
                        {d: rl.Uniform(-1, 1)})


def _run_with_bars():
    problem = _problem()
    x0 = problem.solve_nominal().x
    # ε = 0.999: κ(l) ≈ 2,800 samples per check, thousands of iterations in many batches
    return rl.ellipsoid(problem, x0, 10.0, eps=0.999, delta=0.1, mu=1e-6, rng=0,
                        progress=True)


def test_a_log_gets_whole_lines_only(monkeypatch):
    log = io.StringIO()
    monkeypatch.setattr(sys, "stderr", log)
    res = _run_with_bars()
    text = log.getvalue()
    assert res.iterations > 2000
    assert "\r" not in text and "\x1b" not in text
    lines = text.splitlines()
    # two bars: one line each when they open, one each when they close (each call under
    # LOG_INTERVAL = 30 s; a longer run adds one line per bar and 30 s)
    assert 2 <= len(lines) <= 8, lines
    assert any(line.startswith(f"{res.status}: feasible run") for line in lines)


def test_a_terminal_keeps_the_live_bar(monkeypatch):
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    _run_with_bars()
    assert "\r" in term.getvalue()


def test_a_sparse_bar_redraws_at_most_once_per_interval(monkeypatch):
    log = io.StringIO()
    monkeypatch.setattr(sys, "stderr", log)
    bar = progress.bar(100_000, "tasks", "task")
    for _ in range(100_000):
        bar.update(1)
        bar.refresh()
    bar.close()
    lines = log.getvalue().splitlines()
    assert len(lines) == 2 and "100000/100000" in lines[-1]
    monkeypatch.setattr(progress, "LOG_INTERVAL", 0.0)
    log.truncate(0)
    log.seek(0)
    with progress.bar(3, "tasks", "task") as bar:
        for _ in range(3):
            bar.update(1)
            bar.refresh()
    assert len(log.getvalue().splitlines()) >= 4


@pytest.mark.parametrize("stream", [io.StringIO(), None])
def test_is_terminal_of_a_plain_or_closed_stream(stream, monkeypatch):
    if stream is None:
        closed = io.StringIO()
        closed.close()
        stream = closed
    assert progress.is_terminal(stream) is False
    assert progress.is_terminal(_Terminal()) is True
