"""The randomized family on one AffineLMI: subgradient and sequential methods against their
formulas, against the ellipsoid, and their guarantees over several seeds."""

import math

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

import robustlmi as rl
from robustlmi import testproblems
from robustlmi.gradient import lipschitz_bound


# ---------------------------------------------------------------- stochastic subgradient
def test_gradient_steps_and_stop_follow_the_formulas(make_lyapunov):
    problem, _, _ = make_lyapunov()
    aff = problem.compile()
    nominal = problem.solve_nominal()
    R, r = 30.0, 0.1
    seen = []
    res = rl.gradient(problem, nominal.variables, R, r, eps=0.9, delta=0.1, rng=2,
                      callback=lambda s: seen.append(s["x"]) and None)
    assert res.status == "feasible" and res.success
    assert res.max_updates == math.floor((R / r) ** 2) + 1
    # the stop: κ(l) feasible samples since the last update
    k_l = rl.kappa(res.updates, 0.9, 0.1)
    assert res.kappa == k_l and np.all(res.history_lambda[-k_l:] < 0)
    assert res.history_update[-k_l - 1] and not res.history_update[-k_l:].any()
    # every step is x − (λ + r‖g‖)/‖g‖² g, with the subgradient (9) of the same sample
    gen = np.random.default_rng(2)
    deltas = aff.uncertainty.sample(256 * (1 + res.iterations // 256), gen)
    x = aff.pack(nominal.variables)
    path = 0.0
    for k in range(res.iterations):
        lam = aff.max_eigenvalue(x, deltas[k:k + 1]).lam[0]
        assert lam == pytest.approx(res.history_lambda[k], abs=1e-10)
        if lam >= 0:
            b = int(res.history_block[k])
            g = aff.subgradient(deltas[k], b, aff.block_eigvec(x, deltas[k], b))
            step = (lam + r * np.linalg.norm(g)) / (g @ g)
            x = x - step * g
            path += step * np.linalg.norm(g)
        np.testing.assert_allclose(seen[k], x, rtol=1e-9, atol=1e-12)
    assert res.path_length == pytest.approx(path, rel=1e-9)
    assert rl.probability_of_feasibility(problem, res.x, 10_000, rng=5).p >= 0.9


def test_gradient_case_2_after_more_than_r2_over_r2_updates(make_lyapunov):
    problem, P, _ = make_lyapunov(shift=1.5)  # unstable on most of the box: no robust solution
    x0 = problem.compile().pack({P: np.eye(3)})
    res = rl.gradient(problem, x0, 5.0, 0.5, eps=0.9, delta=0.1, rng=0)
    assert res.status == "no_solution" and res.updates == res.max_updates == 101
    assert "no ball of radius 0.5" in res.message


def test_gradient_zero_subgradient_proves_infeasibility():
    y = cp.Variable(2, name="y")
    problem = rl.RobustLMI([cp.reshape(y[0] - y[0] + 1.0, (1, 1), order="C") << 0,
                            cp.reshape(y[1], (1, 1), order="C") << 0])
    res = rl.gradient(problem, np.zeros(2), 1.0, 0.1, eps=0.9, delta=0.1, rng=0)
    assert res.status == "no_solution" and "vanishes" in res.message and res.iterations == 1


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"inner_radius": 0.0}, "inner_radius"),
    ({"radius": -1.0}, "radius"),
    ({"radius": 1e10, "inner_radius": 1e-10}, "too large"),
    ({"eps": 1.0}, "eps"),
])
def test_gradient_bad_arguments_are_named(kwargs, match, make_lyapunov):
    problem, _, _ = make_lyapunov()
    args = {"radius": 1.0, "inner_radius": 0.1, "eps": 0.9, "delta": 0.1}
    args.update(kwargs)
    with pytest.raises(rl.InputError, match=match):
        rl.gradient(problem, np.zeros(6), **args)


# ----------------------------------------------------------------------- sequential
@pytest.mark.parametrize(("eps", "delta", "d", "kt"), [(0.9, 0.1, 6, 10), (0.99, 0.01, 15, 5),
                                                       (0.5, 0.3, 1, 1)])
def test_sequential_schedule_follows_its_formulas(eps, delta, d, kt):
    s = rl.sequential_schedule(eps, delta, d, kt)
    weights = np.array([1.0 / k**2 for k in range(1, kt + 1)])
    np.testing.assert_allclose(s.delta_k, delta * weights / weights.sum(), rtol=1e-12)
    assert math.fsum(s.delta_k) == pytest.approx(delta, rel=1e-12)
    final = rl.scenario_sample_size(1 - eps, s.delta_k[-1], d)
    assert s.design == tuple(math.ceil(final * k / kt) for k in range(1, kt + 1))
    assert len(s.validation) == kt - 1
    for M, dk in zip(s.validation, s.delta_k, strict=False):
        assert eps**M <= dk < eps ** (M - 1)  # the smallest M with ε^M ≤ δ_k


