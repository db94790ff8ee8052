"""Monte Carlo probability that a point satisfies a robust LMI, and sample sizes.

``probability_of_feasibility`` estimates Prob{Δ : F(x, Δ) ≺ 0} from N samples,
batched (one eigenvalue call per block size for thousands of Δ at once), with
the exact 95 % Clopper-Pearson interval; the samples are tested in fixed chunks
of `CHUNK_SIZE`, serially or on an ``executor``.  ``scenario_sample_size``
is the smallest N of Campi & Garatti (2008) for the scenario approach.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import special

from . import limits
from .affine import AffineLMI
from .checks import (
    as_generator,
    as_mapping,
    integer,
    nonnegative_int,
    open_unit_interval,
    positive_int,
)
from .errors import InputError, TooLargeError
from .parallel import chunk_slices, map_shared, worker_count
from .problem import as_affine

CHUNK_SIZE: int = 65_536
"""Samples per task of `probability_of_feasibility` (16 batches of 4,096: the batch of
`robustlmi.AffineLMI.feasible`, so chunked and unchunked tests do the same arithmetic)."""


@dataclass
class ProbabilityResult:
    """Monte Carlo estimate of the probability of feasibility.

    Attributes
    ----------
    p : float
        Fraction of samples with λ̄[F(x, Δ)] < 0.
    n : int
        Number of samples.
    n_feasible : int
        Number of feasible samples.
    low, high : float
        Clopper-Pearson interval at ``confidence``.
    confidence : float
        Confidence level of the interval (0.95).
    seed : int, dict or None
        Seed of the sample (None when samples were given).
    """

    p: float
    n: int
    n_feasible: int
    low: float
    high: float
    confidence: float
    seed: int | dict | None

    def as_dict(self) -> dict:
        """JSON-friendly summary."""
        return {
            "p": self.p,
            "n": self.n,
            "n_feasible": self.n_feasible,
            "low": self.low,
            "high": self.high,
            "confidence": self.confidence,
            "seed": self.seed,
        }


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) binomial confidence interval for k successes in n trials.

    Parameters
    ----------
    k : int
        Number of successes, ``0 <= k <= n``.
    n : int
        Number of trials, ``n >= 1``.
    confidence : float
        Confidence level in (0, 1).

    Returns
    -------
    (low, high) : tuple of float
        ``low = 0`` when ``k = 0`` and ``high = 1`` when ``k = n``.
    """
    n = positive_int("n", n)
    k = integer("k", k, expected=f"an integer in [0, n] = [0, {n}]")
    if not 0 <= k <= n:
        raise InputError(f"k must be an integer in [0, n] = [0, {n}]; got {k}")
    alpha = 1.0 - open_unit_interval("confidence", confidence)
    low = 0.0 if k == 0 else float(special.betaincinv(float(k), float(n - k + 1), alpha / 2))
    high = 1.0 if k == n else float(special.betaincinv(float(k + 1), float(n - k),
                                                       1 - alpha / 2))
    return low, high


def probability_of_feasibility(
    problem,
    x,
    n_samples: int,
    rng=None,
    *,
    samples=None,
    distributions: Mapping | None = None,
    confidence: float = 0.95,
    margin=0.0,
    executor=None,
    chunk_size: int = CHUNK_SIZE,
) -> ProbabilityResult:
    """Estimate Prob{Δ : F(x, Δ) ≺ 0} (or ≺ −τI with ``margin=τ``) by Monte Carlo.

    Parameters
    ----------
    problem : RobustLMI or AffineLMI
        The robust LMI.
    x : array_like, shape (n,), or mapping {Variable: value}
        The point to test (``np.empty(0)`` for a problem with no variables).
    n_samples : int or None
        Number of Δ samples; ignored (and may be None) when ``samples`` is given.
    rng : numpy.random.Generator, int or None
        Source of the samples.
    samples : array_like, shape (N, p), optional
        Use these Δ instead of drawing new ones (a common sample for comparisons);
        every row must lie in the support of the distributions.
    distributions : mapping {Parameter: Distribution}, optional
        Sample from these distributions instead of the problem's own (e.g. a
        design made for uniform Δ tested on normally distributed Δ).
    confidence : float
        Level of the Clopper-Pearson interval.
    margin : float or array_like, shape (n_blocks,)
        τ ≥ 0 (one, or one per block): count a sample as feasible only when
        F(x, Δ) ≺ −τI (`robustlmi.AffineLMI.with_margin`).  Default 0.
    executor : None, concurrent.futures.Executor or Dask Client
        Where the chunks are tested (`robustlmi.parallel`); None: serially here.
    chunk_size : int
        Samples per task.  The boundaries are fixed by it alone, never by the number of
        workers, so the result is bit-identical whatever runs it.

    Notes
    -----
    The Δ sample is drawn once, here, from ``rng`` (as without an executor), and cut into
    consecutive chunks of ``chunk_size`` rows; each task tests one chunk and returns its
    count of feasible samples.  What the workers need is the LMI at x, the blocks'
    coefficients of φ(Δ) (n_phi·Σ m_b² floats: 0.13 MB for the F-16's size instead of the
    compiled problem's 29 MiB), sent to each worker once
    (`robustlmi.parallel.map_shared`).  Drawing here keeps the numbers of a serial
    run, and the meaning of ``seed``, the same as before parallel runs existed, and lets a
    given ``samples`` array take the same path; a task costs 8·p bytes per sample to send
    (0.5 MB per default chunk for p = 1), small against testing it.  With ``chunk_size`` a
    multiple of 4,096 (the default is) the count equals one unchunked
    `feasible` call on all samples exactly.

    Raises
    ------
    InputError
        For a bad argument (samples outside the support included).
    TooLargeError
        If the samples would exceed `robustlmi.limits` (memory here, or time at
        ``limits.SAMPLE_SECONDS_PER_BLOCK`` per sample and block, shared by the
        executor's workers).
    """
    aff = as_affine(problem).with_margin(margin)
    distributions = as_mapping("distributions", distributions,
                               "{cvxpy.Parameter: Distribution}")
    if distributions:
        aff = aff.with_uncertainty(distributions)
    x = aff.check_x(x)
    confidence = open_unit_interval("confidence", confidence)
    chunk_size = positive_int("chunk_size", chunk_size)
    workers = worker_count(executor)
    seed = None
    unc = aff.uncertainty
    if samples is None:
        n_samples = positive_int("n_samples", n_samples)
        unc.check_sample_size("probability_of_feasibility", n_samples,
                              seconds=_monte_carlo_seconds(aff, n_samples) / workers)
        gen, seed = as_generator(rng)
        deltas = unc.sample(n_samples, gen)
    else:
        if n_samples is not None:
            nonnegative_int("n_samples", n_samples)
        deltas = unc.check_deltas(samples, "samples", in_support=True, nonempty=True)
        unc.check_sample_size("probability_of_feasibility", deltas.shape[0],
                              seconds=_monte_carlo_seconds(aff, deltas.shape[0]) / workers)
    n = deltas.shape[0]
    counts = map_shared(_count_feasible, (_at_x(aff, x), np.empty(0)),
                        [(deltas[s],) for s in chunk_slices(n, chunk_size)],
                        executor=executor, desc="probability_of_feasibility")
    k = int(sum(counts))
    low, high = clopper_pearson(k, n, confidence)
    return ProbabilityResult(
        p=k / n,
        n=n,
        n_feasible=k,
        low=low,
        high=high,
        confidence=confidence,
        seed=seed,
    )


