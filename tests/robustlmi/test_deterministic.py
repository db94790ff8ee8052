"""Nominal, vertex, grid and scenario SDPs with Clarabel; bisection; the comparison table."""

import math

import cvxpy as cp
import numpy as np
import pytest

import robustlmi as rl


def test_vertex_solution_certifies_vertices_and_interior(make_lyapunov):
    problem, P, _ = make_lyapunov()
    res = problem.solve_vertices(cp.Minimize(cp.trace(P)))
    assert res.status == "optimal" and res.success
    aff = problem.compile()
    lam = aff.block_max_eigenvalues(res.x, aff.uncertainty.vertices())
    assert np.all(lam <= -rl.DEFAULT_MARGIN + 1e-7)
    # affine in Δ: the vertices certify the whole box
    inside = aff.uncertainty.sample(1000, rng=0)
    assert np.all(aff.max_eigenvalue(res.x, inside).lam < 0)
    assert res.n_blocks == 2 + 1 and res.n_scenarios == 2  # P > I (Δ-free) imposed once
    assert res.solve_time > 0 and res.iterations is not None


def test_scenario_solution_satisfies_its_samples(make_lyapunov):
    problem, P, _ = make_lyapunov()
    res = problem.solve_scenario(40, cp.Minimize(cp.trace(P)), rng=4)
    assert res.success and res.seed == 4
    aff = problem.compile()
    deltas = aff.uncertainty.sample(40, rng=4)  # the same stream
    assert np.all(aff.max_eigenvalue(res.x, deltas).lam <= -rl.DEFAULT_MARGIN + 1e-7)


def test_grid_includes_vertices_so_it_is_at_least_as_conservative(make_lyapunov):
    problem, P, _ = make_lyapunov()
    vert = problem.solve_vertices(cp.Minimize(cp.trace(P)))
    grid = problem.solve_grid(5, cp.Minimize(cp.trace(P)))
    nom = problem.solve_nominal(cp.Minimize(cp.trace(P)))
    assert grid.value == pytest.approx(vert.value, rel=1e-5)  # affine in Δ: vertices suffice
    assert nom.value < vert.value


def test_scenario_sample_size_campi_garatti():
    assert rl.scenario_sample_size(0.1, 1e-5, 10) == 285
    assert rl.scenario_sample_size(0.01, 1e-5, 10) == 2942
    from scipy import stats

    N = rl.scenario_sample_size(0.05, 1e-3, 7)
    assert stats.binom.cdf(6, N, 0.05) <= 1e-3 < stats.binom.cdf(6, N - 1, 0.05)


def test_lovasz_theta_of_the_pentagon():
    """ϑ(C5) = √5 (Lovász 1979): min λ̄(J + Σ_edges y_e (E_ij + E_ji))."""
    n = 5
    edges = [(i, (i + 1) % n) for i in range(n)]
    y = cp.Variable(len(edges), name="y")
    t = cp.Variable(name="t")
    A = np.ones((n, n)) + sum(
        y[k] * (np.outer(np.eye(n)[i], np.eye(n)[j]) + np.outer(np.eye(n)[j], np.eye(n)[i]))
        for k, (i, j) in enumerate(edges)
    )
    problem = rl.RobustLMI([A - t * np.eye(n) << 0])
    res = problem.solve_nominal(cp.Minimize(t), margin=0.0,
                                solver_options={"tol_gap_rel": 1e-10, "tol_gap_abs": 1e-10})
    assert res.status == "optimal"
    assert res.value == pytest.approx(math.sqrt(5), rel=1e-5)


def _first_order_hinf(a_low: float, a_high: float):
    """‖1/(s + a)‖∞ = 1/a; robust over a ∈ [a_low, a_high]: 1/a_low. Bounded-real LMI."""
    p = cp.Variable((1, 1), symmetric=True, name="p")
    a = cp.Parameter(name="a")
    gamma = cp.Parameter(pos=True, name="gamma", value=1.0)
    brl = cp.bmat([[-2 * a * p, p, np.ones((1, 1))],
                   [p, -gamma * np.ones((1, 1)), np.zeros((1, 1))],
                   [np.ones((1, 1)), np.zeros((1, 1)), -gamma * np.ones((1, 1))]])
    problem = rl.RobustLMI([brl << 0, p >> 0], {a: rl.Uniform(a_low, a_high)})
    return problem, gamma


