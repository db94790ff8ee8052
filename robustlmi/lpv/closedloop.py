"""Closed loop of plant (11) and controller (12), its independent check, and the LMI (20).

With ``u = C_k x_k + D_k y`` and ``F = (I - D22 D_k)⁻¹`` the closed loop in the state
``(x, x_k)`` is

    A_cl = [[A + B2 D_k F C2, B2 (I + D_k F D22) C_k], [B_k F C2, A_k + B_k F D22 C_k]],
    B_cl = [[B1 + B2 D_k F D21], [B_k F D21]],
    C_cl = [C1 + D12 D_k F C2, D12 (I + D_k F D22) C_k],   D_cl = D11 + D12 D_k F D21,

(for D_k = 0: ``[[A, B2 C_k], [B_k C2, A_k + B_k D22 C_k]]``, ``[B1; B_k D21]``,
``[C1, D12 C_k]``, ``D11``). `closed_loop` returns it as a ``control.StateSpace``
from d to e, for an `LPVController` frozen at ρ or any
``control.StateSpace`` controller; `verify_controller` checks every grid point's
loop by an independent H∞ norm.

(20) is ``[[A_clᵀP + P A_cl, P B_cl, C_clᵀ], [B_clᵀP, -γI, D_clᵀ], [C_cl, D_cl, -γI]] ≺ 0``
with ``P = [[S, N], [Nᵀ, -Nᵀ R M⁻ᵀ]]`` built from the same M, N as the controller
(for M = R, N = R⁻¹ - S this is the paper's P). For a fixed controller and P, (20) is
affine in the plant matrices that carry Δ (as long as no product of two uncertain
matrices appears), and its probability over Δ is evaluated by
`robustlmi.probability_of_feasibility` on a `RobustLMI` without decision
variables.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..checks import as_matrix, as_real_array, positive_float
from ..errors import InputError, NotAffineError
from ..probability import ProbabilityResult, probability_of_feasibility
from ..problem import RobustLMI
from ..uncertainty import Derived, Distribution
from .controller import LPVController
from .lyapunov import LyapunovBasis
from .norms import hinf_norm
from .plant import (
    MATRIX_NAMES,
    GeneralizedPlant,
    GriddedPlant,
    UncertainPlant,
    as_gridded,
    as_plant,
    is_statespace,
)
from .reconstruction import lyapunov_matrix, lyapunov_rate, rate_factors


@dataclass(frozen=True)
class ClosedLoop:
    """State-space matrices of the closed loop (11)+(12), state (x, x_k), input d, output e."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def statespace(self):
        """The closed loop as a ``control.StateSpace`` (input d, output e)."""
        import control  # python-control costs ~1 s to import; only loaded when used

        return control.ss(self.A, self.B, self.C, self.D)


def closed_loop_matrices(plant: GeneralizedPlant | dict, Ak, Bk, Ck, Dk=None) -> ClosedLoop:
    """Closed-loop matrices of a plant with the controller ``(A_k, B_k, C_k, D_k)``.

    Parameters
    ----------
    plant : GeneralizedPlant or mapping of its nine matrices
        The plant (any D11, D22).
    Ak, Bk, Ck : array_like
        Controller matrices, shapes (n_k, n_k), (n_k, n_y), (n_u, n_k).
    Dk : array_like, optional
        Feedthrough, shape (n_u, n_y); zero when not given.

    Raises
    ------
    InputError
        For wrong shapes, or when ``I - D22 D_k`` is singular (the loop is not well posed).
    """
    d = plant.matrices() if isinstance(plant, GeneralizedPlant) else dict(plant)
    ny, nu = d["D22"].shape
    Ak = as_matrix("Ak", Ak, (None, None))
    nk = Ak.shape[0]
    if Ak.shape[1] != nk:
        raise InputError(f"Ak must be square; got shape {Ak.shape}")
    Bk = as_matrix("Bk", Bk, (nk, ny))
    Ck = as_matrix("Ck", Ck, (nu, nk))
    Dk = np.zeros((nu, ny)) if Dk is None else as_matrix("Dk", Dk, (nu, ny))
    return interconnect(d, Ak, Bk, Ck, Dk)


