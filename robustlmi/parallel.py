"""Embarrassingly parallel loops through a standard ``concurrent.futures.Executor``.

Every parallel loop of the toolkit takes ``executor=``: ``None`` runs the tasks serially in
this process; any `concurrent.futures.Executor` runs them there (a
``ProcessPoolExecutor``, an ``mpi4py.futures`` pool, or a Dask client's
``get_executor()``; a Dask ``Client`` itself is accepted). The library never imports Dask:
it recognises a Dask client or executor by its type's module, and imports
``distributed`` only when a scheduler address is given to `open_executor`.

Same numbers whatever runs it
-----------------------------
A loop is cut into tasks whose boundaries do not depend on the number of workers (fixed
chunk sizes), each task gets its own random stream from ``SeedSequence.spawn`` in task order
(`spawn_generators`) or a copy of the caller's stream (`copy_generators`), and
the results are assembled in task order (`map_tasks`, `map_shared`). Serial,
2-process and cluster runs therefore give bit-identical results.

Large inputs are sent once
--------------------------
`map_shared` runs ``fn(shared, *task)`` for many small tasks that all need one large
object (a compiled `AffineLMI`, a `RobustLMI`). On Dask
the object is scattered to every worker once (``Client.scatter(broadcast=True)``) and each
task carries only a reference to it; on any other executor the tasks are grouped into one
contiguous group per worker, so that the object is pickled once per worker, not once per
task. The grouping changes only how the tasks travel, never what each computes. A
`Shared` made by `share` serves several calls (a bisection's rounds) with one
scatter. On a worker the object is shared by the worker's threads; a task that changes it
holds `exclusive`.

Failures
--------
A task that raises, or a worker that dies, ends the loop with a `ParallelError` that
names the task (a toolkit error raised by the task itself, e.g. an ``InputError``, is
re-raised as it is); no partial result is returned. Dask reschedules the tasks of a dead
worker by itself (``distributed.scheduler.allowed-failures``, 3 by default) before giving up,
and a scattered input whose every copy died with its workers is sent again; a process pool
does not retry.
"""

from __future__ import annotations

import contextlib
import copy
import itertools
import math
import multiprocessing
import os
import pickle
import re
import socket
import struct
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import progress as progress_bars
from .checks import positive_float, positive_int
from .errors import InputError, ParallelError, RobustLMIError

__all__ = [
    "ExecutorSpec",
    "ParallelError",
    "Shared",
    "as_executor",
    "check_scheduler",
    "chunk_slices",
    "copy_generators",
    "exclusive",
    "executor_spec",
    "map_shared",
    "map_tasks",
    "open_executor",
    "share",
    "spawn_generators",
    "stop_workers",
    "worker_count",
]


def as_executor(executor: Any) -> Executor | None:
    """Return ``executor`` as a `concurrent.futures.Executor` (or None for serial).

    Parameters
    ----------
    executor : None, concurrent.futures.Executor or dask.distributed.Client
        A Dask ``Client`` (anything with ``get_executor()``) is converted with it.
    """
    if executor is None or isinstance(executor, Executor):
        return executor
    get = getattr(executor, "get_executor", None)
    if callable(get):
        return get()
    raise InputError(
        "executor must be None, a concurrent.futures.Executor or a Dask Client; got "
        f"{type(executor).__name__}"
    )


def _dask_client(executor: Any):
    """The ``distributed.Client`` behind ``executor`` (a Client or its executor), else None.

    Recognised by the type's module, so that Dask is never imported here.
    """
    module = type(executor).__module__ or ""
    if not module.startswith("distributed"):
        return None
    if callable(getattr(executor, "scatter", None)):  # a Client
        return executor
    client = getattr(executor, "_client", None)  # distributed.cfexecutor.ClientExecutor
    return client if callable(getattr(client, "scatter", None)) else None


def worker_count(executor: Any) -> int:
    """How many tasks ``executor`` runs at once (1 for None).

    A ``ProcessPoolExecutor`` or ``ThreadPoolExecutor``: its ``max_workers``; a Dask client or
    its executor: the threads of the workers connected now (at least 1); an ``mpi4py``
    pool: its ``num_workers``; any other executor: ``os.cpu_count()``.
    """
    ex = as_executor(executor)
    if ex is None:
        return 1
    client = _dask_client(executor)
    if client is not None:
        return max(1, sum(client.nthreads().values()))
    for attr in ("_max_workers", "num_workers"):
        value = getattr(ex, attr, None)
        if isinstance(value, int) and value >= 1:
            return value
    return os.cpu_count() or 1


