"""Jacobian linearisation of the longitudinal F-16 at a trim, with its exact uncertain parts.

The model of the paper, about a trim ``(x0, u0)`` (perturbations, h frozen at the trim)::

    x_f' = A_f(Δ) x_f + B_f u_f,   y_f = C_f x_f,   A_f(Δ) = A_f0 + Δ A_f1

with ``x_f = [V ft/s, α rad, q rad/s, θ rad, pow %]``, ``u_f = [throttle, elevator deg]``
and ``y_f = [V, q, γ = θ − α]``. Δ is the relative Cmq uncertainty (Cmq → (1 + Δ) Cmq).

``A_f0`` and ``B_f`` are central differences with steps of 1e-7 of each variable's scale
(truncation error ~1e-14, round-off ~1e-9 relative). Where the trim α lies exactly on a
table breakpoint (30°, 35°, ...) the piecewise-linear tables have two one-sided slopes and the
central difference returns their mean (to O(step)); this is the linearisation used here.

``A_f1`` is exact: the Cmq term of q' is ``ρ V S c̄² Cmq(α) q / (4 Iyy)``, linear in Δ, so
``A_f1`` is its Jacobian; at a trim (q = 0) its only non-zero entry is (3,3),
``ρ V S c̄² Cmq / (4 Iyy)``. The nominal (3,3) entry is ``ρ V S c̄² (Cmq + Czq (x_cgr − x_cg))
/ (4 Iyy)`` (Cm contains Cz · (x_cgr − x_cg) and Cz contains Czq q̂), hence ±100 % Cmq moves
A(3,3) by 100 Cmq / (Cmq + Czq (x_cgr − x_cg)) percent: about ±80 % at x_cg = 0.30 and
exactly ±100 % at x_cg = 0.35.

The other uncertain factors (`uncertainty_jacobians`): the state derivative is affine in
every factor but ``mass`` and ``Iyy``, so its Jacobian is affine in them too and the coefficient
of Δ_k is the Jacobian of ``f(x, u, Δ = e_k) − f(x, u, 0)``, obtained exactly (to round-off)
as half the difference of the Jacobians at Δ_k = ±1 on the same stencil. ``mass`` and ``Iyy``
scale parts of f by 1/(1 + Δ): all of q' (row 3) by 1/(1 + Δ_Iyy), and the force terms of V'
and α' (rows 1–2) by 1/(1 + Δ_mass); the force part of rows 1–2 is the exact difference of the
Jacobians at 1/(1 + Δ_mass) = 2 and 1 (f is affine in 1/m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustlmi.errors import InputError

from . import aero
from .atmosphere import density
from .dynamics import CBAR, IYY, S, state_derivative
from .trim import TrimResult
from .uncertainty import INDEX, NONAFFINE, UNCERTAIN_COEFFICIENTS, check_names, factors

OUTPUT_NAMES: tuple[str, ...] = ("V", "q", "gamma")
"""Outputs of the linear model: airspeed [ft/s], pitch rate [rad/s], flight path [rad]."""

C_F = np.array(
    [
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0, 1.0, 0.0],
    ]
)
"""Output matrix for ``y_f = [V, q, θ − α]``."""

_STATE_SCALE = np.array([100.0, 1.0, 1.0, 1.0, 10.0])
_INPUT_SCALE = np.array([1.0, 10.0])


@dataclass(frozen=True)
class Linearization:
    """Linear longitudinal model at a trim.

    Attributes
    ----------
    A : ndarray (5, 5)
        A_f0 = ∂f/∂x at the trim (and at ``delta``) [1/s in the state units].
    B : ndarray (5, 2)
        B_f = ∂f/∂u (throttle [-], elevator [deg]).
    C : ndarray (3, 5)
        C_f, outputs (V, q, γ).
    D : ndarray (3, 2)
        Zero.
    A_cmq : ndarray (5, 5)
        A_f1, the exact coefficient of the Cmq factor Δ in A.
    op : TrimResult
        The operating point.
    delta : ndarray (n,)
        Uncertainty factors at which A and B were evaluated (zero by default), in the order of
        `f16.UNCERTAIN_COEFFICIENTS`.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    A_cmq: np.ndarray
    op: TrimResult
    delta: np.ndarray

    def A_at(self, cmq) -> np.ndarray:
        """``A + cmq · A_cmq``; ``cmq`` scalar or array (batch of matrices on the left)."""
        c = np.asarray(cmq, dtype=float)
        return self.A + c[..., None, None] * self.A_cmq

    def statespace(self, cmq: float = 0.0):
        """``control.StateSpace`` with inputs (throttle, elevator), outputs (V, q, γ)."""
        import control

        return control.ss(
            self.A_at(cmq), self.B, self.C, self.D,
            inputs=["throttle", "elevator"], outputs=list(OUTPUT_NAMES),
            states=["V", "alpha", "q", "theta", "pow"],
        )

    @property
    def a33_cmq_percent(self) -> float:
        """Percentage by which A(3,3) moves for a ±100 % Cmq change."""
        return float(100.0 * self.A_cmq[2, 2] / self.A[2, 2])


