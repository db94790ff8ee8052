"""The paper's section IV end to end: ``f16-robust reproduce``.

`reproduce` runs the stages below in this order. A stored stage is written atomically to
``<out>/stages/<name>.npz``; with ``resume=True`` it is reused when it was made with the same
`ReproduceConfig` and `STAGE_FORMAT`, and the stage lines and the report say so.

1. ``model`` (not stored: recomputed on every run) — trim the 10 grid points, linearise, build
   the weighted model-following plant (order 10, only A uncertain, through Cmq).
2. ``nominal`` — minimum γ* of LMIs (13)-(15) at Δ = 0 with Clarabel, radius 10⁴.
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
   (`f16.p20.p20_investigation`).
9. ``simulation`` — nonlinear doublet campaign for every controller, in one batch; draws
   Figure 2.
10. ``figures`` (not stored) — Figure 1 and the ellipsoid history.
11. ``rate_bounded`` (only with ``rate_bounded=True``, ``--rate-bounded``) — the constant
    design against a parameter-dependent Lyapunov pair {1, V̂, α̂} with rate bounds from the
    simulation stage's flights (`f16.rate_bounded.rate_bounded_stage`).

Then ``report.json`` (strict JSON: null where a number does not exist, never NaN) and
``report.md`` (`f16.report.render_markdown`). Every stage builds what it needs from
explicit arguments (γ included: `RobustProblems` holds one problem per γ, never
changed). Warnings raised inside a stage are recorded, counted per stage and listed in the
report, not printed. No figure goes through pyplot, so no backend is selected here.
"""

from __future__ import annotations

import json
import math
import sys
import time
import warnings
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import robustlmi as rl
from robustlmi import status as st
from robustlmi.errors import SolverError

from .p20 import P20Settings, p20_investigation
from .report import compose_notes, render_markdown
from .stages import StageStore, write_text_atomic

PAPER = {
    "gamma_nominal": 48.47,
    "gamma_design": 60.0,
    "n": 110,
    "volume_initial": 5.2832e116,
    "mu": 52.832,
    "max_updates": 58_785,
    "iterations": 8074,
    "updates": 7605,
    "volume_final": 7.79e101,
    "p_nominal": 0.1527,
    "p_robust": 0.9997,
    "p_robust_normal": 0.9905,
    "p_closed_loop": 0.8531,
}
"""The numbers of the paper's section IV."""


P20_QUICK = P20Settings(n_samples=500, segment=(0.0, 0.1, 0.5, 1.0), margins=(1e-6,),
                        lmi_gamma_factors=())
"""The P(20) investigation's settings in a ``--quick`` run (the defaults otherwise)."""


STAGE_FORMAT = 7
"""Bumped whenever a stage's stored content changes, so --resume never mixes formats."""


@dataclass(frozen=True)
class ReproduceConfig:
    """Settings of one reproduction run (all saved with every stage).

    Attributes
    ----------
    gamma_factor : float
        Design γ as a multiple of the nominal γ* (paper: 60 / 48.47).
    radius : float
        Radius of the initial ball E(0) (paper: 30).
    eps, delta, mu : float
        Algorithm 1's parameters (paper: 0.9, 0.1, 52.832).
    nominal_radius : float
        Feasibility radius of the nominal SDP (paper: 10⁴).
    normal_std : float
        Standard deviation of the truncated-normal Cmq factor on [-1, 1].
    n_mc : int
        Monte Carlo samples for each probability (paper: 10,000).
    n_sim : int
        Cmq samples per controller in the doublet campaign (paper: 100).
    sim_duration : float
        Simulated time [s].
    max_iter : int
        Cap on ellipsoid iterations per run.
    seed : int
        Master seed; every stage derives its own stream from it.
    quick : bool
        Smaller samples for a fast check.
    rate_bounded : bool
        Also run the optional stage ``rate_bounded`` (constant vs rate-bounded Lyapunov
        functions). It selects a stage, not a setting of the others: it is left out of the
        stages' store key (`stage_key`), so the other stages are reused either way.
    """

    gamma_factor: float = 60.0 / 48.47
    radius: float = 30.0
    eps: float = 0.9
    delta: float = 0.1
    mu: float = 52.832
    nominal_radius: float = 1e4
    normal_std: float = 1.0 / 3.0
    n_mc: int = 10_000
    n_sim: int = 100
    sim_duration: float = 20.0
    max_iter: int = 200_000
    seed: int = 2011
    quick: bool = False
    rate_bounded: bool = False

    @classmethod
    def make(cls, *, quick: bool = False, seed: int = 2011,
             gamma_factor: float | None = None, rate_bounded: bool = False) -> ReproduceConfig:
        """The default (paper) settings, or the ``--quick`` ones."""
        kwargs: dict[str, Any] = {"seed": seed, "quick": quick, "rate_bounded": rate_bounded}
        if gamma_factor is not None:
            kwargs["gamma_factor"] = float(gamma_factor)
        if quick:
            kwargs.update(n_mc=2000, n_sim=20)
        return cls(**kwargs)

    def stage_key(self) -> dict:
        """The settings a stored stage must match to be reused (all but ``rate_bounded``)."""
        return {k: v for k, v in asdict(self).items() if k != "rate_bounded"}

    def rng(self, stage: str) -> np.random.Generator:
        """Independent random stream of a stage (same seed → same numbers)."""
        key = sum(ord(c) * 31**i for i, c in enumerate(stage)) % 2**32
        return np.random.default_rng([self.seed, key])


