"""The LMI path's min-γ passes: one SDP where pass 1 converged, tested equal to the path
it replaced (issue 23, item 2).

The replaced path (``design._min_gamma(..., every_pass=True)``) re-solved pass 1 with raised
margins until its pair passed the check of (13)-(15) and always ran the balanced passes.
The new one solves pass 1 once, certifies a pair that misses the check by the solver's
tolerance with a scaled pair (no SDP), and runs the balanced passes only where pass 1 did
not converge. Both are compared on the benchmark plants: the same γ_min to the verify
tolerance (1e-3; measured within 1e-4), every pair checked by eigenvalues, every
controller by an independent closed-loop H∞ norm (python-control's ``lft``).
"""

import functools

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lpv_helpers import gridded_family, independent_norms, quiet, random_plant

import robustlmi as rl
from robustlmi.lpv import design, hinfsyn
from robustlmi.lpv import example_plants as ex

pytest.importorskip("control")

STEPS = (1e-6, 1e-3, 0.5)


def replaced(monkeypatch):
    """hinfsyn with the min-γ passes of the path this replaced."""
    monkeypatch.setattr(design, "_min_gamma", functools.partial(design._min_gamma, every_pass=True))


def assert_checked(res, plant):
    """Every controller verified independently, the optimum's pair by eigenvalues."""
    assert res.success, res.message
    norms = independent_norms(plant, res.controller)
    assert np.all(np.isfinite(norms)) and np.all(norms <= res.gamma * (1 + res.check.rtol))
    lam = rl.lpv.lmi_max_eigenvalues(plant, res.R_min, res.S_min, res.gamma_min)
    assert np.all(lam < 0)


# ------------------------------------------------------------------ the scaled certificate
@given(
    seed=st.integers(0, 10_000),
    singular=st.sampled_from(["", "12", "21"]),
    d11=st.sampled_from([0.0, 0.4]),
)
@settings(max_examples=8, deadline=None, derandomize=True)
def test_scaled_pairs_keep_every_lmi_they_satisfy(seed, singular, d11):
    # (cR, cS), (R, cS), (cR, S) at c γ: each of (13)-(15) that holds at (R, S, γ) holds
    # there too; (15) and (13) at an unscaled R only gain (Loewner order).
    plant = random_plant(seed, 4, 3, 2, 3, 2, unstable=True, d11=d11, singular=singular)
    opt = quiet(rl.lpv.nominal_hinf, plant, radius=None)
    if opt.R is None or not opt.verified or opt.gamma <= 1e-6:
        return
    base = rl.lpv.lmi_max_eigenvalues(plant, opt.R, opt.S, opt.gamma)
    for step in STEPS:
        c = 1.0 + step
        for R, S in design._scaled_pairs(opt.R, opt.S, c):
            lam = rl.lpv.lmi_max_eigenvalues(plant, R, S, c * opt.gamma)
            assert np.all(lam < 0)
            assert lam[2] <= base[2] + 1e-12 * max(1.0, abs(base[2]))
            if R is opt.R:
                assert lam[0] <= base[0] + 1e-12 * max(1.0, abs(base[0]))


def test_scaled_pairs_on_a_gridded_plant_with_a_basis():
    gp = gridded_family((0.0, 0.5, 1.0))
    lyap = rl.lpv.lyapunov_basis(
        [(lambda r: 1.0, lambda r: np.zeros(1)), (lambda r: r[0], lambda r: np.ones(1))],
        [(-0.5, 0.5)],
        gp.points,
        gp.names,
    )
    opt = quiet(rl.lpv.nominal_hinf, gp, radius=None, basis=lyap)
    assert opt.verified, opt.message
    for R, S in design._scaled_pairs(opt.R, opt.S, 1.001):
        assert np.all(rl.lpv.lmi_max_eigenvalues(gp, R, S, 1.001 * opt.gamma, basis=lyap) < 0)


