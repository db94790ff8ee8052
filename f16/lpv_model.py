"""Uncertain LPV model of the longitudinal F-16 on 10 trim points of the paper's envelope.

Trim definition
---------------
Steady straight flight (q = 0) at a chosen airspeed V and angle of attack α, with throttle,
elevator **and altitude** solved (``f16.trim(V, alpha, gamma=...)``):

* **level flight** (flight-path angle γ = 0) where it needs at most :data:`THROTTLE_DRY`
  (0.70) of throttle;
* otherwise the **steady descent** whose flight-path angle γ < 0 holds the throttle at
  :data:`THROTTLE_DRY` (:func:`design_trim`).

Why: at sea level the 160–200 ft/s, 20–45° envelope trims only on a thin curve, so the altitude
is the free unknown; and level flight at the upper angles of attack needs afterburner (throttle
above the 0.77 kink of the throttle gearing), where the linearised throttle → power-rate gain
is 17 times the dry one and the engine lag five times faster. A grid that mixes dry and
afterburner linearisations makes the interpolated LPV controller change violently between
neighbouring points (an earlier version of this grid did, and its gain-scheduled doublet
responses lagged badly); holding every grid point in the dry regime keeps the engine
dynamics the same across the grid, which is what linear interpolation of the gains assumes.
The simulation starts from the level trim at the design point (180 ft/s, 30°), which is a
level grid point.

Grid
----
With x_cg = 0.30 (the c.g. that reproduces the paper's ±80 % change of A(3,3) for ±100 %
Cmq) α = 20° is not reachable at h ≥ 0 for V ≤ 200 ft/s (it needs h ≈ −760 ft at 200 ft/s), so
the grid's lowest α is 25°. The 10 points are two per airspeed, the lowest level-trimmable
multiple of 5° and 10° above it — a sheared 5 × 2 grid that contains the paper's design point
(180 ft/s, 30°) and spans α 25–45°. The lower row is level flight; the upper row needs more
than 0.70 throttle level and is trimmed in a descent of about 8–12°. :func:`trim_table` gives
altitudes, flight-path angles, controls and residuals; nothing in this docstring is used by
the code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from robustlmi.errors import InputError

from .linearize import Linearization, linearize
from .trim import TrimError, TrimResult, trim

DESIGN_POINTS: tuple[tuple[float, float], ...] = (
    (160.0, 35.0), (160.0, 45.0),
    (170.0, 30.0), (170.0, 40.0),
    (180.0, 30.0), (180.0, 40.0),
    (190.0, 25.0), (190.0, 35.0),
    (200.0, 25.0), (200.0, 35.0),
)
"""The 10 scheduling points (V ft/s, α deg) of the study."""

DESIGN_POINT: tuple[float, float] = (180.0, 30.0)
"""The paper's design / simulation point (V ft/s, α deg)."""

XCG_STUDY: float = 0.30
"""Centre of gravity of the study [fraction of c̄]."""

THROTTLE_DRY: float = 0.70
"""Largest throttle of a grid trim: below the afterburner kink of the gearing (0.77)."""


@dataclass(frozen=True)
class TrimRow:
    """One row of :func:`trim_table`.

    Attributes
    ----------
    V : float
        Airspeed [ft/s].
    alpha_deg : float
        Angle of attack [deg].
    h : float
        Trim altitude [ft].
    gamma_deg : float
        Flight-path angle of the trim [deg] (0: level; < 0: descent).
    throttle : float
        Throttle [0..1].
    elevator : float
        Elevator [deg].
    pow : float
        Engine power [percent].
    residual : float
        max |ẋ| at the trim.
    a33_cmq_percent : float
        Change of A(3,3) for +100 % Cmq [percent].
    """

    V: float
    alpha_deg: float
    h: float
    gamma_deg: float
    throttle: float
    elevator: float
    pow: float
    residual: float
    a33_cmq_percent: float


