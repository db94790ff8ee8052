"""The ellipsoid algorithm with Oishi's stopping rule (the paper's Algorithm 1), and deep cuts.

Starting from E(0) = {x : (x - x0)ᵀ Q0⁻¹ (x - x0) ≤ 1}, each iteration k draws
Δ(k), evaluates λ(k) = λ̄[F(x(k), Δ(k))] block by block (Remark 1) and, if
λ(k) ≥ 0, cuts E(k) along the subgradient (9) with the updates (7)-(8), counting
l = l + 1.  It stops

* in case 1 ("feasible") when the last κ(l) samples since the last update
  (eq. 10) were all strictly feasible: x is then a probabilistic solution, i.e.
  Prob{Δ : F(x, Δ) ≺ 0} > ε fails with probability at most δ;
* in case 2 ("no_solution") when l reaches l̄ (eq. 5): vol(E(0) ∩ S) ≤ μ;
* at ``max_iter`` ("max_iter"), or when the update breaks down numerically
  ("numerical_error": gᵀQg ≤ 0 or Q no longer positive definite).

With ``margin=τ`` the same algorithm runs on the shifted LMI F(x, Δ) + τI ≺ 0
(`robustlmi.AffineLMI.with_margin`): a sample then counts as feasible only when
F(x, Δ) ≺ −τI, the cuts use the same subgradients, and the guarantee of case 1 is
Prob{Δ : F(x, Δ) ≺ −τI} > ε.  τ = 0 (the default, the paper's) leaves the data untouched.

Volumes are handled in logarithms throughout: vol E(0) for the paper's ball of
radius 30 in R^110 is 5.28e116 and far larger problems overflow floats.  Each
central cut multiplies the volume by exactly (n/(n+1))·(n²/(n²−1))^((n−1)/2).

The iteration itself runs compiled (`robustlmi.kernels`, numba, cached on
disk after the first call); it computes the same λ̄, block and subgradient as a full
eigen-decomposition of every block, with about one to three eigenpairs per iteration.

Deep cuts (``cut="deep"``)
--------------------------
λ̄[F(·, Δ(k))] is convex in x with subgradient g at x(k), so every x' with
λ̄[F(x', Δ(k))] < 0 satisfies gᵀ(x' − x(k)) ≤ λ̄(x') − λ(k) < −λ(k).  The robust
solution set S therefore lies in the half-space gᵀ(z − x) ≤ −α√(gᵀQg) with depth
α = λ(k)/√(gᵀQg) ≥ 0, and the cut may go through it instead of the centre.  For α < 1
the minimum-volume ellipsoid containing E ∩ {that half-space} is (Bland, Goldfarb & Todd,
Oper. Res. 29, 1981)

    x⁺ = x − (1 + nα)/(n + 1) · Qg/√(gᵀQg),
    Q⁺ = n²(1 − α²)/(n² − 1) · (Q − 2(1 + nα)/((n + 1)(1 + α)) · QggᵀQ/(gᵀQg)),

which is (7)-(8) at α = 0.  If α ≥ 1 the half-space misses E(k), so no point of E(k) is
robustly feasible; as E(k) ⊇ E(0) ∩ S, E(0) ∩ S is empty and the run stops with
"no_solution".

*The stopping rule stays valid.*  Case 1 does not depend on how the centres are chosen:
each candidate x(l) is fixed before the samples that test it are drawn, so the chance that
an x with Prob{F(x, Δ) ≺ 0} ≤ ε passes κ(l) independent samples is at most
ε^κ(l) ≤ 6δ/(π²(l + 1)²), and the union over l ≥ 0 is at most δ.  For case 2, the volume
ratio of one deep cut is

    r(α) = vol E⁺ / vol E = (n²(1 − α²)/(n² − 1))^(n/2) · ((n − 1)(1 − α)/((n + 1)(1 + α)))^(1/2),

with d ln r/dα = −(1 + nα)/(1 − α²) < 0 on [0, 1) and r(0) the central ratio r_c.  Every
deep cut therefore shrinks the volume at least as much as a central one, so after l updates
vol E(l) ≤ r_c^l · vol E(0) ≤ exp(−l/(2(n + 1))) · vol E(0), which is the only property eq.
(5) uses: at l = l̄ = ⌈2(n + 1) ln(vol E(0)/μ)⌉, vol(E(0) ∩ S) ≤ vol E(l̄) ≤ μ.  The
reported final volume is the exact product of the r(α)'s.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.special import gammaln

from . import kernels as _kernel
from . import limits, npzfile
from . import randomized_loop as loop
from . import status as st
from .affine import AffineLMI
from .checks import (
    as_bool,
    as_generator,
    as_matrix,
    open_unit_interval,
    positive_float,
    positive_int,
    real_number,
)
from .errors import FileFormatError, InputError
from .problem import as_affine


def log_unit_ball_volume(n: int) -> float:
    """Natural log of the volume of the unit ball in R^n: (n/2)·ln π − ln Γ(n/2 + 1)."""
    n = positive_int("n", n)
    return 0.5 * n * math.log(math.pi) - float(gammaln(0.5 * n + 1.0))


def log_ellipsoid_volume(Q) -> float:
    """Natural log of vol{x : xᵀQ⁻¹x ≤ 1} = ln vol(unit ball) + ½ ln det Q."""
    Q = as_matrix("Q", Q, (None, None))
    n = Q.shape[0]
    if Q.shape != (n, n) or not np.allclose(Q, Q.T, rtol=1e-10, atol=0.0):
        raise InputError(f"Q must be a symmetric square matrix; got shape {Q.shape}"
                         + ("" if Q.shape != (n, n) else " (not symmetric)"))
    try:
        L = np.linalg.cholesky(Q)
    except np.linalg.LinAlgError:
        raise InputError("Q must be positive definite; its Cholesky factorisation failed") \
            from None
    return log_unit_ball_volume(n) + float(np.sum(np.log(np.diag(L))))


def log_volume_ratio(n: int, alpha: float = 0.0) -> float:
    """ln of vol E(k+1) / vol E(k) for one cut in R^n (n ≥ 2) at depth α ∈ [0, 1).

    α = 0 (central cut): ln[(n/(n+1))·(n²/(n²−1))^((n−1)/2)].  Deep cut:
    (n/2)·ln[n²(1 − α²)/(n² − 1)] + ½·ln[(n − 1)(1 − α)/((n + 1)(1 + α))].
    """
    n = positive_int("n", n)
    if n < 2:
        raise InputError(f"n must be >= 2 for the ellipsoid update; got {n}")
    alpha = float(alpha)
    if not 0.0 <= alpha < 1.0:
        raise InputError(f"alpha must lie in [0, 1); got {alpha!r}")
    if alpha == 0.0:
        return math.log(n / (n + 1)) + 0.5 * (n - 1) * math.log(n * n / (n * n - 1.0))
    return 0.5 * n * math.log(n * n * (1 - alpha * alpha) / (n * n - 1.0)) + 0.5 * math.log(
        (n - 1) * (1 - alpha) / ((n + 1) * (1 + alpha)))


def central_cut(x: np.ndarray, Q: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One update (7)-(8): the minimum-volume ellipsoid containing E ∩ {z : gᵀ(z − x) ≤ 0}.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Centre of E.
    Q : ndarray, shape (n, n)
        Shape matrix of E (positive definite).
    g : ndarray, shape (n,)
        Cut direction (the subgradient); gᵀQg must be > 0.

    Returns
    -------
    (x_new, Q_new)

    Raises
    ------
    FloatingPointError
        If gᵀQg ≤ 0 or is not finite (numerical breakdown).
    """
    return _cut_copy(x, Q, g, 0.0, deep=False)