def test_bisection_brackets_the_closed_form_threshold():
    problem, gamma = _first_order_hinf(1.5, 2.5)  # nominal a = 2, worst a = 1.5
    nom = rl.bisect(problem, 0.1, 10.0, parameter=gamma, method="nominal", rtol=1e-4,
                    margin=1e-9)
    assert nom.low < 1 / 2.0 <= nom.value and nom.converged
    assert nom.value == pytest.approx(0.5, rel=2e-4)
    vert = rl.bisect(problem, 0.1, 10.0, parameter=gamma, method="vertices", rtol=1e-4,
                     margin=1e-9)
    assert vert.low < 1 / 1.5 <= vert.value
    assert all(s.success == (s.value >= vert.value) for s in vert.steps)


def test_vertex_is_an_alias_of_vertices_in_bisect_and_compare(make_lyapunov):
    problem, gamma = _first_order_hinf(1.5, 2.5)
    both = [rl.bisect(problem, 0.1, 10.0, parameter=gamma, method=m, rtol=1e-3, margin=1e-9)
            for m in ("vertices", "vertex")]
    assert both[0].value == both[1].value and len(both[0].steps) == len(both[1].steps)
    lyap, P, _ = make_lyapunov()
    table = rl.compare(lyap, methods=("vertex",), objective=cp.Minimize(cp.trace(P)), rng=0,
                       n_samples=200)
    assert table.row("vertex") is table.row("vertices")
    assert table.row("vertex").method == "vertices" and table.row("vertex").success
    with pytest.raises(rl.errors.InputError, match="vertex"):
        rl.bisect(problem, 0.1, 10.0, parameter=gamma, method="vertexes")


def test_bisection_with_a_callable_expands_the_upper_end():
    res = rl.bisect(lambda v: v >= 37.0, 1.0, 2.0, rtol=1e-6)
    assert res.low < 37.0 <= res.value and res.value == pytest.approx(37.0, rel=1e-6)


def test_infeasible_and_unbounded_are_statuses_not_exceptions():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    infeasible = rl.RobustLMI([P << -np.eye(2), P >> np.eye(2)])
    res = infeasible.solve_nominal()
    assert res.status == "infeasible" and not res.success and res.x is None
    unbounded = rl.RobustLMI([P << 0])
    res = unbounded.solve_nominal(cp.Minimize(cp.trace(P)))
    assert res.status == "unbounded" and not res.success


def test_feasibility_radius_bounds_x():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    problem = rl.RobustLMI([P << 0])
    res = problem.solve_nominal(cp.Minimize(cp.trace(P)), radius=3.0)
    assert res.success and np.linalg.norm(res.x) <= 3.0 + 1e-6
    assert res.value == pytest.approx(-3.0 * math.sqrt(2), rel=1e-5)


def test_compare_table(make_lyapunov):
    problem, P, _ = make_lyapunov()
    table = rl.compare(problem, methods=("nominal", "vertices", "scenario", "ellipsoid"),
                       objective=cp.Minimize(cp.trace(P)), rng=0, n_samples=2000,
                       ellipsoid_options={"radius": 10.0, "mu": 1e-6})
    md = table.to_markdown()
    assert md.count("\n") == 2 + 4
    vert, nom, ell = table.row("vertices"), table.row("nominal"), table.row("ellipsoid")
    assert vert.probability.p == 1.0 and vert.worst_vertex < 0
    assert nom.worst_vertex > 0 > vert.worst_vertex
    assert ell.status == "feasible" and ell.probability.p >= 0.9
    assert table.row("scenario").n_blocks == 1 + rl.scenario_sample_size(0.1, 1e-3, problem.n)


def test_bisection_restores_the_parameter_value():
    problem, gamma = _first_order_hinf(1.5, 2.5)
    gamma.value = 3.0
    rl.bisect(problem, 0.1, 10.0, parameter=gamma, method="nominal", rtol=1e-2)
    assert gamma.value == 3.0


def test_bisection_respects_max_steps_while_expanding_and_does_not_retry_the_lower_end():
    calls = []

    def never(v):
        calls.append(v)
        return False

    res = rl.bisect(never, 1.0, 2.0, max_steps=3)
    assert res.value is None and len(calls) == 3
    calls.clear()
    res = rl.bisect(lambda v: calls.append(v) or v >= 3.0, 1.0, 2.0, rtol=0.3)
    assert calls[:2] == [2.0, 4.0] and calls.count(2.0) == 1


# ----------------------------------------------------------------------- size refusals
@pytest.fixture
def no_enumeration(monkeypatch):
    """Make enumerating or sampling Δ fail loudly: a refusal must come before it."""
    def forbidden(*args, **kwargs):
        raise AssertionError("Δ enumerated before the size check")

    for name in ("grid", "vertices", "sample"):
        monkeypatch.setattr(rl.UncertaintySet, name, forbidden)