def interconnect(d: dict, Ak, Bk, Ck, Dk) -> ClosedLoop:
    """`closed_loop_matrices` of checked arrays: ``d`` the plant's nine matrices, the
    controller's (A_k, B_k, C_k, D_k) of matching shapes (no input checks here)."""
    ny = d["D22"].shape[0]
    if np.any(Dk) and np.any(d["D22"]):
        E = np.eye(ny) - d["D22"] @ Dk
        if np.linalg.cond(E) > 1e12:
            raise InputError("I - D22 D_k is singular: the loop is not well posed")
        F = np.linalg.inv(E)
    else:
        F = np.eye(ny)
    DkF = Dk @ F
    Cu = Ck + DkF @ d["D22"] @ Ck  # u = Cu x_k + DkF (C2 x + D21 d)
    A = np.block(
        [
            [d["A"] + d["B2"] @ DkF @ d["C2"], d["B2"] @ Cu],
            [Bk @ F @ d["C2"], Ak + Bk @ F @ d["D22"] @ Ck],
        ]
    )
    B = np.vstack([d["B1"] + d["B2"] @ DkF @ d["D21"], Bk @ F @ d["D21"]])
    C = np.hstack([d["C1"] + d["D12"] @ DkF @ d["C2"], d["D12"] @ Cu])
    D = d["D11"] + d["D12"] @ DkF @ d["D21"]
    return ClosedLoop(A, B, C, D)


def _controller_matrices(controller, rho, plant: GeneralizedPlant, rate=None):
    """(A_k, B_k, C_k, D_k) of an LPVController at ρ (and ρ̇) or of a control.StateSpace."""
    if isinstance(controller, LPVController):
        return controller.evaluate(rho, feedthrough=True, rate=rate)
    if is_statespace(controller):
        if rho is not None or rate is not None:
            raise InputError(
                "rho and rate must be None for a control.StateSpace controller; got "
                f"rho={rho!r}, rate={rate!r}"
            )
        if controller.ninputs != plant.n_y or controller.noutputs != plant.n_u:
            raise InputError(
                f"controller must have {plant.n_y} inputs (the plant's measurements) and "
                f"{plant.n_u} outputs (its controls); got {controller.ninputs} and "
                f"{controller.noutputs}"
            )
        if getattr(controller, "dt", 0) not in (0, None):
            raise InputError(f"controller must be continuous-time; got dt = {controller.dt!r}")
        n = controller.nstates
        return (
            np.asarray(controller.A, dtype=float).reshape(n, n),
            np.asarray(controller.B, dtype=float).reshape(n, plant.n_y),
            np.asarray(controller.C, dtype=float).reshape(plant.n_u, n),
            np.asarray(controller.D, dtype=float).reshape(plant.n_u, plant.n_y),
        )
    raise InputError(
        f"controller must be an LPVController or a control.StateSpace; got "
        f"{type(controller).__name__}"
    )


def closed_loop(plant, controller, rho=None, *, nmeas=None, ncon=None, delta=None, rate=None):
    """Closed loop from d to e of ``plant`` with ``controller`` (frozen at ρ) as a StateSpace.

    Parameters
    ----------
    plant : GeneralizedPlant, UncertainPlant or control.StateSpace
        The plant at the scheduling point of interest (a StateSpace needs ``nmeas``
        and ``ncon``; an UncertainPlant is taken at ``delta``).
    controller : LPVController or control.StateSpace
        An LPVController is evaluated at ``rho`` (interpolated between grid points;
        None for a one-point controller); a StateSpace controller maps the plant's
        measurements to its controls (``rho`` must be None).
    rho : array_like, optional
        Scheduling point.
    nmeas, ncon : int, optional
        Partition of a StateSpace plant (python-control's ``hinfsyn`` convention).
    delta : array_like, optional
        Uncertainty value for an UncertainPlant (None = Δ = 0).
    rate : array_like, shape (s,), optional
        ρ̇ for a rate-bounded LPVController (None = 0: the frozen loop).

    Returns
    -------
    control.StateSpace
        Inputs and outputs named like the plant's d and e; states ``x[i]`` then ``xk[i]``.
    """
    import control  # python-control costs ~1 s to import; only loaded when used

    p = as_plant(plant, nmeas=nmeas, ncon=ncon)
    nom = p.at(delta) if isinstance(p, UncertainPlant) else p
    cl = interconnect(nom.matrices(), *_controller_matrices(controller, rho, nom, rate))
    nk = cl.A.shape[0] - nom.n_x
    return control.ss(
        cl.A,
        cl.B,
        cl.C,
        cl.D,
        inputs=list(nom.d_names),
        outputs=list(nom.e_names),
        states=[f"x[{i}]" for i in range(nom.n_x)] + [f"xk[{i}]" for i in range(nk)],
        name="closed_loop",
    )


