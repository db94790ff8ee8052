"""``hinfsyn``: the one call from a plant to a verified induced-L2 (H∞) controller.

Two paths. For one regular plant (D12 of full column rank, D21 of full row rank; no grid,
basis, uncertainty or radius) the **Riccati path** comes first (`robustlmi.lpv.riccati`):
γ_min by bisection on SLICOT's SB10AD to relative 1e-6, cross-checked by the independent
norm its controller achieves, and the controller at ``backoff · γ_min`` verified the same
way; O(n³) per level, so 100 states take seconds. Where it does not apply, or its answer
fails a check, the **LMI path** runs (``result.path`` says which answered).

The LMI path, for a single plant or a gridded LPV plant (one Lyapunov pair (R, S)):

1. **min γ** subject to (13)-(15) (`robustlmi.lpv.nominal_hinf`, states balanced; one
   Clarabel solve of the compiled data), its pair checked in the plant's coordinates and,
   where it misses the check by the solver's tolerance, certified by a scaled pair at a
   level at most 1e-4 higher (no SDP). Where that pass has not converged (Clarabel
   stalled with ill-conditioned R, S, or the pair fails the check), again in *balanced
   coordinates* of the previous pair (``R̃ = S̃ = Σ``, `robustlmi.lpv.balancing_transform`)
   with the level brought to about 1: singular problems, whose infimum is approached as
   R → 0 or S → ∞ along some directions, reach the optimum only in such coordinates.
   ``gamma_min`` is the smallest level whose pair passes the NumPy check of (13)-(15) in
   the plant's coordinates (a feasibility solve slightly above the best uncertified
   point certifies it where no pass passed).
2. **back-off**: at ``γ = backoff · gamma_min`` first the optimum pair scaled by
   ``γ / gamma_min`` (strictly feasible there, no SDP); where its controllers fail the
   check or are stiff, an interior pair is found (largest common margin of (13)-(15)
   with R̃, S̃ bounded), far from the coupling boundary where ``I - RS`` is singular and
   the controller stiff.
3. **controller** at every grid point (`robustlmi.lpv.synthesize_controller`):
   the paper's (16)-(18) for regular plants with D11 = 0, else the closed-loop LMI (20)
   with P fixed (any D11, D12/D21 of any rank, nonzero D_k); controls and measurements
   are normalised first and the controller mapped back; D22 ≠ 0 by loop shifting.
4. **verification** in the plant's own coordinates: every frozen closed loop is stable
   with an independently computed H∞ norm ≤ γ (1 + verify_rtol)
   (`robustlmi.lpv.verify_controller`).

With a parameter-dependent Lyapunov function ``R(ρ) = Σ f_k(ρ) R_k`` and rate bounds
(the ``basis`` and ``rate_bounds`` arguments) the same steps run on the coefficients
``R_k, S_k``: the LMIs hold at each grid point and rate vertex
(`robustlmi.lpv.hinf_lmis`), balancing uses the grid average of the pair, and the
controller at each point solves the closed-loop LMI at every rate vertex, its A_k
depending on ρ̇ (`robustlmi.lpv.LPVController`).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import cvxpy as cp
import numpy as np
from threadpoolctl import threadpool_limits

from .. import limits
from .. import status as st
from ..checks import as_bool, check_size, positive_float
from ..errors import InputError, SolverError, TooLargeError
from ..problem import InaccurateSolutionWarning, RobustLMI
from . import riccati
from .closedloop import ControllerCheck, closed_loop_matrices, verify_controller
from .conditioning import Conditioning, balancing_transform, state_scaling
from .continuum import Refinement, design_over_continuum
from .controller import METHODS, LPVController, synthesize_controller
from .lyapunov import LyapunovBasis, lyapunov_basis
from .norms import hinf_norm
from .parametric import ParametricPlant
from .plant import (
    GriddedPlant,
    PlantsLike,
    as_gridded,
    check_distinct_points,
    check_synthesis_plant,
)
from .reconstruction import CouplingFactors, is_regular
from .synthesis import (
    COUPLING_WEIGHT,
    DEFAULT_SOLVER_OPTIONS,
    NominalHinfResult,
    clarabel_nominal,
    diagnose_infeasible,
    hinf_lmis,
    interior_affine,
    lmi_max_eigenvalues,
    nominal_hinf,
    solve_psd,
)


@dataclass
class HinfsynResult:
    """Result of `hinfsyn`.

    Attributes
    ----------
    gamma_min : float or None
        The LMI optimum: the smallest level at which (13)-(15) were found feasible,
        checked in the plant's coordinates (induced L2 gain, units of e over d).
    gamma : float or None
        The level the controller is built for, ``backoff * gamma_min``.
    status : str
        ``"optimal"`` (min γ solved to full accuracy and the controller verified),
        ``"optimal_inaccurate"`` (verified, but min γ only to reduced accuracy),
        ``"verification_failed"`` (a controller was built but a closed loop is unstable
        or exceeds γ (1 + verify_rtol)), or the solver's failure word
        (``"infeasible"`` ...: the message says why, e.g. an unstabilizable mode).
    success : bool
        `robustlmi.status.is_success` of ``status``. ``"optimal_inaccurate"`` counts
        as success: the optimum is then known only to Clarabel's reduced tolerances, but
        the pair behind ``gamma_min`` passed the NumPy check of (13)-(15) in the plant's
        coordinates (so ``gamma_min`` is a certified achievable level, at most slightly
        above the optimum) and the controller passed the independent closed-loop check.
        What a user needs — a controller whose loop provably meets ``gamma`` — holds; a
        `robustlmi.problem.InaccurateSolutionWarning` says how to tighten γ_min.
    message : str
        What happened, step by step.
    path : str or None
        ``"riccati"`` (bisection on SLICOT's SB10AD, `robustlmi.lpv.riccati`) or
        ``"lmi"`` (LMIs (13)-(15)): the path that produced the answer. On the Riccati path
        R, S, R_min, S_min, passes and conditioning are not computed (None / empty).
    index_grid : bool
        True when a plain list of plants was given without ``grid=``: the controller is
        scheduled on the index 0, ..., m-1 (an `IndexGridWarning` was issued).
    controller : LPVController or None
        The controller (``.statespace(rho)`` gives a ``control.StateSpace``,
        ``.iosystem()`` a scheduled python-control system).
    closed_loop_norms : ndarray or None
        Independently computed H∞ norm of the closed loop at every grid point (Δ = 0).
    verified : bool or None
        Every closed loop stable with norm ≤ γ (1 + verify_rtol).
    controller_pole_max : float or None
        The controller's fastest pole over the grid [rad/s].
    closed_loop_pole_max : float or None
        The closed loops' fastest pole over the grid [rad/s].
    R, S : ndarray or None
        The pair the controller is built from (level γ, plant coordinates): (n_x, n_x), or
        the coefficients R_k, S_k, shape (K, n_x, n_x), with a basis.
    R_min, S_min : ndarray or None
        The pair certifying ``gamma_min`` (same shapes).
    lyapunov : LyapunovBasis or None
        The basis and rate bounds used (None: constant R, S).
    infimum_attained : bool or None
        False when ``gamma_min`` is at the solver's resolution of zero (relative to the
        plant's own gain scale): the infimum is then 0 and not attained; any γ > 0 is
        achievable with gains growing as γ → 0.
    method : str or None
        ``"formulas"`` ((16)-(18)) or ``"lmi"`` (closed-loop LMI) — the reconstruction used.
    backoff : float
        The back-off factor.
    passes : list of NominalHinfResult
        The min-γ solves (plant coordinates, then balanced coordinates where pass 1 had not
        converged), and the certification solve's result where one ran.
    conditioning : Conditioning or None
        The coordinates of steps 2-3.
    check : ControllerCheck or None
        The verification details.
    seconds : dict
        Wall time of each step.
    refinement : Refinement or None
        A ParametricPlant's adaptive refinement (``refine=True``): grid growth, γ per
        round and the continuum certificate.
    """

    gamma_min: float | None
    gamma: float | None
    status: str
    success: bool
    message: str
    controller: LPVController | None = None
    closed_loop_norms: np.ndarray | None = None
    verified: bool | None = None
    controller_pole_max: float | None = None
    closed_loop_pole_max: float | None = None
    R: np.ndarray | None = None
    S: np.ndarray | None = None
    R_min: np.ndarray | None = None
    S_min: np.ndarray | None = None
    infimum_attained: bool | None = None
    method: str | None = None
    backoff: float = 1.02
    passes: list[NominalHinfResult] = field(default_factory=list)
    conditioning: Conditioning | None = None
    check: ControllerCheck | None = None
    seconds: dict = field(default_factory=dict)
    lyapunov: LyapunovBasis | None = None
    refinement: Refinement | None = None
    path: str | None = None
    index_grid: bool = False


def _representative(R: np.ndarray, S: np.ndarray, basis: LyapunovBasis | None):
    """One pair standing for the whole grid (the pair itself, or the grid average)."""
    if basis is None:
        return R, S
    return basis.mean(R), basis.mean(S)


def _largest_eig(M: np.ndarray, basis: LyapunovBasis | None) -> float:
    """λ_max of M, or its largest over the grid points for a parameter-dependent M."""
    mats = [M] if basis is None else basis.at_points(M)
    return max(float(np.linalg.eigvalsh(m)[-1]) for m in mats)


def _gain_scale(gp: GriddedPlant) -> float:
    """A size of the plant's d → e gain, for telling a zero optimum from a small one."""
    scales = []
    for p in gp.nominal():
        a = max(1.0, float(np.linalg.norm(p.A, 2)))
        scales.append(
            max(
                float(np.linalg.norm(p.D11, 2)) if p.D11.size else 0.0,
                float(np.linalg.norm(p.C1, 2) * np.linalg.norm(p.B1, 2)) / a,
            )
        )
    return max(scales) if scales else 1.0


_ZERO_RESOLUTION = 1e-6  # gamma_min below this times the gain scale counts as an infimum 0


def _in_plant_coordinates(
    gp, res: NominalHinfResult, cond: Conditioning, basis=None
) -> NominalHinfResult:
    """A min-γ result mapped back to the plant's coordinates and checked there."""
    if res.R is None:
        return res
    R, S = cond.pair_to_original(res.R, res.S)
    gamma = cond.gamma_to_original(res.gamma)
    lam = lmi_max_eigenvalues(gp, R, S, gamma, basis=basis)
    ok = bool(np.all(lam < 0))
    sdp_status = res.sdp.status if res.sdp is not None else res.status
    return NominalHinfResult(
        gamma=gamma,
        R=R,
        S=S,
        status=sdp_status if ok else st.VERIFICATION_FAILED,
        success=res.success and ok,
        message=res.message,
        verified=ok,
        lmi_max_eigenvalues=lam,
        radius_active=res.radius_active,
        margin=res.margin,
        radius=res.radius,
        scaling=res.scaling,
        coupling_min_eig=res.coupling_min_eig,
        sdp=res.sdp,
    )


_RESOLVE_MARGINS = False  # balanced passes: no re-solves with raised margins (see _min_gamma)
_FIRST_RADII = (None, 1e4, 1e2, 1e6)  # pass 1 without a radius, else with these
_MAX_PASSES = 4  # min-γ solves: plant coordinates, then balanced ones
_PASS_GAIN = 1e-4  # a balanced pass that lowers γ by less than this ends the passes
_CERTIFY_STEPS = (1e-6, 1e-5, 1e-4, 1e-3, 3e-3)  # relative raises of γ tried to certify a pair


def _certify(
    gp, res: NominalHinfResult, limit: float, opts, basis=None, scaled: bool = True
) -> NominalHinfResult | None:
    """A certified pair at ``γ (1 + δ)`` for the smallest δ that works, below ``limit``.

    The solver's point at γ may violate (13)-(15) by its tolerance; a feasibility solve
    at a slightly higher level, in balanced coordinates of that point, returns an
    interior pair that passes the check in the plant's coordinates. Where it fails the
    check by a little, a scaled pair (`_scaled_certificate`, γ higher by at most 1e-4
    relative, no SDP) is tried before the next δ (``scaled=False``: not).
    """
    try:
        pair = _representative(res.R, res.S, basis)
        cond = Conditioning.build(gp, balancing_transform(*pair), res.gamma)
    except InputError:
        return None
    gp_c = cond.gridded(gp)
    for step in _CERTIFY_STEPS:
        gamma = res.gamma * (1.0 + step)
        if gamma >= limit:
            return None
        lmis = hinf_lmis(gp_c, cond.gamma_to_conditioned(gamma), uncertain=False, basis=basis)
        sdp = clarabel_nominal(RobustLMI(lmis.blocks), None, 1e-9, opts)
        if not sdp.success:
            continue
        R, S = cond.pair_to_original(*lmis.values(sdp.variables))
        lam = lmi_max_eigenvalues(gp, R, S, gamma, basis=basis)
        found = NominalHinfResult(
            gamma=gamma,
            R=R,
            S=S,
            status=st.OPTIMAL_INACCURATE,  # a certified upper bound, not the optimum
            success=True,
            message=f"certified at γ·(1 + {step:.0e}) by a feasibility solve",
            verified=bool(np.all(lam < 0)),
            lmi_max_eigenvalues=lam,
            margin=1e-9,
        )
        if scaled and not found.verified:
            found = _scaled_certificate(gp, found, basis)
        if found.verified and found.gamma < limit:
            found.sdp = sdp
            return found
    return None


def _certify_loose(gp, results: list, opts, basis=None, scaled: bool = True) -> None:
    """Certify the uncertified passes below every certified one, lowest γ first.

    The first that `_certify` turns into a certified pair is appended to
    ``results``. On COMPleib HE1 (D21 = 0) pass 1 stops at 0.0757, 2.8 % above the
    optimum, with a pair that fails the check; the balanced passes reach 0.07363, and
    where they too fail the check (the solver's accuracy differs between machines) the
    lowest one is certified at a slightly higher level, else the next, else pass 1.
    """
    certified = [r.gamma for r in results if r.verified]
    limit = min(certified) if certified else np.inf
    loose = [r for r in results if r.R is not None and not r.verified and r.gamma < limit]
    for candidate in sorted(loose, key=lambda r: r.gamma):
        extra = _certify(gp, candidate, limit, opts, basis, scaled)
        if extra is not None:
            results.append(extra)
            return


_SCALE_STEPS = (1e-6, 1e-5, 1e-4)  # relative raises c - 1 of the scaled certificate
_TIGHT_STEP = 1e-6  # a certificate this close to the solver's point: the point is accurate
_SMALL_GAMMA = 1e-3  # pass 1 below this times the gain scale: balance (an infimum 0?)
_WELL_CONDITIONED = 1e5  # largest cond(R), cond(S) with which a stalled pass may stop


def _condition(res: NominalHinfResult) -> float:
    """The largest condition number of R and S (of their coefficients with a basis)."""
    mats = np.concatenate([np.reshape(M, (-1, *M.shape[-2:])) for M in (res.R, res.S)])
    return max(float(np.linalg.cond(M)) for M in mats)


def _scaled_pairs(R, S, c: float):
    """The pairs certified at ``c γ`` (c > 1) from a pair at γ: (cR, cS), (R, cS), (cR, S)."""
    return ((c * R, c * S), (R, c * S), (c * R, S))


def _scaled_certificate(gp, res: NominalHinfResult, basis=None, max_step=_SCALE_STEPS[-1]):
    """``res``, or where its pair fails the check, a scaled pair at ``c γ`` that passes it.

    For ``c > 1``, at level ``c γ``: (13) at R is (13) at (R, γ) plus ``-(c - 1) γ I`` in
    its e- and d-blocks, and at ``c R`` it is congruent (by ``diag(I/√c, I/√c, √c I)``,
    which commutes with N_R) to (13) at (R, γ) plus ``-(c² - 1) γ I`` in its d-block; (14)
    alike (at ``c S`` by ``diag(I/√c, I/√c, √c I)`` on its x-, d-, e-blocks, which adds
    ``-(c² - 1) γ I`` to the e-block); and (15) only gains: ``[[cR, I], [I, S]] ⪰ [[R, I],
    [I, S]]``. So each of the pairs of `_scaled_pairs` satisfies every LMI the solver's
    point satisfies, and small violations (its tolerance) in those directions disappear.
    Tried for c - 1 in `_SCALE_STEPS` up to ``max_step`` (NumPy only, no SDP); γ rises by at
    most that. The LMIs are linear in the coefficients of a parameter-dependent pair, so
    the same holds for them.
    """
    if res.R is None or res.verified:
        return res
    for step in (s for s in _SCALE_STEPS if s <= max_step):
        c = 1.0 + step
        for R, S in _scaled_pairs(res.R, res.S, c):
            lam = lmi_max_eigenvalues(gp, R, S, c * res.gamma, basis=basis)
            if np.all(lam < 0):
                return replace(
                    res,
                    gamma=c * res.gamma,
                    R=R,
                    S=S,
                    status=res.sdp.status if res.sdp is not None else st.OPTIMAL_INACCURATE,
                    success=True,
                    message=res.message + f"; certified at γ·(1 + {step:.0e}) by a scaled pair",
                    verified=True,
                    lmi_max_eigenvalues=lam,
                )
    return res


def _certified(gp, res: NominalHinfResult, basis=None) -> tuple[NominalHinfResult, bool]:
    """A pass's result certified where scaling allows, and whether min γ may stop there.

    It may stop (no further balanced pass: the measured check that saves those SDPs) when
    Clarabel met its full tolerances (``optimal``) and the pair, or a scaled pair at
    ``γ (1 + 1e-4)`` at most, passes the check of (13)-(15) in the plant's coordinates; or,
    where it stalled (``optimal_inaccurate``), when the pair or a scaled pair at
    ``γ (1 + 1e-6)`` at most passes it and R and S are well conditioned (condition numbers
    ≤ 1e5); and γ is not small against the plant's gain scale (an infimum 0 is recognised
    only after the balanced passes drive γ to zero). Singular plants, whose optimum is
    approached as R → 0 or S → ∞ along some directions, stall short of it: COMPleib HE1
    and AC7 (and the badly scaled ROT) with a point that fails the check by far more, a
    D21 = 0 plant of the tests (seed 2) with one that passes it but has cond(R) = 6e7,
    1.7e-4 above the balanced pass.
    """
    tight = _scaled_certificate(gp, res, basis, max_step=_TIGHT_STEP)
    if tight.verified and _condition(tight) <= _WELL_CONDITIONED:
        out, accurate = tight, True
    else:
        out = _scaled_certificate(gp, res, basis)
        accurate = bool(out.verified) and out.status == st.OPTIMAL
    small = out.gamma is None or out.gamma <= _SMALL_GAMMA * _gain_scale(gp)
    return out, accurate and not small


def _first_pass(gp, radius, opts, basis, every_pass: bool):
    """Pass 1 of min γ in the plant's coordinates (states balanced); returns (result, notes).

    Without a radius, and where that ends with no point, again with the radii of
    `_FIRST_RADII`. One SDP at margin 1e-9 (checked afterwards in the plant's coordinates)
    except with ``every_pass`` or a user's radius: then re-solved with raised margins until
    its check passes (`nominal_hinf`'s ``verify``).
    """
    notes: list[str] = []
    first, tried = None, []
    for trial in (radius,) if radius is not None else _FIRST_RADII:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InaccurateSolutionWarning)
            first = nominal_hinf(
                gp,
                radius=trial,
                solver_options=opts,
                basis=basis,
                verify=every_pass or radius is not None,  # a user's radius: no balanced pass
            )
        tried.append(f"{'no radius' if trial is None else f'radius {trial:g}'}: {first.status}")
        if first.R is not None:
            if trial != radius:
                notes.append(
                    f"pass 1 without a radius ended {tried[0].split(': ')[1]}; it used the "
                    f"radius {trial:g} (the balanced passes that follow are unbounded)"
                )
            break
        if first.status.startswith(st.INFEASIBLE):
            break  # a proof of infeasibility: no radius will help
    if first.R is None:
        first.message = (
            f"min γ subject to (13)-(15) found no solution ({'; '.join(tried)}): "
            + diagnose_infeasible(gp)
        )
    return first, notes