@pytest.mark.parametrize("shrink", [1e-9, 1e-7, 1e-5, 1e-2])
def test_scaled_certificate_passes_the_check_or_changes_nothing(shrink):
    # A pair pushed just outside (15): the certificate is either certified by eigenvalues
    # at most 1e-4 above γ, or the point itself, unverified.
    plant = ex.benchmark_plant("SCHERER")
    opt = quiet(rl.lpv.nominal_hinf, plant, radius=None)
    assert opt.verified, opt.message
    R = opt.R - (np.linalg.eigvalsh(opt.R)[0] * shrink) * np.eye(plant.n_x)
    lam = rl.lpv.lmi_max_eigenvalues(plant, R, opt.S, opt.gamma)
    point = rl.lpv.NominalHinfResult(
        gamma=opt.gamma, R=R, S=opt.S, status="optimal", success=True, message="",
        verified=bool(np.all(lam < 0)), lmi_max_eigenvalues=lam,
    )
    out = design._scaled_certificate(plant, point)
    if out.verified:
        assert out.gamma <= opt.gamma * (1 + 1e-4) * (1 + 1e-15)
        assert np.all(rl.lpv.lmi_max_eigenvalues(plant, out.R, out.S, out.gamma) < 0)
    else:
        assert out is point


# ------------------------------------------------------------------ one SDP where it converged
@pytest.mark.parametrize("name", ["REA1", "AC17"])
def test_one_min_gamma_sdp_where_pass_one_converges(name, monkeypatch):
    plant = ex.benchmark_plant(name)
    new = quiet(hinfsyn, plant, path="lmi")
    assert len(new.passes) == 1 and new.status == rl.status.OPTIMAL
    assert "interior" not in new.seconds  # the scaled optimum pair built the controller
    assert_checked(new, plant)
    replaced(monkeypatch)
    old = quiet(hinfsyn, plant, path="lmi")
    assert len(old.passes) >= 2
    assert_checked(old, plant)
    assert new.gamma_min == pytest.approx(old.gamma_min, rel=1e-5)


# ------------------------------------------------------------------ equal to the replaced path
EQUAL = ["AC1", "AC2", "AC4", "AC6", "HE1", "HE2", "DIS2", "SCHERER", "MIXSENS", "ROT"]


@pytest.mark.parametrize("name", EQUAL)
def test_passes_equal_to_the_replaced_path(name, monkeypatch):
    plant = ex.benchmark_plant(name)
    ref, _ = ex.REFERENCE_GAMMA[name]
    new = quiet(hinfsyn, plant, path="lmi")
    replaced(monkeypatch)
    old = quiet(hinfsyn, plant, path="lmi")
    if ref == 0.0:  # infimum 0: both say so
        for res in (new, old):
            assert res.status == rl.status.NOT_RUN and res.gamma_min == 0.0
        return
    for res in (new, old):
        assert_checked(res, plant)
        assert res.gamma_min >= ref * (1 - 1e-6)  # a certified level is above the optimum
    assert new.gamma_min == pytest.approx(old.gamma_min, rel=new.check.rtol)
    assert new.gamma_min == pytest.approx(ref, rel=1e-3)


def test_a_user_radius_keeps_the_margin_resolves():
    # With radius= there are no balanced passes: pass 1 is re-solved with raised margins
    # until its check passes, as before.
    plant = ex.benchmark_plant("HE1")
    res = quiet(hinfsyn, plant, radius=1e4)
    assert len(res.passes) == 1 and res.passes[0].verified
    assert_checked(res, plant)


# ------------------------------------------------------------------ Clarabel without CVXPY
def _both(gp, gamma=None, basis=None):
    """(direct, through CVXPY) solves of min γ, or of feasibility at a fixed γ."""
    from robustlmi.lpv import synthesis as sy

    t = rl.lpv.state_scaling(gp)
    opts = dict(sy.DEFAULT_SOLVER_OPTIONS)
    lmis = sy.hinf_lmis(gp, gamma, uncertain=False, scaling=t, basis=basis)
    minimize = lmis.gamma if gamma is None else None
    direct = sy.clarabel_nominal(rl.RobustLMI(lmis.blocks), minimize, 1e-9, opts)
    objective = None if minimize is None else cp.Minimize(minimize)
    generic = quiet(rl.RobustLMI(lmis.blocks).solve_nominal, objective, margin=1e-9,
                    solver_options=opts)
    return lmis, direct, generic


