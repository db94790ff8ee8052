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


def test_statespace_argument_and_refusals():
    control = pytest.importorskip("control")
    import robustlmi as rl

    sys = control.ss([[-1.0, 2.0], [0.0, -3.0]], [[1.0], [1.0]], [[1.0, 0.5]], [[0.2]])
    assert hinf_norm(sys) == hinf_norm(sys.A, sys.B, sys.C, sys.D)
    with pytest.raises(rl.InputError, match="four matrices"):
        hinf_norm(sys.A)
    with pytest.raises(rl.InputError, match="continuous-time"):
        hinf_norm(control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], dt=0.1))


def _stiff_loop(seed: int, fast: float):
    rng = np.random.default_rng(seed)
    n = 5
    A = rng.normal(size=(n, n))
    A = A - (np.max(np.linalg.eigvals(A).real) + 0.3) * np.eye(n)
    A[0, 0] = -fast  # one pole far from the others, as near-optimal controllers give
    B = rng.normal(size=(n, 2))
    C = rng.normal(size=(2, n))
    D = 0.2 * rng.normal(size=(2, 2))
    return A, B, C, D


@given(seed=st.integers(0, 10_000), fast=st.sampled_from([1e3, 1e6, 1e9]))
@settings(max_examples=25, deadline=None)
def test_coarse_sweep_equals_dense_sweep_on_stiff_loops(seed, fast):
    # The default 200-point sweep only seeds the Hamiltonian certification: the norm
    # equals the one from a 2,000-point sweep to 1e-9 (the speed-up of issue 13).
    A, B, C, D = _stiff_loop(seed, fast)
    coarse = hinf_norm(A, B, C, D)
    dense = hinf_norm(A, B, C, D, n_grid=2000)
    assert coarse == pytest.approx(dense, rel=1e-9)


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10_000))
def test_single_frequency_sigma_equals_the_batched_one(seed):
    """The local searches' one-frequency σ_max is the sweep's computation, to round-off."""
    from robustlmi.lpv.norms import _sigma_max, _sigma_max_log

    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 12))
    A = rng.normal(size=(n, n)) - 3 * n * np.eye(n)
    B, C, D = rng.normal(size=(n, 3)), rng.normal(size=(2, n)), rng.normal(size=(2, 3))
    u = rng.uniform(-5, 5, 7)
    one = np.array([_sigma_max_log(A, B, C, D)(v) for v in u])
    np.testing.assert_allclose(one, _sigma_max(A, B, C, D, np.exp(u)), rtol=1e-13)
