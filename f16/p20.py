"""Why P(20) of the ellipsoid's answer is low, measured: one stage of ``f16-robust reproduce``.

P(20) is the probability over Δ that the closed-loop LMI (20) holds with the single Lyapunov
matrix P built from (R, S) and the controller (16)-(18) built from the *nominal* plant.  For a
fixed controller and P, (20) at grid point j is ``F0_j + Δ·E_j`` with one uncertain scalar Δ
(Cmq), so the set of Δ where it holds is an interval, known in closed form: with
``μ_min ≤ … ≤ μ_max`` the eigenvalues of ``(−F0_j)^{-1/2} E_j (−F0_j)^{-1/2}``, (20) holds
exactly for ``1/μ_min < Δ < 1/μ_max`` (computed as the roots of the convex λ_max(F0 + ΔE),
which keeps the digits the pencil loses when the controller state is badly scaled).
`p20_investigation` reports this exact P(20) beside the Monte Carlo one of
`robustlmi.lpv.probability_lmi20`, and measures

* how far inside the robust set of (13)-(15) each answer lies (λ̄ on a sample and at the
  vertices Δ = ±1, block by block, and the coupling spectrum eig(RS) − 1);
* P(20) and P(13-15) along the segment x(t) = (1 − t)·x_ellipsoid + t·x_vertex;
* the levers: Algorithm 1 with a margin F ≺ −τI (``rl.ellipsoid(..., margin=τ)``), at a γ
  below the controller's, the controller built for a γ above the LMIs', another
  factorisation M Nᵀ = I − RS, and a start from the interior of the nominal LMIs instead of
  the nominal optimum;
* why, for the F-16's rank-one Δ: (20)'s Δ-part is σ(v̄ (Pū)ᵀ + (Pū) v̄ᵀ) with ΔA = σ u vᵀ,
  so the tolerated |Δ| is about 1/(σ·√(v̄ᵀHv̄ · (Pū)ᵀH(Pū))) with H = (−F0)⁻¹; both
  quadratic forms are reported per grid point.

`render_markdown` turns the result into a short report section.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq
from threadpoolctl import threadpool_limits

import robustlmi as rl
from robustlmi.lpv import (
    CouplingFactors,
    GriddedPlant,
    LPVController,
    RobustHinfProblem,
    controller_matrices,
    lmi20_problem,
    lyapunov_matrix,
    robust_hinf_problem,
    synthesize_controller,
)

UNIFORM = rl.Uniform(-1.0, 1.0)
"""The paper's Cmq distribution, in design and test."""

PAPER_P20, PAPER_P13_15 = 0.8531, 0.9997
"""The paper's P(20) and P(13-15) of its robust solution (section IV.C-D)."""