def spawn_generators(rng: np.random.Generator | int | None, n: int) -> list[np.random.Generator]:
    """``n`` independent generators, one per task, from ``SeedSequence.spawn`` (task order).

    Parameters
    ----------
    rng : numpy.random.Generator, int or None
        The parent stream: an int seeds ``SeedSequence(rng)``; a Generator is spawned with
        ``Generator.spawn`` (which draws no numbers from it).
    n : int
        Number of tasks.
    """
    n = positive_int("n", n)
    if isinstance(rng, np.random.Generator):
        return rng.spawn(n)
    if rng is None or (isinstance(rng, int | np.integer) and not isinstance(rng, bool)
                       and rng >= 0):
        seq = np.random.SeedSequence(None if rng is None else int(rng))
        return [np.random.default_rng(s) for s in seq.spawn(n)]
    raise InputError(f"rng must be a numpy Generator, a non-negative int or None; got {rng!r}")


def copy_generators(options: Mapping) -> dict:
    """``dict(options)`` with every ``numpy.random.Generator`` value replaced by a copy.

    A task that draws from a copy starts from the state the caller's generator had, wherever
    it runs: serially, the tasks would otherwise continue one another's stream, while on
    workers each gets the state it had when the task was sent.
    """
    return {k: copy.deepcopy(v) if isinstance(v, np.random.Generator) else v
            for k, v in options.items()}


def chunk_slices(n: int, size: int) -> list[slice]:
    """Consecutive slices of ``range(n)`` of length ``size`` (the last may be shorter)."""
    n = positive_int("n", n)
    size = positive_int("size", size)
    return [slice(lo, min(lo + size, n)) for lo in range(0, n, size)]


_EXCLUSIVE = threading.RLock()


@contextlib.contextmanager
def exclusive() -> Iterator[None]:
    """Hold this process's lock for a task that changes a shared object while it runs.

    The object of `map_shared` is one object per worker process, used by all of the
    worker's threads (a Dask worker with several threads, a ``ThreadPoolExecutor``). A task
    that sets a CVXPY parameter's value or solves a CVXPY problem (which writes the
    variables' values) runs inside ``with exclusive():``, so that such tasks run one at a
    time per process.
    """
    with _EXCLUSIVE:
        yield


def map_tasks(
    fn: Callable[..., Any],
    tasks: Iterable[Sequence[Any]],
    *,
    executor: Any = None,
    progress: bool = False,
    desc: str = "tasks",
) -> list[Any]:
    """``[fn(*task) for task in tasks]``, run on ``executor``, results in task order.

    Parameters
    ----------
    fn : callable
        A picklable (module-level) function when the executor runs other processes.
    tasks : iterable of tuples
        The argument tuples, one per task (each is sent with its task).
    executor : None, Executor or Dask Client
        Where to run (see `as_executor`); None runs serially here.
    progress : bool
        Show a tqdm bar over the tasks (total = number of tasks).
    desc : str
        Label of the bar and of error messages.

    Raises
    ------
    ParallelError
        A task raised or its worker died; the message names the task.
    """
    tasks = [tuple(t) for t in tasks]
    ex = as_executor(executor)
    bar = _bar(progress, len(tasks), desc)
    try:
        if ex is None:
            return [_run_serial(fn, t, bar) for t in tasks]
        labels = [f"task {i} of {len(tasks)}" for i in range(len(tasks))]
        futures = _submit_all(lambda: (ex.submit(fn, *t) for t in tasks), desc)
        return list(_results(futures, labels, [1] * len(tasks), desc, bar))
    finally:
        if bar is not None:
            bar.close()


