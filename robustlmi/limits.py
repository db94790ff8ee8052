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

import os


def _physical_memory() -> int:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return 16 * 2**30


MAX_MEMORY_BYTES: int = _physical_memory() // 2
"""Largest predicted memory [bytes] of one call: half of this machine's physical memory."""

MAX_SECONDS: float = 3600.0
"""Largest predicted run time [s] of one call: one hour."""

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

COMPILE_SECONDS_PER_EVALUATION: float = 1e-4
"""Time of one CVXPY evaluation of a block while compiling (measured 4e-4 to 6e-4 s)."""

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
