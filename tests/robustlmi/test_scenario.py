"""The scenario program: constraint generation equal to the full SDP, support, risk bound."""

import itertools
import math

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hs
from scipy import special

import robustlmi as rl
from robustlmi import scenario

HYPO = settings(max_examples=6, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])
TIGHT = {"tol_gap_rel": 1e-8, "tol_gap_abs": 1e-8, "tol_feas": 1e-8}


def _eigen_bound(seed: int, p: int, m: int = 4):
    """min t s.t. Σ x_i A_i + Σ_k Δ_k B_k(x) ≼ t I, |x_i| ≤ 1, Δ uniform on [-1, 1]^p."""
    rng = np.random.default_rng(seed)
    x, t, d = cp.Variable(3, name="x"), cp.Variable(name="t"), cp.Parameter(p, name="d")
    sym = [(a + a.T) / 2 for a in rng.standard_normal((3 + 2 * p, m, m))]
    F = sum(x[i] * sym[i] for i in range(3)) + sum(
        d[k] * (sym[3 + 2 * k] + x[1] * sym[4 + 2 * k]) for k in range(p)) - t * np.eye(m)
    blocks = [F << 0, cp.diag(x) - np.eye(3) << 0, -cp.diag(x) - np.eye(3) << 0]
    return rl.RobustLMI(blocks, {d: rl.Uniform(-np.ones(p), np.ones(p))}), cp.Minimize(t)


@HYPO
@given(seed=hs.integers(0, 10**6), p=hs.integers(1, 3), n=hs.integers(15, 120),
       add=hs.integers(1, 12))
def test_generation_reaches_the_full_programs_value(seed, p, n, add):
    problem, objective = _eigen_bound(seed, p)
    full = problem.solve_scenario(n, objective, rng=seed, strategy="full", solver_options=TIGHT)
    gen = problem.solve_scenario(n, objective, rng=seed, strategy="generation", initial=2,
                                 add=add, solver_options=TIGHT)
    assert full.success and gen.success and gen.strategy == "generation"
    assert gen.value == pytest.approx(full.value, rel=1e-6, abs=1e-7)
    aff = problem.compile()
    deltas = aff.uncertainty.sample(n, rng=seed)  # the same N samples
    lam = aff.max_eigenvalue(gen.x, deltas).lam
    assert np.all(lam <= -rl.DEFAULT_MARGIN + 1e-7)  # the final check over all N, redone here
    for res in (full, gen):
        assert 1 <= res.support <= n and res.n_scenarios == n
        assert res.risk_bound == scenario.risk_bound(res.support, n, scenario.DEFAULT_BETA)


def _three_blocks(seed: int, p: int = 2, m: int = 3, keep=(0, 1, 2)):
    """min t s.t. three Δ-dependent blocks Σ x_i A_ij + Σ_k Δ_k B_kj ≼ t I, |x_i| ≤ 1
    (only those of ``keep``)."""
    rng = np.random.default_rng(seed)
    x, t, d = cp.Variable(3, name="x"), cp.Variable(name="t"), cp.Parameter(p, name="d")
    blocks = []
    for j in range(3):
        sym = [(a + a.T) / 2 for a in rng.standard_normal((3 + p, m, m))]
        F = sum(x[i] * sym[i] for i in range(3)) + sum(d[k] * sym[3 + k] for k in range(p))
        if j in keep:
            blocks.append(F - t * np.eye(m) << 0)
    blocks += [cp.diag(x) - np.eye(3) << 0, -cp.diag(x) - np.eye(3) << 0]
    return rl.RobustLMI(blocks, {d: rl.Uniform(-np.ones(p), np.ones(p))}), cp.Minimize(t)


@HYPO
@given(seed=hs.integers(0, 10**6), n=hs.integers(40, 150))
def test_generation_adds_only_violated_blocks_and_reaches_the_full_value(seed, n):
    problem, objective = _three_blocks(seed)
    full = problem.solve_scenario(n, objective, rng=seed, strategy="full", prune=False,
                                  solver_options=TIGHT)
    gen = problem.solve_scenario(n, objective, rng=seed, strategy="generation", initial=1,
                                 add=3, prune=False, solver_options=TIGHT)
    assert full.success and gen.success
    assert gen.value == pytest.approx(full.value, rel=1e-6, abs=1e-7)
    assert full.n_blocks == 3 * n + 2
    assert gen.n_blocks <= 3 * gen.support + 2  # only the violated blocks of a sample
    lam = problem.compile().max_eigenvalue(gen.x, problem.uncertainty.sample(n, rng=seed)).lam
    assert np.all(lam <= -rl.DEFAULT_MARGIN + 1e-7)


def test_solve_at_block_mask_imposes_the_chosen_blocks_only():
    problem, objective = _three_blocks(7)
    deltas = problem.uncertainty.sample(6, rng=1)
    every = problem.solve_at(deltas, objective, solver_options=TIGHT)
    masked = problem.solve_at(deltas, objective, solver_options=TIGHT,
                              blocks=np.ones((6, 5), dtype=bool))
    assert every.value == pytest.approx(masked.value, rel=1e-9) and every.n_blocks == 20
    first = np.zeros((6, 5), dtype=bool)
    first[:, 0] = True
    one = problem.solve_at(deltas, objective, solver_options=TIGHT, blocks=first)
    small, small_objective = _three_blocks(7, keep=(0,))
    alone = small.solve_at(deltas, small_objective, solver_options=TIGHT)
    assert one.n_blocks == 6 + 2 and one.value == pytest.approx(alone.value, rel=1e-7)
    assert one.value <= every.value + 1e-8  # a relaxation
    with pytest.raises(rl.errors.InputError, match="blocks must be a bool array of shape"):
        problem.solve_at(deltas, objective, blocks=np.ones((6, 4), dtype=bool))
    problem, objective = _three_blocks(2)
    gen = problem.solve_scenario(150, objective, rng=2, strategy="generation", initial=1, add=3,
                                 prune=False, solver_options=TIGHT)
    assert gen.success and gen.n_blocks < 3 * gen.support + 2  # some samples' blocks left out