def jacobians(op: TrimResult, *, delta=None, rel_step: float = 1e-7):
    """Central-difference Jacobians ``(∂f/∂x, ∂f/∂u)`` of the 5-state model at ``op``.

    Parameters
    ----------
    op : TrimResult
        Operating point (its ``xcg`` and ``model`` are used).
    delta : None, mapping or array_like
        Uncertainty factors, see `f16.uncertainty.factors`; an array ``(..., n)`` gives
        one pair of Jacobians per row (all in one batched evaluation).
    rel_step : float
        Step as a fraction of each variable's scale (V 100 ft/s, angles 1 rad, pow 10 %,
        throttle 1, elevator 10 deg).

    Returns
    -------
    A : ndarray (..., 5, 5)
    B : ndarray (..., 5, 2)
    """
    x0, u0 = op.x, op.u
    hx = rel_step * _STATE_SCALE
    hu = rel_step * _INPUT_SCALE
    # all perturbed points in one batched call: [+x, -x, +u, -u]
    X = np.tile(x0, (2 * 5 + 2 * 2, 1))
    U = np.tile(u0, (2 * 5 + 2 * 2, 1))
    for k in range(5):
        X[k, k] += hx[k]
        X[5 + k, k] -= hx[k]
    for k in range(2):
        U[10 + k, k] += hu[k]
        U[12 + k, k] -= hu[k]
    d = factors(delta)
    if d.ndim == 1:
        F = state_derivative(X, U, delta=d, xcg=op.xcg, model=op.model)[:, :5]
        A = ((F[:5] - F[5:10]) / (2 * hx[:, None])).T
        B = ((F[10:12] - F[12:14]) / (2 * hu[:, None])).T
        return A, B
    batch = d.shape[:-1]
    D = d.reshape(1, -1, d.shape[-1])
    F = state_derivative(X[:, None], U[:, None], delta=D, xcg=op.xcg, model=op.model)[..., :5]
    # F[point, sample, state] -> (sample, state, variable)
    A = ((F[:5] - F[5:10]) / (2 * hx[:, None, None])).transpose(1, 2, 0)
    B = ((F[10:12] - F[12:14]) / (2 * hu[:, None, None])).transpose(1, 2, 0)
    return A.reshape(*batch, 5, 5), B.reshape(*batch, 5, 2)


def cmq_jacobian(op: TrimResult) -> np.ndarray:
    """Exact A_f1: Jacobian of the Cmq moment term ``ρ V S c̄² Cmq(α) q / (4 Iyy)``."""
    k = density(op.h) * S * CBAR**2 / (4.0 * IYY)
    cmq = float(aero.static_coefficients(op.alpha, op.elevator, model=op.model).Cmq)
    A1 = np.zeros((5, 5))
    A1[2, 0] = k * cmq * op.q
    A1[2, 2] = k * op.V * cmq
    if op.q != 0.0:
        da = 1e-6
        cp, cm_ = (
            float(aero.static_coefficients(op.alpha + s, op.elevator, model=op.model).Cmq)
            for s in (da, -da)
        )
        A1[2, 1] = k * op.V * op.q * (cp - cm_) / (2 * da)
    return A1


def linearize(op: TrimResult, *, delta=None, rel_step: float = 1e-7) -> Linearization:
    """Linearise the longitudinal F-16 at a trim.

    Parameters
    ----------
    op : TrimResult
        Operating point from `f16.trim`.
    delta : None, array_like (6,) or mapping, optional
        Uncertainty factors at which A and B are evaluated (default: nominal).
    rel_step : float
        Relative finite-difference step, see `jacobians`.

    Returns
    -------
    Linearization
    """
    d = factors(delta)
    if d.ndim != 1:
        raise InputError(f"delta must be one set of factors; got shape {d.shape}")
    A, B = jacobians(op, delta=d, rel_step=rel_step)
    return Linearization(
        A=A, B=B, C=C_F.copy(), D=np.zeros((3, 2)), A_cmq=cmq_jacobian(op), op=op,
        delta=d.astype(float),
    )


