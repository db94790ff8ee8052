"""Controller reconstructions, the closed loop and (20), and the interpolating LPVController."""

import warnings

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import Phase, assume, example, given, settings
from hypothesis import strategies as st
from lpv_helpers import gridded_family, random_plant

import robustlmi as rl
from robustlmi.lpv import (
    CouplingFactors,
    LPVController,
    check_lmi20,
    closed_loop,
    closed_loop_matrices,
    controller_matrices,
    controller_matrices_explicit,
    controller_matrices_lmi,
    hinf_lmis,
    hinf_norm,
    lmi20,
    lmi_max_eigenvalues,
    loop_shift,
    lyapunov_matrix,
    nominal_hinf,
    probability_lmi20,
    synthesize_controller,
)
from robustlmi.lpv.closedloop import _lmi20, interconnect
from robustlmi.lpv.reconstruction import _sgc_parts, controller_from_hats

# Shrinking a failing synthesis example takes minutes; the failing input is reported as is.
NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)


def feasible_pair(plants, gamma):
    """(R, S) feasible for (13)-(15) at a fixed γ (analytic-centre-like interior point),
    certified by the blocks' eigenvalues in the plant's coordinates. Near the optimum
    Clarabel may stop at reduced accuracy (random plant 10000 at 1.01·γ_opt: one ulp of γ
    turns 'optimal' into 'optimal_inaccurate'); such a pair counts once it is certified."""
    lmis = hinf_lmis(plants, gamma, uncertain=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rl.InaccurateSolutionWarning)
        res = rl.RobustLMI(lmis.blocks).solve_nominal(margin=1e-7)
    assert res.status in (rl.status.OPTIMAL, rl.status.OPTIMAL_INACCURATE), res.message
    R, S = lmis.unscale(res.variables[lmis.R], res.variables[lmis.S])
    assert np.max(lmi_max_eigenvalues(plants, R, S, gamma)) < 0
    return R, S


def _norm(plant, ctrl, j=0):
    cl = closed_loop_matrices(plant, ctrl.A[j], ctrl.B[j], ctrl.C[j], ctrl.D[j])
    return hinf_norm(cl.A, cl.B, cl.C, cl.D)


@given(seed=st.integers(0, 10_000), factor=st.floats(1.01, 3.0), unstable=st.booleans())
@example(seed=10_000, factor=1.0100000000000002, unstable=True)  # ends optimal_inaccurate
@settings(max_examples=10, deadline=None, phases=NO_SHRINK)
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
    for method in ("formulas", "lmi", "explicit"):
        ctrl = synthesize_controller(plant, R, S, gamma, method=method)
        cl = closed_loop_matrices(plant, ctrl.A[0], ctrl.B[0], ctrl.C[0], ctrl.D[0])
        assert np.max(np.linalg.eigvals(cl.A).real) < 0
        assert hinf_norm(cl.A, cl.B, cl.C, cl.D) <= gamma  # the independent check, always
        P = lyapunov_matrix(R, S, ctrl.factors)
        assert np.linalg.eigvalsh(P)[0] > 0
        # (20)'s sign where P is conditioned well enough to decide it: in the example above
        # (cond P = 2.7e8, ‖(20)‖ = 3.4e4) the 'lmi' controller's λ_max is +1.0e-5, 3e-10 of
        # the matrix's size, while its closed-loop norm is 416.75 < γ = 417.97.
        if np.linalg.cond(P) <= 1e7:
            assert np.linalg.eigvalsh(lmi20(cl, P, gamma))[-1] < 0
    # The state-space view agrees with the stored matrices (formulas: D_k = 0).
    ctrl = synthesize_controller(plant, R, S, gamma, method="formulas")
    ss = ctrl.statespace(0.0)
    assert np.allclose(ss.A, ctrl.A[0]) and np.allclose(ss.D, 0)