def deep_cut(
    x: np.ndarray, Q: np.ndarray, g: np.ndarray, lam: float
) -> tuple[np.ndarray, np.ndarray]:
    """One deep cut: the minimum-volume ellipsoid containing E ∩ {z : gᵀ(z − x) ≤ −lam}.

    The depth is α = lam/√(gᵀQg) (Bland, Goldfarb & Todd 1981; formulas in the module
    docstring); lam = 0 gives `central_cut`.

    Raises
    ------
    FloatingPointError
        If gᵀQg ≤ 0 or is not finite, or α ≥ 1 (the half-space misses E).
    """
    lam = float(lam)
    if not lam >= 0:
        raise InputError(f"lam must be a number >= 0; got {lam!r}")
    return _cut_copy(x, Q, g, lam, deep=True)


def _cut_copy(x, Q, g, lam: float, *, deep: bool) -> tuple[np.ndarray, np.ndarray]:
    """Apply the kernel's in-place update to copies (the one implementation of (7)-(8))."""
    x_new = np.array(x, dtype=float)
    Q_new = np.array(Q, dtype=float, order="C")
    g = np.ascontiguousarray(g, dtype=float)
    code, value = _kernel.cut(x_new, Q_new, g, lam, deep, np.empty_like(x_new))
    if code == _kernel.BREAKDOWN:
        raise FloatingPointError(f"gᵀQg = {value:.3g}")
    if code == _kernel.EMPTY:
        raise FloatingPointError(f"depth α = {value:.6g} >= 1: the cut leaves nothing of E")
    return x_new, Q_new


