"""Side-by-side comparison of randomized and deterministic robust LMI methods.

`compare` runs chosen methods on one `RobustLMI` and
reports, for each, the status, the objective, the wall time, how many LMI
blocks it had to handle, the Monte Carlo probability of feasibility of its
solution on one common Δ sample, and the worst λ̄ over the box's vertices.
The methods are independent tasks (each with its own random stream), run one
after another or at the same time on an ``executor``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from . import status as st
from .checks import as_generator, open_unit_interval, positive_int
from .errors import InputError
from .methods import ALIASES, METHODS, canonical_name, get_method
from .parallel import exclusive, map_shared, spawn_generators
from .probability import ProbabilityResult, probability_of_feasibility, scenario_sample_size
from .problem import RobustLMI

RANDOMIZED_DEFAULTS: dict[str, dict] = {
    "ellipsoid": {"radius": 1.0, "eps": 0.9, "delta": 0.1, "mu": 1e-3},
    "gradient": {"radius": 1.0, "inner_radius": 1e-2, "eps": 0.9, "delta": 0.1},
    "sequential": {"eps": 0.9, "delta": 0.1},
}
"""Options of the randomized methods in `compare` unless the caller overrides them."""


@dataclass
class ComparisonRow:
    """One method's line in a `Comparison`.

    ``x`` is the method's solution (packed, see `robustlmi.AffineLMI.pack`), None
    when it found none; ``seconds`` its own wall time where it ran.
    """

    method: str
    status: str
    success: bool
    value: float | None
    seconds: float
    n_blocks: int
    probability: ProbabilityResult | None
    worst_vertex: float | None
    detail: str = ""
    x: np.ndarray | None = None


@dataclass
class Comparison:
    """Table of `ComparisonRow`, one per method, on one common sample."""

    rows: list[ComparisonRow] = field(default_factory=list)
    n_samples: int = 0
    seed: int | dict | None = None

    def to_markdown(self) -> str:
        """The table as GitHub-flavoured Markdown."""
        head = (
            "| method | status | objective | time [s] | LMI blocks | P(feasible) "
            "[95 % CI] | worst vertex λ̄ |\n|---|---|---|---|---|---|---|\n"
        )
        lines = []
        for r in self.rows:
            prob = (
                f"{100 * r.probability.p:.2f} % [{100 * r.probability.low:.2f}, "
                f"{100 * r.probability.high:.2f}]"
                if r.probability is not None
                else "–"
            )
            value = "–" if r.value is None else f"{r.value:.6g}"
            worst = "–" if r.worst_vertex is None else f"{r.worst_vertex:.3g}"
            lines.append(
                f"| {r.method} | {r.status} | {value} | {r.seconds:.3g} | {r.n_blocks} | "
                f"{prob} | {worst} |"
            )
        return head + "\n".join(lines) + "\n"

    def row(self, method: str) -> ComparisonRow:
        """The row of ``method`` (an alias such as ``"vertex"`` finds its row too)."""
        method = ALIASES.get(method, method)
        for r in self.rows:
            if r.method == method:
                return r
        raise KeyError(method)


def compare(
    problem: RobustLMI,
    methods: Sequence[str] = ("nominal", "vertices", "scenario", "ellipsoid"),
    *,
    objective=None,
    rng=None,
    n_samples: int = 10_000,
    grid_k: int = 5,
    scenario_eps: float = 0.1,
    scenario_beta: float = 1e-3,
    ellipsoid_options: Mapping | None = None,
    gradient_options: Mapping | None = None,
    sequential_options: Mapping | None = None,
    sdp_options: Mapping | None = None,
    executor=None,
) -> Comparison:
    """Run several methods on one robust LMI and tabulate them.

    Parameters
    ----------
    problem : RobustLMI
        The robust LMI.
    methods : sequence of str
        Names of `robustlmi.methods.METHODS`: ``"nominal"``, ``"vertices"`` (or
        ``"vertex"``), ``"grid"``, ``"scenario"``, ``"matrix_cube"``, ``"ellipsoid"``,
        ``"gradient"``, ``"sequential"``. Rows carry the `METHODS` name.
        The randomized methods start from (``sequential``: are centred at) the nominal
        solution.
    objective : cvxpy objective, optional
        For the SDP methods; the randomized ones report its value at their solution.
    rng : numpy.random.Generator, int or None
        Source of the common Monte Carlo sample (drawn first) and of one stream per method
        (spawned from it, one per name of `METHODS`: a method's row
        does not depend on which other methods are in the table, nor on their order).
    n_samples : int
        Size of the common Monte Carlo sample.
    grid_k : int
        Points per uncertain entry for ``"grid"``.
    scenario_eps, scenario_beta : float
        Scenario sample size ``scenario_sample_size(eps, beta, n)``.
    ellipsoid_options, gradient_options, sequential_options : mapping
        Options of `robustlmi.ellipsoid`, `robustlmi.gradient` and
        `robustlmi.sequential` over `RANDOMIZED_DEFAULTS` (ε = 0.9, δ = 0.1;
        the ellipsoid's ``radius`` 1 and ``mu`` 1e-3, the subgradient method's ``radius``
        1 and ``inner_radius`` 0.01: choose them for the problem's scale).
    sdp_options : mapping
        Options of `RobustLMI.solve_at` (margin, radius, solver_options), also used
        by the sequential method's SDPs.
    executor : None, concurrent.futures.Executor or Dask Client
        Where the methods run, one task each (`robustlmi.parallel`; the problem and
        the common sample are sent to each worker once).  None: one after another here.
        The nominal SDP, which the randomized methods start from, is solved here first
        when one of them is asked for.  The table is the same whatever runs it, except
        the wall times.

    Notes
    -----
    ``seconds`` is each method's own wall time where it ran (a randomized method's does not
    include the nominal SDP it starts from); methods that run at the same time on a busy
    machine slow each other down.
    """
    if not isinstance(problem, RobustLMI):
        raise InputError(f"problem must be a RobustLMI; got {type(problem).__name__}")
    grid_k = positive_int("grid_k", grid_k)
    scenario_eps = open_unit_interval("scenario_eps", scenario_eps)
    scenario_beta = open_unit_interval("scenario_beta", scenario_beta)
    if isinstance(methods, str) or not isinstance(methods, Sequence) or not methods:
        raise InputError(f"methods must be a non-empty sequence of names; got {methods!r}")
    given = {"ellipsoid": ellipsoid_options, "gradient": gradient_options,
             "sequential": sequential_options}
    methods = [canonical_name(m) for m in methods]
    for m in methods:
        method = get_method(m)
        if m in given:
            given[m] = method.check_options(given[m], f"{m}_options")
    n_samples = positive_int("n_samples", n_samples)
    gen, seed = as_generator(rng)
    aff = problem.compile()
    common = aff.uncertainty.sample(n_samples, gen)
    streams = dict(zip(METHODS, spawn_generators(gen, len(METHODS)), strict=True))
    settings = {
        "objective": objective, "sdp_options": dict(sdp_options or {}), "grid_k": grid_k,
        "n_scenarios": scenario_sample_size(scenario_eps, scenario_beta, max(aff.n, 1)),
        "randomized": given,
    }
    shared = (problem, aff, common, settings)
    rows: dict[str, ComparisonRow] = {}
    x_nominal = None
    if any(METHODS[m].randomized for m in methods):
        rows["nominal"] = _row(shared, "nominal", streams["nominal"], None)
        nominal_row = rows["nominal"]
        x_nominal = nominal_row.x if nominal_row.success else nominal_row.status
    tasks = [(m, streams[m], x_nominal) for m in dict.fromkeys(methods) if m not in rows]
    for row in map_shared(_row, shared, tasks, executor=executor, desc="compare"):
        rows[row.method] = row
    table = Comparison(n_samples=n_samples, seed=seed)
    table.rows = [rows[m] for m in methods]
    return table


def _row(shared, method: str, stream: np.random.Generator, x_nominal) -> ComparisonRow:
    """Run one method of the table and test its solution on the common sample (a task).

    ``x_nominal`` is the nominal solution for a randomized method, or the nominal SDP's
    status word when it failed.
    """
    problem, aff, common, settings = shared
    with exclusive():  # SDPs write CVXPY values; the methods cache data on the problem
        t0 = time.perf_counter()
        if METHODS[method].randomized:
            if isinstance(x_nominal, str):
                return ComparisonRow(method, st.NOT_RUN, False, None, 0.0, 0, None, None,
                            f"needs a nominal solution; nominal was {x_nominal}")
            res, blocks, detail = _run_randomized(problem, method, x_nominal, stream,
                                                  settings, len(aff.coeffs))
            value = (_objective_value(problem, settings["objective"], res.x)
                     if res.x is not None else None)
        else:
            options = {"objective": settings["objective"], **settings["sdp_options"]}
            if method == "grid":
                options["k"] = settings["grid_k"]
            elif method == "scenario":
                options["n_samples"] = settings["n_scenarios"]
                options["rng"] = stream
            res = METHODS[method].run(problem, **options)
            value, blocks, detail = res.value, res.n_blocks, res.message
        seconds = time.perf_counter() - t0
        prob = worst = None
        if res.success and res.x is not None:
            prob = probability_of_feasibility(aff, res.x, None, samples=common)
            worst = aff.worst_vertex(res.x)
    return ComparisonRow(method, res.status, res.success, value, seconds, blocks, prob, worst,
                         detail, res.x if res.success else None)


def _run_randomized(problem, method, x_nominal, gen, settings, n_blocks):
    """Run a randomized method of the table; return (result, LMI blocks handled, detail)."""
    opts = dict(RANDOMIZED_DEFAULTS[method])
    opts.update(settings["randomized"][method] or {})
    if method == "sequential":
        opts = {"x0": x_nominal, **settings["sdp_options"], **opts}
        res = METHODS[method].run(problem, rng=gen, **opts)
        blocks = sum(res.design_samples) * n_blocks
        detail = (f"{res.iterations} scenario SDPs (N = {res.design_samples}), "
                  f"guarantee: {res.guarantee or 'none'}")
        return res, blocks, detail
    res = METHODS[method].run(problem, x0=x_nominal, rng=gen, **opts)
    return res, res.iterations * n_blocks, f"{res.iterations} iterations, {res.updates} updates"


def _objective_value(problem: RobustLMI, objective, x) -> float | None:
    if objective is None:
        return 0.0
    expr = objective.args[0] if isinstance(objective, cp.Minimize | cp.Maximize) else objective
    saved = {v: v.value for v in problem.variables}
    try:
        for var, val in problem.unpack(x).items():
            var.value = val
        value = expr.value
        return None if value is None else float(np.asarray(value))
    finally:
        for var, val in saved.items():
            var.value = val
