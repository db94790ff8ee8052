"""Jacobian linearisation of the longitudinal F-16 at a trim, with the exact Cmq part.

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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import aero
from .atmosphere import density
from .dynamics import CBAR, IYY, S, state_derivative
from .trim import TrimResult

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
    delta : ndarray (6,)
        Uncertainty factors at which A and B were evaluated (zero by default).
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
    delta : None, array_like (6,) or mapping
        Uncertainty factors, see :func:`f16.aero.as_delta`.
    rel_step : float
        Step as a fraction of each variable's scale (V 100 ft/s, angles 1 rad, pow 10 %,
        throttle 1, elevator 10 deg).

    Returns
    -------
    A : ndarray (5, 5)
    B : ndarray (5, 2)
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
    d = aero.as_delta(delta)
    F = state_derivative(X, U, delta=d, xcg=op.xcg, model=op.model)[:, :5]
    A = ((F[:5] - F[5:10]) / (2 * hx[:, None])).T
    B = ((F[10:12] - F[12:14]) / (2 * hu[:, None])).T
    return A, B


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
        Operating point from :func:`f16.trim`.
    delta : None, array_like (6,) or mapping, optional
        Uncertainty factors at which A and B are evaluated (default: nominal).
    rel_step : float
        Relative finite-difference step, see :func:`jacobians`.

    Returns
    -------
    Linearization
    """
    A, B = jacobians(op, delta=delta, rel_step=rel_step)
    return Linearization(
        A=A, B=B, C=C_F.copy(), D=np.zeros((3, 2)), A_cmq=cmq_jacobian(op), op=op,
        delta=np.asarray(aero.as_delta(delta), dtype=float).reshape(6),
    )