CASES = ["AC2", "REA1", "AC17", "MIXSENS", "grid", "basis"]


def _case(name):
    if name == "grid":
        return gridded_family((0.0, 0.5, 1.0)), None
    if name == "basis":
        gp = gridded_family((0.0, 0.5, 1.0))
        return gp, rl.lpv.lyapunov_basis(
            [(lambda r: 1.0, lambda r: np.zeros(1)), (lambda r: r[0], lambda r: np.ones(1))],
            [(-0.5, 0.5)], gp.points, gp.names)
    return rl.lpv.as_gridded(ex.benchmark_plant(name)), None


@pytest.mark.parametrize("name", CASES)
def test_direct_clarabel_min_gamma_equals_the_cvxpy_solve(name):
    gp, basis = _case(name)
    lmis, direct, generic = _both(gp, basis=basis)
    # On the grid CVXPY's solve ends optimal_inaccurate at the same γ (to 2e-7)
    assert direct.status == rl.status.OPTIMAL and generic.success
    g_direct, g_generic = direct.variables[lmis.gamma], generic.variables[lmis.gamma]
    assert g_direct == pytest.approx(g_generic, rel=1e-6)
    for sdp in (direct, generic):  # both points satisfy the blocks to the solver's tolerance
        R, S = lmis.unscale(*lmis.values(sdp.variables))
        lam = rl.lpv.lmi_max_eigenvalues(gp, R, S, float(sdp.variables[lmis.gamma]) * (1 + 1e-4),
                                         basis=basis)
        assert np.all(lam < 1e-6)


@pytest.mark.parametrize("name", ["AC2", "grid"])
@pytest.mark.parametrize("factor", [0.5, 1.5])
def test_direct_clarabel_feasibility_equals_the_cvxpy_solve(name, factor):
    gp, _ = _case(name)
    opt = quiet(rl.lpv.nominal_hinf, gp, radius=None)
    lmis, direct, generic = _both(gp, gamma=factor * opt.gamma)
    assert direct.status == generic.status
    assert direct.success == (factor > 1)
    if direct.success:
        for sdp in (direct, generic):
            R, S = lmis.unscale(*lmis.values(sdp.variables))
            assert np.all(rl.lpv.lmi_max_eigenvalues(gp, R, S, factor * opt.gamma) < 0)


@pytest.mark.parametrize("options", [{"tol_gapp_rel": 1e-8}, {"max_iter": "many"}])
def test_direct_clarabel_refuses_bad_solver_options(options):
    with pytest.raises(rl.InputError, match="solver_options"):
        rl.lpv.nominal_hinf(ex.benchmark_plant("AC2"), radius=None, solver_options=options)


# ------------------------------------ the interior pair and the controller LMI without CVXPY
BASIS_ARGS = {
    "basis": [(lambda r: 1.0, lambda r: np.zeros(1)), (lambda r: r[0], lambda r: np.ones(1))],
    "rate_bounds": [(-0.5, 0.5)],
}
INTERIOR = ["MIXSENS", "AC2", "SCHERER", "HE1", "grid", "basis"]


def _interior_inputs(name, monkeypatch):
    """The arguments of ``design._interior_pair`` in hinfsyn's call on a case.

    MIXSENS computes its interior pair (the scaled optimum pair's controllers are stiff);
    on the others it is forced (no controller counts as non-stiff).
    """
    plant = gridded_family((0.0, 0.5, 1.0)) if name in ("grid", "basis") else \
        ex.benchmark_plant(name)
    calls = []
    original = design._interior_pair
    monkeypatch.setattr(design, "_interior_pair",
                        lambda *a, **k: calls.append(a) or original(*a, **k))
    if name != "MIXSENS":
        monkeypatch.setattr(design, "_STIFF", 0.0)
    quiet(hinfsyn, plant, path="lmi", **(BASIS_ARGS if name == "basis" else {}))
    monkeypatch.undo()
    return calls[0]  # (gp_c, gamma_c, bound, opts, basis)