def _balanced_pass(gp, last: NominalHinfResult, opts, basis, notes):
    """min γ in balanced coordinates of ``last``'s pair, checked in the plant's; or None."""
    try:
        pair = _representative(last.R, last.S, basis)
        cond = Conditioning.build(gp, balancing_transform(*pair), last.gamma)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InaccurateSolutionWarning)
            res = nominal_hinf(
                cond.gridded(gp),
                radius=None,
                scale=False,
                solver_options=opts,
                basis=basis,
                verify=_RESOLVE_MARGINS,
            )
    except (InputError, np.linalg.LinAlgError) as exc:
        notes.append(f"balanced pass skipped ({exc})")
        return None
    return _in_plant_coordinates(gp, res, cond, basis)


def _min_gamma(
    gp: GriddedPlant, radius, opts, basis=None, *, every_pass: bool = False
) -> tuple[list, int | None, list[str]]:
    """The min-γ passes; returns (passes, index of the best certified pass, notes).

    Pass 1 (`_first_pass`); a pass whose pair fails the check in the plant's coordinates
    is certified by scaling where that works (`_scaled_certificate`, no SDP). Where pass 1
    may stop (`_certified`) it is the answer: one SDP. Otherwise (and only without a
    radius) up to three passes follow, each in balanced coordinates of the previous pair,
    while they lower γ by more than 1e-4, and until one may stop at full accuracy
    (``optimal``: on COMPleib ROT a stalled pass 2 is 8e-4 above the optimum, pass 4
    1e-4). The best uncertified point, when lower than every certified one, is certified
    at a slightly higher level (`_certify`, an SDP). ``every_pass=True`` is the path this
    replaced (pass 1 re-solved with raised margins until its check passes, no scaled
    certificates, the balanced passes until they stop gaining), kept for the tests that
    compare the two.
    """
    first, notes = _first_pass(gp, radius, opts, basis, every_pass)
    ref = gp.plants[0].nominal
    identity = Conditioning.identity(ref.n_x, ref.n_u, ref.n_y)
    results = [_in_plant_coordinates(gp, first, identity, basis)]
    done = radius is not None
    if not every_pass:
        results[0], stop = _certified(gp, results[0], basis)
        done = done or stop
    while not done and len(results) < _MAX_PASSES and results[-1].R is not None:
        last = results[-1]
        res = _balanced_pass(gp, last, opts, basis, notes)
        if res is None:
            break
        stop = False
        if not every_pass:
            res, stop = _certified(gp, res, basis)
            stop = stop and res.status == st.OPTIMAL  # a stalled pass may gain in the next
        results.append(res)
        gain = res.gamma is not None and res.gamma <= last.gamma * (1.0 - _PASS_GAIN)
        done = stop or not gain  # converged, or balancing has stopped gaining
    _certify_loose(gp, results, opts, basis, scaled=not every_pass)
    ok = [i for i, r in enumerate(results) if r.verified]
    best = min(ok, key=lambda i: results[i].gamma) if ok else None
    return results, best, notes