@dataclass
class Context:
    """What every stage needs (settings, storage, output folder, what to print) and the record.

    Attributes
    ----------
    config : ReproduceConfig
        The run's settings.
    store : StageStore
        Where stored stages are saved and, when resuming, loaded from.
    out : Path
        Output directory.
    progress : bool
        Show progress bars (ellipsoid, closed loop, simulation).
    verbose : bool
        Print the stage lines (started, done, reused, damaged file set aside) on stderr.
    timings : dict
        Seconds per stage (for a reused stage: what it took when it was computed).
    reused : list of str
        Stages loaded from the store, in order.
    stored : list of str
        Stages that are saved to the store (the others are recomputed on every run).
    warnings : dict
        Per stage, the warnings raised inside it: dicts with ``category``, ``message`` and
        ``count`` (for a reused stage: those of the run that computed it).
    executor : concurrent.futures.Executor or None
        Where the parallel loops run (Monte Carlo chunks, frozen-Δ norms, the simulation's
        sample chunks); None: serially here. The numbers do not depend on it.
    """

    config: ReproduceConfig
    store: StageStore
    out: Path
    progress: bool = True
    verbose: bool = True
    timings: dict[str, float] = field(default_factory=dict)
    reused: list[str] = field(default_factory=list)
    stored: list[str] = field(default_factory=list)
    warnings: dict[str, list[dict]] = field(default_factory=dict)
    executor: Any = None

    def cached(self, name: str, compute: Callable[[], dict]) -> dict:
        """Stage ``name``: loaded from the store, or computed (see `run`) and saved."""
        self.stored.append(name)
        data = self.store.load(name)
        if data is not None:
            self.timings[name] = float(data.pop("__seconds__", 0.0))
            self.warnings[name] = list(data.pop("__warnings__", []))
            self.reused.append(name)
            self.say(f"stage {name}: reused from {self.store.path(name)} (computed in "
                     f"{self.timings[name]:.1f} s by an earlier run)")
            return data
        data = self.run(name, compute)
        self.store.save(name, data | {"__seconds__": self.timings[name],
                                      "__warnings__": self.warnings[name]})
        return data

    def run(self, name: str, compute: Callable[[], Any]) -> Any:
        """Run stage ``name``: its lines, its time and the warnings it raised are recorded."""
        self.say(f"stage {name} ...")
        t0 = time.perf_counter()
        data, self.warnings[name] = _recording_warnings(compute)
        self.timings[name] = time.perf_counter() - t0
        n = sum(w["count"] for w in self.warnings[name])
        extra = f" ({n} warning{'s' if n > 1 else ''}, listed in the report)" if n else ""
        self.say(f"stage {name}: done in {self.timings[name]:.1f} s{extra}")
        return data

    def say(self, text: str) -> None:
        """Print a stage line on stderr (without breaking a progress bar) when verbose."""
        if self.verbose:
            from tqdm.auto import tqdm

            tqdm.write(text, file=sys.stderr)


