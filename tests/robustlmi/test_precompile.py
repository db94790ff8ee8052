"""The background compile (`robustlmi.precompile`): its warmers compile, into numba's disk
cache, the same type specialisations as the real work, and the waiting side of its protocol.

The cache tests run real subprocesses on a fresh ``NUMBA_CACHE_DIR``: one runs the warmers,
the next runs different real work (other sizes, other problems) and must compile nothing.
"""

import json
import os
import subprocess
import sys
import textwrap
import threading
import time

import pytest

from robustlmi import precompile as pc
from robustlmi.errors import InputError

_resolve = pc.resolve
WARMERS = ("robustlmi.precompile:ellipsoid", "robustlmi.precompile:definiteness",
           "robustlmi.precompile:interpolation")

# Real work unlike the warmers' (an LPV bounded-real problem, 200 Monte Carlo samples, a sign
# test of 5 × 5 blocks, a 5-point scattered controller), then what was compiled rather than
# loaded from the cache.
REAL_WORK = textwrap.dedent("""
    import json
    import numpy as np
    import robustlmi as rl
    from robustlmi import definiteness, kernels, precompile, testproblems
    from robustlmi.lpv import LPVController, interpolation
    tp = testproblems.lpv_bounded_real(p=2, rng=1)
    aff = tp.problem.compile()
    res = rl.ellipsoid(aff, np.zeros(aff.n), 100.0, eps=0.2, delta=0.2, mu=0.5, rng=3, max_iter=50)
    rl.probability_of_feasibility(aff, res.x, 200, rng=4)
    H = np.random.default_rng(5).normal(size=(4, 5, 5))
    definiteness.negative_definite(np.ones((3, 4)), H + H.transpose(0, 2, 1), np.ones(3, bool))
    pts = [[0.0, 0.0], [2.0, 0.1], [1.0, 3.0], [2.5, 2.0], [0.2, 1.5]]
    k = LPVController(pts, -np.ones((5, 3, 3)), np.ones((5, 3, 2)), np.ones((5, 1, 3)))
    k.evaluate_batch(np.array([[1.0, 1.0], [9.0, 9.0]]), clip=True)
    misses = {d.py_func.__name__: sum(d.stats.cache_misses.values()) for d in (
        kernels.fill_h, kernels.run_batch, definiteness.classify, interpolation._scattered)}
    started = precompile.Precompile(%r).started
    print(json.dumps({"misses": misses, "started": list(started)}))
""")


def _python(code_or_args, cache, **kw):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    args = ["-c", code_or_args] if isinstance(code_or_args, str) else list(code_or_args)
    return subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True,
                          check=True, timeout=600, **kw)


def test_warmers_compile_what_real_work_then_loads(tmp_path):
    """After the warmers ran in one process, different real work in the next compiles none
    of their kernels (all loaded from the disk cache), and a new `Precompile` of the same
    warmers has nothing left to start."""
    warm = _python(["-m", "robustlmi.precompile", *WARMERS], tmp_path)
    lines = warm.stdout.split("\n")
    assert [ln.split(" ")[:2] for ln in lines if ln] == [["done", w] for w in WARMERS]
    out = _python(REAL_WORK % (WARMERS,), tmp_path)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["misses"] == {"fill_h": 0, "run_batch": 0, "classify": 0, "_scattered": 0}
    assert result["started"] == []


FORKED = textwrap.dedent("""
    import sys
    from robustlmi import precompile
    child = precompile.Forked(%r)
    lines = child.stdout.read().decode().splitlines()
    print(repr([ln.split(" ")[:2] for ln in lines]), child.wait(), file=sys.stderr)
""")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the fork path is Linux's")
def test_a_forked_background_compiles_what_its_parent_then_loads(tmp_path):
    """The Linux path: a fork of the process runs the warmers and exits 0 after its report
    lines; the parent (which imported everything before the fork) then runs the real work
    and compiles none of the kernels, loading them from the cache the child wrote."""
    out = _python(FORKED % (list(WARMERS),) + REAL_WORK % ((),), tmp_path)
    assert out.stderr.strip().splitlines()[-1] == f"{[['done', w] for w in WARMERS]!r} 0"
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["misses"] == {"fill_h": 0, "run_batch": 0, "classify": 0, "_scattered": 0}


def test_without_warmers_the_same_work_compiles(tmp_path):
    """The check above can fail: on a fresh cache, the real work compiles every kernel."""
    out = _python(REAL_WORK % ((),), tmp_path)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert all(v == 1 for v in result["misses"].values()), result


