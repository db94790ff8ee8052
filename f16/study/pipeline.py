"""Many uncertain coefficients at once: ``f16-robust study``.

For every p of `StudyConfig.p_values` the first p names of the study's coefficients
(`f16.UNCERTAIN_COEFFICIENTS`'s order: the eight affine ones, then ``Iyy`` and ``mass``,
which enter non-affinely) are uncertain together, each δ_k uniform on [−1, 1] (Δ_k = b_k δ_k).
Each method's minimum γ of (13)-(15) is found (`f16.study.methods`) on ONE feasible set
for every method (balanced coordinates, margin τ, ‖(svec R̃, svec S̃, γ)‖ ≤ r; ``report.json``'s
``feasible_set``), and every design is tested on ONE common Monte Carlo sample of Δ per p
(Clopper–Pearson 95 % interval) with the same margin and norm bound.

Stages (stored and resumable exactly like ``reproduce``, through the run driver:
`f16.driver.Context`, `f16.driver.store.StageStore`; typed records of `f16.study.records`):

1. ``model`` (not stored) — trim and linearise the 10 grid points with every coefficient.
2. ``nominal`` — the state scaling, γ* and (R, S) at Δ = 0 on the feasible set, and γ*
   without the radius (for context).
3. ``p<p>`` for every p — state and compile (13)-(15) with γ a variable
   (`f16.study.lmi.StudyProblem`), the subgradient method's inner ball, every
   (method, ε) as one task on the executor, then the Monte Carlo probabilities.
   ``p20_<p>`` after each — the paper's second check, P(20), of every design of that p and
   its controller's largest pole (`f16.study.closed_loop_lmi`).
4. ``doublet`` — the nonlinear doublet campaign of the worst-case and the ε = 0.99 designs
   (`f16.study.doublet`).
5. ``figures`` (not stored) — γ vs p, cost vs p, γ vs ε (and the doublet responses).

Rows.  ``method`` names the algorithm, ``eps`` its probability level ε (None for the
deterministic designs): ``vertex`` (2^p vertices), ``grid`` (k^p points), ``matrix_cube``
(Ben-Tal & Nemirovski's polynomial relaxation), ``scenario`` (Campi–Garatti's N for the
violation level 1 − ε, by constraint generation, with its support and a-posteriori risk
bound), ``scenario_small`` (N samples, no guarantee), ``ellipsoid``
(Algorithm 1 with the cuts of ``StudyConfig.cut``, deep by default) and ``gradient``
(Calafiore–Polyak) by bisection over γ, ``sequential`` (scenario SDPs of growing size), and
``nominal`` (the Δ = 0 design, for reference). A design that would exceed the study's SDP
budget is a ``not_run`` row with its predicted LMI blocks, memory and time.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

import robustlmi as rl
from robustlmi.errors import InputError

from ..aircraft.lpv_model import DESIGN_POINTS, lpv_model
from ..aircraft.uncertainty import UNCERTAIN_COEFFICIENTS, check_names
from ..driver import Context, run_command, save_figure
from . import methods as sm
from .closed_loop_lmi import add_closed_loop_lmi, closed_loop_lmi_stage, label_of
from .doublet import doublet_stage
from .lmi import FEASIBLE_SET_COORDINATES, StudyProblem, nominal_plant, study_plant
from .methods import DETERMINISTIC, PER_EPS, RANDOMIZED
from .plots import plot_cost_vs_p, plot_gamma_vs_eps, plot_gamma_vs_p
from .records import ClosedLoopLMIStage, DoubletStage, PStage, StudyNominalStage
from .report import findings, render_markdown

STAGE_FORMAT = 3
"""Bumped whenever a stage's stored content changes, so --resume never mixes formats."""