def test_sgc_form_is_the_congruence_of_lmi20():
    # Θ + Γ G Λ + (Γ G Λ)ᵀ equals diag(Π₁, I, I)ᵀ (20) diag(Π₁, I, I) for the controller
    # rebuilt from G, for any G and any pair with [[R, I], [I, S]] ≻ 0.
    for seed, singular in ((0, ""), (1, "21"), (2, "12"), (3, "1221")):
        p = random_plant(seed, 4, 3, 2, 3, 2, d11=0.5, singular=singular)
        rng = np.random.default_rng(seed)
        R = rng.normal(size=(4, 4))
        R = R @ R.T + 4 * np.eye(4)
        Z = rng.normal(size=(4, 4))
        S = np.linalg.inv(R) + Z @ Z.T
        G = rng.normal(size=(6, 6))
        f = rl.lpv.coupling_factors(R, S)
        F = _lmi20(interconnect(p.matrices(), *controller_from_hats(p, R, S, G, f)),
                   lyapunov_matrix(R, S, f), 1.3, with_gamma=True)
        Pi1 = np.block([[R, np.eye(4)], [f.M.T, np.zeros((4, 4))]])
        T = sla.block_diag(Pi1, np.eye(p.n_d + p.n_e))
        Theta, Gamma, Lam = _sgc_parts(p, S, R, 1.3)
        X = Gamma @ G @ Lam
        assert np.allclose(T.T @ F @ T, Theta + X + X.T, atol=1e-9 * np.abs(F).max())


@pytest.mark.parametrize("singular", ["", "12", "21", "1221"])
def test_lmi_and_explicit_controllers_for_any_plant(singular):
    # D11 ≠ 0, D22 ≠ 0, rank-deficient D12/D21: the closed-loop LMI controllers satisfy (20)
    # strictly and achieve γ (independent norm), with the plant's own D22.
    plant = random_plant(21, 3, 3, 2, 3, 2, unstable=True, d11=0.3, d22=0.4, singular=singular)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rl.InaccurateSolutionWarning)
        opt = nominal_hinf(plant, radius=None)
    gamma = 1.3 * opt.gamma
    R, S = feasible_pair(plant, gamma)
    f = rl.lpv.coupling_factors(R, S)
    builders = [controller_matrices_lmi]
    if not singular:
        builders.append(controller_matrices_explicit)
    for build in builders:
        Ak, Bk, Ck, Dk = build(plant, R, S, gamma, f)
        cl = closed_loop_matrices(plant, Ak, Bk, Ck, Dk)
        assert np.max(np.linalg.eigvals(cl.A).real) < 0
        assert hinf_norm(cl.A, cl.B, cl.C, cl.D) <= gamma * (1 + 1e-9)
        # (20) with P holds for the D22 = 0 design loop (the loop shift keeps the loop).
        design = plant.replace(D22=np.zeros_like(plant.D22))
        K0 = loop_shift(Ak, Bk, Ck, Dk, -plant.D22)
        P = lyapunov_matrix(R, S, f)
        lam = np.linalg.eigvalsh(lmi20(closed_loop_matrices(design, *K0), P, gamma))
        assert lam[-1] < 0


def test_loop_shift_keeps_the_loop():
    # A controller designed for D22 = 0, shifted for D22, gives the plant with D22 the same
    # closed loop (identical transfer function d -> e at any frequency).
    plant = random_plant(5, 3, 2, 2, 2, 2, d22=0.5)
    design = plant.replace(D22=np.zeros((2, 2)))
    rng = np.random.default_rng(1)
    K0 = (rng.normal(size=(3, 3)) - 3 * np.eye(3), rng.normal(size=(3, 2)),
          rng.normal(size=(2, 3)), 0.3 * rng.normal(size=(2, 2)))
    a = closed_loop_matrices(design, *K0)
    b = closed_loop_matrices(plant, *loop_shift(*K0, plant.D22))
    for w in (0.0, 0.3, 2.0, 40.0):
        Ga = a.C @ np.linalg.solve(1j * w * np.eye(6) - a.A, a.B) + a.D
        Gb = b.C @ np.linalg.solve(1j * w * np.eye(6) - b.A, b.B) + b.D
        assert np.allclose(Ga, Gb)


def test_closed_loop_statespace_matches_matrices_and_names():
    control = pytest.importorskip("control")
    plant = random_plant(8, 3, 2, 1, 2, 1, d22=0.2)
    rng = np.random.default_rng(0)
    K = control.ss(-np.eye(2), rng.normal(size=(2, 1)), rng.normal(size=(1, 2)), [[0.1]])
    cl = closed_loop(plant, K)
    ref = closed_loop_matrices(plant, K.A, K.B, K.C, K.D)
    assert np.allclose(cl.A, ref.A) and np.allclose(cl.D, ref.D)
    assert list(cl.input_labels) == list(plant.d_names)
    assert list(cl.output_labels) == list(plant.e_names)
    # python-control's own interconnection of the same loop gives the same transfer function.
    P = plant.to_statespace()
    lft = P.lft(K, nu=plant.n_u, ny=plant.n_y)
    for w in (0.1, 1.0, 10.0):
        assert np.allclose(cl(1j * w), lft(1j * w))
    with pytest.raises(rl.InputError, match="controller must have 1 inputs"):
        closed_loop(plant, control.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]]))
    with pytest.raises(rl.InputError, match="rho and rate must be None"):
        closed_loop(plant, K, 0.5)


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
    Ak, Bk, Ck = controller_matrices(plant, R, S, gamma, f)
    ctrl = LPVController([[0.0]], Ak[None], Bk[None], Ck[None], factors=f, gamma=gamma)
    assert check_lmi20(plant, ctrl, R, S).holds.all()