_FAR_ABOVE = 2.0  # a design level this far above γ_min gets its own reference pair


def _feasible_pair(gp: GriddedPlant, gamma: float, opts, fallback, basis=None):
    """A pair feasible for (13)-(15) at γ (states balanced, no objective), else ``fallback``."""
    t = state_scaling(gp)
    lmis = hinf_lmis(gp, gamma, uncertain=False, scaling=t, basis=basis)
    sdp = clarabel_nominal(RobustLMI(lmis.blocks), None, 1e-9, opts)
    if not sdp.success:
        return fallback
    R, S = lmis.unscale(*lmis.values(sdp.variables))
    if not np.all(lmi_max_eigenvalues(gp, R, S, gamma, basis=basis) < 0):
        return fallback
    return R, S




_MARGIN_OBJECTIVE = 1e2
"""Scale of the interior pair's objective (max t as min -100 t). With min -t Clarabel ends
``optimal`` short of the largest margin where the conditioned pair is large (its bound
1e4): on MIXSENS at t = 0.01725 (0.01692 through CVXPY) against 0.019608, on AC4 0.01805
against 0.01966, on HE1 and ROT 1.7 and 2.8 % short; scaled by 10² it ends at the largest
margin to 1e-4 (MIXSENS, AC4, AC2, HE2, DIS4, the grid examples: the same t as with 10³
and 10⁴), in fewer iterations; 10³ makes Clarabel fail (NumericalError) on AC3."""


