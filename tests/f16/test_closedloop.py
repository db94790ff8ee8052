"""The compiled controller kernels of f16/sim/closedloop.py against NumPy/LAPACK, and their paths.

The stage kernel must give (a) the solution of the interpolated stage system to round-off
(checked against ``numpy.linalg.solve`` on well-conditioned random systems that need
pivoting), and (b) the same numbers, bit for bit, whether a row is computed alone, in a block
of rows that share their grid points (the vectorised load/readout path) or in a mixed block.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from f16.sim.closedloop import _LANES, _output, _rhs_stage, _solve_stage


def _data(seed, m=6, n=5, ny=3, nu=2, K=3, Q=70, same=False, feed=True):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, n, n)) * 10 ** rng.uniform(-1, 3, (m, n, 1))
    B = rng.normal(size=(m, n, ny))
    C = rng.normal(size=(m, nu, n))
    D = rng.normal(size=(m, nu, ny)) if feed else np.zeros((m, nu, 0))
    if same:
        idx = np.tile(rng.choice(m, K, replace=False), (Q, 1))
    else:
        idx = np.array([rng.choice(m, K, replace=False) for _ in range(Q)])
    w = rng.dirichlet(np.ones(K), Q)
    y, r = rng.normal(size=(Q, ny)), rng.normal(size=(Q, n))
    flat = [M.reshape(m, -1) for M in (A, B, C)] + [D.reshape(m, -1)]
    return (A, B, C, D), flat, idx.astype(np.int64), w, y, r


def _interp(M, idx, w):
    return np.einsum("qc,qcij->qij", w, M[idx])


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 10), st.sampled_from([3, 4]),
       st.booleans(), st.booleans())
def test_stage_solve_and_output_match_numpy(seed, n, K, same, feed):
    (A, B, C, D), flat, idx, w, y, r = _data(seed, n=n, K=K, same=same, feed=feed)
    hg = 0.0025
    z, u = np.empty_like(r), np.empty((r.shape[0], 2))
    _solve_stage(idx, w, *flat, n, y, r, hg, z, u)
    M = np.eye(n) - hg * _interp(A, idx, w)
    rhs = r + hg * np.einsum("qij,qj->qi", _interp(B, idx, w), y)
    want = np.linalg.solve(M, rhs[..., None])[..., 0]
    # M = I − hg A(w) is itself computed (differently summed here and in the kernel): its
    # round-off is relative to ‖I‖ + hg‖A(w)‖, which exceeds ‖M‖ when the two cancel, and it
    # reaches the solution through cond(M); likewise r + hg B y when those cancel
    A_w = _interp(A, idx, w)

    def norm(X):
        return np.linalg.norm(X, ord=np.inf, axis=(1, 2))

    cond = np.linalg.cond(M, p=np.inf) * (1.0 + hg * norm(A_w)) / norm(M)
    terms = np.abs(r) + hg * np.einsum("qij,qj->qi", np.abs(_interp(B, idx, w)), np.abs(y))
    reach = norm(np.linalg.inv(M)) * terms.max(axis=1)
    scale = np.maximum(np.max(np.abs(want), axis=1), reach)
    err = np.max(np.abs(z - want), axis=1) / scale
    assert np.all(err <= 1e-13 * cond), (err.max(), cond.max())
    u_want = np.einsum("qij,qj->qi", _interp(C, idx, w), z)
    if feed:
        u_want += np.einsum("qij,qj->qi", _interp(D, idx, w), y)
    np.testing.assert_allclose(u, u_want, rtol=1e-12, atol=1e-12 * np.abs(u_want).max())
    # the explicit stage and the readout alone
    fz, u2 = np.empty_like(r), np.empty_like(u)
    _rhs_stage(idx, w, *flat, n, r, y, fz, u2)
    f_want = np.einsum("qij,qj->qi", _interp(A, idx, w), r) + np.einsum(
        "qij,qj->qi", _interp(B, idx, w), y)
    np.testing.assert_allclose(fz, f_want, rtol=1e-12, atol=1e-12 * np.abs(f_want).max())
    u3 = np.empty_like(u)
    _output(idx, w, flat[2], flat[3], n, z, y, u3)
    np.testing.assert_array_equal(u3, u)


@pytest.mark.parametrize("same", [True, False])
def test_a_row_gives_the_same_bits_alone_and_in_any_block(same):
    """Blocks of rows sharing their grid points (vectorised path), mixed blocks and a partial
    last block (row path): every row equals its own one-row run exactly."""
    n = 10
    Q = 2 * _LANES + 5
    _, flat, idx, w, y, r = _data(3, m=10, n=n, ny=4, Q=Q, same=same)
    z, u = np.empty_like(r), np.empty((Q, 2))
    _solve_stage(idx, w, *flat, n, y, r, 0.0025, z, u)
    fz, ue = np.empty_like(r), np.empty((Q, 2))
    _rhs_stage(idx, w, *flat, n, r, y, fz, ue)
    for q in range(Q):
        z1, u1 = np.empty((1, n)), np.empty((1, 2))
        sl = slice(q, q + 1)
        _solve_stage(idx[sl], w[sl], *flat, n, y[sl], r[sl], 0.0025, z1, u1)
        np.testing.assert_array_equal(z1[0], z[q])
        np.testing.assert_array_equal(u1[0], u[q])
        _rhs_stage(idx[sl], w[sl], *flat, n, r[sl], y[sl], z1, u1)
        np.testing.assert_array_equal(z1[0], fz[q])
        np.testing.assert_array_equal(u1[0], ue[q])
