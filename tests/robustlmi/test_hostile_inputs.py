"""Hostile inputs at robustlmi's public boundary (issue 24): each ends in a named toolkit error
whose message names the argument, says what was expected and what came, before any long work;
never a raw NumPy, CVXPY or Dask message, a hang or a silent wrong answer."""

from __future__ import annotations

import contextlib
import http.server
import math
import os
import socket
import socketserver
import threading
import time

import control
import cvxpy as cp
import numpy as np
import pytest

import robustlmi as rl
from robustlmi import parallel
from robustlmi.parallel import check_scheduler, executor_spec, open_executor


def _lyapunov():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    d = cp.Parameter(name="d")
    A = np.array([[-1.0, 0.5], [0.0, -2.0]]) + d * np.array([[0.3, 0.0], [0.0, 0.0]])
    return rl.RobustLMI([A.T @ P + P @ A + np.eye(2) << 0, P >> np.eye(2)],
                        {d: rl.Uniform(-1, 1)}), P, d


def _stable_ss():
    return control.ss([[-1.0, 1.0], [0.0, -2.0]], [[1.0], [1.0]], [[1.0, 0.0]], [[0.0]])


# ------------------------------------------------------------------- issue 24, item 7
def test_lpvnorm_of_one_statespace_is_its_hinf_norm():
    """One StateSpace instead of a list: a one-point grid, the bound is its H∞ norm."""
    sys = _stable_ss()
    res = rl.lpv.lpvnorm(sys)
    assert res.success
    # G(s) = (s + 3) / ((s + 1)(s + 2)) has its peak 1.5 at ω = 0
    assert rl.lpv.hinf_norm(sys) == pytest.approx(1.5, rel=1e-8)
    assert res.gamma == pytest.approx(1.5, rel=1e-6)
    assert res.gamma >= res.frozen_norms.max() * (1 - 1e-9)


@pytest.mark.parametrize("bad", [3, "loops", {"a": 1}, None])
def test_lpvnorm_of_a_non_sequence_is_named(bad):
    with pytest.raises(rl.InputError, match="closed_loops must be a sequence"):
        rl.lpv.lpvnorm(bad)


# ------------------------------------------------------------------- issue 24, item 9
def _ellipsoid_result():
    problem, _, _ = _lyapunov()
    return rl.ellipsoid(problem, problem.solve_nominal().x, 10.0, eps=0.9, delta=0.1, mu=1e-6,
                        rng=0)