def test_main_reports_each_warmer_in_order(capsys):
    """The protocol `Precompile.wait` reads: one line per warmer, a failure reported, not
    raised, and the next warmer still run."""
    assert pc.main(["robustlmi.precompile:nothing_here", "robustlmi.precompile:definiteness"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("failed robustlmi.precompile:nothing_here InputError: warmers:")
    assert lines[1].split(" ")[:2] == ["done", "robustlmi.precompile:definiteness"]


@pytest.mark.parametrize("name", ["robustlmi.precompile", "no_such_module:f",
                                  "robustlmi.precompile:main", "", 3])
def test_resolve_refuses_what_is_not_a_warmer(name):
    with pytest.raises(InputError, match="warmers: expected 'module:function'"):
        pc.resolve(name)


def test_unknown_warmer_is_refused_before_anything_starts():
    with pytest.raises(InputError, match="no_such"):
        pc.Precompile(["robustlmi.precompile:ellipsoid", "robustlmi.precompile:no_such"])


def test_switched_off_or_cached_starts_nothing(monkeypatch):
    monkeypatch.setenv(pc.ENV_SWITCH, "0")
    monkeypatch.setattr(pc, "in_disk_cache", lambda kernel: False)
    with pc.Precompile(WARMERS) as background:
        assert background.started == ()
        assert background.wait(WARMERS) == 0.0
    monkeypatch.delenv(pc.ENV_SWITCH)
    monkeypatch.setattr(pc, "in_disk_cache", lambda kernel: True)
    assert pc.Precompile(WARMERS).started == ()


def _fake_background(monkeypatch, script):
    """`Precompile` with every warmer uncompiled, a spare core, and ``script`` (real Python)
    in place of the background compiler."""
    monkeypatch.setattr(pc, "in_disk_cache", lambda kernel: False)
    monkeypatch.setattr(pc, "_spare_core", lambda: True)
    monkeypatch.setattr(pc, "_launch", lambda names: subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stdin=subprocess.DEVNULL,
        bufsize=0))


def test_quick_warmers_stay_here_and_run_while_the_background_is_busy(monkeypatch):
    """The quick warmers are not given to the background; they run here while the awaited
    warmer is still being compiled, then `wait` reads its line."""
    _fake_background(monkeypatch, "import time; time.sleep(1.0); "
                     "print('done robustlmi.precompile:ellipsoid 1.0', flush=True)")
    with pc.Precompile(WARMERS) as background:
        assert background.started == WARMERS[:1]
        assert background.here == list(WARMERS[1:])
        assert background.wait(WARMERS[:1]) > 0.0
        assert background.ran_here == list(WARMERS[1:]) and background.here == []
        assert background.failed == {}
        assert background.wait(WARMERS) == 0.0  # all done or here: nothing to wait for


def test_quick_warmers_are_left_alone_when_the_background_has_answered(monkeypatch):
    _fake_background(monkeypatch, "print('done robustlmi.precompile:ellipsoid 0.1', "
                     "flush=True); import time; time.sleep(0.5)")
    with pc.Precompile(WARMERS) as background:
        time.sleep(0.3)  # the line is in the pipe before the stage asks
        background.wait(WARMERS[:1])
        assert background.ran_here == [] and background.here == list(WARMERS[1:])


def test_wait_records_a_failure_and_does_not_hang_when_the_process_ends(monkeypatch):
    monkeypatch.setattr(pc, "ENV_SWITCH", "UNUSED_SWITCH")
    _fake_background(monkeypatch, "print('failed robustlmi.precompile:ellipsoid Boom: no', "
                     "flush=True)")
    with pc.Precompile(WARMERS[:1]) as background:
        assert background.started == WARMERS[:1] and background.here == []
        background.wait(WARMERS[:1])
        assert background.failed == {WARMERS[0]: "Boom: no"}
        assert background.wait(WARMERS[:1]) == 0.0
    assert background._proc is None


def test_a_failing_quick_warmer_is_recorded_not_raised(monkeypatch):
    def broken():
        raise RuntimeError("no compiler")

    broken.kernels, broken.quick = (None,), True  # a kernel that is never in the cache
    monkeypatch.setattr(pc, "resolve", lambda name: broken if name == "x:broken"
                        else _resolve(name))
    _fake_background(monkeypatch, "import time; time.sleep(0.5); "
                     "print('done robustlmi.precompile:ellipsoid 0.5', flush=True)")
    with pc.Precompile(["robustlmi.precompile:ellipsoid", "x:broken"]) as background:
        background.wait(["robustlmi.precompile:ellipsoid"])
        assert background.failed == {"x:broken": "RuntimeError: no compiler"}
        assert background.ran_here == ["x:broken"]


CLOSE = textwrap.dedent("""
    import json, time
    from robustlmi import precompile as pc
    pc._spare_core = lambda: True
    with pc.Precompile(["robustlmi.precompile:ellipsoid"]) as background:
        proc = background._proc
        running = proc.poll() is None
        t0 = time.perf_counter()
    print(json.dumps({"kind": type(proc).__name__, "running": running,
                      "ended": proc.poll() is not None, "seconds": time.perf_counter() - t0}))
""")


def test_close_ends_a_running_compile(tmp_path):
    """Leaving the block ends a background compile that is still running (a real one, on a
    fresh cache, in a process of its own), at once: a fork on Linux."""
    result = json.loads(_python(CLOSE, tmp_path).stdout.strip().splitlines()[-1])
    linux = sys.platform.startswith("linux")
    assert result["kind"] == ("Forked" if linux else "Popen")
    assert result["running"] and result["ended"] and result["seconds"] < 5.0, result


def test_with_another_thread_running_the_background_is_a_fresh_interpreter(monkeypatch):
    """No fork while another Python thread runs (it could hold a lock the child needs): the
    background is then ``python -m robustlmi.precompile``, and its lines arrive as well."""
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait)
    thread.start()
    try:
        proc = pc._launch(["robustlmi.precompile:nothing_here"])
        assert isinstance(proc, subprocess.Popen)
        line = proc.stdout.read().decode()
        assert proc.wait() == 0
    finally:
        stop.set()
        thread.join()
    assert line.startswith("failed robustlmi.precompile:nothing_here InputError:")
