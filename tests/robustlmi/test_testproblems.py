"""Synthetic test problems: sizes, structure, documented feasibility, input errors."""

import cvxpy as cp
import numpy as np
import pytest

import robustlmi as rl
from robustlmi import testproblems as tp


def test_f16_sized_has_the_f16_size_and_structure():
    sp = tp.f16_sized(0, gamma=3.57)  # γ given: no SDP needed
    prob = sp.problem
    assert prob.n == 110 and len(prob.blocks) == 21
    sizes = [b.args[0].shape[0] for b in prob.blocks]
    assert sizes == [20] * 21
    assert set(sp.variables) == {"R", "S"} and sp.parameter.shape == (1,)
    assert np.isnan(sp.gamma_min) and sp.objective is None
    # same seed, same data; another seed, other data
    a, b, c = tp.f16_sized_plants(1), tp.f16_sized_plants(1), tp.f16_sized_plants(2)
    assert isinstance(a, rl.lpv.GriddedPlant) and a.n_points == 10
    A0 = [p.nominal.A for p in a.plants]
    assert np.array_equal(A0[0], b.plants[0].nominal.A)
    assert not np.array_equal(A0[0], c.plants[0].nominal.A)
    A1 = a.plants[0].deltas[0]["A"]
    assert np.count_nonzero(np.any(A1 != 0, axis=1)) == 1  # Δ moves one row of A
    assert a.plants[0].nominal.n_u == 0 and a.plants[0].nominal.n_y == 0  # no control channel


def _bounded_real_blocks(plants, R, S, delta, gamma):
    """The bounded-real LMIs in R and in S and [[R, I], [I, S]] ≻ 0, written out here."""
    blocks = []
    for plant in plants.plants:
        g = plant.nominal
        A = g.A + delta * plant.deltas[0]["A"]
        B, C, D = g.B1, g.C1, g.D11
        Iz, Iw = np.eye(C.shape[0]), np.eye(B.shape[1])
        AR, SA = A @ R, S @ A
        blocks.append(cp.bmat([[AR + AR.T, R @ C.T, B], [C @ R, -gamma * Iz, D],
                               [B.T, D.T, -gamma * Iw]]) << 0)
        blocks.append(cp.bmat([[SA + SA.T, S @ B, C.T], [B.T @ S, -gamma * Iw, D.T],
                               [C, D, -gamma * Iz]]) << 0)
    nx = plants.plants[0].nominal.n_x
    blocks.append(cp.bmat([[R, np.eye(nx)], [np.eye(nx), S]]) >> 0)
    return blocks


