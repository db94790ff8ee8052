"""The Python side of the compiled sample-by-sample methods (ellipsoid, stochastic subgradient).

`drive` feeds a kernel of `robustlmi.kernels` batches of φ(Δ), keeps the histories,
shows progress, calls the user's callback, turns Ctrl-C into a clean stop and writes
checkpoints.  The methods share one state layout (`RunState`) and one stopping
structure (case 1: a run of κ(l) feasible samples; case 2: l reaches l̄), so one progress
display (`Progress`) fits both.

Δ is drawn from the generator `BATCH` samples at a time; iteration k uses row k mod BATCH
of batch k // BATCH.  A checkpoint therefore only needs the generator's state before the
current batch: on resume the batch is drawn again and its first k mod BATCH rows skipped, so a
resumed run sees exactly the samples of an uninterrupted one.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from . import kernels as K
from . import npzfile
from . import progress as progress_bars
from . import status as st
from .affine import AffineLMI
from .checks import as_bool
from .errors import FileFormatError

BATCH = 256
"""Δ samples drawn from the generator at a time."""


class CheckpointWarning(UserWarning):
    """A checkpoint file was ignored (damaged, or written for another problem or settings)."""


class RunState:
    """The mutable state of one run, in the arrays a kernel updates in place.

    Parameters
    ----------
    aff : AffineLMI
        The problem.
    x : ndarray, shape (n,)
        Starting point.
    Q : ndarray, shape (n, n), or None
        Shape matrix (ellipsoid) or None (methods without one).
    kappa0 : int
        κ(0).
    float0 : float
        Initial value of the method's accumulated float (ln vol E for the ellipsoid).
    """

    def __init__(self, aff: AffineLMI, x: np.ndarray, Q: np.ndarray | None, kappa0: int,
                 float0: float = 0.0) -> None:
        data, fill = aff.kernel_data()
        sizes = data[4]
        self.data, self.fill = data, fill
        self.xt = np.concatenate(([1.0], x))
        self.Q = Q
        self.H = np.zeros(data[0].size - 1)
        self.vbuf = np.concatenate([np.full(m, 1.0 / math.sqrt(m)) for m in sizes])
        self.ints = np.array([0, 0, 0, kappa0, BATCH, 0, 0], dtype=np.int64)
        self.floats = np.array([float0, 0.0])
        self.hist = (np.empty(0), np.empty(0, dtype=np.bool_), np.empty(0, dtype=np.int64),
                     np.empty(0))
        self.elapsed = 0.0
        self.resumed_at = 0
        m = int(sizes.max())
        self.ws = K.new_workspace(m)
        self.work = (np.empty(int(data[5][-1])), np.empty(sizes.size), np.empty(aff.n),
                     np.empty(aff.n), np.empty(m))

    @property
    def k(self) -> int:
        """Iterations done."""
        return int(self.ints[K.K])

    @property
    def l(self) -> int:  # noqa: E743 - the paper's name
        """Updates done."""
        return int(self.ints[K.L])

    @property
    def x(self) -> np.ndarray:
        """The current point (a view)."""
        return self.xt[1:]

    def reserve(self, extra: int) -> None:
        """Grow the history arrays so that ``extra`` more iterations fit."""
        need = self.k + extra
        if self.hist[0].size < need:
            size = max(need, 2 * self.hist[0].size, 4096)
            grown = []
            for h in self.hist:
                new = np.empty(size, dtype=h.dtype)
                new[: self.k] = h[: self.k]
                grown.append(new)
            self.hist = tuple(grown)

    def histories(self) -> tuple[np.ndarray, ...]:
        """Copies of (λ, updated, block, float history) for the iterations done."""
        return tuple(h[: self.k].copy() for h in self.hist)

    def save(self, path: Path, kind: str, settings: str, seed, rng_state) -> None:
        """Write the state as a checkpoint of ``kind``."""
        meta = {"settings": settings, "seed": jsonable(seed), "rng_state": jsonable(rng_state),
                "ints": self.ints.tolist(), "floats": self.floats.tolist(),
                "elapsed": self.elapsed}
        lam, upd, blk, vol = self.histories()
        arrays = {"x": self.x, "vbuf": self.vbuf, "lam": lam, "upd": upd, "blk": blk,
                  "vol": vol}
        if self.Q is not None:
            arrays["Q"] = self.Q
        npzfile.write(path, kind, meta, arrays)

    def restore(self, meta: dict, arrays: dict) -> None:
        """Continue from a checkpoint read by `load_checkpoint`."""
        self.xt[1:] = arrays["x"]
        if self.Q is not None:
            self.Q[...] = arrays["Q"]
        self.vbuf[...] = arrays["vbuf"]
        self.ints[...] = meta["ints"]
        self.floats[...] = meta["floats"]
        self.elapsed = float(meta["elapsed"])
        self.resumed_at = self.k
        self.hist = tuple(np.array(arrays[name], dtype=h.dtype)
                          for h, name in zip(self.hist, ("lam", "upd", "blk", "vol"), strict=True))
        if any(h.size != self.k for h in self.hist):
            raise FileFormatError("the checkpoint's histories do not match its iteration count")


def jsonable(obj):
    """A generator state or seed as JSON (arrays tagged, so `unjson` restores them)."""
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return {"__array__": obj.tolist(), "dtype": str(obj.dtype)}
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def unjson(obj):
    """Inverse of `jsonable`."""
    if isinstance(obj, dict):
        if "__array__" in obj:
            return np.array(obj["__array__"], dtype=obj["dtype"])
        return {k: unjson(v) for k, v in obj.items()}
    return obj


def load_checkpoint(path: Path, kind: str, settings: str, seed, adopt_seed: bool, n: int):
    """``(meta, arrays)`` of a usable checkpoint at ``path``, or None (with a warning why)."""
    if not path.exists():
        return None
    try:
        meta, arrays = npzfile.read(path, kind)
        if meta["settings"] != settings:
            reason = ("it was written for another problem or other settings (problem data, x0, "
                      "radius, eps, delta, mu, cut or early_update differ)")
        elif not adopt_seed and meta["seed"] != jsonable(seed):
            reason = f"it was written for another rng seed ({meta['seed']!r}, not {seed!r})"
        else:
            if arrays["x"].shape != (n,) or len(meta["ints"]) != 7:
                raise FileFormatError(f"{str(path)!r} has inconsistent arrays")
            return meta, arrays
    except (FileFormatError, KeyError) as exc:
        reason = f"it cannot be read ({exc})"
    warnings.warn(f"ignoring the {kind} {str(path)!r}: {reason}; starting from iteration 0 "
                  "(the file will be overwritten)", CheckpointWarning, stacklevel=4)
    return None


class Progress:
    """Two tqdm bars, one per stopping case.

    The first shows the current run of feasible samples against κ(l): the run stops feasible
    (case 1) when it fills.  The second shows the updates l against l̄: the run stops with no
    solution (case 2) when it fills.  Whichever fills first ends the run, so a run that stops
    feasible at a small fraction of l̄ is not an abort.
    """

    def __init__(self, enabled: bool, l_bar: int, kap: int, max_iter: int | None,
                 name: str) -> None:
        self.enabled = as_bool("progress", enabled)
        if not enabled:
            return
        self.max_iter = max_iter
        self.run = progress_bars.bar(kap, f"{name} case 1: feasible run / κ(l)", "sample",
                                position=0, leave=True)
        self.upd = progress_bars.bar(l_bar, f"{name} case 2: updates l / l̄", "update",
                                position=1, leave=True)

    def show(self, k: int, l: int, run: int, kap: int) -> None:
        """Redraw with the counters after k iterations."""
        if not self.enabled:
            return
        if kap != self.run.total:
            self.run.reset(total=kap)
        self.run.n = run
        cap = "" if self.max_iter is None else f" of max_iter {self.max_iter}"
        self.run.set_postfix_str(f"iteration {k}{cap}", refresh=False)
        self.run.refresh()
        self.upd.n = l
        self.upd.refresh()

    def close(self, status: str) -> None:
        """Label both bars with the final status and close them."""
        if not self.enabled:
            return
        self.run.set_description(f"{status}: feasible run / κ(l)", refresh=False)
        self.upd.set_description(f"{status}: updates l / l̄", refresh=False)
        self.run.close()
        self.upd.close()


class Checkpointer:
    """Where and how often `drive` saves a `RunState`."""

    def __init__(self, path: Path, kind: str, settings: str, seed, every: float) -> None:
        self.path, self.kind, self.settings, self.seed, self.every = (
            path, kind, settings, seed, every)

    def save(self, state: RunState, rng_state) -> None:
        """Write the checkpoint now."""
        state.save(self.path, self.kind, self.settings, self.seed, rng_state)


def drive(aff: AffineLMI, state: RunState, gen: np.random.Generator,
          step: Callable[[np.ndarray, bool], int], *, l_bar: int, max_iter: int | None,
          progress: Progress, callback, checkpoint: Checkpointer | None = None,
          point_name: str = "centre") -> tuple[int, str, str]:
    """Run ``step(phis, single) -> code`` batch by batch until it returns a stop code.

    Returns ``(code, status, message)``: ``status`` and ``message`` are set only when the
    run was stopped by the callback or Ctrl-C (status ``"stopped"``); otherwise the caller
    maps ``code``.  BLAS and LAPACK run single-threaded inside the loop (threadpoolctl):
    threads only slow down the small matrices of one iteration.
    """
    ints = state.ints
    snap: tuple = (-1, None)  # (batch index, generator state before drawing that batch)

    def rng_state():
        j = state.k // BATCH
        return snap[1] if snap[0] == j else gen.bit_generator.state

    code, status, message = K.CONTINUE, "", ""
    phis = None
    K.fill_h(state.xt, state.fill, state.H)
    t0 = last_save = time.perf_counter()
    try:
        with threadpool_limits(limits=1):
            if max_iter is not None and state.k >= max_iter:  # resumed past this call's cap
                code = K.MAX_ITER
            while code == K.CONTINUE:
                if phis is None or ints[K.POS] >= BATCH:
                    if checkpoint and time.perf_counter() - last_save >= checkpoint.every:
                        state.elapsed += time.perf_counter() - t0
                        t0 = last_save = time.perf_counter()
                        checkpoint.save(state, rng_state())
                    j = state.k // BATCH
                    snap = (j, gen.bit_generator.state)
                    phis = np.ascontiguousarray(aff.uncertainty.phi(
                        aff.uncertainty.sample(BATCH, gen)), dtype=float)
                    ints[K.POS] = state.k - j * BATCH
                state.reserve(BATCH)
                code = step(phis, callback is not None)
                k, hist = state.k, state.hist
                progress.show(k, state.l, int(ints[K.RUN]), int(ints[K.KAPPA]))
                if code in K.STOPS_BEFORE_CALLBACK:
                    break
                if callback is not None and callback({
                    "k": k - 1, "l": state.l, "lam": float(hist[0][k - 1]),
                    "updated": bool(hist[1][k - 1]), "kappa": int(ints[K.KAPPA]),
                    "run": int(ints[K.RUN]), "x": state.x.copy(),
                }):
                    status, message = st.STOPPED, f"stopped by the callback at iteration {k}"
                    break
    except KeyboardInterrupt:
        status = st.STOPPED
        message = f"interrupted at iteration {state.k}; the last {point_name} is kept"
    finally:
        state.elapsed += time.perf_counter() - t0
        progress.close(status or STATUS.get(code, ""))
        if checkpoint and (status == st.STOPPED or code == K.MAX_ITER):
            checkpoint.save(state, rng_state())
    return code, status, message


STATUS = {
    K.FEASIBLE: st.FEASIBLE,
    K.NO_SOLUTION: st.NO_SOLUTION,
    K.EMPTY: st.NO_SOLUTION,
    K.MAX_ITER: st.MAX_ITER,
    K.BREAKDOWN: st.NUMERICAL_ERROR,
    K.NONFINITE_X: st.NUMERICAL_ERROR,
    K.NONFINITE_LAMBDA: st.NUMERICAL_ERROR,
}
"""The status word of each stop code of the kernels."""


def margin_record(tau: np.ndarray) -> float | list[float]:
    """The margins τ_b of a run as stored in its result: one float if all are equal."""
    return float(tau[0]) if np.all(tau == tau[0]) else [float(t) for t in tau]


def margin_note(tau: np.ndarray) -> str:
    """The addition to a run's message that says which margin its feasibility means."""
    if not np.any(tau):
        return ""
    value = margin_record(tau)
    what = f"τ = {value:g}" if isinstance(value, float) else "τ_b per block = " + ", ".join(
        f"{t:g}" for t in value)
    return f" [margin: feasible means F(x, Δ) ≺ −τI, {what}]"


def common_message(aff: AffineLMI, code: int, state: RunState, eps: float, delta: float,
                   max_iter: int | None, point_name: str) -> str | None:
    """The message of the stops that mean the same for every method (None for the others)."""
    k = state.k
    kap = int(state.ints[K.KAPPA])
    value = float(state.floats[K.DIAG])
    where = f"iteration {k} ({aff.names[int(state.hist[2][k - 1])]})" if k else "the start"
    if code == K.FEASIBLE:
        return (f"case 1: the last κ(l) = {kap} samples were feasible after {state.l} updates; "
                f"x is a probabilistic solution (Prob > {eps} with confidence {1 - delta})")
    if code == K.MAX_ITER:
        return f"reached max_iter = {max_iter if max_iter is not None else k} iterations"
    if code == K.BREAKDOWN and not np.isfinite(value):
        return (f"the step overflowed at {where}: the problem's scale is too large for float64; "
                f"rescale the problem; the last {point_name} is kept")
    if code == K.NONFINITE_X:
        return f"the {point_name} became non-finite at {where}"
    if code == K.NONFINITE_LAMBDA:
        return (f"λ̄ is not finite at {where}: F(x, Δ) has NaN or infinite entries; the last "
                f"{point_name} is kept")
    return None
