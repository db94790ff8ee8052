"""Bisection on a scalar design parameter (γ): the smallest value a method can certify.

The paper fixes γ and asks Algorithm 1 for a feasible (R, S); the
γ-minimisation is recovered by bisection (section III).  `bisect` does
this for any method of `robustlmi.methods.METHODS` (the nominal, vertex,
grid or scenario SDP, the ellipsoid algorithm, the stochastic subgradient
method, the sequential scenario method) or any callable that answers
"feasible at this value?".  With an ``executor`` it runs several trials at once:
k-section, k interior points of the bracket per round.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp

from . import progress as progress_bars
from . import status as st
from .checks import positive_float, positive_int
from .errors import InputError
from .methods import get_method, rebind_variables
from .parallel import copy_generators, exclusive, map_shared, share, worker_count


@dataclass
class BisectionStep:
    """One trial of the bisection: the value tried and what the method said.

    ``seconds`` is the trial's own wall time (where it ran); ``round`` numbers the rounds
    from 0: trials of one round ran at the same time (one per round without an executor).
    """

    value: float
    success: bool
    status: str
    seconds: float
    round: int = 0


@dataclass
class BisectionResult:
    """Outcome of `bisect`.

    Attributes
    ----------
    value : float or None
        Smallest value found feasible (upper end of the final bracket); None if
        no feasible value was found.
    low : float or None
        Largest value found infeasible below ``value`` (lower end of the bracket);
        None if the lower starting point was already feasible.
    converged : bool
        Whether the bracket met the tolerance.
    steps : list of BisectionStep
        Every trial, in order (by round, ascending value within a round).
    result : object
        The method's result at ``value``.
    message : str
        Account of the search.
    points : int
        Trials per round (1: bisection; k: k-section).
    rounds : int
        Number of rounds.
    """

    value: float | None
    low: float | None
    converged: bool
    steps: list[BisectionStep] = field(default_factory=list)
    result: Any = None
    message: str = ""
    points: int = 1
    rounds: int = 0


def _success(outcome) -> tuple[bool, str]:
    if isinstance(outcome, bool):
        return outcome, st.FEASIBLE if outcome else st.INFEASIBLE
    success = getattr(outcome, "success", None)
    if success is None:
        raise InputError(
            "the feasibility test must return a bool or a result with .success; got "
            f"{type(outcome).__name__}"
        )
    return bool(success), str(getattr(outcome, "status", success))


def _check_oracle(problem, parameter, method: str) -> None:
    from .problem import RobustLMI

    if not isinstance(problem, RobustLMI):
        raise InputError(
            f"problem must be a RobustLMI or a callable; got {type(problem).__name__}"
        )
    fixed = problem.fixed_parameters
    if not isinstance(parameter, cp.Parameter) or not any(parameter is p for p in fixed):
        raise InputError(
            "parameter must be a fixed (non-uncertain) cvxpy Parameter of the problem's blocks"
        )
    get_method(method)


def _trial(shared, value: float):
    """One trial (a task): ``(outcome, seconds)``."""
    t0 = time.perf_counter()
    if callable(shared):
        outcome = shared(value)
    else:
        problem, parameter, method, options = shared
        run = get_method(method).run
        with exclusive():  # the value is set on the problem that this process's tasks share
            saved = parameter.value
            parameter.value = value
            try:
                outcome = run(problem, **copy_generators(options))
            finally:  # the problem is left as it was given, not at the last trial value
                parameter.value = saved
    return outcome, time.perf_counter() - t0


def _caveats(steps: list[BisectionStep], high: float | None) -> str:
    """Say which trials were not clean answers, and which contradict monotonicity."""
    odd = {}
    for s in steps:
        if s.status not in st.CLEAN_ANSWERS:
            odd.setdefault(s.status, []).append(s.value)
    parts = [
        f"{len(v)} trial(s) ended '{k}' and counted as "
        f"{'feasible' if st.is_success(k) else 'infeasible'}"
        for k, v in odd.items()
    ]
    if high is not None:
        above = [s.value for s in steps if not s.success and s.value > high]
        if above:
            parts.append(f"{len(above)} trial(s) above {high:g} were infeasible (feasibility "
                         "was assumed monotone; the bracket uses the smallest feasible value)")
    return ("; " + "; ".join(parts)) if parts else ""


def _interior(low: float, high: float, k: int) -> list[float]:
    """k points splitting (low, high) evenly: geometrically when high/low > 4."""
    if k == 1:
        return [math.sqrt(low * high) if high / low > 4 else 0.5 * (low + high)]
    if high / low > 4:
        return [low * (high / low) ** (j / (k + 1)) for j in range(1, k + 1)]
    return [low + (high - low) * j / (k + 1) for j in range(1, k + 1)]


def bisect(
    problem,
    low: float,
    high: float,
    *,
    parameter: cp.Parameter | None = None,
    method: str = "nominal",
    rtol: float = 1e-3,
    max_steps: int = 60,
    expand: int = 20,
    progress: bool = False,
    executor=None,
    points: int | None = None,
    **method_options,
) -> BisectionResult:
    """Smallest value of a scalar (γ) at which a method finds a solution.

    Parameters
    ----------
    problem : RobustLMI or callable
        Either a RobustLMI whose blocks contain the fixed Parameter
        ``parameter`` (its value is set at every trial and ``method`` is run with
        ``method_options``), or a callable ``value -> bool | result`` with a
        ``.success`` attribute (defined at module level when the executor runs
        other processes).
    low, high : float
        Initial bracket, 0 < low < high.  If ``high`` is infeasible it is
        doubled up to ``expand`` times.
    parameter : cvxpy.Parameter, optional
        The design parameter (required for a RobustLMI).
    method : str
        A name of `robustlmi.methods.METHODS`: ``"nominal"``, ``"vertices"``,
        ``"grid"`` (pass ``k``), ``"scenario"`` (pass ``n_samples``),
        ``"ellipsoid"`` (pass ``x0``, ``radius``, ``eps``, ``delta``, ``mu``, ...),
        ``"gradient"`` (``x0``, ``radius``, ``inner_radius``, ``eps``, ``delta``) or
        ``"sequential"`` (``eps``, ``delta``, ...).
    rtol : float
        Stop when (high − low) ≤ rtol·high.
    max_steps : int
        Maximum number of trials (over all rounds).
    expand : int
        Maximum number of doublings of ``high``.
    progress : bool
        Print a tqdm bar over the trials.
    executor : None, concurrent.futures.Executor or Dask Client
        Where the trials run (`robustlmi.parallel`).  On Dask the problem is
        scattered once for the whole search; a process pool gets it once per worker and
        round.  None: one after another here.
    points : int, optional
        Trials per round.  Default: 1 without an executor (bisection), else
        `robustlmi.parallel.worker_count` of it.  The trials, and so the result,
        depend on ``points`` and not on what runs them: give it explicitly when the
        numbers must not depend on the machine.

    Notes
    -----
    Rounds.  With ``points = 1`` the search is plain bisection: ``high`` is tried (and
    doubled while infeasible), then ``low``, then the midpoint of the bracket (the
    geometric mean while high/low > 4) each round.  With ``points = k > 1`` the first
    round tries ``low``, ``high`` and k − 2 points between them; while no value is
    feasible a round tries the next k doublings of ``high``; after that each round tries
    k points that split the bracket into k + 1 equal parts (equal ratios while
    high/low > 4), so a round shrinks it (k + 1)-fold instead of 2-fold.  After every
    round the bracket is recomputed from all trials: ``value`` is the smallest value found
    feasible and ``low`` the largest found infeasible below it.

    Feasibility is assumed monotone in the value (true for γ in the bounded-real
    LMIs); infeasible trials above ``value`` (possible with randomized methods, or
    when a round tests points on both sides of a wrong answer) are counted in the
    message.  A trial that ends ``optimal_inaccurate`` counts as feasible and any
    other failure (``solver_error``, ``max_iter``, ...) as infeasible; the message
    lists such trials.  The parameter's value is restored after every trial.
    With a randomized method each answer is probabilistic, so the bracket
    holds with the confidence of the individual runs.  Every trial draws from the
    same stream: an int ``rng`` option as given, a Generator copied in the state it had
    at this call.  Warnings raised in other processes are not shown here; the trials'
    statuses carry what they said.
    """
    oracle = callable(problem)
    if not oracle:
        _check_oracle(problem, parameter, method)
    low = positive_float("low", low)
    high = positive_float("high", high)
    if not low < high:
        raise InputError(f"low must be < high; got low={low}, high={high}")
    rtol = positive_float("rtol", rtol)
    max_steps = positive_int("max_steps", max_steps)
    k = worker_count(executor) if points is None else positive_int("points", points)
    shared = problem if oracle else (problem, parameter, method, dict(method_options))
    with share(shared, executor) as data:  # on Dask: sent once for all the rounds
        return _Search(data, None if oracle else problem, k, max_steps, executor,
                       progress).run(low, high, rtol, expand)


class _Search:
    """The rounds of `bisect`: trials, the bracket drawn from all of them, the result."""

    def __init__(self, shared, problem, k, max_steps, executor, progress):
        self.shared, self.problem, self.k = shared, problem, k
        self.max_steps, self.executor = max_steps, executor
        self.steps: list[BisectionStep] = []
        self.outcomes: list[Any] = []
        self.rounds = 0
        self.bar = None
        if progress:
            self.bar = progress_bars.bar(max_steps, "bisection", "step")

    def trials(self, values: list[float]) -> None:
        """Run one round (values cut to the trials left), recording every trial."""
        values = sorted(values)[: self.max_steps - len(self.steps)]
        if not values:
            return
        out = map_shared(_trial, self.shared, [(v,) for v in values], executor=self.executor,
                         desc="bisection")
        for value, (outcome, seconds) in zip(values, out, strict=True):
            ok, status = _success(outcome)
            if self.problem is not None:
                outcome = rebind_variables(outcome, self.problem)
            self.steps.append(BisectionStep(value, ok, status, seconds, self.rounds))
            self.outcomes.append(outcome)
        self.rounds += 1
        if self.bar is not None:
            self.bar.update(len(values))
            last = self.steps[-1]
            self.bar.set_postfix(value=f"{last.value:.6g}", status=last.status, refresh=False)

    def bracket(self) -> tuple[float | None, float | None]:
        """(largest infeasible value below the smallest feasible one, smallest feasible)."""
        feasible = [s.value for s in self.steps if s.success]
        high = min(feasible) if feasible else None
        below = [s.value for s in self.steps
                 if not s.success and (high is None or s.value < high)]
        return (max(below) if below else None), high

    def left(self) -> bool:
        return len(self.steps) < self.max_steps

    def result(self, value, low, converged, message) -> BisectionResult:
        at = [o for s, o in zip(self.steps, self.outcomes, strict=True) if s.value == value]
        return BisectionResult(value, low, converged, self.steps, at[-1] if at else
                               self.outcomes[-1], message + _caveats(self.steps, value),
                               self.k, self.rounds)

    def run(self, low: float, high: float, rtol: float, expand: int) -> BisectionResult:
        try:
            return self._run(low, high, rtol, expand)
        finally:
            if self.bar is not None:
                self.bar.close()

    def _run(self, low: float, high: float, rtol: float, expand: int) -> BisectionResult:
        k = self.k
        first = min(k, self.max_steps)
        self.trials([high] if first == 1 else [low, *_interior(low, high, first - 2), high])
        n_expand, top = 0, high
        while self.bracket()[1] is None:
            n = min(k, expand - n_expand, self.max_steps - len(self.steps))
            if n <= 0:
                return self.result(None, top, False, f"no feasible value up to {top:g}")
            self.trials([top * 2.0 ** j for j in range(1, n + 1)])
            n_expand, top = n_expand + n, top * 2.0 ** n
        if not any(s.value == low for s in self.steps) and n_expand == 0:
            self.trials([low])  # bisection: the lower end is tried once the upper end holds
        b_low, b_high = self.bracket()
        if b_low is None and not any(s.value == low for s in self.steps):
            return self.result(b_high, None, False, f"feasible at {b_high:g}; the step limit "
                               f"was reached before the lower end {low:g} was tried")
        if b_low is None:
            tried = min(s.value for s in self.steps)
            return self.result(b_high, None, False,
                               f"already feasible at the lower end {tried:g}")
        while self.left() and (b_high - b_low) > rtol * b_high:
            self.trials(_interior(b_low, b_high, min(k, self.max_steps - len(self.steps))))
            b_low, b_high = self.bracket()
        converged = (b_high - b_low) <= rtol * b_high
        rounds = f" in {self.rounds} rounds of up to {k}" if k > 1 else ""
        message = (f"threshold in ({b_low:.6g}, {b_high:.6g}] after {len(self.steps)} "
                   f"trials{rounds}")
        return self.result(b_high, b_low, converged, message)
