"""The stages of the paper's pipeline (`f16.paper.pipeline` runs them in order).

Every stage builds what it needs from explicit arguments (γ included: `RobustProblems`
holds one problem per γ, never changed) and returns a plain record; the rate-bounded stage
(`f16.paper.rate_bounded`) reuses `run_ellipsoid`, `frozen_norms`,
`doublet_campaign` and `doublet_summary`.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from typing import Any

import numpy as np

import robustlmi as rl
from robustlmi import status as st
from robustlmi.errors import SolverError
from robustlmi.lpv import GriddedPlant
from robustlmi.plotting import plot_ellipsoid_history

from ..aircraft.engine import power_rate, tgear
from ..aircraft.lpv_model import DESIGN_POINT, THROTTLE_DRY, lpv_model
from ..aircraft.trim import TrimError, trim
from ..control.command import Doublet
from ..control.interconnection import weighted_lpv_plant
from ..control.settings import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS, VERTEX_SOLVER_OPTIONS
from ..driver import Context, save_figure
from ..sim.metrics import REPORT_BAND, doublet_metrics, doublet_rates, summarize
from ..sim.plots import plot_doublet_responses
from ..sim.simulate import SimulationSettings, simulate_controllers
from .config import ReproduceConfig
from .plots import plot_frequency_responses
from .records import (
    ClosedLoopDesign,
    ClosedLoopStage,
    EllipsoidStage,
    NominalStage,
    ProbabilityStage,
    SimulationStage,
    VertexStage,
)


class RobustProblems:
    """The fixed-γ robust problems (13)-(15) of one plant with uniform Δ, one per γ.

    Each problem is built for its γ on first use and never changed afterwards (no γ
    parameter is set and undone between stages); the stages that work at the same γ share
    its compiled data.

    Parameters
    ----------
    plants : robustlmi.lpv.GriddedPlant
        The uncertain gridded plant.
    """

    def __init__(self, plants) -> None:
        self.plants = plants
        self._built: dict[float, rl.lpv.RobustHinfProblem] = {}

    def at(self, gamma: float) -> rl.lpv.RobustHinfProblem:
        """The problem at level ``gamma`` (uniform Δ on [−1, 1])."""
        gamma = float(gamma)
        if gamma not in self._built:
            self._built[gamma] = rl.lpv.robust_hinf_problem(self.plants, gamma,
                                                             rl.Uniform(-1.0, 1.0))
        return self._built[gamma]

    def affine(self, gamma: float, distribution: rl.Distribution | None = None) -> rl.AffineLMI:
        """The compiled problem at ``gamma``, with Δ drawn from ``distribution`` if given."""
        rob = self.at(gamma)
        aff = rob.problem.compile()
        return aff if distribution is None else aff.with_uncertainty({rob.delta: distribution})


def model_stage() -> tuple:
    """The weighted generalized plant of the LPV model, and the model facts the report states."""
    model = lpv_model()
    gp = weighted_lpv_plant(model)
    return gp, _model_summary(model, gp)


def _model_summary(model, gp) -> dict:
    """The model facts the report states: the trims, the Cmq entries of A, the engine."""
    rows = []
    for (V, a), op, lin in zip(model.points, model.trims, model.linearizations, strict=True):
        rows.append({"V": float(V), "alpha_deg": float(a), "h": op.h,
                     "gamma_deg": float(np.degrees(op.gamma)), "throttle": op.throttle,
                     "elevator": op.elevator, "residual": op.residual,
                     "a33_cmq_percent": lin.a33_cmq_percent})
    d_a = model.A(np.ones(1)) - model.A(np.zeros(1))  # Cmq's part of A_f at every point
    return {
        "xcg": model.xcg, "aero_model": model.model, "points": rows,
        "throttle_dry": THROTTLE_DRY,
        "cmq_entries_of_A": [[int(i) + 1, int(j) + 1]
                             for i, j in np.argwhere(np.any(d_a != 0, axis=0))],
        "uncertain_plant_matrices": sorted(set().union(*(p.uncertain_matrices
                                                          for p in gp.plants))),
        "engine": _engine_gains((max(op.throttle for op in model.trims), 1.0)),
        "lower_alpha": _lower_alpha_trim(model),
    }


def _engine_gains(throttles) -> list[dict]:
    """Linearised engine at the equilibrium power of each throttle (central differences of
    `f16.aircraft.engine.power_rate`): throttle → power-rate gain [percent/s per unit throttle]
    and power-lag rate [1/s]."""
    h = 1e-6
    out = []
    for thr in throttles:
        p = float(tgear(thr))
        gain = (power_rate(p, tgear(thr + h)) - power_rate(p, tgear(thr - h))) / (2 * h)
        lag = -(power_rate(p + h, tgear(thr)) - power_rate(p - h, tgear(thr))) / (2 * h)
        out.append({"throttle": float(thr), "power": p, "gain": float(gain),
                    "lag_rate": float(lag)})
    return out


def _lower_alpha_trim(model) -> dict:
    """Whether level flight 5° below the grid's lowest α trims (h ≥ 0) at its highest V."""
    V = float(np.max(model.points[:, 0]))
    alpha = float(np.min(model.points[:, 1])) - 5.0
    try:
        op = trim(V, np.radians(alpha), xcg=model.xcg, model=model.model)
    except TrimError:
        return {"V": V, "alpha_deg": alpha, "trims": False, "h": None}
    return {"V": V, "alpha_deg": alpha, "trims": True, "h": op.h}


