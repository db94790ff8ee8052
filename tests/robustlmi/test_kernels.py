"""The compiled ellipsoid iteration against a plain NumPy reference of Algorithm 1.

The reference below is the library's implementation before the kernel (full eigen-
decomposition of every block through the public `robustlmi.AffineLMI` methods, the
updates (7)-(8) written out), kept here only as a reference.  The kernel must give the same
λ(k), blocks and iterates, and its block search the same λ̄ as eigenvalues of every block.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import robustlmi as rl
from robustlmi import kernels as K
from robustlmi import testproblems


def reference_run(aff, x0, radius, seed, iterations, early=False):
    """Algorithm 1's inner loop without stopping rule, as the library did it before the kernel."""
    x = np.array(x0, dtype=float)
    n = x.size
    Q = radius**2 * np.eye(n)
    gen = np.random.default_rng(seed)
    lams, blocks, xs = [], [], []
    batch = np.empty((0, aff.uncertainty.p))
    for _ in range(iterations):
        if batch.shape[0] == 0:
            batch = aff.uncertainty.sample(256, gen)
        d, batch = batch[0], batch[1:]
        if early:
            lam, blk, v = aff.first_violated(x, d)
        else:
            res = aff.max_eigenvalue(x, d.reshape(1, -1))
            lam, blk = float(res.lam[0]), int(res.block[0])
            v = aff.block_eigvec(x, d, blk) if lam >= 0 else None
        if lam >= 0:
            g = aff.subgradient(d, blk, v)
            Qg = Q @ g
            gQg = float(g @ Qg)
            x = x - Qg / ((n + 1) * math.sqrt(gQg))
            Q = (n * n / (n * n - 1.0)) * (Q - (2.0 / ((n + 1) * gQg)) * np.outer(Qg, Qg))
            Q = 0.5 * (Q + Q.T)
        lams.append(lam)
        blocks.append(blk)
        xs.append(x.copy())
    return np.array(xs), np.array(lams), np.array(blocks), Q


@pytest.fixture(scope="module")
def small_f16():
    """An F-16-shaped problem (n = 20, 7 blocks) on which nearly every iteration updates."""
    sp = testproblems.f16_sized(0, nx=4, n_grid=3)
    aff = sp.problem.compile()
    x0 = 1e-3 * np.random.default_rng(5).standard_normal(aff.n)  # no repeated eigenvalue
    return aff, x0


@pytest.mark.parametrize("early", [False, True])
def test_first_200_iterations_equal_the_reference(small_f16, early):
    aff, x0 = small_f16
    xs, lams, blocks, Q = reference_run(aff, x0, 30.0, 4, 200, early=early)
    seen = []
    res = rl.ellipsoid(aff, x0, 30.0, eps=0.9, delta=0.1, mu=1e-300, rng=4, max_iter=200,
                       early_update=early, callback=lambda s: seen.append(s["x"]) and None)
    assert res.status == "max_iter" and res.updates > 150
    np.testing.assert_array_equal(res.history_block, blocks)
    np.testing.assert_allclose(res.history_lambda, lams, rtol=1e-8, atol=1e-12)
    scale = np.max(np.abs(xs), axis=1, keepdims=True)
    assert np.max(np.abs(np.array(seen) - xs) / scale) < 1e-8  # every iterate
    assert np.max(np.abs(res.Q - Q)) < 1e-8 * np.max(np.abs(Q))
    # without a callback the kernel runs whole batches: the same run
    batched = rl.ellipsoid(aff, x0, 30.0, eps=0.9, delta=0.1, mu=1e-300, rng=4, max_iter=200,
                           early_update=early)
    np.testing.assert_array_equal(batched.x, res.x)
    np.testing.assert_array_equal(batched.history_lambda, res.history_lambda)


def test_f16_sized_iterates_equal_the_reference_and_few_eigenpairs_are_needed():
    sp = testproblems.f16_sized(0, gamma=3.57)  # the benchmark's problem, γ given
    aff = sp.problem.compile()
    x0 = 1e-3 * np.random.default_rng(1).standard_normal(aff.n)
    xs, lams, blocks, _ = reference_run(aff, x0, 30.0, 2, 200)
    res = rl.ellipsoid(aff, x0, 30.0, eps=0.9, delta=0.1, mu=1e-300, rng=2, max_iter=200)
    np.testing.assert_array_equal(res.history_block, blocks)
    np.testing.assert_allclose(res.history_lambda, lams, rtol=1e-8, atol=1e-12)
    assert np.max(np.abs(res.x - xs[-1])) < 1e-8 * np.max(np.abs(xs[-1]))
    assert res.eigenpairs < 4 * res.iterations  # instead of 21 per iteration