@dataclass(frozen=True)
class StudyConfig:
    """Settings of one study run (all saved with every stage).

    Attributes
    ----------
    coefficients : tuple of str
        The uncertain coefficients, in the order they are added.
    points : tuple of (V ft/s, α deg)
        The LPV grid (default `f16.aircraft.lpv_model.DESIGN_POINTS`, the 10 points).
    p_values : tuple of int
        The numbers of coefficients studied (each ≤ len(coefficients)).
    methods : tuple of str
        Methods of the study (module docstring).
    eps_levels : tuple of float
        Probability levels ε of the per-ε methods.
    delta : float
        Confidence parameter δ of the randomized methods and of Campi–Garatti's N.
    radius : float
        r: every method's feasible set is ‖(svec R̃, svec S̃, γ)‖ ≤ r in balanced coordinates
        (`f16.study.methods`); the randomized methods start from the ball of radius
        r + ‖x0‖ around the nominal x0, which contains it.
    mu : float
        Ellipsoid: μ (the paper's 52.832).
    cut : str
        Ellipsoid cuts: ``"deep"`` (about a third fewer iterations than the paper's central
        cuts on this problem, same stopping rule and guarantee).
    max_iter : int
        Iteration cap of one randomized run (a capped run counts as infeasible).
    high_factor, rtol, max_steps, expand : float, float, int, int
        Bisection over γ: upper end ``high_factor · γ*``, relative tolerance, trials, doublings.
    grid_k : int
        Points per axis of the grid SDP.
    scenario_small_n : int
        Samples of the small scenario SDP (no guarantee).
    scenario_add : int
        Constraint generation of the ``scenario`` rows: samples added per round (the most
        violated of the N). The support is the final working set: pruning it is not tried,
        since on this problem the optimum is not unique and the pruned set never verified.
    max_sdp_blocks : int
        Vertex, grid and small scenario SDPs with more LMI blocks are not run (reported with
        their size); 1,400 lets the vertex SDP run at p = 6 (1,281 blocks).
    sequential_iterations : int
        k_t of the sequential method's schedule.
    n_mc : int
        Common Monte Carlo samples per p.
    n_sim, sim_duration : int, float
        Samples of the doublet campaign (0: no campaign) and simulated time [s].
    seed : int
        Master seed.
    quick : bool
        The small configuration.
    """
    coefficients: tuple[str, ...] = UNCERTAIN_COEFFICIENTS
    points: tuple[tuple[float, float], ...] = DESIGN_POINTS
    p_values: tuple[int, ...] = (1, 2, 4, 6, 8, 10)
    methods: tuple[str, ...] = ("vertex", "grid", "matrix_cube", "scenario_small", "scenario",
                                "ellipsoid", "gradient", "sequential")
    eps_levels: tuple[float, ...] = (0.9, 0.99)
    delta: float = 0.1
    radius: float = sm.SDP_RADIUS
    mu: float = 52.832
    cut: str = "deep"
    max_iter: int = 200_000
    high_factor: float = 1.5
    rtol: float = 0.03
    max_steps: int = 6
    expand: int = 1
    grid_k: int = 3
    scenario_small_n: int = 5
    scenario_add: int = 10
    max_sdp_blocks: int = 1_400
    sequential_iterations: int = 10
    n_mc: int = 10_000
    n_sim: int = 30
    sim_duration: float = 15.0
    seed: int = 2011
    quick: bool = False

    @classmethod
    def make(cls, *, quick: bool = False, seed: int = 2011, coefficients=None,
             **overrides: Any) -> StudyConfig:
        """The default settings, or the ``--quick`` ones; ``coefficients`` picks the names."""
        kwargs: dict[str, Any] = {"seed": seed, "quick": quick}
        if quick:
            kwargs.update(p_values=(1, 2), eps_levels=(0.9,), rtol=0.05, max_steps=3,
                          n_mc=2000, n_sim=6, max_sdp_blocks=181, scenario_small_n=4,
                          max_iter=50_000,
                          methods=tuple(m for m in cls.methods if m != "grid"))
        kwargs.update(overrides)
        names = UNCERTAIN_COEFFICIENTS if coefficients is None else check_names(
            coefficients, "coefficients")
        kwargs["coefficients"] = tuple(names)
        if "p_values" not in overrides:  # the default p, cut to the names, and all of them
            ps = {p for p in kwargs.get("p_values", cls.p_values) if p <= len(names)}
            kwargs["p_values"] = tuple(sorted(ps | {len(names)} if coefficients and not quick
                                              else ps or {len(names)}))
        return cls(**kwargs)

    def __post_init__(self) -> None:
        if not self.p_values or any(p < 1 or p > len(self.coefficients) for p in self.p_values):
            raise InputError(f"p_values must be in 1..{len(self.coefficients)}; got "
                             f"{self.p_values}")
        unknown = sorted(set(self.methods) - set(DETERMINISTIC) - set(RANDOMIZED))
        if unknown:
            raise InputError(f"methods must be among {DETERMINISTIC + RANDOMIZED}; got {unknown}")

    def rng(self, stage: str) -> np.random.Generator:
        """Independent random stream of a stage (same seed → same numbers)."""
        key = sum(ord(c) * 31**i for i, c in enumerate(stage)) % 2**32
        return np.random.default_rng([self.seed, key])