def map_shared(
    fn: Callable[..., Any],
    shared: Any,
    tasks: Iterable[Sequence[Any]],
    *,
    executor: Any = None,
    progress: bool = False,
    desc: str = "tasks",
    costs: Sequence[float] | None = None,
) -> list[Any]:
    """``[fn(shared, *task) for task in tasks]`` with ``shared`` sent to each worker once.

    Parameters
    ----------
    fn : callable
        A picklable (module-level) function when the executor runs other processes. It may
        be called from several threads of one process with the same ``shared`` object: it
        must not change it, or must do so inside ``with exclusive():``.
    shared : object or Shared
        The large input every task needs (e.g. ``(affine_lmi, x)``). Objects inside it keep
        their identity on the worker (one pickle), so a CVXPY problem and its parameters
        travel together. A `Shared` from `share` is sent once for all the
        calls that use it.
    tasks : iterable of tuples
        The small per-task arguments.
    executor : None, Executor or Dask Client
        None runs serially here. On Dask ``shared`` is scattered to every worker once and
        each task is submitted alone (so a dead worker's tasks are rescheduled one by
        one); on another executor the tasks go in ``worker_count(executor)`` contiguous
        groups, one pickle of ``shared`` per group.
    progress : bool
        Show a tqdm bar over the tasks.
    desc : str
        Label of the bar and of error messages.
    costs : sequence of float, optional
        An estimate of each task's cost (any unit). On a non-Dask executor the groups are
        then filled longest first, each task to the group with the least cost so far
        (instead of contiguous ranges), so that one slow group does not keep the others
        idle. The results, and their order, do not depend on it.

    Raises
    ------
    ParallelError
        A task (or a group of tasks) raised or its worker died; no partial result is
        returned.
    """
    tasks = [tuple(t) for t in tasks]
    if costs is not None:
        costs = [float(c) for c in costs]
        if len(costs) != len(tasks) or not all(math.isfinite(c) and c >= 0 for c in costs):
            raise InputError(f"costs must be {len(tasks)} finite numbers >= 0 (one per task); "
                             f"got {costs!r}")
    ex = as_executor(executor)
    with contextlib.ExitStack() as stack:
        if not isinstance(shared, Shared):
            shared = stack.enter_context(share(shared, executor))
        bar = _bar(progress, len(tasks), desc)
        if bar is not None:
            stack.callback(bar.close)
        if ex is None:
            return [_run_serial(fn, (shared.value, *t), bar) for t in tasks]
        if not tasks:
            return []
        if _dask_client(executor) is not None:
            if shared._client is None:
                raise InputError("map_shared: the Shared input was made for another "
                                 "executor; make it with share(value, executor)")
            return _map_dask(shared, fn, tasks, desc, bar)
        groups = (_balanced_groups(costs, worker_count(ex)) if costs is not None else
                  [list(range(a, b)) for a, b in _groups(len(tasks), worker_count(ex))])
        labels = [f"tasks {_ranges(g)} of {len(tasks)} (group {k} of {len(groups)})"
                  for k, g in enumerate(groups)]
        value = shared.value
        futures = _submit_all(lambda: (ex.submit(_run_group, fn, value, [tasks[i] for i in g])
                                       for g in groups), desc)
        out: list[Any] = [None] * len(tasks)
        for g, part in zip(groups, _results(futures, labels, [len(g) for g in groups], desc,
                                            bar), strict=True):
            for i, r in zip(g, part, strict=True):
                out[i] = r
        return out


class _Whole:
    """Holds the shared object so that Dask pickles it in one piece.

    Dask serializes a bare tuple, list or dict element by element, which would give a
    CVXPY problem and its parameter separate copies on the worker; an object of this class
    is pickled as a whole, and the objects inside it keep their identity.
    """

    def __init__(self, value: Any) -> None:
        self.value = value


def _call_whole(fn, whole: _Whole, *task) -> Any:
    return fn(whole.value, *task)


_RESCATTERS = 3
"""How often `map_shared` sends the shared input again after Dask lost every copy."""


class Shared:
    """A large input for several `map_shared` calls, sent to Dask workers once.

    Made by `share`; pass it as ``shared`` to `map_shared`. On Dask the object is
    scattered on first use and the same copies serve every later call (and are sent again
    only if every worker holding one died); on other executors it is the object itself.
    """

    def __init__(self, value: Any, client=None) -> None:
        self.value = value
        self._client = client
        self._ref = None
        self.sends = 0

    def ref(self):
        """The Dask future of the scattered object (scattered now if it has no live copy)."""
        if self._ref is None or self._ref.status != "finished":
            self.release()
            [self._ref] = self._client.scatter([_Whole(self.value)], broadcast=True,
                                               hash=False)
            self.sends += 1
        return self._ref

    def release(self) -> None:
        """Let Dask forget the scattered copies."""
        if self._ref is not None:
            self._ref.release()
            self._ref = None


@contextlib.contextmanager
def share(value: Any, executor: Any = None) -> Iterator[Shared]:
    """Send ``value`` once for several `map_shared` calls on ``executor``.

    Examples
    --------
    ``with share((problem, x), ex) as data: a = map_shared(f, data, t1, executor=ex);
    b = map_shared(f, data, t2, executor=ex)`` scatters ``(problem, x)`` once on Dask.
    """
    handle = Shared(value, _dask_client(executor))
    try:
        yield handle
    finally:
        handle.release()


