"""One (p, method) run of the study: the minimum γ a method reaches, and its cost.

Every method solves the same problem (`f16.study.lmi.StudyProblem`): LMIs (13)-(15)
in balanced coordinates, margin τ and ‖(svec R̃, svec S̃, γ)‖ ≤ r.  Deterministic designs
minimise γ in one SDP with γ as a variable over `StudyProblem.problem`: ``vertex``
(2^p vertices), ``grid`` (k^p points), ``matrix_cube`` (Ben-Tal & Nemirovski's polynomial
relaxation), ``scenario`` (Campi–Garatti's N by constraint generation, with its support and
Garatti–Campi a-posteriori risk bound) and ``scenario_small`` (a few samples, no guarantee).
Derived (non-affine) parameters are over-bounded within their ranges by the vertex, grid and
cube SDPs (``coverage`` says so).  Randomized designs (``ellipsoid``, ``gradient``) answer
"feasible at this γ?" on `StudyProblem.at` (the same LMIs with γ fixed and the norm bound
as a Δ-free block), starting from a ball that contains {‖x‖ ≤ r}, and `robustlmi.bisect`
finds the smallest γ at which they stop with a probabilistic solution (a trial that reaches
the iteration cap counts as infeasible).  Rows that would not fit the study's budget are
returned with status `robustlmi.status.NOT_RUN`, their predicted LMI blocks, memory and
time, and the reason.  Memory is not reported per row (a process high-water mark says nothing
about one row).

Every function here is a task of `robustlmi.parallel.map_shared` (module level, inputs
picklable): the numbers depend on the task's own arguments only, not on what ran it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

import robustlmi as rl
from robustlmi import limits
from robustlmi import status as st
from robustlmi.checks import format_bytes, format_seconds
from robustlmi.gradient import InnerRadius

from ..control.settings import NOMINAL_MARGIN, VERTEX_SOLVER_OPTIONS
from .lmi import StudyProblem

DETERMINISTIC = ("vertex", "grid", "matrix_cube", "scenario_small", "scenario", "sequential")
"""Methods that solve SDPs (``sequential`` too: its scenario SDPs set its cost)."""
RANDOMIZED = ("ellipsoid", "gradient")
"""Methods run by bisection over γ."""
PER_EPS = ("scenario", "sequential", "ellipsoid", "gradient")
"""Methods that have one row per probability level ε."""
EXPONENTIAL = ("vertex", "grid", "scenario_small")
"""SDPs whose size is known before they run (checked against the study's block budget)."""

SDP_RADIUS = 1e4
"""The default r (`f16.study.StudyConfig.radius`): the one feasible set's radius on
‖(svec R̃, svec S̃, γ)‖ in balanced coordinates (the paper's 10⁴, LMI Lab's; in these
coordinates it costs about 1 % of the nominal γ*)."""
SDP_MARGIN = NOMINAL_MARGIN
"""τ: every method's margin, F ≼ −τI (the reproduction's 10⁻⁶)."""
SDP_SOLVER_OPTIONS = {**VERTEX_SOLVER_OPTIONS, "static_regularization_constant": 1e-7}
"""Clarabel settings of every SDP of the study (the vertex SDP's tolerances; the matrix cube
needs the larger static regularisation at p = 6)."""
INNER_MARGIN_FACTOR = 100.0
"""The subgradient method's inner ball comes from a matrix-cube solution with margin
``INNER_MARGIN_FACTOR · τ`` (`robustlmi.inner_radius`)."""

SDP_TIME_EXPONENT = 1.5
"""Predicted SDP time grows as (blocks)^1.5 from the largest SDP the study ran (the measured
vertex times 0.8, 1.5, 3.3, 7.4, 17.7, 50.7 s at 41 ... 1,281 blocks grow so)."""


@dataclass(frozen=True)
class Shared:
    """What every task of one p needs (sent once per worker).

    Attributes
    ----------
    p : int
        Number of uncertain coefficients.
    names : tuple of str
        The coefficients.
    sp : StudyProblem
        The one problem of every method at this p.
    gamma_nominal : float
        Nominal minimum γ* on the same feasible set (lower end of every bisection).
    x0 : ndarray
        The nominal (R̃, S̃), packed: the randomized methods' starting point.
    ball : InnerRadius or None
        The subgradient method's inner ball (from the matrix cube with a larger margin).
    settings : dict
        The study's settings (`f16.study.StudyConfig` as a dict).
    """

    p: int
    names: tuple[str, ...]
    sp: StudyProblem
    gamma_nominal: float
    x0: np.ndarray
    ball: InnerRadius | None
    settings: dict


def sdp_options(settings: dict) -> dict:
    """margin, radius and Clarabel settings of every SDP of the study."""
    return {"margin": SDP_MARGIN, "radius": settings["radius"],
            "solver_options": SDP_SOLVER_OPTIONS}


def sdp_points(sh: Shared, method: str, eps: float | None) -> int:
    """Number of Δ points of a deterministic method's SDP (scenario: Campi-Garatti's N)."""
    settings = sh.settings
    if method == "vertex":
        return 2**sh.p
    if method == "grid":
        return settings["grid_k"] ** sh.p
    if method == "scenario_small":
        return settings["scenario_small_n"]
    if method == "scenario":
        return scenario_size(sh, eps)
    if method == "sequential":
        return sequential_size(sh, eps)
    if method == "matrix_cube":
        return 0
    raise ValueError(method)


def sdp_blocks(aff, n_points: int) -> int:
    """LMI blocks of an SDP at ``n_points`` Δ: the Δ-dependent ones per point, the rest once."""
    varies = sum(bool(np.any(c[1:])) for c in aff.coeffs)
    return int((len(aff.coeffs) - varies) + n_points * varies)


def predict(sp: StudyProblem, n_points: float, reference: tuple[int, float] | None) -> dict:
    """Predicted blocks, memory [bytes] and time [s] of an SDP at ``n_points`` Δ.

    Memory from `robustlmi.limits`' cost model on the compiled blocks' nonzeros; time
    from the largest SDP measured so far, ``reference = (blocks, seconds)``, scaled by
    blocks^`SDP_TIME_EXPONENT` (the limits' model where nothing was measured yet).
    """
    aff = sp.compiled
    blocks = sdp_blocks(aff, n_points)
    _, nbytes, seconds = limits.sdp_cost(aff, n_points, blocks)
    if reference is not None:
        seconds = reference[1] * (blocks / reference[0]) ** SDP_TIME_EXPONENT
    return {"blocks": int(blocks), "memory_bytes": float(nbytes), "seconds": float(seconds)}


def min_gamma(sp: StudyProblem, radius: float | None = SDP_RADIUS) -> rl.SDPResult:
    """Nominal minimum γ of ``sp`` (Δ = 0) with the study's margin and radius (or none)."""
    return sp.problem.solve_nominal(cp.Minimize(sp.lmis.gamma), margin=SDP_MARGIN,
                                    radius=radius, solver_options=SDP_SOLVER_OPTIONS)


def inner_ball(sp: StudyProblem, radius: float) -> tuple[InnerRadius | None, str]:
    """The subgradient method's inner ball: a matrix-cube solution with a larger margin.

    The cube certifies F ≼ −100τI on the whole box at its (x, γ_c); λ̄ does not increase
    with γ, so for every trial γ ≥ γ_c the ball of radius (100τ − τ)/L around x lies in
    the robust set with margin τ (`robustlmi.inner_radius`).
    """
    slack = INNER_MARGIN_FACTOR * SDP_MARGIN
    res = sp.problem.solve_matrix_cube(cp.Minimize(sp.lmis.gamma), margin=slack,
                                       radius=radius, solver_options=SDP_SOLVER_OPTIONS)
    if not res.success:
        return None, f"no inner ball: the matrix cube with margin {slack:g} was {res.status}"
    x, gamma = sp.split(res.x)
    ball = rl.inner_radius(sp.at(gamma), x, margin=SDP_MARGIN, slack=slack)
    return ball, f"inner ball from the matrix cube at γ = {gamma:.5g}, margin {slack:g}"


def not_run_row(sh: Shared, method: str, eps: float | None, why: str, predicted: dict) -> dict:
    """A row for a method the study does not run, with its predicted size."""
    return base_row(sh, method, eps) | {
        "status": st.NOT_RUN, "success": False, "message": why, "predicted": predicted,
        "n_blocks": predicted.get("blocks")}


def base_row(sh: Shared, method: str, eps: float | None) -> dict:
    """The keys every row has (filled in by the runs)."""
    return {"p": sh.p, "coefficients": list(sh.names), "method": method, "eps": eps,
            "status": None, "success": False, "gamma": None, "seconds": 0.0,
            "probability": None, "coverage": None, "guarantee": None, "n_blocks": None,
            "predicted": None, "message": ""}


def _solve(sh: Shared, method: str, eps: float | None, n_points: int,
           rng: np.random.Generator) -> rl.SDPResult:
    """The SDP of one deterministic method on the study's problem."""
    problem, objective = sh.sp.problem, cp.Minimize(sh.sp.lmis.gamma)
    opts = sdp_options(sh.settings)
    if method == "vertex":
        return problem.solve_vertices(objective, **opts)
    if method == "grid":
        return problem.solve_grid(sh.settings["grid_k"], objective, **opts)
    if method == "matrix_cube":
        return problem.solve_matrix_cube(objective, **opts)
    strategy = "full" if method == "scenario_small" else "generation"
    return problem.solve_scenario(n_points, objective, rng, strategy=strategy,
                                  beta=sh.settings["delta"], add=sh.settings["scenario_add"],
                                  prune=False, **opts)


def _guarantee(sh: Shared, method: str, eps: float | None, res: rl.SDPResult) -> tuple:
    """(coverage, guarantee) of a deterministic row."""
    d = sh.x0.size + 1
    if method == "scenario_small":
        return st.SAMPLED_ONLY, (f"none: N = {res.n_scenarios} samples, far below "
                                 f"Campi-Garatti's N for d = {d}")
    if method == "scenario":
        risk = ("" if res.risk_bound is None else
                f"; a posteriori: violation ≤ {res.risk_bound:.3g} with confidence "
                f"{1 - sh.settings['delta']:g} (Garatti-Campi 2022, support {res.support})")
        return st.SAMPLED_ONLY, (f"P ≥ {eps} with confidence {1 - sh.settings['delta']:g} "
                                 f"(Campi-Garatti, N = {res.n_scenarios}, d = {d}){risk}")
    where = "every Δ of the box" + (" (derived terms over-bounded within their ranges)"
                                    if res.coverage == st.OVER_BOUND else "")
    if method == "matrix_cube":
        where += f"; tightness ϑ = {res.tightness:.4g} (rank {res.rank})"
    return res.coverage, where


def run_sdp(sh: Shared, method: str, eps: float | None, n_points: int,
            rng: np.random.Generator) -> tuple[dict, np.ndarray | None]:
    """Minimum γ of the study's problem by one deterministic method (one SDP, or generation)."""
    row = base_row(sh, method, eps)
    t0 = time.perf_counter()
    res = _solve(sh, method, eps, n_points, rng)
    row["seconds"] = time.perf_counter() - t0
    row["coverage"], row["guarantee"] = _guarantee(sh, method, eps, res)
    row |= {"status": res.status, "success": bool(res.success), "message": res.message,
            "n_blocks": int(res.n_blocks)}
    for key in ("tightness", "rank", "support", "risk_bound", "rounds", "strategy"):
        if getattr(res, key) is not None:
            row[key] = getattr(res, key)
    if method in ("scenario", "scenario_small"):
        row["n_samples"] = int(res.n_scenarios)
    if not res.success:
        return row, None
    x, gamma = sh.sp.split(res.x)
    row["gamma"] = gamma
    return row, x


def randomized_options(sh: Shared, method: str, eps: float) -> dict:
    """Options of one randomized method at probability level ``eps``: its start ball
    contains {‖x‖ ≤ r} (centre x0, radius r + ‖x0‖), margin τ."""
    settings = sh.settings
    common = {"eps": eps, "delta": settings["delta"], "max_iter": settings["max_iter"],
              "margin": SDP_MARGIN}
    radius = settings["radius"] + float(np.linalg.norm(sh.x0))
    if method == "ellipsoid":
        return common | {"radius": radius, "mu": settings["mu"], "cut": settings["cut"]}
    if method == "gradient":
        return common | {"radius": radius, "inner_radius": sh.ball.radius}
    raise ValueError(method)


def run_randomized(sh: Shared, method: str, eps: float, rng: np.random.Generator
                   ) -> tuple[dict, np.ndarray | None]:
    """Smallest γ at which ``method`` stops feasible, by bisection from γ* (serial inside)."""
    row = base_row(sh, method, eps)
    cfg = sh.settings
    if method == "gradient" and (sh.ball is None or sh.ball.radius <= 0):
        return row | {"status": st.NOT_RUN, "message": "no valid inner radius"}, None
    opts = randomized_options(sh, method, eps)
    if method == "gradient":
        row |= _gradient_numbers(sh, opts)
        if row["iteration_bound"] > GRADIENT_MAX_BOUND:
            return row | {"status": st.NOT_RUN, "message": _gradient_why(row)}, None
    run = rl.methods.get_method(method).run
    state = rng.bit_generator.state

    def trial(gamma: float):
        gen = np.random.default_rng()
        gen.bit_generator.state = state  # every trial draws the same stream
        return run(sh.sp.at(gamma), x0=sh.x0, rng=gen, **opts)

    t0 = time.perf_counter()
    search = rl.bisect(trial, sh.gamma_nominal, cfg["high_factor"] * sh.gamma_nominal,
                       rtol=cfg["rtol"], max_steps=cfg["max_steps"], expand=cfg["expand"])
    row["seconds"] = time.perf_counter() - t0
    res = search.result
    row |= {"coverage": st.SAMPLED_ONLY, "trials": [[s.value, s.status] for s in search.steps],
            "message": search.message, "start_radius": opts["radius"],
            "guarantee": f"P(F(x, Δ) ≺ −τI) ≥ {eps} with confidence {1 - cfg['delta']:g} "
                         "(its stopping rule), at the γ found"}
    if search.value is None:
        row |= {"status": res.status, "success": False}
        return row, None
    row |= {"status": res.status, "success": bool(res.success), "gamma": float(search.value),
            "iterations": int(res.iterations), "n_blocks": len(sh.sp.compiled.sizes) + 1}
    return row, np.asarray(res.x, dtype=float)


GRADIENT_MAX_BOUND = 2.0**62
"""Largest convergence bound (R/r)² the subgradient method can count (an int64)."""


def _gradient_numbers(sh: Shared, opts: dict) -> dict:
    """The subgradient method's R, r, L and its convergence bound (R/r)² against the cap."""
    return {"inner_radius": sh.ball.radius, "lipschitz": sh.ball.lipschitz,
            "start_radius": opts["radius"], "iteration_bound": sh.ball.iteration_bound(
                opts["radius"]), "max_iter": sh.settings["max_iter"]}


def _gradient_why(row: dict) -> str:
    return (f"not run: Calafiore-Polyak's convergence bound (R/r)² = "
            f"{row['iteration_bound']:.3g} updates (R = {row['start_radius']:.4g}, the start "
            f"ball containing ‖x‖ ≤ r; r = {row['inner_radius']:.3g} = ({INNER_MARGIN_FACTOR:g}τ "
            f"− τ)/L with L = {row['lipschitz']:.3g}, from the matrix cube's margin) exceeds the "
            f"int64 count 2^62 and the cap of {row['max_iter']:,} iterations by "
            f"{math.log10(row['iteration_bound'] / row['max_iter']):.0f} orders: on n = "
            f"{row.get('n', '110')} variables the method can prove neither case")


def scenario_size(sh: Shared, eps: float) -> int:
    """Campi-Garatti's N for the violation level 1 − ε (ε is the study's probability level),
    confidence δ and d = n + 1 (γ is a variable)."""
    return rl.scenario_sample_size(1.0 - eps, sh.settings["delta"], sh.x0.size + 1)


def sequential_size(sh: Shared, eps: float) -> int:
    """The largest scenario SDP of `robustlmi.sequential` (its last N_k)."""
    sched = rl.sequential_schedule(eps, sh.settings["delta"], sh.x0.size,
                                   sh.settings["sequential_iterations"])
    return int(sched.design[-1])


def probability(sh: Shared, x: np.ndarray, gamma: float, samples: np.ndarray, executor=None
                ) -> dict:
    """Monte Carlo P((13)-(15) hold with margin τ, and ‖(x, γ)‖ ≤ r) of ``x`` at ``gamma`` on
    the common samples: the feasible set every method solves over."""
    aff = sh.sp.at(gamma).with_margin(SDP_MARGIN)
    res = rl.probability_of_feasibility(aff, x, None, samples=samples, executor=executor)
    return {"p": float(res.p), "low": float(res.low), "high": float(res.high), "n": int(res.n)}


def fits(predicted: dict, settings: dict) -> bool:
    """Whether a predicted SDP is inside the study's budget (blocks: deterministic)."""
    return predicted["blocks"] <= settings["max_sdp_blocks"]


def human(predicted: dict) -> str:
    """``'10,241 LMI blocks, about 1.2 GiB and 9 min'``."""
    return (f"{predicted['blocks']:,} LMI blocks, about {format_bytes(predicted['memory_bytes'])}"
            f" and {format_seconds(predicted['seconds'])}")