def test_huge_grid_and_scenario_sdps_are_refused_before_any_work(make_lyapunov, no_enumeration):
    problem, _, _ = make_lyapunov()
    with pytest.raises(rl.TooLargeError, match=r"solve_grid\(k=4000000\).*at each of 4,000,000 "
                                               r"Δ.*MAX_MEMORY_BYTES"):
        problem.solve_grid(4_000_000)
    with pytest.raises(rl.TooLargeError, match=r"solve_scenario\(100,000,000, strategy='full'"
                                               r"\).*at least"):
        problem.solve_scenario(10**8, rng=0, strategy="full")
    with pytest.raises(rl.TooLargeError, match=r"solve_scenario\(100,000,000,000, "
                                               r"strategy='generation'\)"):
        problem.solve_scenario(10**11, rng=0)  # "auto" chooses generation; its samples refused


def test_vertices_of_many_parameters_are_refused_before_any_work(no_enumeration):
    P = cp.Variable((2, 2), symmetric=True, name="P")
    a = cp.Parameter(40, name="a")
    problem = rl.RobustLMI([P + cp.sum(a) * np.eye(2) / 40 << 0], {a: rl.Uniform(-1, 1)})
    with pytest.raises(rl.TooLargeError, match=r"2\^40 vertices"):
        problem.solve_vertices()


def test_enumerating_too_many_points_is_refused():
    a = cp.Parameter(40, name="a")
    unc = rl.UncertaintySet({a: rl.Uniform(-1, 1)})
    with pytest.raises(rl.TooLargeError, match=r"vertices: 2\^40 vertices"):
        unc.vertices()
    with pytest.raises(rl.TooLargeError, match=r"grid\(k=3\): 3\^40 points"):
        unc.grid(3)
    with pytest.raises(rl.TooLargeError, match=r"MAX_SAMPLE_SIZE"):
        unc.sample(10**13)
    with pytest.raises(rl.TooLargeError, match=r"sample: 1,000,000,000,000 samples"):
        unc.sample(10**12)


def test_the_limits_can_be_lowered_and_raised(make_lyapunov, monkeypatch):
    problem, P, _ = make_lyapunov()
    monkeypatch.setattr(rl.limits, "MAX_MEMORY_BYTES", 1000)
    with pytest.raises(rl.TooLargeError, match=r"MAX_MEMORY_BYTES = 1000 bytes"):
        problem.solve_nominal()
    monkeypatch.setattr(rl.limits, "MAX_MEMORY_BYTES", 2**40)
    monkeypatch.setattr(rl.limits, "MAX_SECONDS", 1e-9)
    with pytest.raises(rl.TooLargeError, match=r"MAX_SECONDS"):
        problem.solve_vertices()
    monkeypatch.setattr(rl.limits, "MAX_SECONDS", 3600.0)
    assert problem.solve_vertices(cp.Minimize(cp.trace(P))).success


def test_sizes_of_real_work_pass_the_default_limits():
    from robustlmi import testproblems

    sp = testproblems.lpv_bounded_real(8, 0, gamma=3.0)  # 256 vertices: a few seconds' SDP
    sp.problem.check_sdp_size("vertices", 2**8)
    with pytest.raises(rl.TooLargeError):
        sp.problem.check_sdp_size("vertices", 2**30)


def test_delta_free_blocks_imposed_once_give_the_same_optimum(make_lyapunov):
    """The deduplicated vertex SDP against every block written out at both vertices."""
    problem, P, d_param = make_lyapunov()
    objective = cp.Minimize(cp.trace(P))
    once = problem.solve_vertices(objective, solver_options={"tol_gap_rel": 1e-9})
    tau, eye = rl.DEFAULT_MARGIN, np.eye(3)
    repeated = []
    lyap = problem.blocks[0].args[0]  # −(A(d)ᵀP + PA(d) + I), affine in the parameter d
    for d in (-1.0, 1.0):  # the unoptimised path: P > I once per vertex as well
        d_param.value = d
        fixed = cp.Constant(0.0) + _frozen(lyap, d_param)
        repeated += [fixed >> tau * eye, P - eye >> tau * eye]
    direct = cp.Problem(objective, repeated)
    direct.solve(solver=cp.CLARABEL, tol_gap_rel=1e-9)
    assert once.n_blocks == 3 and len(repeated) == 4
    assert once.value == pytest.approx(direct.value, rel=1e-7)


def _frozen(expr, param):
    """``expr`` with ``param`` replaced by a constant of its current value."""
    if expr is param:
        return cp.Constant(param.value)
    if not expr.args:
        return expr
    return expr.copy([_frozen(arg, param) for arg in expr.args])