def max_updates(n: int, log_volume0: float, mu: float) -> int:
    """Maximum number of updates l̄ = ⌈2(n+1) ln(vol E(0) / μ)⌉, eq. (5).

    Parameters
    ----------
    n : int
        Dimension of x.
    log_volume0 : float
        Natural log of vol E(0).
    mu : float
        Final volume μ > 0, with μ < vol E(0).
    """
    n = positive_int("n", n)
    mu = positive_float("mu", mu)
    log_volume0 = real_number("log_volume0", log_volume0)
    if not math.log(mu) < log_volume0:
        raise InputError(
            f"mu must be smaller than vol E0 = exp({log_volume0:.6g}); got mu = {mu:g}"
        )
    return math.ceil(2 * (n + 1) * (log_volume0 - math.log(mu)))


def kappa(l: int, eps: float, delta: float) -> int:
    """Run length κ(l) = ⌈ln(π²(l+1)²/(6δ)) / ln(1/ε)⌉ of the stopping rule, eq. (10).

    Parameters
    ----------
    l : int
        Number of updates so far (≥ 0).
    eps : float
        Required probability of feasibility ε in (0, 1).
    delta : float
        Confidence parameter δ in (0, 1).
    """
    if isinstance(l, bool) or not isinstance(l, int | np.integer) or l < 0:
        raise InputError(f"l must be an integer >= 0; got {l!r}")
    eps = open_unit_interval("eps", eps)
    delta = open_unit_interval("delta", delta)
    return math.ceil(math.log(math.pi**2 * (l + 1) ** 2 / (6 * delta)) / math.log(1 / eps))


CUTS = ("central", "deep")
"""The cuts `ellipsoid` offers; ``"central"`` is the paper's (7)-(8)."""

_CHECKPOINT = "ellipsoid checkpoint"


