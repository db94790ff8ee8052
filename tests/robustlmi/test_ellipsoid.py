"""Algorithm 1: the stopping rule's constants, the volume recursion and the two stops."""

import math

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import robustlmi as rl
from robustlmi.ellipsoid import central_cut


def test_paper_constants():
    n = 110
    log_vol0 = rl.log_unit_ball_volume(n) + n * math.log(30.0)
    assert 10 ** (log_vol0 / math.log(10) - 116) == pytest.approx(5.283, abs=5e-4)
    assert rl.max_updates(n, math.log(5.2832e116), 52.832) == 58_785
    assert rl.max_updates(n, log_vol0, 52.832) == 58_785
    assert rl.kappa(0, 0.9, 0.1) == 27
    assert rl.kappa(7605, 0.9, 0.1) == 197


def test_max_updates_does_not_overflow_for_huge_volumes():
    n = 5000
    log_vol0 = rl.log_unit_ball_volume(n) + n * math.log(1e3)  # ~10^(2e4): beyond float range
    assert log_vol0 > math.log(np.finfo(float).max)  # vol E0 itself is not a float
    expected = math.ceil(2 * (n + 1) * (log_vol0 - math.log(1e-3)))
    assert rl.max_updates(n, log_vol0, 1e-3) == expected


def test_unit_ball_volume_closed_form():
    assert math.exp(rl.log_unit_ball_volume(2)) == pytest.approx(math.pi)
    assert math.exp(rl.log_unit_ball_volume(3)) == pytest.approx(4 * math.pi / 3)


@given(st.integers(2, 30), st.integers(0, 1000))
def test_central_cut_volume_ratio_is_exact(n, seed):
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    Q = M @ M.T + n * np.eye(n)
    x, g = rng.standard_normal(n), rng.standard_normal(n)
    x1, Q1 = central_cut(x, Q, g)
    ratio = rl.log_ellipsoid_volume(Q1) - rl.log_ellipsoid_volume(Q)
    assert ratio == pytest.approx(rl.log_volume_ratio(n), abs=1e-9)
    # the new ellipsoid contains the kept half of the old one: test points on the cut plane
    Qi1 = np.linalg.inv(Q1)
    for _ in range(20):
        z = rng.standard_normal(n)
        z -= (g @ z) / (g @ g) * g  # gᵀz = 0
        L = np.linalg.cholesky(Q)
        u = rng.standard_normal(n)
        p = x + L @ u / np.linalg.norm(u)  # on the boundary of E
        if g @ (p - x) <= 0:
            assert (p - x1) @ Qi1 @ (p - x1) <= 1 + 1e-9


def test_volume_along_a_run_follows_the_closed_form(make_lyapunov):
    problem, P, _ = make_lyapunov(shift=0.3)  # infeasible on most of the box: many updates
    x0 = problem.compile().pack({P: np.eye(3)})
    for max_iter in (5, 40, 120):
        res = rl.ellipsoid(problem, x0, 5.0, eps=0.9, delta=0.1, mu=1e-8, rng=1,
                           max_iter=max_iter)
        n = problem.n
        closed = res.log10_volume_initial + res.updates * rl.log_volume_ratio(n) / math.log(10)
        assert res.log10_volume_final == pytest.approx(closed, abs=1e-9)
        measured = rl.log_ellipsoid_volume(res.Q) / math.log(10)
        assert measured == pytest.approx(closed, abs=1e-6)
        assert res.updates == int(res.history_update.sum())
        assert res.iterations == res.history_lambda.size
        np.testing.assert_array_equal(res.history_update, res.history_lambda >= 0)


def test_robustly_stable_problem_stops_feasible_with_probability_above_eps(make_lyapunov):
    problem, _, _ = make_lyapunov()
    nominal = problem.solve_nominal()
    res = rl.ellipsoid(problem, nominal.variables, 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=0)
    assert res.status == "feasible" and res.success
    # the stop happened on a run of κ(l) feasible samples since the last update
    k_l = rl.kappa(res.updates, 0.9, 0.1)
    assert res.kappa == k_l
    tail = res.history_lambda[-k_l:]
    assert np.all(tail < 0) and not res.history_update[-k_l:].any()
    if res.updates:
        assert res.history_update[-k_l - 1]
    prob = rl.probability_of_feasibility(problem, res.x, 10_000, rng=5)
    assert prob.p >= 0.9
    # nominal starting point is much worse: the algorithm did something
    assert rl.probability_of_feasibility(problem, nominal.x, 10_000, rng=5).p < prob.p