def _interior_pair(
    gp_c: GriddedPlant, gamma_c: float, bound: float, opts, basis=None, through_cvxpy=False
):
    """A pair well inside (13)-(15) at γ̃, with R̃, S̃ ≼ bound·I (conditioned coordinates).

    First the largest t with (13), (14) ≼ -t I and ``[[R, c I], [c I, S]] ⪰ 0`` for
    ``c = 1 + 10 t`` (so that ``R S ⪰ c² I``: I - RS stays far from singular in relative
    terms); then, at half those margins, the pair of least trace (moderate R, S give
    moderate controller gains). With a parameter-dependent pair, the coupling and the
    bound hold at every grid point and the trace is summed over the grid. Both SDPs go to
    Clarabel directly from the first's blocks' data, assembled from the plant matrices
    (`robustlmi.lpv.synthesis.interior_affine`; the second imposes the margin blocks
    only, with t held at half the first's optimum);
    ``through_cvxpy=True`` solves the same blocks and objectives through CVXPY (the path
    this replaced, kept for the tests).
    """
    lmis = hinf_lmis(gp_c, gamma_c, uncertain=False, basis=basis)
    parts = _InteriorParts.build(lmis, basis)
    t = cp.Variable(name="t")
    if through_cvxpy:
        problem = parts.margin_blocks(t)
        problem += [M << bound * parts.eye for pair in parts.pairs for M in pair]
        problem.append(cp.reshape(t, (1, 1), order="F") << 1.0)
    else:  # the same blocks' data from the plant matrices, for both SDPs
        problem = interior_affine(gp_c, lmis, bound, t)
    margins = range(len(parts.blocks) + len(parts.pairs))
    status, values = solve_psd(problem, -_MARGIN_OBJECTIVE * t, opts, "interior pair",
                               through_cvxpy=through_cvxpy)
    t_best = float(values[t]) if values is not None else -np.inf
    if not st.is_success(status) or t_best <= 0:
        raise SolverError(f"no interior pair at the backed-off level ({status})")
    R_best, S_best = lmis.values(values)
    half = 0.5 * t_best
    trace = sum(cp.trace(R) + cp.trace(S) for R, S in parts.pairs)
    try:
        status, values = solve_psd(problem, trace, opts, "interior pair",
                                   only=margins, fixed={t: half},
                                   through_cvxpy=through_cvxpy)
        if st.is_success(status):
            R_best, S_best = lmis.values(values)
    except SolverError:
        pass  # keep the first pair (larger margins)
    sym = lambda M: 0.5 * (M + np.swapaxes(M, -1, -2))  # noqa: E731
    return sym(np.asarray(R_best)), sym(np.asarray(S_best)), t_best


@dataclass(frozen=True)
class _InteriorParts:
    """What the interior-pair SDPs share: (13), (14) as ``expr ⪰ 0`` and the pairs per point."""

    blocks: list
    pairs: list
    eye: np.ndarray

    @classmethod
    def build(cls, lmis, basis) -> _InteriorParts:
        blocks = [  # each block is expr ⪰ 0, expr = -F
            blk.args[0]
            for blk, name in zip(lmis.blocks, lmis.names, strict=True)
            if not name.startswith("(15)")
        ]
        if basis is None:
            pairs = [(lmis.R, lmis.S)]
        else:
            pairs = [(basis.combine(lmis.Rs, j), basis.combine(lmis.Ss, j))
                     for j in range(basis.n_points)]
        return cls(blocks, pairs, np.eye(lmis.R.shape[0]))

    def margin_blocks(self, t) -> list:
        """(13), (14) ⪰ t I and the coupling ``[[R, c I], [c I, S]] ⪰ 0``, c = 1 + 10 t."""
        c = 1.0 + COUPLING_WEIGHT * t
        return [e >> t * np.eye(e.shape[0]) for e in self.blocks] + [
            cp.bmat([[R, c * self.eye], [c * self.eye, S]]) >> 0 for R, S in self.pairs
        ]


def _design_pair(gp, cond, gamma, bound, opts, fallback, basis=None):
    """The pair the controller is built from, and a note on how it was found.

    An interior pair in the coordinates ``cond`` (`_interior_pair`); if that fails,
    one in balanced coordinates of a feasible pair at γ (`_feasible_pair`), or that
    feasible pair itself; the optimum pair ``fallback`` only as the last resort.
    """
    try:
        R_i, S_i, margin = _interior_pair(
            cond.gridded(gp), cond.gamma_to_conditioned(gamma), bound, opts, basis
        )
        R, S = cond.pair_to_original(R_i, S_i)
        return R, S, f"interior pair at γ = {gamma:.8g} (margin {margin:.3g})"
    except SolverError as exc:
        first = str(exc)
    feasible = _feasible_pair(gp, gamma, opts, None, basis)
    if feasible is None:
        R, S = fallback
        return R, S, f"{first}; no feasible pair at γ either: the optimum pair is used"
    try:
        c2 = Conditioning.build(gp, balancing_transform(*_representative(*feasible, basis)), gamma)
        R_c, S_c = c2.pair_to_conditioned(*feasible)
        b2 = max(_largest_eig(R_c, basis), _largest_eig(S_c, basis))
        R_i, S_i, margin = _interior_pair(
            c2.gridded(gp), c2.gamma_to_conditioned(gamma), b2, opts, basis
        )
        R, S = c2.pair_to_original(R_i, S_i)
        return R, S, f"{first}; interior pair from a feasible one at γ (margin {margin:.3g})"
    except (SolverError, InputError):
        R, S = feasible
        return R, S, f"{first}; a feasible pair at γ is used"


