"""Synthetic test problems: sizes, structure, documented feasibility, input errors."""

import numpy as np
import pytest

import robustlmi as rl
from robustlmi import testproblems as tp


def test_f16_sized_has_the_f16_size_and_structure():
    sp = tp.f16_sized(0, gamma=3.57)  # γ given: no SDP needed
    prob = sp.problem
    assert prob.n == 110 and len(prob.blocks) == 21
    sizes = [b.args[0].shape[0] for b in prob.blocks]
    assert all(15 <= m <= 20 for m in sizes[:-1]) and sizes[-1] == 20
    assert set(sp.variables) == {"R", "S"} and sp.parameter.shape == ()
    assert np.isnan(sp.gamma_min) and sp.objective is None
    # same seed, same data; another seed, other data
    a, b, c = tp.f16_sized_plants(1), tp.f16_sized_plants(1), tp.f16_sized_plants(2)
    assert np.array_equal(a[0].A0, b[0].A0) and not np.array_equal(a[0].A0, c[0].A0)
    assert np.count_nonzero(np.any(a[0].A1 != 0, axis=1)) == 1  # Δ moves one row of A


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
    assert res.status == "optimal"
    aff = sp.problem.compile()  # Δ affine: the vertices certify the box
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


def test_not_exported_from_the_package():
    assert not hasattr(rl, "f16_sized") and "testproblems" not in rl.__all__