@dataclass
class ControllerCheck:
    """Independent closed-loop check of a controller at every grid point (Δ = 0).

    Attributes
    ----------
    norms : ndarray, shape (m,)
        H∞ norm from d to e of each frozen closed loop (`hinf_norm`); inf where
        the loop is unstable.
    gamma : float
        The level checked against.
    rtol : float
        Relative slack: a point passes with ``norm ≤ γ (1 + rtol)``.
    verified : bool
        True when every loop is stable and within the slack.
    worst : float
        The largest norm.
    pole_max : float
        The controller's fastest pole over the grid [rad/s].
    closed_loop_pole_max : float
        The closed loops' fastest pole over the grid [rad/s] (a simulation needs steps
        below about 1 / this).
    """

    norms: np.ndarray
    gamma: float
    rtol: float
    verified: bool
    worst: float
    pole_max: float
    closed_loop_pole_max: float


def verify_controller(
    plants, controller: LPVController, gamma: float | None = None, *, rtol: float = 1e-3
) -> ControllerCheck:
    """Check a controller at every grid point by an independent closed-loop H∞ norm.

    Parameters
    ----------
    plants : GriddedPlant or plant(s)
        The gridded plant (nominal data, Δ = 0) with the plant's own D22.
    controller : LPVController
        One set of matrices per grid point.
    gamma : float, optional
        Level to check against (default: the controller's).
    rtol : float
        Relative slack of ``norm ≤ γ (1 + rtol)``.
    """
    gp = gridded_with_controller(plants, controller)
    gamma = positive_float("gamma", gamma if gamma is not None else controller.gamma)
    norms = np.empty(gp.n_points)
    fastest = 0.0
    for j, plant in enumerate(gp.nominal()):
        cl = interconnect(
            plant.matrices(), controller.A[j], controller.B[j], controller.C[j], controller.D[j]
        )
        norms[j] = hinf_norm(cl.A, cl.B, cl.C, cl.D)
        fastest = max(fastest, float(np.max(np.abs(np.linalg.eigvals(cl.A)), initial=0.0)))
    verified = bool(np.all(np.isfinite(norms)) and np.all(norms <= gamma * (1.0 + rtol)))
    return ControllerCheck(
        norms=norms,
        gamma=gamma,
        rtol=float(rtol),
        verified=verified,
        worst=float(np.max(norms)),
        pole_max=controller.pole_magnitude_max(),
        closed_loop_pole_max=fastest,
    )


def closed_loop_lmi(cl, P, gamma: float) -> np.ndarray:
    """The closed-loop bounded-real LMI, the paper's (20), for closed loop ``cl`` (anything
    with A, B, C, D), the Lyapunov matrix P and γ: ``[[AᵀP + PA, PB, Cᵀ], [BᵀP, −γI, Dᵀ],
    [C, D, −γI]]`` (negative definite when P certifies ‖T_ed‖∞ < γ). Old name: ``lmi20``."""
    gamma = positive_float("gamma", gamma)
    A = np.atleast_2d(np.asarray(cl.A, dtype=float))
    n = A.shape[0]
    P = as_matrix("P", P, (n, n))
    loop = ClosedLoop(
        A,
        np.atleast_2d(np.asarray(cl.B, dtype=float)),
        np.atleast_2d(np.asarray(cl.C, dtype=float)),
        np.atleast_2d(np.asarray(cl.D, dtype=float)),
    )
    return _lmi20(loop, P, gamma, with_gamma=True)


def _lmi20(cl: ClosedLoop, P, gamma: float, *, with_gamma: bool) -> np.ndarray:
    nd, ne = cl.B.shape[1], cl.C.shape[0]
    g = gamma if with_gamma else 0.0
    F = np.block(
        [
            [cl.A.T @ P + P @ cl.A, P @ cl.B, cl.C.T],
            [cl.B.T @ P, -g * np.eye(nd), cl.D.T],
            [cl.C, cl.D, -g * np.eye(ne)],
        ]
    )
    return 0.5 * (F + F.T)


def _shifted(nom: dict, coeff: dict, scale: float) -> dict:
    return {n: nom[n] + scale * coeff[n] if n in coeff else nom[n] for n in MATRIX_NAMES}


