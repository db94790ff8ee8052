"""Monte Carlo probability of feasibility against closed forms."""

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

import robustlmi as rl


def _scalar_problem(low=-1.0, high=1.0):
    """F(y, Δ) = Δ − y ≺ 0: feasible iff Δ < y, so Prob = (y − low)/(high − low)."""
    y = cp.Variable(1, name="y")
    d = cp.Parameter(name="d")
    block = cp.reshape(d - y[0], (1, 1), order="C") << 0
    return rl.RobustLMI([block], {d: rl.Uniform(low, high)}), y, d


@given(st.floats(-0.9, 0.9))
def test_probability_matches_uniform_cdf(y0):
    problem, _, _ = _scalar_problem()
    res = rl.probability_of_feasibility(problem, np.array([y0]), 20_000, rng=1)
    exact = (y0 + 1) / 2
    assert res.low <= exact <= res.high or abs(res.p - exact) < 0.02
    assert res.n == 20_000 and 0 <= res.low <= res.p <= res.high <= 1


def test_normal_distribution_override():
    problem, _, d = _scalar_problem()
    res = rl.probability_of_feasibility(
        problem, np.array([0.3]), 20_000, rng=2,
        distributions={d: rl.TruncatedNormal(0.0, 0.5, -1.0, 1.0)},
    )
    tn = stats.truncnorm(-2, 2, loc=0, scale=0.5)
    assert abs(res.p - tn.cdf(0.3)) < 0.015


def test_clopper_pearson_edges_and_coverage():
    assert rl.clopper_pearson(0, 10) [0] == 0.0
    assert rl.clopper_pearson(10, 10)[1] == 1.0
    lo, hi = rl.clopper_pearson(5, 10)
    assert stats.binom.cdf(5, 10, hi) == pytest.approx(0.025, rel=1e-6)
    assert stats.binom.sf(4, 10, lo) == pytest.approx(0.025, rel=1e-6)


def test_common_sample_and_problem_without_variables():
    d = cp.Parameter(name="d")
    block = cp.reshape(d - 0.5, (1, 1), order="C") << 0  # constant in x: feasible iff Δ < 0.5
    problem = rl.RobustLMI([block], {d: rl.Uniform(-1, 1)})
    samples = np.linspace(-1, 1, 101).reshape(-1, 1)
    res = rl.probability_of_feasibility(problem, np.empty(0), 0, samples=samples)
    assert res.n_feasible == int(np.sum(samples[:, 0] < 0.5)) and res.seed is None