def nominal_stage(gp, cfg: ReproduceConfig) -> NominalStage:
    """Minimum γ* of (13)-(15) at Δ = 0 (Clarabel), its (R, S) and the controller's check;
    γ* of the same SDP without the radius, for context (the radius binds: see
    ``docs/reproduction.md``)."""
    res = rl.lpv.nominal_hinf(gp, radius=cfg.nominal_radius, margin=NOMINAL_MARGIN,
                              solver_options=NOMINAL_SOLVER_OPTIONS)
    if res.gamma is None:
        raise SolverError(f"the nominal H∞ SDP failed: {res.status}: {res.message}")
    check = rl.lpv.verify_controller(gp, rl.lpv.synthesize_controller(gp, res.R, res.S, res.gamma))
    free = (rl.lpv.nominal_hinf(gp, radius=None, margin=NOMINAL_MARGIN,
                                solver_options=NOMINAL_SOLVER_OPTIONS)
            if cfg.nominal_radius is not None else res)
    return NominalStage(**{
        "gamma": float(res.gamma), "R": res.R, "S": res.S, "status": res.status,
        "success": bool(res.success), "verified": check.verified, "message": res.message,
        "controller_pole_max": check.pole_max, "closed_loop_norms": check.norms,
        "norm": _radius_norm(res),
        "gamma_no_radius": None if free.gamma is None else float(free.gamma),
        "status_no_radius": free.status, "norm_no_radius": _radius_norm(free),
    })


def run_ellipsoid(ctx: Context, problem: rl.AffineLMI, x0, gamma: float,
                   stage: str) -> rl.EllipsoidResult:
    """Algorithm 1 with the run's settings on ``problem`` (built at ``gamma``)."""
    cfg = ctx.config
    # The run checkpoints itself in the stage folder: an interrupted run resumes where it
    # stopped (with --resume) and ends with the result an uninterrupted run gives.
    checkpoint = ctx.store.dir / f"{stage}-{gamma:.12g}.ckpt.npz"
    if not ctx.store.resume:
        checkpoint.unlink(missing_ok=True)
    res = rl.ellipsoid(problem, x0, cfg.radius, eps=cfg.eps, delta=cfg.delta, mu=cfg.mu,
                       rng=cfg.rng(f"{stage}:{gamma:.12g}"), max_iter=cfg.max_iter,
                       progress=ctx.progress, checkpoint=checkpoint)
    if res.status == st.STOPPED:  # Ctrl-C inside the run: the checkpoint keeps its state
        raise KeyboardInterrupt(res.message)
    return res