def _map_dask(handle: Shared, fn, tasks, desc, bar) -> list[Any]:
    """Run the tasks on the copies of ``handle``'s object; send it again if all were lost.

    Scattered data cannot be recomputed: if every worker holding it dies, the tasks that
    need it are cancelled. Then it is sent again (up to ``_RESCATTERS`` times) and the tasks
    without a result are submitted again; Dask itself reruns the tasks of a dead worker.
    """
    client = handle._client
    results: dict[int, Any] = {}
    for attempt in range(_RESCATTERS + 1):
        try:
            ref = handle.ref()
        except Exception as exc:
            raise ParallelError(f"{desc}: could not send the shared input to the Dask workers "
                                f"({type(exc).__name__}: {exc})" + _pickle_hint(exc)) from exc
        pending = [i for i in range(len(tasks)) if i not in results]
        futures = _submit_all(
            lambda pending=pending, ref=ref: (
                client.submit(_call_whole, fn, ref, *tasks[i], pure=False) for i in pending),
            desc)
        labels = [f"task {i} of {len(tasks)}" for i in pending]
        try:
            for i, result in zip(pending, _results(futures, labels, [1] * len(pending),
                                                   desc, bar), strict=True):
                results[i] = result
        except ParallelError:
            if ref.status == "finished" or attempt == _RESCATTERS:
                raise
            continue  # every copy of the shared input was lost: send it again
        return [results[i] for i in range(len(tasks))]
    raise AssertionError("unreachable")  # pragma: no cover