@dataclass
class EllipsoidResult:
    """Outcome of `ellipsoid`.

    Attributes
    ----------
    x : ndarray, shape (n,)
        Final centre (the probabilistic solution when ``status == "feasible"``;
        the last centre otherwise).
    status : str
        ``"feasible"`` (case 1), ``"no_solution"`` (case 2, or a deep cut of depth ≥ 1),
        ``"max_iter"``, ``"numerical_error"`` or ``"stopped"`` (callback or Ctrl-C).
    success : bool
        True when ``status == "feasible"``.
    message : str
        Human-readable account of the stop.
    iterations : int
        Samples drawn (k + 1 at the stop), over all resumed parts of the run.
    updates : int
        Ellipsoid updates l.
    max_updates : int
        l̄ of eq. (5).
    log10_volume_initial, log10_volume_final : float
        log10 vol E(0) and log10 vol E at the stop (closed form per central update; the
        product of the exact deep-cut ratios for ``cut="deep"``).
    kappa : int
        κ(l) at the stop.
    eps, delta, mu : float
        The algorithm's parameters.
    seed : int, dict or None
        Seed of the Δ sample stream.
    early_update : bool
        Whether Remark 1's early-update variant was used.
    elapsed : float
        Wall time in seconds (summed over resumed parts).
    Q : ndarray, shape (n, n)
        Final shape matrix.
    history_lambda : ndarray, shape (iterations,)
        λ(k) at every iteration (for the early variant: the first violated
        block's λ̄ when an update happened).
    history_update : ndarray of bool, shape (iterations,)
        Whether iteration k updated the ellipsoid.
    history_block : ndarray of int, shape (iterations,)
        Block where λ(k) occurred.
    cut : str
        ``"central"`` or ``"deep"``.
    resumed_at : int
        Iterations already done when this call started (read from a checkpoint); 0 for a
        run from the start.
    eigenpairs, cholesky_tests : int
        Exact top eigenpairs (LAPACK) and Cholesky clearing tests the run needed (the cost of
        finding λ̄; a full decomposition would take one eigenpair per block per iteration).
    history_log10_volume : ndarray, shape (iterations,), or None
        log10 vol E after iteration k, for deep cuts (for central cuts it is the closed form
        of `log10_volumes` and this is None).
    margin : float or list of float
        The margin τ (one number, or one per block) of F(x, Δ) ≺ −τI; 0 for the paper's
        F ≺ 0.  With a margin, ``history_lambda`` holds the shifted λ̄[F + τI].
    """

    x: np.ndarray
    status: str
    success: bool
    message: str
    iterations: int
    updates: int
    max_updates: int
    log10_volume_initial: float
    log10_volume_final: float
    kappa: int
    eps: float
    delta: float
    mu: float
    seed: int | dict | None
    early_update: bool
    elapsed: float
    Q: np.ndarray = field(repr=False)
    history_lambda: np.ndarray = field(repr=False)
    history_update: np.ndarray = field(repr=False)
    history_block: np.ndarray = field(repr=False)
    cut: str = "central"
    resumed_at: int = 0
    eigenpairs: int = 0
    cholesky_tests: int = 0
    history_log10_volume: np.ndarray | None = field(default=None, repr=False)
    margin: float | list[float] = 0.0

    _ARRAYS = ("x", "Q", "history_lambda", "history_update", "history_block")
    _KIND = "ellipsoid result"

    def __post_init__(self) -> None:
        if self.history_log10_volume is not None:
            self.history_log10_volume = np.asarray(self.history_log10_volume, dtype=float)

    def log10_volumes(self) -> np.ndarray:
        """log10 vol E after every iteration, shape (iterations,)."""
        if self.history_log10_volume is not None:
            return self.history_log10_volume
        ratio = log_volume_ratio(self.x.size) / math.log(10.0)
        return self.log10_volume_initial + np.cumsum(self.history_update) * ratio

    def save(self, path) -> Path:
        """Write the result to ``path`` (.npz with the scalars as JSON), atomically."""
        meta = self.summary()
        meta.pop("history_log10_volume")
        arrays = {k: getattr(self, k) for k in self._ARRAYS}
        if self.history_log10_volume is not None:
            arrays["history_log10_volume"] = self.history_log10_volume
        return npzfile.write(path, self._KIND, meta, arrays)

    @classmethod
    def load(cls, path) -> EllipsoidResult:
        """Read a result written by `save`.

        Raises
        ------
        FileFormatError
            ``path`` is missing, damaged or not a saved ellipsoid result.
        """
        meta, arrays = npzfile.read(path, cls._KIND, legacy_keys=cls._ARRAYS)
        meta.pop("kind")
        meta.pop("version")
        try:
            return cls(**meta, **arrays)
        except TypeError as exc:
            raise FileFormatError(
                f"{str(path)!r} is not a complete ellipsoid result ({exc})"
            ) from exc

    def summary(self) -> dict:
        """The scalar fields as a JSON-friendly dict (with ``history_log10_volume`` as a list
        or None: for deep cuts it has no closed form)."""
        out = {k: v for k, v in asdict(self).items() if k not in self._ARRAYS}
        if out["history_log10_volume"] is not None:
            out["history_log10_volume"] = out["history_log10_volume"].tolist()
        return out