def test_save_onto_a_directory_is_named_and_leaves_nothing(tmp_path):
    res = _ellipsoid_result()
    target = tmp_path / "adir.npz"
    target.mkdir()
    with pytest.raises(rl.InputError, match=r"adir\.npz' is a folder, not a file"):
        res.save(target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["adir.npz"]
    assert not any(target.iterdir())


def test_save_into_a_missing_folder_or_a_non_path_is_named(tmp_path):
    res = _ellipsoid_result()
    with pytest.raises(rl.InputError, match=r"the folder of .* does not exist"):
        res.save(tmp_path / "missing" / "r.npz")
    with pytest.raises(rl.InputError, match="path must be a file path"):
        res.save(3)



def test_save_then_load_still_round_trips(tmp_path):
    res = _ellipsoid_result()
    back = rl.EllipsoidResult.load(res.save(tmp_path / "r.npz"))
    assert np.array_equal(back.x, res.x) and back.status == res.status


def test_checkpoint_at_a_directory_is_refused_before_the_run(tmp_path):
    problem, _, _ = _lyapunov()
    (tmp_path / "ck").mkdir()
    with pytest.raises(rl.InputError, match=r"checkpoint: .*ck' is a folder, not a file"):
        rl.ellipsoid(problem, np.zeros(3), 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=0,
                     checkpoint=tmp_path / "ck")


# ------------------------------------------------------------------ issue 24, item 15
def test_a_fifo_in_place_of_a_saved_result_is_named_without_blocking(tmp_path):
    fifo = tmp_path / "r.npz"
    os.mkfifo(fifo)
    with pytest.raises(rl.FileFormatError, match=r"is a FIFO \(named pipe\)"):
        rl.EllipsoidResult.load(fifo)


def test_a_fifo_in_place_of_a_checkpoint_is_refused_without_blocking(tmp_path):
    problem, _, _ = _lyapunov()
    fifo = tmp_path / "ck.npz"
    os.mkfifo(fifo)
    with pytest.raises(rl.InputError, match=r"checkpoint: .* is a FIFO"):
        rl.ellipsoid(problem, np.zeros(3), 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=0,
                     checkpoint=fifo)


# ------------------------------------------------------------------ issue 24, item 13
def test_eps_next_to_one_is_refused_with_the_prediction():
    """κ(0) = ⌈ln(π²/(6δ)) / ln(1/ε)⌉ = 2.8e10 samples per feasibility check: refused at
    once, the message giving κ(0), l̄ and the predicted time."""
    problem, _, _ = _lyapunov()
    k0 = rl.kappa(0, 1 - 1e-10, 0.1)
    assert k0 == pytest.approx(math.log(math.pi**2 / 0.6) / 1e-10, rel=1e-5)
    start = time.perf_counter()
    with pytest.raises(rl.TooLargeError, match=r"κ\(0\) = 2\.8e\+10 .* l̄ = \d+ .*max_seconds"):
        rl.ellipsoid(problem, np.zeros(3), 10.0, eps=1 - 1e-10, delta=0.1, mu=1e-6, rng=0)
    assert time.perf_counter() - start < 30  # refused before any iteration, not after hours


def test_the_issues_own_case_is_refused():
    """Issue 24's exact call, ε = 1 − 1e-9 (κ(0) = 2.8e9, at least about 47 minutes on this
    two-block problem): beyond the ellipsoid's ten-minute budget, refused at once."""
    problem, _, _ = _lyapunov()
    start = time.perf_counter()
    with pytest.raises(rl.TooLargeError, match=r"κ\(0\) = 2\.8e\+09 .*MAX_ELLIPSOID_SECONDS"):
        rl.ellipsoid(problem, np.zeros(3), 10.0, eps=1 - 1e-9, delta=0.1, mu=1e-6, rng=0)
    assert time.perf_counter() - start < 30


def test_the_prediction_is_kappa0_at_the_cost_per_sample():
    samples, worst, seconds = rl.limits.ellipsoid_work([3, 3], 1000, 1200, 50, None)
    assert samples == 1000 and worst == 50 + 51 * 1200
    per = rl.limits.ELLIPSOID_SECONDS_PER_SAMPLE + 54 * rl.limits.ELLIPSOID_SECONDS_PER_CUBED_ROW
    assert seconds == pytest.approx(1000 * per)
    assert rl.limits.ellipsoid_work([3], 1000, 1200, 50, 10)[:2] == (10, 10)


def test_max_iter_or_an_explicit_budget_lifts_the_refusal():
    problem, _, _ = _lyapunov()
    x0 = problem.solve_nominal().x
    capped = rl.ellipsoid(problem, x0, 10.0, eps=1 - 1e-10, delta=0.1, mu=1e-6, rng=0,
                          max_iter=500)
    assert capped.status == "max_iter" and capped.iterations == 500
    seen = []
    lifted = rl.ellipsoid(problem, x0, 10.0, eps=1 - 1e-10, delta=0.1, mu=1e-6, rng=0,
                          max_seconds=math.inf, callback=lambda info: seen.append(1) or
                          len(seen) >= 50)
    assert lifted.status == "stopped" and lifted.iterations == 50


def test_a_small_budget_refuses_an_ordinary_run_and_bad_budgets_are_named():
    problem, _, _ = _lyapunov()
    with pytest.raises(rl.TooLargeError, match="budget of 1e-09 s"):
        rl.ellipsoid(problem, np.zeros(3), 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=0,
                     max_seconds=1e-9)
    for bad in (0, -1.0, "1h", True, math.nan):
        with pytest.raises(rl.InputError, match="max_seconds must be a positive number"):
            rl.ellipsoid(problem, np.zeros(3), 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=0,
                         max_seconds=bad)


# ------------------------------------------------------------ issue 24, items 10 and 14
@contextlib.contextmanager
def _listener(reply: bytes | None):
    """A TCP server on 127.0.0.1 that answers each connection with ``reply`` (None: silence)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen()
    srv.settimeout(0.2)
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            with conn:
                if reply is not None:
                    conn.sendall(reply)
                stop.wait(2.0)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    finally:
        stop.set()
        thread.join()
        srv.close()


@pytest.mark.parametrize("reply", [
    b"\xff" * 64,                                   # announces 2^64 - 1 bytes (Dask: 3 EiB)
    b"SSH-2.0-OpenSSH_9.6\r\n",                      # another protocol's banner
    (24).to_bytes(8, "little") + b"\x00" * 24,      # a plausible length, no frames
], ids=["ff-bytes", "ssh-banner", "zero-frames"])
def test_a_listener_answering_other_bytes_is_named_quickly(reply):
    pytest.importorskip("distributed")
    with _listener(reply) as address:
        start = time.perf_counter()
        with pytest.raises(rl.ParallelError, match="answered, but not as a Dask scheduler"):
            check_scheduler(address, timeout=5.0)
        assert time.perf_counter() - start < 5.0


def test_a_silent_listener_times_out_with_a_named_error():
    with _listener(None) as address, \
            pytest.raises(rl.ParallelError, match=r"did not answer within 0\.5 s"):
        check_scheduler(address, timeout=0.5)


def test_an_http_server_as_scheduler_is_named_by_open_executor(monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT", 0.5)
    httpd = socketserver.TCPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        spec = executor_spec(scheduler=f"tcp://127.0.0.1:{httpd.server_address[1]}")
        with pytest.raises(rl.ParallelError, match=r"did not answer within 0\.5 s"), \
                open_executor(spec):
            pass
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join()


def test_nothing_listening_is_named():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(rl.ParallelError, match=r"could not connect .*refused"):
        check_scheduler(f"tcp://127.0.0.1:{port}", timeout=2.0)


def test_a_real_scheduler_passes_the_handshake_check():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        check_scheduler(cluster.scheduler_address, timeout=5.0)
        with open_executor(executor_spec(scheduler=cluster.scheduler_address)) as ex:
            assert ex is not None


# --------------------------------------------------------------------------------------
# The list: further hostile inputs (beyond tests/robustlmi/test_errors.py's table), each a
# call, the toolkit error it must raise and a pattern its message must contain (the argument).
def _lmi():
    return _lyapunov()[0]


def _aff():
    return _lmi().compile()


def _ell(**kw):
    args = {"x0": np.zeros(3), "radius": 10.0, "eps": 0.9, "delta": 0.1, "mu": 1e-6, "rng": 0,
            "max_iter": 5}
    args.update(kw)
    return lambda: rl.ellipsoid(args.pop("problem", _lmi()), args.pop("x0"), args.pop("radius"),
                                **args)


def _grad(**kw):
    args = {"x0": np.zeros(3), "radius": 10.0, "inner_radius": 0.1, "eps": 0.9, "delta": 0.1,
            "rng": 0, "max_iter": 5}
    args.update(kw)
    return lambda: rl.gradient(args.pop("problem", _lmi()), args.pop("x0"), args.pop("radius"),
                               args.pop("inner_radius"), **args)


def _seq(**kw):
    args = {"eps": 0.9, "delta": 0.1, "iterations": 1, "rng": 0}
    args.update(kw)
    return lambda: rl.sequential(args.pop("problem", _lmi()), **args)


def _mc(x=None, n=10, **kw):
    return lambda: rl.probability_of_feasibility(
        _lmi(), rl.svec(-np.eye(2)) if x is None else x, n, **kw)


def _plant(**over):
    mats = {"A": [[-1.0]], "B1": [[1.0]], "B2": [[1.0]], "C1": [[1.0]], "C2": [[1.0]],
            "D11": [[0.0]], "D12": [[1.0]], "D21": [[1.0]], "D22": [[0.0]]}
    mats.update(over)
    return lambda: rl.lpv.GeneralizedPlant(**mats)


def _good_plant():
    return _plant()()


_A2 = np.array([[-1.0, 1.0], [0.0, -2.0]])
_B2 = np.array([[1.0], [1.0]])
_C2 = np.array([[1.0, 0.0]])
_D2 = np.zeros((1, 1))


def _hinf(*args, **kw):
    return lambda: rl.lpv.hinf_norm(*args, **kw)


def _spec(**kw):
    return lambda: executor_spec(**kw)


def _bad_file(content: bytes | None, name="r.npz"):
    def build(tmp_path):
        path = tmp_path / name
        if content is not None:
            path.write_bytes(content)
        return rl.EllipsoidResult.load(path)
    return build


def _other_npz(tmp_path):
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    return rl.EllipsoidResult.load(tmp_path / "other.npz")


HOSTILE = [
    ("gradient inner_radius above radius", _grad(inner_radius=20.0), rl.InputError,
     "inner_radius"),
    ("solve_nominal unknown option", lambda: _lmi().solve_nominal(foo=1), rl.InputError, "foo"),
    # ellipsoid: problem, x0, radius
    ("ellipsoid problem a string", _ell(problem="lmi"), rl.InputError, "problem"),
    ("ellipsoid problem None", _ell(problem=None), rl.InputError, "problem"),
    ("ellipsoid problem a cvxpy Problem",
     _ell(problem=cp.Problem(cp.Minimize(cp.Variable()))), rl.InputError, "problem"),
    ("ellipsoid x0 too short", _ell(x0=np.zeros(2)), rl.InputError, "x0"),
    ("ellipsoid x0 a matrix", _ell(x0=np.zeros((3, 1))), rl.InputError, "x0"),
    ("ellipsoid x0 NaN", _ell(x0=[np.nan, 0.0, 0.0]), rl.InputError, "x0"),
    ("ellipsoid x0 inf", _ell(x0=[np.inf, 0.0, 0.0]), rl.InputError, "x0"),
    ("ellipsoid x0 strings", _ell(x0=["0", "0", "0"]), rl.InputError, "x0"),
    ("ellipsoid x0 None", _ell(x0=None), rl.InputError, "x0"),
    ("ellipsoid x0 complex", _ell(x0=np.zeros(3) + 1j), rl.InputError, "x0"),
    ("ellipsoid x0 mapping missing P", _ell(x0={}), rl.InputError, "P"),
    ("ellipsoid radius 0", _ell(radius=0.0), rl.InputError, "radius"),
    ("ellipsoid radius negative", _ell(radius=-1.0), rl.InputError, "radius"),
    ("ellipsoid radius NaN", _ell(radius=np.nan), rl.InputError, "radius"),
    ("ellipsoid radius a list", _ell(radius=[10.0]), rl.InputError, "radius"),
    ("ellipsoid radius 1e200", _ell(radius=1e200), rl.InputError, "radius"),
    # ellipsoid: eps, delta, mu
    ("ellipsoid eps 0", _ell(eps=0.0), rl.InputError, "eps"),
    ("ellipsoid eps 1", _ell(eps=1.0), rl.InputError, "eps"),
    ("ellipsoid eps negative", _ell(eps=-0.5), rl.InputError, "eps"),
    ("ellipsoid eps NaN", _ell(eps=np.nan), rl.InputError, "eps"),
    ("ellipsoid eps a string", _ell(eps="0.9"), rl.InputError, "eps"),
    ("ellipsoid eps None", _ell(eps=None), rl.InputError, "eps"),
    ("ellipsoid eps 90 (percent)", _ell(eps=90), rl.InputError, "eps"),
    ("ellipsoid eps a one-element array", _ell(eps=np.array([0.9])), rl.InputError, "eps"),
    ("ellipsoid delta 0", _ell(delta=0.0), rl.InputError, "delta"),
    ("ellipsoid delta 1.5", _ell(delta=1.5), rl.InputError, "delta"),
    ("ellipsoid delta True", _ell(delta=True), rl.InputError, "delta"),
    ("ellipsoid mu 0", _ell(mu=0.0), rl.InputError, "mu"),
    ("ellipsoid mu negative", _ell(mu=-1e-6), rl.InputError, "mu"),
    ("ellipsoid mu inf", _ell(mu=np.inf), rl.InputError, "mu"),
    ("ellipsoid mu above vol E0", _ell(mu=1e30), rl.InputError, "mu must be smaller"),
    # ellipsoid: options
    ("ellipsoid rng negative", _ell(rng=-1), rl.InputError, "rng"),
    ("ellipsoid rng a string", _ell(rng="seed"), rl.InputError, "rng"),
    ("ellipsoid rng a float", _ell(rng=1.5), rl.InputError, "rng"),
    ("ellipsoid max_iter 0", _ell(max_iter=0), rl.InputError, "max_iter"),
    ("ellipsoid max_iter negative", _ell(max_iter=-5), rl.InputError, "max_iter"),
    ("ellipsoid max_iter a float", _ell(max_iter=2.5), rl.InputError, "max_iter"),
    ("ellipsoid max_iter a string", _ell(max_iter="10"), rl.InputError, "max_iter"),
    ("ellipsoid max_iter True", _ell(max_iter=True), rl.InputError, "max_iter"),
    ("ellipsoid cut unknown", _ell(cut="deepest"), rl.InputError, "cut"),
    ("ellipsoid cut None", _ell(cut=None), rl.InputError, "cut"),
    ("ellipsoid early_update a string", _ell(early_update="yes"), rl.InputError,
     "early_update"),
    ("ellipsoid margin negative", _ell(margin=-1.0), rl.InputError, "margin"),
    ("ellipsoid margin NaN", _ell(margin=np.nan), rl.InputError, "margin"),
    ("ellipsoid margin of the wrong length", _ell(margin=[0.0, 0.0, 0.0]), rl.InputError,
     "margin"),
    ("ellipsoid margin a string", _ell(margin="0"), rl.InputError, "margin"),
    ("ellipsoid callback not callable", _ell(callback=3), rl.InputError, "callback"),
    ("ellipsoid checkpoint an int", _ell(checkpoint=3), rl.InputError, "checkpoint"),
    ("ellipsoid checkpoint empty", _ell(checkpoint=""), rl.InputError, "checkpoint"),
    ("ellipsoid checkpoint_every 0", _ell(checkpoint="ck.npz", checkpoint_every=0),
     rl.InputError, "checkpoint_every"),
    ("ellipsoid progress 1", _ell(progress=1), rl.InputError, "progress"),
    # gradient
    ("gradient inner_radius 0", _grad(inner_radius=0.0), rl.InputError, "inner_radius"),
    ("gradient radius NaN", _grad(radius=np.nan), rl.InputError, "radius"),
    ("gradient eps 1", _grad(eps=1.0), rl.InputError, "eps"),
    ("gradient delta a string", _grad(delta="0.1"), rl.InputError, "delta"),
    ("gradient x0 wrong shape", _grad(x0=np.zeros(5)), rl.InputError, "x0"),
    ("gradient max_iter 0", _grad(max_iter=0), rl.InputError, "max_iter"),
    ("gradient rng a list", _grad(rng=[1, 2]), rl.InputError, "rng"),
    ("gradient callback a string", _grad(callback="print"), rl.InputError, "callback"),
    ("gradient margin negative", _grad(margin=-0.1), rl.InputError, "margin"),
    # sequential
    ("sequential problem a string", _seq(problem="lmi"), rl.InputError, "problem"),
    ("sequential eps 0", _seq(eps=0.0), rl.InputError, "eps"),
    ("sequential delta 1", _seq(delta=1.0), rl.InputError, "delta"),
    ("sequential iterations 0", _seq(iterations=0), rl.InputError, "iterations"),
    ("sequential iterations a float", _seq(iterations=2.5), rl.InputError, "iterations"),
    ("sequential x0 wrong shape", _seq(x0=np.zeros(7)), rl.InputError, "x0"),
    ("sequential radius negative", _seq(radius=-1.0), rl.InputError, "radius"),
    ("sequential margin NaN", _seq(margin=np.nan), rl.InputError, "margin"),
    ("sequential solver_options a list", _seq(solver_options=[1]), rl.InputError,
     "solver_options"),
    ("sequential callback an int", _seq(callback=1), rl.InputError, "callback"),
    ("sequential_schedule d 0", lambda: rl.sequential_schedule(0.9, 0.1, 0, 3), rl.InputError,
     "d"),
    ("sequential_schedule iterations -1", lambda: rl.sequential_schedule(0.9, 0.1, 3, -1),
     rl.InputError, "iterations"),
    # kappa and max_updates
    ("kappa l negative", lambda: rl.kappa(-1, 0.9, 0.1), rl.InputError, "l must be"),
    ("kappa l a float", lambda: rl.kappa(1.5, 0.9, 0.1), rl.InputError, "l must be"),
    ("kappa l True", lambda: rl.kappa(True, 0.9, 0.1), rl.InputError, "l must be"),
    ("kappa eps 1", lambda: rl.kappa(0, 1.0, 0.1), rl.InputError, "eps"),
    ("kappa delta NaN", lambda: rl.kappa(0, 0.9, np.nan), rl.InputError, "delta"),
    ("max_updates n 0", lambda: rl.max_updates(0, 1.0, 1e-6), rl.InputError, "n must be"),
    ("max_updates n a float", lambda: rl.max_updates(2.0, 1.0, 1e-6), rl.InputError,
     "n must be"),
    ("max_updates mu 0", lambda: rl.max_updates(3, 1.0, 0.0), rl.InputError, "mu"),
    ("max_updates mu above vol E0", lambda: rl.max_updates(3, 0.0, 2.0), rl.InputError,
     "mu must be smaller"),
    ("log_unit_ball_volume n 0", lambda: rl.log_unit_ball_volume(0), rl.InputError, "n"),
    ("log_volume_ratio n a string", lambda: rl.log_volume_ratio("3"), rl.InputError, "n"),
    # RobustLMI construction and distributions
("blocks a string", lambda: rl.RobustLMI("P << 0"), rl.InputError, "blocks"),
    ("blocks None", lambda: rl.RobustLMI(None), rl.InputError, "blocks"),
    ("blocks holding a number", lambda: rl.RobustLMI([3.0]), rl.InputError, "blocks"),
    ("blocks holding an array", lambda: rl.RobustLMI([np.eye(2)]), rl.InputError, "blocks"),
    ("Uniform low above high", lambda: rl.Uniform(1.0, -1.0), rl.InputError, "low"),
    ("Uniform NaN", lambda: rl.Uniform(np.nan, 1.0), rl.InputError, "low"),
    ("Uniform shapes that do not broadcast", lambda: rl.Uniform([0, 0, 0], [1, 1]),
     rl.InputError, "broadcast"),
    ("Uniform of a dict", lambda: rl.Uniform({"a": 1}, 2), rl.InputError, "low"),
    ("TruncatedNormal low above high", lambda: rl.TruncatedNormal(0, 1, 1, -1), rl.InputError,
     "low"),
    ("TruncatedNormal std negative", lambda: rl.TruncatedNormal(0, -1, -1, 1), rl.InputError,
     "std"),
    ("TruncatedNormal std NaN", lambda: rl.TruncatedNormal(0, np.nan, -1, 1), rl.InputError,
     "std"),
    ("TruncatedNormal mean inf", lambda: rl.TruncatedNormal(np.inf, 1, -1, 1), rl.InputError,
     "mean"),
    ("Derived fn not callable", lambda: rl.Derived(3, of=(cp.Parameter(name="d"),)),
     rl.InputError, "fn"),
    ("Derived of a number", lambda: rl.Derived(np.sin, of=3), rl.InputError, "of"),
    ("Derived of a Variable", lambda: rl.Derived(np.sin, of=(cp.Variable(name="v"),)),
     rl.InputError, "of"),
    ("uncertainty keyed by a Variable",
     lambda: rl.RobustLMI([_block_var()], {cp.Variable(name="v"): rl.Uniform(0, 1)}),
     rl.InputError, "uncertainty"),
    ("uncertainty keyed by a string",
     lambda: rl.RobustLMI([_block_var()], {"d": rl.Uniform(0, 1)}), rl.InputError,
     "uncertainty"),
    ("a vector parameter with a Uniform of the wrong shape",
     lambda: rl.UncertaintySet({cp.Parameter(3, name="v"): rl.Uniform([0, 0], [1, 1])}),
     rl.InputError, "'v'"),
    # deterministic solves
    ("solve_grid k 0", lambda: _lmi().solve_grid(0), rl.InputError, "k must be"),
    ("solve_grid k negative", lambda: _lmi().solve_grid(-3), rl.InputError, "k must be"),
    ("solve_grid k a string", lambda: _lmi().solve_grid("5"), rl.InputError, "k must be"),
    ("solve_grid k 10^7", lambda: _lmi().solve_grid(10**7), rl.TooLargeError, "solve_grid"),
    ("solve_scenario n_samples 0", lambda: _lmi().solve_scenario(0, rng=0), rl.InputError,
     "n_samples"),
    ("solve_scenario n_samples a float", lambda: _lmi().solve_scenario(10.0, rng=0),
     rl.InputError, "n_samples"),
    ("solve_scenario n_samples 10^9", lambda: _lmi().solve_scenario(10**9, rng=0),
     rl.TooLargeError, "scenario"),
    ("solve_scenario rng a string", lambda: _lmi().solve_scenario(10, rng="x"), rl.InputError,
     "rng"),
    ("solve_nominal objective a string", lambda: _lmi().solve_nominal("min trace"),
     rl.InputError, "objective"),
    ("solve_nominal objective a number", lambda: _lmi().solve_nominal(3.0), rl.InputError,
     "objective"),
    ("solve_at deltas of the wrong width", lambda: _lmi().solve_at(np.zeros((2, 3))),
     rl.InputError, "deltas"),
    ("solve_at deltas NaN", lambda: _lmi().solve_at([[np.nan]]), rl.InputError, "deltas"),
    ("solve_at deltas strings", lambda: _lmi().solve_at([["0"]]), rl.InputError, "deltas"),
    # compiled LMI
    ("evaluate x wrong length", lambda: _aff().evaluate(np.zeros(4), [[0.0]]), rl.InputError,
     "x"),
    ("evaluate deltas 3-D", lambda: _aff().evaluate(np.zeros(3), np.zeros((1, 1, 1))),
     rl.InputError, "deltas"),
    ("feasible deltas inf", lambda: _aff().feasible(np.zeros(3), [[np.inf]]), rl.InputError,
     "deltas"),
    ("unpack x wrong length", lambda: _aff().unpack(np.zeros(2)), rl.InputError, "x"),
    ("unpack x NaN", lambda: _aff().unpack([np.nan] * 3), rl.InputError, "x"),
    ("pack a value with NaN", lambda: _lmi_pack_nan(), rl.InputError, "P"),
    ("margins of the wrong length", lambda: _aff().margins([0.0] * 5), rl.InputError,
     "margin"),
    # Monte Carlo
    ("probability x wrong length", _mc(x=np.zeros(4)), rl.InputError, "x"),
    ("probability x NaN", _mc(x=[np.nan, 0.0, 0.0]), rl.InputError, "x"),
    ("probability n 10^13", _mc(n=10**13, rng=0), rl.TooLargeError, "n_samples"),
    ("probability samples of the wrong width", _mc(n=None, samples=np.zeros((3, 2))),
     rl.InputError, "samples"),
    ("probability samples 1-D", _mc(n=None, samples=np.zeros(3)), rl.InputError, "samples"),
    ("probability executor a string", _mc(rng=0, executor="dask"), rl.InputError,
     "executor"),
    ("probability executor an int", _mc(rng=0, executor=4), rl.InputError, "executor"),
    ("probability problem a string", lambda: rl.probability_of_feasibility("lmi", [0.0], 10),
     rl.InputError, "problem"),
    # statistics
    ("clopper_pearson n a float", lambda: rl.clopper_pearson(1, 10.0), rl.InputError, "n must"),
    ("clopper_pearson confidence NaN", lambda: rl.clopper_pearson(1, 10, np.nan),
     rl.InputError, "confidence"),
    ("clopper_pearson k a numpy bool", lambda: rl.clopper_pearson(np.bool_(True), 10),
     rl.InputError, "k must"),
    ("scenario_sample_size eps NaN", lambda: rl.scenario_sample_size(np.nan, 1e-3, 10),
     rl.InputError, "eps"),
    ("scenario_sample_size beta negative", lambda: rl.scenario_sample_size(0.1, -1e-3, 10),
     rl.InputError, "beta"),
    ("scenario_sample_size d a float", lambda: rl.scenario_sample_size(0.1, 1e-3, 2.5),
     rl.InputError, "d must"),
    ("scenario_sample_size d a string", lambda: rl.scenario_sample_size(0.1, 1e-3, "3"),
     rl.InputError, "d must"),
    # svec and smat
    ("svec of a non-square matrix", lambda: rl.svec(np.zeros((2, 3))), rl.InputError, "M"),
    ("svec of a 3-D array", lambda: rl.svec(np.zeros((2, 2, 2))), rl.InputError, "M"),
    ("svec of a vector", lambda: rl.svec(np.zeros(3)), rl.InputError, "M"),
    ("svec of NaN", lambda: rl.svec(np.full((2, 2), np.nan)), rl.InputError, "M"),
    ("svec of None", lambda: rl.svec(None), rl.InputError, "M"),
    ("smat of a length that is no triangle number", lambda: rl.smat(np.zeros(4)),
     rl.InputError, "v"),
    ("smat of a matrix", lambda: rl.smat(np.zeros((3, 3))), rl.InputError, "v"),
    ("smat of inf", lambda: rl.smat([np.inf, 0.0, 1.0]), rl.InputError, "v"),
    ("smat of complex numbers", lambda: rl.smat([1j, 0.0, 1.0]), rl.InputError, "v"),
    # comparisons, runs, bisection
    ("compare an unknown method", lambda: rl.compare(_lmi(), methods=("nominal", "magic")),
     rl.InputError, "magic"),
    ("compare n_samples 0", lambda: rl.compare(_lmi(), methods=("nominal",), n_samples=0),
     rl.InputError, "n_samples"),
    ("compare grid_k 0", lambda: rl.compare(_lmi(), methods=("grid",), grid_k=0),
     rl.InputError, "grid_k"),
    ("compare scenario_eps 1", lambda: rl.compare(_lmi(), methods=("scenario",),
                                                 scenario_eps=1.0), rl.InputError,
     "scenario_eps"),
    ("compare problem a string", lambda: rl.compare("lmi"), rl.InputError, "problem"),
    ("run_many an unknown method", lambda: rl.run_many("magic", _lmi(), [{}]), rl.InputError,
     "magic"),
    ("run_many runs not mappings", lambda: rl.run_many("nominal", _lmi(), [1, 2]),
     rl.InputError, "runs"),
    ("run_seeds seeds a string", lambda: rl.run_seeds("ellipsoid", _lmi(), "012"),
     rl.InputError, "seeds"),
    ("bisect low above high", lambda: _bisect(5.0, 1.0), rl.InputError, "low"),
    ("bisect low NaN", lambda: _bisect(np.nan, 1.0), rl.InputError, "low"),
    ("bisect rtol 0", lambda: _bisect(1.0, 5.0, rtol=0.0), rl.InputError, "rtol"),
    ("bisect max_steps 0", lambda: _bisect(1.0, 5.0, max_steps=0), rl.InputError,
     "max_steps"),
    ("bisect parameter a Variable", lambda: _bisect(1.0, 5.0, parameter=cp.Variable()),
     rl.InputError, "parameter"),
    ("bisect an unknown method", lambda: _bisect(1.0, 5.0, method="magic"), rl.InputError,
     "magic"),
    # parallel
    ("executor_spec workers a string", _spec(workers="2"), rl.InputError, "workers"),
    ("executor_spec workers negative", _spec(workers=-2), rl.InputError, "workers"),
    ("executor_spec scheduler http", _spec(scheduler="http://127.0.0.1:8786"), rl.InputError,
     "scheduler"),
    ("executor_spec scheduler port 0", _spec(scheduler="tcp://127.0.0.1:0"), rl.InputError,
     "scheduler"),
    ("executor_spec scheduler port 70000", _spec(scheduler="tcp://127.0.0.1:70000"),
     rl.InputError, "scheduler"),
    ("executor_spec scheduler an int", _spec(scheduler=8786), rl.InputError, "scheduler"),
    ("executor_spec scheduler with a path", _spec(scheduler="tcp://host:8786/x"),
     rl.InputError, "scheduler"),
    ("check_scheduler timeout 0", lambda: check_scheduler("tcp://127.0.0.1:1", 0.0),
     rl.InputError, "timeout"),
    ("check_scheduler a bad address", lambda: check_scheduler("127.0.0.1:8786"),
     rl.InputError, "scheduler"),
    ("map_tasks executor a string", lambda: rl.parallel.map_tasks(abs, [(1,)], executor="x"),
     rl.InputError, "executor"),
    ("spawn_generators n 0", lambda: rl.parallel.spawn_generators(0, 0), rl.InputError, "n"),
    ("spawn_generators rng a string", lambda: rl.parallel.spawn_generators("a", 2),
     rl.InputError, "rng"),
    ("chunk_slices size 0", lambda: rl.parallel.chunk_slices(10, 0), rl.InputError, "size"),
    # files
    ("load of a missing file", _bad_file(None), rl.FileFormatError, "does not exist"),
    ("load of an empty file", _bad_file(b""), rl.FileFormatError, "r.npz"),
    ("load of a text file", _bad_file(b"hello world\n"), rl.FileFormatError, "r.npz"),
    ("load of a truncated zip", _bad_file(b"PK\x03\x04" + b"\x00" * 20), rl.FileFormatError,
     "r.npz"),
    ("load of an npz written by NumPy", _other_npz, rl.FileFormatError, "not a robustlmi"),
    ("load of a folder", lambda tmp_path: rl.EllipsoidResult.load(tmp_path), rl.FileFormatError,
     "is a folder"),
    ("load of an int", lambda tmp_path: rl.EllipsoidResult.load(3), rl.InputError, "path"),
    # lpv: plants
    ("plant A not square", _plant(A=[[1.0, 2.0]]), rl.InputError, "A"),
    ("plant B1 rows wrong", _plant(B1=[[1.0], [2.0]]), rl.InputError, "B1"),
    ("plant C2 columns wrong", _plant(C2=[[1.0, 2.0]]), rl.InputError, "C2"),
    ("plant D11 shape wrong", _plant(D11=[[0.0, 0.0]]), rl.InputError, "D11"),
    ("plant A NaN", _plant(A=[[np.nan]]), rl.InputError, "A"),
    ("plant B2 strings", _plant(B2=[["1"]]), rl.InputError, "B2"),
    ("plant D22 complex", _plant(D22=[[1j]]), rl.InputError, "D22"),
    ("plant C1 None", _plant(C1=None), rl.InputError, "C1"),
    ("GriddedPlant points and plants of different counts",
     lambda: rl.lpv.GriddedPlant([[0.0], [1.0]], [_good_plant()]), rl.InputError,
     r"plants must have one entry per point \(2\); got 1"),
    ("GriddedPlant no plants", lambda: rl.lpv.GriddedPlant(np.zeros((0, 1)), []),
     rl.InputError, r"points must be a finite \(m, s\) array; got shape \(0, 1\)"),
    ("GriddedPlant points NaN",
     lambda: rl.lpv.GriddedPlant([[np.nan]], [_good_plant()]), rl.InputError, "points"),
    ("GriddedPlant names of the wrong count",
     lambda: rl.lpv.GriddedPlant([[0.0]], [_good_plant()], names=("a", "b")), rl.InputError,
     "names"),
    # lpv: norms
    ("hinf_norm A not square", _hinf(np.zeros((2, 3)), _B2, _C2, _D2), rl.InputError, "A"),
    ("hinf_norm B rows wrong", _hinf(_A2, np.ones((3, 1)), _C2, _D2), rl.InputError, "B"),
    ("hinf_norm C columns wrong", _hinf(_A2, _B2, np.ones((1, 3)), _D2), rl.InputError, "C"),
    ("hinf_norm D shape wrong", _hinf(_A2, _B2, _C2, np.zeros((2, 2))), rl.InputError, "D"),
    ("hinf_norm A NaN", _hinf(np.full((2, 2), np.nan), _B2, _C2, _D2), rl.InputError, "A"),
    ("hinf_norm B strings", _hinf(_A2, [["1"], ["1"]], _C2, _D2), rl.InputError, "B"),
    ("hinf_norm missing D", _hinf(_A2, _B2, _C2), rl.InputError, "hinf_norm"),
    ("hinf_norm of a string", _hinf("sys"), rl.InputError, "hinf_norm"),
    ("hinf_norm n_grid 0", _hinf(_A2, _B2, _C2, _D2, n_grid=0), rl.InputError, "n_grid"),
    ("hinf_norm rtol negative", _hinf(_A2, _B2, _C2, _D2, rtol=-1.0), rl.InputError, "rtol"),
    ("hinf_norm rtol NaN", _hinf(_A2, _B2, _C2, _D2, rtol=np.nan), rl.InputError, "rtol"),
    ("hinf_norm max_iter 0", _hinf(_A2, _B2, _C2, _D2, max_iter=0), rl.InputError, "max_iter"),
    ("hinf_norm of a discrete-time system",
     _hinf(control.ss(0.5, 1.0, 1.0, 0.0, 0.1)), rl.InputError, "continuous-time"),
    ("lpvnorm points of the wrong count",
     lambda: rl.lpv.lpvnorm([_stable_ss(), _stable_ss()], points=[0.0]), rl.InputError,
     "points"),
    ("lpvnorm points NaN", lambda: rl.lpv.lpvnorm([_stable_ss()], points=[np.nan]),
     rl.InputError, "points"),
    ("lpvnorm loops of different state counts",
     lambda: rl.lpv.lpvnorm([_stable_ss(), control.ss(-1.0, 1.0, 1.0, 0.0)]), rl.InputError,
     "same number of states"),
    ("lpvnorm a loop of numbers", lambda: rl.lpv.lpvnorm([3.0]), rl.InputError,
     r"closed_loops\[0\]"),
    ("lpvnorm a tuple of three matrices", lambda: rl.lpv.lpvnorm([(_A2, _B2, _C2)]),
     rl.InputError, r"closed_loops\[0\]"),
    ("lpvnorm an empty list", lambda: rl.lpv.lpvnorm([]), rl.InputError, "closed_loops"),
    # this round's new names: scenario strategies, ParametricPlant, verify_continuum
    ("solve_scenario strategy unknown", lambda: _lmi().solve_scenario(10, rng=0,
                                                                     strategy="fast"),
     rl.InputError, "strategy"),
    ("solve_scenario strategy None", lambda: _lmi().solve_scenario(10, rng=0, strategy=None),
     rl.InputError, "strategy"),
    ("solve_scenario beta 0", lambda: _lmi().solve_scenario(10, rng=0, beta=0.0),
     rl.InputError, "beta"),
    ("solve_scenario beta 2", lambda: _lmi().solve_scenario(10, rng=0, beta=2.0),
     rl.InputError, "beta"),
    ("solve_scenario beta a string", lambda: _lmi().solve_scenario(10, rng=0, beta="0.1"),
     rl.InputError, "beta"),
    ("solve_matrix_cube objective a string", lambda: _lmi().solve_matrix_cube("min"),
     rl.InputError, "objective"),
    ("ParametricPlant bounds of 3 columns",
     lambda: rl.lpv.ParametricPlant(_no_plant, [[0, 1, 2]]), rl.InputError, "bounds"),
    ("ParametricPlant bounds low above high",
     lambda: rl.lpv.ParametricPlant(_no_plant, [[1, 0]]), rl.InputError, "bounds"),
    ("ParametricPlant bounds NaN",
     lambda: rl.lpv.ParametricPlant(_no_plant, [[np.nan, 1]]), rl.InputError, "bounds"),
    ("ParametricPlant fn not callable", lambda: rl.lpv.ParametricPlant(3, [[0, 1]]),
     rl.InputError, "fn must be callable"),
    ("ParametricPlant names of the wrong count",
     lambda: rl.lpv.ParametricPlant(_no_plant, [[0, 1]], names=("a", "b")), rl.InputError,
     "names"),
    ("ParametricPlant domain not callable",
     lambda: rl.lpv.ParametricPlant(_no_plant, [[0, 1]], domain=3), rl.InputError, "domain"),
    ("verify_continuum of strings", lambda: rl.lpv.verify_continuum("d", None, 10),
     rl.InputError, "plant must be a ParametricPlant"),
    ("solve_matrix_cube unknown option", lambda: _lmi().solve_matrix_cube(foo=1),
     rl.InputError, "foo"),
    ("GriddedPlant plants of numbers", lambda: rl.lpv.GriddedPlant([[0.0]], [3.0]),
     rl.InputError, r"plants\[0\]"),
    ("GriddedPlant plants not a sequence", lambda: rl.lpv.GriddedPlant([[0.0]], 3.0),
     rl.InputError, "plants must be a sequence"),
]


def _no_plant(rho):
    return None


def _block_var():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    return P << 0


def _lmi_pack_nan():
    problem, P, _ = _lyapunov()
    return problem.compile().pack({P: np.full((2, 2), np.nan)})


def _bisect(low, high, **kw):
    P = cp.Variable((2, 2), symmetric=True, name="P")
    g = cp.Parameter(name="gamma", nonneg=True, value=1.0)
    problem = rl.RobustLMI([P - g * np.eye(2) << 0, P >> np.eye(2)])
    kw.setdefault("parameter", g)
    return rl.bisect(problem, low, high, **kw)


def test_one_constraint_instead_of_a_list_is_one_block():
    P = cp.Variable((2, 2), symmetric=True, name="P")
    res = rl.RobustLMI(P + np.eye(2) << 0).solve_nominal()
    assert res.success and np.linalg.eigvalsh(res.variables[P]).max() < -1 + 1e-6


def test_the_list_holds_at_least_a_hundred_cases():
    assert len(HOSTILE) >= 100
    assert len({c[0] for c in HOSTILE}) == len(HOSTILE)


@pytest.mark.parametrize(("call", "error", "match"), [c[1:] for c in HOSTILE],
                         ids=[c[0] for c in HOSTILE])
def test_hostile_input_gets_a_named_error(call, error, match, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    takes_path = call.__code__.co_varnames[:call.__code__.co_argcount] == ("tmp_path",)
    with pytest.raises(error, match=match) as info:
        call(tmp_path) if takes_path else call()
    assert isinstance(info.value, rl.RobustLMIError)
    text = str(info.value)
    assert "\n" not in text.strip() or len(text) < 600