def _recording_warnings(compute: Callable[[], Any]) -> tuple[Any, list[dict]]:
    """``compute()`` and the warnings it raised, counted by (category, message).

    Deprecation warnings (about library versions, not about this run) are left out.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        value = compute()
    counts = Counter((w.category.__name__, str(w.message)) for w in caught)
    return value, [{"category": c, "message": m, "count": k} for (c, m), k in counts.items()]


def reproduce(config: ReproduceConfig | None = None, *, out="out", resume: bool = False,
              progress: bool = True, verbose: bool = True, workers: int | None = None,
              scheduler: str | None = None) -> dict:
    """Run the whole pipeline and write ``report.md``, ``report.json`` and ``figures/``.

    Parameters
    ----------
    config : ReproduceConfig, optional
        Settings (default: the paper's).
    out : path
        Output directory (created if needed).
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
                       out=out, resume=resume, progress=progress, verbose=verbose,
                       workers=workers, scheduler=scheduler)


def run_command(config, stages, render, stage_format: int, *, out, resume: bool,
                progress: bool, verbose: bool, workers, scheduler) -> dict:
    """The driver shared by ``reproduce`` and ``study``: open the executor, run ``stages(ctx)``
    with a resumable `StageStore` keyed by ``config`` and ``stage_format``, write
    ``report.json`` (strict JSON) and ``render(report)`` as ``report.md``; return the report."""
    spec = rl.parallel.executor_spec(workers, scheduler)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    key = (config.stage_key() if hasattr(config, "stage_key") else asdict(config)) | {
        "stage_format": stage_format}
    ctx = Context(config, StageStore(out, key, resume=resume), out, progress=progress,
                  verbose=verbose)
    ctx.store.log = ctx.say
    t0 = time.perf_counter()
    with rl.parallel.open_executor(spec) as executor:
        ctx.executor = executor
        report = stages(ctx)
    ctx.timings["total"] = time.perf_counter() - t0
    report["executor"] = spec.describe()
    report["timings"] = dict(ctx.timings)
    report["reused_stages"] = list(ctx.reused)
    report["paths"] = {"report_md": str(out / "report.md"), "report_json": str(out / "report.json")}
    report = to_json(report)
    write_text_atomic(out / "report.json", json.dumps(report, indent=2, allow_nan=False))
    write_text_atomic(out / "report.md", render(report))
    if resume:
        computed = [s for s in ctx.stored if s not in ctx.reused]
        ctx.say(f"resume: reused {len(ctx.reused)} stored stage(s) "
                f"({', '.join(ctx.reused) or 'none'}); computed {len(computed)} "
                f"({', '.join(computed) or 'none'})")
    return report