def test_gridded_nominal_design_satisfies_lmi20_everywhere_and_probability():
    gp = gridded_family(n_delta=1)
    opt = nominal_hinf(gp, radius=None, verify=False)
    gamma = 1.3 * opt.gamma
    R, S = feasible_pair(gp, gamma)
    for method in ("formulas", "lmi"):
        ctrl = synthesize_controller(gp, R, S, gamma, method=method)
        nominal = check_lmi20(gp, ctrl, R, S)
        assert nominal.max_eigenvalues.shape == (1, 3)
        assert nominal.holds.all()
        for j, plant in enumerate(gp.nominal()):
            assert _norm(plant, ctrl, j) <= gamma
            assert hinf_norm(closed_loop(plant, ctrl, gp.points[j])) == pytest.approx(
                _norm(plant, ctrl, j), rel=1e-12
            )
        # The probability over Δ uses rl.probability_of_feasibility on the same samples
        # as a direct batched evaluation: the two must agree exactly.
        samples = np.random.default_rng(0).uniform(-1, 1, size=(200, 1))
        direct = check_lmi20(gp, ctrl, R, S, deltas=samples).holds.mean()
        prob = probability_lmi20(gp, ctrl, R, S, rl.Uniform(-1, 1), 200, samples=samples)
        assert prob.p == pytest.approx(direct)
        assert prob.low <= prob.p <= prob.high


def test_lmi20_affine_in_delta_with_feedthrough():
    # With D_k ≠ 0 the coefficients of Δ come from differences of loops; they must
    # reproduce (20) at any Δ exactly (affine), and the probability path must agree.
    gp = gridded_family(n_delta=2)
    opt = nominal_hinf(gp, radius=None, verify=False)
    gamma = 1.3 * opt.gamma
    R, S = feasible_pair(gp, gamma)
    ctrl = synthesize_controller(gp, R, S, gamma, method="lmi")
    assert ctrl.has_feedthrough
    deltas = np.random.default_rng(3).uniform(-1, 1, size=(5, 2))
    check = check_lmi20(gp, ctrl, R, S, deltas=deltas)
    P = lyapunov_matrix(R, S, ctrl.factors)
    for q, d in enumerate(deltas):
        for j, plant in enumerate(gp.plants):
            direct = lmi20(closed_loop_matrices(plant.at(d), ctrl.A[j], ctrl.B[j], ctrl.C[j],
                                                ctrl.D[j]), P, gamma)
            assert check.max_eigenvalues[q, j] == pytest.approx(
                np.linalg.eigvalsh(direct)[-1], rel=1e-8, abs=1e-8 * np.abs(direct).max()
            )


def test_controller_errors():
    plant = random_plant(4, 3, 2, 1, 2, 1, unstable=True)
    R, S = feasible_pair(plant, 100.0)
    with pytest.raises(rl.InputError, match="gamma must be a positive number"):
        synthesize_controller(plant, R, S, -1.0)
    d11 = plant.replace(D11=np.ones((2, 2)))
    with pytest.raises(rl.InputError, match="D11 must be zero"):
        synthesize_controller(d11, R, S, 100.0, method="formulas")
    sing = plant.replace(D12=np.zeros((2, 1)))
    with pytest.raises(rl.InputError, match="D12 must have full column rank"):
        synthesize_controller(sing, R, S, 100.0, method="formulas")
    with pytest.raises(rl.InputError, match="I - R S is singular"):
        synthesize_controller(plant, R, np.linalg.inv(R), 100.0)
    with pytest.raises(rl.InputError, match=r"R must have shape \(3, 3\)"):
        synthesize_controller(plant, np.eye(2), S, 100.0)
    with pytest.raises(rl.InputError, match="method must be one of"):
        synthesize_controller(plant, R, S, 100.0, method="magic")


