"""Fixtures for the robustlmi tests: small robust LMIs with known answers."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

import robustlmi as rl

A0 = np.array([[-1.0, 2.0, 0.0], [0.0, -1.0, 1.0], [0.0, 0.0, -2.0]])
A1 = 0.5 * np.array([[0.5, 0.0, 0.0], [0.0, 0.3, 0.0], [1.0, 0.0, 0.0]])


def lyapunov(shift: float = 0.0, scale: float = 1.0):
    """Robust Lyapunov LMI A(Δ)ᵀP + PA(Δ) + I ≺ 0, P ≻ I, A(Δ) = A0 + shift·I + Δ·scale·A1.

    With shift = 0, scale = 1, A(Δ) is stable for every Δ in [-1, 1] (spectral
    abscissa ≤ -0.077) and a common P exists (the vertex SDP is feasible).
    """
    P = cp.Variable((3, 3), symmetric=True, name="P")
    d = cp.Parameter(name="d")
    A = A0 + shift * np.eye(3) + d * (scale * A1)
    blocks = [A.T @ P + P @ A + np.eye(3) << 0, P >> np.eye(3)]
    return rl.RobustLMI(blocks, {d: rl.Uniform(-1, 1)}, names=["lyapunov", "P > I"]), P, d


def random_problem(rng: np.random.Generator, n_params: int = 2):
    """A random robust LMI with a symmetric and a general variable and array parameters."""
    X = cp.Variable((3, 3), symmetric=True, name="X")
    y = cp.Variable(2, name="y")
    d = cp.Parameter(n_params, name="d")
    e = cp.Parameter(name="e")
    M = [rng.standard_normal((3, 3)) for _ in range(n_params + 2)]
    B = rng.standard_normal((3, 2))
    A = M[0] + sum(d[k] * M[k + 1] for k in range(n_params)) + e * M[-1]
    block1 = A.T @ X + X @ A + cp.diag(B @ y) << 0
    C = rng.standard_normal((2, 2))
    Y = cp.bmat([[X[:2, :2] + e * (C + C.T), cp.reshape(y, (2, 1), order="C")],
                 [cp.reshape(y, (1, 2), order="C"), cp.reshape(d[0] + 1.0, (1, 1), order="C")]])
    blocks = [block1, Y >> 0]
    unc = {d: rl.Uniform(-np.ones(n_params), 2 * np.ones(n_params)),
           e: rl.TruncatedNormal(0.0, 0.5, -1.0, 1.0)}
    return rl.RobustLMI(blocks, unc), (X, y), (d, e)


@pytest.fixture
def make_lyapunov():
    """Factory of the robust Lyapunov problem (see `lyapunov`)."""
    return lyapunov


@pytest.fixture
def make_random_problem():
    """Factory of random robust LMIs (see `random_problem`)."""
    return random_problem