CENTRE_MARGIN = 1e-6
CENTRE_SOLVER_OPTIONS = {"tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8}
"""Strictness margin and Clarabel tolerances of the nominal feasibility SDP (those of the
reproduction's nominal stage)."""


@dataclass(frozen=True)
class P20Settings:
    """Sample sizes and grids of `p20_investigation` (the defaults fit in ~15 s).

    Attributes
    ----------
    n_samples : int
        Common Δ sample for every Monte Carlo P(20) and P(13-15).
    n_lambda : int
        Δ sample for the λ̄ distribution of (13)-(15) (a full eigenvalue per block).
    segment : tuple of float
        t of x(t) = (1 − t)·x_ellipsoid + t·x_vertex.
    margins : tuple of float
        τ > 0 of the ellipsoid runs with F ≺ −τI (the τ = 0 row is the given answer; a 0
        here reruns it, which must reproduce it bit for bit).
    lmi_gamma_factors : tuple of float
        Ellipsoid runs with the LMIs at factor·γ and the controller at γ.
    controller_gamma_factors : tuple of float
        The ellipsoid answer with the controller (16)-(18) built for factor·γ.
    centre_gamma_factors : tuple of float
        Starts from the interior of the nominal LMIs at factor·γ (factor·γ > γ* needed).
    extra_seeds : int
        Further runs of Algorithm 1 with other seeds (streams ``p20:seed:i``) at τ = 0 and at
        every τ of ``margins``, for the spread of P(20) over seeds.
    vertex_margins : tuple of float
        τ at which the vertex SDP tests whether the robust set with margin, F ≼ −τI at every
        vertex, meets the radius-10⁴ ball (exact for this problem: Δ enters affinely).
    """

    n_samples: int = 2000
    n_lambda: int = 500
    segment: tuple[float, ...] = (0.0, 0.01, 0.03, 0.1, 0.3, 0.5, 0.7, 1.0)
    margins: tuple[float, ...] = (1e-6, 1e-5)
    lmi_gamma_factors: tuple[float, ...] = (0.9,)
    controller_gamma_factors: tuple[float, ...] = (1.1, 1.5)
    centre_gamma_factors: tuple[float, ...] = (1.0,)
    extra_seeds: int = 0
    vertex_margins: tuple[float, ...] = ()


# --------------------------------------------------------------------- P(20), two ways
def lmi20_interval(gp: GriddedPlant, controller: LPVController, R, S, gamma: float
                   ) -> dict[str, Any]:
    """The exact set of Δ ∈ [−1, 1] where (20) holds, per grid point (one uncertain scalar).

    Returns a dict with ``low``, ``high`` (shape (m,): the interval at each grid point,
    clipped to [−1, 1]; low = high = 0 where (20) fails at Δ = 0 already), ``mu_min``,
    ``mu_max`` (the pencil's extreme eigenvalues) and ``p`` (Prob over Δ ~ U(−1, 1) that
    (20) holds at every point: the length of the intersection over 2).
    """
    if gp.n_delta != 1:
        raise rl.InputError(f"lmi20_interval needs one uncertain scalar; got {gp.n_delta}")
    return _intervals(lmi20_problem(gp, controller, R, S, UNIFORM, gamma).compile())


def _intervals(aff: rl.AffineLMI) -> dict[str, Any]:
    """`lmi20_interval` from the compiled (20): block j is F0_j + Δ·E_j."""
    low, high, mu_min, mu_max = [], [], [], []
    for c in aff.coeffs:
        F0, E = c[0, 0], c[1, 0]
        w, V = np.linalg.eigh(-F0)
        if w[0] <= 0:  # fails at Δ = 0: the feasible Δ, if any, are not around 0
            low.append(0.0), high.append(0.0), mu_min.append(0.0), mu_max.append(0.0)
            continue
        W = V / np.sqrt(w)
        mu = np.linalg.eigvalsh(W.T @ E @ W)
        mu_min.append(float(mu[0]))
        mu_max.append(float(mu[-1]))
        high.append(_endpoint(F0, E, 1.0))
        low.append(_endpoint(F0, E, -1.0))
    low, high = np.array(low), np.array(high)
    p = max(0.0, float(np.min(high) - np.max(low))) / 2.0
    return {"low": low, "high": high, "mu_min": np.array(mu_min), "mu_max": np.array(mu_max),
            "p": p}


def _endpoint(F0: np.ndarray, E: np.ndarray, end: float) -> float:
    """Where (20) stops holding between Δ = 0 and Δ = ``end`` (±1), or ``end`` if it holds there.

    λ_max(F0 + ΔE) is convex in Δ and negative at 0, so it has at most one root on each side;
    it is found on the eigenvalue function itself (the quantity the Monte Carlo tests). The
    pencil's 1/μ gives the same root in exact arithmetic, but (−F0)^{-1/2} loses digits when
    the controller's state is badly scaled (the factorisation row with 10⁻³…10³ moved the
    interval by 2·10⁻³ against its own Monte Carlo count)."""
    def lam(d: float) -> float:
        return float(np.linalg.eigvalsh(F0 + d * E)[-1])

    if lam(end) < 0:
        return end
    return float(brentq(lam, 0.0, end, xtol=1e-14, rtol=4 * np.finfo(float).eps))


def _rank_one_gains(gp: GriddedPlant, aff: rl.AffineLMI, P: np.ndarray):
    """v̄ᵀHv̄ and (Pū)ᵀH(Pū) per grid point when ΔA = σ u vᵀ is rank one (else None).

    ``aff`` is the compiled (20) and P its Lyapunov matrix; H = (−F0_j)⁻¹.
    """
    state, lyap, sigma = [], [], []
    for j, plant in enumerate(gp.plants):
        coeff = plant.deltas[0]
        if set(coeff) != {"A"}:
            return None
        U, s, Vt = np.linalg.svd(coeff["A"])
        if s.size > 1 and s[1] > 1e-12 * s[0]:
            return None
        F0 = aff.coeffs[j][0, 0]
        H = np.linalg.inv(-F0)
        u = np.zeros(F0.shape[0])
        v = np.zeros(F0.shape[0])
        n = P.shape[0]
        u[: U.shape[0]], v[: U.shape[0]] = U[:, 0], Vt[0]
        Pu = np.zeros(F0.shape[0])
        Pu[:n] = P @ u[:n]
        state.append(float(v @ H @ v))
        lyap.append(float(Pu @ H @ Pu))
        sigma.append(float(s[0]))
    return {"sigma": np.array(sigma), "state": np.array(state), "lyapunov": np.array(lyap)}


def _paper_factors(R, S) -> CouplingFactors:
    """The paper's factorisation M = R, N = R⁻¹ − S of M Nᵀ = I − RS (its P of section IV.D)."""
    Ri = np.linalg.inv(R)
    N = Ri - S
    return CouplingFactors(M=R, N=N, M_inv_T=Ri, N_inv=np.linalg.inv(N),
                           singular_values=np.linalg.svd(np.eye(R.shape[0]) - R @ S,
                                                         compute_uv=False))


def _scaled_factors(f: CouplingFactors, T: np.ndarray) -> CouplingFactors:
    """The factors of the controller state x_k → T⁻¹x_k: M T, N T⁻ᵀ (the same I − RS)."""
    Ti = np.linalg.inv(T)
    return CouplingFactors(M=f.M @ T, N=f.N @ Ti.T, M_inv_T=f.M_inv_T @ Ti.T, N_inv=T.T @ f.N_inv,
                           singular_values=f.singular_values)


def _controller(gp: GriddedPlant, R, S, gamma: float, factors: CouplingFactors | None
                ) -> LPVController:
    if factors is None:
        return synthesize_controller(gp, R, S, gamma)
    mats = [controller_matrices(p, R, S, gamma, factors) for p in gp.nominal()]
    A, B, C = (np.stack(m) for m in zip(*mats, strict=True))
    return LPVController(gp.points, A, B, C, gp.names, gamma=gamma, factors=factors)


@dataclass(frozen=True)
class _Layout:
    """x ↔ (R, S) through the compiled design problem (no recompilation when γ changes)."""

    aff: rl.AffineLMI
    rob: RobustHinfProblem

    def unpack(self, x) -> tuple[np.ndarray, np.ndarray]:
        values = self.aff.unpack(x)
        return values[self.rob.R], values[self.rob.S]

    def pack(self, R, S) -> np.ndarray:
        return self.aff.pack({self.rob.R: R, self.rob.S: S})


def _closed_loop_row(gp, layout: _Layout, x, gamma_c: float, samples, factors=None) -> dict:
    """P(20) (Monte Carlo and exact), its per-point intervals and the conditioning of (R, S)."""
    R, S = layout.unpack(x)
    if callable(factors):
        factors = factors(R, S)
    ctrl = _controller(gp, R, S, gamma_c, factors)
    aff20 = lmi20_problem(gp, ctrl, R, S, UNIFORM, gamma_c).compile()
    # the same Monte Carlo as robustlmi.lpv.probability_lmi20, on the already compiled (20)
    mc = rl.probability_of_feasibility(aff20, np.empty(0), 0, samples=samples)
    exact = _intervals(aff20)
    coupling = np.sort(np.linalg.eigvals(R @ S).real) - 1.0
    return {
        "p20": mc.p, "p20_low": mc.low, "p20_high": mc.high, "p20_exact": exact["p"],
        "interval_low": exact["low"], "interval_high": exact["high"],
        "coupling": coupling[:4],
        "sigma_min_I_minus_RS": float(np.linalg.svd(np.eye(R.shape[0]) - R @ S,
                                                     compute_uv=False)[-1]),
        "pole_max": ctrl.pole_magnitude_max(),
        "gains": _rank_one_gains(gp, aff20, lyapunov_matrix(R, S, ctrl.factors)),
    }


# ----------------------------------------------------------------- inside the robust set
def _inside(aff: rl.AffineLMI, x, samples, lam_samples) -> dict:
    """How far inside (13)-(15) x lies: λ̄ on a sample and, block by block, at Δ = ±1."""
    lam = aff.block_max_eigenvalues(x, lam_samples).max(axis=1)
    vertices = aff.block_max_eigenvalues(x, aff.uncertainty.vertices())
    return {
        "p13_15": float(np.mean(aff.feasible(x, samples))),
        "lambda_quantiles": np.quantile(lam, [0.0, 0.01, 0.5, 0.99, 1.0]),
        "margin_sample": float(-lam.max()),
        "margin_vertices": float(-vertices.max()),
        "block_worst_vertex": vertices.max(axis=0),
    }


def _centre(gp: GriddedPlant, layout: _Layout, gamma: float) -> tuple[np.ndarray, str]:
    """Clarabel's interior solution of the nominal LMIs (13)-(15) at γ (no objective)."""
    t = rl.lpv.state_scaling(gp)
    lmis = rl.lpv.hinf_lmis(gp, gamma, uncertain=False, scaling=t)
    with warnings.catch_warnings():  # the status goes into the table, not to stderr
        warnings.simplefilter("ignore")
        res = rl.RobustLMI(lmis.blocks, names=lmis.names).solve_nominal(
            margin=CENTRE_MARGIN, solver_options=CENTRE_SOLVER_OPTIONS)
    if not res.success:
        raise rl.SolverError(f"the nominal feasibility SDP at γ = {gamma:.6g} failed: "
                             f"{res.status}: {res.message}")
    R, S = lmis.unscale(res.variables[lmis.R], res.variables[lmis.S])
    return layout.pack(R, S), res.status


def _ellipsoid_row(gp, layout: _Layout, problem: rl.AffineLMI, x0, gamma_c: float, config,
                   samples, stream: str, margin: float = 0.0) -> dict:
    """One run of Algorithm 1 on ``problem`` and its answer's P(13-15) and P(20) at γ_c."""
    res = rl.ellipsoid(problem, x0, config.radius, eps=config.eps, delta=config.delta,
                       mu=config.mu, rng=config.rng(stream), max_iter=config.max_iter,
                       margin=margin)
    row = {"status": res.status, "iterations": res.iterations, "updates": res.updates,
           "seconds": res.elapsed, "x": res.x,
           "p13_15": float(np.mean(layout.aff.feasible(res.x, samples)))}
    if res.success:
        row.update(_closed_loop_row(gp, layout, res.x, gamma_c, samples))
    return row


# ------------------------------------------------------------------------- the stage
def p20_investigation(gp: GriddedPlant, *, gamma: float, x_nominal, x_ellipsoid,
                      x_vertex=None, config, ellipsoid_summary: Mapping | None = None,
                      settings: P20Settings | None = None,
                      problem: RobustHinfProblem | None = None, progress: bool = False
                      ) -> dict:
    """Measure why P(20) of the ellipsoid's answer is low, and what raises it.

    Parameters
    ----------
    gp : GriddedPlant
        The weighted F-16 plant (one uncertain scalar, Cmq).
    gamma : float
        The design γ: of the LMIs (13)-(15) and of the controller (16)-(18).
    x_nominal, x_ellipsoid : ndarray, shape (110,)
        The nominal optimum (Algorithm 1's x(0)) and Algorithm 1's answer at ``gamma``.
    x_vertex : ndarray, shape (110,), optional
        The vertex SDP's solution at ``gamma`` (the segment is skipped without it).
    config : ReproduceConfig
        Algorithm 1's settings (radius, eps, delta, mu, max_iter) and the seed streams
        (``config.rng(name)``); a τ = 0 rerun uses the reproduction's ellipsoid stream
        ``f"ellipsoid:{gamma:.12g}"``, so it reproduces ``x_ellipsoid``.
    ellipsoid_summary : mapping, optional
        ``status``, ``iterations``, ``updates``, ``elapsed`` of the run that gave
        ``x_ellipsoid`` (the τ = 0 row of the margin table; omitted without it).
    settings : P20Settings, optional
        Sample sizes and grids (default: `P20Settings`).
    problem : RobustHinfProblem, optional
        The robust problem at ``gamma`` (built when not given; never modified).
    progress : bool
        A tqdm bar over the measurements.

    Returns
    -------
    dict
        Plain JSON (numbers, strings, lists, dicts; no NaN), so that a stage store or
        ``json.dumps`` takes it as it is: ``settings``, ``answers`` (per answer: P(13-15),
        λ̄ quantiles and margins, P(20) two ways, per-point Δ intervals, eig(RS) − 1,
        σ_min(I − RS), the largest controller pole, the rank-one gains), ``segment``,
        ``margins``, ``lmi_gamma``, ``controller_gamma``, ``factorisation``, ``start``,
        ``seeds``, ``seconds``.
    """
    # small matrices only: BLAS threads would just contend for the cores (see docs/benchmarks)
    with threadpool_limits(limits=1):
        return _investigate(gp, float(gamma), x_nominal, x_ellipsoid, x_vertex, config,
                            ellipsoid_summary, settings or P20Settings(), problem, progress)


def _investigate(gp, gamma, x_nominal, x_ellipsoid, x_vertex, config, ellipsoid_summary,
                 settings, problem, progress) -> dict:
    t_start = time.perf_counter()
    rob = problem if problem is not None else robust_hinf_problem(gp, gamma, UNIFORM)
    if not np.isclose(float(rob.gamma.value), gamma, rtol=1e-12, atol=0.0):
        raise rl.InputError(f"problem is stated at γ = {float(rob.gamma.value):.12g}, not at "
                            f"gamma = {gamma:.12g}")
    aff = rob.problem.compile()
    layout = _Layout(aff, rob)
    rng = config.rng("p20")
    samples = aff.uncertainty.sample(settings.n_samples, rng)
    lam_samples = aff.uncertainty.sample(settings.n_lambda, rng)
    x_ell = np.asarray(x_ellipsoid, dtype=float)
    named = {"nominal": x_nominal, "ellipsoid": x_ell}
    if x_vertex is not None:
        named["vertex"] = np.asarray(x_vertex, dtype=float)
    bar = _bar(progress, len(named) + len(settings.segment) * (x_vertex is not None)
               + len(settings.margins) + len(settings.lmi_gamma_factors)
               + len(settings.controller_gamma_factors) + 1
               + 2 * len(settings.centre_gamma_factors) + settings.extra_seeds
               + len(settings.vertex_margins))

    seconds: dict[str, float] = {}
    clock = [time.perf_counter()]

    def tick(what: str, part: str) -> None:
        now = time.perf_counter()
        seconds[part] = seconds.get(part, 0.0) + now - clock[0]
        clock[0] = now
        if bar is not None:
            bar.set_postfix_str(what, refresh=False)
            bar.update(1)

    def loop_row(x, gamma_c=gamma, factors=None) -> dict:
        return _closed_loop_row(gp, layout, x, gamma_c, samples, factors)

    def run(x0, stream: str, margin: float = 0.0, problem_lmi=aff) -> dict:
        return _ellipsoid_row(gp, layout, problem_lmi, x0, gamma, config, samples, stream,
                              margin)

    out: dict[str, Any] = {"answers": {}, "segment": [], "margins": [], "lmi_gamma": [],
                           "controller_gamma": [], "factorisation": {}, "start": [],
                           "seeds": []}
    for name, x in named.items():
        out["answers"][name] = _inside(aff, x, samples, lam_samples) | loop_row(x)
        tick(name, "answers")
    for t in settings.segment if x_vertex is not None else ():
        x = (1.0 - t) * x_ell + t * named["vertex"]
        out["segment"].append({"t": float(t), "p13_15": float(np.mean(aff.feasible(x, samples)))}
                              | loop_row(x))
        tick(f"segment t = {t:g}", "segment")
    if ellipsoid_summary is not None:
        out["margins"].append({"tau": 0.0, "source": "the given answer"}
                              | {k: ellipsoid_summary[k] for k in ("status", "iterations",
                                                                   "updates")}
                              | {"seconds": float(ellipsoid_summary["elapsed"]),
                                 "p13_15": out["answers"]["ellipsoid"]["p13_15"]}
                              | loop_row(x_ell))
    for tau in settings.margins:
        row = run(x_nominal, f"ellipsoid:{gamma:.12g}", float(tau))
        row |= {"tau": float(tau), "source": "rerun",
                "same_as_given": bool(np.array_equal(row.pop("x"), x_ell))}
        out["margins"].append(row)
        tick(f"margin τ = {tau:g}", "margins")
    for f in settings.lmi_gamma_factors:
        # a problem of its own, so that the caller's stays compiled at γ
        lower = robust_hinf_problem(gp, f * gamma, UNIFORM).problem.compile()
        row = run(x_nominal, f"ellipsoid:{f * gamma:.12g}", problem_lmi=lower)
        row.pop("x")
        out["lmi_gamma"].append({"factor": float(f), "gamma_lmi": f * gamma} | row)
        tick(f"LMIs at {f:g}·γ", "lmi_gamma")
    for f in settings.controller_gamma_factors:
        out["controller_gamma"].append({"factor": float(f), "gamma_controller": f * gamma}
                                       | loop_row(x_ell, f * gamma))
        tick(f"controller at {f:g}·γ", "controller_gamma")
    n_x = gp.plants[0].nominal.n_x
    T = np.diag(np.logspace(-3.0, 3.0, n_x))
    for name, factors in (("svd (default)", None), ("paper: M = R, N = R⁻¹ − S", _paper_factors),
                          ("svd, controller state scaled by 10⁻³…10³",
                           lambda R, S: _scaled_factors(rl.lpv.coupling_factors(R, S), T))):
        out["factorisation"][name] = loop_row(x_ell, factors=factors)
    tick("factorisations", "factorisation")
    for f in settings.centre_gamma_factors:
        t0 = time.perf_counter()
        x_centre, status = _centre(gp, layout, f * gamma)
        row = {"factor": float(f), "gamma_centre": f * gamma, "sdp_status": status,
               "sdp_seconds": time.perf_counter() - t0,
               "centre": _inside(aff, x_centre, samples, lam_samples) | loop_row(x_centre)}
        tick(f"nominal centre at {f:g}·γ", "start")
        row["ellipsoid"] = run(x_centre, f"p20:centre:{f * gamma:.12g}")
        row["ellipsoid"].pop("x")
        out["start"].append(row)
        tick(f"ellipsoid from the centre at {f:g}·γ", "start")
    for i in range(settings.extra_seeds):
        for tau in (0.0, *settings.margins):
            row = run(x_nominal, f"p20:seed:{i}", float(tau))
            row.pop("x")
            out["seeds"].append({"stream": f"p20:seed:{i}", "tau": float(tau)} | row)
        tick(f"seed {i}", "seeds")
    out["vertex_margins"] = []
    for tau in settings.vertex_margins:
        with warnings.catch_warnings():  # the status goes into the table, not to stderr
            warnings.simplefilter("ignore")
            res = rob.problem.solve_vertices(margin=float(tau), radius=1e4)
        out["vertex_margins"].append({"tau": float(tau), "status": res.status,
                                      "success": bool(res.success)})
        tick(f"vertex SDP at τ = {tau:g}", "vertex_margins")
    if bar is not None:
        bar.close()
    out["settings"] = asdict(settings) | {
        "gamma": gamma, "distribution": "uniform [-1, 1]", "block_names": list(aff.names),
        "sample_stream": "p20"}
    out["seconds"] = time.perf_counter() - t_start
    out["seconds_by_part"] = seconds
    return _plain(out)


def _plain(obj):
    """Arrays, NumPy scalars and tuples as lists and floats: JSON as it is (stage files too)."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | np.ndarray):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _bar(progress: bool, total: int):
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="P(20) investigation", unit="step")


# ---------------------------------------------------------------------------- report
def _pct(p: float) -> str:
    return f"{100 * p:.2f} %"


def _mc(row: dict) -> str:
    return f"{_pct(row['p20'])} [{100 * row['p20_low']:.2f}, {100 * row['p20_high']:.2f}]"


def _narrowest(row: dict) -> str:
    lo, hi = np.asarray(row["interval_low"]), np.asarray(row["interval_high"])
    j = int(np.argmin(hi - lo))
    return f"[{lo[j]:+.3f}, {hi[j]:+.3f}] at point {j}"


def _gain_range(row: dict, key: str) -> str:
    gains = row.get("gains")
    if not gains:
        return "–"
    g = np.asarray(gains[key])
    return f"{g.min():.3g} – {g.max():.3g}"


def render_markdown(result: dict) -> str:
    """A report section (markdown) with the tables and findings of `p20_investigation`."""
    s, ans = result["settings"], result["answers"]
    lines = [
        "## P(20): why the ellipsoid's answer scores low, and the levers",
        "",
        f"γ = {s['gamma']:.4g} for the LMIs (13)–(15) and the controller (16)–(18) unless a "
        f"row says otherwise; Cmq ~ {s['distribution']}; every P on one common sample of "
        f"{s['n_samples']} Δ (stream `{s['sample_stream']}`), the λ̄ quantiles on "
        f"{s['n_lambda']}. P(20) is given twice: Monte Carlo [95 % Clopper–Pearson] and exact "
        "(closed form: at each grid point (20) is F0 + Δ·E, which holds on an interval of Δ). "
        f"This stage took {result['seconds']:.1f} s.",
        "",
        "| answer | P(13–15) | −max λ̄ of (13)–(15), sample / Δ = ±1 | P(20) | P(20) exact "
        "| narrowest Δ interval of (20) | eig(RS) − 1, smallest three | σ_min(I − RS) "
        "| largest controller pole [rad/s] | (Pū)ᵀH(Pū) over the grid |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, a in ans.items():
        c = ", ".join(f"{v:.3g}" for v in a["coupling"][:3])
        lines.append(
            f"| {name} | {_pct(a['p13_15'])} | {a['margin_sample']:.3g} / "
            f"{a['margin_vertices']:.3g} | {_mc(a)} | {_pct(a['p20_exact'])} | {_narrowest(a)} "
            f"| {c} | {a['sigma_min_I_minus_RS']:.3g} | {a['pole_max']:.3g} "
            f"| {_gain_range(a, 'lyapunov')} |")
    if result["segment"]:
        lines += ["", "Along the segment x(t) = (1 − t)·x_ellipsoid + t·x_vertex:", "",
                  "| t | P(13–15) | P(20) | P(20) exact | eig(RS) − 1, smallest three "
                  "| (Pū)ᵀH(Pū) |", "|---|---|---|---|---|---|"]
        for r in result["segment"]:
            c = ", ".join(f"{v:.3g}" for v in r["coupling"][:3])
            lines.append(f"| {r['t']:g} | {_pct(r['p13_15'])} | {_mc(r)} | "
                         f"{_pct(r['p20_exact'])} | {c} | {_gain_range(r, 'lyapunov')} |")
    lines += ["", "The levers (Algorithm 1 from the nominal optimum with the paper's settings "
              "unless the row says otherwise):", "",
              "| lever | status | iterations | updates | time [s] | P(13–15) at γ | P(20) "
              "| P(20) exact |", "|---|---|---|---|---|---|---|---|"]
    lines += [_lever_row(label, r) for label, r in _levers(result)]
    if result["seeds"]:
        taus = sorted({r["tau"] for r in result["seeds"]})
        lines += ["", "P(20) [P(13–15)] of Algorithm 1 with other seeds, by margin τ:", "",
                  "| stream | " + " | ".join(f"τ = {t:g}" for t in taus) + " |",
                  "|---|" + "---|" * len(taus)]
        for stream in dict.fromkeys(r["stream"] for r in result["seeds"]):
            cells = []
            for t in taus:
                r = next(r for r in result["seeds"] if r["stream"] == stream and r["tau"] == t)
                cells.append(f"{_pct(r['p20'])} [{_pct(r['p13_15'])}]" if "p20" in r
                             else r["status"])
            lines.append(f"| `{stream}` | " + " | ".join(cells) + " |")
    if result["vertex_margins"]:
        lines += ["", "Vertex SDP with F ≼ −τI at Δ = ±1 (radius 10⁴): "
                  + ", ".join(f"τ = {r['tau']:g}: {r['status']}"
                              for r in result["vertex_margins"]) + "."]
    lines += ["", "Findings (this run):", ""] + [f"- {f}" for f in findings(result)]
    return "\n".join(lines) + "\n"


def _levers(result: dict) -> list[tuple[str, dict]]:
    rows = []
    for r in result["margins"]:
        rows.append((f"margin τ = {r['tau']:g} ({r['source']})", r))
    for r in result["lmi_gamma"]:
        rows.append((f"LMIs at {r['factor']:g}·γ = {r['gamma_lmi']:.4g}, controller at γ", r))
    for r in result["controller_gamma"]:
        rows.append((f"the answer, controller (16)–(18) at {r['factor']:g}·γ = "
                     f"{r['gamma_controller']:.4g}", r))
    for name, r in result["factorisation"].items():
        rows.append((f"the answer, factorisation M Nᵀ = I − RS: {name}", r))
    for r in result["start"]:
        rows.append((f"x(0) = interior of the nominal LMIs at γ_c = {r['gamma_centre']:.4g} "
                     f"(Clarabel, {r['sdp_status']}, {r['sdp_seconds']:.1f} s)",
                     r["centre"] | {"status": "–"}))
        rows.append(("  … and Algorithm 1 from there", r["ellipsoid"]))
    return rows


def _lever_row(label: str, r: dict) -> str:
    def get(key, fmt):
        return format(r[key], fmt) if key in r else "–"

    p20 = _mc(r) if "p20" in r else "–"
    exact = _pct(r["p20_exact"]) if "p20_exact" in r else "–"
    p1315 = _pct(r["p13_15"]) if "p13_15" in r else "–"
    return (f"| {label} | {r.get('status', '–')} | {get('iterations', ',')} "
            f"| {get('updates', ',')} | {get('seconds', '.2f')} | {p1315} | {p20} | {exact} |")


def _spread(rows: list[dict]) -> str:
    p = [r["p20"] for r in rows if "p20" in r]
    if not p:
        return "no feasible run"
    return f"{_pct(min(p))} – {_pct(max(p))} (mean {_pct(float(np.mean(p)))}, {len(p)} runs)"


def findings(result: dict) -> list[str]:
    """The measured facts of one investigation, as sentences with its numbers."""
    ans = result["answers"]
    ell = ans["ellipsoid"]
    out = []
    rows = [*ans.values(), *result["segment"], *result["controller_gamma"],
            *result["factorisation"].values(), *[r for r in result["margins"] if "p20" in r]]
    dev = max(abs(r["p20"] - r["p20_exact"]) for r in rows)
    out.append(f"Monte Carlo and the closed form of P(20) agree to {100 * dev:.2f} points at "
               f"most over {len(rows)} designs (sample of {result['settings']['n_samples']}).")
    if "vertex" in ans:
        v = ans["vertex"]
        names = result["settings"]["block_names"]
        small = [b for b, n in enumerate(names) if not n.startswith("(14)")]
        tiny = np.abs(np.concatenate([np.asarray(a["block_worst_vertex"])[small]
                                      for a in (ell, v)]))
        out.append(
            f"How far inside (13)–(15): the ellipsoid's answer has P(13–15) = "
            f"{_pct(ell['p13_15'])} and a uniform margin −max λ̄ = "
            f"{ell['margin_vertices']:.3g} at Δ = ±1, the vertex SDP's "
            f"{v['margin_vertices']:.3g}: by eigenvalues the two are as far inside (the λ̄ of "
            f"the (13) and (15) blocks lie in {tiny.min():.1e} … {tiny.max():.1e} in magnitude "
            f"at both, plant coordinates), yet P(20) is {_pct(ell['p20'])} against "
            f"{_pct(v['p20'])}.")
        if ell.get("gains") and v.get("gains"):
            out.append(
                "Why: Cmq enters A through one entry, ΔA = σ·u vᵀ, so (20)'s Δ-part is "
                "σ(v̄ (Pū)ᵀ + (Pū) v̄ᵀ) and (20) tolerates |Δ| ≲ 1/(σ√(v̄ᵀHv̄·(Pū)ᵀH(Pū))), "
                "H = (−F0)⁻¹ the inverse of (20) at Δ = 0. v̄ᵀHv̄ is alike at both answers "
                f"({_gain_range(ell, 'state')} vs {_gain_range(v, 'state')}), but "
                f"(Pū)ᵀH(Pū) is {_gain_range(ell, 'lyapunov')} at the ellipsoid's answer "
                f"against {_gain_range(v, 'lyapunov')} at the vertex SDP's: (20) at Δ = 0 is "
                "nearly singular along P·u, the direction through which Cmq perturbs it. "
                f"Its narrowest Δ interval is {_narrowest(ell)}.")
    if result["segment"]:
        seg = result["segment"]
        first = next((r["t"] for r in seg if r["p20"] >= PAPER_P20), None)
        low = min(r["p13_15"] for r in seg)
        out.append(
            "Along the segment to the vertex answer P(13–15) stays "
            + ("at 100 %" if low == 1.0 else f"at {_pct(low)} or more") + " while P(20) climbs "
            + ", ".join(f"{_pct(r['p20'])} (t = {r['t']:g})" for r in seg[:4])
            + (f"; it passes the paper's {_pct(PAPER_P20)} by t = {first:g}."
               if first is not None else "."))
    marg = [r for r in result["margins"] if "p20" in r]
    if marg:
        lam = np.abs(np.asarray(ell["block_worst_vertex"]))
        text = ("A uniform margin F ≺ −τI (same seed): "
                + ", ".join(f"τ = {r['tau']:g} → {_pct(r['p20'])}" for r in marg))
        if result["seeds"]:
            text += "; over the other seeds: " + ", ".join(
                f"τ = {t:g} → {_spread([r for r in result['seeds'] if r['tau'] == t])}"
                for t in sorted({r["tau"] for r in result["seeds"]}))
        text += (f". At the ellipsoid's answer the blocks' λ̄ at Δ = ±1 range over "
                 f"{lam.min():.2g} … {lam.max():.2g} in magnitude (plant coordinates), so one τ "
                 "of the size the smallest allow is negligible for the others.")
        bad = [r["tau"] for r in result["vertex_margins"] if not r["success"]]
        if bad:
            text += (f" With τ ≥ {min(bad):g} the vertex SDP finds no robust point within "
                     "radius 10⁴: larger uniform margins are not available.")
        out.append(text)
    gam = [*result["lmi_gamma"], *result["controller_gamma"]]
    if gam:
        parts = [f"LMIs at {r['factor']:g}·γ → {_pct(r['p20'])}" for r in result["lmi_gamma"]
                 if "p20" in r]
        parts += [f"controller at {r['factor']:g}·γ → {_pct(r['p20'])}"
                  for r in result["controller_gamma"]]
        out.append("A γ gap between LMIs and controller: " + ", ".join(parts)
                   + f" (the paper: {_pct(PAPER_P20)}).")
    fac = list(result["factorisation"].values())
    if fac:
        spread = max(r["p20_exact"] for r in fac) - min(r["p20_exact"] for r in fac)
        out.append(f"The factorisation M Nᵀ = I − RS does not matter: P(20) = "
                   f"{_pct(fac[0]['p20'])} for all {len(fac)} (exact values within "
                   f"{100 * spread:.2f} points: a controller-state change x_k → T x_k is a "
                   "congruence of (20)).")
    if result["start"]:
        parts = []
        for r in result["start"]:
            c, e = r["centre"], r["ellipsoid"]
            parts.append(
                f"at γ_c = {r['gamma_centre']:.4g} the point itself has P(13–15) = "
                f"{_pct(c['p13_15'])}, P(20) = {_pct(c['p20'])}, and Algorithm 1 from it stops "
                f"{e['status']} after {e['iterations']:,} samples and {e['updates']:,} updates "
                f"with P(13–15) = {_pct(e['p13_15'])}, P(20) = "
                + (_pct(e["p20"]) if "p20" in e else "–"))
        out.append(
            "Starting Algorithm 1 from the interior of the nominal LMIs (Clarabel's solution "
            "of (13)–(15) at Δ = 0 and a fixed γ_c, no objective) instead of the nominal "
            "optimum: " + "; ".join(parts) + f" (the paper: {_pct(PAPER_P13_15)} and "
            f"{_pct(PAPER_P20)}). The nominal optimum, the paper's x(0), has eig(RS) − 1 = "
            + ", ".join(f"{v:.1e}" for v in ans["nominal"]["coupling"][:3])
            + " (on the coupling boundary of (15)), and Algorithm 1 stops at the first "
            "probabilistic solution it meets on its way in from there.")
    return out
