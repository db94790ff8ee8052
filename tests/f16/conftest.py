"""Fixtures of the F-16 simulation tests: a hand-built scheduled controller."""

from __future__ import annotations

import numpy as np
import pytest

from f16 import DESIGN_POINTS
from robustlmi.lpv import LPVController

# Hand-built, non-stiff test controller (poles ≤ 22 rad/s) on the 10 design points, found by a
# random search for stability of the linearised loops (actuator included) at every point.
# States: ∫e (leaky), filtered e, filtered q, filtered V, ∫V (leaky), e = γ_cmd − γ.
_GAINS_ELEV = np.array([-42.887, -180.017, 141.984, -0.59351, -0.097679])
_GAINS_THR = np.array([1.61794, -4.0565e-4, 1.57276, -0.0168220, 3.29796e-4])
_P = 10.0


def make_hand_controller(fast: float | None = None) -> LPVController:
    """Scheduled PI-type controller; elevator gains scale with (180/V)² (dynamic pressure).

    ``fast``: add a first-order pass-through lag of γ at this bandwidth [rad/s] whose output
    replaces part of the filtered-error state's elevator gain (a stiff mode for ``fast`` ≫ 1/dt
    that should behave like its static limit).
    """
    pts = np.array(DESIGN_POINTS)
    nk = 5 if fast is None else 6
    A = np.zeros((len(pts), nk, nk))
    B = np.zeros((len(pts), nk, 4))
    C = np.zeros((len(pts), 2, nk))
    for j, (V, _a) in enumerate(pts):
        s = (180.0 / V) ** 2
        A[j, :5, :5] = np.diag([-0.02, -_P, -_P, -_P, -0.02])
        B[j, 0, 2], B[j, 0, 3] = -1.0, 1.0
        B[j, 1, 2], B[j, 1, 3] = -_P, _P
        B[j, 2, 1] = _P
        B[j, 3, 0] = _P
        B[j, 4, 0] = 1.0
        C[j, 1, :5] = s * _GAINS_ELEV
        C[j, 0, :5] = _GAINS_THR
        if fast is not None:
            # x6' = fast (γ_cmd − γ − x6): x6 → e; move 10 % of the filtered-e gain onto it
            A[j, 5, 5] = -fast
            B[j, 5, 2], B[j, 5, 3] = -fast, fast
            C[j, 1, 5] = 0.1 * s * _GAINS_ELEV[1]
            C[j, 1, 1] = 0.9 * s * _GAINS_ELEV[1]
    return LPVController(pts, A, B, C, ("V_ft_s", "alpha_deg"))


def make_dense(controller: LPVController, seed: int = 0) -> LPVController:
    """The same controller in random dense state coordinates x = T x' (same input-output map):
    its stage matrices need pivoting and their round-off differs from the diagonal ones."""
    nk = controller.n_k
    T = np.random.default_rng(seed).normal(size=(nk, nk)) + 2 * np.eye(nk)
    Ti = np.linalg.inv(T)
    return LPVController(controller.points, Ti @ controller.A @ T, Ti @ controller.B,
                         controller.C @ T, controller.names)


def make_with_feedthrough(controller: LPVController, D: np.ndarray) -> LPVController:
    """The controller with a feedthrough D_k (m, 2, 4) attached as attribute ``D``."""
    k = LPVController(controller.points, controller.A, controller.B, controller.C,
                      controller.names)
    k.D = np.asarray(D, dtype=float)
    return k


@pytest.fixture(scope="session")
def hand_controller():
    """The factory `make_hand_controller`."""
    return make_hand_controller


@pytest.fixture(scope="session")
def to_dense():
    """The factory `make_dense`."""
    return make_dense


@pytest.fixture(scope="session")
def with_feedthrough():
    """The factory `make_with_feedthrough`."""
    return make_with_feedthrough
