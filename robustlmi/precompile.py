"""Compile numba kernels in a second process while this one works (the first run after install).

numba compiles a kernel the first time it is called and keeps the machine code in its disk
cache (``cache=True``), so a run with an empty cache (the first after install, a fresh
``NUMBA_CACHE_DIR``) pays every compile inside the step that first calls the kernel. Where a
core is spare, `Precompile` takes that work off the critical path:

* it starts one more process that runs each *warmer* in the order the run will need them,
  and reports each one as it finishes: on Linux, with no other Python thread running, a
  fork of this one (`os.fork`: nothing to import again, so it starts compiling at once),
  else a fresh interpreter (``python -m robustlmi.precompile WARMER ...``);
* a warmer is a tiny workload through the same public functions as the real work (a few
  ellipsoid iterations, one interpolation, ...), so numba compiles the same type
  specialisations and writes them to the disk cache;
* before a step that calls a warmer's kernels, `Precompile.wait` blocks until that warmer has
  finished; the step then loads the kernels from the cache instead of compiling them;
* a ``quick`` warmer (about a second of compile) stays in this process: `Precompile.wait`
  runs it while it would otherwise sit idle waiting for the background.

The machine code is the same either way, and so are the results. `Precompile` starts nothing
(every `wait` returns at once) where it cannot help: when every warmer's kernels are already
in the disk cache, on a single core, with numba's JIT disabled, or with the environment
variable ``ROBUSTLMI_PRECOMPILE=0``. A warmer that fails is reported and skipped: the step
then compiles its kernels itself, as without `Precompile`.

The warmers of this package are `ellipsoid` (Algorithm 1's kernels), `definiteness` (the
Monte Carlo's sign test) and `interpolation` (scattered-grid LPV interpolation); other
packages declare their own with `warmer` and name them ``"module:function"``.
"""

from __future__ import annotations

import importlib
import os
import select
import signal
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TextIO

import cvxpy as cp
import numba
import numpy as np
from numba.core import config as numba_config

from . import kernels
from .definiteness import classify, negative_definite
from .ellipsoid import ellipsoid as run_ellipsoid
from .errors import InputError
from .lpv import interpolation as lpv_interpolation
from .lpv.controller import LPVController
from .problem import RobustLMI
from .uncertainty import Uniform

ENV_SWITCH = "ROBUSTLMI_PRECOMPILE"
"""Environment variable: ``0`` turns background compilation off."""


def warmer(*kernels, quick: bool = False) -> Callable:
    """Mark a function as a warmer of the numba ``kernels`` it compiles (their dispatchers).

    The kernels tell `Precompile` whether the warmer is needed: it is skipped when every
    one of them already has an entry in numba's disk cache. A ``quick`` warmer (about a
    second of compile) is not given to the background process: `Precompile.wait` runs it in
    this process while a stage would otherwise sit idle waiting for the background.
    """
    def mark(fn: Callable) -> Callable:
        fn.kernels = tuple(kernels)
        fn.quick = bool(quick)
        return fn
    return mark


def resolve(name: str) -> Callable:
    """The warmer named ``"module:function"``.

    Raises
    ------
    InputError
        When ``name`` is not of that form, or names no function marked by `warmer`.
    """
    module, _, attr = str(name).partition(":")
    try:
        fn = getattr(importlib.import_module(module), attr, None) if module and attr else None
    except ImportError:
        fn = None
    if fn is None or not hasattr(fn, "kernels"):
        raise InputError(f"warmers: expected 'module:function' names of functions marked "
                         f"by robustlmi.precompile.warmer; got {name!r}")
    return fn


def in_disk_cache(kernel) -> bool:
    """Whether numba's disk cache holds an index for ``kernel`` (a ``cache=True`` dispatcher).

    An index means an earlier process compiled and cached at least one specialisation; a
    kernel without ``cache=True``, or a numba without this layout, counts as not cached.
    """
    try:
        return Path(kernel._cache._cache_file._index_path).exists()
    except AttributeError:
        return False


