"""Constant vs parameter-dependent (rate-bounded) Lyapunov functions on the F-16.

The one place of the F-16's rate-bounded design data (GitHub issue 11, item 5):

* `lyapunov_basis_functions` — the basis {1, V̂, α̂}, ``V̂ = (V − 180)/20``,
  ``α̂ = (α − 35)/10`` (V in ft/s, α in deg: the grid's centre and half-widths), so that
  ``R(ρ) = R_1 + V̂ R_2 + α̂ R_3``;
* `doublet_rates` and `rate_bounds` — the rate bounds from the
  airframe:
  `RATE_MARGIN` times the largest |V̇| [ft/s²] and |α̇| [deg/s] of the completed
  samples of a nonlinear doublet campaign;
* `dropped_rate_term` — how large ``Σ_i ρ̇_i rate_A_i(ρ)`` is along flown trajectories
  (what flying with ρ̇ = 0 would drop; ``f16.simulate`` feeds the measured ρ̇ by default);
* `rate_bounded_stage` — the reproduction's optional stage ``rate_bounded``
  (``f16-robust reproduce --rate-bounded``): the same steps as the constant design (nominal
  min γ, Algorithm 1, P(13–15), the controller, P(20) with the design's own P(ρ) at every
  grid point and rate vertex, frozen-loop H∞ norms, the doublet campaign) with the basis and
  the bounds, at the γ level and from the start of `DESIGN_CHOICE` (by default the constant
  design's γ and its Algorithm 1 start, the constant nominal pair lifted by `lift_pair`;
  `rho_dependence` says how far the answer is from constant,
  `robustlmi.lpv.verify_continuum` checks it
  over the envelope); and (issue 21 item 6) the controller is the closed
  form at ρ (`robustlmi.lpv.ControllerFormula` of `f16.parametric_model`), flown from a
  plant table (`robustlmi.lpv.FormulaTable` on `f16.control.parametric.table_points`,
  its error against fresh trims measured), the first design's grid is refined where
  (13)–(15) fail at the weak points (`weak_point_check`), and the rate bounds are
  iterated from each design's own flights (`RATE_ITERATIONS`, `RATE_TOLERANCE`);
  diagnostic flights (unscheduled at the trim point, scheduled on V or α only) say where
  its tracking goes;
* `weak_point_check` — (13)–(15) at the cell centres and edge midpoints of a grid.

``benchmarks/bench_rate_bounded.py`` imports the basis and the rate bounds from here.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Any

import numpy as np

import robustlmi as rl
from robustlmi.errors import InputError

from ..aircraft.lpv_model import DESIGN_POINT, lpv_model
from ..control.interconnection import weighted_lpv_plant
from ..control.parametric import TABLE_STEP, parametric_model, table_points
from ..control.settings import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS
from ..sim.metrics import doublet_rates, scheduling_history
from ..sim.simulate import SimulationSettings, simulate_controllers
from .records import (
    ClosedLoopDesign,
    ClosedLoopStage,
    NominalStage,
    RateBoundedStage,
    SimulationStage,
)
from .stages import doublet_campaign, doublet_summary, frozen_norms, run_ellipsoid

V_MID, V_HALF = 180.0, 20.0
"""Centre and half-width of the grid's airspeed range [ft/s] (V̂ = (V − V_MID)/V_HALF)."""

A_MID, A_HALF = 35.0, 10.0
"""Centre and half-width of the grid's angle-of-attack range [deg] (α̂ = (α − A_MID)/A_HALF)."""

RATE_MARGIN = 2.0
"""The rate bounds are this multiple of the largest |V̇|, |α̇| seen in the doublet campaign."""

FALLBACK_GAP_REL = 1e-3
"""Relative duality gap of the rate-bounded nominal SDP's second attempt, made only when
Clarabel fails with the nominal stage's tolerances
(`f16.control.settings.NOMINAL_SOLVER_OPTIONS`).
On the reproduction's plant with the basis {1, V̂, α̂} and radius 10⁴ it stops with
``NumericalError`` (a step of length 0) at a relative gap of 2.8·10⁻⁴ with primal and dual
residuals ≤ 2·10⁻¹⁰ (the vertex SDP's stall, see
`f16.control.settings.VERTEX_SOLVER_OPTIONS`);
at 10⁻³ it stops one or two iterations earlier, ``optimal``: γ* certified feasible (the
NumPy self-check) and minimal to within 0.1 %. Both attempts are reported."""


def _one(rho: np.ndarray) -> float:
    return 1.0


def _zero_gradient(rho: np.ndarray) -> np.ndarray:
    return np.zeros(2)


def _v_hat(rho: np.ndarray) -> float:
    return (float(rho[0]) - V_MID) / V_HALF


def _v_hat_gradient(rho: np.ndarray) -> np.ndarray:
    return np.array([1.0 / V_HALF, 0.0])


def _alpha_hat(rho: np.ndarray) -> float:
    return (float(rho[1]) - A_MID) / A_HALF


def _alpha_hat_gradient(rho: np.ndarray) -> np.ndarray:
    return np.array([0.0, 1.0 / A_HALF])


