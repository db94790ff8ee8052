"""Ben-Tal & Nemirovski's matrix cube: exactness for rank one, inner approximation, tightness."""

import itertools
import math

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hs

import robustlmi as rl
from robustlmi import cube

TIGHT = {"tol_gap_rel": 1e-10, "tol_gap_abs": 1e-10, "tol_feas": 1e-10}
LOOSE = {"tol_gap_rel": 1e-8, "tol_gap_abs": 1e-8, "tol_feas": 1e-8}
HYPO = settings(max_examples=6, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])


def _min_eig_bound(seed: int, p: int, m: int, rank: int, low, high):
    """min t s.t. Σ x_i A_i + Σ_k Δ_k (B_k + x_0 C_k) ≼ t I, |x_i| ≤ 1 (always feasible).

    B_k and C_k share a column space of dimension ``rank``, so the terms have that rank.
    """
    rng = np.random.default_rng(seed)
    x = cp.Variable(3, name="x")
    t = cp.Variable(name="t")
    d = cp.Parameter(p, name="d")
    sym = [(a + a.T) / 2 for a in rng.standard_normal((3, m, m))]
    terms = []
    for _ in range(p):
        U = rng.standard_normal((m, rank))
        S1, S2 = (np.diag(rng.standard_normal(rank)) for _ in range(2))
        terms.append((U @ S1 @ U.T, U @ S2 @ U.T))
    F = sum(x[i] * sym[i] for i in range(3)) + sum(
        d[k] * (B + x[0] * C) for k, (B, C) in enumerate(terms)) - t * np.eye(m)
    blocks = [F << 0, cp.diag(x) - np.eye(3) << 0, -cp.diag(x) - np.eye(3) << 0]
    problem = rl.RobustLMI(blocks, {d: rl.Uniform(low, high)})
    return problem, cp.Minimize(t), (x, t, d)


def _scaled(problem, d, factor: float, low, high):
    """The same LMI with the box scaled about its centre by ``factor``."""
    c, h = (np.asarray(high) + np.asarray(low)) / 2, (np.asarray(high) - np.asarray(low)) / 2
    return rl.RobustLMI(problem.blocks, {d: rl.Uniform(c - factor * h, c + factor * h)})


@HYPO
@given(seed=hs.integers(0, 10**6), p=hs.integers(1, 3), shift=hs.floats(-1.0, 1.0))
def test_rank_one_terms_give_the_vertex_optimum(seed, p, shift):
    low, high = shift - np.ones(p), shift + np.linspace(0.5, 2.0, p)  # not centred at 0
    problem, objective, _ = _min_eig_bound(seed, p, 4, 1, low, high)
    res = problem.solve_matrix_cube(objective, solver_options=LOOSE)
    vert = problem.solve_vertices(objective, solver_options=LOOSE)
    assert res.success and res.method == "matrix_cube" and res.coverage == rl.status.EXACT
    assert res.rank == (1 if p > 1 else 0) and res.tightness == 1.0
    assert res.value == pytest.approx(vert.value, rel=1e-6, abs=1e-7)


@HYPO
@given(seed=hs.integers(0, 10**6), rank=hs.integers(2, 3))
def test_cube_solution_holds_at_every_vertex_and_is_within_theta(seed, rank):
    low, high = -np.ones(3), np.array([1.0, 2.0, 0.5])
    problem, objective, (_, _, d) = _min_eig_bound(seed, 3, 5, rank, low, high)
    res = problem.solve_matrix_cube(objective, solver_options=TIGHT)
    assert res.success and res.rank == rank  # three terms in the first block
    assert res.tightness == pytest.approx(cube.theta(rank))
    aff = problem.compile()
    lam = aff.max_eigenvalue(res.x, aff.uncertainty.vertices()).lam
    assert np.all(lam <= -rl.DEFAULT_MARGIN + 1e-7)  # an inner approximation
    vert = problem.solve_vertices(objective, solver_options=TIGHT)
    wide = _scaled(problem, d, res.tightness, low, high).solve_vertices(
        objective, solver_options=TIGHT)
    tol = 1e-8 * (1.0 + abs(vert.value))  # above the solver's relative gap tolerance
    assert vert.value <= res.value + tol  # never better than the exact robust optimum
    assert res.value <= wide.value + tol  # Ben-Tal & Nemirovski's tightness theorem


def test_one_term_is_exact_and_blocks_are_counted(make_lyapunov):
    problem, P, _ = make_lyapunov()
    res = problem.solve_matrix_cube(cp.Minimize(cp.trace(P)))
    vert = problem.solve_vertices(cp.Minimize(cp.trace(P)))
    # q = 1: X = −F̃_0 shows the relaxation equals F̃_0 ± F̃_1 ≼ 0, the two vertices
    assert res.value == pytest.approx(vert.value, rel=1e-6)
    assert res.n_blocks == 1 + 2 + 1  # Lyapunov block with one term; P > I has none
    assert res.rank == 0 and res.tightness == 1.0  # one term per block: exact at any rank
    assert set(res.variables) == {P}


def test_derived_parameters_are_over_bounded_or_refused():
    x = cp.Variable(name="x")
    d, d2 = cp.Parameter(name="d"), cp.Parameter(name="d2")
    F = cp.reshape(x - 1 + d + d2, (1, 1), order="C")
    bounded = rl.RobustLMI([F << 0], {d: rl.Uniform(-1, 1),
                                      d2: rl.Derived(lambda v: v**2, of=(d,), bounds=(0, 1))})
    res = bounded.solve_matrix_cube(cp.Maximize(x), margin=0.0, solver_options=TIGHT)
    assert res.coverage == rl.status.OVER_BOUND
    assert res.value == pytest.approx(-1.0, abs=1e-6)  # x ≤ 1 − 1 − 1: both at their maxima
    free = rl.RobustLMI([F << 0], {d: rl.Uniform(-1, 1),
                                   d2: rl.Derived(lambda v: v**2, of=(d,))})
    with pytest.raises(rl.errors.InputError, match="bounds"):
        free.solve_matrix_cube(cp.Maximize(x))


def test_theta_closed_forms_and_bound():
    assert cube.theta(0) == 1.0 and cube.theta(1) == 1.0
    assert cube.theta(2) == pytest.approx(math.pi / 2, rel=1e-8)
    assert cube.theta(4) == pytest.approx(2.0, rel=1e-8)
    assert cube.theta(6) == pytest.approx(3 * math.pi / 4, rel=1e-8)
    assert cube.theta(3) == pytest.approx(1.7348, abs=1e-4)  # Ben-Tal & Nemirovski's table
    values = [cube.theta(k) for k in range(1, 13)]
    assert all(a < b for a, b in itertools.pairwise(values))
    assert all(v <= cube.theta_bound(k) + 1e-12 for k, v in enumerate(values, start=1))


def test_theta_expectation_by_monte_carlo():
    """E|Σ α_i ξ_i²| at the balanced α of μ = 3 (one + , two −) against a sample mean."""
    rng = np.random.default_rng(5)
    xi2 = rng.standard_normal((400_000, 3)) ** 2
    a = 0.5
    sample = np.abs(a * xi2[:, 0] - (1 - a) * xi2[:, 1:].mean(axis=1)).mean()
    assert cube._expected_abs(a, 1, 2) == pytest.approx(sample, rel=5e-3)