def _trace_problems(gp_c, gamma_c, bound, basis):
    """The interior-pair blocks as `design._interior_pair` states them, and the trace."""
    from robustlmi.lpv import synthesis as sy

    lmis = sy.hinf_lmis(gp_c, gamma_c, uncertain=False, basis=basis)
    parts = design._InteriorParts.build(lmis, basis)
    t = cp.Variable(name="t")
    margins = parts.margin_blocks(t)
    blocks = margins + [M << bound * parts.eye for pair in parts.pairs for M in pair]
    blocks.append(cp.reshape(t, (1, 1), order="F") << 1.0)
    trace = sum(cp.trace(R) + cp.trace(S) for R, S in parts.pairs)
    return lmis, parts, t, rl.RobustLMI(blocks), len(margins), trace


def _rel(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b)


@pytest.mark.parametrize("name", INTERIOR)
def test_direct_least_trace_pair_equals_the_cvxpy_solve(name, monkeypatch):
    # The second interior-pair SDP as the direct path solves it (the first SDP's compiled
    # blocks, the margin blocks only, t held at the margin) against the replaced CVXPY
    # problem (the margin blocks stated at that margin): both succeed with the same pair
    # (measured within 4.1e-6 relative; where one ends optimal_inaccurate, as on the grid
    # and HE1, Clarabel's reduced tolerance 1e-4 is the bound), and the same infeasible
    # status where the margin cannot be met.
    from robustlmi.lpv.synthesis import solve_psd

    gp_c, gamma_c, bound, opts, basis = _interior_inputs(name, monkeypatch)
    t_best = design._interior_pair(gp_c, gamma_c, bound, opts, basis)[2]
    lmis, parts, t, problem, k, trace = _trace_problems(gp_c, gamma_c, bound, basis)
    for margin, expected in ((0.5 * t_best, None), (1e3 * t_best, rl.status.INFEASIBLE)):
        s_d, v_d = solve_psd(problem, trace, opts, "test", only=range(k), fixed={t: margin})
        s_c, v_c = solve_psd(parts.margin_blocks(margin), trace, opts, "test",
                             through_cvxpy=True)
        if expected is not None:
            assert s_d == s_c == expected and v_d is None
            continue
        assert rl.status.is_success(s_d) and rl.status.is_success(s_c) and v_d[t] == margin
        tol = 1e-5 if s_d == s_c == rl.status.OPTIMAL else 1e-4  # Clarabel's reduced tolerance
        for direct, generic in zip(lmis.values(v_d), lmis.values(v_c), strict=True):
            assert _rel(direct, generic) < tol


@pytest.mark.parametrize("name", INTERIOR)
def test_direct_interior_pair_equals_the_cvxpy_path(name, monkeypatch):
    # Both interior-pair SDPs, Clarabel on the assembled data against the same blocks
    # through CVXPY: the same margin t and pair (measured: t within 4.3e-6 relative, the
    # pairs within 7.0e-6; SCHERER's and the grid's solves end optimal_inaccurate, so
    # Clarabel's reduced tolerance 1e-4 is the bound). On HE1 CVXPY's max-margin solve ends
    # 'optimal_inaccurate' 0.34 % below the direct one (0.0046106 against 0.0046263); the
    # direct margin is never the smaller. Both pairs are strictly inside (13)-(15).
    args = _interior_inputs(name, monkeypatch)
    gp_c, gamma_c, _, _, basis = args
    direct = design._interior_pair(*args)
    generic = design._interior_pair(*args, through_cvxpy=True)
    for R, S, _ in (direct, generic):
        assert np.all(rl.lpv.lmi_max_eigenvalues(gp_c, R, S, gamma_c, basis=basis) < 0)
    if name == "HE1":
        assert direct[2] >= generic[2] * (1 - 1e-6)
        return
    assert direct[2] == pytest.approx(generic[2], rel=1e-4)
    assert _rel(direct[0], generic[0]) < 1e-4 and _rel(direct[1], generic[1]) < 1e-4