def _initial_point(aff: AffineLMI, x0) -> np.ndarray:
    if isinstance(x0, Mapping):
        return aff.pack(x0)
    return aff.check_x(x0, "x0")


def _check_radius(radius) -> float:
    radius = positive_float("radius", radius)
    r2 = radius * radius
    if not (np.isfinite(r2) and r2 >= np.finfo(float).tiny):
        raise InputError(
            "radius must lie in [1e-154, 1e154] so that Q(0) = radius²·I is a finite, "
            f"non-zero float matrix; got {radius!r} (radius² = {r2!r})"
        )
    return radius


def _settings_key(aff: AffineLMI, x0: np.ndarray, radius: float, eps: float, delta: float,
                  mu: float, cut: str, early_update: bool) -> str:
    """Fingerprint of everything that determines the run except the seed and max_iter."""
    h = hashlib.sha256(aff.fingerprint().encode())
    h.update(np.ascontiguousarray(x0, dtype=float).tobytes())
    h.update(json.dumps([radius, eps, delta, mu, cut, bool(early_update), loop.BATCH]).encode())
    return h.hexdigest()


def ellipsoid(
    problem,
    x0,
    radius: float,
    *,
    eps: float,
    delta: float,
    mu: float,
    rng=None,
    max_iter: int | None = None,
    cut: str = "central",
    early_update: bool = False,
    margin=0.0,
    progress: bool = False,
    callback: Callable[[dict], bool | None] | None = None,
    checkpoint=None,
    checkpoint_every: float = 5.0,
    max_seconds: float | None = None,
) -> EllipsoidResult:
    """Find a probabilistic solution of a robust LMI with Algorithm 1.

    Parameters
    ----------
    problem : RobustLMI or AffineLMI
        The robust LMI F(x, Δ) ≺ 0; Δ is sampled from its distributions.
    x0 : array_like, shape (n,), or mapping {Variable: value}
        Centre of the initial ellipsoid (e.g. the nominal solution).
    radius : float
        E(0) is the ball of this radius: Q(0) = radius²·I (1e-154 ≤ radius ≤ 1e154).
    eps : float
        Required probability of feasibility ε in (0, 1) (paper: 0.9).
    delta : float
        Confidence δ in (0, 1) (paper: 0.1).
    mu : float
        Volume at which the search gives up (case 2), 0 < μ < vol E(0).
    rng : numpy.random.Generator, int or None
        Source of the Δ samples.
    max_iter : int, optional
        Cap on the number of iterations (samples).
    cut : {"central", "deep"}
        ``"central"`` (default): the paper's updates (7)-(8).  ``"deep"``: cut at depth
        α = λ(k)/√(gᵀQg) (module docstring: the stopping rule and its guarantees are
        unchanged, and α ≥ 1 proves that E(0) holds no robust solution).
    early_update : bool
        Remark 1's variant: cut on the first violated block in block order
        rather than on the most violated one.  The stopping rule is unchanged:
        a feasible sample still requires every block to be negative.
    margin : float or array_like, shape (n_blocks,)
        τ ≥ 0: solve F(x, Δ) ≺ −τI instead of F(x, Δ) ≺ 0 (one τ for every block, or one
        per block in block order); the answer then satisfies
        Prob{Δ : F(x, Δ) ≺ −τI} > ε with confidence 1 − δ.  Default 0 (the paper's).
    progress : bool
        Show two tqdm bars: the run of feasible samples against κ(l) (case 1) and the
        updates l against l̄ (case 2).
    callback : callable, optional
        Called after every iteration with a dict (k: the iteration's index, l, lam,
        updated, kappa, run, x: a copy of the centre); return True to stop (status
        ``"stopped"``).  Without a callback the iterations run in compiled batches.
    checkpoint : path, optional
        Save the run's state (x, Q, counters, the generator's state, histories) to this file
        every ``checkpoint_every`` seconds and when the run is stopped (callback, Ctrl-C) or
        reaches ``max_iter``; the file is removed when the run ends in a stopping case or a
        numerical error.  If the file exists when the call starts, the run resumes from it
        and ends exactly as the uninterrupted run would (same x, Q, histories).  A file
        written for another problem, other settings or another seed is ignored with a
        `CheckpointWarning` (and overwritten); with ``rng=None`` the checkpoint's
        stream is continued.  ``max_iter`` may differ between the calls.
    checkpoint_every : float
        Seconds between checkpoints.
    max_seconds : float, optional
        Budget [s] for the least work the stopping rule demands: κ(0) samples (or
        ``max_iter``, if smaller) at the cost per iteration of
        `robustlmi.limits.ellipsoid_work`; default
        ``robustlmi.limits.MAX_ELLIPSOID_SECONDS`` (ten minutes); ``math.inf`` lifts it.

    Returns
    -------
    EllipsoidResult

    Raises
    ------
    TooLargeError
        Before any iteration, when the predicted work exceeds ``max_seconds`` (an ε close
        to 1 asks for κ(0) ≈ ln(π²/(6δ)) / (1 − ε) samples per feasibility check).
    """
    aff = as_affine(problem)
    tau = aff.margins(margin)
    aff = aff.with_margin(tau)
    n = aff.n
    if n < 2:
        raise InputError(f"the ellipsoid algorithm needs n >= 2 decision variables; got {n}")
    x = _initial_point(aff, x0).copy()
    radius, eps, delta, mu, max_iter, early_update, path, checkpoint_every = _checked_options(
        radius, eps, delta, mu, max_iter, cut, early_update, callback, checkpoint,
        checkpoint_every)
    gen, seed = as_generator(rng)

    log_vol0 = log_unit_ball_volume(n) + n * math.log(radius)
    if not math.log(mu) < log_vol0:
        raise InputError(
            f"mu must be smaller than vol E0 = 10^{log_vol0 / math.log(10):.4f}; got mu = {mu:g}"
        )
    l_bar = max_updates(n, log_vol0, mu)
    limits.check_ellipsoid_work([c.shape[-1] for c in aff.coeffs], kappa(0, eps, delta),
                                kappa(l_bar, eps, delta), l_bar, max_iter, max_seconds)
    state = loop.RunState(aff, x, radius**2 * np.eye(n), kappa(0, eps, delta), log_vol0)
    checkpointer = None
    if path is not None:
        settings = _settings_key(aff, x, radius, eps, delta, mu, cut, early_update)
        seed, checkpointer = _resume(path, settings, state, gen, seed, rng is None,
                                     checkpoint_every)

    def step(phis: np.ndarray, single: bool) -> int:
        hist = state.hist
        return _kernel.run_batch(
            phis, state.data, state.fill, state.xt, state.Q, state.H, state.vbuf, state.ints,
            state.floats, hist[0], hist[1], hist[2], hist[3], eps, delta, l_bar,
            0 if max_iter is None else max_iter, early_update, cut == "deep", single,
            state.ws, state.work)

    bar = loop.Progress(progress, l_bar, int(state.ints[_kernel.KAPPA]), max_iter, "ellipsoid")
    code, status, message = loop.drive(aff, state, gen, step, l_bar=l_bar, max_iter=max_iter,
                                       progress=bar, callback=callback,
                                       checkpoint=checkpointer)
    if not status:
        status = loop.STATUS[code]
        message = _stop_message(aff, code, state, eps, delta, mu, l_bar, max_iter)
    res = _result(state, status, message, l_bar, log_vol0, eps, delta, mu, seed,
                  early_update, cut, path)
    res.margin = loop.margin_record(tau)
    res.message += loop.margin_note(tau)
    return res


