"""One (p, method) run of the study: the minimum γ a method reaches, and its cost.

Deterministic designs (``vertex``, ``grid``, ``scenario_small``) minimise γ in one SDP with γ
as a variable (`robustlmi.lpv.nominal_hinf` over the plants at the SDP's Δ points, the
reproduction's margin and tolerances): the limit of a bisection over γ, in one solve. Randomized
designs (``ellipsoid``, ``gradient``) answer "feasible at this γ?" and `robustlmi.bisect`
finds the smallest γ at which they stop with a probabilistic solution (a trial that reaches
the iteration cap counts as infeasible). Rows that would not fit the study's budget are
returned with status `robustlmi.status.NOT_RUN`, their predicted LMI blocks, memory and
time, and the reason.

Every function here is a task of `robustlmi.parallel.map_shared` (module level, inputs
picklable): the numbers depend on the task's own arguments only, not on what ran it.
"""

from __future__ import annotations

import itertools
import resource
import time
from dataclasses import dataclass

import numpy as np

import robustlmi as rl
from robustlmi import limits
from robustlmi import status as st
from robustlmi.lpv import GriddedPlant

from .reproduce import NOMINAL_MARGIN
from .reproduce import VERTEX_SOLVER_OPTIONS as SDP_SOLVER_OPTIONS
from .study_lmi import GammaFamily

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
    gp : GriddedPlant
        The uncertain weighted plant.
    family : GammaFamily
        Its compiled (13)-(15) at every γ.
    gamma_nominal : float
        Nominal minimum γ* (lower end of every bisection).
    x0 : ndarray
        The nominal (R, S), packed: the randomized methods' starting point.
    settings : dict
        The study's settings (`f16.study.StudyConfig` as a dict).
    """

    p: int
    names: tuple[str, ...]
    gp: GriddedPlant
    family: GammaFamily
    gamma_nominal: float
    x0: np.ndarray
    settings: dict


def peak_rss_mb() -> float:
    """High-water mark of this process's resident memory [MiB] (monotone over its life)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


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
    raise ValueError(method)


def sdp_blocks(n_points: int, n_grid: int) -> int:
    """LMI blocks of a min-γ SDP: (13) and (14) per grid point and Δ point, (15) once."""
    return 2 * n_grid * n_points + 1


def predict(family: GammaFamily, n_points: float, reference: tuple[int, float] | None) -> dict:
    """Predicted blocks, memory [bytes] and time [s] of an SDP at ``n_points`` Δ.

    Memory from `robustlmi.limits`' cost model on the compiled blocks' nonzeros; time
    from the largest SDP measured so far, ``reference = (blocks, seconds)``, scaled by
    blocks^`SDP_TIME_EXPONENT` (the limits' model where nothing was measured yet).
    """
    aff = family.reference
    n_grid = (len(aff.sizes) - 1) // 2
    blocks = sdp_blocks(n_points, n_grid)
    _, nbytes, seconds = limits.sdp_cost(aff, n_points, blocks)
    if reference is not None:
        seconds = reference[1] * (blocks / reference[0]) ** SDP_TIME_EXPONENT
    return {"blocks": int(blocks), "memory_bytes": float(nbytes), "seconds": float(seconds)}


def min_gamma(gp: GriddedPlant):
    """Minimum γ of (13)-(15) over every plant of ``gp`` (radius 10⁴, the paper's).

    Without the state scaling first; when Clarabel fails on it (it does on some Δ point sets of
    this plant, e.g. the p = 1 vertices), the same SDP with
    `robustlmi.lpv.nominal_hinf`'s state scaling (which fails on others): both bound
    ‖(svec R, svec S, γ)‖ by 10⁴ in the plant's coordinates,
    so their γ mean the same. The result's message says which was used.
    """
    res = rl.lpv.nominal_hinf(gp, radius=1e4, margin=NOMINAL_MARGIN, scale=False,
                              solver_options=SDP_SOLVER_OPTIONS)
    if res.success:
        return res
    first = res.status
    res = rl.lpv.nominal_hinf(gp, radius=1e4, margin=NOMINAL_MARGIN,
                              solver_options=SDP_SOLVER_OPTIONS)
    res.message = f"without the state scaling: {first}; with it: {res.message}"
    return res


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
            "predicted": None, "peak_rss_mb": None, "message": ""}


def delta_points(method: str, p: int, n_points: int, rng: np.random.Generator) -> np.ndarray:
    """The ``n_points`` Δ points (rows, δ ∈ [−1, 1]^p) of a deterministic SDP: the vertices,
    the grid of ``n_points^(1/p)`` values per axis, or uniform samples (scenario methods)."""
    if method == "vertex":
        return np.array(list(itertools.product((-1.0, 1.0), repeat=p)))
    if method == "grid":
        k = round(n_points ** (1.0 / p))
        return np.array(list(itertools.product(np.linspace(-1.0, 1.0, k), repeat=p)))
    return rng.uniform(-1.0, 1.0, (n_points, p))