def test_unstable_on_most_of_the_box_gives_no_solution(make_lyapunov):
    problem, P, _ = make_lyapunov(shift=1.5)
    x0 = problem.compile().pack({P: np.eye(3)})
    res = rl.ellipsoid(problem, x0, 5.0, eps=0.9, delta=0.1, mu=1e-3, rng=0)
    assert res.status == "no_solution" and not res.success
    assert res.updates == res.max_updates


def test_early_update_variant_and_callback_stop(make_lyapunov):
    problem, P, _ = make_lyapunov()
    x0 = problem.compile().pack({P: np.eye(3)})
    res = rl.ellipsoid(problem, x0, 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=0, early_update=True)
    assert res.status == "feasible" and res.early_update
    assert rl.probability_of_feasibility(problem, res.x, 5000, rng=2).p >= 0.9
    seen = []

    def stop_at_10(state):
        seen.append(state["k"])
        return state["k"] >= 9

    res = rl.ellipsoid(problem, x0, 10.0, eps=0.99, delta=0.01, mu=1e-6, rng=0,
                       callback=stop_at_10)
    assert res.status == "stopped" and res.iterations == 10 and seen == list(range(10))


def test_zero_subgradient_is_a_numerical_error():
    y = cp.Variable(2, name="y")
    problem = rl.RobustLMI([cp.reshape(y[0] - y[0] + 1.0, (1, 1), order="C") << 0,
                            cp.reshape(y[1], (1, 1), order="C") << 0])
    res = rl.ellipsoid(problem, np.zeros(2), 1.0, eps=0.9, delta=0.1, mu=1e-3, rng=0)
    assert res.status == "numerical_error" and "subgradient" in res.message
    np.testing.assert_array_equal(res.x, np.zeros(2))


def test_save_and_load_round_trip(tmp_path, make_lyapunov):
    problem, P, _ = make_lyapunov()
    x0 = problem.compile().pack({P: np.eye(3)})
    res = rl.ellipsoid(problem, x0, 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=3)
    path = res.save(tmp_path / "run.npz")
    back = rl.EllipsoidResult.load(path)
    assert back.summary() == res.summary()
    np.testing.assert_array_equal(back.history_lambda, res.history_lambda)
    np.testing.assert_array_equal(back.Q, res.Q)


def test_same_seed_same_run(make_lyapunov):
    problem, P, _ = make_lyapunov()
    x0 = problem.compile().pack({P: np.eye(3)})
    a = rl.ellipsoid(problem, x0, 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=11)
    b = rl.ellipsoid(problem, x0, 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=11)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.seed == 11


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"eps": 1.0}, "eps"),
        ({"eps": 0.0}, "eps"),
        ({"delta": 1.5}, "delta"),
        ({"mu": 0.0}, "mu"),
        ({"mu": 1e300}, "mu must be smaller"),
        ({"radius": 0.0}, "radius"),
        ({"radius": -1.0}, "radius"),
        ({"x0": np.zeros(5)}, "x0 must be a vector of length 6"),
        ({"x0": np.full(6, np.nan)}, "x0 must be finite"),
        ({"max_iter": 0}, "max_iter"),
    ],
)
def test_bad_arguments_are_named(kwargs, match, make_lyapunov):
    problem, _, _ = make_lyapunov()
    args = {"x0": np.zeros(6), "radius": 1.0, "eps": 0.9, "delta": 0.1, "mu": 1e-3}
    args.update(kwargs)
    x0, radius = args.pop("x0"), args.pop("radius")
    with pytest.raises(rl.InputError, match=match):
        rl.ellipsoid(problem, x0, radius, **args)


def test_kappa_and_max_updates_validate():
    with pytest.raises(rl.InputError, match="l must be"):
        rl.kappa(-1, 0.9, 0.1)
    with pytest.raises(rl.InputError, match="mu"):
        rl.max_updates(10, 1.0, -1.0)


def test_recorded_generator_state_reproduces_the_run(make_lyapunov):
    problem, P, _ = make_lyapunov()
    x0 = problem.compile().pack({P: np.eye(3)})
    g = np.random.default_rng(7)
    g.uniform(size=3)  # a used generator: its seed alone would not reproduce the stream
    a = rl.ellipsoid(problem, x0, 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=g)
    h = np.random.default_rng()
    h.bit_generator.state = a.seed
    b = rl.ellipsoid(problem, x0, 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=h)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.iterations == b.iterations
