"""The independent H∞ norm against closed forms."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robustlmi.lpv import hinf_norm


@given(a=st.floats(0.01, 100.0), k=st.floats(0.1, 10.0))
@settings(max_examples=30, deadline=None)
def test_first_order(a, k):
    # k / (s + a): peak k / a at ω = 0.
    assert hinf_norm([[-a]], [[k]], [[1.0]], [[0.0]]) == pytest.approx(k / a, rel=1e-8)


@given(zeta=st.floats(0.001, 0.5), wn=st.floats(0.1, 1e4))
@settings(max_examples=30, deadline=None)
def test_second_order_resonance(zeta, wn):
    # wn² / (s² + 2ζ wn s + wn²): peak 1 / (2ζ sqrt(1 - ζ²)) for ζ < 1/√2.
    A = np.array([[0.0, 1.0], [-(wn**2), -2 * zeta * wn]])
    B = np.array([[0.0], [wn**2]])
    C = np.array([[1.0, 0.0]])
    expected = 1.0 / (2 * zeta * np.sqrt(1 - zeta**2))
    assert hinf_norm(A, B, C, [[0.0]]) == pytest.approx(expected, rel=1e-7)


def test_unstable_is_inf_and_feedthrough():
    assert hinf_norm([[1.0]], [[1.0]], [[1.0]], [[0.0]]) == np.inf
    # 1 + 1/(s+1): peak 2 at ω = 0; pure gain has norm σ_max(D).
    assert hinf_norm([[-1.0]], [[1.0]], [[1.0]], [[1.0]]) == pytest.approx(2.0, rel=1e-8)
    assert (
        hinf_norm(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.diag([3.0, 1.0])) == 3.0
    )


def test_stiff_mimo_matches_dense_sweep():
    # A fast pole at -1e8 rad/s beside slow dynamics, as near-optimal controllers give.
    rng = np.random.default_rng(0)
    A = np.diag([-1e8, -0.5, -2.0, -0.05]) + 0.1 * np.triu(rng.normal(size=(4, 4)), 1)
    B = rng.normal(size=(4, 2))
    C = rng.normal(size=(3, 4))
    D = 0.1 * rng.normal(size=(3, 2))
    w = np.geomspace(1e-5, 1e11, 40001)
    G = C[None] @ np.linalg.solve(1j * w[:, None, None] * np.eye(4) - A, B[None]) + D
    sweep = np.linalg.norm(G, 2, axis=(1, 2)).max()
    value = hinf_norm(A, B, C, D)
    assert sweep <= value * (1 + 1e-9)
    assert value == pytest.approx(sweep, rel=1e-5)