def ellipsoid_record(res: rl.EllipsoidResult, gamma: float, bisection: list[dict]
                     ) -> EllipsoidStage:
    """A stored ellipsoid stage: the γ it ran at, the upward search, and the result's fields
    (`robustlmi.EllipsoidResult` is rebuilt from them with ``EllipsoidResult(**...)``)."""
    return EllipsoidStage(gamma=float(gamma), bisection=bisection, result=asdict(res))


def ellipsoid_stage(ctx: Context, problems: RobustProblems, x0, gamma_design: float
                    ) -> EllipsoidStage:
    """Algorithm 1 at the design γ; if it finds no solution, bisect upward (every step kept).

    Returns
    -------
    dict
        ``gamma`` (the level of the returned run), ``bisection`` (the steps, empty when the
        design γ succeeded) and ``result`` (the run's `robustlmi.EllipsoidResult`
        fields); the run at the design γ when the search found no level either.
    """
    found: dict[float, rl.EllipsoidResult] = {}

    def run(gamma: float) -> rl.EllipsoidResult:
        if gamma not in found:
            found[gamma] = run_ellipsoid(ctx, problems.affine(gamma), x0, gamma, "ellipsoid")
        return found[gamma]

    if run(gamma_design).success:
        return ellipsoid_record(found[gamma_design], gamma_design, [])
    search = rl.bisect(run, gamma_design, 2.0 * gamma_design, rtol=0.01, max_steps=12)
    steps = [asdict(s) for s in search.steps]
    gamma = gamma_design if search.value is None else search.value
    return ellipsoid_record(found[gamma], gamma, steps)


def vertex_stage(gp, problems: RobustProblems, gamma: float, cfg: ReproduceConfig
                 ) -> VertexStage:
    """Deterministic robust design: every grid point at both Cmq vertices (exact here)."""
    t0 = time.perf_counter()
    corners = [p.at([s]) for p in gp.plants for s in (-1.0, 1.0)]
    vp = GriddedPlant(np.repeat(gp.points, 2, axis=0), corners, gp.names)
    vmin = rl.lpv.nominal_hinf(vp, radius=cfg.nominal_radius, margin=NOMINAL_MARGIN,
                               solver_options=VERTEX_SOLVER_OPTIONS)
    t1 = time.perf_counter()
    feas = problems.at(gamma).problem.solve_vertices(margin=NOMINAL_MARGIN,
                                                     radius=cfg.nominal_radius)
    t2 = time.perf_counter()
    out = {
        "gamma_min": None if vmin.gamma is None else float(vmin.gamma),
        "gamma_min_status": vmin.status, "gamma_min_verified": vmin.verified,
        "gamma_min_seconds": t1 - t0, "gamma_min_norm": _radius_norm(vmin),
        "gamma": float(gamma), "status": feas.status, "success": bool(feas.success),
        "seconds": t2 - t1, "n_blocks": feas.n_blocks,
    }
    if feas.success:
        out["x"] = feas.x
    return VertexStage(**out)


def _radius_norm(res) -> float | None:
    """‖(svec R, svec S, γ)‖₂ of a nominal-type solution: the quantity the radius bounds."""
    if res.gamma is None:
        return None
    return float(np.linalg.norm(np.concatenate([rl.svec(res.R), rl.svec(res.S), [res.gamma]])))


def probability_stage(ctx: Context, aff: rl.AffineLMI, aff_normal: rl.AffineLMI,
                       x: dict[str, np.ndarray]) -> dict:
    """P(13–15) of the nominal, robust (uniform and normal designs) and vertex solutions ``x``
    on common samples: uniform Δ from ``aff``'s distribution, normal Δ from ``aff_normal``'s."""
    cfg = ctx.config
    rng = cfg.rng("probability")
    common_u = aff.uncertainty.sample(cfg.n_mc, rng)
    common_n = aff_normal.uncertainty.sample(cfg.n_mc, rng)

    def mc(point, samples) -> dict:
        return rl.probability_of_feasibility(aff, point, None, samples=samples,
                                             executor=ctx.executor).as_dict()

    extra = {"vertex": mc(x["vertex"], common_u)} if "vertex" in x else {}
    return ProbabilityStage(**extra, **{
        "nominal": mc(x["nominal"], common_u),
        "robust": mc(x["robust"], common_u),
        "robust_normal": mc(x["robust_normal"], common_n),
        "robust_uniform_design_normal_test": mc(x["robust"], common_n),
        "robust_normal_design_uniform_test": mc(x["robust_normal"], common_u),
        "nominal_normal": mc(x["nominal"], common_n),
    })