def test_interior_margin_is_the_largest_one(monkeypatch):
    # The max-margin SDP's objective is scaled (design._MARGIN_OBJECTIVE): unscaled, Clarabel
    # ended 'optimal' at t = 0.01725 on MIXSENS (through CVXPY at 0.01692). The margin found
    # is the largest: a CVXPY feasibility solve of the same blocks at 1.001 t is infeasible,
    # one at 0.999 t feasible.
    from robustlmi.lpv.synthesis import solve_psd

    gp_c, gamma_c, bound, opts, basis = _interior_inputs("MIXSENS", monkeypatch)
    t_best = design._interior_pair(gp_c, gamma_c, bound, opts, basis)[2]
    assert t_best == pytest.approx(0.019608, rel=1e-4)
    _, parts, _, _, _, _ = _trace_problems(gp_c, gamma_c, bound, basis)
    for factor, ok in ((0.999, True), (1.001, False)):
        blocks = parts.margin_blocks(factor * t_best)
        blocks += [M << bound * parts.eye for pair in parts.pairs for M in pair]
        status, _ = solve_psd(blocks, None, opts, "test", through_cvxpy=True)
        assert rl.status.is_success(status) == ok, (factor, status)


@pytest.mark.parametrize("name", ["MIXSENS", "AC2", "grid"])
def test_direct_interior_pair_refuses_a_level_below_the_optimum(name, monkeypatch):
    gp_c, gamma_c, bound, opts, basis = _interior_inputs(name, monkeypatch)
    below = gamma_c * 0.95 / 1.02  # γ̃ = 1.02 γ̃_min
    for through_cvxpy in (False, True):
        with pytest.raises(rl.SolverError, match="no interior pair"):
            design._interior_pair(gp_c, below, bound, opts, basis, through_cvxpy=through_cvxpy)


def _loop_norm(plant, K):
    """Independent closed-loop H∞ norm of (A_k, B_k, C_k, D_k) (python-control's lft)."""
    import control

    ss = control.ss(*K)
    return rl.lpv.hinf_norm(plant.to_statespace().lft(ss, nu=plant.n_u, ny=plant.n_y))


@pytest.mark.parametrize("name", ["MIXSENS", "AC2", "REA1", "grid"])
def test_direct_controller_lmi_equals_the_cvxpy_solve(name):
    # The least-‖G‖_F SDP of the closed-loop LMI (20), Clarabel directly on its closed-form
    # data (lmi20_affine; a second-order cone, as CVXPY states the norm) against CVXPY, at
    # the pair hinfsyn designed with and Clarabel's default settings (1e-8, as hinfsyn
    # calls it): the same controller where both solves end optimal (measured 1.2e-8
    # relative on MIXSENS, whose ‖G‖ is 6e5, 2.4e-10 on AC2, 5.4e-12 on REA1); on the grid
    # some end optimal_inaccurate (on one path or both), measured within 1.1e-5, so
    # Clarabel's reduced tolerance 1e-4 applies there. Every loop is within γ by an
    # independent norm.
    from robustlmi.lpv.reconstruction import controller_matrices_lmi

    gp = gridded_family((0.0, 0.5, 1.0)) if name == "grid" else \
        rl.lpv.as_gridded(ex.benchmark_plant(name))
    res = quiet(hinfsyn, gp, path="lmi", method="lmi")
    assert res.success
    tol = 1e-4 if name == "grid" else 1e-6
    for plant in gp.nominal():
        direct, generic = (controller_matrices_lmi(plant, res.R, res.S, res.gamma,
                                                   through_cvxpy=c) for c in (False, True))
        scale = max(np.linalg.norm(M) for M in generic)
        for a, b in zip(direct, generic, strict=True):
            assert np.linalg.norm(a - b) <= tol * scale
        for K in (direct, generic):
            assert _loop_norm(plant, K) <= res.gamma * (1 + 1e-3)


