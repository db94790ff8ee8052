"""The paper's section IV end to end: ``f16-robust reproduce``.

`reproduce` runs the stages below in this order. A stored stage is written atomically to
``<out>/stages/<name>.npz``; with ``resume=True`` it is reused when it was made with the same
`ReproduceConfig` and `STAGE_FORMAT`, and the stage lines and the report say so.

1. ``model`` (not stored: recomputed on every run) — trim the 10 grid points, linearise, build
   the weighted model-following plant (order 10, only A uncertain, through Cmq).
2. ``nominal`` — minimum γ* of LMIs (13)-(15) at Δ = 0 with Clarabel, radius 10⁴ (and
   without the radius, for context: ``gamma_nominal_no_radius``).
3. ``ellipsoid`` — Algorithm 1 at the design γ (default 60/48.47·γ*) from the nominal (R, S):
   ball of radius 30, ε = 0.9, δ = 0.1, μ = 52.832, uniform Cmq; if it stops with no
   solution, a bisection upward for the smallest γ at which it succeeds (every step kept).
   Each run checkpoints itself every few seconds in ``<out>/stages``: an interrupted run
   resumes from its checkpoint with ``resume=True`` and ends as an uninterrupted one.
4. ``ellipsoid_normal`` — the same at the γ of stage 3 with truncated-normal Cmq (the paper's
   "normal case").
5. ``vertex_baseline`` — the deterministic alternative: the vertex SDP's minimum γ, and its
   feasibility at the γ of stage 3.
6. ``probability`` — Monte Carlo probability of (13)-(15) for the nominal, robust and vertex
   solutions on common samples (10,000; uniform and normal).
7. ``closed_loop`` — controllers (16)-(18) of every design, the probability of (20) and the
   frozen-Δ closed-loop H∞ norms.
8. ``p20`` — why P(20) of the ellipsoid's answer is low, and what raises it
   (`f16.paper.p20.closed_loop_lmi_investigation`).
9. ``simulation`` — nonlinear doublet campaign for every controller, in one batch; draws
   Figure 2.
10. ``figures`` (not stored) — Figure 1 and the ellipsoid history.
11. ``rate_bounded`` (only with ``rate_bounded=True``, ``--rate-bounded``) — the constant
    design against a parameter-dependent Lyapunov pair {1, V̂, α̂} with rate bounds from the
    simulation stage's flights (`f16.paper.rate_bounded.rate_bounded_stage`).

Then ``report.json`` (strict JSON: null where a number does not exist, never NaN) and
``report.md`` (`f16.paper.report.render_markdown`). Every stage builds what it needs from
explicit arguments (γ included: `RobustProblems` holds one problem per γ, never
changed). Warnings raised inside a stage are recorded, counted per stage and listed in the
report, not printed. No figure goes through pyplot, so no backend is selected here.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

import robustlmi as rl

from ..control.settings import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS, VERTEX_SOLVER_OPTIONS
from ..driver import Context, run_command
from .config import P20_QUICK, PAPER, STAGE_FORMAT, ReproduceConfig
from .p20 import closed_loop_lmi_investigation
from .rate_bounded import rate_bounded_stage, report_entry, stage_status
from .records import (
    ClosedLoopStage,
    EllipsoidStage,
    NominalStage,
    P20Stage,
    ProbabilityStage,
    RateBoundedStage,
    SimulationStage,
    VertexStage,
)
from .report import compose_notes, render_markdown
from .stages import (
    RobustProblems,
    closed_loop_stage,
    ellipsoid_record,
    ellipsoid_stage,
    figures_stage,
    model_stage,
    nominal_stage,
    probability_stage,
    run_ellipsoid,
    simulation_stage,
    vertex_stage,
)

DEFAULT_OUT = "out"
"""The output folder of ``reproduce`` (and of ``f16-robust reproduce``) when none is given."""


def reproduce(config: ReproduceConfig | None = None, *, out=DEFAULT_OUT, resume: bool = False,
              progress: bool = True, verbose: bool = True, workers: int | None = None,
              scheduler: str | None = None) -> dict:
    """Run the whole pipeline and write ``report.md``, ``report.json`` and ``figures/``.

    Parameters
    ----------
    config : ReproduceConfig, optional
        Settings (default: the paper's).
    out : path
        Output directory (created if needed; default ``out``, the study's is ``out_study``).
    resume : bool
        Reuse the stages stored by an earlier (interrupted) run with the same config; the
        stage lines and the report name the reused stages.
    progress : bool
        Show progress bars (the ellipsoid's, closed_loop's and the simulations').
    verbose : bool
        Print the stage lines on stderr: "stage X ...", "stage X: done in Y s", "stage X:
        reused from ...", a damaged stage file set aside, and after ``resume`` which stages
        were reused. The two switches are independent: the CLI's ``--no-progress`` passes
        ``progress=False`` (the stage lines stay), ``--quiet`` passes both False.
    workers : int, optional
        Run the parallel loops on this many local processes (``--workers``).
    scheduler : str, optional
        Run them on the Dask scheduler at this address, ``tcp://host:port``
        (``--scheduler``). With neither, everything runs in this process. The report's
        numbers are the same whatever runs them; ``report["executor"]`` says what did.

    Returns
    -------
    dict
        The content of ``report.json``.
    """
    return run_command(config or ReproduceConfig(), run_stages, render_markdown, STAGE_FORMAT,
                       command="reproduce", out=out, resume=resume, progress=progress,
                       verbose=verbose, workers=workers, scheduler=scheduler,
                       warmers=WARMERS)


WARMERS: dict[str, tuple[str, ...]] = {
    "ellipsoid": ("robustlmi.precompile:ellipsoid",),
    "closed_loop": ("robustlmi.precompile:definiteness",),
    "simulation": ("robustlmi.precompile:interpolation", "f16.sim.precompile:simulation"),
}
"""Per stage, the `robustlmi.precompile` warmers of the numba kernels it is the first to
call, in run order: a serial first run after install compiles them in a background process
while the stages before run (`f16.driver.run_command`)."""


def run_stages(ctx: Context) -> dict:
    """Run every stage (reusing stored ones) and return the report dictionary."""
    cfg = ctx.config
    gp, model_info = ctx.run("model", model_stage)
    nominal = ctx.cached("nominal", lambda: nominal_stage(gp, cfg), NominalStage)
    gamma_star = nominal.gamma
    gamma_design = cfg.gamma_factor * gamma_star
    problems = RobustProblems(gp)
    x_nominal = problems.at(gamma_design).x0((nominal.R, nominal.S))
    ell = ctx.cached("ellipsoid",
                     lambda: ellipsoid_stage(ctx, problems, x_nominal, gamma_design),
                     EllipsoidStage)
    gamma_used = float(ell.gamma)
    robust = ell.run
    normal = rl.TruncatedNormal(0.0, cfg.normal_std, -1.0, 1.0)
    ell_n = ctx.cached("ellipsoid_normal", lambda: ellipsoid_record(run_ellipsoid(
        ctx, problems.affine(gamma_used, normal), x_nominal, gamma_used, "ellipsoid_normal"),
        gamma_used, []), EllipsoidStage)
    robust_normal = ell_n.run
    vertex = ctx.cached("vertex_baseline", lambda: vertex_stage(gp, problems, gamma_used, cfg),
                        VertexStage)
    x_vertex = vertex.x if vertex.has("x") else None
    points = {"nominal": x_nominal, "robust": robust.x, "robust_normal": robust_normal.x}
    if x_vertex is not None:
        points["vertex"] = x_vertex
    prob = ctx.cached("probability", lambda: probability_stage(
        ctx, problems.affine(gamma_used), problems.affine(gamma_used, normal), points),
        ProbabilityStage)
    rob = problems.at(gamma_used)
    designs = {"nominal": (nominal.R, nominal.S, gamma_used),
               "robust": (*rob.unpack(robust.x), gamma_used)}
    if x_vertex is not None:
        designs["vertex"] = (*rob.unpack(x_vertex), gamma_used)
    closed = ctx.cached("closed_loop", lambda: closed_loop_stage(ctx, gp, designs),
                        ClosedLoopStage)
    p20 = ctx.cached("p20", lambda: P20Stage.from_json(closed_loop_lmi_investigation(
        gp, gamma=gamma_used, x_nominal=x_nominal, x_ellipsoid=robust.x,
        x_vertex=x_vertex, config=cfg, ellipsoid_summary=ell.result,
        problem=rob, progress=ctx.progress, settings=P20_QUICK if cfg.quick else None)),
        P20Stage)
    simulation = ctx.cached("simulation", lambda: simulation_stage(ctx, gp, closed),
                            SimulationStage)
    figures = ctx.run("figures", lambda: figures_stage(ctx, robust))
    figures["figure2_doublet"] = simulation.figure
    rb = None
    if cfg.rate_bounded:
        rb = ctx.cached("rate_bounded", lambda: rate_bounded_stage(
            ctx, gp, nominal=nominal, simulation=simulation, closed=closed,
            robust_pair=designs["robust"][:2]), RateBoundedStage)
    report = _report(cfg, model_info, figures, gamma_design, designs, nominal=nominal, ell=ell,
                     ell_n=ell_n, vertex=vertex, prob=prob, closed=closed, p20=p20,
                     simulation=simulation)
    statuses = {}
    if rb is not None:
        report["rate_bounded"] = report_entry(rb)
        statuses["rate_bounded"] = stage_status(rb)
    report["stages"] = _stage_records(ctx, statuses | {
        "nominal": nominal.status,
        "ellipsoid": robust.status,
        "ellipsoid_normal": robust_normal.status,
        "vertex_baseline": f"min γ: {vertex.gamma_min_status}; "
                           f"at γ = {gamma_used:.4f}: {vertex.status}",
    })
    report["notes"] = compose_notes(report)
    return report


def _report(cfg: ReproduceConfig, model_info: dict, figures: dict, gamma_design: float,
            designs: dict, *, nominal: NominalStage, ell: EllipsoidStage, ell_n: EllipsoidStage,
            vertex: VertexStage, prob: ProbabilityStage, closed: ClosedLoopStage,
            p20: P20Stage, simulation: SimulationStage) -> dict:
    """The report's entries from the stage records (report.json before the stage table)."""
    robust, robust_normal = ell.run, ell_n.run
    return {
        "figures": figures,
        "figure_panels": {"figure2_doublet": simulation.figure_panels},
        "paper": PAPER, "config": asdict(cfg), "seed": cfg.seed,
        "model": model_info,
        "feasible_set": {"radius": cfg.nominal_radius, "coordinates": "plant",
                         "margin": NOMINAL_MARGIN,
                         "ellipsoid_ball": {"centre": "the nominal optimum",
                                            "radius": cfg.radius}},
        "gamma_nominal": nominal.gamma, "gamma_nominal_no_radius": nominal.gamma_no_radius,
        "gamma_design": gamma_design, "gamma_used": float(ell.gamma),
        "nominal": nominal.summary(),
        "n": int(robust.x.size),
        "ellipsoid": {k: getattr(robust, k) for k in (
            "status", "iterations", "updates", "max_updates", "log10_volume_initial",
            "log10_volume_final", "kappa", "seed", "elapsed", "message")},
        "bisection": ell.bisection,
        "ellipsoid_normal": {k: getattr(robust_normal, k) for k in (
            "status", "iterations", "updates", "log10_volume_final", "elapsed")},
        "probability": prob.to_json() | {"closed_loop": closed.designs["robust"].probability},
        "p20": p20.to_json(),
        "vertex_baseline": vertex.report_entry(),
        "simulation": simulation.report_entry(),
        "controllers": _controller_entries(closed, designs),
        "conditioning": {"nominal_margin": NOMINAL_MARGIN,
                         "nominal_solver_options": NOMINAL_SOLVER_OPTIONS,
                         "vertex_solver_options": VERTEX_SOLVER_OPTIONS},
    }


def _controller_entries(closed: ClosedLoopStage, designs: dict) -> dict:
    """The report's line per controller: its closed-loop numbers and σ_min(I − RS)."""
    return {name: {k: getattr(c, k) for k in ("gamma", "pole_max", "probability",
                                              "worst_hinf_norm", "fraction_below_gamma")}
            | {"coupling_sigma_min": _coupling_sigma_min(*designs[name][:2]),
               "n_delta_grid": len(c.delta_grid)}
            for name, c in closed.designs.items()}


def _coupling_sigma_min(R, S) -> float:
    """Smallest singular value of I − RS (the controller formulas divide by it)."""
    R, S = np.asarray(R), np.asarray(S)
    return float(np.linalg.svd(np.eye(R.shape[0]) - R @ S, compute_uv=False)[-1])


def _stage_records(ctx: Context, statuses: dict[str, str]) -> dict[str, dict]:
    """Per stage, in run order: seconds (with the one-off JIT compile inside them, and the
    wait for the background compile), stored / reused, solver status, warnings."""
    return {name: {"seconds": seconds, "compile_seconds": ctx.compile_seconds.get(name, 0.0),
                   "compile_wait_seconds": ctx.compile_wait.get(name, 0.0),
                   "stored": name in ctx.stored,
                   "reused": name in ctx.reused, "status": statuses.get(name),
                   "warnings": ctx.warnings.get(name, [])}
            for name, seconds in ctx.timings.items()}