@dataclass(frozen=True)
class UncertainJacobians:
    """The uncertain parts of ``A_f`` and ``B_f`` at one trim (see the module docstring).

    With the normalised factors δ ∈ [−1, 1]^p (Δ_k = b_k δ_k), r_m = 1/(1 + Δ_mass) and
    r_I = 1/(1 + Δ_Iyy)::

        M(δ) = M0 + Σ_k δ_k M_k + (r_I − 1) R3 (M0 + Σ_k δ_k M_k)
                                + (r_m − 1) (Mf + Σ_k δ_k R12 M_k)

    for M = A and B, with R3 the pitch-acceleration row (q'), R12 the rows (V', α') and Mf the
    force part of R12 M0 (∝ 1/m). Names absent from ``names`` contribute nothing.

    Attributes
    ----------
    names : tuple of str
        The uncertain names.
    bounds : tuple of float
        Their relative bounds b_k.
    A, B : ndarray (p, 5, 5), (p, 5, 2)
        Affine coefficients ``M_k`` of δ_k (zero for ``mass`` and ``Iyy``).
    A_force, B_force : ndarray (5, 5), (5, 2)
        The parts of A0, B0 proportional to 1/m (rows 1–2 only).
    """

    names: tuple[str, ...]
    bounds: tuple[float, ...]
    A: np.ndarray
    B: np.ndarray
    A_force: np.ndarray
    B_force: np.ndarray


def uncertainty_jacobians(
    op: TrimResult, names, bounds, *, rel_step: float = 1e-7
) -> UncertainJacobians:
    """Coefficient matrices of the uncertain factors in ``A_f`` and ``B_f`` at ``op``.

    Parameters
    ----------
    op : TrimResult
        Operating point (the nominal trim: the uncertain model is the Jacobian there).
    names : sequence of str
        Names from `f16.UNCERTAIN_COEFFICIENTS`.
    bounds : sequence of float
        One relative bound per name (Δ_k = bounds[k] δ_k).
    rel_step : float
        Finite-difference step, see `jacobians`.

    Returns
    -------
    UncertainJacobians
        Cmq's coefficient is the exact `cmq_jacobian` (times its bound); the other affine
        factors' coefficients are half the difference of the Jacobians at Δ_k = ±1, exact up to
        round-off because f is affine in Δ_k.
    """
    names = check_names(names, "names")
    bounds = tuple(float(b) for b in bounds)
    if len(bounds) != len(names):
        raise InputError(f"bounds must have one entry per name ({len(names)}); got {len(bounds)}")
    p = len(names)
    affine = [k for k, name in enumerate(names) if name not in NONAFFINE and name != "Cmq"]
    D = np.zeros((2 * len(affine) + 2, len(UNCERTAIN_COEFFICIENTS)))
    for i, k in enumerate(affine):
        D[2 * i, INDEX[names[k]]] = 1.0
        D[2 * i + 1, INDEX[names[k]]] = -1.0
    D[-1, INDEX["mass"]] = -0.5  # 1/(1 + Δ_mass) = 2; row -2 is Δ = 0
    A, B = jacobians(op, delta=D, rel_step=rel_step)
    A_k = np.zeros((p, 5, 5))
    B_k = np.zeros((p, 5, 2))
    for i, k in enumerate(affine):
        A_k[k] = bounds[k] * ((A[2 * i] - A[2 * i + 1]) / 2.0)
        B_k[k] = bounds[k] * ((B[2 * i] - B[2 * i + 1]) / 2.0)
    if "Cmq" in names:
        k = names.index("Cmq")
        A_k[k] = bounds[k] * cmq_jacobian(op)
    A_force = np.zeros((5, 5))
    B_force = np.zeros((5, 2))
    A_force[:2] = (A[-1] - A[-2])[:2]
    B_force[:2] = (B[-1] - B[-2])[:2]
    return UncertainJacobians(
        names=names, bounds=bounds, A=A_k, B=B_k, A_force=A_force, B_force=B_force
    )
