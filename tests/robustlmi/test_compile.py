"""Compilation to affine data, evaluation by blocks and subgradients."""

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import robustlmi as rl


def _direct(problem, x, theta_values):
    """Evaluate every block with CVXPY's own .value, normalised to F ≺ 0."""
    for param, value in theta_values.items():
        param.value = value
    for var, value in problem.unpack(x).items():
        var.value = value
    return [-(b.args[0].value) for b in problem.blocks]


@given(st.integers(0, 10_000))
def test_compiled_data_equals_cvxpy_value(make_random_problem, seed):
    rng = np.random.default_rng(seed)
    problem, _, (d, e) = make_random_problem(rng)
    aff = problem.compile()
    assert aff.n == 6 + 2
    x = rng.standard_normal(aff.n)
    delta = aff.uncertainty.sample(1, rng)[0]
    values = aff.uncertainty.values(delta.reshape(1, -1))
    direct = _direct(problem, x, {d: values[d][0], e: values[e][0]})
    compiled = aff.evaluate(x, delta.reshape(1, -1))
    for want, got in zip(direct, compiled, strict=True):
        np.testing.assert_allclose(got[0], want, rtol=1e-12, atol=1e-12)


def test_block_formula_matches_eq1_coefficients(make_lyapunov):
    """F(x, Δ) = Σ_k φ_k (F_k0 + Σ_i x_i F_ki) with the stored coefficient arrays."""
    problem, _, _ = make_lyapunov()
    aff = problem.compile()
    rng = np.random.default_rng(3)
    x, dv = rng.standard_normal(aff.n), 0.37
    phi = np.array([1.0, dv])
    for c, F in zip(aff.coeffs, aff.evaluate(x, [[dv]]), strict=True):
        manual = sum(phi[k] * (c[k, 0] + sum(x[i] * c[k, i + 1] for i in range(aff.n)))
                     for k in range(2))
        np.testing.assert_allclose(F[0], manual, atol=1e-13)


def test_max_eigenvalue_is_that_of_the_assembled_matrix(make_random_problem):
    rng = np.random.default_rng(5)
    problem, _, _ = make_random_problem(rng)
    aff = problem.compile()
    x = rng.standard_normal(aff.n)
    deltas = aff.uncertainty.sample(50, rng)
    res = aff.max_eigenvalue(x, deltas, vectors=True)
    for s, delta in enumerate(deltas):
        F = aff.dense(x, delta)
        np.testing.assert_allclose(res.lam[s], np.linalg.eigvalsh(F)[-1], atol=1e-10)
        v = res.vectors[s]
        m = aff.sizes[res.block[s]]
        Fb = aff.evaluate(x, delta.reshape(1, -1))[res.block[s]][0]
        assert v.shape == (m,)
        np.testing.assert_allclose(np.linalg.norm(v), 1.0)
        np.testing.assert_allclose(Fb @ v, res.lam[s] * v, atol=1e-9)


@given(st.integers(0, 10_000))
def test_subgradient_equals_finite_differences(make_random_problem, seed):
    rng = np.random.default_rng(seed)
    problem, _, _ = make_random_problem(rng)
    aff = problem.compile()
    x = rng.standard_normal(aff.n)
    delta = aff.uncertainty.sample(1, rng)[0]
    lam_blocks = aff.block_max_eigenvalues(x, delta.reshape(1, -1))[0]
    b = int(np.argmax(lam_blocks))
    F = aff.evaluate(x, delta.reshape(1, -1))[b][0]
    w = np.linalg.eigvalsh(F)
    others = np.delete(lam_blocks, b)
    gap = min(w[-1] - w[-2], w[-1] - (others.max() if others.size else -np.inf))
    if gap < 1e-3:  # subgradient = gradient only where the top eigenvalue is simple
        return
    g = aff.subgradient(delta, b, aff.block_eigvec(x, delta, b))
    h = 1e-6
    fd = np.empty(aff.n)
    for i in range(aff.n):
        e = np.zeros(aff.n)
        e[i] = h
        up = aff.max_eigenvalue(x + e, delta.reshape(1, -1)).lam[0]
        dn = aff.max_eigenvalue(x - e, delta.reshape(1, -1)).lam[0]
        fd[i] = (up - dn) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(g).max()))


