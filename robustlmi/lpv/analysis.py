"""Induced-L2 bound of a gridded LPV closed loop (like LPVTools' ``lpvnorm``).

For ``x' = A(ρ, ρ̇) x + B(ρ) d``, ``e = C(ρ) x + D(ρ) d`` on a grid ρ_j, a Lyapunov
function ``V = xᵀ P(ρ) x`` with ``P(ρ) = Σ_k f_k(ρ) P_k ≻ 0`` and

    [[Aᵀ P + P A + Σ_i ρ̇_i ∂P/∂ρ_i, P B, Cᵀ], [Bᵀ P, -γ I, Dᵀ], [C, D, -γ I]] ≺ 0

at every grid point and every vertex of the rate box proves ``‖e‖₂ ≤ γ ‖d‖₂`` for every
trajectory of ρ that stays on the grid's hull with its rates within the bounds (the
bounded-real lemma with ``dV/dt = xᵀ(Aᵀ P + P A + Ṗ) x``). With ``basis=None`` P is
constant and ρ may vary arbitrarily fast. `lpvnorm` minimises γ.

The loop may depend affinely on ρ̇ (a rate-bounded controller's A_k does, see
`robustlmi.lpv.LPVController`): give each grid point's loop as a function of ρ̇;
the LMI is then affine in ρ̇ and the rate vertices cover the whole box.
`gridded_closed_loops` builds those functions from a plant and a controller.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.linalg as sla

from .. import status as st
from ..checks import as_real_array
from ..errors import InputError
from .closedloop import ClosedLoop, gridded_with_controller, interconnect
from .conditioning import Conditioning
from .controller import LPVController
from .lyapunov import LyapunovBasis, lyapunov_basis
from .norms import hinf_norm
from .plant import is_statespace
from .synthesis import DEFAULT_SOLVER_OPTIONS

_MARGINS = (1e-9, 1e-7, 1e-5)  # strictness margins tried until the NumPy check passes


@dataclass
class LPVNormResult:
    """Result of `lpvnorm`.

    Attributes
    ----------
    gamma : float or None
        The certified induced-L2 bound (units of e over d); None when none was found.
    status : str
        CVXPY's word for the SDP (``optimal``, ``optimal_inaccurate``, ``infeasible`` ...)
        or ``"verification_failed"`` when the solver's P fails the NumPy check at γ.
    success : bool
        `robustlmi.status.is_success` of ``status``.
    message : str
        What happened.
    P : ndarray or None, shape (K, n, n)
        The coefficients P_k of the certificate (the loop's own state coordinates).
    lmi_max_eigenvalues : ndarray or None
        λ_max of every LMI (one per grid point and rate vertex), then ``-λ_min P(ρ_j)``
        for every grid point; all negative when the certificate holds.
    frozen_norms : ndarray, shape (m,)
        H∞ norm of each grid point's loop at ρ̇ = 0 (`robustlmi.lpv.hinf_norm`), a
        lower bound of the induced-L2 gain: ``max(frozen_norms) <= gamma``.
    """

    gamma: float | None
    status: str
    success: bool
    message: str
    P: np.ndarray | None
    lmi_max_eigenvalues: np.ndarray | None
    frozen_norms: np.ndarray


LoopLike = ClosedLoop | tuple | Callable


def _matrices(item, j: int, rate: np.ndarray) -> tuple[np.ndarray, ...]:
    """(A, B, C, D) of one grid point's loop at ρ̇ = ``rate``."""
    if callable(item) and not is_statespace(item) and not isinstance(item, ClosedLoop):
        item = item(rate)
    if isinstance(item, ClosedLoop) or is_statespace(item):
        mats = (item.A, item.B, item.C, item.D)
    elif isinstance(item, tuple | list) and len(item) == 4:
        mats = item
    else:
        raise InputError(
            f"closed_loops[{j}] must be a ClosedLoop, a control.StateSpace, an (A, B, C, D) "
            f"tuple or a function of ρ̇ returning one; got {type(item).__name__}"
        )
    A, B, C, D = (np.atleast_2d(as_real_array(f"closed_loops[{j}].{name}", M))
                  for name, M in zip("ABCD", mats, strict=True))
    n = A.shape[0]
    if (
        A.shape != (n, n)
        or B.shape[0] != n
        or C.shape[1] != n
        or D.shape != (C.shape[0], B.shape[1])
    ):
        raise InputError(
            f"closed_loops[{j}] has inconsistent shapes A {A.shape}, B {B.shape}, C {C.shape}, "
            f"D {D.shape}"
        )
    return A, B, C, D


def _loop_list(closed_loops) -> list:
    """``closed_loops`` as a list; one ClosedLoop or StateSpace is a one-point grid."""
    if isinstance(closed_loops, ClosedLoop) or is_statespace(closed_loops):
        return [closed_loops]
    if isinstance(closed_loops, str | bytes | Mapping) or not isinstance(closed_loops, Iterable):
        raise InputError(
            "closed_loops must be a sequence of loops (ClosedLoop, control.StateSpace, "
            f"(A, B, C, D) or a function of ρ̇), or one loop; got {type(closed_loops).__name__}"
        )
    return list(closed_loops)


def gridded_closed_loops(
    plants, controller: LPVController, *, state_transform=None
) -> list[Callable]:
    """The loop of every grid point as a function of ρ̇ (for `lpvnorm`), Δ = 0.

    Parameters
    ----------
    plants : GriddedPlant or plant(s)
        The gridded plant (the controller's grid).
    controller : LPVController
        A controller on the same grid; a rate-bounded design's A_k uses ρ̇.
    state_transform : array_like, shape (n_x, n_x), optional
        Express the plant's states as ``x = T x̃`` in the loops (the controller's states
        are kept). The induced-L2 gain does not depend on the coordinates, but the
        bounded-real SDP of `lpvnorm` may be far better conditioned in those
        `robustlmi.lpv.hinfsyn` built the controller in
        (``result.conditioning.T``) than in the plant's own, for a plant whose poles
        span decades.

    Returns
    -------
    list of callable
        ``loops[j](rate) -> ClosedLoop`` at ``ρ_j`` (states ``(x̃, x_k)``).
    """
    gp = gridded_with_controller(plants, controller)
    nominal = [p.matrices() for p in gp.nominal()]
    if state_transform is not None:
        n_x = nominal[0]["A"].shape[0]
        T = np.asarray(state_transform, dtype=float)
        square = T.shape == (n_x, n_x) and bool(np.all(np.isfinite(T)))
        if not square or np.linalg.cond(T) > 1e12:
            if square:
                got = f"condition number {np.linalg.cond(T):.3g}"
            else:
                got = f"shape {T.shape}" if T.shape != (n_x, n_x) else "non-finite entries"
            raise InputError(
                f"state_transform must be a finite, invertible ({n_x}, {n_x}) array; got {got}"
            )
        cond = Conditioning(
            T, np.ones(nominal[0]["B2"].shape[1]), np.ones(nominal[0]["C2"].shape[0])
        )
        nominal = [cond.matrices(m) for m in nominal]
    return [_PointLoop(controller, j, m) for j, m in enumerate(nominal)]


@dataclass(frozen=True)
class _PointLoop:
    """The closed loop at grid point j as a function of ρ̇."""

    controller: LPVController
    j: int
    plant: dict

    def __call__(self, rate) -> ClosedLoop:
        ctrl = self.controller
        mats = ctrl.evaluate(ctrl.points[self.j], feedthrough=True, rate=rate)
        return interconnect(self.plant, *mats)


def _balance(mats: list) -> np.ndarray:
    """One diagonal state scaling t for every loop (x = diag(t) x̃), powers of two."""
    absA = sum(np.abs(A) for A, *_ in mats)
    _, T = sla.matrix_balance(absA + np.eye(absA.shape[0]) * 1e-300, permute=False)
    return np.diag(T)


def lpvnorm(
    closed_loops: Sequence[LoopLike] | LoopLike,
    points=None,
    *,
    basis=None,
    rate_bounds=None,
    names: Sequence[str] = (),
    solver_options: Mapping | None = None,
) -> LPVNormResult:
    """Induced-L2 bound of a gridded LPV closed loop (constant or rate-bounded P(ρ)).

    Parameters
    ----------
    closed_loops : sequence of ClosedLoop, control.StateSpace, (A, B, C, D) or callable
        The loop at every grid point; a callable ``loop(rate: (s,))`` returns it at ρ̇ =
        rate and must be affine in ρ̇ (see `gridded_closed_loops`). One ClosedLoop or
        ``control.StateSpace`` alone is a one-point grid (an LTI loop: the bound is its H∞
        norm, up to the SDP's accuracy).
    points : array_like, shape (m, s), optional
        The grid (needed with ``basis`` or ``rate_bounds``; default ``0, 1, ..., m-1``).
    basis : None or sequence of (value_fn, gradient_fn)
        ``P(ρ) = Σ_k f_k(ρ) P_k`` as in `robustlmi.lpv.hinfsyn`; None: constant P.
    rate_bounds : None or array_like, shape (s, 2)
        One ``(low, high)`` per scheduling variable [units of ρ per second], low ≤ 0 ≤
        high. Needed with a varying basis or rate-dependent loops.
    names : sequence of str, optional
        Names of the scheduling variables (for messages).
    solver_options : mapping, optional
        Clarabel settings, merged over `robustlmi.lpv.DEFAULT_SOLVER_OPTIONS`.

    Returns
    -------
    LPVNormResult
        ``.gamma`` (certified by a NumPy check of every LMI), ``.frozen_norms`` and more.
    """
    loops = _loop_list(closed_loops)
    if not loops:
        raise InputError("closed_loops must hold at least one loop; got none")
    pts = np.arange(len(loops), dtype=float).reshape(-1, 1) if points is None else points
    pts = np.asarray(pts, dtype=float)
    pts = pts.reshape(-1, 1) if pts.ndim == 1 else pts
    if pts.ndim != 2 or pts.shape[0] != len(loops) or not np.all(np.isfinite(pts)):
        raise InputError(
            f"points must be a finite ({len(loops)}, s) array, one row per loop; got shape "
            f"{pts.shape}"
        )
    rated = any(callable(x) and not is_statespace(x) for x in loops)
    if rated and rate_bounds is None:
        raise InputError(
            "rate_bounds must be given when closed_loops depend on ρ̇ (callables); got None"
        )
    lyap = lyapunov_basis(basis, rate_bounds, pts, names)
    vertices = lyap.rate_vertices()
    data = [[_matrices(x, j, v) for v in vertices] for j, x in enumerate(loops)]
    zero = np.zeros(pts.shape[1])
    frozen = np.array([hinf_norm(*_matrices(x, j, zero)) for j, x in enumerate(loops)])
    n = data[0][0][0].shape[0]
    if any(m[0].shape[0] != n for row in data for m in row):
        raise InputError("closed_loops must all have the same number of states")
    t = _balance([m for row in data for m in row])
    scaled = [
        [(A * t[None, :] / t[:, None], B / t[:, None], C * t[None, :], D) for A, B, C, D in row]
        for row in data
    ]
    opts = {**DEFAULT_SOLVER_OPTIONS, **dict(solver_options or {})}
    notes = []
    for margin in _MARGINS:
        result = _solve(scaled, lyap, vertices, margin, opts)
        if result.status == st.SOLVER_ERROR and "static_regularization_constant" not in opts:
            # seen on LPVTools' rotation loop: Clarabel's KKT factorisation fails at its
            # default static regularisation (1e-8) and succeeds at 1e-7
            notes.append(f"margin {margin:.0e}: {result.message}; solved again with "
                         f"static_regularization_constant = {_RETRY_REGULARIZATION:g}")
            opts = {**opts, "static_regularization_constant": _RETRY_REGULARIZATION}
            result = _solve(scaled, lyap, vertices, margin, opts)
        if result.P is None:
            result.message = "; ".join([*notes, result.message])
            result.frozen_norms = frozen
            return result
        P = result.P / t[None, :, None] / t[None, None, :]  # back to the loop's coordinates
        lam = _check(data, lyap, vertices, P, result.gamma)
        if np.all(lam < 0):
            result.P, result.lmi_max_eigenvalues, result.frozen_norms = P, lam, frozen
            result.message = "; ".join(
                [*notes, f"γ = {result.gamma:.8g} certified (margin {margin:.0e})"]
            )
            return result
        notes.append(f"margin {margin:.0e}: the solver's P fails the check by {lam.max():.2g}")
    return LPVNormResult(
        result.gamma, st.VERIFICATION_FAILED, False, "; ".join(notes), P, lam, frozen
    )


_RETRY_REGULARIZATION = 1e-7
"""Clarabel's ``static_regularization_constant`` of `lpvnorm`'s second try after a
``solver_error`` (its default is 1e-8)."""


def _rate_derivative(lyap: LyapunovBasis, coeffs, j: int, v: np.ndarray):
    c = lyap.gradients[j] @ v
    if not np.any(c):
        return None
    return sum(float(w) * Pk for w, Pk in zip(c, coeffs, strict=True) if w != 0.0)


def _solve(scaled, lyap: LyapunovBasis, vertices, margin: float, opts) -> LPVNormResult:
    n = scaled[0][0][0].shape[0]
    Ps = [cp.Variable((n, n), symmetric=True, name=f"P{k}") for k in range(lyap.K)]
    gamma = cp.Variable(name="gamma")
    cons = []
    for j, row in enumerate(scaled):
        Pj = lyap.combine(Ps, j)
        cons.append(Pj >> margin * np.eye(n))
        for v, (A, B, C, D) in zip(vertices, row, strict=True):
            ne, nd = C.shape[0], B.shape[1]
            top = A.T @ Pj + Pj @ A
            dP = _rate_derivative(lyap, Ps, j, v)
            if dP is not None:
                top = top + dP
            M = cp.bmat(
                [
                    [top, Pj @ B, C.T],
                    [B.T @ Pj, -gamma * np.eye(nd), D.T],
                    [C, D, -gamma * np.eye(ne)],
                ]
            )
            cons.append(0.5 * (M + M.T) << -margin * np.eye(M.shape[0]))
    problem = cp.Problem(cp.Minimize(gamma), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the status is reported, not a warning
        try:
            problem.solve(solver=cp.CLARABEL, **opts)
        except cp.error.SolverError as exc:
            return LPVNormResult(
                None, st.SOLVER_ERROR, False, f"Clarabel failed: {exc}", None, None, np.empty(0)
            )
    status = problem.status
    if status not in (st.OPTIMAL, st.OPTIMAL_INACCURATE) or gamma.value is None:
        return LPVNormResult(
            None, status, False, f"the bounded-real LMIs: {status}", None, None, np.empty(0)
        )
    P = np.stack([0.5 * (p.value + p.value.T) for p in Ps])
    return LPVNormResult(
        float(gamma.value), status, st.is_success(status), "", P, None, np.empty(0)
    )


def _check(data, lyap: LyapunovBasis, vertices, P: np.ndarray, gamma: float) -> np.ndarray:
    """λ_max of every bounded-real LMI, then -λ_min P(ρ_j), in the loop's coordinates."""
    out, pos = [], []
    for j, row in enumerate(data):
        Pj = lyap.combine(P, j)
        pos.append(-float(np.linalg.eigvalsh(Pj)[0]))
        for v, (A, B, C, D) in zip(vertices, row, strict=True):
            top = A.T @ Pj + Pj @ A + np.einsum("k,kab->ab", lyap.gradients[j] @ v, P)
            ne, nd = C.shape[0], B.shape[1]
            M = np.block(
                [
                    [top, Pj @ B, C.T],
                    [B.T @ Pj, -gamma * np.eye(nd), D.T],
                    [C, D, -gamma * np.eye(ne)],
                ]
            )
            out.append(float(np.linalg.eigvalsh(0.5 * (M + M.T))[-1]))
    return np.array(out + pos)
