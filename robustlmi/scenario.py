"""The scenario program at full size: constraint generation and the a-posteriori risk.

`robustlmi.RobustLMI.solve_scenario` imposes every block at N sampled Δ.  With many
samples the SDP is large, and most samples never bind.  Constraint generation
(`generate`) solves on a working set W of (sample, block) pairs, checks the solution on
all N, adds the violated blocks of the most violated samples and repeats until every
sample holds.  The final x is optimal on W (a relaxation of the full program) and feasible
on all N (to the solver's tolerance), so it is optimal for the full program: the same
optimal value, proven by that final check.  Where the optimum is not unique, its x may
differ from the full program's.

The samples of the final working set form a *support sub-sample*: the scenario program on
them alone has the same solution (optimal on W, which relaxes it, and feasible for it),
and that solution satisfies every one of the N constraints.  Its size k (the "complexity",
counted in samples, not blocks) gives an
a-posteriori bound on the violation probability of that solution (`risk_bound`):
Garatti & Campi, "Risk and complexity in scenario optimization", Math. Programming 191,
243–279 (2022), Theorem 1, which needs no non-degeneracy assumption (the wait-and-judge
bound of Campi & Garatti 2018 does):

    P^N { V(x*) > ε(k*) } ≤ β,

where ε(N) = 1 and, for k < N, ε(k) = 1 − t(k) with t(k) the unique root in (0, 1) of

    (β/N) Σ_{i=k}^{N−1} C(i, k) t^(i−k) − C(N, k) t^(N−k) = 0.

Tie-break rule.  The theory needs the scenario decision to be a function of the samples
that a support sub-sample reproduces.  The decision here is Clarabel's optimum on the
support sub-sample; no tie-break among optimal points is enforced, so the bound is exact
where the optimum is unique (e.g. a strictly convex objective, or a linear one whose
optimal face is a point), and otherwise it is stated for the returned x under that
assumption.  A feasibility problem (no objective) has no well-defined decision, so no
support or risk bound is reported.

Names: ``risk_bound`` returns a *violation* probability (as
`robustlmi.scenario_sample_size` takes one); a probability of *feasibility* ε_f, as
the F-16 study states its levels, corresponds to the violation level 1 − ε_f.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize, special

from . import status as st
from .checks import integer, open_unit_interval, positive_int
from .errors import InputError

DEFAULT_BETA: float = 1e-6
"""Confidence parameter β of `risk_bound` when none is given (confidence 1 − 10⁻⁶)."""

AUTO_FULL_BLOCKS: int = 2_000
"""``strategy="auto"`` imposes every sample at once while N × (blocks per Δ) is at most this,
and runs constraint generation above it."""


def risk_bound(k: int, n_samples: int, beta: float) -> float:
    """Garatti & Campi's (2022) a-posteriori bound ε(k) on the violation probability.

    Parameters
    ----------
    k : int
        The complexity: size of a support sub-sample, 0 ≤ k ≤ N.
    n_samples : int
        N, the number of scenarios.
    beta : float
        Confidence parameter in (0, 1): the bound holds with confidence 1 − β.

    Returns
    -------
    float
        ε(k) in (0, 1], increasing in k; ε(N) = 1.

    Notes
    -----
    The root t(k) of the module docstring's polynomial is found with scipy's ``brentq`` on
    u = log t, in logarithms (``gammaln`` and ``logsumexp``), so that N of 10⁵ and more
    neither overflows nor loses the root near t = 1.  The ratio
    C(N, k) t^(N−k) / ((β/N) Σ_i C(i, k) t^(i−k)) increases from 0 (t → 0) to
    N(k + 1)/(β(N − k)) > 1 (t = 1), so the root is unique.
    """
    n_samples = positive_int("n_samples", n_samples)
    k = integer("k", k, minimum=0)
    if k > n_samples:
        raise InputError(f"k must be at most n_samples = {n_samples}; got {k}")
    beta = open_unit_interval("beta", beta)
    if k == n_samples:
        return 1.0
    i = np.arange(k, n_samples)
    log_binom_i = _log_binom(i, k)
    log_lhs = _log_binom(n_samples, k) + math.log(n_samples / beta)

    def h(u: float) -> float:  # log(C(N,k) t^(N−k)) − log((β/N) Σ C(i,k) t^(i−k)), t = e^u
        return log_lhs + (n_samples - k) * u - float(special.logsumexp(log_binom_i + (i - k) * u))

    low = -1.0
    while h(low) >= 0.0:
        low *= 2.0
    u = optimize.brentq(h, low, 0.0, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=500)
    return float(-math.expm1(u))


def _log_binom(n, k):
    return special.gammaln(np.asarray(n) + 1.0) - special.gammaln(k + 1.0) - special.gammaln(
        np.asarray(n) - k + 1.0)


def choose_strategy(strategy: str, n_samples: int, blocks_per_delta: int) -> str:
    """``"full"`` or ``"generation"`` for ``strategy`` (``"auto"``: `AUTO_FULL_BLOCKS`)."""
    if strategy not in ("auto", "full", "generation"):
        raise InputError(f"strategy must be 'auto', 'full' or 'generation'; got {strategy!r}")
    if strategy != "auto":
        return strategy
    return "full" if n_samples * blocks_per_delta <= AUTO_FULL_BLOCKS else "generation"


def violations(aff, x: np.ndarray, deltas: np.ndarray, working: np.ndarray,
               margin: float) -> np.ndarray:
    """λ̄[F(x, Δ_s)] + margin for every sample, minus the working set's worst (≤ 0 holds).

    A sample holds when its λ̄ is no larger than max(−margin, the largest λ̄ over the working
    set): the SDP's own samples meet F ≼ −margin·I only to the solver's tolerance, and the
    full program would accept the others to the same tolerance.
    """
    lam = aff.max_eigenvalue(x, deltas).lam
    threshold = max(-margin, float(np.max(lam[working])))
    return lam - threshold


def block_violations(aff, x: np.ndarray, deltas: np.ndarray, imposed: np.ndarray,
                     margin: float) -> np.ndarray:
    """Per sample and block, λ̄ of the block minus the threshold of `violations` (the
    imposed pairs' worst λ̄, or −margin): > 0 is a violated block, shape (N, n_blocks).

    ``imposed`` is the (N, n_blocks) bool mask of the (sample, block) pairs in the SDP; the
    Δ-free blocks, imposed once, count as imposed at every sample. The sign against the
    threshold comes from the exact test `AffineLMI.block_feasible` on all N; λ̄ itself is
    computed only for the samples it finds violated (the others get −inf).
    """
    free = np.array([not np.any(c[1:]) for c in aff.coeffs])
    rows = np.flatnonzero(imposed.any(axis=1))
    probe = rows if rows.size else np.arange(1)  # (no Δ-dependent pair: the Δ-free blocks)
    mask = imposed[probe] | free[None, :]
    threshold = -margin
    if mask.any():
        lam_w = aff.block_max_eigenvalues(x, deltas[probe])
        threshold = max(threshold, float(np.max(lam_w[mask])))
    excess = np.full(imposed.shape, -np.inf)
    bad = np.flatnonzero(~aff.block_feasible(x, deltas, below=threshold).all(axis=1))
    if bad.size:
        excess[bad] = aff.block_max_eigenvalues(x, deltas[bad]) - threshold
    return excess


def _worst(aff, x: np.ndarray, deltas: np.ndarray) -> float:
    return float(np.max(aff.max_eigenvalue(x, deltas).lam))


def generate(solve, aff, deltas: np.ndarray, margin: float, *, initial: int, add: int,
             max_rounds: int | None):
    """Constraint generation over the samples ``deltas`` (see the module docstring).

    The working set holds (sample, block) pairs: every block of the first ``initial``
    samples, then, each round, the *violated* blocks of the ``add`` most violated samples
    (a sample's worst block decides its rank). Imposing a sample's other blocks would not
    change the optimum (they hold at it), and the SDP stays several times smaller. The
    support sub-sample is the set of samples with a block in the working set: the solution
    is optimal on a relaxation of the scenario program on those samples and feasible for it,
    so it is that program's optimum too.

    Parameters
    ----------
    solve : callable
        ``solve(rows, blocks) -> SDPResult``: the SDP imposing, at each Δ ``deltas[rows]``,
        the blocks where the (len(rows), n_blocks) bool mask ``blocks`` is True.
    aff : AffineLMI
        The compiled problem (for the check on all samples).
    deltas : ndarray, shape (N, p)
    margin : float
        The SDP's margin τ.
    initial, add : int
        The first working set (every block of the first ``initial`` samples) and the number
        of most violated samples whose violated blocks are added per round.
    max_rounds : int or None
        Cap on the SDPs solved (None: until every sample holds; each round adds at least
        one new pair, so the loop ends).

    Returns
    -------
    result : SDPResult
        The last round's result, with ``rounds``, ``strategy``, summed times, and status
        ``user_limit`` when the cap stopped it before every sample held.
    working : ndarray of int
        The samples of the final working set (indices into ``deltas``).
    """
    n = deltas.shape[0]
    varies = np.array([bool(np.any(c[1:])) for c in aff.coeffs])
    imposed = np.zeros((n, len(aff.sizes)), dtype=bool)  # Δ-dependent pairs in the SDP
    imposed[: min(initial, n)] = varies
    compile_time = solve_time = 0.0
    rounds = 0
    while True:
        rows = np.flatnonzero(imposed.any(axis=1)) if imposed.any() else np.arange(1)
        res = solve(rows, imposed[rows])  # (no Δ-dependent block: the Δ-free ones, once)
        rounds += 1
        compile_time += res.compile_time
        solve_time += res.solve_time
        res.rounds, res.strategy = rounds, "generation"
        res.compile_time, res.solve_time = compile_time, solve_time
        if not res.success:
            res.message += (f" (constraint generation, round {rounds}, {rows.size} of {n} "
                            "samples; infeasible on a subset proves the full program infeasible)")
            return res, rows
        excess = block_violations(aff, res.x, deltas, imposed, margin)
        excess[imposed] = -np.inf
        worst_block = excess.max(axis=1)
        bad = np.flatnonzero(worst_block > 0)
        if bad.size == 0:
            res.message = (f"scenario: {res.status} by constraint generation, {rounds} rounds, "
                           f"{rows.size} of {n} samples in the final working set "
                           f"({int(imposed.sum())} of their {rows.size * int(varies.sum())} "
                           f"Δ-dependent blocks); the solution holds at all {n} (largest λ̄ "
                           f"over them {_worst(aff, res.x, deltas):.3e}, margin {margin:g})")
            return res, rows
        if max_rounds is not None and rounds >= max_rounds:
            res.status, res.success = st.USER_LIMIT, False
            res.message = (f"scenario: constraint generation stopped at max_rounds = "
                           f"{max_rounds} with {bad.size} of {n} samples still violated")
            return res, rows
        worst = bad[np.argsort(-worst_block[bad], kind="stable")[:add]]
        imposed[worst] |= excess[worst] > 0


def _candidates(lam: np.ndarray, uncertain: np.ndarray, threshold: float,
                active_tol: float) -> list[np.ndarray]:
    """Row masks of candidate support sub-samples, smallest first (see `prune`)."""
    if not uncertain.any():
        return [np.arange(lam.shape[0]) == 0]
    lam = lam[:, uncertain]
    tol = active_tol * max(1.0, abs(threshold))
    near = lam >= threshold - tol
    top, high = lam.max(axis=0), lam.min(axis=0)
    # per active block, its own worst samples (a block that barely varies with Δ is near
    # the threshold at every sample, so "near" alone may keep them all)
    worst = (lam >= top - 1e-2 * (top - high)) & (top >= threshold - tol)
    masks = [worst.any(axis=1), near.any(axis=1)]
    return sorted((m for m in masks if m.any()), key=np.count_nonzero)


def prune(solve, aff, deltas: np.ndarray, margin: float, res, working: np.ndarray,
          active_tol: float = 1e-6):
    """Shrink a support sub-sample to the samples whose constraints are active at ``res.x``.

    Two candidates, smallest first: for every Δ-dependent block whose λ̄ comes within
    ``active_tol`` (relative to max(1, |λ̄|)) of the working set's worst, the samples where
    that block is within 1 % of its own spread of its maximum; and the samples at which some
    Δ-dependent block comes within ``active_tol`` of the worst (one sample if no block depends
    on Δ).  A candidate smaller than the working set is re-solved alone and kept only if its
    solution holds at every sample: it is then a support sub-sample too, and its value equals
    ``res.value`` to the solver's tolerance (optimal on a subset, feasible on all N).
    Returns ``(result, working)`` (the inputs when no candidate passes).
    """
    lam = aff.block_max_eigenvalues(res.x, deltas[working])
    threshold = max(-margin, float(np.max(lam)))
    uncertain = np.array([bool(np.any(c[1:])) for c in aff.coeffs])  # blocks that vary with Δ
    extra_compile = extra_solve = 0.0
    for tries, mask in enumerate(_candidates(lam, uncertain, threshold, active_tol), start=1):
        active = working[mask]
        if active.size >= working.size:
            break
        small = solve(active, None)
        extra_compile += small.compile_time
        extra_solve += small.solve_time
        if small.success and not np.any(violations(aff, small.x, deltas, active, margin) > 0):
            small.rounds = (res.rounds or 1) + tries
            small.strategy, small.n_blocks = res.strategy, res.n_blocks
            small.message = (f"{res.message}; pruned to {active.size} active samples "
                             f"(re-solved alone: value {small.value:.8g} against "
                             f"{res.value:.8g}, and the solution holds at every sample)")
            small.compile_time = res.compile_time + extra_compile
            small.solve_time = res.solve_time + extra_solve
            return small, active
    res.compile_time += extra_compile
    res.solve_time += extra_solve
    return res, working
