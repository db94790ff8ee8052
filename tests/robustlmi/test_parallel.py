"""Parallel loops: same numbers serially, on 2 local processes and on a Dask LocalCluster.

One process pool and one Dask cluster (2 worker processes, 127.0.0.1 only) serve the whole
module. The pool is started (its workers forked) before the cluster exists, and the tests
that kill a worker come last: a killed Dask worker is restarted by its nanny.
"""

import dataclasses
import math
import os
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as hs

import robustlmi as rl
from robustlmi.parallel import (
    ParallelError,
    chunk_slices,
    executor_spec,
    map_shared,
    map_tasks,
    open_executor,
    share,
    spawn_generators,
    worker_count,
)


# ------------------------------------------------------- task functions (module level)
def _draw(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.normal(size=n)


def _die_once(marker: str, value: int) -> int:
    """Kill the worker process the first time it runs (marker file), then answer."""
    if not os.path.exists(marker):
        open(marker, "w").close()
        os._exit(1)
    return value * value


def _die(value: int) -> int:
    os._exit(1)


def _raise(value: int) -> int:
    raise ValueError(f"bad value {value}")


def _sleep_and_report(path: str) -> int:
    """Write this worker's pid to ``path``, then work for a minute (a long task)."""
    import time

    with open(path, "w") as fh:
        fh.write(str(os.getpid()))
    time.sleep(60)
    return 0


def _scaled(shared, i: int) -> float:
    return float(shared["weights"] @ shared["rows"][i])


def _scaled_or_die_once(shared, marker: str, i: int) -> float:
    if i == 3:
        _die_once(marker, 0)
    return _scaled(shared, i)


def _threshold(value: float) -> bool:
    return value >= 0.37


class _ThresholdOrDieOnce:
    """v >= 0.37, but the first trial below 0.37 kills its worker (marker file)."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __call__(self, value: float) -> bool:
        if value < 0.37:
            _die_once(self.marker, 0)
        return value >= 0.37


def _tasks(seed: int):
    gens = spawn_generators(seed, 5)
    return [(g, 7) for g in gens]


# ------------------------------------------------------------------------- problems
def _first_order_hinf():
    """‖1/(s + a)‖∞ = 1/a, a ∈ [1.5, 2.5]: nominal (a = 2) threshold γ = 1/2."""
    p = cp.Variable((1, 1), symmetric=True, name="p")
    q = cp.Variable((1, 1), symmetric=True, name="q")
    a = cp.Parameter(name="a")
    gamma = cp.Parameter(pos=True, name="gamma", value=1.0)
    brl = cp.bmat([[-2 * a * p, p, np.ones((1, 1))],
                   [p, -gamma * np.ones((1, 1)), np.zeros((1, 1))],
                   [np.ones((1, 1)), np.zeros((1, 1)), -gamma * np.ones((1, 1))]])
    problem = rl.RobustLMI([brl << 0, p >> 0, q - 1.0 << 0], {a: rl.Uniform(1.5, 2.5)})
    return problem, gamma, p


@pytest.fixture
def lyap(make_lyapunov):
    problem, P, _ = make_lyapunov()
    return problem, P, problem.compile(), problem.solve_nominal().x


@pytest.fixture(scope="module")
def pool():
    with ProcessPoolExecutor(2) as ex:
        ex.submit(int).result()  # fork both workers now, before any Dask thread exists
        yield ex


@pytest.fixture(scope="module")
def dask_client():
    import dask
    import distributed  # the test extra installs it

    # one retry after a worker dies (Dask's default is 3), so a task that always kills its
    # worker fails after two deaths instead of four
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        client.wait_for_workers(2)
        yield client


def _same(a, b, skip=("seconds", "elapsed", "solve_time", "compile_time", "sdp_seconds")):
    """Dataclasses equal field by field (arrays exactly), wall times aside."""
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        if f.name in skip:
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            assert np.array_equal(x, y), f.name
        elif dataclasses.is_dataclass(x):
            _same(x, y, skip)
        elif isinstance(x, list) and x and dataclasses.is_dataclass(x[0]):
            assert len(x) == len(y), f.name
            for u, v in zip(x, y, strict=True):
                _same(u, v, skip)
        elif isinstance(x, dict) and x and isinstance(next(iter(x)), cp.Variable):
            assert [v.id for v in x] == [v.id for v in y], f.name
            assert all(np.array_equal(x[k], y[k]) for k in x), f.name
        else:
            assert x == y, f.name


# ---------------------------------------------------------------------- no dask import
def test_importing_the_library_does_not_import_dask():
    code = ("import sys, robustlmi, robustlmi.parallel; "
            "assert 'distributed' not in sys.modules and 'dask' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


# ------------------------------------------------------------------------- building blocks
def test_spawned_streams_are_independent_and_reproducible():
    a = [g.normal() for g in spawn_generators(3, 4)]
    b = [g.normal() for g in spawn_generators(3, 4)]
    assert a == b and len(set(a)) == 4
    parent = np.random.default_rng(5)
    state = parent.bit_generator.state
    spawn_generators(parent, 3)
    assert parent.bit_generator.state == state  # spawning draws nothing


def test_chunks_cover_the_range_in_order():
    s = chunk_slices(10, 4)
    assert [(c.start, c.stop) for c in s] == [(0, 4), (4, 8), (8, 10)]
    with pytest.raises(rl.InputError):
        chunk_slices(10, 0)


def test_serial_equals_process_pool(pool):
    serial = map_tasks(_draw, _tasks(11))
    pooled = map_tasks(_draw, _tasks(11), executor=pool)
    assert all(np.array_equal(a, b) for a, b in zip(serial, pooled, strict=True))


def test_map_shared_groups_tasks_one_per_worker_and_keeps_order(pool):
    rng = np.random.default_rng(0)
    shared = {"weights": rng.normal(size=50), "rows": rng.normal(size=(7, 50))}
    serial = map_shared(_scaled, shared, [(i,) for i in range(7)])
    assert serial == [float(shared["weights"] @ r) for r in shared["rows"]]
    assert map_shared(_scaled, shared, [(i,) for i in range(7)], executor=pool) == serial
    with ThreadPoolExecutor(3) as threads:
        assert map_shared(_scaled, shared, [(i,) for i in range(7)], executor=threads) == serial
    assert map_shared(_scaled, shared, [], executor=pool) == []
    assert worker_count(None) == 1 and worker_count(pool) == 2


def test_task_error_is_a_named_error(pool):
    with pytest.raises(ParallelError, match="bad value"):
        map_tasks(_raise, [(1,)], executor=pool)
    with pytest.raises(ParallelError, match="must pickle"):
        map_shared(_scaled, {"weights": lambda: 0}, [(0,)], executor=pool)
    assert map_tasks(_draw, _tasks(1)[:1], executor=pool)  # the pool still works


def test_dead_process_worker_is_a_named_error(tmp_path):
    with ProcessPoolExecutor(2) as ex, pytest.raises(ParallelError, match="task"):
        map_tasks(_die, [(1,), (2,)], executor=ex)
    marker = str(tmp_path / "died")
    with ProcessPoolExecutor(2) as ex, pytest.raises(ParallelError, match="BrokenProcessPool"):
        map_shared(_scaled_or_die_once, {"weights": np.ones(2), "rows": np.ones((6, 2))},
                   [(marker, i) for i in range(6)], executor=ex)
    assert os.path.exists(marker)


def test_killed_worker_in_a_bisection_on_a_process_pool_is_a_named_error(tmp_path):
    oracle = _ThresholdOrDieOnce(str(tmp_path / "died"))
    with ProcessPoolExecutor(2) as ex, pytest.raises(ParallelError, match="bisection"):
        rl.bisect(oracle, 0.1, 1.0, executor=ex)


def test_executor_spec_checks():
    assert executor_spec().kind == "serial"
    assert executor_spec(workers=2).workers == 2
    assert executor_spec(scheduler="tcp://127.0.0.1:8786").kind == "dask"
    for bad in ({"workers": 0}, {"workers": 1.5}, {"scheduler": "127.0.0.1:8786"},
                {"scheduler": "tcp://host:notaport"}, {"workers": 2, "scheduler": "tcp://a:1"}):
        with pytest.raises(rl.InputError):
            executor_spec(**bad)
    with pytest.raises(rl.InputError):
        map_tasks(_draw, [], executor="local")


def test_bad_arguments_are_refused_before_any_work(lyap):
    _problem, _, aff, x = lyap
    with pytest.raises(rl.InputError, match="chunk_size"):
        rl.probability_of_feasibility(aff, x, 10, rng=0, chunk_size=0)
    with pytest.raises(rl.InputError, match="executor"):
        rl.probability_of_feasibility(aff, x, 10, rng=0, executor=4)
    with pytest.raises(rl.InputError, match="points"):
        rl.bisect(_threshold, 0.1, 1.0, points=0)
    with pytest.raises(rl.InputError, match=r"seeds\[1\]"):
        rl.run_seeds("ellipsoid", aff, [0, -1])
    with pytest.raises(rl.InputError, match="rng"):
        rl.run_seeds("ellipsoid", aff, [0], rng=1)
    with pytest.raises(rl.InputError, match="'eps'"):
        rl.run_many("ellipsoid", aff, [{"eps": 0.5}], eps=0.9)
    with pytest.raises(rl.InputError, match="method must be one of"):
        rl.run_many("annealing", aff, [{}])


# ----------------------------------------------------------------- Monte Carlo probability
def test_monte_carlo_chunks_reproduce_the_unchunked_serial_numbers(lyap):
    _, _, aff, x = lyap
    direct = aff.feasible(x, aff.uncertainty.sample(30_000, np.random.default_rng(7)))
    res = rl.probability_of_feasibility(aff, x, 30_000, rng=7)
    assert res.n_feasible == int(direct.sum()) and 0 < res.p < 1
    for size in (4096, 8192, 30_000):  # multiples of the 4,096-sample batch, and one chunk
        assert rl.probability_of_feasibility(aff, x, 30_000, rng=7, chunk_size=size) == res
    odd = rl.probability_of_feasibility(aff, x, 30_000, rng=7, chunk_size=1000)
    assert odd.n_feasible == res.n_feasible  # the rows are tested the same way


def test_same_numbers_for_every_loop_serial_pool_and_dask(lyap, pool, dask_client):
    problem, P, aff, x = lyap
    # each loop on the pool and on the cluster, through the Client or its executor
    executors = {"pool": pool, "dask client": dask_client,
                 "dask executor": dask_client.get_executor()}

    # Monte Carlo probability, 8 chunks of 4,096 samples
    mc = rl.probability_of_feasibility(aff, x, 30_000, rng=3, chunk_size=4096)
    for name, ex in executors.items():
        other = rl.probability_of_feasibility(aff, x, 30_000, rng=3, chunk_size=4096,
                                              executor=ex)
        assert other == mc, name
    with ThreadPoolExecutor(2) as threads:
        assert rl.probability_of_feasibility(aff, x, 30_000, rng=3, chunk_size=4096,
                                             executor=threads) == mc

    # Bisection over γ of a RobustLMI, two trials per round
    bproblem, gamma, p = _first_order_hinf()
    serial = rl.bisect(bproblem, 0.1, 10.0, parameter=gamma, method="nominal", rtol=1e-3,
                       points=2, margin=1e-9)
    assert serial.low < 0.5 <= serial.value and serial.converged and serial.points == 2
    for name in ("pool", "dask client"):
        other = rl.bisect(bproblem, 0.1, 10.0, parameter=gamma, method="nominal", rtol=1e-3,
                          executor=executors[name], margin=1e-9)  # points: the 2 workers
        _same(serial, other)
        assert other.result.variables[p].shape == (1, 1), name  # keyed by the caller's p
    assert gamma.value == 1.0

    # compare: each method a task
    methods = ("nominal", "vertices", "scenario", "ellipsoid", "gradient")
    options = {"rng": 0, "n_samples": 2000, "scenario_eps": 0.3,
               "ellipsoid_options": {"radius": 10.0, "mu": 1e-6},
               "gradient_options": {"radius": 10.0, "inner_radius": 0.1},
               "objective": cp.Minimize(cp.trace(P))}
    table = rl.compare(problem, methods, **options)
    assert all(r.success for r in table.rows) and table.row("vertices").probability.p == 1.0
    for name in ("pool", "dask executor"):
        other = rl.compare(problem, methods, executor=executors[name], **options)
        assert [r.method for r in other.rows] == list(methods), name
        for a, b in zip(table.rows, other.rows, strict=True):
            _same(a, b)

    # independent randomized runs over seeds
    runs = rl.run_seeds("ellipsoid", aff, [0, 1, 2, 3], x0=x, radius=10.0, eps=0.9,
                        delta=0.1, mu=1e-6)
    assert len({r.iterations for r in runs}) > 1  # four different streams
    for name in ("pool", "dask client"):
        other = rl.run_seeds("ellipsoid", aff, [0, 1, 2, 3], x0=x, radius=10.0, eps=0.9,
                             delta=0.1, mu=1e-6, executor=executors[name])
        for a, b in zip(runs, other, strict=True):
            _same(a, b)


def test_probability_lmi20_passes_the_executor_through(pool):
    from robustlmi.lpv import (
        GeneralizedPlant,
        GriddedPlant,
        UncertainPlant,
        check_lmi20,
        hinf_lmis,
        nominal_hinf,
        probability_lmi20,
        synthesize_controller,
    )

    z = np.zeros
    nominal = [GeneralizedPlant(
        A=np.array([[0.3 + 0.4 * r, 1.0], [0.0, -1.0]]), B1=np.array([[0.0], [1.0]]),
        B2=np.array([[0.0], [1.0]]), C1=np.array([[1.0, 0.0], [0.0, 0.0]]),
        C2=np.array([[1.0, 0.0]]), D11=z((2, 1)), D12=np.array([[0.0], [1.0]]),
        D21=np.array([[1.0]]), D22=z((1, 1))) for r in (0.0, 1.0)]
    d_a = np.array([[0.0, 0.0], [0.3, 0.2]])
    gp = GriddedPlant(np.array([[0.0], [1.0]]), [UncertainPlant(p, [{"A": d_a}]) for p in nominal],
                      names=("rho",))
    gamma = 1.3 * nominal_hinf(gp, radius=None, verify=False).gamma
    lmis = hinf_lmis(gp, gamma, uncertain=False)
    sol = rl.RobustLMI(lmis.blocks).solve_nominal(margin=1e-7)
    R, S = lmis.unscale(sol.variables[lmis.R], sol.variables[lmis.S])
    ctrl = synthesize_controller(gp, R, S, gamma)
    serial = probability_lmi20(gp, ctrl, R, S, rl.Uniform(-1, 1), 20_000, rng=0)
    pooled = probability_lmi20(gp, ctrl, R, S, rl.Uniform(-1, 1), 20_000, rng=0, executor=pool)
    assert pooled == serial and 0 < serial.p < 1
    deltas = np.random.default_rng(0).uniform(-1, 1, size=(20_000, 1))
    assert serial.n_feasible == int(check_lmi20(gp, ctrl, R, S, deltas=deltas).holds.sum())


# ----------------------------------------------------------------------- k-section
def _bisection_by_hand(threshold, low, high, rtol, max_steps):
    """Textbook bisection on v >= threshold (the serial path's trials, written again)."""
    tried = [high, low]
    while len(tried) < max_steps and high - low > rtol * high:
        mid = math.sqrt(low * high) if high / low > 4 else 0.5 * (low + high)
        tried.append(mid)
        if mid >= threshold:
            high = mid
        else:
            low = mid
    return tried, low, high


def test_serial_bisection_is_plain_bisection():
    res = rl.bisect(_threshold, 0.01, 1.0, rtol=1e-4)
    tried, low, high = _bisection_by_hand(0.37, 0.01, 1.0, 1e-4, 60)
    assert [s.value for s in res.steps] == tried
    assert (res.low, res.value) == (low, high) and res.points == 1
    assert res.rounds == len(res.steps) and [s.round for s in res.steps] == list(range(res.rounds))


@pytest.mark.parametrize("k", [2, 3, 5])
def test_k_section_brackets_the_threshold_in_fewer_rounds(k):
    res = rl.bisect(_threshold, 0.3, 0.5, rtol=1e-6, points=k)
    one = rl.bisect(_threshold, 0.3, 0.5, rtol=1e-6)
    assert res.low < 0.37 <= res.value and res.converged and res.points == k
    assert res.value - res.low <= 1e-6 * res.value
    # the first round is [low, k - 2 points, high]; then each round shrinks the bracket k+1-fold
    assert [s.round for s in res.steps[:k]] == [0] * k
    assert all(sum(s.round == r for s in res.steps) == k for r in range(res.rounds - 1))
    width = [0.2 / (k - 1)]  # after round 0 (linear spacing, high/low < 4)
    for _ in range(res.rounds - 1):
        width.append(width[-1] / (k + 1))
    assert res.value - res.low == pytest.approx(width[-1], rel=1e-6)
    assert res.rounds < one.rounds
    for s in res.steps:  # every answer recorded as the oracle gave it
        assert s.success == (s.value >= 0.37)


def test_k_section_expands_and_reports_contradictions():
    res = rl.bisect(_threshold, 0.01, 0.02, points=3, rtol=1e-2)
    assert res.low < 0.37 <= res.value
    assert [s.value for s in res.steps if s.round == 1] == [0.04, 0.08, 0.16]
    # round 0 tries 0.1, √0.1 and 1: a wrong 'infeasible' at 1 lies above the feasible √0.1
    lie = rl.bisect(_non_monotone, 0.1, 1.0, points=3, rtol=1e-3)
    assert "1 trial(s) above" in lie.message and 0.3 <= lie.value <= 0.32
    assert not next(s for s in lie.steps if s.value == 1.0).success


def _non_monotone(value: float) -> bool:
    return value >= 0.3 and not 0.9 < value < 1.1


# ------------------------------------------------- runs over seeds and ε, the three methods
@pytest.mark.parametrize("method", ["ellipsoid", "gradient", "sequential"])
def test_run_seeds_equals_direct_calls_on_a_process_pool(lyap, pool, method):
    problem, _, aff, x = lyap
    options = {"ellipsoid": {"x0": x, "radius": 10.0, "eps": 0.9, "delta": 0.1, "mu": 1e-6},
               "gradient": {"x0": x, "radius": 10.0, "inner_radius": 0.1, "eps": 0.9,
                            "delta": 0.1},
               "sequential": {"x0": x, "eps": 0.7, "delta": 0.1, "iterations": 2}}[method]
    target = problem if method == "sequential" else aff
    fn = {"ellipsoid": rl.ellipsoid, "gradient": rl.gradient, "sequential": rl.sequential}[method]
    direct = [fn(target, rng=s, **options) for s in (5, 6)]
    pooled = rl.run_seeds(method, target, [5, 6], executor=pool, **options)
    for a, b in zip(direct, pooled, strict=True):
        _same(a, b)
        assert b.seed in (5, 6) and b.success


def test_run_many_over_eps_and_generators_are_copied(lyap, pool):
    _, _, aff, x = lyap
    gen = np.random.default_rng(9)
    state = gen.bit_generator.state
    runs = [{"eps": e} for e in (0.5, 0.9, 0.99)]
    serial = rl.run_many("ellipsoid", aff, runs, x0=x, radius=10.0, delta=0.1, mu=1e-6, rng=gen)
    assert gen.bit_generator.state == state  # every run drew from a copy
    pooled = rl.run_many("ellipsoid", aff, runs, x0=x, radius=10.0, delta=0.1, mu=1e-6,
                         rng=gen, executor=pool)
    for a, b, e in zip(serial, pooled, (0.5, 0.9, 0.99), strict=True):
        _same(a, b)
        assert a.eps == e
    assert serial[0].iterations <= serial[2].iterations  # κ grows with ε


def test_compare_rows_do_not_depend_on_the_other_methods(lyap):
    problem, _, _, _ = lyap
    opts = {"rng": 4, "n_samples": 1000, "ellipsoid_options": {"radius": 10.0, "mu": 1e-6}}
    alone = rl.compare(problem, ("ellipsoid",), **opts).row("ellipsoid")
    full = rl.compare(problem, ("vertices", "ellipsoid", "nominal"), **opts)
    _same(alone, full.row("ellipsoid"))
    assert full.row("ellipsoid").x is not None


# ------------------------------------------------------- dead Dask workers (keep these last)
def test_open_executor_connects_to_a_running_scheduler(dask_client):
    spec = executor_spec(scheduler=dask_client.scheduler.address)
    with open_executor(spec) as ex:
        dasked = map_tasks(_draw, _tasks(11), executor=ex)
        serial = map_tasks(_draw, _tasks(11))
        assert all(np.array_equal(a, b) for a, b in zip(serial, dasked, strict=True))
        assert worker_count(ex) == 2


def test_shared_input_is_scattered_once_for_many_calls(dask_client):
    rng = np.random.default_rng(1)
    value = {"weights": rng.normal(size=20), "rows": rng.normal(size=(8, 20))}
    serial = map_shared(_scaled, value, [(i,) for i in range(8)])
    with share(value, dask_client) as data:
        for _ in range(3):
            assert map_shared(_scaled, data, [(i,) for i in range(8)],
                              executor=dask_client) == serial
        assert data.sends == 1


def test_dask_reruns_the_trial_of_a_killed_worker(dask_client, tmp_path):
    """A bisection whose trial kills its worker once gives the serial answer."""
    oracle = _ThresholdOrDieOnce(str(tmp_path / "died"))
    res = rl.bisect(oracle, 0.1, 1.0, rtol=1e-3, points=2, executor=dask_client)
    assert os.path.exists(tmp_path / "died")
    _same(rl.bisect(_threshold, 0.1, 1.0, rtol=1e-3, points=2), res)


def test_a_task_that_always_kills_its_dask_worker_is_a_named_error(dask_client):
    with pytest.raises(ParallelError, match="task 0 of 1"):
        map_tasks(_die, [(1,)], executor=dask_client)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_an_interrupted_process_pool_ends_its_running_workers(tmp_path):
    """Leaving `open_executor` by an exception does not wait a minute for the running task,
    and leaves no worker computing it."""
    import time

    marker = tmp_path / "pid"
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        with rl.parallel.open_executor(rl.parallel.executor_spec(workers=2)) as ex:
            ex.submit(_sleep_and_report, str(marker))
            while not marker.exists() or not marker.read_text():
                time.sleep(0.05)
            raise KeyboardInterrupt
    pid = int(marker.read_text())
    for _ in range(100):  # terminate() is asynchronous; the join waits up to 5 s
        if not _alive(pid):
            break
        time.sleep(0.05)
    assert not _alive(pid)
    assert time.monotonic() - t0 < 30  # not the task's 60 s


@settings(max_examples=60, deadline=None)
@given(costs=hs.lists(hs.floats(0, 1e3), min_size=1, max_size=30), k=hs.integers(1, 6))
@example(costs=[0.0, 0.0], k=2)  # found by CI: zero-cost tasks must still spread
@example(costs=[0.0, 0.0, 0.0, 5.0], k=3)
def test_balanced_groups_partition_the_tasks_within_the_greedy_bound(costs, k):
    groups = rl.parallel._balanced_groups(costs, k)
    flat = sorted(i for g in groups for i in g)
    assert flat == list(range(len(costs))) and len(groups) == min(k, len(costs))
    assert all(g == sorted(g) for g in groups)
    loads = [sum(costs[i] for i in g) for g in groups]
    # longest-first greedy: no group exceeds the average load plus the largest task
    assert max(loads) <= sum(costs) / len(groups) + max(costs) + 1e-9


def test_costs_balance_the_groups_and_change_no_result():
    tasks = [(i,) for i in range(9)]
    costs = [1, 1, 1, 1, 1, 1, 1, 50, 60]
    rng = np.random.default_rng(0)
    shared = {"weights": rng.standard_normal(4), "rows": rng.standard_normal((9, 4))}
    with ProcessPoolExecutor(2) as ex:
        plain = map_shared(_scaled, shared, tasks, executor=ex)
        balanced = map_shared(_scaled, shared, tasks, executor=ex, costs=costs)
    assert balanced == plain == [_scaled(shared, i) for i in range(9)]
    assert rl.parallel._balanced_groups(costs, 2) == [[8], [0, 1, 2, 3, 4, 5, 6, 7]]
    with pytest.raises(rl.errors.InputError, match="costs must be 9 finite numbers"):
        map_shared(_scaled, shared, tasks, costs=[1.0] * 8)
