"""Uncertain LPV model of the longitudinal F-16 on 10 trim points of the paper's envelope.

Trim definition
---------------
Level flight (γ = 0, q = 0) at a chosen airspeed V and angle of attack α, with throttle,
elevator **and altitude** solved (``f16.trim(V, alpha)``). At sea level the 160–200 ft/s,
20–45° envelope trims only on a thin curve (α ≈ 20.5° at 200 ft/s, 25.3° at 180 ft/s, 31.6° at
160 ft/s for x_cg = 0.30), so the altitude is the free third unknown, as in the prototype the
design notes describe. Level flight then exists on a diagonal band of the (V, α) plane: above
the sea-level curve (h ≥ 0) and below the full-throttle limit.

Grid
----
With x_cg = 0.30 (the c.g. that reproduces the paper's ±80 % change of A(3,3) for ±100 %
Cmq) the band, sampled every 10 ft/s and 5°, holds (V ft/s: α deg) 160: 35–45, 170: 30–45,
180: 30–40, 190: 25–40, 200: 25–35. α = 20° is not reachable at h ≥ 0 for V ≤ 200 ft/s at this
c.g. (it needs h ≈ −760 ft at 200 ft/s), so the grid's lowest α is 25°. The 10 points are two
per airspeed, the lowest trimmable multiple of 5° and 10° above it — a sheared 5 × 2 grid
(rectangular in (V, α − α_low(V))) that contains the paper's design point (180 ft/s, 30°)
and spans α 25–45°:

======  =======  ===================================================
V ft/s  α deg    altitude (tables, x_cg = 0.30; see :func:`trim_table`)
======  =======  ===================================================
160     35, 45   ≈ 3,430 ft, ≈ 9,690 ft
170     30, 40   ≈ 2,560 ft, ≈ 11,160 ft
180     30, 40   ≈ 6,360 ft, ≈ 14,730 ft
190     25, 35   ≈ 3,190 ft, ≈ 14,490 ft
200     25, 35   ≈ 6,600 ft, ≈ 17,610 ft
======  =======  ===================================================

(With x_cg = 0.35 the altitudes are higher, e.g. (180, 30°) at ≈ 7,600 ft, the figure quoted in
the design notes.) :func:`trim_table` recomputes the table with residuals; nothing above is
used by the code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustlmi.errors import InputError

from .linearize import Linearization, linearize
from .trim import TrimResult, trim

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


def lpv_model(
    points=DESIGN_POINTS, *, xcg: float = XCG_STUDY, model: str = "tables"
) -> LPVModel:
    """Trim and linearise at every point and assemble the uncertain LPV model.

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
    trims = tuple(trim(V, np.radians(a), xcg=xcg, model=model) for V, a in pts)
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
            V=op.V, alpha_deg=op.alpha_deg, h=op.h, throttle=op.throttle,
            elevator=op.elevator, pow=op.pow, residual=op.residual,
            a33_cmq_percent=lin.a33_cmq_percent,
        )
        for op, lin in zip(m.trims, m.linearizations, strict=True)
    ]