def test_d22_loop_shift():
    # With D22 ≠ 0 the loop-shifted controller gives the same closed loop as the
    # D22 = 0 design seen through y - D22 u.
    plant = random_plant(6, 3, 2, 1, 2, 1, unstable=True)
    opt = nominal_hinf(plant, radius=None, verify=False)
    gamma = 1.5 * opt.gamma
    R, S = feasible_pair(plant, gamma)
    shifted = plant.replace(D22=[[0.7]])
    for method in ("formulas", "lmi"):
        c = synthesize_controller(shifted, R, S, gamma, method=method)
        assert _norm(shifted, c) <= gamma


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


def test_feedthrough_names_and_statespace():
    control = pytest.importorskip("control")
    rng = np.random.default_rng(4)
    pts = [[0.0], [1.0]]
    ctrl = LPVController(
        pts, rng.normal(size=(2, 2, 2)), rng.normal(size=(2, 2, 1)), rng.normal(size=(2, 1, 2)),
        names=("q",), D=rng.normal(size=(2, 1, 1)), input_names=("alpha",), output_names=("de",),
    )
    assert ctrl.has_feedthrough and ctrl.D.shape == (2, 1, 1)
    ss = ctrl.statespace(0.25, rate=[0.0])
    assert isinstance(ss, control.StateSpace)
    assert np.allclose(ss.D, 0.75 * ctrl.D[0] + 0.25 * ctrl.D[1])
    assert list(ss.input_labels) == ["alpha"] and list(ss.output_labels) == ["de"]
    A, _, _, D = ctrl.evaluate_batch([[0.0], [1.0]], feedthrough=True)
    assert np.array_equal(D, ctrl.D) and np.array_equal(A, ctrl.A)
    assert len(ctrl.evaluate_batch([[0.5]])) == 3  # (A, B, C) unless feedthrough=True
    with pytest.raises(rl.InputError, match="rho is required"):
        ctrl.statespace()
    with pytest.raises(rl.InputError, match="rate must have 1 entries"):
        ctrl.statespace(0.5, rate=[0.0, 1.0])
    with pytest.raises(rl.InputError, match=r"D must have shape \(2, 1, 1\)"):
        LPVController(pts, ctrl.A, ctrl.B, ctrl.C, D=np.zeros((2, 2, 2)))
    one = LPVController([[3.0]], ctrl.A[:1], ctrl.B[:1], ctrl.C[:1], D=ctrl.D[:1])
    assert np.allclose(one.statespace().A, ctrl.A[0])


def test_scattered_grid_points_are_returned_exactly():
    ctrl = _random_controller(SCATTERED)
    A, B, C = ctrl.evaluate_batch(SCATTERED)
    assert np.array_equal(A, ctrl.A) and np.array_equal(B, ctrl.B) and np.array_equal(C, ctrl.C)


def test_iosystem_runs_the_scheduled_controller():
    control = pytest.importorskip("control")
    rng = np.random.default_rng(2)
    pts = [[0.0], [1.0]]
    A = np.stack([-np.eye(2) - 0.1 * rng.random((2, 2)) for _ in pts])
    ctrl = LPVController(pts, A, rng.normal(size=(2, 2, 1)), rng.normal(size=(2, 1, 2)),
                         D=rng.normal(size=(2, 1, 1)), names=("rho",))
    sys = ctrl.iosystem()
    assert list(sys.input_labels) == ["y[0]", "rho"] and list(sys.output_labels) == ["u[0]"]
    t = np.linspace(0, 5, 501)
    y = np.sin(t)
    # Frozen ρ: the nonlinear I/O system reproduces the LTI controller at that ρ.
    lti = control.forced_response(ctrl.statespace(0.3), t, y)
    nl = control.input_output_response(sys, t, np.vstack([y, 0.3 * np.ones_like(t)]),
                                       solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-12})
    assert np.allclose(nl.outputs, lti.outputs, atol=1e-6)
    # A moving ρ(t) runs too, with ρ outside the grid projected (clip=True).
    moving = control.input_output_response(sys, t, np.vstack([y, 1.5 * np.sin(t)]))
    assert np.all(np.isfinite(moving.outputs))


def test_the_equation_number_names_are_aliases_of_the_descriptive_ones():
    lpv = rl.lpv
    assert lpv.lmi20 is lpv.closed_loop_lmi
    assert lpv.check_lmi20 is lpv.check_closed_loop_lmi
    assert lpv.lmi20_problem is lpv.closed_loop_lmi_problem
    assert lpv.probability_lmi20 is lpv.closed_loop_lmi_probability
