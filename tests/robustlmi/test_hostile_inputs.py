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
