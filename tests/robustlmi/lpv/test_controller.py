"""Controller (16)-(18), the closed loop and (20), and the interpolating LPVController."""

import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from lpv_helpers import gridded_family, random_plant

import robustlmi as rl
from robustlmi.lpv import (
    CouplingFactors,
    GeneralizedPlant,
    LPVController,
    check_lmi20,
    closed_loop,
    hinf_lmis,
    hinf_norm,
    lmi20,
    lyapunov_matrix,
    nominal_hinf,
    probability_lmi20,
    synthesize_controller,
)


def feasible_pair(plants, gamma):
    """(R, S) feasible for (13)-(15) at a fixed γ (analytic-centre-like interior point)."""
    lmis = hinf_lmis(plants, gamma, uncertain=False)
    res = rl.RobustLMI(lmis.blocks).solve_nominal(margin=1e-7)
    assert res.status == "optimal", res.message
    return lmis.unscale(res.variables[lmis.R], res.variables[lmis.S])


@given(seed=st.integers(0, 10_000), factor=st.floats(1.01, 3.0), unstable=st.booleans())
@settings(max_examples=10, deadline=None)
def test_controller_above_optimum_meets_gamma_and_lmi20(seed, factor, unstable):
    plant = random_plant(seed, 3, 2, 1, 2, 1, unstable=unstable)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rl.InaccurateSolutionWarning)
        opt = nominal_hinf(plant, radius=None, verify=False)
    # Without a radius Clarabel can fail outright on a random plant (solver_error, γ None);
    # that is reported in the status and is not what this test is about.
    assume(opt.gamma is not None)
    gamma = factor * opt.gamma
    R, S = feasible_pair(plant, gamma)
    ctrl = synthesize_controller(plant, R, S, gamma)
    cl = closed_loop(plant, ctrl.A[0], ctrl.B[0], ctrl.C[0])
    assert np.max(np.linalg.eigvals(cl.A).real) < 0
    assert hinf_norm(cl.A, cl.B, cl.C, cl.D) <= gamma
    P = lyapunov_matrix(R, S, ctrl.factors)
    assert np.linalg.eigvalsh(P)[0] > 0
    assert np.linalg.eigvalsh(lmi20(cl, P, gamma))[-1] < 0
    # The state-space view agrees with the stored matrices.
    ss = ctrl.statespace(0.0)
    assert np.allclose(ss.A, ctrl.A[0]) and np.allclose(ss.D, 0)


def test_paper_P_for_M_equal_R():
    plant = random_plant(4, 3, 2, 1, 2, 1, unstable=True)
    opt = nominal_hinf(plant, radius=None, verify=False)
    gamma = 1.5 * opt.gamma
    R, S = feasible_pair(plant, gamma)
    Rinv = np.linalg.inv(R)
    M, N = R, Rinv - S
    f = CouplingFactors(M, N, np.linalg.inv(M).T, np.linalg.inv(N), np.ones(3))
    assert np.allclose(M @ N.T, np.eye(3) - R @ S)
    P = lyapunov_matrix(R, S, f)
    paper = np.block([[S, Rinv - S], [Rinv - S, S - Rinv]])
    assert np.allclose(P, paper, atol=1e-9 * np.abs(paper).max())
    # A controller with these factors is a state-space similarity of the SVD one.
    from robustlmi.lpv import controller_matrices

    Ak, Bk, Ck = controller_matrices(plant, R, S, gamma, f)
    ctrl = LPVController([[0.0]], Ak[None], Bk[None], Ck[None], factors=f, gamma=gamma)
    assert check_lmi20(plant, ctrl, R, S).holds.all()


def test_gridded_nominal_design_satisfies_lmi20_everywhere_and_probability():
    gp = gridded_family(n_delta=1)
    opt = nominal_hinf(gp, radius=None, verify=False)
    gamma = 1.3 * opt.gamma
    R, S = feasible_pair(gp, gamma)
    ctrl = synthesize_controller(gp, R, S, gamma)
    nominal = check_lmi20(gp, ctrl, R, S)
    assert nominal.max_eigenvalues.shape == (1, 3)
    assert nominal.holds.all()
    for j, plant in enumerate(gp.nominal()):
        cl = closed_loop(plant, ctrl.A[j], ctrl.B[j], ctrl.C[j])
        assert hinf_norm(cl.A, cl.B, cl.C, cl.D) <= gamma
    # The probability over Δ uses rl.probability_of_feasibility on the same samples
    # as a direct batched evaluation: the two must agree exactly.
    samples = np.random.default_rng(0).uniform(-1, 1, size=(200, 1))
    direct = check_lmi20(gp, ctrl, R, S, deltas=samples).holds.mean()
    prob = probability_lmi20(gp, ctrl, R, S, rl.Uniform(-1, 1), 200, samples=samples)
    assert prob.p == pytest.approx(direct)
    assert prob.low <= prob.p <= prob.high