def test_sequential_stops_at_the_first_validated_candidate(make_lyapunov):
    problem, _, _ = make_lyapunov()
    nominal = problem.solve_nominal()
    res = rl.sequential(problem, eps=0.9, delta=0.1, x0=nominal.x, rng=0)
    assert res.status == "feasible" and res.guarantee == "validated" and res.success
    k = res.iterations
    assert res.design_samples == list(res.schedule.design[:k])
    assert res.validation_samples == list(res.schedule.validation[:k])
    assert res.validation_failures[-1] == 0 and all(f > 0 for f in res.validation_failures[:-1])
    aff = problem.compile()
    assert rl.probability_of_feasibility(aff, res.x, 10_000, rng=1).p >= 0.9
    again = rl.sequential(problem, eps=0.9, delta=0.1, x0=nominal.x, rng=0)
    np.testing.assert_array_equal(again.x, res.x)


def test_sequential_final_iteration_carries_the_scenario_guarantee(make_lyapunov):
    problem, _, _ = make_lyapunov()
    res = rl.sequential(problem, eps=0.9, delta=0.1, iterations=1, rng=0)
    assert res.status == "feasible" and res.guarantee == "scenario"
    assert res.design_samples == [rl.scenario_sample_size(0.1, 0.1, problem.n)]


def test_sequential_callback_stops(make_lyapunov):
    problem, _, _ = make_lyapunov()
    res = rl.sequential(problem, eps=0.99, delta=0.01, rng=0, callback=lambda s: True)
    assert res.status == "stopped" and res.iterations == 1 and not res.success


def test_sequential_needs_a_robust_lmi(make_lyapunov):
    problem, _, _ = make_lyapunov()
    with pytest.raises(rl.InputError, match="RobustLMI"):
        rl.sequential(problem.compile(), eps=0.9, delta=0.1)


# ---------------------------------------------- the same feasible set as the ellipsoid
def _all_three(problem, x0, radius, seed):
    return {
        "ellipsoid": rl.ellipsoid(problem, x0, radius, eps=0.9, delta=0.1, mu=1e-6, rng=seed,
                                  max_iter=200_000),
        "gradient": rl.gradient(problem, x0, radius, radius / 100, eps=0.9, delta=0.1,
                                rng=seed, max_iter=200_000),
        "sequential": rl.sequential(problem, eps=0.9, delta=0.1, x0=x0, rng=seed),
    }


def test_robustly_feasible_problem_every_method_finds_the_feasible_set():
    sp = testproblems.lpv_bounded_real(1, 0)
    problem = sp.problem
    assert problem.solve_vertices().success  # exact for Δ affine: the robust set is nonempty
    x0 = problem.solve_nominal(sp.objective).x
    aff = problem.compile()
    common = aff.uncertainty.sample(10_000, 7)
    for name, res in _all_three(problem, x0, 10.0, 1).items():
        assert res.status == "feasible", (name, res.message)
        p = rl.probability_of_feasibility(aff, res.x, 0, samples=common)
        assert p.high >= 0.9, name  # consistent with Prob > ε


def test_robustly_infeasible_problem_every_method_finds_no_solution():
    sp = testproblems.f16_sized(0, nx=3, n_grid=2)  # vertex SDP infeasible (exact)
    problem = sp.problem
    x0 = problem.solve_nominal().x
    for name, res in _all_three(problem, x0, 10.0, 0).items():
        assert res.status == "no_solution", (name, res.status, res.message)


def test_every_method_through_compare_and_bisect():
    problem = testproblems.lpv_bounded_real(1, 0).problem
    table = rl.compare(problem, methods=tuple(rl.methods.METHODS), rng=0, n_samples=2000,
                       ellipsoid_options={"radius": 10.0, "mu": 1e-6},
                       gradient_options={"radius": 10.0, "inner_radius": 0.1})
    assert [r.method for r in table.rows] == list(rl.methods.METHODS)
    for row in table.rows:
        assert row.success, (row.method, row.status, row.detail)
    with pytest.raises(rl.InputError, match="method must be one of"):
        rl.compare(problem, methods=("nominal", "annealing"))


def _first_order_hinf():
    """‖1/(s + a)‖∞ = 1/a for a ∈ [1.5, 2.5] uniform: robust γ* = 1/1.5, nominal 1/2."""
    p = cp.Variable((1, 1), symmetric=True, name="p")
    q = cp.Variable((1, 1), symmetric=True, name="q")  # the ellipsoid needs n ≥ 2
    a = cp.Parameter(name="a")
    gamma = cp.Parameter(pos=True, name="gamma", value=1.0)
    brl = cp.bmat([[-2 * a * p, p, np.ones((1, 1))],
                   [p, -gamma * np.ones((1, 1)), np.zeros((1, 1))],
                   [np.ones((1, 1)), np.zeros((1, 1)), -gamma * np.ones((1, 1))]])
    problem = rl.RobustLMI([brl << 0, p >> 0, q - 1.0 << 0], {a: rl.Uniform(1.5, 2.5)})
    return problem, gamma


