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


def _point_and_samples(make_random_problem, seed, shift):
    """A random problem compiled, a point shifted by ``shift`` in X, and 300 samples."""
    rng = np.random.default_rng(seed)
    problem, (X, y), _ = make_random_problem(rng)
    aff = problem.compile()
    M = rng.standard_normal((3, 3))
    x = aff.pack({X: -(M @ M.T) - shift * np.eye(3), y: rng.standard_normal(2)})
    return aff, x, aff.uncertainty.sample(300, rng)


@given(st.integers(0, 10_000), st.floats(-3.0, 3.0))
def test_sign_test_equals_eigenvalues(make_random_problem, seed, shift):
    """feasible() (Schur complement on the Δ-dependent directions) agrees with eigvalsh."""
    aff, x, deltas = _point_and_samples(make_random_problem, seed, shift)
    lam = aff.max_eigenvalue(x, deltas).lam
    clear = np.abs(lam) > 1e-9  # away from the boundary both tests are exact
    np.testing.assert_array_equal(aff.feasible(x, deltas)[clear], (lam < 0)[clear])


@given(st.integers(0, 10_000), st.floats(-3.0, 3.0), st.floats(-2.0, 2.0))
def test_block_sign_test_equals_block_eigenvalues(make_random_problem, seed, shift, below):
    """block_feasible(x, Δ, below) is block_max_eigenvalues < below, block by block."""
    aff, x, deltas = _point_and_samples(make_random_problem, seed, shift)
    lam = aff.block_max_eigenvalues(x, deltas)
    ok = aff.block_feasible(x, deltas, below=below)
    clear = np.abs(lam - below) > 1e-9
    assert ok.shape == lam.shape
    np.testing.assert_array_equal(ok[clear], (lam < below)[clear])
    sure = (np.abs(lam) > 1e-9).all(axis=1)
    np.testing.assert_array_equal(aff.block_feasible(x, deltas).all(axis=1)[sure],
                                  aff.feasible(x, deltas)[sure])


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


# ------------------------------------------------------------ sign test of badly scaled blocks
def _scaled_block(rng, m, w_min, log_scale):
    """F = −D^½ H D^½ with H = U diag(w) Uᵀ (w_min its smallest eigenvalue), D = 10^(±log_scale).

    F ≺ 0 ⇔ H ≻ 0 ⇔ w_min > 0 (Sylvester), whatever the scaling does to ``eigvalsh(F)``.
    """
    U, _ = np.linalg.qr(rng.standard_normal((m, m)))
    w = rng.uniform(0.5, 2.0, m)
    w[0] = w_min
    H = (U * w) @ U.T
    d = np.sqrt(10.0 ** rng.uniform(-log_scale, log_scale, m))
    F = -(H * d[:, None] * d[None, :])
    return 0.5 * (F + F.T)


@given(st.integers(0, 10_000), st.integers(1, 30), st.floats(-0.5, 0.5), st.integers(0, 7))
def test_scaled_cholesky_sign_test_is_exact(seed, m, w_min, log_scale):
    rng = np.random.default_rng(seed)
    F = _scaled_block(rng, m, w_min, log_scale)
    E = rng.standard_normal((m, m)) * 1e-3 * np.abs(F).max()
    E = 0.5 * (E + E.T)
    H = np.stack([F, E])  # F(Δ) = F + Δ·E; Δ = 0 is the constructed block
    phis = np.array([[1.0, 0.0], [1.0, 1.0], [1.0, -1.0]])
    got = rl.definiteness.negative_definite(phis, H, np.ones(3, dtype=bool))
    if abs(w_min) > 1e-9:
        assert got[0] == (w_min > 0)
    for s in range(3):  # wherever eigvalsh of F is reliable, the two agree
        Fs = phis[s, 0] * F + phis[s, 1] * E
        lam = np.linalg.eigvalsh(Fs)[-1]
        if abs(lam) > 100 * m * np.finfo(float).eps * np.linalg.norm(Fs, 2):
            assert got[s] == (lam < 0)


def test_badly_scaled_block_without_variables_is_tested_exactly():
    """A P(20)-like block: no variables, low-rank Δ part, diagonal from 1e-6 to 1e6.

    F(Δ) = −D^½ (H − 0.04Δ·u uᵀ + 0.01Δ·(u wᵀ + w uᵀ)) D^½ with H ≻ 0 of smallest
    eigenvalue 0.02 along u: feasible for roughly Δ < 0.5.
    """
    rng = np.random.default_rng(1)
    m = 12
    U, _ = np.linalg.qr(rng.standard_normal((m, m)))
    w = rng.uniform(0.5, 2.0, m)
    w[0] = 0.02
    u, v = U[:, 0], U[:, 1]
    dd = np.sqrt(10.0 ** rng.uniform(-6, 6, m))
    F0 = -((U * w) @ U.T) * np.outer(dd, dd)
    F1 = -(-0.04 * np.outer(u, u) + 0.01 * (np.outer(u, v) + np.outer(v, u))) * np.outer(dd, dd)
    F0, F1 = 0.5 * (F0 + F0.T), 0.5 * (F1 + F1.T)
    d = cp.Parameter(name="d")
    problem = rl.RobustLMI([cp.Constant(F0) + d * F1 << 0], {d: rl.Uniform(-1, 1)})
    aff = problem.compile()
    deltas = aff.uncertainty.sample(5000, 0)
    flags = aff.feasible(np.empty(0), deltas)
    assert 0.5 < flags.mean() < 0.95  # both outcomes occur
    F = F0[None] + deltas[:, :1, None] * F1[None]
    dg = np.sqrt(-np.diagonal(F, axis1=1, axis2=2))
    scaled = np.linalg.eigvalsh(-F / dg[:, :, None] / dg[:, None, :])[:, 0]
    clear = np.abs(scaled) > 1e-10
    np.testing.assert_array_equal(flags[clear], (scaled > 0)[clear])
    lam = np.linalg.eigvalsh(F)[:, -1]
    reliable = np.abs(lam) > 100 * m * np.finfo(float).eps * np.linalg.norm(F0, 2)
    np.testing.assert_array_equal(flags[reliable], (lam < 0)[reliable])


def test_nan_in_the_uncertainty_is_refused_by_the_sign_test():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    d, d2 = cp.Parameter(name="d"), cp.Parameter(name="d2")
    problem = rl.RobustLMI([P + d2 * np.eye(2) << 0],
                           {d: rl.Uniform(-1, 1),  # NaN inside the box, finite at its corners
                            d2: rl.Derived(lambda v: np.where(v == -0.5, np.nan, v), of=(d,))})
    aff = problem.compile()
    with np.errstate(invalid="ignore"), pytest.raises(rl.InputError, match="NaN"):
        aff.feasible(aff.pack({P: -np.eye(2)}), [[-0.5]])