def _controller(gp, cond, R, S, gamma, method, basis=None) -> LPVController:
    """Controller built in the coordinates ``cond`` from the plant's (R, S), mapped back."""
    gp_c = cond.gridded(gp)
    R_c, S_c = cond.pair_to_conditioned(R, S)
    gamma_c = cond.gamma_to_conditioned(gamma)
    ctrl_c = synthesize_controller(gp_c, R_c, S_c, gamma_c, method=method, basis=basis)
    mats = [
        cond.controller_to_original(ctrl_c.A[j], ctrl_c.B[j], ctrl_c.C[j], ctrl_c.D[j])
        for j in range(gp.n_points)
    ]
    A, B, C, D = (np.stack(m) for m in zip(*mats, strict=True))
    factors = None
    if ctrl_c.factors is not None:
        M, N = cond.factors_to_original(ctrl_c.factors.M, ctrl_c.factors.N)
        factors = CouplingFactors.from_factors(M, N)
    ref = gp.plants[0].nominal
    return LPVController(
        gp.points,
        A,
        B,
        C,
        gp.names,
        gamma=gamma,
        factors=factors,
        D=D,
        input_names=ref.y_names,
        output_names=ref.u_names,
        rate_A=ctrl_c.rate_A,  # A_k is not changed by the control/measurement scaling
        rate_bounds=ctrl_c.rate_bounds,
    )


PATHS = ("auto", "riccati", "lmi")
"""Values of ``hinfsyn(path=)``."""


@dataclass(frozen=True)
class _Settings:
    """The checked options of one `hinfsyn` call."""

    backoff: float
    gamma: float | None
    radius: float | None
    method: str
    verify_rtol: float
    opts: dict
    path: str
    progress: bool


def _settings(backoff, gamma, radius, method, verify_rtol, solver_options, path, progress):
    """Check hinfsyn's options at the boundary, before any work."""
    backoff = positive_float("backoff", backoff)
    if backoff < 1.0:
        raise InputError(f"backoff must be >= 1; got {backoff!r}")
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    if path not in PATHS:
        raise InputError(f"path must be one of {', '.join(PATHS)}; got {path!r}")
    return _Settings(
        backoff=backoff,
        gamma=None if gamma is None else positive_float("gamma", gamma),
        radius=None if radius is None else positive_float("radius", radius),
        method=method,
        verify_rtol=positive_float("verify_rtol", verify_rtol),
        opts={**DEFAULT_SOLVER_OPTIONS, **dict(solver_options or {})},
        path=path,
        progress=as_bool("progress", progress),
    )


class IndexGridWarning(UserWarning):
    """A scheduled controller was built on the index grid 0, 1, ..., m-1 of a plain list."""


def design_plant(plants: PlantsLike, *, nmeas=None, ncon=None, grid=None):
    """The one place where hinfsyn normalises its ``plants`` argument.

    Returns ``(gridded plant, index_grid)``; ``index_grid`` is True when a plain list of
    several plants was given without ``grid=``: its grid is then the index 0, ..., m-1.
    Checks that the points are distinct (the controller is scheduled on them), that
    feedback is possible (n_u, n_y ≥ 1), that there is something to bound (n_d, n_e ≥ 1)
    and that the plant has states.
    """
    if grid is not None:
        if isinstance(plants, GriddedPlant):
            raise InputError("grid must not be given with a GriddedPlant (it has its points)")
        gp = as_gridded(plants, nmeas=nmeas, ncon=ncon, grid=grid)
    else:
        gp = as_gridded(plants, nmeas=nmeas, ncon=ncon)
    index_grid = grid is None and not isinstance(plants, GriddedPlant) and gp.n_points > 1
    check_distinct_points(gp.points)
    check_synthesis_plant(gp.plants[0].nominal, "plants" if gp.n_points == 1 else "plants[0]")
    return gp, index_grid


def _guard_size(gp: GriddedPlant, lyap: LyapunovBasis | None) -> None:
    """Refuse a min-γ SDP that `robustlmi.limits` predicts too large, before any work."""
    nom = gp.plants[0].nominal
    n = nom.n_x
    K = 1 if lyap is None else lyap.K
    vertices = 1
    if lyap is not None:
        vertices = max(len(lyap.rate_coefficients(j)) for j in range(gp.n_points))
    k13 = n - nom.n_u + nom.n_e + nom.n_d  # rows of (13) after the projection (upper bound)
    k14 = n - nom.n_y + nom.n_d + nom.n_e
    per_var = K * n * (n + 1) // 2  # entries of R (or S) the state block depends on
    nnz = gp.n_points * vertices * (k13**2 + k14**2) * per_var
    blocks = gp.n_points * (2 * vertices + (0 if lyap is None or lyap.is_constant else 1)) + 1
    check_size(
        f"hinfsyn: min γ over {gp.n_points:,} grid points ({blocks:,} LMI blocks of up to "
        f"{max(k13, k14)} rows, n_x = {n}), {nnz:.3g} coefficient nonzeros",
        nbytes=nnz * limits.SDP_BYTES_PER_NONZERO + blocks * limits.SDP_BYTES_PER_BLOCK,
        seconds=nnz * limits.SDP_SECONDS_PER_NONZERO + blocks * limits.SDP_SECONDS_PER_BLOCK,
    )


class _Steps:
    """A tqdm bar over hinfsyn's steps (total: the steps of the path taken), or nothing."""

    def __init__(self, show: bool, total: int, desc: str):
        self.bar = None
        if show:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="step")

    def done(self, what: str) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(what)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _riccati_controller(gp: GriddedPlant, ctrl) -> LPVController:
    ref = gp.plants[0].nominal
    return LPVController(
        gp.points,
        ctrl.A[None],
        ctrl.B[None],
        ctrl.C[None],
        gp.names,
        gamma=ctrl.gamma,
        D=ctrl.D[None],
        input_names=ref.y_names,
        output_names=ref.u_names,
    )


def _riccati_optimum(plant, notes: list[str]):
    """γ_min by bisection on SB10AD, cross-checked by the norm of its controller, or None."""
    found = riccati.optimum(plant)
    if isinstance(found, str):
        notes.append(f"Riccati path: {found}")
        return None
    gamma_min, top, steps = found
    achieved = hinf_norm(closed_loop_matrices(plant, top.A, top.B, top.C, top.D).statespace())
    rel = achieved / gamma_min - 1.0 if np.isfinite(achieved) else np.inf
    if not abs(rel) <= riccati.OPTIMUM_RTOL:
        notes.append(
            f"Riccati path: SB10AD's optimum {gamma_min:.8g} failed its cross-check (its "
            f"controller there achieves {achieved:.8g})"
        )
        return None
    notes.append(
        f"γ_min = {gamma_min:.8g} (Riccati: {steps} SB10AD calls, bisection to relative "
        f"{riccati.RICCATI_RTOL:.0e}; its controller achieves {achieved:.8g}, {rel:+.1e})"
    )
    return gamma_min