@pytest.mark.parametrize("method", ["ellipsoid", "gradient", "sequential"])
def test_bisection_over_gamma_with_every_randomized_method(method):
    problem, gamma = _first_order_hinf()
    options = {"ellipsoid": {"x0": np.zeros(2), "radius": 5.0, "eps": 0.9, "delta": 0.1,
                             "mu": 1e-6, "rng": 0, "max_iter": 50_000},
               "gradient": {"x0": np.zeros(2), "radius": 5.0, "inner_radius": 0.01, "eps": 0.9,
                            "delta": 0.1, "rng": 0, "max_iter": 50_000},
               "sequential": {"eps": 0.9, "delta": 0.1, "rng": 0}}[method]
    res = rl.bisect(problem, 0.3, 1.0, parameter=gamma, method=method, rtol=0.02, **options)
    assert res.value is not None and res.result.success
    # a probabilistic answer: at least the nominal level, at most a little above the worst case
    assert 0.5 <= res.value <= (1 / 1.5) * 1.05
    gamma.value = res.value
    aff = problem.compile()
    assert rl.probability_of_feasibility(aff, res.result.x, 10_000, rng=3).high >= 0.9


# -------------------------------------------- guarantees over seeds (δ-consistent counts)
@pytest.mark.parametrize("method", ["ellipsoid", "ellipsoid-deep", "gradient", "sequential"])
def test_feasible_answers_meet_the_guarantee_over_seeds(make_lyapunov, method):
    problem, _, _ = make_lyapunov()
    aff = problem.compile()
    x0 = problem.solve_nominal().x
    common = aff.uncertainty.sample(10_000, 123)
    eps, delta, seeds = 0.9, 0.1, range(8)
    bad = 0
    for seed in seeds:
        if method.startswith("ellipsoid"):
            res = rl.ellipsoid(problem, x0, 10.0, eps=eps, delta=delta, mu=1e-6, rng=seed,
                               cut="deep" if method.endswith("deep") else "central")
        elif method == "gradient":
            res = rl.gradient(problem, x0, 10.0, 0.1, eps=eps, delta=delta, rng=seed)
        else:
            res = rl.sequential(problem, eps=eps, delta=delta, x0=x0, rng=seed)
        assert res.status == "feasible", res.message
        p = rl.probability_of_feasibility(aff, res.x, 0, samples=common)
        bad += p.high < eps  # this answer certainly misses Prob > ε
    # the number of misses is Binomial(8, ≤ δ): refuse only what that makes implausible
    assert bad <= stats.binom.ppf(0.999, len(seeds), delta)


# ---------------------------------------------------- the margin F ≺ −τI, for every method
@given(st.integers(0, 10_000), st.floats(0.0, 5.0), st.floats(0.0, 5.0))
def test_with_margin_shifts_every_block_eigenvalue_by_its_tau(make_random_problem, seed, t0,
                                                              t1):
    problem, _, _ = make_random_problem(np.random.default_rng(seed))
    aff = problem.compile()
    rng = np.random.default_rng(seed + 1)
    x = rng.standard_normal(aff.n)
    samples = aff.uncertainty.sample(50, rng)
    tau = np.array([t0, t1])
    lam = aff.block_max_eigenvalues(x, samples)
    shifted = aff.with_margin(tau)
    scale = 1e-12 * max(1.0, np.abs(lam).max())
    np.testing.assert_allclose(shifted.block_max_eigenvalues(x, samples), lam + tau, atol=scale)
    ok = shifted.feasible(x, samples)
    clear = np.all(lam < -tau - scale, axis=1) | np.any(lam > -tau + scale, axis=1)
    np.testing.assert_array_equal(ok[clear], np.all(lam < -tau, axis=1)[clear])
    assert np.all(lam[ok] <= -tau + scale)  # feasible with margin ⇒ every λ̄_b ≤ −τ_b
    # the subgradients (9) are the unshifted LMI's: only the constant term moved
    d, b = samples[0], int(np.argmax(lam[0]))
    v = aff.block_eigvec(x, d, b)
    np.testing.assert_array_equal(shifted.subgradient(d, b, v), aff.subgradient(d, b, v))