def test_held_out_regime_first_1000_iterations_equal_the_reference():
    """The benchmark's worst case (n = 110, 21 blocks, every iteration an update): the kernel's
    iterates agree with the full-eigendecomposition reference to 1e-10 for 1,000 iterations."""
    aff = testproblems.f16_sized(0, gamma=3.57).problem.compile()
    x0 = 1e-3 * np.random.default_rng(1).standard_normal(aff.n)
    xs, lams, blocks, Q = reference_run(aff, x0, 30.0, 1, 1000)
    seen = []
    res = rl.ellipsoid(aff, x0, 30.0, eps=0.9, delta=0.1, mu=1e-300, rng=1, max_iter=1000,
                       callback=lambda s: seen.append(s["x"]) and None)
    assert res.updates == 1000
    np.testing.assert_array_equal(res.history_block, blocks)
    np.testing.assert_allclose(res.history_lambda, lams, rtol=1e-10, atol=1e-12)
    scale = np.max(np.abs(xs), axis=1, keepdims=True)
    assert np.max(np.abs(np.array(seen) - xs) / scale) < 1e-10
    assert np.max(np.abs(res.Q - Q)) < 1e-10 * np.max(np.abs(Q))


def test_fill_h_is_the_csr_product_bit_for_bit(make_random_problem):
    """H = W·(1, x) with W's rows grouped by pattern: the same bits as SciPy's CSR product."""
    import scipy.sparse as sp

    for aff in (make_random_problem(np.random.default_rng(4))[0].compile(),
                testproblems.f16_sized(1, nx=4, n_grid=3, gamma=5.0).problem.compile()):
        (indptr, indices, coef, *_), fill = aff.kernel_data()
        W = sp.csr_matrix((coef, indices, indptr))
        xt = np.concatenate(([1.0], np.random.default_rng(5).standard_normal(aff.n)))
        H = np.zeros(W.shape[0])
        K.fill_h(xt, fill, H)
        np.testing.assert_array_equal(H, W @ xt)


def test_kappa_in_the_kernel_equals_eq_10():
    for eps, delta in ((0.9, 0.1), (0.99, 0.01), (0.5, 0.3), (0.999, 1e-6)):
        for l in [*range(3000), 10**5, 58_785, 10**7]:
            assert K.kappa(l, eps, delta) == rl.kappa(l, eps, delta)


def _blocks(rng, sizes, tie):
    """Random symmetric blocks, packed as the kernel stores them (upper triangles used)."""
    mats = []
    for m in sizes:
        M = rng.standard_normal((m, m))
        mats.append(M + M.T)
    if tie and len(mats) > 2:  # an exact duplicate and a block with a repeated top eigenvalue
        mats[2] = mats[0].copy() if sizes[2] == sizes[0] else mats[2]
        m = sizes[1]
        if m >= 2:
            U, _ = np.linalg.qr(rng.standard_normal((m, m)))
            w = np.sort(rng.standard_normal(m))
            w[-2] = w[-1]
            mats[1] = (U * w) @ U.T
    sizes_a = np.asarray(sizes, dtype=np.int64)
    yoff = np.concatenate(([0], np.cumsum(sizes_a**2)))
    voff = np.concatenate(([0], np.cumsum(sizes_a)))
    ybuf = np.concatenate([A.ravel() for A in mats])
    return mats, sizes_a, yoff, voff, ybuf


@given(st.integers(0, 10_000), st.lists(st.integers(1, 9), min_size=1, max_size=6),
       st.booleans(), st.booleans(), st.floats(-4.0, 4.0))