def test_pack_unpack_round_trip(make_random_problem):
    rng = np.random.default_rng(0)
    problem, (X, y), _ = make_random_problem(rng)
    M = rng.standard_normal((3, 3))
    vals = {X: M + M.T, y: np.array([1.0, -2.0])}
    x = problem.compile().pack(vals)
    back = problem.compile().unpack(x)
    np.testing.assert_array_equal(back[X], M + M.T)
    np.testing.assert_array_equal(back[y], [1.0, -2.0])


def test_early_update_finds_first_violated_block(make_lyapunov):
    problem, P, _ = make_lyapunov()
    aff = problem.compile()
    x = aff.pack({P: 0.5 * np.eye(3)})  # P > I fails (block 1); Lyapunov block may hold
    lam, block, v = aff.first_violated(x, np.array([0.0]))
    lam_blocks = aff.block_max_eigenvalues(x, np.zeros((1, 1)))[0]
    first = int(np.flatnonzero(lam_blocks >= 0)[0])
    assert block == first and lam == pytest.approx(lam_blocks[first])
    assert v is not None


def test_fixed_parameter_value_is_used_and_recompiled():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    g = cp.Parameter(nonneg=True, name="gamma", value=2.0)
    problem = rl.RobustLMI([P - g * np.eye(2) << 0])
    x = problem.pack({P: np.zeros((2, 2))})
    assert problem.compile().max_eigenvalue(x, np.zeros((1, 0))).lam[0] == pytest.approx(-2.0)
    g.value = 5.0
    assert problem.compile().max_eigenvalue(x, np.zeros((1, 0))).lam[0] == pytest.approx(-5.0)


def test_derived_parameter_states_a_nonaffine_uncertainty():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    d, d2 = cp.Parameter(name="d"), cp.Parameter(name="d2")
    A0, A2 = -np.eye(2), np.array([[0.0, 1.0], [0.0, 0.0]])
    A = A0 + d2 * A2  # A depends on Δ² through the derived parameter
    problem = rl.RobustLMI(
        [A.T @ P + P @ A << 0],
        {d: rl.Uniform(-1, 1), d2: rl.Derived(lambda v: v**2, of=(d,))},
    )
    aff = problem.compile()
    x = aff.pack({P: np.eye(2)})
    F = aff.evaluate(x, [[0.5]])[0][0]
    A_true = A0 + 0.25 * A2
    np.testing.assert_allclose(F, A_true.T + A_true)


@given(st.integers(0, 10_000), st.floats(-3.0, 3.0))
def test_sign_test_equals_eigenvalues(make_random_problem, seed, shift):
    """feasible() (Schur complement on the Δ-dependent directions) agrees with eigvalsh."""
    rng = np.random.default_rng(seed)
    problem, (X, y), _ = make_random_problem(rng)
    aff = problem.compile()
    M = rng.standard_normal((3, 3))
    x = aff.pack({X: -(M @ M.T) - shift * np.eye(3), y: rng.standard_normal(2)})
    deltas = aff.uncertainty.sample(300, rng)
    lam = aff.max_eigenvalue(x, deltas).lam
    clear = np.abs(lam) > 1e-9  # away from the boundary both tests are exact
    np.testing.assert_array_equal(aff.feasible(x, deltas)[clear], (lam < 0)[clear])


def test_sign_test_on_a_low_rank_uncertain_lyapunov_block(make_lyapunov):
    problem, P, _ = make_lyapunov(scale=2.0)
    aff = problem.compile()
    rng = np.random.default_rng(0)
    for _ in range(5):
        M = rng.standard_normal((3, 3))
        x = aff.pack({P: M @ M.T + np.eye(3)})
        deltas = aff.uncertainty.sample(2000, rng)
        lam = aff.max_eigenvalue(x, deltas).lam
        np.testing.assert_array_equal(aff.feasible(x, deltas), lam < 0)