def test_gradient_zero_margin_is_bit_for_bit_and_a_margin_answer_meets_it(make_lyapunov):
    problem, _, _ = make_lyapunov()
    aff = problem.compile()
    x0 = problem.solve_nominal().x
    plain = rl.gradient(problem, x0, 10.0, 0.1, eps=0.9, delta=0.1, rng=3)
    zero = rl.gradient(problem, x0, 10.0, 0.1, eps=0.9, delta=0.1, rng=3, margin=0.0)
    np.testing.assert_array_equal(zero.x, plain.x)
    np.testing.assert_array_equal(zero.history_lambda, plain.history_lambda)
    tau = 0.3
    res = rl.gradient(problem, x0, 10.0, 0.1, eps=0.9, delta=0.1, rng=3, margin=tau)
    assert res.status == "feasible" and res.margin == tau, res.message
    samples = aff.uncertainty.sample(4000, 8)
    lam = aff.block_max_eigenvalues(res.x, samples).max(axis=1)
    assert np.mean(lam < -tau) > 0.9
    assert rl.probability_of_feasibility(aff, plain.x, 0, samples=samples,
                                         margin=tau).p < np.mean(lam < -tau)


def test_sequential_validates_at_its_margin(make_lyapunov):
    problem, _, _ = make_lyapunov()
    aff = problem.compile()
    tau = 0.3
    res = rl.sequential(problem, eps=0.9, delta=0.1, rng=0, margin=tau)
    assert res.status == "feasible", res.message
    samples = aff.uncertainty.sample(4000, 8)
    lam = aff.block_max_eigenvalues(res.x, samples).max(axis=1)
    assert np.mean(lam < -tau) > 0.9
    with pytest.raises(rl.InputError, match="one number"):
        rl.sequential(problem, eps=0.9, delta=0.1, rng=0, margin=[0.1, 0.2])
    with pytest.raises(rl.InputError, match="margin must be finite and >= 0"):
        rl.sequential(problem, eps=0.9, delta=0.1, rng=0, margin=-1.0)


# ------------------------------------------------- the inner radius that makes it converge
def _centred_point(make_lyapunov, sdp_margin=0.5):
    problem, _, _ = make_lyapunov()
    centre = problem.solve_vertices(margin=sdp_margin, radius=50.0)
    assert centre.success
    return problem, centre.x


def test_lipschitz_bound_holds_by_finite_differences(make_random_problem):
    problem, _, _ = make_random_problem(np.random.default_rng(4))
    aff = problem.compile()
    L = lipschitz_bound(aff)
    rng = np.random.default_rng(0)
    deltas = aff.uncertainty.sample(200, rng)
    for _ in range(20):
        x, h = rng.standard_normal(aff.n), rng.standard_normal(aff.n) * rng.uniform(1e-3, 1)
        lam0 = aff.block_max_eigenvalues(x, deltas)
        lam1 = aff.block_max_eigenvalues(x + h, deltas)
        assert np.all(np.abs(lam1 - lam0) <= L * np.linalg.norm(h) * (1 + 1e-12))


def test_inner_radius_ball_lies_in_the_robust_set(make_lyapunov):
    problem, xc = _centred_point(make_lyapunov)
    aff = problem.compile()
    ball = rl.inner_radius(problem, xc, margin=0.1)
    assert ball.slack >= 0.5 - 1e-6 and ball.radius == pytest.approx(
        (ball.slack - 0.1) / ball.lipschitz)
    given = rl.inner_radius(problem, xc, margin=0.1, slack=0.5)  # what the SDP imposed
    assert given.radius <= ball.radius + 1e-9
    rng = np.random.default_rng(1)
    deltas = aff.uncertainty.sample(500, rng)
    for _ in range(40):  # points on the ball's surface
        u = rng.standard_normal(aff.n)
        x = xc + ball.radius * u / np.linalg.norm(u)
        assert np.all(aff.max_eigenvalue(x, deltas).lam <= -0.1 + 1e-12)
        assert np.max(aff.max_eigenvalue(x, aff.uncertainty.vertices()).lam) <= -0.1 + 1e-12


def test_subgradient_with_the_estimated_radius_converges_within_its_bound(make_lyapunov):
    problem, xc = _centred_point(make_lyapunov)
    ball = rl.inner_radius(problem, xc)
    x0 = problem.compile().pack({v: np.eye(3) for v in problem.variables})  # infeasible start
    R = float(np.linalg.norm(x0 - xc)) + ball.radius
    res = rl.stochastic_subgradient(problem, x0, R, ball.radius, eps=0.95, delta=1e-3, rng=0)
    assert rl.gradient is rl.stochastic_subgradient
    assert res.status == "feasible" and res.updates <= ball.iteration_bound(R)
    assert res.max_updates == math.floor(ball.iteration_bound(R)) + 1
    capped = rl.stochastic_subgradient(problem, x0, R, ball.radius / 1000, eps=0.95,
                                       delta=1e-3, rng=0, max_iter=3)
    assert capped.status == "max_iter" and "below the convergence bound" in capped.message
