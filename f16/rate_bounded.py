"""Constant vs parameter-dependent (rate-bounded) Lyapunov functions on the F-16.

The one place of the F-16's rate-bounded design data (GitHub issue 11, item 5):

* `lyapunov_basis_functions` — the basis {1, V̂, α̂}, ``V̂ = (V − 180)/20``,
  ``α̂ = (α − 35)/10`` (V in ft/s, α in deg: the grid's centre and half-widths), so that
  ``R(ρ) = R_1 + V̂ R_2 + α̂ R_3``;
* `doublet_rates` and `rate_bounds` — the rate bounds from the airframe:
  `RATE_MARGIN` times the largest |V̇| [ft/s²] and |α̇| [deg/s] of the completed
  samples of a nonlinear doublet campaign;
* `dropped_rate_term` — how large ``Σ_i ρ̇_i rate_A_i(ρ)`` is along flown trajectories
  (what flying with ρ̇ = 0 would drop; ``f16.simulate`` feeds the measured ρ̇ by default);
* `rate_bounded_stage` — the reproduction's optional stage ``rate_bounded``
  (``f16-robust reproduce --rate-bounded``): the same steps as the constant design (nominal
  min γ, Algorithm 1 at the same ratio γ_design/γ*, P(13–15), the controller, P(20) with the
  design's own P(ρ) at every grid point and rate vertex, frozen-loop H∞ norms, the doublet
  campaign) with the basis and the bounds.

``benchmarks/bench_rate_bounded.py`` imports the basis and the rate bounds from here.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np

import robustlmi as rl
from robustlmi.errors import InputError

V_MID, V_HALF = 180.0, 20.0
"""Centre and half-width of the grid's airspeed range [ft/s] (V̂ = (V − V_MID)/V_HALF)."""

A_MID, A_HALF = 35.0, 10.0
"""Centre and half-width of the grid's angle-of-attack range [deg] (α̂ = (α − A_MID)/A_HALF)."""

RATE_MARGIN = 2.0
"""The rate bounds are this multiple of the largest |V̇|, |α̇| seen in the doublet campaign."""

FALLBACK_GAP_REL = 1e-3
"""Relative duality gap of the rate-bounded nominal SDP's second attempt, made only when
Clarabel fails with the nominal stage's tolerances (`f16.reproduce.NOMINAL_SOLVER_OPTIONS`).
On the reproduction's plant with the basis {1, V̂, α̂} and radius 10⁴ it stops with
``NumericalError`` (a step of length 0) at a relative gap of 2.8·10⁻⁴ with primal and dual
residuals ≤ 2·10⁻¹⁰ (the vertex SDP's stall, see `f16.reproduce.VERTEX_SOLVER_OPTIONS`);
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


def _scheduling(result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ρ = (V, α deg) and its forward-difference rate at the recorded times, completed samples.

    Returns ``(rho, rate, dt)``: shapes (n_t − 1, N_ok, 2), (n_t − 1, N_ok, 2) and (n_t − 1,).
    """
    ok = ~np.asarray(result.departed, dtype=bool)
    rho = np.stack([result.states[:, ok, 0], np.degrees(result.states[:, ok, 1])], axis=-1)
    dt = np.diff(np.asarray(result.t, dtype=float))
    if dt.size == 0 or not np.all(dt > 0):
        raise InputError("the simulation must record at least two increasing times")
    rate = np.diff(rho, axis=0) / dt[:, None, None]
    return rho[:-1], rate, dt