@dataclass
class StudyState:
    """What the p stages carry forward: the largest SDP measured (for time predictions)."""
    largest_sdp: tuple[int, float] | None = None
    rows: list[dict] = field(default_factory=list)


DEFAULT_OUT = "out_study"
"""The output folder of ``study`` (and of ``f16-robust study``) when none is given: not
``reproduce``'s ``out``, so that the two reports never overwrite each other."""


def study(config: StudyConfig | None = None, *, out=DEFAULT_OUT, resume: bool = False,
          progress: bool = True, verbose: bool = True, workers: int | None = None,
          scheduler: str | None = None) -> dict:
    """Run the study and write ``report.md``, ``report.json`` and ``figures/`` in ``out``.

    Parameters
    ----------
    config : StudyConfig, optional
        Settings (default: `StudyConfig`).
    out : path
        Output directory (created if needed; default ``out_study``, reproduce's is ``out``).
    resume : bool
        Reuse the stages stored by an earlier run with the same config.
    progress, verbose : bool
        Progress bars; stage lines on stderr (as in `f16.reproduce`).
    workers, scheduler : optional
        Local processes or a Dask scheduler for the (method, ε) tasks of each p and the
        Monte Carlo chunks. The report's numbers do not depend on them.

    Returns
    -------
    dict
        The content of ``report.json``.
    """
    return run_command(config or StudyConfig(), run_stages, render_markdown, STAGE_FORMAT,
                       command="study", out=out, resume=resume, progress=progress, verbose=verbose,
                       workers=workers, scheduler=scheduler)

def run_stages(ctx: Context) -> dict:
    """Every stage in order; the report dictionary."""
    cfg: StudyConfig = ctx.config
    model = ctx.run("model", lambda: lpv_model(cfg.points, uncertain=cfg.coefficients))
    gp_nominal = nominal_plant(study_plant(model, cfg.coefficients[:1]))
    nominal = ctx.cached("nominal", lambda: _nominal_stage(gp_nominal, cfg.radius),
                         StudyNominalStage)
    state = StudyState()
    designs = {}
    for p in cfg.p_values:
        data = ctx.cached(f"p{p}", lambda p=p: _p_stage(ctx, model, nominal, p, state), PStage)
        _add_norms(data.rows, data.designs)
        p20 = ctx.cached(f"p20_{p}", lambda p=p, data=data: closed_loop_lmi_stage(
            study_plant(model, cfg.coefficients[:p]), data.rows, data.designs, n_samples=cfg.n_mc,
            rng=cfg.rng(f"p20_{p}"), executor=ctx.executor, progress=ctx.progress,
            desc=f"P(20) p={p}"), ClosedLoopLMIStage)
        add_closed_loop_lmi(data.rows, p20)
        state.rows.extend(data.rows)
        designs[p] = data.designs
        state.largest_sdp = _largest_sdp(state.rows) or state.largest_sdp
    doublet = None
    if cfg.n_sim:
        doublet = ctx.cached("doublet", lambda: doublet_stage(ctx, model, state.rows, designs),
                             DoubletStage)
    figures = ctx.run("figures", lambda: _figures(ctx, state.rows))
    if doublet is not None and doublet.has("figure"):
        figures["doublets"] = doublet.figure
    report = {
        "config": asdict(cfg), "seed": cfg.seed,
        "feasible_set": {"radius": cfg.radius, "coordinates": FEASIBLE_SET_COORDINATES,
                         "margin": sm.SDP_MARGIN},
        "gamma_nominal": nominal.gamma, "nominal_status": nominal.status,
        "gamma_nominal_no_radius": nominal.gamma_no_radius,
        "n": int(nominal.n),
        "rows": state.rows,
        "doublet": None if doublet is None else doublet.to_json(),
        "figures": figures,
        "stages": {name: {"seconds": s, "reused": name in ctx.reused,
                          "warnings": ctx.warnings.get(name, [])}
                   for name, s in ctx.timings.items()},
    }
    report["findings"] = findings(report)
    return report