def _spare_core() -> bool:
    """True when this process may use more than one core and numba's JIT is on."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        cores = os.cpu_count() or 1
    return cores > 1 and not numba_config.DISABLE_JIT and os.environ.get(ENV_SWITCH, "1") != "0"


class Precompile:
    """Warmers run in a background process, in order; `wait` for one before using its kernels.

    Parameters
    ----------
    warmers : sequence of str
        ``"module:function"`` names of `warmer` functions, in the order the run needs them.
        Checked here (`resolve`); those whose kernels are all in the disk cache are dropped.

    Attributes
    ----------
    started : tuple of str
        The warmers given to the background process (empty: nothing to do, or no spare core).
    here : list of str
        The ``quick`` warmers still to run in this process while a `wait` would block (the
        stages compile them themselves if no wait ever blocks).
    ran_here : list of str
        The quick warmers that ran here, in order.
    waited : float
        Seconds this process has spent in `wait` so far (the quick warmers included).
    failed : dict
        Warmers that failed, here or in the background: ``{name: message}``.

    Use it as a context manager: leaving the block ends the background process if it is
    still running (an interrupted run leaves no compiler behind).
    """

    def __init__(self, warmers: Sequence[str]) -> None:
        fns = {w: resolve(w) for w in warmers}
        needed = [w for w, fn in fns.items() if not all(in_disk_cache(k) for k in fn.kernels)]
        if not (needed and _spare_core()):
            needed = []
        self.started: tuple[str, ...] = tuple(w for w in needed if not fns[w].quick)
        self.here: list[str] = [w for w in needed if fns[w].quick]
        self.ran_here: list[str] = []
        self.waited = 0.0
        self.failed: dict[str, str] = {}
        self._done: set[str] = set()
        self._buffer = b""
        self._proc: subprocess.Popen | Forked | None = None
        if self.started:
            self._proc = _launch(self.started)

    def wait(self, names: Sequence[str]) -> float:
        """Block until each of the warmers ``names`` has finished (or failed); seconds waited.

        Names that were not started (cached already, quick, or no background process)
        return at once, as do all of them once the background process has ended. While the
        background has not reported them, the quick warmers run here, one at a time.
        """
        pending = [n for n in names if n in self.started and n not in self._done]
        if not pending or self._proc is None:
            return 0.0
        t0 = time.perf_counter()
        while any(n not in self._done for n in pending):
            if self.here and not self._line_ready():
                self._run_here(self.here.pop(0))
                continue
            line = self._read_line()
            if line is None:  # the process ended: whatever it did not report is not done
                self._done.update(self.started)
                break
            word, _, rest = line.partition(" ")
            name, _, message = rest.partition(" ")
            self._done.add(name)
            if word == "failed":
                self.failed[name] = message
        seconds = time.perf_counter() - t0
        self.waited += seconds
        return seconds

    def _run_here(self, name: str) -> None:
        """Run the quick warmer ``name`` in this process (a failure is recorded, not raised)."""
        try:
            resolve(name)()
        except Exception as exc:  # the stage then compiles the kernels itself
            self.failed[name] = f"{type(exc).__name__}: {exc}"
        self.ran_here.append(name)

    def _line_ready(self) -> bool:
        """Whether a report line can be read without blocking (True where it cannot be told,
        e.g. pipes on Windows: then `wait` just blocks)."""
        if b"\n" in self._buffer:
            return True
        try:
            return bool(select.select([self._proc.stdout], [], [], 0)[0])
        except (OSError, ValueError):
            return True

    def _read_line(self) -> str | None:
        """The next report line of the background process; None when it has ended."""
        while b"\n" not in self._buffer:
            chunk = os.read(self._proc.stdout.fileno(), 4096)
            if not chunk:
                return None
            self._buffer += chunk
        line, _, self._buffer = self._buffer.partition(b"\n")
        return line.decode("utf-8", "replace")

    def close(self) -> None:
        """End the background process (if still running) and release its pipe."""
        if self._proc is not None:
            if self._proc.poll() is None:
                self._proc.terminate()
            self._proc.wait()
            self._proc.stdout.close()
            self._proc = None

    def __enter__(self) -> Precompile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _launch(names: Sequence[str]) -> subprocess.Popen | Forked:
    """The background process running the warmers ``names`` (`main`), its report lines on
    its ``stdout``: a fork of this process on Linux when no other Python thread runs (a
    command-line run), else a fresh interpreter (a fork could inherit a lock another thread
    holds, e.g. in a notebook's kernel; fork is not safe on macOS and absent on Windows)."""
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return Forked(names)
    return subprocess.Popen([sys.executable, "-m", "robustlmi.precompile", *names],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            stdin=subprocess.DEVNULL, bufsize=0)


def _first_compile() -> None:
    """Compile a one-line function (not cached): numba sets up its typing and target
    contexts and LLVM on a process's first compile (about 0.5 s), so a fork made after this
    does not repeat it, and this process's own first real compile is that much shorter."""
    numba.njit(lambda x: x + 1.0)(1.0)


class Forked:
    """A fork of this process that runs `main` on ``names`` and exits; the parent's handle,
    with the `subprocess.Popen` methods `Precompile` uses (``stdout``, ``poll``,
    ``terminate``, ``wait``).

    The child has this process's modules and kernels already imported, so it compiles at
    once instead of importing the package again (about 2 s). It writes its report lines to a
    pipe, has its standard streams on ``os.devnull``, takes SIGINT and SIGTERM as a plain
    process does (it ends), and leaves by `os._exit`: no buffer, ``atexit`` hook or ``finally``
    block of the parent runs twice. numba's compiler is set up (`_first_compile`) before the
    fork, so that the child does not set it up again. The only other threads at the fork are
    BLAS's idle workers, which OpenBLAS re-creates in the child (its own fork handler);
    Python 3.12's warning about forking with threads is silenced for that reason.
    """

    def __init__(self, names: Sequence[str]) -> None:
        _first_compile()
        read_fd, write_fd = os.pipe()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
        if pid == 0:  # pragma: no cover - the child (its lines are what the tests read)
            self._child(names, read_fd, write_fd)
        os.close(write_fd)
        self.pid = pid
        self.stdout = os.fdopen(read_fd, "rb", buffering=0)
        self.returncode: int | None = None

    @staticmethod
    def _child(names: Sequence[str], read_fd: int, write_fd: int) -> None:  # pragma: no cover
        """Run the warmers and exit, never returning into the parent's code (whatever is
        raised, a Ctrl-C included)."""
        code = 1
        try:
            os.close(read_fd)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            null = os.open(os.devnull, os.O_RDWR)
            for fd in (0, 1, 2):
                os.dup2(null, fd)
            with os.fdopen(write_fd, "w", buffering=1) as stream:
                code = main(names, stream)
        finally:
            os._exit(code)

    def poll(self) -> int | None:
        """The exit status once the child has ended, else None."""
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def terminate(self) -> None:
        """Send SIGTERM (the child ends at once)."""
        if self.poll() is None:
            os.kill(self.pid, signal.SIGTERM)

    def wait(self) -> int:
        """Reap the child; its exit status."""
        if self.returncode is None:
            self.returncode = os.waitstatus_to_exitcode(os.waitpid(self.pid, 0)[1])
        return self.returncode


# ---- this package's warmers: tiny workloads through the public functions

def _tiny_problem():
    """A 2-variable, 2-block robust LMI in one uncertain scalar, compiled (CVXPY)."""
    x, d = cp.Variable(2, name="x"), cp.Parameter(name="d")
    blocks = [cp.bmat([[x[0] - 1.0 + 0.1 * d, 0.0], [0.0, x[1] - 1.0]]) << 0,
              cp.bmat([[-x[0] - 2.0, 0.1 * d], [0.1 * d, -x[1] - 2.0]]) << 0]
    return RobustLMI(blocks, {d: Uniform(-1.0, 1.0)}).compile()


@warmer(kernels.fill_h, kernels.run_batch)
def ellipsoid() -> None:
    """Algorithm 1's kernels (`robustlmi.kernels.run_batch`, `fill_h`): a few iterations."""
    run_ellipsoid(_tiny_problem(), np.zeros(2), 10.0, eps=0.5, delta=0.5, mu=1.0, rng=0,
                  max_iter=20)


@warmer(classify, quick=True)
def definiteness() -> None:
    """The Monte Carlo's sign test (`robustlmi.definiteness.classify`): two samples."""
    H = np.stack([-np.eye(2), 0.1 * np.eye(2)])
    negative_definite(np.array([[1.0, 0.5], [1.0, -0.5]]), H, np.ones(2, dtype=bool))


@warmer(*lpv_interpolation.ENTRY_KERNELS, quick=True)
def interpolation() -> None:
    """Scattered-grid LPV interpolation (`robustlmi.lpv.interpolation`): one controller
    evaluated inside and outside a triangle of points."""
    k = LPVController([[0.0, 0.0], [1.0, 0.0], [0.3, 1.0]], -np.ones((3, 1, 1)),
                      np.zeros((3, 1, 1)), np.zeros((3, 1, 1)))
    k.evaluate_batch(np.array([[0.4, 0.3], [2.0, 2.0]]), clip=True)


def main(argv: Sequence[str], stream: TextIO | None = None) -> int:
    """Run the warmers ``argv`` in order; print ``done NAME SECONDS`` or ``failed NAME WHY``
    for each to ``stream`` (default: standard output) as soon as it ends (the protocol
    `Precompile.wait` reads). Stops when the process that reads the lines has gone (its
    pipe is closed)."""
    for name in argv:
        t0 = time.perf_counter()
        try:
            resolve(name)()
        except Exception as exc:  # reported to the waiting process, not raised
            line = f"failed {name} {type(exc).__name__}: {exc}".replace("\n", " ")
        else:
            line = f"done {name} {time.perf_counter() - t0:.3f}"
        try:
            print(line, file=stream or sys.stdout, flush=True)
        except BrokenPipeError:
            return 0
    return 0


if __name__ == "__main__":  # pragma: no cover - run as a subprocess
    sys.exit(main(sys.argv[1:]))