def test_block_search_gives_the_eigenvalue_maximum(seed, sizes, early, tie, shift):
    rng = np.random.default_rng(seed)
    mats, sizes_a, yoff, voff, ybuf = _blocks(rng, sizes, tie)
    ybuf = ybuf - shift * np.concatenate([np.eye(m).ravel() for m in sizes])
    mats = [A - shift * np.eye(A.shape[0]) for A in mats]
    vbuf = rng.standard_normal(int(voff[-1]))  # any cached vectors: they only rank the blocks
    rq = np.array([vbuf[voff[b]:voff[b + 1]] @ A @ vbuf[voff[b]:voff[b + 1]]
                   for b, A in enumerate(mats)])
    ws = K.new_workspace(max(sizes))
    lam, b, n_eig, _ = K.max_eigenvalue(ybuf, sizes_a, yoff, voff, vbuf, rq, early, ws)
    top = np.array([np.linalg.eigvalsh(A)[-1] for A in mats])
    scale = max(1.0, float(np.max(np.abs(top))))
    if early and np.any(top >= 1e-12 * scale):
        first = int(np.flatnonzero(top >= 0)[0]) if np.any(top >= 0) else None
        assert b == first or abs(top[b]) < 1e-12 * scale
        assert lam == pytest.approx(top[b], abs=1e-12 * scale)
    else:
        assert lam == pytest.approx(top.max(), abs=1e-12 * scale)
        near = np.flatnonzero(top >= top.max() - 1e-12 * scale)
        assert b in near and (len(near) > 1 or b == int(np.argmax(top)))
    v = vbuf[voff[b]:voff[b + 1]]
    assert np.linalg.norm(v) == pytest.approx(1.0)
    assert np.linalg.norm(mats[b] @ v - lam * v) < 1e-10 * scale
    assert 1 <= n_eig <= len(sizes)


def _spectrum_case(rng, m, kind, scale):
    """A symmetric m × m matrix of a given kind: random, with a repeated top eigenvalue,
    diagonal (no reflector needed), zero, or with eigenvalues spread over 12 decades."""
    U, _ = np.linalg.qr(rng.standard_normal((m, m)))
    w = rng.standard_normal(m)
    if kind == "repeated" and m > 1:
        w[np.argsort(w)[-2]] = w.max()
    elif kind == "diagonal":
        return np.diag(w * scale)
    elif kind == "zero":
        return np.zeros((m, m))
    elif kind == "graded":
        w = np.sign(w) * 10.0 ** rng.uniform(-12, 0, m)
    A = (U * (w * scale)) @ U.T
    return 0.5 * (A + A.T)


@given(st.integers(0, 10_000), st.integers(1, 24),
       st.sampled_from(["random", "repeated", "diagonal", "zero", "graded"]),
       st.sampled_from([1e-300, 1e-8, 1.0, 1e8, 1e300]))
def test_top_eigenpair_equals_lapack(seed, m, kind, scale):
    """The compiled top eigenpair (tridiagonalisation, Sturm/Newton, inverse iteration)
    against LAPACK's eigh: the same largest eigenvalue to a few ε‖Y‖, a unit vector with a
    residual of a few ε‖Y‖, and where the top eigenvalue is separated the same eigenvector."""
    rng = np.random.default_rng(seed)
    A = _spectrum_case(rng, m, kind, scale)
    ws = K.new_workspace(24)
    v = np.full(m + 3, 7.0)
    lam = K.top_eigenpair(np.triu(A).ravel(), 0, m, v, 3, ws)
    w, V = np.linalg.eigh(A)
    eps, norm = np.finfo(float).eps, max(np.linalg.norm(A, 2), np.finfo(float).tiny)
    assert abs(lam - w[-1]) <= 16 * m * eps * norm
    x = v[3:]
    assert np.all(v[:3] == 7.0) and np.linalg.norm(x) == pytest.approx(1.0, abs=1e-12)
    assert np.linalg.norm((A / norm) @ x - (lam / norm) * x) <= 64 * m * eps
    gap = w[-1] - w[-2] if m > 1 else np.inf
    if gap > 1e-6 * norm:
        # sin θ ≤ ‖r‖ / gap; the cosine itself is computed to about m·ε
        assert 1.0 - abs(x @ V[:, -1]) <= (64 * m * eps * norm / gap) ** 2 + 8 * m * eps


def test_top_eigenpair_of_a_non_finite_block_is_nan():
    ws = K.new_workspace(4)
    for bad in (np.nan, np.inf):
        A = np.eye(4)
        A[1, 3] = bad
        assert np.isnan(K.top_eigenpair(A.ravel(), 0, 4, np.zeros(4), 0, ws))