@dataclass(frozen=True)
class LPVModel:
    """Uncertain LPV model ``A_f(ρ_j, Δ) = A0[j] + Δ A1[j]``, ``B_f(ρ_j)``, ``C_f`` on a grid.

    Attributes
    ----------
    points : ndarray (m, 2)
        Scheduling points (V ft/s, α deg).
    trims : tuple of TrimResult
        Operating points.
    linearizations : tuple of Linearization
        Linear models at the points.
    A0, A1 : ndarray (m, 5, 5)
        Nominal A_f and its Cmq coefficient.
    B : ndarray (m, 5, 2)
        B_f.
    C : ndarray (3, 5)
        C_f (outputs V, q, γ).
    xcg : float
        Centre of gravity [fraction of c̄].
    model : str
        Aerodynamic model.
    """

    points: np.ndarray
    trims: tuple[TrimResult, ...]
    linearizations: tuple[Linearization, ...]
    A0: np.ndarray
    A1: np.ndarray
    B: np.ndarray
    C: np.ndarray
    xcg: float
    model: str

    @property
    def n_points(self) -> int:
        """Number of grid points."""
        return self.points.shape[0]

    def index(self, V: float, alpha_deg: float) -> int:
        """Index of the grid point (V ft/s, α deg); raises if it is not on the grid."""
        hits = np.flatnonzero(
            np.all(np.isclose(self.points, [V, alpha_deg], atol=1e-9), axis=1)
        )
        if hits.size == 0:
            raise InputError(
                f"(V, alpha_deg) must be one of the grid points {self.points.tolist()}; "
                f"got ({V}, {alpha_deg})"
            )
        return int(hits[0])

    def statespace(self, j: int, cmq: float = 0.0):
        """``control.StateSpace`` of point ``j`` at Cmq factor ``cmq``."""
        return self.linearizations[j].statespace(cmq)


def _check_points(points) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 1:
        raise InputError(f"points must be an (m, 2) array of (V ft/s, alpha deg); got {pts.shape}")
    return pts


def design_trim(
    V: float, alpha_deg: float, *, xcg: float = XCG_STUDY, model: str = "tables",
    throttle_max: float = THROTTLE_DRY,
) -> TrimResult:
    """Level trim at (V, α) if it needs at most ``throttle_max``, else the descent that does.

    Parameters
    ----------
    V : float
        Airspeed [ft/s].
    alpha_deg : float
        Angle of attack [deg].
    xcg : float
        Centre of gravity [fraction of c̄].
    model : {"tables", "morelli"}
        Aerodynamic model.
    throttle_max : float
        Throttle of the descent trim [0..1].

    Returns
    -------
    TrimResult
        With ``gamma`` = 0 (level) or the flight-path angle < 0 that gives ``throttle_max``.

    Raises
    ------
    f16.trim.TrimError
        No level trim, or no descent steeper than 0 and shallower than 30° holds the throttle.
    """
    alpha = np.radians(alpha_deg)
    level = trim(V, alpha, xcg=xcg, model=model)
    if level.throttle <= throttle_max:
        return level

    def excess(gamma: float) -> float:
        try:
            return trim(V, alpha, gamma=gamma, xcg=xcg, model=model).throttle - throttle_max
        except TrimError:  # too steep: even idle thrust is too much
            return -1.0

    steep = np.radians(-30.0)
    if excess(steep) >= 0:
        raise TrimError(
            f"no descent shallower than 30° trims (V, alpha) = ({V}, {alpha_deg}°) at throttle "
            f"{throttle_max}"
        )
    gamma = brentq(excess, steep, 0.0, xtol=1e-12)
    return trim(V, alpha, gamma=gamma, xcg=xcg, model=model)


def lpv_model(
    points=DESIGN_POINTS, *, xcg: float = XCG_STUDY, model: str = "tables"
) -> LPVModel:
    """Trim (:func:`design_trim`) and linearise at every point; assemble the LPV model.

    Parameters
    ----------
    points : array_like (m, 2)
        Scheduling points (V ft/s, α deg); default :data:`DESIGN_POINTS`.
    xcg : float
        Centre of gravity [fraction of c̄]; default 0.30.
    model : {"tables", "morelli"}
        Aerodynamic model.

    Returns
    -------
    LPVModel

    Raises
    ------
    f16.trim.TrimError
        A point does not trim.
    """
    pts = _check_points(points)
    trims = tuple(design_trim(V, a, xcg=xcg, model=model) for V, a in pts)
    lins = tuple(linearize(op) for op in trims)
    return LPVModel(
        points=pts,
        trims=trims,
        linearizations=lins,
        A0=np.stack([lin.A for lin in lins]),
        A1=np.stack([lin.A_cmq for lin in lins]),
        B=np.stack([lin.B for lin in lins]),
        C=lins[0].C.copy(),
        xcg=float(xcg),
        model=model,
    )


def trim_table(
    points=DESIGN_POINTS, *, xcg: float = XCG_STUDY, model: str = "tables"
) -> list[TrimRow]:
    """The trim altitudes, controls, residuals and A(3,3) sensitivity at the grid points."""
    m = lpv_model(points, xcg=xcg, model=model)
    return [
        TrimRow(
            V=op.V, alpha_deg=op.alpha_deg, h=op.h, gamma_deg=float(np.degrees(op.gamma)),
            throttle=op.throttle,
            elevator=op.elevator, pow=op.pow, residual=op.residual,
            a33_cmq_percent=lin.a33_cmq_percent,
        )
        for op, lin in zip(m.trims, m.linearizations, strict=True)
    ]