def _groups(n: int, k: int) -> list[tuple[int, int]]:
    """``min(n, k)`` contiguous ranges covering ``range(n)``, sizes differing by at most 1."""
    k = max(1, min(n, k))
    edges = [i * n // k for i in range(k + 1)]
    return list(itertools.pairwise(edges))


def _balanced_groups(costs: Sequence[float], k: int) -> list[list[int]]:
    """``min(n, k)`` groups of task indices, longest task first into the group with the least
    summed cost (ties: the one with fewer tasks, then the lower group, so that tasks of zero
    cost still spread); each group in task order."""
    n = len(costs)
    k = max(1, min(n, k))
    groups: list[list[int]] = [[] for _ in range(k)]
    load = [0.0] * k
    for i in sorted(range(n), key=lambda i: (-costs[i], i)):
        g = min(range(k), key=lambda g: (load[g], len(groups[g]), g))
        groups[g].append(i)
        load[g] += costs[i]
    return [sorted(g) for g in groups if g]


def _ranges(indices: list[int]) -> str:
    """``[0, 1, 2, 5]`` as ``"0-2, 5"`` (for messages)."""
    parts, start = [], None
    for a, b in itertools.zip_longest(indices, indices[1:]):
        start = a if start is None else start
        if b != a + 1:
            parts.append(str(a) if start == a else f"{start}-{a}")
            start = None
    return ", ".join(parts)


def _run_group(fn, shared, tasks) -> list[Any]:
    return [fn(shared, *t) for t in tasks]


def _run_serial(fn, task: tuple, bar) -> Any:
    out = fn(*task)
    if bar is not None:
        bar.update(1)
    return out


def _submit_all(submit: Callable[[], Iterable], desc: str) -> list:
    futures: list = []
    try:
        for f in submit():
            futures.append(f)
    except RobustLMIError:
        _cancel(futures)
        raise
    except Exception as exc:
        _cancel(futures)
        raise ParallelError(f"{desc}: could not submit task {len(futures)} to the executor "
                            f"({type(exc).__name__}: {exc})" + _pickle_hint(exc)) from exc
    return futures


def _results(futures: list, labels: list[str], sizes: list[int], desc: str, bar) -> Iterator:
    """Yield the results of ``futures`` in order; the first failure cancels the rest, raises."""
    for fut, label, size in zip(futures, labels, sizes, strict=True):
        try:
            result = fut.result()
        except RobustLMIError:
            _cancel(futures)
            raise
        except BaseException as exc:
            _cancel(futures)
            if isinstance(exc, KeyboardInterrupt):
                raise
            raise ParallelError(
                f"{desc}: {label} failed on the executor ({type(exc).__name__}: {exc}); "
                "no partial result is returned" + _pickle_hint(exc)
            ) from exc
        if bar is not None:
            bar.update(size)
        yield result


def _pickle_hint(exc: BaseException) -> str:
    if isinstance(exc, pickle.PicklingError) or "pickle" in str(exc).lower():
        return (". Work sent to other processes must pickle: define functions (a Derived "
                "parameter's fn, a callback, an oracle) at module level, not as lambdas or "
                "closures, or use a Dask client (cloudpickle)")
    return ""


def _cancel(futures) -> None:
    for f in futures:
        f.cancel()


def _bar(progress: bool, total: int, desc: str):
    if not progress:
        return None
    return progress_bars.bar(total, desc, "task")


@dataclass(frozen=True)
class ExecutorSpec:
    """What runs the parallel parts of a command (recorded in reports).

    Attributes
    ----------
    kind : str
        ``"serial"``, ``"processes"`` or ``"dask"``.
    workers : int or None
        Number of local processes (``"processes"``).
    scheduler : str or None
        Address of the Dask scheduler (``"dask"``).
    """

    kind: str
    workers: int | None = None
    scheduler: str | None = None

    def describe(self) -> str:
        """One line for a report."""
        if self.kind == "processes":
            return f"{self.workers} local processes"
        if self.kind == "dask":
            return f"Dask scheduler {self.scheduler}"
        return "serial (this process)"


_ADDRESS = re.compile(r"^(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9]([A-Za-z0-9.-]*[A-Za-z0-9])?)"
                      r":(\d{1,5})$")
"""A Dask scheduler address: tcp:// or tls://, a host name, IPv4 or [IPv6] address, a port."""


def executor_spec(workers: int | None = None, scheduler: str | None = None) -> ExecutorSpec:
    """Check ``--workers`` / ``--scheduler`` values and return what they ask for.

    Parameters
    ----------
    workers : int, optional
        Number of local worker processes (≥ 1).
    scheduler : str, optional
        Dask scheduler address ``tcp://host:port``.
    """
    if workers is not None and scheduler is not None:
        raise InputError("give workers or scheduler, not both")
    if scheduler is not None:
        match = _ADDRESS.match(scheduler) if isinstance(scheduler, str) else None
        if not match or not 1 <= int(match.group(4)) <= 65535:
            raise InputError("scheduler must be an address tcp://host:port (or tls://, port "
                             f"1-65535); got {scheduler!r}")
        return ExecutorSpec("dask", scheduler=scheduler)
    if workers is not None:
        return ExecutorSpec("processes", workers=positive_int("workers", workers))
    return ExecutorSpec("serial")


CONNECT_TIMEOUT: float = 10.0
"""Seconds `open_executor` waits for a Dask scheduler to connect and answer."""

_HANDSHAKE_MAX_BYTES = 1 << 16
"""Largest first message accepted from a Dask scheduler (its handshake is about 100 bytes)."""


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Check that a Dask scheduler answers at ``address`` before Dask itself connects.

    A Dask peer sends its handshake (a small framed message) as soon as a connection opens;
    Dask's client reads it without a time limit and allocates whatever length its first 8
    bytes announce. This opens a plain socket, reads the first message within ``timeout``
    and checks that it is a Dask handshake: a server that says nothing (an HTTP server) or
    answers other bytes is named here instead of hanging Dask or exhausting memory.
    For ``tls://`` only the TCP connection is checked (the handshake is encrypted).

    Parameters
    ----------
    address : str
        ``tcp://host:port`` or ``tls://host:port``.
    timeout : float
        Seconds for the connection and the handshake together.

    Raises
    ------
    InputError
        ``address`` is not a scheduler address.
    ParallelError
        Nothing listens there, it does not answer in time, or what answers is not Dask.
    """
    executor_spec(scheduler=address)
    timeout = positive_float("timeout", timeout)
    scheme, rest = address.split("://", 1)
    host, port = rest.rsplit(":", 1)
    deadline = time.monotonic() + timeout
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout) as sock:
            if scheme == "tcp":
                _read_handshake(sock, address, deadline)
    except TimeoutError as exc:
        raise ParallelError(
            f"the Dask scheduler {address} did not answer within {timeout:g} s (a Dask "
            "scheduler sends its handshake at once): is this the scheduler's address and "
            "port, not a dashboard's or another server's?") from exc
    except OSError as exc:
        raise ParallelError(f"could not connect to the Dask scheduler {address}: "
                            f"{exc.strerror or exc}") from exc


def _read_handshake(sock: socket.socket, address: str, deadline: float) -> None:
    """Read a Dask peer's first message from ``sock`` and check that it is a handshake."""
    (size,) = struct.unpack("Q", _recv_exact(sock, 8, deadline))
    body = _recv_exact(sock, size, deadline) if 16 <= size <= _HANDSHAKE_MAX_BYTES else b""
    frames = _unpack_frames(body)
    if frames is not None:
        with contextlib.suppress(Exception):  # not Dask's encoding: not a Dask handshake
            from distributed.protocol import loads  # Dask only when a scheduler is asked for

            message = loads(frames, deserialize=False)
            if isinstance(message, dict) and "python" in message:
                return
    raise ParallelError(
        f"{address} answered, but not as a Dask scheduler (its first message is not a Dask "
        f"handshake: the first bytes announce {size} bytes): is this the scheduler's "
        "address and port, not another server's?")


def _unpack_frames(body: bytes) -> list[bytes] | None:
    """The frames of a Dask message body (count, lengths, frames), or None if inconsistent."""
    if len(body) < 16:
        return None
    (count,) = struct.unpack_from("Q", body)
    if not 1 <= count <= 16 or len(body) < 8 * (count + 1):
        return None
    lengths = struct.unpack_from(f"{count}Q", body, 8)
    start = 8 * (count + 1)
    if start + sum(lengths) != len(body):
        return None
    edges = list(itertools.accumulate(lengths, initial=start))
    return [body[a:b] for a, b in itertools.pairwise(edges)]


def _recv_exact(sock: socket.socket, n: int, deadline: float) -> bytes:
    """``n`` bytes from ``sock`` before ``deadline`` (``time.monotonic``), or raise."""
    chunks, got = [], 0
    while got < n:
        sock.settimeout(max(deadline - time.monotonic(), 1e-3))
        chunk = sock.recv(min(n - got, 1 << 16))
        if not chunk:
            raise ConnectionResetError(0, "the server closed the connection without a "
                                          "Dask handshake")
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def stop_workers(ex: ProcessPoolExecutor, timeout: float = 5.0) -> None:
    """Cancel the queued tasks of ``ex`` and end its worker processes now.

    ``ProcessPoolExecutor.shutdown`` waits for the running tasks (minutes for an SDP), and a
    process killed without it leaves its workers computing: an interrupted run must stop
    them. Python 3.14's ``terminate_workers`` does this; before it, the pool's processes are
    only reachable through its ``_processes`` attribute.
    """
    terminate = getattr(ex, "terminate_workers", None)
    if callable(terminate):  # pragma: no cover - Python >= 3.14
        terminate()
        return
    processes = list((getattr(ex, "_processes", None) or {}).values())
    ex.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout)