def _riccati_path(gp: GriddedPlant, cfg: _Settings, result: HinfsynResult) -> bool:
    """Fill ``result`` by the Riccati path; False (with notes in the message) if it failed."""
    plant, notes = gp.plants[0].nominal, []
    t0 = time.perf_counter()
    with threadpool_limits(limits=1):  # see robustlmi.lpv.riccati: 5-20x on a shared machine
        gamma_min = _riccati_optimum(plant, notes)
    result.seconds["riccati"] = time.perf_counter() - t0
    if gamma_min is None:
        result.message = "; ".join(notes)
        return False
    gamma = cfg.backoff * gamma_min if cfg.gamma is None else cfg.gamma
    if gamma <= gamma_min:
        result.gamma_min, result.status, result.path = gamma_min, st.INFEASIBLE, "riccati"
        result.message = "; ".join(notes) + f"; gamma = {gamma:.8g} is not above γ_min"
        return True
    ctrl = riccati.sb10ad(plant, gamma)
    if ctrl is None:
        result.message = "; ".join(notes) + f"; SB10AD found no controller at γ = {gamma:.8g}"
        return False
    controller = _riccati_controller(gp, ctrl)
    with threadpool_limits(limits=1):
        check = verify_controller(gp, controller, gamma, rtol=cfg.verify_rtol)
    result.seconds["verify"] = time.perf_counter() - t0 - result.seconds["riccati"]
    if not check.verified:
        result.message = "; ".join(notes) + (
            f"; SB10AD's controller at γ = {gamma:.8g} failed its check (norm {check.worst:.8g})"
        )
        return False
    result.gamma_min, result.gamma, result.path, result.infimum_attained = (
        gamma_min,
        gamma,
        "riccati",
        True,
    )
    _record(result, "riccati", controller, check, notes, st.OPTIMAL)
    return True


def _record(result, method, controller, check, notes, status) -> None:
    """Store the chosen controller, its check and the final status and message."""
    result.controller, result.method, result.check = controller, method, check
    result.closed_loop_norms = check.norms
    result.verified = check.verified
    result.controller_pole_max = check.pole_max
    result.closed_loop_pole_max = check.closed_loop_pole_max
    notes.append(
        f"controller ({method}) verified: closed-loop H∞ norms ≤ {check.worst:.8g} "
        f"(γ = {check.gamma:.8g}), fastest controller pole {check.pole_max:.3g} rad/s"
        if check.verified
        else f"verification FAILED: worst closed-loop norm {check.worst:.8g} > "
        f"γ = {check.gamma:.8g}"
    )
    result.status = status if check.verified else st.VERIFICATION_FAILED
    result.success = st.is_success(result.status)
    result.message = "; ".join(notes)


def _lmi_optimum(gp, cfg: _Settings, lyap, result: HinfsynResult):
    """Step 1 of the LMI path: min γ; returns (optimum pass, design γ, notes) or None.

    None when the call ends here (no certified optimum, an infimum 0 without ``gamma=``,
    or a ``gamma=`` not above the optimum); ``result`` then holds the answer.
    """
    t0 = time.perf_counter()
    passes, best, notes = _min_gamma(gp, cfg.radius, cfg.opts, lyap)
    result.seconds["min_gamma"] = time.perf_counter() - t0
    result.passes, result.status = passes, passes[0].status
    if best is None:
        first = passes[0]
        result.status = first.status if first.gamma is None else st.VERIFICATION_FAILED
        result.message = (
            first.message
            if first.gamma is None
            else "no min-γ solution passed the check of (13)-(15) in the plant's coordinates: "
            + "; ".join(p.message for p in passes)
        )
        return None
    opt = passes[best]
    result.gamma_min, result.R_min, result.S_min = opt.gamma, opt.R, opt.S
    result.infimum_attained = bool(opt.gamma > _ZERO_RESOLUTION * _gain_scale(gp))
    notes.insert(0, f"γ_min = {opt.gamma:.8g} ({opt.status}, pass {best + 1} of {len(passes)})")
    if not result.infimum_attained:
        result.gamma_min = 0.0
        notes.append(
            f"the SDP optimum {opt.gamma:.3g} is zero to the solver's resolution: the infimum "
            "is 0 and not attained (every γ > 0 is achievable, with gains growing without "
            "bound as γ → 0)"
        )
        if cfg.gamma is None:
            result.status = st.NOT_RUN
            result.message = "; ".join(notes) + "; no controller built: pass gamma= the level"
            return None
    gamma = cfg.backoff * opt.gamma if cfg.gamma is None else cfg.gamma
    if gamma <= opt.gamma:
        result.status = st.INFEASIBLE
        result.message = "; ".join(notes) + (
            f"; gamma = {gamma:.8g} is not above γ_min: no controller achieves it"
        )
        return None
    return opt, gamma, notes


def _lmi_pair(gp, cfg: _Settings, lyap, opt, gamma: float, notes: list[str]):
    """Step 2: an interior pair at the design level, and the coordinates to build in.

    The pair is found in balanced coordinates of a reference pair: the optimum's, or for a
    level far above it a feasible pair at that level.
    """
    R_ref, S_ref = opt.R, opt.S
    if gamma > _FAR_ABOVE * opt.gamma:
        R_ref, S_ref = _feasible_pair(gp, gamma, cfg.opts, (R_ref, S_ref), lyap)
    cond = Conditioning.build(gp, balancing_transform(*_representative(R_ref, S_ref, lyap)), gamma)
    R_c, S_c = cond.pair_to_conditioned(R_ref, S_ref)
    bound = max(_largest_eig(R_c, lyap), _largest_eig(S_c, lyap))
    R, S, how = _design_pair(gp, cond, gamma, bound, cfg.opts, (opt.R, opt.S), lyap)
    notes.append(how)
    try:
        cond = Conditioning.build(gp, balancing_transform(*_representative(R, S, lyap)), gamma)
    except InputError:
        pass  # keep the coordinates of the optimum
    return R, S, cond


def _methods_to_try(gp, lyap, method: str) -> list[str]:
    """The reconstructions "auto" builds: formulas (regular, D11 = 0), closed-loop LMI, explicit."""
    if method != "auto":
        return [method]
    if lyap is not None and not lyap.is_constant:
        return ["lmi"]
    regular = all(is_regular(p) and not np.any(p.D11) for p in gp.nominal())
    return (["formulas"] if regular else []) + ["lmi", "explicit"]


def _lmi_controllers(
    gp, cfg: _Settings, lyap, cond, R, S, gamma, notes, pole_limit: float = np.inf
) -> list:
    """Step 3-4: every reconstruction that applies, each checked independently.

    A controller with a pole faster than ``pole_limit`` [rad/s] is left out unchecked
    (the scaled pair's stiffness test: it would be refused whatever its norm).
    """
    candidates = []
    for attempt in _methods_to_try(gp, lyap, cfg.method):
        try:
            ctrl = _controller(gp, cond, R, S, gamma, attempt, lyap)
        except (InputError, SolverError, np.linalg.LinAlgError) as exc:
            notes.append(f"controller ({attempt}) not built: {exc}")
            continue
        if ctrl.pole_magnitude_max() > pole_limit:
            continue
        check = verify_controller(gp, ctrl, gamma, rtol=cfg.verify_rtol)
        candidates.append((attempt, ctrl, check))
        if not check.verified:
            notes.append(
                f"controller ({attempt}) failed its check (worst norm {check.worst:.6g}, "
                f"γ = {gamma:.6g})"
            )
    return candidates