def test_controller_errors():
    plant = random_plant(4, 3, 2, 1, 2, 1, unstable=True)
    R, S = feasible_pair(plant, 100.0)
    with pytest.raises(rl.InputError, match="gamma must be a positive number"):
        synthesize_controller(plant, R, S, -1.0)
    d11 = GeneralizedPlant(**{**plant.__dict__, "D11": np.ones((2, 2))})
    with pytest.raises(rl.InputError, match="D11 must be zero"):
        synthesize_controller(d11, R, S, 100.0)
    sing = GeneralizedPlant(**{**plant.__dict__, "D12": np.zeros((2, 1))})
    with pytest.raises(rl.InputError, match="D12 must have full column rank"):
        synthesize_controller(sing, R, S, 100.0)
    with pytest.raises(rl.InputError, match="I - R S is singular"):
        synthesize_controller(plant, R, np.linalg.inv(R), 100.0)
    with pytest.raises(rl.InputError, match=r"R must have shape \(3, 3\)"):
        synthesize_controller(plant, np.eye(2), S, 100.0)


def test_d22_loop_shift():
    # With D22 ≠ 0 the loop-shifted controller gives the same closed loop as the
    # D22 = 0 design seen through y - D22 u.
    plant = random_plant(6, 3, 2, 1, 2, 1, unstable=True)
    opt = nominal_hinf(plant, radius=None, verify=False)
    gamma = 1.5 * opt.gamma
    R, S = feasible_pair(plant, gamma)
    shifted = GeneralizedPlant(**{**plant.__dict__, "D22": [[0.7]]})
    c = synthesize_controller(shifted, R, S, gamma)
    cl = closed_loop(shifted, c.A[0], c.B[0], c.C[0])
    assert hinf_norm(cl.A, cl.B, cl.C, cl.D) <= gamma


def _random_controller(points, seed=0, nk=2, ny=1, nu=1):
    rng = np.random.default_rng(seed)
    m = len(points)
    return LPVController(
        points,
        rng.normal(size=(m, nk, nk)),
        rng.normal(size=(m, nk, ny)),
        rng.normal(size=(m, nu, nk)),
        names=("V", "alpha")[: np.shape(points)[1]],
    )


RECT = [[v, a] for v in (160.0, 180.0, 200.0) for a in (20.0, 30.0, 45.0)]
SCATTERED = [
    [160.0, 45.0],
    [170.0, 40.0],
    [180.0, 30.0],
    [190.0, 25.0],
    [200.0, 20.0],
    [175.0, 35.0],
    [165.0, 42.0],
]


@pytest.mark.parametrize("points", [RECT, SCATTERED])
def test_interpolation_hits_grid_points(points):
    ctrl = _random_controller(points)
    assert ctrl.rectangular == (points is RECT)
    A, B, C = ctrl.evaluate_batch(points)
    assert np.allclose(A, ctrl.A) and np.allclose(B, ctrl.B) and np.allclose(C, ctrl.C)


@given(st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=50))
@settings(max_examples=30, deadline=None)
def test_interpolation_reproduces_affine_data_and_batch_matches(uv):
    # Linear interpolation is exact for data affine in ρ, on either kind of grid.
    for points in (RECT, SCATTERED):
        pts = np.array(points)
        G = np.array([[1.0, -2.0], [0.5, 3.0]])
        A = np.array([np.outer(G @ (p / 100.0), [1.0, 2.0]) + 1.0 for p in pts])
        ctrl = LPVController(pts, A, np.zeros((len(pts), 2, 1)), np.zeros((len(pts), 1, 2)))
        if ctrl.rectangular:
            lo, hi = pts.min(0), pts.max(0)
            q = lo + np.array(uv) * (hi - lo)
        else:  # barycentric mixes of the hull's vertices lie inside it
            w = np.array(uv)
            q = np.array([pts[0] * (1 - a) + (pts[4] * (1 - b) + pts[2] * b) * a for a, b in w])
        got, _, _ = ctrl.evaluate_batch(q)
        want = np.array([np.outer(G @ (p / 100.0), [1.0, 2.0]) + 1.0 for p in q])
        assert np.allclose(got, want, atol=1e-9)
        single = ctrl.evaluate(q[0])[0]
        assert np.allclose(single, got[0])


@pytest.mark.parametrize("points", [RECT, SCATTERED])
def test_outside_hull_raises_and_clip_projects(points):
    ctrl = _random_controller(points)
    with pytest.raises(rl.InputError, match=r"outside the hull.*clip=True"):
        ctrl.evaluate([210.0, 30.0])
    A, _, _ = ctrl.evaluate([210.0, 30.0], clip=True)
    inside = [200.0, 30.0] if points is RECT else [195.0, 22.5]
    if points is RECT:
        assert np.allclose(A, ctrl.evaluate(inside)[0])
    assert np.all(np.isfinite(A))


def test_one_dimensional_and_single_point():
    ctrl = _random_controller([[0.0], [1.0], [3.0]])
    A, _, _ = ctrl.evaluate_batch(np.array([0.5, 2.0]))
    assert np.allclose(A[0], 0.5 * (ctrl.A[0] + ctrl.A[1]))
    assert np.allclose(A[1], 0.5 * (ctrl.A[1] + ctrl.A[2]))
    one = _random_controller([[5.0]])
    assert np.allclose(one.evaluate(5.0)[0], one.A[0])
    with pytest.raises(rl.InputError, match="outside the hull"):
        one.evaluate(5.1)