def closed_loop_stage(ctx: Context, gp, designs: dict[str, tuple]) -> ClosedLoopStage:
    """Controllers (16)-(18) per design, the probability of (20), and frozen-Δ H∞ norms.

    (20) is tested with the one Lyapunov matrix P built from (R, S); it is sufficient, not
    necessary, for ‖T_ed‖∞ < γ.  The H∞ norm of each closed loop on a grid of frozen Δ
    (computed independently by `robustlmi.lpv.hinf_norm`) shows what the
    controllers actually achieve.  The bar counts, per controller, its synthesis with the
    probability of (20) and one step per frozen Δ (the closed loops at every grid point).
    """
    cfg = ctx.config
    uniform = rl.Uniform(-1.0, 1.0)
    samples = uniform.sample(cfg.n_mc, cfg.rng("closed_loop")).reshape(cfg.n_mc, -1)
    grid = np.linspace(-1.0, 1.0, 7 if cfg.quick else 21)
    out = {}
    with rl.progress.bar(len(designs) * (1 + grid.size), "closed_loop", "step",
                         disable=not ctx.progress) as bar:
        for name, (R, S, gamma) in designs.items():
            bar.set_postfix_str(name)
            ctrl = rl.lpv.synthesize_controller(gp, R, S, gamma)
            prob = rl.lpv.closed_loop_lmi_probability(gp, ctrl, R, S, uniform, len(samples),
                                            samples=samples, gamma=gamma,
                                            executor=ctx.executor)
            bar.update()
            frozen = list(zip(ctrl.A, ctrl.B, ctrl.C, ctrl.D, strict=True))
            norms = np.array(rl.parallel.map_tasks(
                frozen_norms, [([p.at([d]) for p in gp.plants], frozen) for d in grid],
                executor=ctx.executor, desc=f"closed_loop {name}"))
            bar.update(grid.size)
            out[name] = ClosedLoopDesign(**{
                "gamma": gamma,
                "pole_max": ctrl.pole_magnitude_max(),
                "probability": prob.as_dict(),
                "delta_grid": grid,
                "hinf_norms": norms,
                "worst_hinf_norm": float(np.max(norms)),
                "fraction_below_gamma": float(np.mean(np.all(norms < gamma, axis=1))),
                "A": ctrl.A, "B": ctrl.B, "C": ctrl.C,
            })
    return ClosedLoopStage(out)


def frozen_norms(plants, controllers) -> list[float]:
    """H∞ norms of the closed loops of ``plants[j]`` with ``controllers[j]`` = (A, B, C, D) of
    the controller at grid point j (one frozen Δ; plain arrays, so the task pickles)."""
    norms = []
    for plant, k in zip(plants, controllers, strict=True):
        cl = rl.lpv.closed_loop_matrices(plant, *k)
        norms.append(float(rl.lpv.hinf_norm(cl.A, cl.B, cl.C, cl.D)))
    return norms