def _lmi20_terms(
    nom: dict, terms: list[dict], ctrl: tuple, P: np.ndarray, gamma: float
) -> tuple[np.ndarray, list[np.ndarray]]:
    """(20) at one grid point as ``F0 + Σ_k c_k F_k`` for plant terms ``M0 + Σ_k c_k M_k``.

    With D_k = 0 the closed loop is linear in each plant matrix and the coefficient
    loops are formed directly (no cancellation). With D_k ≠ 0 they are differences
    ``loop(M0 + M_k) - loop(M0)``, exact when the loop is affine in the c_k, which fails
    only for a product of two uncertain matrices (B2 and C2 both uncertain, or D22
    uncertain with D_k ≠ 0): that is checked at a random point.
    """
    F0 = _lmi20(interconnect(nom, *ctrl), P, gamma, with_gamma=True)
    _, Bk, Ck, Dk = ctrl
    if not np.any(Dk):
        Fk = []
        for coeff in terms:
            c = {
                n: np.asarray(coeff[n]) if n in coeff else np.zeros_like(nom[n])
                for n in MATRIX_NAMES
            }
            part = ClosedLoop(
                np.block([[c["A"], c["B2"] @ Ck], [Bk @ c["C2"], Bk @ c["D22"] @ Ck]]),
                np.vstack([c["B1"], Bk @ c["D21"]]),
                np.hstack([c["C1"], c["D12"] @ Ck]),
                np.array(c["D11"], dtype=float),
            )
            Fk.append(_lmi20(part, P, gamma, with_gamma=False))
        return F0, Fk

    def F(d):
        return _lmi20(interconnect(d, *ctrl), P, gamma, with_gamma=True)

    Fk = [F(_shifted(nom, c, 1.0)) - F0 for c in terms]
    if terms:
        rng = np.random.default_rng(0)
        cs = rng.uniform(-1.0, 1.0, len(terms))
        d = dict(nom)
        for ck, coeff in zip(cs, terms, strict=True):
            d = _shifted(d, coeff, ck)
        expect = F0 + sum(ck * f for ck, f in zip(cs, Fk, strict=True))
        scale = max(1.0, float(np.max(np.abs(F0))))
        if not np.allclose(F(d), expect, rtol=1e-8, atol=1e-9 * scale):
            raise NotAffineError(
                "the closed loop is not affine in Δ (a product of two uncertain plant "
                "matrices, e.g. B2 and C2, or D22 with a controller feedthrough D_k)"
            )
    return F0, Fk


def _lmi20_affine(plant: UncertainPlant, ctrl: tuple, P: np.ndarray, gamma: float):
    """(20) at one grid point as ``F0 + Σ_k Δ_k F_k + Σ_j φ_j(Δ) G_j`` (fixed controller, P).

    Returns F0 and the list [F_1..F_p, G_1..G_q] (affine terms, then non-affine ones).
    """
    terms = list(plant.deltas) + [t.coefficients for t in plant.nonaffine]
    return _lmi20_terms(plant.nominal.matrices(), terms, ctrl, P, gamma)


def _point_controller(controller: LPVController, j: int) -> tuple:
    return controller.A[j], controller.B[j], controller.C[j], controller.D[j]


@dataclass
class ClosedLoopCheck:
    """Max eigenvalue of (20) at given Δ's and every grid point.

    Attributes
    ----------
    max_eigenvalues : ndarray, shape (Q, m)
        λ_max of (20) at Δ_q and grid point j (negative: (20) holds).
    holds : ndarray of bool, shape (Q,)
        True where (20) holds at every grid point.
    """

    max_eigenvalues: np.ndarray
    holds: np.ndarray


def gridded_with_controller(plants, controller) -> GriddedPlant:
    """``as_gridded(plants)``, refusing a controller that is not an LPVController with one
    entry per grid point."""
    gp = as_gridded(plants)
    if not isinstance(controller, LPVController):
        raise InputError(f"controller must be an LPVController; got {type(controller).__name__}")
    if controller.A.shape[0] != gp.n_points:
        raise InputError(
            f"controller must have one entry per grid point ({gp.n_points}); got "
            f"{controller.A.shape[0]}"
        )
    return gp


def _check_inputs(plants, controller: LPVController, R, S, gamma):
    gp = gridded_with_controller(plants, controller)
    gamma = positive_float("gamma", gamma if gamma is not None else controller.gamma)
    P = lyapunov_matrix(R, S, controller.factors)
    if P.shape[0] != gp.plants[0].nominal.n_x + controller.n_k:
        raise InputError(
            f"P from R, S has size {P.shape[0]}; the closed loop has "
            f"{gp.plants[0].nominal.n_x + controller.n_k} states"
        )
    return gp, P, gamma