def to_json(obj: Any) -> Any:
    """``obj`` with NumPy values as Python ones and every non-finite float as None.

    The result passes ``json.dumps(..., allow_nan=False)``: report.json says null where a
    number does not exist, never NaN or Infinity.
    """
    if isinstance(obj, Mapping):
        return {str(k): to_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_json(obj.tolist())
    if isinstance(obj, np.generic):
        return to_json(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, str | bool | int | float):
        return obj
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


# --------------------------------------------------------------------------- settings
NOMINAL_MARGIN = 1e-6
"""Strictness margin of the nominal and vertex SDPs: with 10⁻⁹ the coupling LMI (15) of the
optimum is violated by ~10⁻⁸ after undoing the state scaling, so the nominal (R, S) would fail
every sample for a numerical reason; 10⁻⁶ keeps it strictly feasible at a cost of 10⁻⁵ in γ*."""


NOMINAL_SOLVER_OPTIONS = {"tol_gap_abs": 3e-8, "tol_gap_rel": 3e-8, "tol_feas": 3e-8}
"""Clarabel tolerances of the nominal SDP. Clarabel's progress on this plant stalls with the
gaps between 1e-8 and 3e-8: at robustlmi.lpv's 1e-9, and with Clarabel 0.11.1 also at 1e-8, it
then reports ``optimal_inaccurate``; at 3e-8 it certifies the same iterate (R, S and γ* equal
bit for bit to the 1e-8 run's)."""


VERTEX_SOLVER_OPTIONS = {**NOMINAL_SOLVER_OPTIONS, "tol_gap_rel": 1e-5}
"""Clarabel tolerances of the vertex SDP's minimum γ. Its optimum lies on the radius bound
(‖x‖ = 10⁴) and at the coupling margin, and the interior-point iteration stalls there at a
relative duality gap of 9.3·10⁻⁶ (primal and dual residuals ≤ 10⁻¹⁰, whatever the feasibility
or absolute-gap tolerances, margins 10⁻⁷–10⁻⁵ or chordal settings tried) and reports
``optimal_inaccurate`` with every 10⁻⁸ or 10⁻⁹ gap tolerance. With a relative gap of 10⁻⁵
it stops one iteration earlier, ``optimal``, at the same point (γ identical to the last bit):
the minimum γ is certified to within 10⁻⁵ relative, beyond its four printed digits."""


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


# --------------------------------------------------------------------------- stages
def _model_stage() -> tuple:
    """The weighted generalized plant of the LPV model, and the model facts the report states."""
    from .interconnection import weighted_lpv_plant
    from .lpv_model import lpv_model

    model = lpv_model()
    gp = weighted_lpv_plant(model)
    return gp, _model_summary(model, gp)


def _model_summary(model, gp) -> dict:
    from .lpv_model import THROTTLE_DRY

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
    `f16.engine.power_rate`): throttle → power-rate gain [percent/s per unit throttle]
    and power-lag rate [1/s]."""
    from .engine import power_rate, tgear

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
    from .trim import TrimError, trim

    V = float(np.max(model.points[:, 0]))
    alpha = float(np.min(model.points[:, 1])) - 5.0
    try:
        op = trim(V, np.radians(alpha), xcg=model.xcg, model=model.model)
    except TrimError:
        return {"V": V, "alpha_deg": alpha, "trims": False, "h": None}
    return {"V": V, "alpha_deg": alpha, "trims": True, "h": op.h}


def _nominal_stage(gp, cfg: ReproduceConfig) -> dict:
    res = rl.lpv.nominal_hinf(gp, radius=cfg.nominal_radius, margin=NOMINAL_MARGIN,
                              solver_options=NOMINAL_SOLVER_OPTIONS)
    if res.gamma is None:
        raise SolverError(f"the nominal H∞ SDP failed: {res.status}: {res.message}")
    check = rl.lpv.verify_controller(gp, rl.lpv.synthesize_controller(gp, res.R, res.S, res.gamma))
    return {
        "gamma": float(res.gamma), "R": res.R, "S": res.S, "status": res.status,
        "success": bool(res.success), "verified": check.verified, "message": res.message,
        "controller_pole_max": check.pole_max, "closed_loop_norms": check.norms,
        "norm": _radius_norm(res),
    }


def _run_ellipsoid(ctx: Context, problem: rl.AffineLMI, x0, gamma: float,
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


def _ellipsoid_record(res: rl.EllipsoidResult, gamma: float, bisection: list[dict]) -> dict:
    """A stored ellipsoid stage: the γ it ran at, the upward search, and the result's fields
    (`robustlmi.EllipsoidResult` is rebuilt from them with ``EllipsoidResult(**...)``)."""
    return {"gamma": float(gamma), "bisection": bisection, "result": asdict(res)}


def ellipsoid_stage(ctx: Context, problems: RobustProblems, x0, gamma_design: float) -> dict:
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
            found[gamma] = _run_ellipsoid(ctx, problems.affine(gamma), x0, gamma, "ellipsoid")
        return found[gamma]

    if run(gamma_design).success:
        return _ellipsoid_record(found[gamma_design], gamma_design, [])
    search = rl.bisect(run, gamma_design, 2.0 * gamma_design, rtol=0.01, max_steps=12)
    steps = [asdict(s) for s in search.steps]
    gamma = gamma_design if search.value is None else search.value
    return _ellipsoid_record(found[gamma], gamma, steps)


def _vertex_stage(gp, problems: RobustProblems, gamma: float, cfg: ReproduceConfig) -> dict:
    """Deterministic robust design: every grid point at both Cmq vertices (exact here)."""
    from robustlmi.lpv import GriddedPlant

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
    return out


def _radius_norm(res) -> float | None:
    """‖(svec R, svec S, γ)‖₂ of a nominal-type solution: the quantity the radius bounds."""
    if res.gamma is None:
        return None
    return float(np.linalg.norm(np.concatenate([rl.svec(res.R), rl.svec(res.S), [res.gamma]])))


def _probability_stage(ctx: Context, aff: rl.AffineLMI, aff_normal: rl.AffineLMI,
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
    return extra | {
        "nominal": mc(x["nominal"], common_u),
        "robust": mc(x["robust"], common_u),
        "robust_normal": mc(x["robust_normal"], common_n),
        "robust_uniform_design_normal_test": mc(x["robust"], common_n),
        "robust_normal_design_uniform_test": mc(x["robust_normal"], common_u),
        "nominal_normal": mc(x["nominal"], common_n),
    }


def _closed_loop_stage(ctx: Context, gp, designs: dict[str, tuple]) -> dict:
    """Controllers (16)-(18) per design, the probability of (20), and frozen-Δ H∞ norms.

    (20) is tested with the one Lyapunov matrix P built from (R, S); it is sufficient, not
    necessary, for ‖T_ed‖∞ < γ.  The H∞ norm of each closed loop on a grid of frozen Δ
    (computed independently by `robustlmi.lpv.hinf_norm`) shows what the
    controllers actually achieve.  The bar counts, per controller, its synthesis with the
    probability of (20) and one step per frozen Δ (the closed loops at every grid point).
    """
    from tqdm.auto import tqdm

    cfg = ctx.config
    uniform = rl.Uniform(-1.0, 1.0)
    samples = uniform.sample(cfg.n_mc, cfg.rng("closed_loop")).reshape(cfg.n_mc, -1)
    grid = np.linspace(-1.0, 1.0, 7 if cfg.quick else 21)
    out = {}
    with tqdm(total=len(designs) * (1 + grid.size), desc="closed_loop", unit="step",
              disable=not ctx.progress) as bar:
        for name, (R, S, gamma) in designs.items():
            bar.set_postfix_str(name)
            ctrl = rl.lpv.synthesize_controller(gp, R, S, gamma)
            prob = rl.lpv.probability_lmi20(gp, ctrl, R, S, uniform, len(samples),
                                            samples=samples, gamma=gamma,
                                            executor=ctx.executor)
            bar.update()
            frozen = list(zip(ctrl.A, ctrl.B, ctrl.C, ctrl.D, strict=True))
            norms = np.array(rl.parallel.map_tasks(
                _frozen_norms, [([p.at([d]) for p in gp.plants], frozen) for d in grid],
                executor=ctx.executor, desc=f"closed_loop {name}"))
            bar.update(grid.size)
            out[name] = {
                "gamma": gamma,
                "pole_max": ctrl.pole_magnitude_max(),
                "probability": prob.as_dict(),
                "delta_grid": grid,
                "hinf_norms": norms,
                "worst_hinf_norm": float(np.max(norms)),
                "fraction_below_gamma": float(np.mean(np.all(norms < gamma, axis=1))),
                "A": ctrl.A, "B": ctrl.B, "C": ctrl.C,
            }
    return out


def _frozen_norms(plants, controllers) -> list[float]:
    """H∞ norms of the closed loops of ``plants[j]`` with ``controllers[j]`` = (A, B, C, D) of
    the controller at grid point j (one frozen Δ; plain arrays, so the task pickles)."""
    norms = []
    for plant, k in zip(plants, controllers, strict=True):
        cl = rl.lpv.closed_loop_matrices(plant, *k)
        norms.append(float(rl.lpv.hinf_norm(cl.A, cl.B, cl.C, cl.D)))
    return norms


def _simulation_stage(ctx: Context, gp, closed: dict) -> dict:
    """Nonlinear doublet campaign: every controller on the same Cmq samples; Figure 2."""
    from matplotlib.figure import Figure

    from .lpv_model import DESIGN_POINT
    from .plots import plot_doublet_responses
    from .rate_bounded import doublet_rates
    from .simulate import simulate_controllers

    cfg = ctx.config
    cmq, doublet = _doublet_campaign(cfg)
    j = int(np.flatnonzero(np.all(gp.points == DESIGN_POINT, axis=1))[0])
    controllers = {}
    for name, c in closed.items():
        controllers[name] = rl.lpv.LPVController(gp.points, c["A"], c["B"], c["C"], gp.names,
                                                 gamma=c["gamma"])
    # Diagnostic: the robust controller frozen at the design point (no scheduling) separates
    # what the design achieves from what interpolating its gains across the grid does.
    frozen_name = f"robust, frozen at ({DESIGN_POINT[0]:g}, {DESIGN_POINT[1]:g}°)"
    c = closed["robust"]
    frozen = [np.repeat(c[k][j : j + 1], gp.n_points, axis=0) for k in ("A", "B", "C")]
    controllers[frozen_name] = rl.lpv.LPVController(gp.points, *frozen, gp.names,
                                                    gamma=c["gamma"])
    # One batch: the plant is integrated once per stage for every controller; each
    # controller's result equals a run of its own.
    runs = simulate_controllers(list(controllers.values()), cmq=cmq, doublet=doublet,
                                progress=ctx.progress, executor=ctx.executor)
    results = dict(zip(controllers, runs, strict=True))
    summaries = {name: _doublet_summary(res) for name, res in results.items()}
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
    _save_figure(fig, fig_dir / "figure2.png")
    return {
        "controllers": summaries,
        "frozen_controller": frozen_name,
        "design_point": list(DESIGN_POINT),
        "figure": "figures/figure2.png",
        "figure_panels": [a.get_title() for a in fig.axes],
        "doublet": asdict(doublet),
        "n_samples": int(cfg.n_sim),
    }


def _doublet_campaign(cfg: ReproduceConfig) -> tuple[np.ndarray, Any]:
    """The doublet campaign's Cmq samples and doublet (every controller flies these)."""
    from .simulate import Doublet

    cmq = rl.Uniform(-1.0, 1.0).sample(cfg.n_sim, cfg.rng("simulation"))
    doublet = Doublet(duration=cfg.sim_duration, start=1.0,
                      width=min(5.0, (cfg.sim_duration - 2.0) / 2))
    return cmq, doublet