def lyapunov_basis_functions() -> list[tuple]:
    """The basis {1, V̂, α̂} as ``(value_fn, gradient_fn)`` pairs for ρ = (V ft/s, α deg).

    Returns
    -------
    list of (callable, callable)
        As `robustlmi.lpv.hinfsyn` and `robustlmi.lpv.lyapunov_basis` take them
        (gradients in 1/(ft/s) and 1/deg). Module-level functions, so the basis pickles.
    """
    return [(_one, _zero_gradient), (_v_hat, _v_hat_gradient),
            (_alpha_hat, _alpha_hat_gradient)]


def rho_dependence(R, S, points) -> dict[str, Any]:
    """How far a pair of the basis {1, V̂, α̂} is from constant over the points ρ_j.

    Parameters
    ----------
    R, S : array_like, shape (3, n_x, n_x)
        The coefficient stacks (R_1 the constant one).
    points : array_like, shape (m, 2)
        ρ = (V ft/s, α deg).

    Returns
    -------
    dict
        ``R_relative_max``, ``S_relative_max``: ``max_j ‖R(ρ_j) − R_1‖₂ / ‖R_1‖₂`` (and S),
        and ``R_coefficient_norms``, ``S_coefficient_norms``: ``‖R_k‖₂`` per coefficient.

    Raises
    ------
    InputError
        When R, S are not three coefficients or the points not (m, 2).
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise InputError(f"points must be (m, 2) (V, alpha); got shape {pts.shape}")
    f = np.array([[fn(p) for fn, _ in lyapunov_basis_functions()] for p in pts])
    out: dict[str, Any] = {}
    for name, M in (("R", R), ("S", S)):
        M = np.asarray(M, dtype=float)
        if M.ndim != 3 or M.shape[0] != f.shape[1]:
            raise InputError(f"{name} must be ({f.shape[1]}, n_x, n_x); got shape {M.shape}")
        varying = np.tensordot(f[:, 1:], M[1:], axes=1)
        out[f"{name}_relative_max"] = float(np.max(np.linalg.norm(varying, 2, axis=(1, 2)))
                                            / np.linalg.norm(M[0], 2))
        out[f"{name}_coefficient_norms"] = [float(np.linalg.norm(m, 2)) for m in M]
    return out


def rate_bounds(seen: dict, margin: float = RATE_MARGIN) -> list[tuple[float, float]]:
    """``±margin ×`` the largest |V̇|, |α̇| of `doublet_rates`: one (low, high) per ρ_i.

    Raises
    ------
    InputError
        When a rate is missing, not finite or not positive.
    """
    out = []
    for key in ("V_dot_max", "alpha_dot_max"):
        v = seen.get(key) if isinstance(seen, dict) else None
        if v is None or not np.isfinite(v) or v <= 0:
            raise InputError(f"seen[{key!r}] must be a finite rate > 0; got {v!r}")
        out.append((-margin * float(v), margin * float(v)))
    return out


def dropped_rate_term(controller, result, chunk: int = 20_000) -> dict[str, Any]:
    """Size of the ρ̇ term of a rate-bounded controller along flown trajectories (what it
    loses when it flies with ρ̇ = 0).

    Along the completed samples of ``result`` (ρ = (V, α) as recorded, ρ̇ by forward
    differences), ``‖Σ_i ρ̇_i rate_A_i(ρ)‖₂`` relative to ``‖A_k(ρ)‖₂`` (spectral norms;
    ρ projected onto the grid's hull where the flight left it).

    Returns
    -------
    dict
        ``ratio_max``, ``ratio_p95``, ``ratio_median``, ``term_max`` (the largest
        ``‖Σ_i ρ̇_i rate_A_i‖₂`` [1/s]), ``V_dot_max``, ``alpha_dot_max`` (this flight's
        largest rates) and ``n_points`` (the (time, sample) pairs evaluated).
    """
    if not controller.has_rate_terms:
        raise InputError("controller has no rate terms (rate_A): nothing is dropped")
    rho, rate, _ = scheduling_history(result)
    rho, rate = rho.reshape(-1, 2), rate.reshape(-1, 2)
    ratios, terms = [], []
    for i in range(0, rho.shape[0], chunk):
        r, v = rho[i:i + chunk], rate[i:i + chunk]
        A0, A1 = _rate_pair(controller, r, v)
        term = np.linalg.norm(A1 - A0, ord=2, axis=(1, 2))
        terms.append(term)
        ratios.append(term / np.linalg.norm(A0, ord=2, axis=(1, 2)))
    ratio, term = np.concatenate(ratios), np.concatenate(terms)
    peak = np.max(np.abs(rate), axis=0)
    return {"ratio_max": float(ratio.max()), "ratio_p95": float(np.percentile(ratio, 95)),
            "ratio_median": float(np.median(ratio)), "term_max": float(term.max()),
            "V_dot_max": float(peak[0]), "alpha_dot_max": float(peak[1]),
            "n_points": int(ratio.size)}


def _rate_pair(controller, rho: np.ndarray, rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A_k(ρ, 0) and A_k(ρ, ρ̇) as flown: from the controller's plant table where it has one
    (ρ projected onto the grid's hull, as `f16.simulate` does), else interpolated."""
    if controller.table is None:
        return (controller.evaluate_batch(rho, clip=True)[0],
                controller.evaluate_batch(rho, clip=True, rate=rate)[0])
    r = controller.project(rho)[0]
    return controller.table.matrices_batch(r)[0], controller.table.matrices_batch(r, rate)[0]


def _frozen_loops(plants, controllers) -> tuple[list[float], float]:
    """H∞ norms (``inf`` when unstable) of the closed loops of ``plants[i]`` with
    ``controllers[i]`` = (A, B, C, D), and the largest real part of their poles [1/s]
    (plain arrays, so the task pickles)."""
    norms, pole = [], -np.inf
    for plant, k in zip(plants, controllers, strict=True):
        cl = rl.lpv.closed_loop_matrices(plant, *k)
        pole = max(pole, float(np.max(np.linalg.eigvals(cl.A).real)))
        norms.append(float(rl.lpv.hinf_norm(cl.A, cl.B, cl.C, cl.D)))
    return norms, pole


def between_grid_points(controllers: dict, deltas=(-1.0, 0.0, 1.0), *,
                        executor=None) -> dict[str, Any]:
    """Frozen loops (ρ̇ = 0) between the grid points: at every interpolation cell's centre.

    The F-16 is trimmed and linearised at `robustlmi.lpv.LPVController.cell_centres`
    (the reproduction's LPV model and weights, `f16.lpv_model`,
    `f16.control.interconnection.weighted_lpv_plant`), each controller is interpolated there,
    and the closed loops at the frozen Cmq factors ``deltas`` are measured: the largest real
    part of their poles [1/s] and their H∞ norm (``inf`` when unstable). Where the
    interpolated controller loses the loop, this shows it; the LMIs say nothing there.

    Parameters
    ----------
    controllers : dict of str to LPVController or FormulaTable
        On the same grid: an LPVController is evaluated by `evaluate_batch` (at ρ in
        closed form where it holds a formula, else interpolated), a
        `robustlmi.lpv.FormulaTable` by its plant table (as in flight).
    deltas : sequence of float
        Frozen Cmq factors.
    executor : None, concurrent.futures.Executor or Dask Client
        Where the loops of each (controller, Δ) are evaluated
        (`robustlmi.parallel.map_tasks`); the result does not depend on it.

    Returns
    -------
    dict
        ``points`` (n, 2), ``delta``, and per controller name ``pole_real_max`` (the
        largest over points and Δ), ``norms`` (n, len(deltas)) and ``worst`` (their max).
    """
    first = next(k for k in controllers.values() if isinstance(k, rl.lpv.LPVController))
    centres = first.cell_centres()
    gp = weighted_lpv_plant(lpv_model(points=centres))
    mats = {name: list(zip(*_matrices_at(k, centres), strict=True))
            for name, k in controllers.items()}
    tasks = [([p.at([d]) for p in gp.plants], m) for m in mats.values() for d in deltas]
    results = iter(rl.parallel.map_tasks(_frozen_loops, tasks, executor=executor,
                                         desc="between grid points"))
    out: dict[str, Any] = {"points": centres, "delta": np.asarray(deltas, dtype=float)}
    for name in controllers:
        per_delta = [next(results) for _ in deltas]
        norms = np.array([n for n, _ in per_delta]).T
        out[name] = {"pole_real_max": max(p for _, p in per_delta), "norms": norms,
                     "worst": float(norms.max())}
    return out


def _matrices_at(k, rho: np.ndarray) -> tuple[np.ndarray, ...]:
    """(A, B, C, D) of a controller or a plant table at the points."""
    if isinstance(k, rl.lpv.FormulaTable):
        return k.matrices_batch(rho)
    return k.evaluate_batch(rho, feedthrough=True)


# --------------------------------------------------------------------------- the stage
def rate_bounded_stage(ctx, gp, *, nominal: NominalStage, simulation: SimulationStage,
                       closed: ClosedLoopStage, robust_pair=None,
                       choice: DesignChoice | None = None) -> RateBoundedStage:
    """The optional stage ``rate_bounded``: the constant design's steps with {1, V̂, α̂}.

    Parameters
    ----------
    ctx : f16.driver.Context
        The run (settings, store, executor).
    gp : robustlmi.lpv.GriddedPlant
        The reproduction's weighted plant (Cmq uncertain).
    nominal : NominalStage
        The stored ``nominal`` stage (γ* of the constant pair).
    simulation : SimulationStage
        The stored ``simulation`` stage: its robust controller's doublet rates give the
        rate bounds, its summary is the constant design's line of the comparison.
    closed : ClosedLoopStage
        The stored ``closed_loop`` stage (the constant robust controller's frozen norms and
        its γ).
    robust_pair : (ndarray, ndarray), optional
        The constant robust design's (R, S): needed only for ``start="constant_robust"``.
    choice : DesignChoice, optional
        The γ level and Algorithm 1's start (default `DESIGN_CHOICE`).

    Returns
    -------
    RateBoundedStage
        Every number of the report's section (see `f16.paper.report`); ``success`` False with
        the failing step's status and message where a solver did not deliver.

    Raises
    ------
    InputError
        When an input stage lacks what this stage needs.
    """
    choice = DESIGN_CHOICE if choice is None else choice
    seen, gamma_star = _stage_inputs(nominal, simulation, closed)
    if choice.start == "constant_robust" and robust_pair is None:
        raise InputError("start 'constant_robust' needs robust_pair, the constant robust (R, S)")
    constant = {"gamma_star": gamma_star, "gamma": float(closed.designs["robust"].gamma),
                "nominal": (nominal.R, nominal.S), "robust": robust_pair}
    out = _stage_data(ctx, gp, seen, constant, closed.designs["robust"], choice)
    return RateBoundedStage.from_json(out)


RATE_ITERATIONS = 3
"""Most designs of the rate-bound iteration: design with the bounds, fly, take the bounds
from the design's own flights (`RATE_MARGIN` × their largest rates), until they move by at
most `RATE_TOLERANCE`."""

RATE_TOLERANCE = 0.10
"""The iteration's fixed-point test: every bound within 10 % of the previous design's."""


REFINE_ROUNDS = 1
"""Grid refinements of the first design of the rate-bound iteration (the later designs keep
its grid, and their weak points are checked and reported)."""

REFINE_ADD = 4
"""Points added per refinement: the weak points (cell centres, edge midpoints) where
(13)-(15) fail worst, at most this many."""


GAMMA_LEVELS = {
    "own": "γ_factor × the rate-bounded nominal γ* (with the basis, below the constant γ*)",
    "constant": "the constant robust design's γ (γ_factor × the constant γ*): like for like",
}
"""Where the rate-bounded design's γ comes from (`DesignChoice.gamma_level`)."""

STARTS = {
    "nominal": "the rate-bounded nominal pair (the min-γ SDP with the basis)",
    "constant_nominal": "the constant nominal pair lifted into the basis (ρ-dependent "
                        "coefficients 0): Algorithm 1's start of the constant design",
    "constant_robust": "the constant robust design's pair lifted into the basis (ρ-dependent "
                       "coefficients 0): Algorithm 1 may return the constant pair itself",
}
"""Algorithm 1's starting point (`DesignChoice.start`)."""


@dataclasses.dataclass(frozen=True)
class DesignChoice:
    """The rate-bounded design's γ level and Algorithm 1's start (the report says both).

    Attributes
    ----------
    gamma_level : str
        A key of `GAMMA_LEVELS`.
    start : str
        A key of `STARTS`.
    """

    gamma_level: str = "constant"
    start: str = "constant_nominal"

    def __post_init__(self) -> None:
        for name, allowed in (("gamma_level", GAMMA_LEVELS), ("start", STARTS)):
            if getattr(self, name) not in allowed:
                raise InputError(f"{name} must be one of {sorted(allowed)}; "
                                 f"got {getattr(self, name)!r}")

    @property
    def needs_nominal(self) -> bool:
        """Whether the design needs the rate-bounded nominal SDP's answer (its γ* or pair);
        otherwise that SDP is only reported, and its failure does not stop the design."""
        return self.gamma_level == "own" or self.start == "nominal"

    def as_dict(self) -> dict[str, str]:
        """Both choices and their words (for the report)."""
        return {"gamma_level": self.gamma_level, "gamma_level_words":
                GAMMA_LEVELS[self.gamma_level], "start": self.start,
                "start_words": STARTS[self.start]}


DESIGN_CHOICE = DesignChoice()
"""The stage's choice (measured against the others: see ``docs/reproduction.md``)."""


def lift_pair(R, S, K: int) -> tuple[np.ndarray, np.ndarray]:
    """A constant pair as coefficient stacks of the basis {1, f_2, …, f_K}: ``R_1 = R``,
    ``S_1 = S`` and the ρ-dependent coefficients 0, so that R(ρ) = R, S(ρ) = S and Ṙ = Ṡ = 0.

    Raises
    ------
    InputError
        When R or S is not square (n_x, n_x) or K < 1.
    """
    R, S = np.asarray(R, dtype=float), np.asarray(S, dtype=float)
    if R.ndim != 2 or R.shape[0] != R.shape[1] or S.shape != R.shape:
        raise InputError(f"R, S must be square (n_x, n_x) of one shape; got {R.shape}, {S.shape}")
    if int(K) < 1:
        raise InputError(f"K must be >= 1; got {K!r}")
    zero = np.zeros((int(K) - 1, *R.shape))
    return np.concatenate([R[None], zero]), np.concatenate([S[None], zero])


def _stage_data(ctx, gp, seen: dict, constant: dict, robust: ClosedLoopDesign,
                choice: DesignChoice) -> dict:
    """The stage's steps in order; its data so far where one fails.

    The rate-bound iteration: the first design takes its bounds from the constant robust
    controller's flights, every next one from the previous design's own flights, until
    the bounds move by at most `RATE_TOLERANCE` (a fixed point) or `RATE_ITERATIONS`
    designs. The first design refines its grid where (13)-(15) fail at the weak points
    (`weak_point_check`, `REFINE_ROUNDS`); the last design is checked in full (table
    accuracy, frozen loops between the grid points) and reported."""
    source = "the constant robust controller (simulation stage)"
    iterations: list[dict] = []
    plant = parametric_model()
    design_gp = gp
    for it in range(RATE_ITERATIONS):
        out, ctrl, design_gp = _design_and_fly(ctx, design_gp, plant, seen, source, constant,
                                               REFINE_ROUNDS if it == 0 else 0, choice)
        if ctrl is None or out["simulation"].get("rates") is None:
            break
        flown = out["simulation"]["rates"]
        step = _iteration_record(out, flown)
        iterations.append(step)
        if step["change"] <= RATE_TOLERANCE:
            break
        seen, source = flown, f"the rate-bounded design {it + 1}"
    out["rate_iterations"] = iterations
    out["rate_tolerance"] = RATE_TOLERANCE
    if ctrl is None:
        return out
    out["table_accuracy"] = _table_accuracy(ctrl, ctx.config.rng("table_accuracy"))
    out["continuum"] = continuum_summary(rl.lpv.verify_continuum(
        ctrl, plant, CONTINUUM_SAMPLES, rate_bounds=out["rate_bounds"],
        rng=ctx.config.rng("rate_bounded_continuum"), executor=ctx.executor))
    out["simulation_split"] = _scheduling_split(ctx, ctrl)
    _frozen_loops_with_basis(ctx, design_gp, gp, ctrl, out["gamma_design"], robust, out)
    out["success"] = True
    return out


def _iteration_record(out: dict, flown: dict) -> dict:
    """One design of the rate-bound iteration: its bounds, γ, doublets and the bounds its
    own flights give (and their largest relative move)."""
    new = rate_bounds(flown)
    change = max(abs(n[1] / b[1] - 1) for n, b in zip(new, out["rate_bounds"], strict=True))
    med = out["simulation"]["median"]
    return {"rate_bounds": out["rate_bounds"], "rates_source": out["rates_source"],
            "gamma_design": out["gamma_design"], "nominal_status": out["nominal"]["status"],
            "rms_error": med["rms_error"],
            "overshoot": med["overshoot"], "n_departed": out["simulation"]["n_departed"],
            "rates_flown": dict(flown), "next_bounds": [list(b) for b in new],
            "change": float(change)}


def _design_and_fly(ctx, gp, plant, seen: dict, source: str, constant: dict,
                    refine: int, choice: DesignChoice):
    """One design with the bounds from ``seen`` on the grid of ``gp``, refined up to
    ``refine`` times (`weak_point_check`): nominal γ*, Algorithm 1 at the γ level and from
    the start of ``choice``, the controller and P(20), the doublets. ``constant`` holds the
    constant design's ``gamma_star``, ``gamma`` and its ``nominal`` and ``robust`` pairs.
    Returns its data, controller (None where a step failed) and the gridded plant it was
    designed on."""
    cfg = ctx.config
    bounds = rate_bounds(seen)
    out: dict[str, Any] = {
        "basis": ["1", f"(V − {V_MID:g})/{V_HALF:g}", f"(α − {A_MID:g})/{A_HALF:g}"],
        "rate_bounds": [list(b) for b in bounds], "rate_margin": RATE_MARGIN,
        "rates_seen": dict(seen), "rates_source": source,
        "gamma_nominal_constant": constant["gamma_star"],
        "gamma_constant": constant["gamma"], "gamma_factor": float(cfg.gamma_factor),
        "design_choice": choice.as_dict(), "success": False, "refinement": [],
    }
    for rnd in range(refine + 1):
        lyap = rl.lpv.lyapunov_basis(lyapunov_basis_functions(), bounds, gp.points, gp.names)
        nom = _nominal_with_basis(gp, cfg, lyap, out)
        if choice.needs_nominal and (nom.gamma is None or not nom.verified):
            out["failed"] = "nominal"
            return out, None, gp
        gamma = (cfg.gamma_factor * float(nom.gamma) if choice.gamma_level == "own"
                 else constant["gamma"])
        out["gamma_design"] = gamma
        start = {"nominal": (nom.R, nom.S), "constant_nominal": constant["nominal"],
                 "constant_robust": constant["robust"]}[choice.start]
        if choice.start != "nominal":
            start = lift_pair(*start, lyap.K)
        rob, res = _robust_with_basis(ctx, gp, gamma, lyap, start, out)
        if not res.success:
            out["failed"] = "ellipsoid"
            return out, None, gp
        R, S = rob.unpack(res.x)
        out["rho_dependence"] = rho_dependence(R, S, gp.points)
        weak = weak_point_check(plant, gp.points, R, S, gamma, bounds)
        out["refinement"].append({"n_points": int(gp.n_points), "gamma_design": gamma,
                                  **{k: v for k, v in weak.items() if k != "add"}})
        if rnd == refine or weak["add"].shape[0] == 0:
            break
        gp = plant.grid(np.vstack([gp.points, weak["add"]]))
    ctrl = _controller_with_basis(ctx, gp, gamma, lyap, R, S, out)
    _doublets_with_basis(ctx, gp, ctrl, gamma, out)
    out["n_sim"] = int(cfg.n_sim)
    out["grid_points"] = gp.points
    return out, ctrl, gp


def weak_point_check(plant, points, R, S, gamma: float, bounds,
                     deltas=(-1.0, 0.0, 1.0)) -> dict[str, Any]:
    """(13)-(15) of a design at the weak points of its grid, where gridding promises least.

    The cell centres and edge midpoints of the grid's interpolation cells
    (`robustlmi.lpv.LPVController.cell_centres`, ``edge_midpoints``), the plant there
    from ``plant`` (one trim each), (13) and (14) at every rate vertex and (15), at the
    Cmq factors ``deltas`` (`robustlmi.lpv.lmi_max_eigenvalues`, NumPy eigenvalues).

    Returns
    -------
    dict
        ``n_weak``, ``n_violating`` (weak points with a positive eigenvalue), ``worst`` (the
        largest eigenvalue over all), ``worst_point``, ``add`` (the violating points, worst
        first, at most `REFINE_ADD`, shape (k, 2)) and ``seconds``.
    """
    t0 = time.perf_counter()
    m = np.asarray(points).shape[0]
    cells = rl.lpv.LPVController(points, np.zeros((m, 1, 1)), np.zeros((m, 1, 1)),
                                 np.zeros((m, 1, 1)))
    weak = np.vstack([cells.cell_centres(), cells.edge_midpoints()])
    worst = np.empty(weak.shape[0])
    for q, rho in enumerate(weak):
        one = plant.grid(rho[None])
        lyap = rl.lpv.lyapunov_basis(lyapunov_basis_functions(), bounds, rho[None], one.names)
        worst[q] = max(float(np.max(rl.lpv.lmi_max_eigenvalues(one, R, S, gamma, delta=[d],
                                                                basis=lyap))) for d in deltas)
    order = np.argsort(-worst)
    bad = order[worst[order] > 0][:REFINE_ADD]
    j = int(order[0])
    return {"n_weak": int(weak.shape[0]), "n_violating": int(np.sum(worst > 0)),
            "worst": float(worst[j]), "worst_point": weak[j].tolist(), "add": weak[bad],
            "seconds": time.perf_counter() - t0}


def _stage_inputs(nominal: NominalStage, simulation: SimulationStage,
                  closed: ClosedLoopStage) -> tuple[dict, float]:
    """The robust controller's doublet rates and γ* of the stages this one builds on."""
    robust_sim = (simulation.controllers or {}).get("robust") or {}
    seen = robust_sim.get("rates")
    if not seen:
        raise InputError("the simulation stage holds no doublet rates of the robust controller "
                         "(stage format too old: rerun without --resume)")
    gamma_star = float(nominal.gamma)
    if not np.isfinite(gamma_star) or gamma_star <= 0:
        raise InputError(f"the nominal stage's γ* must be a number > 0; got {gamma_star!r}")
    if "robust" not in closed.designs:
        raise InputError("the closed_loop stage holds no robust controller")
    return seen, gamma_star


def _nominal_with_basis(gp, cfg, lyap, out: dict):
    """1. The nominal min γ with the basis: the constant stage's radius, margin and
    tolerances, and the documented looser gap only where Clarabel fails with those."""
    fallback = {**NOMINAL_SOLVER_OPTIONS, "tol_gap_rel": FALLBACK_GAP_REL}
    attempts = []
    for opts in (NOMINAL_SOLVER_OPTIONS, fallback):
        t0 = time.perf_counter()
        nom = rl.lpv.nominal_hinf(gp, radius=cfg.nominal_radius, margin=NOMINAL_MARGIN,
                                  solver_options=opts, basis=lyap)
        attempts.append({"gamma": None if nom.gamma is None else float(nom.gamma),
                         "status": nom.status, "success": bool(nom.success),
                         "verified": bool(nom.verified), "message": nom.message,
                         "solver_options": dict(opts), "seconds": time.perf_counter() - t0})
        if nom.gamma is not None and nom.verified:
            break
    out["nominal"] = attempts[-1] | {"attempts": attempts}
    return nom


def _robust_with_basis(ctx, gp, gamma: float, lyap, start, out: dict):
    """2. Algorithm 1 from the pair ``start`` (coefficient stacks; the run's ε, δ, μ,
    radius), and P(13-15) of its answer on the probability stage's uniform samples (its
    stream, its first draw)."""
    cfg = ctx.config
    rob = rl.lpv.robust_hinf_problem(gp, gamma, rl.Uniform(-1.0, 1.0), basis=lyap)
    aff = rob.problem.compile()
    x0 = rob.x0(start)
    res = run_ellipsoid(ctx, aff, x0, gamma, "rate_bounded")
    out["n"] = int(aff.n)
    out["n_blocks"] = len(rob.problem.blocks)
    out["ellipsoid"] = {k: getattr(res, k) for k in (
        "status", "iterations", "updates", "max_updates", "log10_volume_initial",
        "log10_volume_final", "elapsed", "message")}
    out["ellipsoid"]["moved"] = float(np.linalg.norm(np.asarray(res.x) - x0))
    out["x"] = np.asarray(res.x)
    samples = aff.uncertainty.sample(cfg.n_mc, cfg.rng("probability"))
    out["p13_15"] = rl.probability_of_feasibility(aff, res.x, None, samples=samples,
                                                  executor=ctx.executor).as_dict()
    return rob, res


def _controller_with_basis(ctx, gp, gamma: float, lyap, R, S, out: dict):
    """3. The controller and P(20) with its own P(ρ).

    The closed form (16)-(18) at R(ρ), S(ρ) and the plant at ρ (`parametric_model`):
    at the grid points (``rl.lpv.synthesize_controller(method="formulas")``), at any ρ
    (its `robustlmi.lpv.ControllerFormula`: one trim per new ρ) and, for flight, fed by
    the plant table on `table_points` (`robustlmi.lpv.FormulaTable`), whose error
    against the exact plant is measured (`_table_accuracy`)."""
    cfg = ctx.config
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        grid_ctrl = rl.lpv.synthesize_controller(gp, R, S, gamma, basis=lyap, method="formulas")
    out["controller_warnings"] = len(caught)
    for w in caught:  # passed on: the stage records them like every other warning
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    ref = gp.nominal()[0]
    formula = rl.lpv.ControllerFormula.from_design(
        parametric_model(), R, S, gamma, rl.lpv.Conditioning.identity(ref.n_x, ref.n_u, ref.n_y),
        basis=lyap)
    step = TABLE_STEP if not cfg.quick else QUICK_TABLE_STEP
    table = formula.tabulate(table_points(step=step), gp.names)
    ctrl = dataclasses.replace(grid_ctrl, formula=formula, table=table)
    out["controller"] = {"method": "formulas", "evaluated": "at rho (closed form)",
                         "table_points": int(table.points.shape[0]), "table_step": list(step),
                         "seconds": time.perf_counter() - t0}
    uniform = rl.Uniform(-1.0, 1.0)
    cl_samples = uniform.sample(cfg.n_mc, cfg.rng("closed_loop")).reshape(cfg.n_mc, -1)
    cl_lmi = rl.lpv.closed_loop_lmi_problem(gp, ctrl, R, S, uniform, gamma, basis=lyap)
    # the controller's own check: (20) at Δ = 0 in every block (its LMIs were solved there)
    at_zero = cl_lmi.compile().block_max_eigenvalues(np.empty(0), np.zeros((1, gp.n_delta)))
    out["p20_at_zero_max_eigenvalue"] = float(np.max(at_zero))
    out["p20"] = rl.probability_of_feasibility(cl_lmi, np.empty(0), None, samples=cl_samples,
                                               executor=ctx.executor).as_dict()
    out["p20_blocks"] = len(cl_lmi.blocks)
    out["pole_max"] = ctrl.pole_magnitude_max()
    return ctrl


CONTINUUM_SAMPLES = 100
"""Samples (ρ, ρ̇, Δ) of `robustlmi.lpv.verify_continuum` on the reported design (about a
quarter of a second each on the development machine, besides its 49 weak points)."""


def continuum_summary(check) -> dict[str, Any]:
    """The stage's record of a `robustlmi.lpv.ContinuumCheck`: status, message, n, per check
    the probability with its Clopper-Pearson bounds, the worst sample, and the weak points
    (cell centres, edge midpoints) that violate a check, per check."""
    pts = check.points
    return {"status": check.status, "success": bool(check.success), "message": check.message,
            "n": int(check.n), "gamma": float(check.gamma), "seconds": float(check.seconds),
            "probability": {k: v.as_dict() for k, v in check.probability.items()},
            "worst": {k: (np.asarray(v).tolist() if k in ("rho", "rate", "delta") else v)
                      for k, v in check.worst.items()},
            "weak_points": {"n": int(pts["rho"].shape[0]),
                            "violating": {k: int(np.sum(~h)) for k, h in pts["holds"].items()}}}


TABLE_ACCURACY_SAMPLES = 40
"""Centres of the plant table's own cells (drawn at random) at which its error is measured,
besides the design grid's cell centres and edge midpoints."""

QUICK_TABLE_STEP = (5.0, 2.5)
"""The plant table's spacing (ΔV ft/s, Δα deg) in ``--quick`` (48 trims instead of 171)."""


def _table_accuracy(ctrl, rng) -> dict:
    """The plant table's interpolation error against the exact plant
    (`robustlmi.lpv.formula_table_accuracy`): at the design grid's cell centres and edge
    midpoints (where the interpolated controller was unstable) and at
    `TABLE_ACCURACY_SAMPLES` centres of the table's own cells (where it is largest)."""
    t0 = time.perf_counter()
    from robustlmi.lpv.interpolation import Interpolator

    table = ctrl.table
    own = Interpolator(table.points, table.names).centres()
    pick = rng.choice(own.shape[0], min(TABLE_ACCURACY_SAMPLES, own.shape[0]), replace=False)
    sets = {"cell_centres": ctrl.cell_centres(), "edge_midpoints": ctrl.edge_midpoints(),
            "table_cells": own[np.sort(pick)]}
    out: dict[str, Any] = {}
    for name, pts in sets.items():
        acc = rl.lpv.formula_table_accuracy(table, pts)
        out[name] = {"n": int(pts.shape[0]), "plant_rel_max": acc["plant_rel_max"],
                     "controller_rel_max": acc["controller_rel_max"],
                     "plant_rel_median": float(np.median(acc["plant_rel"])),
                     "controller_rel_median": float(np.median(acc["controller_rel"]))}
    out["seconds"] = time.perf_counter() - t0
    return out


def _frozen_loops_with_basis(ctx, gp, gp0, ctrl, gamma: float, c: ClosedLoopDesign,
                             out: dict) -> None:
    """4. Frozen loops (ρ̇ = 0) at Δ = −1, 0, 1 by independent H∞ norms at the design's grid
    points (``gp``), beside the constant robust controller ``c`` (the closed_loop stage's, on
    the reproduction's grid ``gp0``); the same between the reproduction's grid points."""
    deltas = np.array([-1.0, 0.0, 1.0])
    frozen = list(zip(ctrl.A, ctrl.B, ctrl.C, ctrl.D, strict=True))
    norms = np.array(rl.parallel.map_tasks(
        frozen_norms, [([p.at([d]) for p in gp.plants], frozen) for d in deltas],
        executor=ctx.executor, desc="rate_bounded frozen norms"))
    grid = np.asarray(c.delta_grid)
    const = np.array([np.asarray(c.hinf_norms)[int(np.argmin(np.abs(grid - d)))]
                      for d in deltas])
    out["frozen"] = {"delta": deltas, "norms": norms, "worst": float(norms.max()),
                     "all_below_gamma": bool(np.all(norms <= gamma)),
                     "constant_norms": const, "constant_worst": float(const.max()),
                     "constant_gamma": float(c.gamma)}
    const = rl.lpv.LPVController(gp0.points, np.asarray(c.A), np.asarray(c.B),
                                 np.asarray(c.C), gp0.names)
    interpolated = dataclasses.replace(ctrl, formula=None, table=None)
    out["between"] = between_grid_points(
        {"constant": const, "rate_bounded": ctrl, "rate_bounded_table": ctrl.table,
         "rate_bounded_interpolated": interpolated}, executor=ctx.executor)


def _doublets_with_basis(ctx, gp, ctrl, gamma: float, out: dict) -> None:
    """5. The doublet campaign (the same samples): the controller given the measured ρ̇ (the
    design as meant), and beside it the frozen one (ρ̇ = 0: its rate terms dropped)."""
    cmq, doublet = doublet_campaign(ctx.config)
    frozen_rate = dataclasses.replace(ctrl, rate_A=None)  # the same table, ρ̇ = 0
    t0 = time.perf_counter()
    flight = SimulationSettings(doublet=doublet, scheduling_rate="measured")
    run, run_frozen, run_lti = simulate_controllers(
        [ctrl, frozen_rate, _unscheduled(ctrl)], cmq=cmq, settings=flight,
        progress=ctx.progress, executor=ctx.executor)
    out["simulation"] = doublet_summary(run)
    out["simulation_frozen"] = doublet_summary(run_frozen)
    out["simulation_unscheduled"] = doublet_summary(run_lti)
    out["simulation_seconds"] = time.perf_counter() - t0
    if np.all(run.departed):  # nothing completed: no rates, no rate term to measure
        out["simulation"]["rates"] = None
        out["dropped_rate_term"] = None
    else:
        out["simulation"]["rates"] = doublet_rates(run)
        out["dropped_rate_term"] = dropped_rate_term(ctrl, run)


class _PinnedTable(rl.lpv.FormulaTable):
    """Diagnostic: a plant table that holds one scheduling variable at a fixed value (the
    controller scheduled on the other one only). Not a design: its frozen loops away from
    the pinned value are not what the LMIs were imposed on."""

    def __init__(self, table, axis: int, value: float) -> None:
        super().__init__(table.formula, table.points, table.plant, table.R, table.S,
                         table.dR, table.names)
        object.__setattr__(self, "axis", int(axis))
        object.__setattr__(self, "value", float(value))

    def __reduce__(self):
        base = rl.lpv.FormulaTable(self.formula, self.points, self.plant, self.R, self.S,
                                   self.dR, self.names)
        return (_PinnedTable, (base, self.axis, self.value))

    def data(self, rho):
        r = np.array(np.atleast_2d(rho), dtype=float)
        r[:, self.axis] = self.value
        return super().data(r)


def _scheduling_split(ctx, ctrl) -> dict:
    """Diagnostic doublets (measured ρ̇): the controller scheduled on V only (α held at
    the trim's) and on α only (V held at the trim's), to see which scheduling variable
    costs the tracking."""
    cmq, doublet = doublet_campaign(ctx.config)
    v0, a0 = (float(v) for v in DESIGN_POINT)
    pinned = [dataclasses.replace(ctrl, table=_PinnedTable(ctrl.table, 1, a0)),
              dataclasses.replace(ctrl, table=_PinnedTable(ctrl.table, 0, v0))]
    runs = simulate_controllers(pinned, cmq=cmq, settings=SimulationSettings(
        doublet=doublet, scheduling_rate="measured"), progress=ctx.progress,
        executor=ctx.executor)
    return {"V_only": doublet_summary(runs[0]), "alpha_only": doublet_summary(runs[1])}


def _unscheduled(ctrl):
    """Diagnostic: the controller at the trim point `f16.DESIGN_POINT` (exact, ρ̇ = 0) held at
    every ρ: what the design gives there without scheduling (as the simulation stage's
    "robust, frozen at" line does for the constant design)."""
    A, B, C, D = ctrl.evaluate(np.asarray(DESIGN_POINT, dtype=float), feedthrough=True)
    m = ctrl.points.shape[0]
    return rl.lpv.LPVController(ctrl.points, *(np.repeat(M[None], m, axis=0) for M in (A, B, C)),
                                ctrl.names, D=np.repeat(D[None], m, axis=0))


def stage_status(rb: RateBoundedStage) -> str:
    """The stage's solver statuses in one line (for the report's stage table)."""
    tries = rb.nominal.get("attempts") or [rb.nominal]
    parts = ["nominal: " + " → ".join(t["status"] for t in tries)]
    if rb.has("ellipsoid"):
        parts.append(f"ellipsoid: {rb.ellipsoid['status']}")
    return "; ".join(parts)


def report_entry(rb: RateBoundedStage) -> dict:
    """The stage's data for report.json (the decision vector left out)."""
    return {k: v for k, v in rb.to_json().items() if k != "x"}


__all__ = ["A_HALF", "A_MID", "DESIGN_CHOICE", "FALLBACK_GAP_REL", "GAMMA_LEVELS", "RATE_MARGIN",
           "STARTS", "V_HALF", "V_MID", "DesignChoice", "between_grid_points",
           "continuum_summary", "doublet_rates",
           "dropped_rate_term", "lift_pair", "lyapunov_basis_functions", "rate_bounded_stage",
           "rate_bounds", "report_entry", "rho_dependence", "stage_status", "weak_point_check"]