_STIFF = 1e3  # a controller pole this many times the plant's fastest (≥ 1 rad/s) is stiff


def _scaled_pair_controllers(gp, cfg: _Settings, lyap, opt, gamma: float, result) -> list:
    """Verified, non-stiff controllers from the optimum pair scaled by ``c = γ/γ_min``, or [].

    With ``c > 1``, ``(c R, c S)`` satisfies (13)-(15) strictly at ``c γ_min``: (13) at
    ``(c R, c γ)`` is congruent (by ``diag(I/√c, I/√c, √c I)``, which commutes with N_R) to
    (13) at ``(R, γ)`` plus ``-(c² - 1) γ I`` in its d-block, (14) alike, and
    ``[[cR, I], [I, cS]] ≻ 0`` since ``c² R S ⪰ c² I``. This saves the interior-pair SDPs
    where the controllers built from it verify and are not stiff (fastest pole below
    `_STIFF` times the plant's); otherwise ``[]`` and the interior pair is computed.
    """
    c = gamma / opt.gamma
    if not 1.0 < c <= _FAR_ABOVE:
        return []
    R, S = c * opt.R, c * opt.S
    if not np.all(lmi_max_eigenvalues(gp, R, S, gamma, basis=lyap) < 0):
        return []
    t0 = time.perf_counter()
    try:
        cond = Conditioning.build(gp, balancing_transform(*_representative(R, S, lyap)), gamma)
    except InputError:
        return []
    scratch: list[str] = []
    fastest = max(1.0, max(float(np.abs(np.linalg.eigvals(p.A)).max()) for p in gp.nominal()))
    candidates = _lmi_controllers(gp, cfg, lyap, cond, R, S, gamma, scratch, _STIFF * fastest)
    good = [k for k in candidates if k[2].verified and k[2].pole_max <= _STIFF * fastest]
    result.seconds["scaled_pair"] = time.perf_counter() - t0
    if good:
        result.R, result.S, result.conditioning = R, S, cond
    return good


def _lmi_path(gp, cfg: _Settings, lyap, result: HinfsynResult, steps: _Steps) -> None:
    """min γ (13)-(15), an interior pair at the design level, controllers, verification."""
    found = _lmi_optimum(gp, cfg, lyap, result)
    steps.done("min γ")
    if found is None:
        return
    opt, gamma, notes = found
    result.gamma, result.path = gamma, "lmi"
    t1 = time.perf_counter()
    candidates = _scaled_pair_controllers(gp, cfg, lyap, opt, gamma, result)
    if candidates:
        notes.append(f"pair: the optimum's scaled by γ/γ_min = {gamma / opt.gamma:.6g} (no SDP)")
        steps.done("design pair")
    else:
        R, S, cond = _lmi_pair(gp, cfg, lyap, opt, gamma, notes)
        result.R, result.S, result.conditioning = R, S, cond
        result.seconds["interior"] = time.perf_counter() - t1
        steps.done("design pair")
        t2 = time.perf_counter()
        candidates = _lmi_controllers(gp, cfg, lyap, cond, R, S, gamma, notes)
        result.seconds["controller"] = time.perf_counter() - t2
    steps.done(f"controllers at {gp.n_points} points")
    if not candidates:
        result.status = st.VERIFICATION_FAILED
        result.message = "; ".join(notes)
        return
    verified = [c for c in candidates if c[2].verified]
    if verified:  # the verified controller with the slowest fastest pole
        attempt, ctrl, check = min(verified, key=lambda c: c[2].pole_max)
    else:
        attempt, ctrl, check = min(candidates, key=lambda c: c[2].worst)
    _record(result, attempt, ctrl, check, notes, opt.status)


def _warn_inaccurate(result: HinfsynResult) -> None:
    """The toolkit's own warning for a verified result whose min γ was only inaccurate."""
    if result.status != st.OPTIMAL_INACCURATE:
        return
    warnings.warn(
        f"hinfsyn: γ_min = {result.gamma_min:.8g} is certified (its pair passed the check of "
        "(13)-(15) and the controller the independent closed-loop check) but Clarabel met only "
        "its reduced tolerances (optimal_inaccurate), so it may lie slightly above the "
        "optimum. result.success is True and the controller can be used. To try for a "
        "full-accuracy optimum, loosen the tolerances: solver_options={'tol_gap_abs': 1e-8, "
        "'tol_gap_rel': 1e-8, 'tol_feas': 1e-8} (on COMPleib HE1 this ends 'optimal').",
        InaccurateSolutionWarning,
        stacklevel=3,
    )