def _nominal_stage(gp_nominal, radius: float) -> StudyNominalStage:
    """γ* on the feasible set (and without the radius, for context), the scaling, x0."""
    scaling = rl.lpv.state_scaling(gp_nominal)
    sp = StudyProblem.build(gp_nominal, scaling, radius, sm.SDP_MARGIN, uncertain=False)
    res = sm.min_gamma(sp, radius)
    if not res.success:
        raise rl.errors.SolverError(f"nominal SDP: {res.status}: {res.message}")
    free = sm.min_gamma(sp, None)
    x, gamma = sp.split(res.x)
    pair = sp.pair(x)
    return StudyNominalStage(gamma=gamma, x=x, R=pair["R"], S=pair["S"], status=res.status,
                             gamma_no_radius=free.value if free.success else None,
                             status_no_radius=free.status, scaling=scaling, n=int(x.size))


def _largest_sdp(rows: list[dict]) -> tuple[int, float] | None:
    runs = [(r["n_blocks"], r["seconds"]) for r in rows
            if r["method"] in DETERMINISTIC and r["status"] != rl.status.NOT_RUN
            and r["n_blocks"]]
    return max(runs) if runs else None


def _tasks(sh: sm.Shared, cfg: StudyConfig, reference) -> tuple[list, list[dict]]:
    """(tasks to run, not-run rows) of one p, in the study's method order."""
    tasks, skipped = [], []
    for method in cfg.methods:
        for eps in (cfg.eps_levels if method in PER_EPS else (None,)):
            if method in RANDOMIZED:
                tasks.append(("randomized", method, eps, 0))
                continue
            n_points = sm.sdp_points(sh, method, eps)
            if method in ("matrix_cube", "scenario"):  # polynomial / guarded by the library
                tasks.append(("sdp", method, eps, n_points))
                continue
            predicted = sm.predict(sh.sp, n_points, reference)
            if method != "sequential" and sm.fits(predicted, asdict(cfg)):
                tasks.append(("sdp", method, eps, n_points))
                continue
            what = ("its largest scenario SDP (N = {:,} samples)" if method == "sequential"
                    else "its SDP ({:,} Δ points)").format(n_points)
            why = (f"not run: {what} would need {sm.human(predicted)}, above the study's "
                   f"budget of {cfg.max_sdp_blocks:,} blocks" if method != "sequential"
                   else f"not run: {what} ({sm.human(predicted)}); the scenario rows give "
                        "the scenario program at Campi-Garatti's N by constraint generation")
            skipped.append(sm.not_run_row(sh, method, eps, why, predicted))
    return tasks, skipped


PRIOR_SECONDS = {"scenario": 60.0, "ellipsoid": 30.0, "matrix_cube": 20.0, "gradient": 0.1}
"""A task's expected seconds before the study has measured its method (any p)."""


def _task_costs(sh: sm.Shared, tasks: list, state: StudyState) -> list[float]:
    """Expected seconds of each task, to balance the workers (`rl.parallel.map_shared`'s
    ``costs``): an SDP's prediction at its size for the point-enumerating SDPs, else the
    same (method, ε)'s time at the largest p measured so far, else `PRIOR_SECONDS`. The rows
    do not depend on it."""
    seen = {(r["method"], r["eps"]): r["seconds"] for r in state.rows
            if r["status"] != rl.status.NOT_RUN and r.get("seconds")}
    costs = []
    for kind, method, eps, n_points in tasks:
        if kind == "sdp" and method in ("vertex", "grid", "scenario_small"):
            costs.append(sm.predict(sh.sp, n_points, state.largest_sdp)["seconds"])
        else:
            costs.append(seen.get((method, eps), PRIOR_SECONDS.get(method, 10.0)))
    return costs