def _checked_options(radius, eps, delta, mu, max_iter, cut, early_update, callback, checkpoint,
                     checkpoint_every) -> tuple:
    """`ellipsoid`'s numeric and optional arguments, checked (in the order documented);
    returns ``(radius, eps, delta, mu, max_iter, early_update, path, checkpoint_every)``."""
    radius = _check_radius(radius)
    eps = open_unit_interval("eps", eps)
    delta = open_unit_interval("delta", delta)
    mu = positive_float("mu", mu)
    if max_iter is not None:
        max_iter = positive_int("max_iter", max_iter)
    if not isinstance(cut, str) or cut not in CUTS:
        raise InputError(f"cut must be one of {CUTS}; got {cut!r}")
    early_update = as_bool("early_update", early_update)
    if callback is not None and not callable(callback):
        raise InputError(f"callback must be callable; got {type(callback).__name__}")
    path = None
    if checkpoint is not None:
        path = npzfile.writable_path(checkpoint, "checkpoint")
        checkpoint_every = positive_float("checkpoint_every", checkpoint_every)
    return radius, eps, delta, mu, max_iter, early_update, path, checkpoint_every


def _resume(path: Path, settings: str, state: loop.RunState, gen: np.random.Generator, seed,
            adopt_seed: bool, every: float) -> tuple:
    """Restore ``state`` and the generator from a matching checkpoint at ``path`` (if any);
    returns ``(seed, checkpointer)``."""
    loaded = loop.load_checkpoint(path, _CHECKPOINT, settings, seed, adopt_seed, state.x.size)
    if loaded is not None:
        meta, arrays = loaded
        state.restore(meta, arrays)
        seed = loop.unjson(meta["seed"])
        gen.bit_generator.state = loop.unjson(meta["rng_state"])
    return seed, loop.Checkpointer(path, _CHECKPOINT, settings, seed, every)


