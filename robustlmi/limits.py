"""Limits on the work one call may start, and the cost models that predict it.

Calls whose size the caller chooses (a grid of k^p points, N scenarios, N Monte
Carlo samples, 2^p vertices, a large test problem) predict their memory and time
before they start and raise `robustlmi.errors.TooLargeError`, with the
predicted size, when either exceeds a limit.  The limits are read at call time;
assign to change them::

    import robustlmi as rl
    rl.limits.MAX_MEMORY_BYTES = 64 * 2**30      # allow 64 GiB
    rl.limits.MAX_SECONDS = 8 * 3600             # allow eight hours

The predictions are lower bounds from the cost models below (measured on a
2-core x86-64 machine shared with other work, CVXPY 1.9 and Clarabel 0.11): a
call is refused only when even the optimistic estimate does not fit.
"""

from __future__ import annotations

import math
import os

from .errors import InputError, TooLargeError


def _physical_memory() -> int:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return 16 * 2**30


MAX_MEMORY_BYTES: int = _physical_memory() // 2
"""Largest predicted memory [bytes] of one call: half of this machine's physical memory."""

MAX_SECONDS: float = 3600.0
"""Largest predicted run time [s] of one call: one hour."""

MAX_ELLIPSOID_SECONDS: float = 600.0
"""Largest predicted least work [s] of one `robustlmi.ellipsoid` run: ten minutes. The F-16
runs of this project take seconds to a minute; ε = 1 − 1e-9 on a two-block problem asks for
κ(0) = 2.8e9 samples per feasibility check (about 47 minutes at least) and is refused."""

MAX_SAMPLE_SIZE: int = 10**12
"""Largest sample count a function returns or draws (`robustlmi.scenario_sample_size`,
Monte Carlo ``n_samples``): beyond it no single machine evaluates the samples."""

# ----------------------------------------------------------------- cost models
SDP_BYTES_PER_NONZERO: float = 600.0
"""Memory of a deterministic SDP per nonzero coefficient of its LMI blocks (CVXPY's
canonicalisation and Clarabel's KKT data together; measured 630-920 bytes)."""

SDP_SECONDS_PER_NONZERO: float = 1e-5
"""Solve time of a deterministic SDP per nonzero coefficient (measured 1.0e-5 to 2.8e-5 s,
growing with the size)."""

SDP_BYTES_PER_BLOCK: float = 10_000.0
"""Memory of a deterministic SDP per LMI block (CVXPY's expression objects; measured
1.6e5 bytes per block, nonzeros included)."""

SDP_SECONDS_PER_BLOCK: float = 2e-4
"""Time to state one LMI block of a deterministic SDP in CVXPY (measured 2.3e-4 to 4.4e-4 s)."""

COMPILE_SECONDS_PER_BLOCK: float = 4e-3
"""Fixed time of compiling one block through CVXPY's parametrised canonicalisation."""

COMPILE_SECONDS_PER_EVALUATION: float = 1.7e-5
"""Time per block and per (uncertain scalar + 1)(n + 1) coefficient of that compile.

With `COMPILE_SECONDS_PER_BLOCK`, fitted to `RobustLMI.compile` (canonicalisation) on the
F-16 study's 21 blocks, n = 110 (p = 4, 8, 10: 0.16, 0.20, 1.03 s measured, 0.29, 0.44,
1.04 s predicted) and random 6-block problems (n = 21, 55: 0.032, 0.12 s measured, 0.037,
0.087 s predicted), load 2-4. The former constant, 1e-4 s per evaluation and nothing per
block, was for evaluation by CVXPY point by point and over-predicted the canonical compile
5-10 times."""

SAMPLE_SECONDS_PER_BLOCK: float = 1e-7
"""Monte Carlo time per sample and LMI block with the Schur reduction (measured 1.6e-7 s
for rank-one uncertainty, 1e-6 s for 7-row blocks without reduction)."""