def _at_x(aff: AffineLMI, x: np.ndarray) -> AffineLMI:
    """The LMI with x fixed: blocks ``Σ_k φ_k(Δ) H_bk(x)`` and no variables.

    Its coefficients are the very numbers ``aff`` tests samples with (``H_b(x)``), so it
    classifies every sample as ``aff`` does at x, bit for bit; it is what the tasks are
    sent (n_phi·Σ m_b² floats instead of the (n + 1)-fold whole).
    """
    H = aff._fixed_x(x)
    coeffs = [h.reshape(h.shape[0], 1, m, m) for h, m in zip(H, aff.sizes, strict=True)]
    return AffineLMI(coeffs, [], aff.uncertainty, aff.names)


def _count_feasible(shared, deltas: np.ndarray) -> int:
    """Number of rows of ``deltas`` at which F(x, Δ) ≺ 0 (one task)."""
    aff, x = shared
    # A shallow copy per task: AffineLMI caches its data at x by rebinding attributes, so a
    # copy's cache never touches the shared object that other threads of the worker use.
    return int(np.count_nonzero(copy.copy(aff).feasible(x, deltas)))


def _monte_carlo_seconds(aff, n: int) -> float:
    """Lower bound of the time [s] to test ``n`` samples on every block."""
    return n * len(aff.sizes) * limits.SAMPLE_SECONDS_PER_BLOCK


def scenario_sample_size(eps: float, beta: float, d: int) -> int:
    """Smallest N with Σ_{i<d} C(N, i) ε^i (1−ε)^(N−i) ≤ β (Campi & Garatti 2008).

    With N scenarios, the solution of a convex scenario program with d decision
    variables violates the constraint with probability at most ε, with
    confidence at least 1 − β.

    Parameters
    ----------
    eps : float
        Violation level ε in (0, 1).
    beta : float
        Confidence parameter β in (0, 1).
    d : int
        Number of decision variables.

    Returns
    -------
    int
        The smallest such N (the tail is evaluated in floating point through the
        regularised incomplete beta function, so for N beyond about 1e9 the
        result is minimal to a relative 1e-6 or so, not to the last scenario).

    Raises
    ------
    TooLargeError
        If N would exceed ``robustlmi.limits.MAX_SAMPLE_SIZE`` (a tiny ``eps``).
    """
    eps = open_unit_interval("eps", eps)
    beta = open_unit_interval("beta", beta)
    d = positive_int("d", d)

    def tail(N: int) -> float:  # P(Bin(N, ε) ≤ d − 1), in floats: N may exceed int64
        return float(special.betainc(float(N - d + 1), float(d), 1.0 - eps)) if N >= d else 1.0

    lo, hi = d, d
    while tail(hi) > beta:  # the tail falls monotonically in N: bracket, then bisect
        if hi > limits.MAX_SAMPLE_SIZE:
            rough = (d - 1 + math.log(1 / beta)) / eps
            raise TooLargeError(
                f"scenario_sample_size(eps={eps:g}, beta={beta:g}, d={d}): N exceeds "
                f"robustlmi.limits.MAX_SAMPLE_SIZE = {limits.MAX_SAMPLE_SIZE:.3g} (roughly "
                f"{rough:.2g}); no scenario program of that size can be solved. Use a larger "
                "eps, or the randomized methods, whose cost does not grow with 1/eps this way")
        lo, hi = hi, 2 * hi
    while lo < hi:
        mid = (lo + hi) // 2
        if tail(mid) <= beta:
            hi = mid
        else:
            lo = mid + 1
    if hi > limits.MAX_SAMPLE_SIZE:
        raise TooLargeError(
            f"scenario_sample_size(eps={eps:g}, beta={beta:g}, d={d}): N = {hi:.3g} exceeds "
            f"robustlmi.limits.MAX_SAMPLE_SIZE = {limits.MAX_SAMPLE_SIZE:.3g}")
    return hi