def check_closed_loop_lmi(
    plants, controller: LPVController, R, S, gamma: float | None = None, deltas=None
) -> ClosedLoopCheck:
    """Evaluate the closed-loop LMI (20) at each Δ in ``deltas`` and every grid point, batched.

    Old name: ``check_lmi20``.

    Parameters
    ----------
    plants : GriddedPlant or plant(s)
        The (uncertain) gridded plant.
    controller : LPVController
        The controller, one set of matrices per grid point.
    R, S : array_like
        The Lyapunov pair the controller was built from.
    gamma : float, optional
        Level γ (default: the controller's).
    deltas : array_like, shape (Q, p), optional
        Uncertainty values; None = Δ = 0 only.
    """
    gp, P, gamma = _check_inputs(plants, controller, R, S, gamma)
    p = gp.n_delta
    if deltas is None:
        deltas = np.zeros((1, p))
    deltas = as_real_array("deltas", deltas)
    if deltas.ndim == 1 and p == 1:
        deltas = deltas.reshape(-1, 1)
    if deltas.ndim != 2 or deltas.shape[1] != p:
        raise InputError(f"deltas must have shape (Q, {p}); got {deltas.shape}")
    lam = np.empty((deltas.shape[0], gp.n_points))
    for j, plant in enumerate(gp.plants):
        F0, Fk = _lmi20_affine(plant, _point_controller(controller, j), P, gamma)
        weights = np.hstack([deltas] + [t(deltas)[:, None] for t in plant.nonaffine])
        F = np.broadcast_to(F0, (deltas.shape[0], *F0.shape)).copy()
        for k, Fkk in enumerate(Fk):
            F += weights[:, k, None, None] * Fkk
        lam[:, j] = np.linalg.eigvalsh(F)[:, -1]
    return ClosedLoopCheck(lam, np.all(lam < 0, axis=1))


def _lmi20_blocks(gp: GriddedPlant, controller: LPVController, R, S, gamma, basis):
    """``(name, plant, F0, F_k)`` of (20) at every grid point (with a parameter-dependent
    pair: every grid point and rate vertex), checked inputs; γ resolved as in
    check_closed_loop_lmi."""
    if basis is None:
        gp, P, gamma = _check_inputs(gp, controller, R, S, gamma)
        for j, plant in enumerate(gp.plants):
            F0, Fk = _lmi20_affine(plant, _point_controller(controller, j), P, gamma)
            yield f"(20) at point {j}", plant, F0, Fk
        return
    gp = gridded_with_controller(gp, controller)
    gamma = positive_float("gamma", gamma if gamma is not None else controller.gamma)
    if not isinstance(basis, LyapunovBasis) or basis.n_points != gp.n_points:
        raise InputError(
            f"basis must be a LyapunovBasis on the plants' grid ({gp.n_points} points); got "
            f"{type(basis).__name__}"
        )
    nx = gp.plants[0].nominal.n_x
    R, S = as_real_array("R", R), as_real_array("S", S)
    if R.shape != (basis.K, nx, nx) or S.shape != (basis.K, nx, nx):
        raise InputError(
            f"R and S must be the basis coefficients, shape ({basis.K}, {nx}, {nx}); got "
            f"{R.shape} and {S.shape}"
        )
    if controller.n_k != nx:
        raise InputError(f"controller must have {nx} states (full order); got {controller.n_k}")
    _, factors = rate_factors(R, S, basis)
    vertices = basis.rate_vertices()
    rated = controller.has_rate_terms
    for j, (plant, f) in enumerate(zip(gp.plants, factors, strict=True)):
        Rj, Sj = basis.combine(R, j), basis.combine(S, j)
        dR, dS = basis.partials(R, j), basis.partials(S, j)
        P = lyapunov_matrix(Rj, Sj, f)
        for v in vertices:
            ctrl = controller.evaluate(controller.points[j], feedthrough=True,
                                       rate=v if rated else None)
            F0, Fk = _lmi20_affine(plant, ctrl, P, gamma)
            F0 = F0.copy()
            F0[: 2 * nx, : 2 * nx] += lyapunov_rate(
                Rj, Sj, np.einsum("i,iab->ab", v, dR), np.einsum("i,iab->ab", v, dS), f
            )
            rate = ", ".join(f"{x:+.4g}" for x in v)
            yield f"(20) at point {j}, rate vertex ({rate})", plant, F0, Fk