def sdp_cost(aff, n_points: float, blocks: float) -> tuple[float, float, float]:
    """``(nonzeros, bytes, seconds)`` predicted for an SDP imposing the blocks of ``aff`` (a
    compiled `robustlmi.AffineLMI`) at ``n_points`` Δ, with ``blocks`` LMI blocks in all
    (the SDP cost models above)."""
    per_delta = sum(int((c != 0).any(axis=0).sum()) for c in aff.coeffs)
    nnz = n_points * per_delta
    nbytes = nnz * SDP_BYTES_PER_NONZERO + blocks * SDP_BYTES_PER_BLOCK
    seconds = nnz * SDP_SECONDS_PER_NONZERO + blocks * SDP_SECONDS_PER_BLOCK
    return nnz, nbytes, seconds

ELLIPSOID_SECONDS_PER_SAMPLE: float = 1e-6
"""Least time of one ellipsoid iteration (draw Δ, form F(x, Δ), test every block), whatever the
problem's size (measured 2.3e-6 s on a 2-block 3-row problem, 5.8e-5 s on the F-16's 21
blocks of 14-20 rows, compiled)."""

ELLIPSOID_SECONDS_PER_CUBED_ROW: float = 2e-10
"""Further time of one ellipsoid iteration per row³ of each block (the eigenvalue or Cholesky
test of an m-row block costs about m³/3 flops)."""


def ellipsoid_work(rows: list[int], kappa0: int, kappa_last: int, l_bar: int,
                   max_iter: int | None) -> tuple[float, float, float]:
    """``(samples, worst_samples, seconds)`` predicted for `robustlmi.ellipsoid`.

    A run ends feasible (case 1) only after κ(l) ≥ κ(0) consecutive feasible samples, so
    ``samples = κ(0)`` (or ``max_iter`` if smaller) is the least work of a run that can
    certify a solution, and ``seconds`` its time at the cost per iteration above for blocks
    of ``rows`` rows. ``worst_samples = l̄ + Σ_{l ≤ l̄} κ(l) ≤ l̄ + (l̄ + 1) κ(l̄)`` (the bound
    used here) is the most a run can take without ``max_iter``.
    """
    per_sample = ELLIPSOID_SECONDS_PER_SAMPLE + ELLIPSOID_SECONDS_PER_CUBED_ROW * sum(
        float(m) ** 3 for m in rows)
    samples = float(kappa0) if max_iter is None else float(min(kappa0, max_iter))
    worst = float(l_bar) + (l_bar + 1.0) * float(kappa_last)
    if max_iter is not None:
        worst = min(worst, float(max_iter))
    return samples, worst, samples * per_sample


def check_ellipsoid_work(rows: list[int], kappa0: int, kappa_last: int, l_bar: int,
                         max_iter: int | None, max_seconds: float | None) -> None:
    """Refuse an ellipsoid run whose least work (`ellipsoid_work`) exceeds the budget.

    Parameters
    ----------
    rows : list of int
        Rows of every LMI block.
    kappa0, kappa_last : int
        κ(0) and κ(l̄) of the stopping rule, eq. (10).
    l_bar : int
        Maximum number of updates l̄, eq. (5).
    max_iter : int or None
        The caller's cap on the iterations (None: no cap).
    max_seconds : float or None
        The budget [s]; None: `MAX_ELLIPSOID_SECONDS`.

    Raises
    ------
    TooLargeError
        With κ(0), l̄, the predicted samples and time, and the budget.
    """
    budget = MAX_ELLIPSOID_SECONDS if max_seconds is None else max_seconds
    if (isinstance(budget, bool) or not isinstance(budget, int | float)
            or math.isnan(budget) or budget <= 0):
        raise InputError(f"max_seconds must be a positive number of seconds (math.inf for no "
                         f"limit) or None; got {max_seconds!r}")
    _, worst, seconds = ellipsoid_work(rows, kappa0, kappa_last, l_bar, max_iter)
    if seconds > budget:
        raise TooLargeError(
            f"ellipsoid: refused before starting; the stopping rule asks for κ(0) = "
            f"{kappa0:.3g} consecutive feasible samples per feasibility check (up to "
            f"{worst:.3g} samples in all over l̄ = {l_bar} updates), at least {seconds:.3g} s "
            f"= {seconds / 3600:.3g} h, beyond the budget of {budget:.3g} s (max_seconds, "
            "default robustlmi.limits.MAX_ELLIPSOID_SECONDS). Ask for a smaller eps (κ grows as "
            "1/ln(1/eps)) or a larger delta, cap the run with max_iter, or raise max_seconds.")