@contextlib.contextmanager
def open_executor(spec: ExecutorSpec) -> Iterator[Executor | None]:
    """Start what ``spec`` asks for and yield its executor (None for serial); shut it after.

    ``"processes"`` starts a ``ProcessPoolExecutor`` with ``spec.workers`` processes (ended
    at once by `stop_workers` when the block is left by an exception or an interrupt), started
    by a ``forkserver`` (a worker forked straight from a process in which Clarabel has run can
    hang on a lock that one of its threads held at the fork: seen with the F-16 study's SDPs);
    ``"dask"`` checks the scheduler's handshake (`check_scheduler`), connects a
    ``dask.distributed.Client`` to it (Dask is imported only here) and yields its
    ``get_executor()``.

    Raises
    ------
    ParallelError
        The scheduler cannot be reached, does not answer within `CONNECT_TIMEOUT`
        seconds, or is not a Dask scheduler.
    """
    if spec.kind == "serial":
        yield None
        return
    if spec.kind == "processes":
        context = multiprocessing.get_context("forkserver")
        ex = ProcessPoolExecutor(max_workers=spec.workers, mp_context=context)
        try:
            yield ex
        except BaseException:  # interrupted or failed: nobody will read the running tasks
            stop_workers(ex)
            raise
        ex.shutdown(wait=True)
        return
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise InputError(
            "a Dask scheduler needs dask[distributed]: pip install 'robustlmi[distributed]'"
        ) from exc
    check_scheduler(spec.scheduler, timeout=CONNECT_TIMEOUT)
    try:
        client = Client(spec.scheduler, timeout=CONNECT_TIMEOUT)
    except Exception as exc:
        raise ParallelError(f"could not connect to the Dask scheduler {spec.scheduler}: "
                            f"{type(exc).__name__}: {exc}") from exc
    try:
        yield client.get_executor()
    finally:
        client.close()