def simulation_stage(ctx: Context, gp, closed: ClosedLoopStage) -> SimulationStage:
    """Nonlinear doublet campaign: every controller on the same Cmq samples; Figure 2."""
    from matplotlib.figure import Figure

    cfg = ctx.config
    cmq, doublet = doublet_campaign(cfg)
    j = int(np.flatnonzero(np.all(gp.points == DESIGN_POINT, axis=1))[0])
    controllers = {}
    for name, c in closed.designs.items():
        controllers[name] = rl.lpv.LPVController(gp.points, c.A, c.B, c.C, gp.names,
                                                 gamma=c.gamma)
    # Diagnostic: the robust controller frozen at the design point (no scheduling) separates
    # what the design achieves from what interpolating its gains across the grid does.
    frozen_name = f"robust, frozen at ({DESIGN_POINT[0]:g}, {DESIGN_POINT[1]:g}°)"
    c = closed.designs["robust"]
    frozen = [np.repeat(m[j : j + 1], gp.n_points, axis=0) for m in (c.A, c.B, c.C)]
    controllers[frozen_name] = rl.lpv.LPVController(gp.points, *frozen, gp.names,
                                                    gamma=c.gamma)
    # One batch: the plant is integrated once per stage for every controller; each
    # controller's result equals a run of its own.
    runs = simulate_controllers(list(controllers.values()), cmq=cmq,
                                settings=SimulationSettings(doublet=doublet),
                                progress=ctx.progress, executor=ctx.executor)
    results = dict(zip(controllers, runs, strict=True))
    summaries = {name: doublet_summary(res) for name, res in results.items()}
    if not results["robust"].departed.all():
        summaries["robust"]["rates"] = doublet_rates(results["robust"])
    fig_dir = ctx.out / "figures"
    fig_dir.mkdir(exist_ok=True)
    names = list(results)
    rows = math.ceil(len(names) / 2)
    fig = Figure(figsize=(12, 4.2 * rows), layout="constrained")
    axes = fig.subplots(rows, 2, sharey=True, squeeze=False).ravel()
    for unused in axes[len(names):]:
        fig.delaxes(unused)
    plot_doublet_responses([results[n] for n in names], ax=axes[: len(names)],
                           titles=[f"({'abcdefgh'[i]}) {n}" for i, n in enumerate(names)])
    save_figure(fig, fig_dir / "figure2.png")
    return SimulationStage(
        controllers=summaries,
        frozen_controller=frozen_name,
        design_point=list(DESIGN_POINT),
        figure="figures/figure2.png",
        figure_panels=[a.get_title() for a in fig.axes],
        doublet=asdict(doublet),
        n_samples=int(cfg.n_sim),
    )


def doublet_campaign(cfg: ReproduceConfig) -> tuple[np.ndarray, Any]:
    """The doublet campaign's Cmq samples and doublet (every controller flies these)."""
    cmq = rl.Uniform(-1.0, 1.0).sample(cfg.n_sim, cfg.rng("simulation"))
    doublet = Doublet(duration=cfg.sim_duration, start=1.0,
                      width=min(5.0, (cfg.sim_duration - 2.0) / 2))
    return cmq, doublet


def doublet_summary(res) -> dict:
    """One controller's doublet metrics (`f16.sim.metrics.summarize`), hull exits, pole."""
    return asdict(summarize(doublet_metrics(res, band=REPORT_BAND))) | {
        "n_clipped": int(np.any(res.clipped, axis=0).sum()),
        "controller_pole_max": res.controller_pole_max,
    }


def figures_stage(ctx: Context, robust: rl.EllipsoidResult) -> dict[str, str]:
    """Figure 1 and the ellipsoid history, as PNG files in ``<out>/figures``."""
    from matplotlib.figure import Figure



    fig_dir = ctx.out / "figures"
    fig_dir.mkdir(exist_ok=True)
    fig = Figure(figsize=(12, 6), layout="constrained")
    plot_frequency_responses(fig.subplots(2, 3, sharex=True, squeeze=False), n_samples=100,
                             rng=ctx.config.rng("figure1"))
    save_figure(fig, fig_dir / "figure1.png")
    fig = Figure(figsize=(7, 3.2), layout="constrained")
    plot_ellipsoid_history(robust, ax=fig.subplots())
    save_figure(fig, fig_dir / "ellipsoid.png")
    return {"figure1_frequency_responses": "figures/figure1.png",
            "ellipsoid_history": "figures/ellipsoid.png"}
