"""Designs over the continuum of scheduling points: verification and adaptive refinement.

A gridded design promises (13)-(15) at its grid points only. With the plant known as a
function of ρ (`ParametricPlant`) the design can be checked
anywhere: `verify_continuum` samples ρ over the scheduling set, ρ̇ over the rate
box and Δ over [-1, 1]^p, and at every sample checks

* ``frozen``: the frozen closed loop (controller at (ρ, ρ̇ = 0), plant at (ρ, Δ)) is
  stable with an independent H∞ norm ≤ γ (1 + rtol) — the controller in closed form where
  it has one, else interpolated between its grid points (projected onto their hull);
* ``synthesis_lmis``: (13)-(15) at R(ρ), S(ρ) with the rate terms of the sampled ρ̇
  (plant coordinates, `robustlmi.lpv.lmi_max_eigenvalues`);
* ``closed_loop_lmi`` (where the controller is known in closed form, a
  `ControllerFormula`): the bounded-real LMI
  ``[[A_clᵀP + P A_cl + Ṗ, P B_cl, C_clᵀ], [·, -γI, D_clᵀ], [·, ·, -γI]] ≺ 0`` with the
  design's own ``P(ρ)`` and ``Ṗ`` (design coordinates, a congruence of the plant's).

Each probability comes with its Clopper-Pearson interval: the seed's probabilistic
certificate, applied to the scheduling set as well as to the uncertainty. The centres and
edge midpoints of the design grid's cells, where gridding is weakest, are checked too
(deterministically, at every rate vertex).

`design_over_continuum` is what `robustlmi.lpv.hinfsyn` runs for a
ParametricPlant: solve on the grid, attach the closed-form controller, and with
``refine=True`` verify with κ(l, ε, δ) samples in round l (`robustlmi.kappa`), add
the worst violating points and solve again, until a round's sample shows no violation
(then, over all rounds, P(no violation) ≥ ε with confidence 1 - δ) or ``max_points``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from .. import status as st
from ..checks import as_generator, positive_float, positive_int
from ..ellipsoid import kappa
from ..errors import InputError
from ..parallel import chunk_slices, map_tasks, spawn_generators, worker_count
from ..probability import ProbabilityResult, clopper_pearson
from .closedloop import interconnect, lmi20
from .controller import FORMULA_METHODS, ControllerFormula, LPVController
from .lyapunov import LyapunovBasis
from .norms import hinf_norm
from .parametric import ParametricPlant
from .plant import GriddedPlant
from .reconstruction import is_regular, lyapunov_rate
from .synthesis import lmi_max_eigenvalues

CHECKS = ("frozen", "synthesis_lmis", "closed_loop_lmi")
"""The checks of `verify_continuum`, in the order of `ContinuumCheck.values`."""


@dataclass
class ContinuumCheck:
    """Result of `verify_continuum`.

    Attributes
    ----------
    status : str
        ``"feasible"``: no sample and no cell centre or edge midpoint violates a check;
        ``"verification_failed"``: some does (see ``worst``).
    success : bool
        `robustlmi.status.is_success` of ``status``.
    message : str
        The probabilities and the worst sample, in words.
    n : int
        Number of random samples.
    samples : dict
        ``"rho"`` (n, s), ``"rate"`` (n, s) [units of ρ per second], ``"delta"`` (n, p).
    values : dict of ndarray (n,)
        ``"frozen"``: H∞ norm / γ - (1 + rtol) (inf where unstable); ``"synthesis_lmis"``:
        λ_max of (13)-(15) over the blocks / γ; ``"closed_loop_lmi"``: λ_max of the
        bounded-real LMI / γ (design coordinates; NaN where the controller is not known in
        closed form). A value ≥ 0 is a violation.
    holds : dict of ndarray (n,) of bool
        Per check and ``"all"``.
    probability : dict of ProbabilityResult
        Per check and ``"all"`` (Clopper-Pearson at ``confidence``); a check not run is absent.
    worst : dict
        The sample with the largest violation score (the largest value over the checks):
        ``index``, ``rho``, ``rate``, ``delta``, ``score`` and its ``values``.
    points : dict
        The deterministic points: ``"rho"`` (q, s), ``"kind"`` ("centre" | "edge"),
        ``"values"`` (dict like ``values``, worst over the rate vertices), ``"holds"``.
    gamma : float
        The level checked against (the design's γ).
    rate_bounds : ndarray, shape (s, 2)
        The rate box sampled.
    seed : int or dict
        Seed of the samples.
    seconds : float
        Wall time.
    """

    status: str
    success: bool
    message: str
    n: int
    samples: dict
    values: dict
    holds: dict
    probability: dict
    worst: dict
    points: dict
    gamma: float
    rate_bounds: np.ndarray
    seed: object = None
    seconds: float = 0.0

    def violations(self) -> np.ndarray:
        """Indices of the violating samples, worst first."""
        score = _score(self.values)
        bad = np.flatnonzero(~self.holds["all"])
        return bad[np.argsort(-score[bad], kind="stable")]


@dataclass(frozen=True)
class _Context:
    """What every sample's check needs (picklable: sent to the workers once per chunk)."""

    plant: ParametricPlant
    controller: LPVController
    R: np.ndarray  # plant coordinates: (n, n), or (K, n, n) with functions
    S: np.ndarray
    functions: tuple
    gamma: float
    rtol: float
    formula: ControllerFormula | None


def _point_basis(functions: tuple, rho: np.ndarray, rate: np.ndarray) -> LyapunovBasis:
    """The basis at one ρ with the one rate ρ̇ as its 'rate box' (a single vertex)."""
    f = np.array([[float(v(rho.copy())) for v, _ in functions]])
    g = np.array([[np.asarray(d(rho.copy()), dtype=float).reshape(-1) for _, d in functions]])
    return LyapunovBasis(f, g, np.stack([rate, rate], axis=1), functions)


def _closed_loop_value(ctx: _Context, plant_d, rho, rate) -> float:
    """λ_max of the bounded-real LMI with P(ρ), Ṗ, in the design's coordinates, / γ̃."""
    fm = ctx.formula
    Ak, Bk, Ck, Dk, rate_A = fm.design_matrices(rho)
    Ak = Ak + np.einsum("i,iab->ab", rate, rate_A)
    cl = interconnect(fm.conditioning.plant(plant_d).matrices(), Ak, Bk, Ck, Dk)
    R, S, dR, dS = fm.pair(rho)
    f = fm.factors(R, S)
    X = -f.N.T @ R @ f.M_inv_T
    P = np.block([[S, f.N], [f.N.T, 0.5 * (X + X.T)]])
    dP = lyapunov_rate(R, S, np.einsum("i,iab->ab", rate, dR), np.einsum("i,iab->ab", rate, dS), f)
    L = lmi20(cl, 0.5 * (P + P.T), fm.gamma)
    n = P.shape[0]
    L[:n, :n] += dP
    return float(np.linalg.eigvalsh(L)[-1]) / fm.gamma


def _check_one(ctx: _Context, rho: np.ndarray, rate: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """The three values of `ContinuumCheck.values` at one sample."""
    unc = ctx.plant.at(rho)
    d = None if unc.n_delta == 0 else delta
    plant_d = unc.at_zero() if d is None else unc.at(d)
    # clip: an interpolated controller is projected onto its grid's hull (a formula's ρ is
    # inside the plant's box already)
    mats = ctx.controller.evaluate_batch(rho.reshape(1, -1), feedthrough=True, clip=True)
    cl = interconnect(plant_d.matrices(), *(m[0] for m in mats))
    norm = hinf_norm(cl.A, cl.B, cl.C, cl.D)
    frozen = norm / ctx.gamma - (1.0 + ctx.rtol)
    one = GriddedPlant(rho.reshape(1, -1), [unc])
    basis = _point_basis(ctx.functions, rho, rate) if ctx.functions else None
    lmi = float(np.max(lmi_max_eigenvalues(one, ctx.R, ctx.S, ctx.gamma, delta=d, basis=basis)))
    closed = np.nan if ctx.formula is None else _closed_loop_value(ctx, plant_d, rho, rate)
    return np.array([frozen, lmi / ctx.gamma, closed])


def _check_chunk(ctx: _Context, rho, rate, delta) -> np.ndarray:
    return np.array([_check_one(ctx, r, v, d) for r, v, d in zip(rho, rate, delta, strict=True)])


def _score(values: Mapping) -> np.ndarray:
    stacked = np.stack([np.nan_to_num(values[c], nan=-np.inf) for c in CHECKS], axis=1)
    return stacked.max(axis=1)


def _context(design, plant: ParametricPlant, rtol: float) -> _Context:
    """The check's data from a HinfsynResult (or an LPVController holding a formula)."""
    if isinstance(design, LPVController):
        fm = design.formula
        if fm is None:
            raise InputError(
                "design must be a HinfsynResult, or an LPVController holding a "
                "ControllerFormula (R(ρ), S(ρ)); got a controller without one"
            )
        T = fm.conditioning.T
        Ti = np.linalg.inv(T)
        R = np.einsum("ab,kbc,dc->kad", T, fm.R, T)
        S = np.einsum("ba,kbc,cd->kad", Ti, fm.S, Ti)
        R, S = (R[0], S[0]) if not fm.functions else (R, S)
        gamma = fm.conditioning.gamma_to_original(fm.gamma)
        return _Context(plant, design, R, S, fm.functions, gamma, rtol, fm)
    ctrl = getattr(design, "controller", None)
    if not isinstance(ctrl, LPVController) or design.R is None or design.gamma is None:
        raise InputError(
            "design must be a HinfsynResult with a controller (or such a controller); got "
            f"{type(design).__name__} without one"
        )
    lyap = design.lyapunov
    varying = lyap is not None and not lyap.is_constant
    R = design.R if varying or np.ndim(design.R) == 2 else lyap.combine(design.R, 0)
    S = design.S if varying or np.ndim(design.S) == 2 else lyap.combine(design.S, 0)
    functions = lyap.functions if varying else ()
    return _Context(plant, ctrl, R, S, functions, float(design.gamma), rtol, ctrl.formula)


def _rate_box(rate_bounds, ctx: _Context, s: int) -> np.ndarray:
    if rate_bounds is None:
        rb = ctx.controller.rate_bounds
        return np.zeros((s, 2)) if rb is None else np.asarray(rb, dtype=float)
    rb = np.asarray(rate_bounds, dtype=float)
    if rb.shape != (s, 2) or not np.all(np.isfinite(rb)) or np.any(rb[:, 0] > rb[:, 1]):
        raise InputError(
            f"rate_bounds must be finite (low, high) rows, shape ({s}, 2); got {rb.tolist()}"
        )
    return rb


def _vertices(rb: np.ndarray) -> np.ndarray:
    axes = [sorted({float(lo), float(hi)}) for lo, hi in rb]
    grids = np.meshgrid(*axes, indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=1)


def _run(ctx: _Context, rho, rate, delta, executor) -> np.ndarray:
    n = rho.shape[0]
    if n == 0:
        return np.empty((0, len(CHECKS)))
    size = max(1, -(-n // (4 * worker_count(executor)))) if executor is not None else n
    tasks = [(ctx, rho[sl], rate[sl], delta[sl]) for sl in chunk_slices(n, size)]
    return np.vstack(map_tasks(_check_chunk, tasks, executor=executor, desc="verify_continuum"))


def _weak_points(ctx: _Context, rb: np.ndarray, executor) -> dict:
    """Cell centres and edge midpoints of the design grid inside the set, worst over the
    rate vertices."""
    ctrl = ctx.controller
    pts = [ctrl.cell_centres(), ctrl.edge_midpoints()] if ctrl.points.shape[0] > 1 else []
    kinds = [np.full(p.shape[0], k) for p, k in zip(pts, ("centre", "edge"), strict=False)]
    rho = np.vstack(pts) if pts else np.empty((0, ctrl.points.shape[1]))
    kind = np.concatenate(kinds) if kinds else np.empty(0, dtype="<U6")
    _, first = np.unique(np.round(rho, 12), axis=0, return_index=True)  # 1-D: centre = edge
    rho, kind = rho[np.sort(first)], kind[np.sort(first)]
    inside = ctx.plant.contains(rho) if rho.size else np.zeros(0, dtype=bool)
    rho, kind = rho[inside], kind[inside]
    verts = _vertices(rb)
    p = ctx.plant.at(ctrl.points[0]).n_delta
    rep_rho = np.repeat(rho, verts.shape[0], axis=0)
    rep_rate = np.tile(verts, (rho.shape[0], 1))
    vals = _run(ctx, rep_rho, rep_rate, np.zeros((rep_rho.shape[0], p)), executor)
    vals = vals.reshape(rho.shape[0], verts.shape[0], len(CHECKS)).max(axis=1)
    values = {c: vals[:, i] for i, c in enumerate(CHECKS)}
    return {"rho": rho, "kind": kind, "values": values, "holds": _holds(values)}


def _holds(values: Mapping) -> dict:
    holds = {c: ~(values[c] >= 0) for c in CHECKS}  # NaN (not run) holds
    holds["all"] = np.logical_and.reduce([holds[c] for c in CHECKS])
    return holds


def _probabilities(holds: Mapping, values: Mapping, n: int, confidence: float, seed) -> dict:
    out = {}
    for name in (*CHECKS, "all"):
        if name != "all" and np.all(np.isnan(values[name])):
            continue
        k = int(holds[name].sum())
        low, high = clopper_pearson(k, n, confidence)
        out[name] = ProbabilityResult(k / n, n, k, low, high, confidence, seed)
    return out


def verify_continuum(
    design,
    plant: ParametricPlant,
    n_samples: int,
    *,
    rate_bounds=None,
    rng=None,
    executor=None,
    rtol: float = 1e-3,
    confidence: float = 0.95,
) -> ContinuumCheck:
    """Check a design at random points of the scheduling set (and where gridding is weakest).

    Parameters
    ----------
    design : HinfsynResult or LPVController
        A design of ``plant`` (its controller, pair R, S or coefficients, basis and γ), or
        a controller holding a `ControllerFormula`.
    plant : ParametricPlant
        The plant as a function of ρ; ρ is sampled by `ParametricPlant.sample`
        (uniform over the domain unless it has a distribution).
    n_samples : int
        Number of random samples (ρ, ρ̇, Δ).
    rate_bounds : array_like, shape (s, 2), optional
        The box ρ̇ is sampled from (uniformly) [units of ρ per second]; default the
        controller's (zero for a design without rate bounds).
    rng : Generator, int or None
        Seed of the samples.
    executor : Executor, optional
        Runs chunks of samples in parallel (results do not depend on it).
    rtol : float
        Slack of the frozen check ``norm ≤ γ (1 + rtol)``.
    confidence : float
        Confidence of the Clopper-Pearson intervals.

    Returns
    -------
    ContinuumCheck
        Δ is sampled uniformly from [-1, 1]^p (the normalised uncertainty of an
        UncertainPlant); a certain plant has p = 0.
    """
    if not isinstance(plant, ParametricPlant):
        raise InputError(f"plant must be a ParametricPlant; got {type(plant).__name__}")
    n = positive_int("n_samples", n_samples)
    rtol = positive_float("rtol", rtol)
    ctx = _context(design, plant, rtol)
    s = plant.n_vars
    if ctx.controller.points.shape[1] != s:
        raise InputError(
            f"design has {ctx.controller.points.shape[1]} scheduling variables; plant has {s}"
        )
    rb = _rate_box(rate_bounds, ctx, s)
    t0 = time.perf_counter()
    gen, seed = as_generator(rng)
    rho = plant.sample(n, gen)
    rate = rb[:, 0] + (rb[:, 1] - rb[:, 0]) * gen.random((n, s))
    p = plant.at(rho[0]).n_delta
    delta = gen.uniform(-1.0, 1.0, (n, p))
    vals = _run(ctx, rho, rate, delta, executor)
    values = {c: vals[:, i] for i, c in enumerate(CHECKS)}
    holds = _holds(values)
    probability = _probabilities(holds, values, n, confidence, seed)
    score = _score(values)
    w = int(np.argmax(score))
    worst = {"index": w, "rho": rho[w], "rate": rate[w], "delta": delta[w],
             "score": float(score[w]), "values": {c: float(values[c][w]) for c in CHECKS}}
    points = _weak_points(ctx, rb, executor)
    ok = bool(holds["all"].all() and points["holds"]["all"].all())
    status = st.FEASIBLE if ok else st.VERIFICATION_FAILED
    words = ", ".join(f"{k} {v.p:.4f} [{v.low:.4f}, {v.high:.4f}]" for k, v in probability.items())
    message = (
        f"{n} samples: P(holds) {words}; worst sample at ρ = {np.round(rho[w], 6).tolist()}, "
        f"ρ̇ = {np.round(rate[w], 6).tolist()} (score {score[w]:.3g}); "
        f"{int((~points['holds']['all']).sum())} of {points['rho'].shape[0]} cell centres "
        "and edge midpoints violate"
    )
    return ContinuumCheck(
        status=status, success=st.is_success(status), message=message, n=n,
        samples={"rho": rho, "rate": rate, "delta": delta}, values=values, holds=holds,
        probability=probability, worst=worst, points=points, gamma=ctx.gamma,
        rate_bounds=rb, seed=seed, seconds=time.perf_counter() - t0,
    )


# ------------------------------------------------------------------ adaptive refinement
@dataclass
class RefinementRound:
    """One round of `design_over_continuum`: the grid, the design and its check."""

    n_points: int
    gamma_min: float | None
    gamma: float | None
    n_samples: int
    n_violations: int
    n_weak_violations: int
    added: np.ndarray
    seconds: float


@dataclass
class Refinement:
    """The record of an adaptive refinement (``HinfsynResult.refinement``).

    Attributes
    ----------
    status : str
        ``"feasible"``: the last round's κ(l) samples and the weak points showed no
        violation, so that P(every check holds) ≥ eps with confidence 1 - delta over
        all rounds (the seed's (10)); ``"max_iter"``: ``max_points`` was reached first;
        ``"verification_failed"``: the grid design itself failed (see the design's status).
    success : bool
    message : str
    rounds : list of RefinementRound
        Grid size, γ_min and γ, samples and violations per round.
    points : ndarray, shape (m, s)
        The final grid.
    certificate : ContinuumCheck or None
        The last round's check.
    eps, delta : float
        The certificate's level and confidence parameter (`robustlmi.kappa`).
    """

    status: str
    success: bool
    message: str
    rounds: list = field(default_factory=list)
    points: np.ndarray | None = None
    certificate: ContinuumCheck | None = None
    eps: float = 0.99
    delta: float = 1e-3


def attach_formula(result, plant: ParametricPlant) -> None:
    """Give a design's controller its closed form at any ρ (when its method has one) and
    its rate bounds; the result's controller is changed in place."""
    ctrl = result.controller
    if ctrl is None:
        return
    lyap = result.lyapunov
    if lyap is not None and ctrl.rate_bounds is None and lyap.rate_bounds is not None:
        ctrl.rate_bounds = np.asarray(lyap.rate_bounds, dtype=float)
    if result.method not in FORMULA_METHODS:
        return
    formula = ControllerFormula.from_design(
        plant, result.R, result.S, result.gamma, result.conditioning, lyap, result.method
    )
    for j, rho in enumerate(ctrl.points):  # the closed form must reproduce the grid's data
        exact = formula.matrices(rho)
        stored = (ctrl.A[j], ctrl.B[j], ctrl.C[j], ctrl.D[j])
        for a, b in zip(exact, stored, strict=True):
            if not np.allclose(a, b, rtol=1e-7, atol=1e-7 * max(1.0, np.abs(b).max())):
                result.message += (
                    f"; the closed-form controller differs from the gridded one at point {j}: "
                    "the controller is interpolated between grid points"
                )
                return
    ctrl.formula = formula


def _grid(plant: ParametricPlant, grid) -> np.ndarray:
    if grid is None:
        raise InputError("grid must be given with a ParametricPlant: the design grid (m, s)")
    pts = plant._points(grid)
    return pts[np.lexsort(pts.T[::-1])]


def _new_points(check: ContinuumCheck, grid: np.ndarray, count: int) -> np.ndarray:
    """Up to ``count`` worst violating points (samples and weak points), one per cell of
    the current grid's spacing, not on the grid."""
    rho = np.vstack([check.samples["rho"], check.points["rho"]])
    score = np.concatenate([_score(check.values), _score(check.points["values"])])
    lmi = np.concatenate([check.values["synthesis_lmis"], check.points["values"]["synthesis_lmis"]])
    bad = np.concatenate([~check.holds["all"], ~check.points["holds"]["all"]])
    idx = np.flatnonzero(bad)
    order = idx[np.lexsort((-lmi[idx], -score[idx]))]  # ties (unstable loops): worst LMI first
    span = np.ptp(grid, axis=0)
    span = np.where(span > 0, span, 1.0)
    sep = 0.5 / max(1.0, grid.shape[0] ** (1.0 / grid.shape[1]))
    chosen: list[np.ndarray] = []
    for q in order:
        z = rho[q] / span
        near = [np.linalg.norm(z - c / span) for c in (*chosen, *grid)]
        if min(near) > sep * 0.5:
            chosen.append(rho[q])
        if len(chosen) >= count:
            break
    return np.array(chosen).reshape(-1, grid.shape[1])


def design_over_continuum(
    solve: Callable,
    plant: ParametricPlant,
    grid,
    options: Mapping,
    *,
    refine: bool = False,
    eps: float = 0.99,
    delta: float = 1e-3,
    max_points: int = 64,
    add_per_round: int = 4,
    rng=None,
    executor=None,
):
    """`robustlmi.lpv.hinfsyn` for a ParametricPlant: solve on ``grid``; refine.

    Parameters
    ----------
    solve : callable
        ``solve(gridded_plant, **options) -> HinfsynResult`` (hinfsyn itself).
    plant : ParametricPlant
    grid : array_like, shape (m, s)
        The design grid (points of the scheduling set).
    options : mapping
        hinfsyn's other arguments; ``method="auto"`` becomes ``"formulas"`` where the
        plant is regular with D11 = 0 at every grid point (a controller in closed form
        at any ρ).
    refine : bool
        Verify on the continuum and refine (see the module notes).
    eps, delta : float
        The certificate: P(every check holds) ≥ eps with confidence 1 - delta; round l
        (from 0) draws κ(l, eps, delta) samples (`robustlmi.kappa`).
    max_points : int
        No round starts with more grid points.
    add_per_round : int
        The most points added per round (the worst violations, spread over cells).
    rng, executor :
        Seed of the verification samples (one stream per round) and where they run.

    Returns
    -------
    HinfsynResult
        The last round's design, its controller evaluated in closed form at any ρ
        (where the reconstruction allows), ``refinement`` the record (None without
        ``refine``). Its status is the grid design's; the continuum certificate is
        ``refinement.status``.
    """
    eps, delta = float(eps), float(delta)
    kappa(0, eps, delta)  # checks eps and delta before any work
    max_points = positive_int("max_points", max_points)
    add_per_round = positive_int("add_per_round", add_per_round)
    points = _grid(plant, grid)
    opts = dict(options)
    gens = spawn_generators(rng, 64)
    rounds: list[RefinementRound] = []
    check = None
    for l in range(64):
        t0 = time.perf_counter()
        gp = plant.grid(points)
        if opts.get("method", "auto") == "auto" and all(
            is_regular(p) and not np.any(p.D11) for p in gp.nominal()
        ):
            opts["method"] = "formulas"
        result = solve(gp, **opts)
        attach_formula(result, plant)
        if not refine:
            return result
        if not result.success:
            result.refinement = Refinement(st.VERIFICATION_FAILED, False, result.message,
                                           rounds, points, check, eps, delta)
            return result
        n = kappa(l, eps, delta)
        check = verify_continuum(result, plant, n, rng=gens[l], executor=executor)
        new = np.empty((0, points.shape[1]))
        if not check.success and points.shape[0] < max_points:
            room = max_points - points.shape[0]
            new = _new_points(check, points, min(add_per_round, room))
        rounds.append(RefinementRound(
            points.shape[0], result.gamma_min, result.gamma, n,
            int((~check.holds["all"]).sum()), int((~check.points["holds"]["all"]).sum()),
            new, time.perf_counter() - t0,
        ))
        if check.success or new.shape[0] == 0:
            break
        merged = np.vstack([points, new])
        points = merged[np.lexsort(merged.T[::-1])]
    status = st.FEASIBLE if check.success else st.MAX_ITER
    growth = " → ".join(str(r.n_points) for r in rounds)
    gammas = " → ".join(f"{r.gamma:.6g}" for r in rounds)
    message = (
        f"{len(rounds)} rounds, grid {growth} points, γ {gammas}; "
        + (f"no violation in the last {check.n} samples: P(all checks hold) ≥ {eps} with "
           f"confidence {1 - delta}" if check.success else
           f"stopped with violations ({rounds[-1].n_violations} of {check.n} samples, "
           f"{rounds[-1].n_weak_violations} weak points): max_points = {max_points}")
    )
    result.refinement = Refinement(status, st.is_success(status), message, rounds, points,
                                   check, eps, delta)
    return result