def _doublet_summary(res) -> dict:
    """One controller's doublet metrics (`f16.metrics.summarize`), hull exits, pole."""
    from .metrics import doublet_metrics, summarize

    return asdict(summarize(doublet_metrics(res))) | {
        "n_clipped": int(np.any(res.clipped, axis=0).sum()),
        "controller_pole_max": res.controller_pole_max,
    }


def _figures(ctx: Context, robust: rl.EllipsoidResult) -> dict[str, str]:
    """Figure 1 and the ellipsoid history, as PNG files in ``<out>/figures``."""
    from matplotlib.figure import Figure

    from robustlmi.plotting import plot_ellipsoid_history

    from .plots import plot_frequency_responses

    fig_dir = ctx.out / "figures"
    fig_dir.mkdir(exist_ok=True)
    fig = Figure(figsize=(12, 6), layout="constrained")
    plot_frequency_responses(fig.subplots(2, 3, sharex=True, squeeze=False), n_samples=100,
                             rng=ctx.config.rng("figure1"))
    _save_figure(fig, fig_dir / "figure1.png")
    fig = Figure(figsize=(7, 3.2), layout="constrained")
    plot_ellipsoid_history(robust, ax=fig.subplots())
    _save_figure(fig, fig_dir / "ellipsoid.png")
    return {"figure1_frequency_responses": "figures/figure1.png",
            "ellipsoid_history": "figures/ellipsoid.png"}