def test_f16_sized_is_the_bounded_real_lmi_written_out():
    """robustlmi.lpv's (13)-(15) without a control input are the bounded-real LMIs: same data."""
    sp = tp.f16_sized(3, gamma=2.5, nx=4, n_grid=3)
    R, S = sp.variables["R"], sp.variables["S"]
    d = cp.Parameter(name="d")
    ref = rl.RobustLMI(_bounded_real_blocks(tp.f16_sized_plants(3, nx=4, n_grid=3), R, S, d, 2.5),
                       {d: rl.Uniform(-1.0, 1.0)}).compile()
    got = sp.problem.compile()
    assert got.n == ref.n == 20
    for a, b in zip(got.coeffs, ref.coeffs, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_inactive_channels_only_add_minus_gamma_eigenvalues():
    plants = tp.f16_sized_plants(0, nx=4, n_grid=1)
    g = plants.plants[0].nominal
    active_w = np.flatnonzero(np.any(g.B1 != 0, axis=0))
    active_z = np.flatnonzero(np.any(g.C1 != 0, axis=1))
    assert 3 <= active_w.size <= 5 and 2 <= active_z.size <= 5
    rng = np.random.default_rng(1)
    R = rng.normal(size=(4, 4))
    R = R + R.T
    gamma = 2.0
    full = np.block([[g.A @ R + R @ g.A.T, R @ g.C1.T, g.B1],
                     [g.C1 @ R, -gamma * np.eye(5), g.D11],
                     [g.B1.T, g.D11.T, -gamma * np.eye(5)]])
    B, C, D = g.B1[:, active_w], g.C1[active_z], g.D11[np.ix_(active_z, active_w)]
    small = np.block([[g.A @ R + R @ g.A.T, R @ C.T, B],
                      [C @ R, -gamma * np.eye(C.shape[0]), D],
                      [B.T, D.T, -gamma * np.eye(B.shape[1])]])
    extra = 10 - active_w.size - active_z.size
    np.testing.assert_allclose(np.linalg.eigvalsh(full),
                               np.sort(np.r_[np.linalg.eigvalsh(small), [-gamma] * extra]),
                               atol=1e-12)


def test_f16_sized_small_nominal_feasible_robust_not():
    sp = tp.f16_sized(0, nx=3, n_grid=2)
    assert sp.problem.n == 12 and len(sp.problem.blocks) == 5
    assert sp.gamma == pytest.approx(1.02 * sp.gamma_min)
    assert sp.problem.solve_nominal().success
    assert sp.problem.solve_vertices().status == "infeasible"


@pytest.mark.parametrize("p", [1, 2, 3])
def test_lpv_bounded_real_robustly_feasible_at_documented_gamma(p):
    sp = tp.lpv_bounded_real(p, 0)
    assert sp.problem.n == 15 and sp.parameter.shape == (p,)
    assert sp.gamma == pytest.approx(1.1 * sp.gamma_min)
    res = sp.problem.solve_vertices(sp.objective)
    # Clarabel 0.11.1 may stop at p = 1 with optimal_inaccurate (same value): the certificate
    # is checked by eigenvalues at the vertices instead of trusting the status word.
    assert res.success
    aff = sp.problem.compile()  # Δ affine: the vertices certify the box
    assert np.all(aff.block_max_eigenvalues(res.x, aff.uncertainty.vertices()) < 0)
    assert rl.probability_of_feasibility(aff, res.x, 500, rng=1).p == 1.0


def test_lpv_data_is_shared_across_p():
    data = tp.lpv_data(0, 4, nx=3, nw=1, nz=1, n_grid=2)
    assert data.Ak.shape == (2, 4, 3, 3) and data.p_max == 4 and data.nx == 3
    assert np.allclose(np.linalg.norm(data.Ak[0, 0], 2), 0.6)
    one = tp.lpv_bounded_real(1, data=data, gamma=2.0)
    four = tp.lpv_bounded_real(4, data=data, gamma=2.0)
    assert one.problem.n == four.problem.n == 6 and four.parameter.shape == (4,)
    # the default draw for p = 1..8 does not depend on p
    assert np.array_equal(tp.lpv_data(0).A0, tp.lpv_data(0, 8).A0)


def test_input_errors_name_the_argument():
    with pytest.raises(rl.InputError, match="nx"):
        tp.f16_sized_plants(0, nx=0)
    with pytest.raises(rl.InputError, match="rng"):
        tp.f16_sized_plants("seed")
    with pytest.raises(rl.InputError, match="gamma"):
        tp.f16_sized(0, gamma=-1.0)
    with pytest.raises(rl.InputError, match="p must be at most"):
        tp.lpv_bounded_real(3, data=tp.lpv_data(0, 2), gamma=2.0)
    with pytest.raises(rl.InputError, match="data"):
        tp.lpv_bounded_real(1, data={"A0": 1}, gamma=2.0)
    with pytest.raises(rl.InputError, match="p must be a positive"):
        tp.lpv_bounded_real(0, gamma=2.0)
    with pytest.raises(rl.InputError, match="plants must be a GriddedPlant"):
        tp.f16_sized_nominal_gamma([1, 2])
    with pytest.raises(rl.InputError, match="data must be an LPVData"):
        tp.lpv_robust_gamma("data")
    with pytest.raises(rl.InputError, match="gamma"):
        tp.lpv_bounded_real(1, 0, gamma=True)


@pytest.mark.parametrize("build", [
    lambda: tp.f16_sized_plants(0, nx=10**6),
    lambda: tp.f16_sized_plants(0, n_grid=10**9, nx=2),
    lambda: tp.lpv_data(0, 10**9),
    lambda: tp.f16_sized(0, gamma=1.0, nx=150).problem.compile(),  # n = 22,650: would not fit
])
def test_sizes_that_cannot_fit_are_refused(build):
    with pytest.raises(rl.TooLargeError, match="refused before starting"):
        build()


def test_not_exported_from_the_package():
    assert not hasattr(rl, "f16_sized") and "testproblems" not in rl.__all__