def test_cleared_blocks_are_proved_below_the_level():
    """The Cholesky test clears a block only if its largest eigenvalue is below the level."""
    rng = np.random.default_rng(0)
    ws = K.new_workspace(12)
    eps = np.finfo(float).eps
    for _ in range(300):
        m = int(rng.integers(1, 13))
        U, _ = np.linalg.qr(rng.standard_normal((m, m)))
        w = rng.standard_normal(m) * 10.0 ** rng.integers(-3, 4)
        A = (U * w) @ U.T
        A = 0.5 * (A + A.T)
        top = np.linalg.eigvalsh(A)[-1]
        err = 8 * m * eps * np.linalg.norm(A, 2)  # eigvalsh's own error is below this
        for level in (top - 1e-15 * abs(top), top, np.nextafter(top, np.inf),
                      top * (1 + 1e-14), top + 1e-12 * abs(top)):
            if K._cleared(A.ravel().copy(), 0, m, level, ws[-1]):
                assert top < level + err
        assert not K._cleared(A.ravel().copy(), 0, m, top - 1e-9 * abs(top) - err, ws[-1])
        assert K._cleared(A.ravel().copy(), 0, m, top + 1e-6 * (1 + abs(top)), ws[-1])


@given(st.integers(0, 10_000))
def test_kernel_subgradient_equals_eq_9(make_random_problem, seed):
    rng = np.random.default_rng(seed)
    problem, _, _ = make_random_problem(rng)
    aff = problem.compile()
    (indptr, indices, coef, hoff, _, _, _), _ = aff.kernel_data()
    d = aff.uncertainty.sample(1, rng)[0]
    phi = aff.uncertainty.phi(d.reshape(1, -1))[0]
    for b, m in enumerate(aff.sizes):
        v = rng.standard_normal(m)
        v /= np.linalg.norm(v)
        g = np.empty(aff.n)
        K.subgradient(phi, v, 0, b, m, hoff, indptr, indices, coef, g)
        np.testing.assert_allclose(g, aff.subgradient(d, b, v), rtol=1e-12, atol=1e-12)


def test_h_of_x_equals_the_affine_data(make_random_problem):
    rng = np.random.default_rng(3)
    problem, _, _ = make_random_problem(rng)
    aff = problem.compile()
    (_, _, _, hoff, sizes, _, _), fill = aff.kernel_data()
    x = rng.standard_normal(aff.n)
    H = np.zeros(int(hoff[-1]))
    K.fill_h(np.concatenate(([1.0], x)), fill, H)
    n_phi = aff.uncertainty.n_phi
    for b, c in enumerate(aff.coeffs):
        m = sizes[b]
        iu = np.triu_indices(m)
        full = c[:, 0] + np.tensordot(x, c[:, 1:], axes=(0, 1))  # (n_phi, m, m)
        mine = H[hoff[b]:hoff[b + 1]].reshape(-1, n_phi).T  # entry-major, φ innermost
        np.testing.assert_allclose(mine, full[:, iu[0], iu[1]], rtol=1e-13, atol=1e-13)


_JIT_PROBE = """
import json, numpy as np, cvxpy as cp, robustlmi as rl
from robustlmi import kernels
P = cp.Variable((2, 2), symmetric=True)
d = cp.Parameter()
A = np.array([[-1.0, 1.0], [0.0, -2.0]]) + 0.3 * d * np.eye(2)
aff = rl.RobustLMI([A.T @ P + P @ A + np.eye(2) << 0], {d: rl.Uniform(-1, 1)}).compile()
rl.ellipsoid(aff, np.zeros(3), 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=0, max_iter=20)
print(json.dumps([kernels.jit_seconds(), kernels.compiled_kernels()]))
"""


@pytest.mark.slow
def test_compiled_kernels_and_jit_seconds_tell_a_cold_run_from_a_warm_one(tmp_path):
    """An empty numba cache: the ellipsoid's kernels are compiled (once each) and the compile
    time is counted; the same cache again: nothing is compiled and no time is counted."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path),
               PYTHONPATH=str(Path(K.__file__).resolve().parents[1]))
    runs = [json.loads(subprocess.run([sys.executable, "-c", _JIT_PROBE], env=env, check=True,
                                      capture_output=True, text=True).stdout)
            for _ in range(2)]
    (cold_s, cold), (warm_s, warm) = runs
    assert cold_s > 0 and cold["run_batch"] == 1 and cold["max_eigenvalue"] == 1
    assert all(v == 1 for v in cold.values())  # one type specialisation each
    assert warm == {} and warm_s == 0.0