def test_pruned_support_is_a_support_subsample_within_d(make_lyapunov):
    problem, P, _ = make_lyapunov()
    objective = cp.Minimize(cp.trace(P))
    full = problem.solve_scenario(300, objective, rng=3, strategy="full")
    kept = problem.solve_scenario(300, objective, rng=3, strategy="generation", prune=False)
    assert full.strategy == "full" and full.support <= problem.n  # ≤ d support constraints
    assert kept.support >= full.support and kept.risk_bound >= full.risk_bound
    assert full.value == pytest.approx(kept.value, rel=1e-6)
    aff = problem.compile()
    lam = aff.max_eigenvalue(full.x, aff.uncertainty.sample(300, rng=3)).lam
    assert np.all(lam <= -rl.DEFAULT_MARGIN + 1e-7)  # the pruned solution holds at all 300


def test_auto_chooses_by_size_and_the_guard_judges_the_chosen_strategy(make_lyapunov,
                                                                       monkeypatch):
    problem, P, _ = make_lyapunov()
    objective = cp.Minimize(cp.trace(P))
    assert problem.solve_scenario(20, objective, rng=0).strategy == "full"
    monkeypatch.setattr(scenario, "AUTO_FULL_BLOCKS", 10)
    assert problem.solve_scenario(20, objective, rng=0).strategy == "generation"
    _, _, seconds = rl.limits.sdp_cost(problem.compile(), 20_000, 40_000)
    monkeypatch.setattr(rl.limits, "MAX_SECONDS", seconds / 2)  # full refused, rounds fit
    with pytest.raises(rl.TooLargeError, match="strategy='full'"):
        problem.solve_scenario(20_000, objective, rng=0, strategy="full")
    res = problem.solve_scenario(20_000, objective, rng=0, strategy="generation")
    assert res.success and res.support < 20_000


def test_feasibility_problems_report_no_support_and_bad_options_are_refused(make_lyapunov):
    problem, _, _ = make_lyapunov()
    res = problem.solve_scenario(30, rng=0, strategy="generation")
    assert res.success and res.support is None and res.risk_bound is None
    with pytest.raises(rl.InputError, match="strategy"):
        problem.solve_scenario(30, strategy="greedy")
    with pytest.raises(rl.InputError, match="beta"):
        problem.solve_scenario(30, beta=1.5)


def test_infeasible_subset_proves_the_full_program_infeasible(make_lyapunov):
    problem, _, _ = make_lyapunov(shift=1.5)  # A(Δ) unstable at every Δ
    res = problem.solve_scenario(50, rng=0, strategy="generation")
    assert res.status == "infeasible" and not res.success and res.rounds == 1


def test_risk_bound_closed_forms():
    beta = 1e-3
    assert scenario.risk_bound(0, 1, beta) == pytest.approx(1 - beta, rel=1e-12)
    t = (beta / 2 + math.sqrt(beta**2 / 4 + 2 * beta)) / 2  # (β/2)(1 + t) = t²
    assert scenario.risk_bound(0, 2, beta) == pytest.approx(1 - t, rel=1e-12)
    assert scenario.risk_bound(1, 2, beta) == pytest.approx(1 - beta / 4, rel=1e-12)
    assert scenario.risk_bound(7, 7, beta) == 1.0


@pytest.mark.parametrize("n", [10, 40])
def test_risk_bound_against_the_polynomials_roots(n):
    """Independent: the roots of (β/N) Σ C(i,k) t^(i−k) − C(N,k) t^(N−k) by numpy."""
    beta = 1e-4
    for k in range(n):
        coef = np.zeros(n - k + 1)  # coefficient of t^j, j = 0 … N − k
        for i in range(k, n):
            coef[i - k] += beta / n * special.comb(i, k, exact=True)
        coef[n - k] -= special.comb(n, k, exact=True)
        roots = np.polynomial.Polynomial(coef).roots()
        real = roots[(abs(roots.imag) < 1e-9) & (roots.real > 0) & (roots.real < 1)].real
        assert real.size == 1
        assert scenario.risk_bound(k, n, beta) == pytest.approx(1 - real[0], rel=1e-7)


def test_risk_bound_is_monotone_and_finite_at_large_n():
    n, beta = 12_463, 1e-6
    eps = [scenario.risk_bound(k, n, beta) for k in (0, 1, 10, 47, 200, 5000)]
    assert all(0 < a < b < 1 for a, b in itertools.pairwise(eps))
    assert scenario.risk_bound(47, n, 1e-3) < scenario.risk_bound(47, n, 1e-9)
    assert scenario.risk_bound(47, 2 * n, beta) < scenario.risk_bound(47, n, beta)
    # k = 0: (β/N)(1 − t^N)/(1 − t) = t^N, checked at the returned t
    t = 1 - scenario.risk_bound(0, n, beta)
    assert beta / n * (-math.expm1(n * math.log(t))) / (1 - t) == pytest.approx(t**n, rel=1e-6)