def closed_loop_lmi_problem(
    plants,
    controller: LPVController,
    R,
    S,
    uncertainty: Distribution,
    gamma: float | None = None,
    *,
    basis: LyapunovBasis | None = None,
) -> RobustLMI:
    """The closed-loop LMI (20) at every grid point as a `RobustLMI` with no decision
    variables (old name: ``lmi20_problem``).

    Its blocks are constant matrices plus Δ-multiples, so that
    ``rl.probability_of_feasibility(problem, np.empty(0), n)`` estimates the
    probability over Δ that (20) holds everywhere on the grid.

    With ``basis`` (a parameter-dependent pair: R, S the coefficients, shape (K, n_x, n_x))
    the closed-loop Lyapunov matrix is the design's own ``P(ρ_j) = [[S, N], [Nᵀ, -Nᵀ R
    M⁻ᵀ]]`` with M constant and ``N(ρ_j) = (M⁻¹ (I - R S))ᵀ``
    (`robustlmi.lpv.reconstruction.rate_factors`), and (20) is imposed at every grid
    point and every vertex ρ̇ of the rate box with ``A_clᵀP + P A_cl + Ṗ`` in its upper
    left block (`robustlmi.lpv.reconstruction.lyapunov_rate`) and the controller's
    ``A_k(ρ, ρ̇)`` (its ``rate_A`` terms). (20) is affine in ρ̇, so the vertices cover the box.
    """
    gp = as_gridded(plants)
    if gp.n_delta == 0:
        raise InputError("the plants have no uncertain scalars; use check_closed_loop_lmi instead")
    if not isinstance(uncertainty, Distribution):
        raise InputError(
            f"uncertainty must be a Distribution of Δ; got {type(uncertainty).__name__}"
        )
    delta = cp.Parameter(gp.n_delta, name="delta")
    derived: dict = {}  # one derived parameter per non-affine term (shared by identity)
    blocks, names = [], []
    for name, plant, F0, Fk in _lmi20_blocks(gp, controller, R, S, gamma, basis):
        mults = [delta[k] for k in range(gp.n_delta)]
        for term in plant.nonaffine:
            key = (id(term.fn), term.bounds)
            if key not in derived:
                derived[key] = (cp.Parameter(name=f"phi{len(derived)}"), term)
            mults.append(derived[key][0])
        expr = cp.Constant(F0)
        for mult, Fkk in zip(mults, Fk, strict=True):
            if np.any(Fkk):
                expr = expr + mult * Fkk
        blocks.append(expr << 0)
        names.append(name)
    mapping = {delta: uncertainty}
    mapping.update(
        {param: Derived(term, of=(delta,), bounds=term.bounds) for param, term in derived.values()}
    )
    return RobustLMI(blocks, mapping, names=names)


def closed_loop_lmi_probability(
    plants,
    controller: LPVController,
    R,
    S,
    uncertainty: Distribution,
    n_samples: int,
    rng=None,
    *,
    gamma: float | None = None,
    samples=None,
    executor=None,
    basis: LyapunovBasis | None = None,
) -> ProbabilityResult:
    """Monte Carlo probability over Δ that the closed-loop LMI (20) holds at every grid point
    (old name: ``probability_lmi20``).

    Parameters
    ----------
    plants, controller, R, S, gamma
        As in `check_closed_loop_lmi`.
    uncertainty : Distribution
        Distribution of Δ (shape (p,), e.g. ``rl.Uniform(-1, 1)``).
    n_samples : int
        Number of Δ samples.
    rng : numpy.random.Generator, int or None
        Source of the samples.
    samples : array_like, shape (N, p), optional
        Use these Δ instead of drawing.
    executor : None, concurrent.futures.Executor or Dask Client
        Where the samples are tested, in fixed chunks (see
        `robustlmi.probability_of_feasibility`); the result does not depend on it.
    basis : LyapunovBasis, optional
        A parameter-dependent pair (R, S the coefficients): (20) with the design's own P(ρ)
        at every grid point and rate vertex (see `closed_loop_lmi_problem`).

    Returns
    -------
    ProbabilityResult
        ``.p``, ``.n``, ``.low``, ``.high`` (Clopper-Pearson 95 %).
    """
    problem = closed_loop_lmi_problem(plants, controller, R, S, uncertainty, gamma, basis=basis)
    return probability_of_feasibility(
        problem, np.empty(0), n_samples, rng, samples=samples, executor=executor
    )


# The names by the paper's equation number, kept as aliases.
lmi20 = closed_loop_lmi
check_lmi20 = check_closed_loop_lmi
lmi20_problem = closed_loop_lmi_problem
probability_lmi20 = closed_loop_lmi_probability