def _save_figure(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    tmp.replace(path)


# --------------------------------------------------------------------------- the run
def run_stages(ctx: Context) -> dict:
    """Run every stage (reusing stored ones) and return the report dictionary."""
    cfg = ctx.config
    gp, model_info = ctx.run("model", _model_stage)
    nominal = ctx.cached("nominal", lambda: _nominal_stage(gp, cfg))
    gamma_star = nominal["gamma"]
    gamma_design = cfg.gamma_factor * gamma_star
    problems = RobustProblems(gp)
    x_nominal = problems.at(gamma_design).x0((nominal["R"], nominal["S"]))
    ell = ctx.cached("ellipsoid",
                     lambda: ellipsoid_stage(ctx, problems, x_nominal, gamma_design))
    gamma_used = float(ell["gamma"])
    robust = rl.EllipsoidResult(**ell["result"])
    normal = rl.TruncatedNormal(0.0, cfg.normal_std, -1.0, 1.0)
    ell_n = ctx.cached("ellipsoid_normal", lambda: _ellipsoid_record(_run_ellipsoid(
        ctx, problems.affine(gamma_used, normal), x_nominal, gamma_used, "ellipsoid_normal"),
        gamma_used, []))
    robust_normal = rl.EllipsoidResult(**ell_n["result"])
    vertex = ctx.cached("vertex_baseline", lambda: _vertex_stage(gp, problems, gamma_used, cfg))
    points = {"nominal": x_nominal, "robust": robust.x, "robust_normal": robust_normal.x}
    if "x" in vertex:
        points["vertex"] = vertex["x"]
    prob = ctx.cached("probability", lambda: _probability_stage(
        ctx, problems.affine(gamma_used), problems.affine(gamma_used, normal), points))
    rob = problems.at(gamma_used)
    designs = {"nominal": (nominal["R"], nominal["S"], gamma_used),
               "robust": (*rob.unpack(robust.x), gamma_used)}
    if "x" in vertex:
        designs["vertex"] = (*rob.unpack(vertex["x"]), gamma_used)
    closed = ctx.cached("closed_loop", lambda: _closed_loop_stage(ctx, gp, designs))
    p20 = ctx.cached("p20", lambda: p20_investigation(
        gp, gamma=gamma_used, x_nominal=x_nominal, x_ellipsoid=robust.x,
        x_vertex=vertex.get("x"), config=cfg, ellipsoid_summary=ell["result"],
        problem=rob, progress=ctx.progress, settings=P20_QUICK if cfg.quick else None))
    simulation = ctx.cached("simulation", lambda: _simulation_stage(ctx, gp, closed))
    figures = ctx.run("figures", lambda: _figures(ctx, robust))
    figures["figure2_doublet"] = simulation["figure"]
    rb = None
    if cfg.rate_bounded:
        from .rate_bounded import rate_bounded_stage

        rb = ctx.cached("rate_bounded", lambda: rate_bounded_stage(
            ctx, gp, nominal=nominal, simulation=simulation, closed=closed))
    report = {
        "figures": figures,
        "figure_panels": {"figure2_doublet": simulation["figure_panels"]},
        "paper": PAPER, "config": asdict(cfg), "seed": cfg.seed,
        "model": model_info,
        "gamma_nominal": gamma_star, "gamma_design": gamma_design, "gamma_used": gamma_used,
        "nominal": {k: nominal[k] for k in ("status", "success", "verified", "message",
                                             "controller_pole_max", "norm")},
        "n": int(robust.x.size),
        "ellipsoid": {k: getattr(robust, k) for k in (
            "status", "iterations", "updates", "max_updates", "log10_volume_initial",
            "log10_volume_final", "kappa", "seed", "elapsed", "message")},
        "bisection": ell["bisection"],
        "ellipsoid_normal": {k: getattr(robust_normal, k) for k in (
            "status", "iterations", "updates", "log10_volume_final", "elapsed")},
        "probability": prob | {"closed_loop": closed["robust"]["probability"]},
        "p20": p20,
        "vertex_baseline": {k: v for k, v in vertex.items() if k != "x"},
        "simulation": {k: v for k, v in simulation.items()
                       if k not in ("figure", "figure_panels")},
        "controllers": {name: {k: c[k] for k in ("gamma", "pole_max", "probability",
                                                  "worst_hinf_norm", "fraction_below_gamma")}
                        | {"coupling_sigma_min": _coupling_sigma_min(*designs[name][:2]),
                           "n_delta_grid": len(c["delta_grid"])}
                        for name, c in closed.items()},
        "conditioning": {"nominal_margin": NOMINAL_MARGIN,
                         "nominal_solver_options": NOMINAL_SOLVER_OPTIONS,
                         "vertex_solver_options": VERTEX_SOLVER_OPTIONS},
    }
    statuses = {}
    if rb is not None:
        from .rate_bounded import report_entry, stage_status

        report["rate_bounded"] = report_entry(rb)
        statuses["rate_bounded"] = stage_status(rb)
    report["stages"] = _stage_records(ctx, statuses | {
        "nominal": nominal["status"],
        "ellipsoid": robust.status,
        "ellipsoid_normal": robust_normal.status,
        "vertex_baseline": f"min γ: {vertex['gamma_min_status']}; "
                           f"at γ = {gamma_used:.4f}: {vertex['status']}",
    })
    report["notes"] = compose_notes(report)
    return report


def _coupling_sigma_min(R, S) -> float:
    """Smallest singular value of I − RS (the controller formulas divide by it)."""
    R, S = np.asarray(R), np.asarray(S)
    return float(np.linalg.svd(np.eye(R.shape[0]) - R @ S, compute_uv=False)[-1])


def _stage_records(ctx: Context, statuses: dict[str, str]) -> dict[str, dict]:
    """Per stage, in run order: seconds, stored / reused, solver status, warnings."""
    return {name: {"seconds": seconds, "stored": name in ctx.stored,
                   "reused": name in ctx.reused, "status": statuses.get(name),
                   "warnings": ctx.warnings.get(name, [])}
            for name, seconds in ctx.timings.items()}