def _task(sh: sm.Shared, kind: str, method: str, eps, n_points: int, rng):
    """One (method, ε) of one p (a task of `robustlmi.parallel.map_shared`)."""
    if kind == "sdp":
        return sm.run_sdp(sh, method, eps, n_points, rng)
    return sm.run_randomized(sh, method, eps, rng)


def _p_stage(ctx: Context, model, nominal: StudyNominalStage, p: int, state: StudyState
             ) -> PStage:
    """Stage ``p<p>``: compile (13)-(15) with the first p coefficients, run every (method, ε)
    as one task on the executor, then the Monte Carlo probability of every design."""
    cfg: StudyConfig = ctx.config
    names = cfg.coefficients[:p]
    gp = study_plant(model, names)
    t0 = time.perf_counter()
    sp = StudyProblem.build(gp, nominal.scaling, cfg.radius, sm.SDP_MARGIN)
    compile_seconds = time.perf_counter() - t0
    ball, ball_note = (sm.inner_ball(sp, cfg.radius) if "gradient" in cfg.methods
                       else (None, ""))
    x0 = np.asarray(nominal.x, dtype=float)
    sh = sm.Shared(p, tuple(names), sp, float(nominal.gamma), x0, ball, asdict(cfg))
    tasks, skipped = _tasks(sh, cfg, state.largest_sdp)
    streams = rl.parallel.spawn_generators(cfg.rng(f"p{p}"), max(1, len(tasks)))
    ref = sp.compiled
    ctx.say(f"stage p{p}: compiled in {compile_seconds:.1f} s ({len(ref.sizes)} blocks, "
            f"{ref.uncertainty.n_phi - 1} uncertain scalars); {len(tasks)} runs")
    results = rl.parallel.map_shared(
        _task, sh, [(*t, g) for t, g in zip(tasks, streams, strict=False)],
        executor=ctx.executor, progress=ctx.progress, desc=f"p={p}",
        costs=_task_costs(sh, tasks, state))
    samples = ref.uncertainty.sample(cfg.n_mc, cfg.rng(f"mc{p}"))
    rows = [_nominal_row(sh, samples, ctx.executor)]
    designs = {"nominal": sp.pair(x0)}
    for row, x in results:
        if x is not None:
            row["probability"] = sm.probability(sh, x, row["gamma"], samples, ctx.executor)
            designs[label_of(row)] = sp.pair(x)
        if row["method"] == "gradient":
            row["inner_ball"] = ball_note
        rows.append(row)
    rows.extend(skipped)
    for row in rows:
        row["compile_seconds"] = compile_seconds
        row["n_uncertain_scalars"] = int(ref.uncertainty.n_phi - 1)
    return PStage(rows=rows, designs=designs)


def _add_norms(rows: list[dict], designs: dict) -> None:
    """``radius_norm`` = ‖(svec R̃, svec S̃, γ)‖ of every design (every method imposes ≤ r)."""
    for row in rows:
        pair = designs.get(label_of(row))
        if pair is not None and row["gamma"] is not None:
            row["radius_norm"] = float(np.linalg.norm(np.append(pair["x"], row["gamma"])))


def _nominal_row(sh: sm.Shared, samples, executor) -> dict:
    row = sm.base_row(sh, "nominal", None) | {
        "status": rl.status.OPTIMAL, "success": True, "gamma": sh.gamma_nominal,
        "coverage": rl.status.SAMPLED_ONLY, "guarantee": "Δ = 0 only",
        "message": "the nominal design (Δ = 0), for reference"}
    row["probability"] = sm.probability(sh, sh.x0, sh.gamma_nominal, samples, executor)
    return row


def _figures(ctx: Context, rows: list[dict]) -> dict[str, str]:
    from matplotlib.figure import Figure

    fig_dir = ctx.out / "figures"
    fig_dir.mkdir(exist_ok=True)
    out = {}
    for name, plot in (("gamma_vs_p", plot_gamma_vs_p), ("cost_vs_p", plot_cost_vs_p),
                       ("gamma_vs_eps", plot_gamma_vs_eps)):
        fig = Figure(figsize=(7, 4.2), layout="constrained")
        plot(rows, ax=fig.subplots())
        save_figure(fig, fig_dir / f"{name}.png")
        out[name] = f"figures/{name}.png"
    return out