def run_sdp(sh: Shared, method: str, eps: float | None, n_points: int,
            rng: np.random.Generator) -> tuple[dict, np.ndarray | None]:
    """Minimum γ of (13)-(15) imposed at a deterministic method's Δ points (one SDP)."""
    row = base_row(sh, method, eps)
    deltas = delta_points(method, sh.p, n_points, rng)
    gp = sh.gp
    plants = [pl.at(d) for pl in gp.plants for d in deltas]
    points = np.repeat(gp.points, len(deltas), axis=0)
    t0 = time.perf_counter()
    res = min_gamma(GriddedPlant(points, plants, gp.names))
    row["seconds"] = time.perf_counter() - t0
    affine = not any(pl.nonaffine for pl in gp.plants)
    if method == "scenario_small":
        row["coverage"] = st.SAMPLED_ONLY
        row["guarantee"] = (f"none: N = {len(deltas)} samples, far below Campi-Garatti's N for "
                            f"d = {sh.x0.size + 1}")
    elif method == "scenario":
        row["coverage"] = st.SAMPLED_ONLY
        row["guarantee"] = (f"P ≥ {eps} with confidence {1 - sh.settings['delta']:g} "
                            f"(Campi-Garatti, N = {len(deltas)}, d = {sh.x0.size + 1})")
    else:
        # φ is evaluated at the points (not boxed as an independent parameter): exact only
        # when every coefficient enters affinely.
        row["coverage"] = st.EXACT if affine else st.SAMPLED_ONLY
        row["guarantee"] = ("every Δ of the box (vertices of an affine dependence)" if affine
                            else "only the SDP's points (non-affine terms evaluated there)")
    row |= {"status": res.status, "success": bool(res.success), "message": res.message,
            "n_blocks": sdp_blocks(len(deltas), gp.n_points), "peak_rss_mb": peak_rss_mb()}
    if not res.success:
        return row, None
    row["gamma"] = float(res.gamma)
    pair = {"R": res.R, "S": res.S}
    x = sh.family.reference.pack({v: pair[v.name()] for v in sh.family.reference.variables})
    return row, x


def randomized_options(method: str, eps: float, settings: dict) -> dict:
    """Options of one randomized method at probability level ``eps``."""
    common = {"eps": eps, "delta": settings["delta"], "max_iter": settings["max_iter"]}
    if method == "ellipsoid":
        return common | {"radius": settings["radius"], "mu": settings["mu"],
                         "cut": settings["cut"]}
    if method == "gradient":
        return common | {"radius": settings["radius"], "inner_radius": settings["inner_radius"]}
    raise ValueError(method)


def run_randomized(sh: Shared, method: str, eps: float, rng: np.random.Generator
                   ) -> tuple[dict, np.ndarray | None]:
    """Smallest γ at which ``method`` stops feasible, by bisection from γ* (serial inside)."""
    row = base_row(sh, method, eps)
    cfg = sh.settings
    run = rl.methods.get_method(method).run
    opts = randomized_options(method, eps, cfg)
    state = rng.bit_generator.state

    def trial(gamma: float):
        gen = np.random.default_rng()
        gen.bit_generator.state = state  # every trial draws the same stream
        return run(sh.family.at(gamma), x0=sh.x0, rng=gen, **opts)

    t0 = time.perf_counter()
    search = rl.bisect(trial, sh.gamma_nominal, cfg["high_factor"] * sh.gamma_nominal,
                       rtol=cfg["rtol"], max_steps=cfg["max_steps"], expand=cfg["expand"])
    row["seconds"] = time.perf_counter() - t0
    res = search.result
    row |= {"coverage": st.SAMPLED_ONLY, "peak_rss_mb": peak_rss_mb(),
            "trials": [[s.value, s.status] for s in search.steps],
            "message": search.message,
            "guarantee": f"P(F(x, Δ) ≺ 0) ≥ {eps} with confidence {1 - cfg['delta']:g} "
                         "(its stopping rule), at the γ found"}
    if search.value is None:
        row |= {"status": res.status, "success": False}
        return row, None
    row |= {"status": res.status, "success": bool(res.success), "gamma": float(search.value),
            "iterations": int(res.iterations), "n_blocks": len(sh.family.reference.sizes)}
    return row, np.asarray(res.x, dtype=float)


def scenario_size(sh: Shared, eps: float) -> int:
    """Campi-Garatti's N for risk 1 − ε, confidence δ and d = n + 1 (γ is a variable)."""
    return rl.scenario_sample_size(1.0 - eps, sh.settings["delta"], sh.x0.size + 1)


def sequential_size(sh: Shared, eps: float) -> int:
    """The largest scenario SDP of `robustlmi.sequential` (its last N_k)."""
    sched = rl.sequential_schedule(eps, sh.settings["delta"], sh.x0.size,
                                   sh.settings["sequential_iterations"])
    return int(sched.design[-1])


def probability(sh: Shared, x: np.ndarray, gamma: float, samples: np.ndarray, executor=None
                ) -> dict:
    """Monte Carlo P((13)-(15) hold) of ``x`` at ``gamma`` on the common samples."""
    res = rl.probability_of_feasibility(sh.family.at(gamma), x, None, samples=samples,
                                        executor=executor)
    return {"p": float(res.p), "low": float(res.low), "high": float(res.high), "n": int(res.n)}


def fits(predicted: dict, settings: dict) -> bool:
    """Whether a predicted SDP is inside the study's budget (blocks: deterministic)."""
    return predicted["blocks"] <= settings["max_sdp_blocks"]


def human(predicted: dict) -> str:
    """``'10,241 LMI blocks, about 1.2 GiB and 9 min'``."""
    from robustlmi._checks import format_bytes, format_seconds

    return (f"{predicted['blocks']:,} LMI blocks, about {format_bytes(predicted['memory_bytes'])}"
            f" and {format_seconds(predicted['seconds'])}")