def doublet_rates(result) -> dict[str, Any]:
    """The largest |V̇| [ft/s²] and |α̇| [deg/s] of the completed samples of a doublet campaign.

    Parameters
    ----------
    result : f16.simulate.SimulationResult
        One controller's campaign (forward differences of the recorded V and α).

    Returns
    -------
    dict
        ``V_dot_max``, ``alpha_dot_max``, ``n_completed`` (samples that did not depart),
        ``n_samples``.

    Raises
    ------
    InputError
        When every sample departed (no completed trajectory to measure).
    """
    n_ok = int(np.sum(~np.asarray(result.departed, dtype=bool)))
    if n_ok == 0:
        raise InputError("every sample of the doublet campaign departed: no rates to measure")
    _, rate, _ = _scheduling(result)
    peak = np.max(np.abs(rate), axis=(0, 1))
    return {"V_dot_max": float(peak[0]), "alpha_dot_max": float(peak[1]),
            "n_completed": n_ok, "n_samples": int(np.size(result.departed))}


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
    rho, rate, _ = _scheduling(result)
    rho, rate = rho.reshape(-1, 2), rate.reshape(-1, 2)
    ratios, terms = [], []
    for i in range(0, rho.shape[0], chunk):
        r, v = rho[i:i + chunk], rate[i:i + chunk]
        A0 = controller.evaluate_batch(r, clip=True)[0]
        A1 = controller.evaluate_batch(r, clip=True, rate=v)[0]
        term = np.linalg.norm(A1 - A0, ord=2, axis=(1, 2))
        terms.append(term)
        ratios.append(term / np.linalg.norm(A0, ord=2, axis=(1, 2)))
    ratio, term = np.concatenate(ratios), np.concatenate(terms)
    peak = np.max(np.abs(rate), axis=0)
    return {"ratio_max": float(ratio.max()), "ratio_p95": float(np.percentile(ratio, 95)),
            "ratio_median": float(np.median(ratio)), "term_max": float(term.max()),
            "V_dot_max": float(peak[0]), "alpha_dot_max": float(peak[1]),
            "n_points": int(ratio.size)}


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
    `f16.interconnection.weighted_lpv_plant`), each controller is interpolated there,
    and the closed loops at the frozen Cmq factors ``deltas`` are measured: the largest real
    part of their poles [1/s] and their H∞ norm (``inf`` when unstable). Where the
    interpolated controller loses the loop, this shows it; the LMIs say nothing there.

    Parameters
    ----------
    controllers : dict of str to LPVController
        On the same grid.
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
    from .interconnection import weighted_lpv_plant
    from .lpv_model import lpv_model

    first = next(iter(controllers.values()))
    centres = first.cell_centres()
    gp = weighted_lpv_plant(lpv_model(points=centres))
    mats = {name: list(zip(*k.evaluate_batch(centres, feedthrough=True), strict=True))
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


# --------------------------------------------------------------------------- the stage
def rate_bounded_stage(ctx, gp, *, nominal: dict, simulation: dict, closed: dict) -> dict:
    """The optional stage ``rate_bounded``: the constant design's steps with {1, V̂, α̂}.

    Parameters
    ----------
    ctx : f16.reproduce.Context
        The run (settings, store, executor).
    gp : robustlmi.lpv.GriddedPlant
        The reproduction's weighted plant (Cmq uncertain).
    nominal : dict
        The stored ``nominal`` stage (γ* of the constant pair).
    simulation : dict
        The stored ``simulation`` stage: its robust controller's doublet rates give the
        rate bounds, its summary is the constant design's line of the comparison.
    closed : dict
        The stored ``closed_loop`` stage (the constant robust controller's frozen norms).

    Returns
    -------
    dict
        Every number of the report's section (see `f16.report`); ``success`` False with
        the failing step's status and message where a solver did not deliver.

    Raises
    ------
    InputError
        When an input stage lacks what this stage needs.
    """
    from .reproduce import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS, _run_ellipsoid

    FALLBACK_SOLVER_OPTIONS = {**NOMINAL_SOLVER_OPTIONS, "tol_gap_rel": FALLBACK_GAP_REL}

    cfg = ctx.config
    robust_sim = (simulation.get("controllers") or {}).get("robust") or {}
    seen = robust_sim.get("rates")
    if not seen:
        raise InputError("the simulation stage holds no doublet rates of the robust controller "
                         "(stage format too old: rerun without --resume)")
    gamma_star = float(nominal["gamma"])
    if not np.isfinite(gamma_star) or gamma_star <= 0:
        raise InputError(f"the nominal stage's γ* must be a number > 0; got {gamma_star!r}")
    if "robust" not in closed:
        raise InputError("the closed_loop stage holds no robust controller")
    bounds = rate_bounds(seen)
    lyap = rl.lpv.lyapunov_basis(lyapunov_basis_functions(), bounds, gp.points, gp.names)
    out: dict[str, Any] = {
        "basis": ["1", f"(V − {V_MID:g})/{V_HALF:g}", f"(α − {A_MID:g})/{A_HALF:g}"],
        "rate_bounds": [list(b) for b in bounds], "rate_margin": RATE_MARGIN,
        "rates_seen": dict(seen), "rates_source": "simulation stage, robust controller",
        "gamma_nominal_constant": gamma_star, "gamma_factor": float(cfg.gamma_factor),
        "success": False,
    }
    # 1. nominal min γ with the basis (the constant stage's radius, margin and tolerances;
    #    the documented looser gap only where Clarabel fails with those)
    attempts = []
    for opts in (NOMINAL_SOLVER_OPTIONS, FALLBACK_SOLVER_OPTIONS):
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
    if nom.gamma is None or not nom.verified:
        out["failed"] = "nominal"
        return out
    gamma = cfg.gamma_factor * float(nom.gamma)
    out["gamma_design"] = gamma
    # 2. Algorithm 1 from the nominal rate-bounded pair, the run's ε, δ, μ, radius
    rob = rl.lpv.robust_hinf_problem(gp, gamma, rl.Uniform(-1.0, 1.0), basis=lyap)
    aff = rob.problem.compile()
    x0 = rob.x0((nom.R, nom.S))
    res = _run_ellipsoid(ctx, aff, x0, gamma, "rate_bounded")
    out["n"] = int(aff.n)
    out["n_blocks"] = len(rob.problem.blocks)
    out["ellipsoid"] = {k: getattr(res, k) for k in (
        "status", "iterations", "updates", "max_updates", "log10_volume_initial",
        "log10_volume_final", "elapsed", "message")}
    out["x"] = np.asarray(res.x)
    # the probability stage's uniform samples (its stream, its first draw)
    samples = aff.uncertainty.sample(cfg.n_mc, cfg.rng("probability"))
    out["p13_15"] = rl.probability_of_feasibility(aff, res.x, None, samples=samples,
                                                  executor=ctx.executor).as_dict()
    if not res.success:
        out["failed"] = "ellipsoid"
        return out
    # 3. the controller (every grid point, every rate vertex) and P(20) with its own P(ρ)
    R, S = rob.unpack(res.x)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ctrl = rl.lpv.synthesize_controller(gp, R, S, gamma, basis=lyap)
    out["controller_warnings"] = len(caught)
    for w in caught:  # passed on: the stage records them like every other warning
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    uniform = rl.Uniform(-1.0, 1.0)
    cl_samples = uniform.sample(cfg.n_mc, cfg.rng("closed_loop")).reshape(cfg.n_mc, -1)
    lmi20 = rl.lpv.lmi20_problem(gp, ctrl, R, S, uniform, gamma, basis=lyap)
    # the controller's own check: (20) at Δ = 0 in every block (its LMIs were solved there)
    at_zero = lmi20.compile().block_max_eigenvalues(np.empty(0), np.zeros((1, gp.n_delta)))
    out["p20_at_zero_max_eigenvalue"] = float(np.max(at_zero))
    out["p20"] = rl.probability_of_feasibility(lmi20, np.empty(0), None, samples=cl_samples,
                                               executor=ctx.executor).as_dict()
    out["p20_blocks"] = len(lmi20.blocks)
    out["pole_max"] = ctrl.pole_magnitude_max()
    # 4. frozen loops (ρ̇ = 0) at Δ = −1, 0, 1 by independent H∞ norms
    from .reproduce import _frozen_norms

    deltas = np.array([-1.0, 0.0, 1.0])
    frozen = list(zip(ctrl.A, ctrl.B, ctrl.C, ctrl.D, strict=True))
    norms = np.array(rl.parallel.map_tasks(
        _frozen_norms, [([p.at([d]) for p in gp.plants], frozen) for d in deltas],
        executor=ctx.executor, desc="rate_bounded frozen norms"))
    c = closed["robust"]
    grid = np.asarray(c["delta_grid"])
    const = np.array([np.asarray(c["hinf_norms"])[int(np.argmin(np.abs(grid - d)))]
                      for d in deltas])
    out["frozen"] = {"delta": deltas, "norms": norms, "worst": float(norms.max()),
                     "all_below_gamma": bool(np.all(norms <= gamma)),
                     "constant_norms": const, "constant_worst": float(const.max()),
                     "constant_gamma": float(c["gamma"])}
    # 4b. the same between the grid points (cell centres), beside the constant robust one
    const = rl.lpv.LPVController(gp.points, np.asarray(c["A"]), np.asarray(c["B"]),
                                 np.asarray(c["C"]), gp.names)
    out["between"] = between_grid_points({"constant": const, "rate_bounded": ctrl},
                                         executor=ctx.executor)
    # 5. the doublet campaign (same samples): the controller given the measured ρ̇ (the
    # design as meant), and beside it the frozen one (ρ̇ = 0: its rate terms dropped)
    from .reproduce import _doublet_campaign, _doublet_summary
    from .simulate import simulate_controllers

    cmq, doublet = _doublet_campaign(cfg)
    frozen_rate = rl.lpv.LPVController(gp.points, ctrl.A, ctrl.B, ctrl.C, gp.names,
                                       gamma=gamma, D=ctrl.D)
    run, run_frozen = simulate_controllers([ctrl, frozen_rate], cmq=cmq, doublet=doublet,
                                           scheduling_rate="measured", progress=ctx.progress,
                                           executor=ctx.executor)
    out["simulation"] = _doublet_summary(run)
    out["simulation_frozen"] = _doublet_summary(run_frozen)
    if np.all(run.departed):  # nothing completed: no rates, no rate term to measure
        out["simulation"]["rates"] = None
        out["dropped_rate_term"] = None
    else:
        out["simulation"]["rates"] = doublet_rates(run)
        out["dropped_rate_term"] = dropped_rate_term(ctrl, run)
    out["n_sim"] = int(cfg.n_sim)
    out["success"] = True
    return out


def stage_status(rb: dict) -> str:
    """The stage's solver statuses in one line (for the report's stage table)."""
    tries = rb["nominal"].get("attempts") or [rb["nominal"]]
    parts = ["nominal: " + " → ".join(t["status"] for t in tries)]
    if "ellipsoid" in rb:
        parts.append(f"ellipsoid: {rb['ellipsoid']['status']}")
    return "; ".join(parts)


def report_entry(rb: dict) -> dict:
    """The stage's data for report.json (the decision vector left out)."""
    return {k: v for k, v in rb.items() if k != "x"}


__all__ = ["A_HALF", "A_MID", "FALLBACK_GAP_REL", "RATE_MARGIN", "V_HALF", "V_MID",
           "between_grid_points", "doublet_rates",
           "dropped_rate_term", "lyapunov_basis_functions", "rate_bounded_stage", "rate_bounds",
           "report_entry", "stage_status"]