def hinfsyn(
    plants: PlantsLike,
    *,
    backoff: float = 1.02,
    basis=None,
    rate_bounds=None,
    nmeas: int | None = None,
    ncon: int | None = None,
    gamma: float | None = None,
    radius: float | None = None,
    method: str = "auto",
    verify_rtol: float = 1e-3,
    solver_options: Mapping | None = None,
    grid=None,
    path: str = "auto",
    progress: bool = False,
    refine: bool = False,
    eps: float = 0.99,
    delta: float = 1e-3,
    max_points: int = 64,
    rng=None,
    executor=None,
) -> HinfsynResult:
    """Induced-L2 (H∞) synthesis for any plant: min γ, back-off, controller, verification.

    Parameters
    ----------
    plants : GriddedPlant, GeneralizedPlant, UncertainPlant, control.StateSpace or sequence
        One plant or a gridded LPV plant (uncertain plants are taken at Δ = 0). A
        ``control.StateSpace`` needs ``nmeas`` and ``ncon`` as in ``control.hinfsyn``.
        Any D11, D22 and D12/D21 of any rank. A plain sequence of plants is a gridded LPV
        plant, one plant per grid point, and the controller is *scheduled* on that grid
        (one controller per point, one Lyapunov pair for all): give its scheduling values
        with ``grid=``. Without ``grid=`` the points are the index 0, 1, ..., m-1, an
        `IndexGridWarning` is issued and ``controller.index_grid`` is True. It is
        not a multi-model set with one common controller.
    backoff : float
        The controller is built for ``γ = backoff · gamma_min`` (≥ 1; at 1 the
        controller sits on the boundary and is typically stiff or unreliable).
    basis : None or sequence of (value_fn, gradient_fn)
        None: constant R, S (ρ may vary arbitrarily fast). Else the parameter-dependent
        pair ``R(ρ) = Σ_k f_k(ρ) R_k``, ``S(ρ) = Σ_k f_k(ρ) S_k`` with
        ``value_fn(rho: (s,)) -> float`` and ``gradient_fn(rho) -> (s,)`` (∂f_k/∂ρ_i;
        checked against finite differences at every grid point). (13) and (14) are then
        imposed at every grid point and every vertex of the rate box, with ``-Ṙ`` in (13)
        and ``+Ṡ`` in (14) (``Ṙ = Σ_i ρ̇_i ∂R/∂ρ_i``), and (15) at every grid point; the
        controller's A_k depends on ρ̇ (see `LPVController`). Include the constant
        function: ``(lambda r: 1.0, lambda r: np.zeros(s))``.
    rate_bounds : None or array_like, shape (s, 2)
        One ``(low, high)`` per scheduling variable [units of ρ_i per second], with
        ``low <= 0 <= high``. Required with a basis that varies on the grid; with
        ``basis=None`` it is checked and has no effect (a constant pair does not see ρ̇).
    nmeas, ncon : int, optional
        Numbers of measurements and controls of a StateSpace plant.
    gamma : float, optional
        Build the controller for this level instead of ``backoff · gamma_min`` (it must
        exceed ``gamma_min``; then ``backoff`` is not used). Needed when the infimum is 0
        and not attained (see Notes).
    radius : float or None
        Feasibility radius of the min-γ SDP in the plant's coordinates (as in
        `nominal_hinf`); None (default) = unbounded, with balanced passes where pass 1 has
        not converged (see the module docstring).
    method : {"auto", "formulas", "lmi", "explicit"}
        Controller reconstruction (see `synthesize_controller`). "auto" builds
        every one that applies (the formulas only for regular plants with D11 = 0),
        checks each, and keeps the verified controller with the slowest fastest pole; with
        a parameter-dependent basis "auto" builds the closed-loop LMI one ("lmi"), and
        ``method="formulas"`` the closed-form one (regular plants, D11 = 0), which can be
        rebuilt on a finer grid without an SDP (see `synthesize_controller`). Which
        behaves better between grid points depends on the plant: on LPVTools' rotation
        example the formulas on 37 points keep the loop where the interpolated LMI
        controllers lose it; on the F-16 the formulas controller interpolated entry by
        entry loses the loop at the cell centres, while the same formulas evaluated at ρ
        (`FormulaTable`) keep it there and fly without departing.
    verify_rtol : float
        Slack of the closed-loop check ``norm ≤ γ (1 + verify_rtol)``.
    solver_options : mapping, optional
        Clarabel settings of the min-γ SDPs, merged over
        `robustlmi.lpv.DEFAULT_SOLVER_OPTIONS`.
    grid : array_like, shape (m, s) or (m,), optional
        The scheduling values of a plain sequence of m plants (see ``plants``); with a
        `ParametricPlant`: the design grid (required).
    path : {"auto", "riccati", "lmi"}
        ``"auto"``: the exact Riccati path (`robustlmi.lpv.riccati`: bisection on
        SLICOT's SB10AD, cross-checked by independent closed-loop norms) where it applies
        — one regular plant (D12 full column rank, D21 full row rank), no grid, basis,
        uncertainty, radius or explicit ``method`` — and the LMI path (13)-(15) otherwise
        or when the Riccati answer fails its check (``result.path`` says which ran).
        ``"lmi"``: always the LMI path. ``"riccati"``: only the Riccati path (an
        InputError where it does not apply; status ``"not_run"`` and the reason in the
        message where SB10AD's answer fails its check).
    progress : bool
        Show a tqdm bar over the steps of the path taken.
    refine, eps, delta, max_points, rng, executor :
        With a ParametricPlant: adaptive refinement until
        `robustlmi.lpv.verify_continuum` finds no violation in κ(l, eps, delta)
        samples, or ``max_points`` (see
        `robustlmi.lpv.continuum.design_over_continuum`); the controller is
        evaluated in closed form at any ρ where the reconstruction allows.

    Returns
    -------
    HinfsynResult
        ``.gamma_min``, ``.gamma``, ``.status``, ``.success``, ``.message``,
        ``.controller``, ``.closed_loop_norms`` and more.

    Raises
    ------
    InputError
        For bad arguments (the message names the argument), e.g. a basis whose gradient
        disagrees with its values or rate bounds not of shape (s, 2), ``nmeas=0`` or
        ``ncon=0`` (no feedback), a plant without states, or ``path="riccati"`` where the
        Riccati path does not apply.
    TooLargeError
        When `robustlmi.limits` predicts the min-γ SDP beyond its memory or time
        budget (before any work).

    Notes
    -----
    **Infimum 0, not attained.** For some singular plants every level γ > 0 is
    achievable, with controller gains growing without bound as γ → 0 (e.g. noise-free
    measurement of the state and an unpenalised control: high-gain feedback). The SDP
    optimum is then zero to the solver's resolution (below 1e-6 of the plant's own gain
    scale). ``hinfsyn`` returns ``gamma_min = 0.0``, ``infimum_attained = False``, no
    controller and the status ``"not_run"``, with a message saying so: ``backoff · 0``
    is no level to build for. Pass ``gamma=`` (the level you can accept) to get a verified
    controller. Infima that are positive but not attained (a singular plant whose best
    γ needs infinite gain) are approached to the solver's resolution: ``gamma_min`` is
    then slightly above the infimum and the controller at ``backoff · gamma_min`` exists.
    """
    if isinstance(plants, ParametricPlant):
        options = {"backoff": backoff, "basis": basis, "rate_bounds": rate_bounds,
                   "gamma": gamma, "radius": radius, "method": method,
                   "verify_rtol": verify_rtol, "solver_options": solver_options,
                   "path": path, "progress": progress}
        return design_over_continuum(hinfsyn, plants, grid, options, refine=refine, eps=eps,
                                     delta=delta, max_points=max_points, rng=rng,
                                     executor=executor)
    cfg = _settings(backoff, gamma, radius, method, verify_rtol, solver_options, path, progress)
    gp, index_grid = design_plant(plants, nmeas=nmeas, ncon=ncon, grid=grid)
    lyap = lyapunov_basis(basis, rate_bounds, gp.points, gp.names) if basis is not None else None
    if basis is None and rate_bounds is not None:
        lyapunov_basis(None, rate_bounds, gp.points, gp.names)  # checked; no effect on (R, S)
    why_not = riccati.not_applicable(gp, lyap, cfg.radius, cfg.method)
    if cfg.path == "riccati" and why_not is not None:
        raise InputError(f"path='riccati' does not apply to this call: {why_not}")
    riccati_first = why_not is None and cfg.path != "lmi"
    if not riccati_first:
        _guard_size(gp, lyap)
    if index_grid:
        warnings.warn(
            f"hinfsyn: {gp.n_points} plants were given as a plain list: the controller is "
            f"scheduled on the index grid 0..{gp.n_points - 1}; pass grid= (their scheduling "
            "values) or a GriddedPlant",
            IndexGridWarning,
            stacklevel=2,
        )
    result = HinfsynResult(None, None, st.NOT_RUN, False, "", backoff=cfg.backoff, lyapunov=lyap)
    first = ""
    if riccati_first:
        steps = _Steps(cfg.progress, 1, "hinfsyn (Riccati)")
        done = _riccati_path(gp, cfg, result)
        steps.done("Riccati")
        steps.close()
        if done or cfg.path == "riccati":
            return _finish(result, index_grid)
        try:
            _guard_size(gp, lyap)
        except TooLargeError as exc:
            result.message += f"; the LMI path is not run: {exc}"
            return _finish(result, index_grid)
        first = result.message + "; the LMI path follows: "
    steps = _Steps(cfg.progress, 3, f"hinfsyn (LMI, {gp.n_points} points)")
    _lmi_path(gp, cfg, lyap, result, steps)
    steps.close()
    result.message = first + result.message
    _warn_inaccurate(result)
    return _finish(result, index_grid)


def _finish(result: HinfsynResult, index_grid: bool) -> HinfsynResult:
    result.index_grid = index_grid
    if result.controller is not None:
        result.controller.index_grid = index_grid
    return result