def _stop_message(aff, code: int, state: loop.RunState, eps, delta, mu, l_bar, max_iter) -> str:
    common = loop.common_message(aff, code, state, eps, delta, max_iter, "centre")
    if common is not None:
        return common
    k = state.k
    value = float(state.floats[_kernel.DIAG])
    where = f"iteration {k} ({aff.names[int(state.hist[2][k - 1])]})" if k else "the start"
    if code == _kernel.NO_SOLUTION:
        return (f"case 2: l reached l̄ = {l_bar}; vol(E0 ∩ S) ≤ μ = {mu:g} — no solution in "
                "E0, or the solution set is too small")
    if code == _kernel.EMPTY:
        return (f"deep cut at {where} has depth α = {value:.6g} ≥ 1: no point of E(k) "
                "satisfies F(x, Δ(k)) ≺ 0, so E0 holds no robust solution")
    if code == _kernel.BREAKDOWN:
        return (f"gᵀQg = {value:.3g} ≤ 0 at {where}: the subgradient vanishes or Q lost "
                "positive definiteness; the last centre is kept")
    raise AssertionError(f"unknown kernel code {code}")


def _result(state: loop.RunState, status, message, l_bar, log_vol0, eps, delta, mu, seed,
            early_update, cut, path) -> EllipsoidResult:
    n = state.x.size
    l = state.l
    if status == st.MAX_ITER:
        message = f"reached max_iter = {state.k} iterations"
    # Q is checked once at the end: an indefinite Q during the run shows up as gᵀQg ≤ 0
    if status != st.NUMERICAL_ERROR and l > 0 and np.linalg.eigvalsh(state.Q)[0] <= 0:
        status = st.NUMERICAL_ERROR
        message += "; Q is no longer positive definite"
    if path is not None and status not in (st.STOPPED, st.MAX_ITER):
        path.unlink(missing_ok=True)
    lam, upd, blk, vol = state.histories()
    ln10 = math.log(10.0)
    log_vol = log_vol0 + l * log_volume_ratio(n) if cut == "central" else state.floats[0]
    return EllipsoidResult(
        x=state.x.copy(),
        status=status,
        success=st.is_success(status),
        message=message,
        iterations=state.k,
        updates=l,
        max_updates=l_bar,
        log10_volume_initial=log_vol0 / ln10,
        log10_volume_final=float(log_vol) / ln10,
        kappa=int(state.ints[_kernel.KAPPA]),
        eps=eps,
        delta=delta,
        mu=mu,
        seed=seed,
        early_update=early_update,
        elapsed=state.elapsed,
        Q=state.Q.copy(),
        history_lambda=lam,
        history_update=upd,
        history_block=blk,
        cut=cut,
        resumed_at=state.resumed_at,
        eigenpairs=int(state.ints[_kernel.EIGENPAIRS]),
        cholesky_tests=int(state.ints[_kernel.CHOLESKY]),
        history_log10_volume=vol / ln10 if cut == "deep" else None,
    )
