"""The one table of solution methods that `robustlmi.bisect` and `robustlmi.compare`
offer, by name.

Deterministic methods are the SDPs of `robustlmi.RobustLMI` (Clarabel); randomized
methods are the sample-based solvers, each with its stopping rule and guarantee (see their
modules).  Every method returns a result with ``status``, ``success`` (one rule:
`robustlmi.status.is_success`), ``message`` and ``x``.

`run_many` and `run_seeds` run one method many times independently (over seeds,
ε values, ...), serially or on an ``executor``, with the same numbers whatever runs them.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .checks import as_mapping
from .ellipsoid import ellipsoid
from .errors import InputError
from .gradient import stochastic_subgradient
from .parallel import copy_generators, exclusive, map_shared
from .sequential import sequential


@dataclass(frozen=True)
class Method:
    """One solution method.

    Attributes
    ----------
    name : str
        Its name in `METHODS`.
    randomized : bool
        Whether it is a randomized method (its answer holds with a probability and a
        confidence, and the sample-by-sample ones start from a point ``x0``).
    run : callable
        ``run(problem, **options) -> result``.
    options : str
        The options it needs, for messages and docs.
    """

    name: str
    randomized: bool
    run: Callable[..., Any]
    options: str

    def check_options(self, options: Mapping | None, argument: str = "options") -> dict:
        """Return ``options`` as a dict, refusing names that `run` does not take.

        Checked before any work, so a misspelt option fails at once, not after the other
        methods of a table have run. A ``run`` that forwards ``**options`` is not checked
        here (the method it forwards to checks them).
        """
        options = as_mapping(argument, options, "{option name: value}")
        params = inspect.signature(self.run).parameters
        if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
            return options
        known = [n for n, p in params.items()
                 if p.kind is not inspect.Parameter.POSITIONAL_ONLY][1:]
        unknown = sorted(set(options) - set(known))
        if unknown:
            raise InputError(f"{argument}: {self.name} takes no option(s) {unknown}; its "
                             f"options are {known}")
        return options


def _nominal(problem, **options):
    return problem.solve_nominal(**options)


def _vertices(problem, **options):
    return problem.solve_vertices(**options)


def _grid(problem, **options):
    return problem.solve_grid(**options)


def _scenario(problem, **options):
    return problem.solve_scenario(**options)


def _matrix_cube(problem, **options):
    return problem.solve_matrix_cube(**options)


METHODS: dict[str, Method] = {
    "nominal": Method("nominal", False, _nominal, "objective, margin, radius, solver_options"),
    "vertices": Method("vertices", False, _vertices,
                       "objective, margin, radius, solver_options"),
    "grid": Method("grid", False, _grid, "k, objective, margin, radius, solver_options"),
    "scenario": Method("scenario", False, _scenario,
                       "n_samples, objective, rng, strategy, beta, margin, radius, "
                       "solver_options"),
    "ellipsoid": Method("ellipsoid", True, ellipsoid,
                        "x0, radius, eps, delta, mu (Algorithm 1; cut='deep' optional)"),
    "gradient": Method("gradient", True, stochastic_subgradient,
                       "x0, radius, inner_radius, eps, delta (Calafiore-Polyak)"),
    "sequential": Method("sequential", True, sequential,
                         "eps, delta, x0, iterations (scenario SDPs + validation)"),
    # appended last: compare() spawns one stream per method in this order
    "matrix_cube": Method("matrix_cube", False, _matrix_cube,
                          "objective, margin, radius, solver_options (Ben-Tal & Nemirovski)"),
}
"""Every method by name (module-level functions, so a `Method` pickles)."""


ALIASES: dict[str, str] = {"vertex": "vertices"}
"""Other accepted spellings of a method name (``"vertex"``, as `f16-robust study` names its
rows, is ``"vertices"``)."""


def canonical_name(name: str) -> str:
    """The `METHODS` name of ``name`` (an alias resolved; raises a named error otherwise)."""
    name = ALIASES.get(name, name) if isinstance(name, str) else name
    if name not in METHODS:
        raise InputError(f"method must be one of {tuple(METHODS)} (or an alias of "
                         f"{tuple(ALIASES)}); got {name!r}")
    return name


def get_method(name: str) -> Method:
    """The method called ``name`` or an alias of it (raises a named error listing the names
    otherwise)."""
    return METHODS[canonical_name(name)]


def run_many(
    method: str | Callable[..., Any],
    problem,
    runs: Sequence[Mapping],
    *,
    executor=None,
    progress: bool = False,
    **options,
) -> list:
    """Independent runs of one method (over seeds, ε values, ...), results in run order.

    Parameters
    ----------
    method : str or callable
        A name of `METHODS` (``"ellipsoid"``, ``"gradient"``, ``"sequential"``, or an
        SDP), or a callable ``method(problem, **options) -> result`` (defined at module
        level when the executor runs other processes).
    problem : RobustLMI or AffineLMI
        The robust LMI; sent to every worker once (`robustlmi.parallel.map_shared`).
    runs : sequence of mappings
        The options of each run that differ between runs, e.g. ``{"rng": 3}`` or
        ``{"eps": 0.8, "rng": 0}``.  A key may not also be given in ``options``.
    executor : None, concurrent.futures.Executor or Dask Client
        Where the runs go (`robustlmi.parallel`); None: one after another here.
    progress : bool
        Show a tqdm bar over the runs.
    **options
        Options common to every run (``x0``, ``radius``, ``eps``, ``delta``, ``mu``, ...).

    Returns
    -------
    list
        ``[method(problem, **options, **run) for run in runs]``.  The numbers do not depend
        on the executor: every numpy Generator among the options is copied before its run,
        so each run draws from the state the generator had at this call (the caller's
        generators are not advanced), and an int seed means the same as in a direct call.
        SDP results' ``variables`` are keyed by ``problem``'s own CVXPY variables (a worker
        solves a copy of them); the caller's CVXPY variables' ``.value`` is not set when
        the runs ran elsewhere.

    Raises
    ------
    InputError
        For an unknown method or a malformed ``runs``, before any run starts.
    ParallelError
        A run failed on the executor or its worker died; no partial result is returned.

    Examples
    --------
    ``run_many("ellipsoid", aff, [{"eps": e, "rng": 0} for e in (0.8, 0.9)], x0=x0,
    radius=30.0, delta=0.1, mu=1e-3, executor=ex)``.
    """
    if isinstance(method, str):
        get_method(method)
    elif not callable(method):
        raise InputError(f"method must be a name of METHODS or a callable; got "
                         f"{type(method).__name__}")
    if isinstance(runs, str | Mapping) or not isinstance(runs, Sequence):
        raise InputError(f"runs must be a sequence of option mappings; got {type(runs).__name__}")
    for i, run in enumerate(runs):
        if not isinstance(run, Mapping):
            raise InputError(f"runs[{i}] must be a mapping of options; got {type(run).__name__}")
        both = sorted(set(run) & set(options))
        if both:
            raise InputError(f"option {both[0]!r} is given both in runs[{i}] and as a common "
                             "option; give it in one place")
    label = method if isinstance(method, str) else getattr(method, "__name__", "method")
    results = map_shared(_run_one, (method, problem, options), [(dict(r),) for r in runs],
                         executor=executor, progress=progress, desc=f"{label} runs")
    return [rebind_variables(r, problem) for r in results]


def run_seeds(
    method: str | Callable[..., Any],
    problem,
    seeds: Sequence,
    *,
    executor=None,
    progress: bool = False,
    **options,
) -> list:
    """`run_many` over seeds: run ``i`` gets ``rng=seeds[i]``.

    Parameters
    ----------
    method, problem, executor, progress, **options
        As in `run_many` (``options`` may not contain ``rng``).
    seeds : sequence of int or numpy.random.Generator
        One per run: non-negative ints, or generators (e.g.
        ``robustlmi.parallel.spawn_generators(0, 10)``: ten independent streams).

    Returns
    -------
    list
        The results in the order of ``seeds``; each records its seed.
    """
    if isinstance(seeds, str) or not isinstance(seeds, Sequence):
        raise InputError(f"seeds must be a sequence of ints or Generators; got "
                         f"{type(seeds).__name__}")
    for i, seed in enumerate(seeds):
        ok_int = isinstance(seed, int | np.integer) and not isinstance(seed, bool) and seed >= 0
        if not (ok_int or isinstance(seed, np.random.Generator)):
            raise InputError(f"seeds[{i}] must be a non-negative int or a numpy Generator; "
                             f"got {seed!r}")
    if "rng" in options:
        raise InputError("run_seeds gives each run its own rng from seeds; do not pass rng")
    return run_many(method, problem, [{"rng": s} for s in seeds], executor=executor,
                    progress=progress, **options)


def _run_one(shared, run: dict):
    """One run of `run_many` (a task)."""
    method, problem, options = shared
    fn = get_method(method).run if isinstance(method, str) else method
    with exclusive():  # the methods cache data on the problem (and SDPs set CVXPY values)
        return fn(problem, **copy_generators({**options, **run}))


def rebind_variables(result, problem):
    """Key ``result.variables`` (an SDP result's) by ``problem``'s own CVXPY variables.

    A result computed in another process refers to that process's copies of the variables
    (same ``id``, different objects); this maps them back, so that
    ``result.variables[P]`` works with the caller's ``P``.  Other results pass unchanged.
    """
    variables = getattr(result, "variables", None)
    own = getattr(problem, "variables", None)
    if not isinstance(variables, dict) or not variables or not own:
        return result
    by_id = {v.id: v for v in own}
    result.variables = {by_id.get(v.id, v): value for v, value in variables.items()}
    return result
