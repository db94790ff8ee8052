"""A sequential randomized method: small scenario SDPs validated by Monte Carlo.

After Chamanbaz, Dabbene, Tempo, Venkataramanan & Wang, "Sequential randomized algorithms for
convex optimization in the presence of uncertainty" (IEEE Trans. Automat. Control 61(9),
2016): instead of one scenario SDP with the full Campi–Garatti sample size, solve scenario SDPs
of growing size and stop as soon as a candidate passes a Monte Carlo validation on fresh
samples.  The schedule and its guarantee, with ε the required probability of feasibility
(violation level 1 − ε), δ the confidence, d = n the number of decision variables and k_t the
number of iterations:

* confidence split: δ_k = δ·k⁻²/S, S = Σ_{j=1}^{k_t} j⁻², so that Σ_k δ_k = δ;
* final design size: N_{k_t} = ``scenario_sample_size(1 − ε, δ_{k_t}, d)``; design sizes
  N_k = ⌈N_{k_t}·k/k_t⌉ (fresh samples each iteration);
* validation size: M_k = ⌈ln(1/δ_k)/ln(1/ε)⌉ fresh samples, k < k_t.

Iteration k solves the scenario SDP (every block at N_k samples, F ≼ −margin·I, through
`RobustLMI.solve_at`) for the candidate x_k, then tests x_k on M_k samples: if all
satisfy F ≺ −margin·I (the same margin, `robustlmi.AffineLMI.with_margin`), x_k is
returned ("feasible", validated).  At k = k_t the scenario solution is
returned without a test ("feasible", scenario guarantee).

*Guarantee.*  The returned x satisfies Prob{Δ : F(x, Δ) ≼ −margin·I} > ε (so, for a
positive margin, Prob{F(x, Δ) ≺ 0} > ε) except with probability at most δ.  A candidate x_k
is fixed before its validation samples are drawn, so if Prob{F(x_k, Δ) ≺ −margin·I} ≤ ε it
passes M_k independent tests with probability ≤ ε^{M_k} ≤ δ_k; the final candidate is the
unique optimum of a convex scenario program with N_{k_t} samples, which violates the (margin)
constraint with probability > 1 − ε with probability ≤ δ_{k_t} (Campi &
Garatti 2008).  The union over k gives δ.  Uniqueness of the optimum, which the scenario bound
assumes, holds for the default objective, the squared distance Σ‖V − V₀‖_F² to a given centre
(or to 0); with a user objective it is the user's to ensure.

*No solution.*  Each scenario SDP is a relaxation of the robust one, so an SDP that the solver
proves infeasible shows that no x (within the SDP's radius) satisfies F(x, Δ) ≼ −margin·I
robustly: status "no_solution".
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from . import progress as progress_bars
from . import status as st
from .checks import as_generator, open_unit_interval, positive_int
from .errors import InputError
from .probability import scenario_sample_size
from .problem import DEFAULT_MARGIN, InaccurateSolutionWarning, RobustLMI


@dataclass(frozen=True)
class SequentialSchedule:
    """The sample sizes of `sequential` (module docstring).

    Attributes
    ----------
    design : tuple of int
        N_k, k = 1..k_t.
    validation : tuple of int
        M_k, k = 1..k_t − 1.
    delta_k : tuple of float
        The confidence given to each iteration (sums to δ).
    """

    design: tuple[int, ...]
    validation: tuple[int, ...]
    delta_k: tuple[float, ...]


def sequential_schedule(eps: float, delta: float, d: int, iterations: int) -> SequentialSchedule:
    """N_k, M_k and δ_k of `sequential` for ε, δ, d decision variables and k_t iterations."""
    eps = open_unit_interval("eps", eps)
    delta = open_unit_interval("delta", delta)
    d = positive_int("d", d)
    kt = positive_int("iterations", iterations)
    weights = [1.0 / (k * k) for k in range(1, kt + 1)]
    total = math.fsum(weights)
    delta_k = tuple(delta * w / total for w in weights)
    final = scenario_sample_size(1.0 - eps, delta_k[-1], d)
    design = tuple(math.ceil(final * k / kt) for k in range(1, kt + 1))
    validation = tuple(math.ceil(math.log(1.0 / dk) / math.log(1.0 / eps))
                       for dk in delta_k[:-1])
    return SequentialSchedule(design, validation, delta_k)


@dataclass
class SequentialResult:
    """Outcome of `sequential`.

    Attributes
    ----------
    x : ndarray or None
        The returned point (None if no candidate was found).
    status : str
        ``"feasible"``, ``"no_solution"`` (a scenario SDP is infeasible), ``"stopped"``
        (callback or Ctrl-C) or the failed SDP's status (e.g. ``"solver_error"``).
    success : bool
        `robustlmi.status.is_success` of ``status``.
    message : str
        Account of the stop, including which guarantee the answer carries.
    guarantee : str
        ``"validated"`` (passed M_k tests), ``"scenario"`` (final iteration) or ``""``.
    iterations : int
        Scenario SDPs solved.
    value : float or None
        The SDP objective at x.
    eps, delta : float
        The guarantee's parameters.
    schedule : SequentialSchedule
        The planned sample sizes.
    design_samples, validation_samples, validation_failures : list of int
        Per iteration done: N_k, M_k (0 at k_t) and how many validation samples x_k failed.
    sdp_status : list of str
        Per iteration: the scenario SDP's status.
    sdp_seconds : list of float
        Per iteration: the SDP's wall time.
    seed : int, dict or None
        Seed of all the samples.
    elapsed : float
        Wall time in seconds.
    """

    x: np.ndarray | None
    status: str
    success: bool
    message: str
    guarantee: str
    iterations: int
    value: float | None
    eps: float
    delta: float
    schedule: SequentialSchedule
    design_samples: list[int] = field(default_factory=list)
    validation_samples: list[int] = field(default_factory=list)
    validation_failures: list[int] = field(default_factory=list)
    sdp_status: list[str] = field(default_factory=list)
    sdp_seconds: list[float] = field(default_factory=list)
    seed: int | dict | None = None
    elapsed: float = 0.0


def _default_objective(problem: RobustLMI, x0) -> cp.Minimize:
    """Σ‖V − V₀‖_F² over the variables: strictly convex, so the scenario optimum is unique."""
    centre = problem.unpack(x0) if x0 is not None else {v: np.zeros(v.shape)
                                                          for v in problem.variables}
    return cp.Minimize(cp.sum([cp.sum_squares(v - centre[v]) for v in problem.variables]))


def sequential(
    problem: RobustLMI,
    *,
    eps: float,
    delta: float,
    x0=None,
    objective=None,
    iterations: int = 10,
    rng=None,
    margin: float = DEFAULT_MARGIN,
    radius: float | None = None,
    solver_options: Mapping | None = None,
    progress: bool = False,
    callback: Callable[[dict], bool | None] | None = None,
) -> SequentialResult:
    """Find a probabilistic solution by scenario SDPs of growing size, validated by sampling.

    Parameters
    ----------
    problem : RobustLMI
        The robust LMI (the scenario SDPs go through `RobustLMI.solve_at`).
    eps, delta : float
        Required probability of feasibility ε and confidence δ, in (0, 1).
    x0 : array_like, mapping or None
        Centre of the default objective Σ‖V − V₀‖_F² (e.g. the nominal solution); None: 0.
    objective : cvxpy objective, optional
        Replaces the default objective (the scenario guarantee then assumes its optimum is
        unique).
    iterations : int
        k_t, the most scenario SDPs solved (the last one has the full scenario size).
    rng : numpy.random.Generator, int or None
        Source of the design and validation samples.
    margin : float
        τ ≥ 0: the scenario SDPs impose F ≼ −τI (`RobustLMI.solve_at`) and the
        validation samples must satisfy F ≺ −τI, so the answer's guarantee is about
        F(x, Δ) ≺ −τI.
    radius, solver_options
        As in `RobustLMI.solve_at`.
    progress : bool
        A tqdm bar over the k_t iterations.
    callback : callable, optional
        Called after every iteration with a dict (k, x, sdp_status, n_design, n_validation,
        failures); return True to stop (status ``"stopped"``).

    Returns
    -------
    SequentialResult
    """
    if not isinstance(problem, RobustLMI):
        raise InputError(f"problem must be a RobustLMI (the method solves SDPs); got "
                         f"{type(problem).__name__}")
    if problem.n < 1:
        raise InputError("the sequential method needs n >= 1 decision variables; got 0")
    schedule = sequential_schedule(eps, delta, problem.n, iterations)
    if x0 is not None:
        x0 = problem.pack(x0) if isinstance(x0, Mapping) else problem.check_x(x0, "x0")
    if objective is None:
        objective = _default_objective(problem, x0)
    if callback is not None and not callable(callback):
        raise InputError(f"callback must be callable; got {type(callback).__name__}")
    if np.ndim(margin) != 0:
        raise InputError(f"margin must be one number >= 0 for the sequential method; got "
                         f"{margin!r}")
    gen, seed = as_generator(rng)
    # the validation tests F ≺ −margin·I (a named error for a bad margin, before any SDP)
    aff = problem.compile().with_margin(margin)
    out = SequentialResult(None, "", False, "", "", 0, None, float(eps), float(delta), schedule,
                           seed=seed)
    bar = None
    if progress:
        bar = progress_bars.bar(iterations, "sequential (scenario SDPs)", "SDP")
    t0 = time.perf_counter()
    try:
        for k in range(1, iterations + 1):
            if _iteration(problem, aff, out, k, gen, objective, margin, radius, solver_options):
                break
            if bar is not None:
                bar.update(1)
                bar.set_postfix(N=out.design_samples[-1], M=out.validation_samples[-1],
                                refresh=False)
            if callback is not None and callback({
                "k": k, "x": None if out.x is None else out.x.copy(),
                "sdp_status": out.sdp_status[-1], "n_design": out.design_samples[-1],
                "n_validation": out.validation_samples[-1],
                "failures": out.validation_failures[-1]}):
                out.status, out.message = st.STOPPED, f"stopped by the callback after {k} SDPs"
                break
    except KeyboardInterrupt:
        out.status = st.STOPPED
        out.message = f"interrupted after {out.iterations} SDPs"
    finally:
        if bar is not None:
            bar.close()
    out.success = st.is_success(out.status)
    out.elapsed = time.perf_counter() - t0
    return out


def _iteration(problem, aff, out: SequentialResult, k: int, gen, objective, margin, radius,
               solver_options) -> bool:
    """One design + validation step; True when the run ends here (``out`` is filled)."""
    sched = out.schedule
    kt = len(sched.design)
    N = sched.design[k - 1]
    design = aff.uncertainty.sample(N, gen)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always", InaccurateSolutionWarning)
        sdp = problem.solve_at(design, objective, method="sequential", margin=margin,
                               radius=radius, solver_options=solver_options)
    out.iterations = k
    out.design_samples.append(N)
    out.sdp_status.append(sdp.status)
    out.sdp_seconds.append(sdp.compile_time + sdp.solve_time)
    if not sdp.success:
        out.validation_samples.append(0)
        out.validation_failures.append(0)
        if sdp.status == st.INFEASIBLE:
            out.status = st.NO_SOLUTION
            out.message = (f"the scenario SDP of iteration {k} ({N} samples) is infeasible: no x "
                           f"satisfies F(x, Δ) ≼ −{margin:g}·I on these samples"
                           + ("" if radius is None else f" within ‖x‖ ≤ {radius:g}")
                           + ", so the robust LMI has no such solution")
        else:
            out.status = sdp.status
            out.message = f"the scenario SDP of iteration {k} failed: {sdp.message}"
        return True
    out.x, out.value = sdp.x, sdp.value
    caveat = "" if sdp.status == st.OPTIMAL else f" (the SDP was {sdp.status})"
    if k == kt:
        out.validation_samples.append(0)
        out.validation_failures.append(0)
        out.status, out.guarantee = st.FEASIBLE, "scenario"
        out.message = (f"iteration k_t = {kt}: the scenario solution with {N} samples{caveat}; "
                       f"Prob > {out.eps} with confidence {1 - out.delta} by the scenario bound "
                       "and the validations' union bound")
        return True
    M = sched.validation[k - 1]
    failures = int(np.count_nonzero(~aff.feasible(sdp.x, aff.uncertainty.sample(M, gen))))
    out.validation_samples.append(M)
    out.validation_failures.append(failures)
    if failures == 0:
        out.status, out.guarantee = st.FEASIBLE, "validated"
        out.message = (f"iteration {k}: the scenario solution with {N} samples{caveat} passed "
                       f"all {M} validation samples; Prob > {out.eps} with confidence "
                       f"{1 - out.delta}")
        return True
    return False