def test_direct_clarabel_refuses_bad_objectives_and_held_variables():
    from robustlmi.lpv import synthesis as sy

    lmis = sy.hinf_lmis(ex.benchmark_plant("AC2"), 1.0, uncertain=False)
    problem = rl.RobustLMI(lmis.blocks)
    opts = dict(sy.DEFAULT_SOLVER_OPTIONS)
    other = cp.Variable(name="other")
    bad = [
        dict(minimize=cp.trace(lmis.R) + other),  # a variable not in the blocks
        dict(minimize=lmis.gamma * cp.trace(lmis.R)),  # a parameter in the objective
        dict(minimize=None, least_norm=lmis.R),  # least_norm of a symmetric variable
        dict(minimize=None, fixed={lmis.R: 1.0}),  # only scalar variables are held
    ]
    for kwargs in bad:
        minimize = kwargs.pop("minimize")
        with pytest.raises(rl.InputError):
            sy.clarabel_nominal(problem, minimize, 0.0, opts, **kwargs)


@pytest.mark.parametrize("name", INTERIOR)
def test_interior_blocks_assembled_equal_the_generic_compile(name, monkeypatch):
    # The interior-pair blocks' data from the plant matrices (synthesis.interior_affine)
    # against CVXPY's generic compile of the CVXPY blocks (RobustLMI.compile), block by
    # block, to 1e-12 relative in norm (the generic packing orders the variables by first
    # appearance: its columns are matched variable by variable).
    from robustlmi.lpv import synthesis as sy

    gp_c, gamma_c, bound, _, basis = _interior_inputs(name, monkeypatch)
    lmis, _, t, generic, _, _ = _trace_problems(gp_c, gamma_c, bound, basis)
    assembled = sy.interior_affine(gp_c, lmis, bound, t)
    reference = generic.compile()
    where = {s.variable.id: s for s in reference.slots}
    assert sorted(where) == sorted(s.variable.id for s in assembled.slots)
    columns = np.concatenate([[0]] + [1 + np.arange(where[s.variable.id].start,
                                                    where[s.variable.id].stop)
                                      for s in assembled.slots])
    assert len(assembled.coeffs) == len(reference.coeffs)
    for a, b in zip(assembled.coeffs, reference.coeffs, strict=True):
        assert a.shape == b.shape
        assert np.linalg.norm(a - b[:, columns]) <= 1e-12 * max(1.0, np.linalg.norm(b))


@pytest.mark.parametrize("name", ["MIXSENS", "AC2", "HE1"])
def test_controller_lmi_data_in_closed_form_equal_the_generic_compile(name):
    # lmi20_affine against CVXPY's generic compile of the same blocks, to 1e-12 relative.
    from robustlmi.lpv import reconstruction as rc

    plant = ex.benchmark_plant(name)
    res = quiet(hinfsyn, plant, path="lmi")
    Theta, Gamma, Lam = rc._sgc_parts(plant, res.S, res.R, res.gamma)
    thetas = [Theta, Theta - 0.1 * np.eye(Theta.shape[0])]
    G = cp.Variable((plant.n_x + plant.n_u, plant.n_x + plant.n_y), name="G")
    blocks = [lmi << -0.25 * np.eye(Theta.shape[0])
              for lmi in rc._lmi20_blocks(thetas, Gamma, Lam, G)]
    reference = rl.RobustLMI(blocks).compile()
    assembled = rc.lmi20_affine(thetas, Gamma, Lam, G, 0.25)
    assert [(s.start, s.stop) for s in assembled.slots] == \
        [(s.start, s.stop) for s in reference.slots]
    for a, b in zip(assembled.coeffs, reference.coeffs, strict=True):
        assert np.linalg.norm(a - b) <= 1e-12 * max(1.0, np.linalg.norm(b))
