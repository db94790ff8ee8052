"""Status words of every result in robustlmi, and the one rule for ``success``.

Every result type (SDP, ellipsoid and the other randomized methods, H∞ synthesis,
bisection trials, comparison rows, the F-16 study rows) reports a ``status`` drawn
from this module and sets ``success = is_success(status)``. The words of the
deterministic solvers are CVXPY's own constants.

``success`` means: the result carries an answer of the kind its method promises
(an optimum, possibly to reduced accuracy, or a feasible / probabilistic
solution) and every check the method ran on it passed. A failed independent
check is a status of its own (`VERIFICATION_FAILED`), not a success.
"""

from __future__ import annotations

import cvxpy as cp

# --- deterministic solvers (CVXPY's words) --------------------------------------------
OPTIMAL: str = cp.OPTIMAL
"""The SDP solved to the solver's full tolerances."""
OPTIMAL_INACCURATE: str = cp.OPTIMAL_INACCURATE
"""The SDP met only the solver's reduced tolerances: the point is usable, its objective is
not certified as the optimum."""
INFEASIBLE: str = cp.INFEASIBLE
"""The solver proved the constraints infeasible."""
INFEASIBLE_INACCURATE: str = cp.INFEASIBLE_INACCURATE
"""Infeasibility to reduced accuracy."""
UNBOUNDED: str = cp.UNBOUNDED
"""The objective is unbounded."""
UNBOUNDED_INACCURATE: str = cp.UNBOUNDED_INACCURATE
"""Unboundedness to reduced accuracy."""
SOLVER_ERROR: str = cp.SOLVER_ERROR
"""The solver failed (numerics); no mathematical statement."""
USER_LIMIT: str = cp.USER_LIMIT
"""The solver hit an iteration or time limit."""

# --- randomized methods ---------------------------------------------------------------
FEASIBLE: str = "feasible"
"""A randomized method stopped with a probabilistic solution (its stopping rule held)."""
NO_SOLUTION: str = "no_solution"
"""A randomized method proved (to its volume or sample criterion) that no solution exists
in its search region."""
MAX_ITER: str = "max_iter"
"""The iteration cap was reached before a stopping rule held."""
NUMERICAL_ERROR: str = "numerical_error"
"""The iteration broke down numerically (e.g. gᵀQg ≤ 0)."""
STOPPED: str = "stopped"
"""Stopped by the user (callback or Ctrl-C); the last iterate is kept."""

# --- harness words ----------------------------------------------------------------------
NOT_RUN: str = "not_run"
"""The method was not run (too large, or a prerequisite failed); the message says why."""
VERIFICATION_FAILED: str = "verification_failed"
"""The solver answered, but an independent check of the answer failed."""

# --- what a deterministic (vertex / grid) SDP certifies about derived parameters ---------
EXACT: str = "exact"
"""No derived parameters: imposing the LMIs at the box's vertices (or a grid containing them)
covers every Δ of the box, the blocks being affine in Δ."""
OVER_BOUND: str = "over-bound"
"""Derived parameters (non-affine functions of Δ) were treated as independent within their
bounds: the SDP certified the larger box of (Δ, φ), a valid but conservative over-bound."""
SAMPLED_ONLY: str = "sampled only"
"""Some derived parameter has no bounds: the vertices / grid points only sample φ(Δ); the
SDP result is not a certificate for the box."""
COVERAGE: tuple[str, ...] = (EXACT, OVER_BOUND, SAMPLED_ONLY)
"""The values of ``SDPResult.coverage`` for the vertex and grid methods."""

SUCCESS: frozenset[str] = frozenset({OPTIMAL, OPTIMAL_INACCURATE, FEASIBLE})
"""The statuses that count as success."""

ALL: tuple[str, ...] = (
    OPTIMAL, OPTIMAL_INACCURATE, INFEASIBLE, INFEASIBLE_INACCURATE, UNBOUNDED,
    UNBOUNDED_INACCURATE, SOLVER_ERROR, USER_LIMIT, FEASIBLE, NO_SOLUTION, MAX_ITER,
    NUMERICAL_ERROR, STOPPED, NOT_RUN, VERIFICATION_FAILED,
)
"""Every status word a robustlmi result can carry."""

CLEAN_ANSWERS: frozenset[str] = frozenset({OPTIMAL, INFEASIBLE, FEASIBLE, NO_SOLUTION})
"""Statuses that are full-accuracy mathematical answers (no caveat needed in a report)."""


def is_success(status: str) -> bool:
    """The one rule: ``True`` iff ``status`` is in `SUCCESS`."""
    return status in SUCCESS
