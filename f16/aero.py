"""Longitudinal aerodynamic coefficients of the F-16.

Two models of the same wind-tunnel data (NASA TP-1538):

``"tables"`` (default)
    The Stevens & Lewis low-fidelity tables CX(α, δe), CZ(α) with the δe term, CM(α, δe) and
    the damping table (CXq, CZq, Cmq vs α). Look-ups take degrees and are piecewise linear;
    beyond the end cells they are *linearly extrapolated* from the end cells, as the original
    routines do (they clamp the cell index, not the argument).
``"morelli"``
    Morelli's (1998) global polynomials in radians. They replace the damping table; the two are
    never added.

Assembly (both models, β = 0, x_cgr = 0.35)::

    Cx = (1+Δ_Cx) Cx0(α, δe) + Δ_elevator ΔCx_δe + (1+Δ_Cxq) Cxq(α) q̂
    Cz = (1+Δ_Cz) Cz0(α, δe) + Δ_elevator ΔCz_δe + (1+Δ_Czq) Czq(α) q̂
    Cm = (1+Δ_Cm) Cm0(α, δe) + Δ_elevator ΔCm_δe + (1+Δ_Cmq) Cmq(α) q̂ + Cz (x_cgr − x_cg)

with q̂ = q c̄ / (2V), Cz the *total* Cz (including Czq q̂ and the elevator term), and the
elevator increments ΔC_δe = C0(α, δe) − C0(α, 0) (elevator effectiveness). The coefficients
are jointly affine in all the factors. The factors Δ (`f16.uncertainty`) are a mapping
by name or an array whose last axis follows `COEFFICIENTS` (length 6) or
`f16.UNCERTAIN_COEFFICIENTS`; the non-aerodynamic factors there (``Iyy``, ``mass``,
``thrust``) do not change the coefficients and are applied by `f16.state_derivative`.
Data: ``f16/data``.

Where the model extrapolates
----------------------------
The tables span α −10°…45° (`ALPHA_RANGE_DEG`) and δe −24°…24°. The look-ups, like the
book's Fortran routines (``DAMP``, ``CX``, ``CZ``, ``CM``: the cell index is clamped, the
fraction is not), continue the end cells' slopes linearly beyond these edges:

* α above 45°: Stevens & Lewis Table 3.6-2 trims at 130 ft/s at α = 45.6°, i.e. on this
  extrapolation (all four tables); `f16.trim` therefore accepts α within
  `ALPHA_EXTRAPOLATION_DEG` (one table cell, 5°) beyond either edge,
  `ALPHA_MODEL_RANGE_DEG` = (−15°, 50°), and a `f16.trim.TrimResult` says
  whether it used the extrapolation (``extrapolated``);
* δe between ±24° and the ±25° limits (CX, CM);
* Morelli's polynomials (fitted on the same α range) are evaluated as they are.

The engine tables (Mach 0–1, 0–50,000 ft) extrapolate the same way (`f16.engine`);
trims are restricted to 0–50,000 ft and the low-speed envelope is far below Mach 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustlmi.errors import InputError

from ._data import load
from .uncertainty import INDEX, LEGACY_ORDER, factors

COEFFICIENTS: tuple[str, ...] = LEGACY_ORDER
"""The six table factors, in the order of the last axis of a length-6 ``delta`` array (every
uncertain name: `f16.UNCERTAIN_COEFFICIENTS`)."""

MODELS: tuple[str, ...] = ("tables", "morelli")
"""Names of the aerodynamic models."""

XCG_REF: float = 0.35
"""Reference c.g. of the data (fraction of c̄)."""

_TAB = load("stevens_lewis_longitudinal_aero_tables")
_MOR = load("morelli_polynomials")["longitudinal"]

ALPHA_GRID_DEG = np.asarray(_TAB["axes"]["alpha_deg"], dtype=float)
DE_GRID_DEG = np.asarray(_TAB["axes"]["de_deg"], dtype=float)
ALPHA_RANGE_DEG: tuple[float, float] = (float(ALPHA_GRID_DEG[0]), float(ALPHA_GRID_DEG[-1]))
"""Angle-of-attack range of the tables (and of Morelli's fit) [deg]."""
ALPHA_EXTRAPOLATION_DEG: float = 5.0
"""How far beyond `ALPHA_RANGE_DEG` a trim may use the linear extrapolation [deg]
(one table cell: far enough for the book's own 130 ft/s trim at α = 45.6°, not so far that the
end cells' slopes would be trusted over a range they were never measured on)."""
ALPHA_MODEL_RANGE_DEG: tuple[float, float] = (
    ALPHA_RANGE_DEG[0] - ALPHA_EXTRAPOLATION_DEG,
    ALPHA_RANGE_DEG[1] + ALPHA_EXTRAPOLATION_DEG,
)
"""Angle-of-attack range accepted by `f16.trim` [deg]: the tables plus one extrapolated
cell at each end."""

_CX = np.asarray(_TAB["CX"]["table"], dtype=float)  # (de, alpha)
_CM = np.asarray(_TAB["CM"]["table"], dtype=float)
_CZ = np.asarray(_TAB["CZ"]["table"], dtype=float)
_CZ_DE = float(_TAB["CZ"]["de_term"]["coefficient"])
_DAMP = {k: np.asarray(_TAB["damping"][k], dtype=float) for k in ("CXq", "CZq", "Cmq")}
_POLY = {k: np.asarray(_MOR[k]["coefficients"], dtype=float) for k in _MOR}


def check_model(model: str) -> str:
    """Return ``model`` if it names an aerodynamic model, else raise `InputError`."""
    if model not in MODELS:
        raise InputError(f"model must be one of {MODELS}; got {model!r}")
    return model


def _cell(x: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cell index (clamped to the end cells) and fraction (unclamped: extrapolates)."""
    step = grid[1] - grid[0]
    s = (x - grid[0]) / step
    i = np.clip(np.floor(s), 0, grid.size - 2).astype(np.intp)
    return i, s - i


def _lookup1(table: np.ndarray, alpha_deg: np.ndarray) -> np.ndarray:
    i, f = _cell(alpha_deg, ALPHA_GRID_DEG)
    return table[i] + f * (table[i + 1] - table[i])


def _lookup2(table: np.ndarray, alpha_deg: np.ndarray, de_deg: np.ndarray) -> np.ndarray:
    i, f = _cell(alpha_deg, ALPHA_GRID_DEG)
    j, g = _cell(de_deg, DE_GRID_DEG)
    t00 = table[j, i]
    t01 = table[j, i + 1]
    t10 = table[j + 1, i]
    t11 = table[j + 1, i + 1]
    return (1 - g) * (t00 + f * (t01 - t00)) + g * (t10 + f * (t11 - t10))


def _poly(coef: np.ndarray, a: np.ndarray) -> np.ndarray:
    out = np.zeros_like(a) + coef[-1]
    for c in coef[-2::-1]:
        out = out * a + c
    return out


@dataclass(frozen=True)
class StaticCoefficients:
    """Coefficient components at (α, δe) before the q̂ and c.g. terms (arrays).

    Attributes
    ----------
    Cx0, Cz0, Cm0 : ndarray
        Static force and moment coefficients (body axes; Cz positive down) [-].
    Cxq, Czq, Cmq : ndarray
        Damping derivatives with respect to q̂ [-].
    """

    Cx0: np.ndarray
    Cz0: np.ndarray
    Cm0: np.ndarray
    Cxq: np.ndarray
    Czq: np.ndarray
    Cmq: np.ndarray


def static_coefficients(alpha, elevator, *, model: str = "tables") -> StaticCoefficients:
    """Static coefficients and damping derivatives (vectorised, broadcasting).

    Parameters
    ----------
    alpha : array_like
        Angle of attack [rad].
    elevator : array_like
        Elevator deflection [deg], positive trailing edge down.
    model : {"tables", "morelli"}
        Aerodynamic model.

    Returns
    -------
    StaticCoefficients
    """
    check_model(model)
    alpha = np.asarray(alpha, dtype=float)
    de = np.asarray(elevator, dtype=float)
    alpha, de = np.broadcast_arrays(alpha, de)
    if model == "tables":
        a = np.degrees(alpha)
        return StaticCoefficients(
            Cx0=_lookup2(_CX, a, de),
            Cz0=_lookup1(_CZ, a) + _CZ_DE * de / 25.0,
            Cm0=_lookup2(_CM, a, de),
            Cxq=_lookup1(_DAMP["CXq"], a),
            Czq=_lookup1(_DAMP["CZq"], a),
            Cmq=_lookup1(_DAMP["Cmq"], a),
        )
    a = alpha
    d = np.radians(de)
    ax, m, f = _POLY["Cx0"], _POLY["Cm0"], _POLY["Cz0"]
    cx0 = ax[0] + ax[1] * a + ax[2] * d**2 + ax[3] * d + ax[4] * a * d + ax[5] * a**2
    cx0 = cx0 + ax[6] * a**3
    cz0 = _poly(f[:5], a) + f[5] * d  # beta = 0: the (1 - beta^2) factor is 1
    cm0 = m[0] + m[1] * a + m[2] * d + m[3] * a * d + m[4] * d**2 + m[5] * a**2 * d
    cm0 = cm0 + m[6] * d**3 + m[7] * a * d**2
    return StaticCoefficients(
        Cx0=cx0,
        Cz0=cz0,
        Cm0=cm0,
        Cxq=_poly(_POLY["Cxq"], a),
        Czq=_poly(_POLY["Czq"], a),
        Cmq=_poly(_POLY["Cmq"], a),
    )


as_delta = factors
"""Alias of `f16.uncertainty.factors` (the factors as an array in the order of
`f16.UNCERTAIN_COEFFICIENTS`)."""


def coefficients(
    alpha,
    elevator,
    qhat,
    *,
    xcg: float = XCG_REF,
    delta=None,
    model: str = "tables",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Total longitudinal coefficients Cx, Cz, Cm (vectorised).

    Parameters
    ----------
    alpha : array_like
        Angle of attack [rad].
    elevator : array_like
        Elevator [deg], positive trailing edge down.
    qhat : array_like
        Non-dimensional pitch rate ``q c̄ / (2V)`` [-].
    xcg : float or array_like
        Centre of gravity [fraction of c̄].
    delta : None, array_like or mapping
        Relative uncertainty factors, see `f16.uncertainty.factors` (names ``Cx``,
        ``Cz``, ``Cm``, ``Cxq``, ``Czq``, ``Cmq`` and ``elevator`` act here).
    model : {"tables", "morelli"}
        Aerodynamic model.

    Returns
    -------
    Cx, Cz, Cm : ndarray
        Body-axis force coefficients (Cz positive down) and pitching moment (nose up +).
    """
    return total_coefficients(alpha, elevator, qhat, xcg, factors(delta), model)


_AERO_COLUMNS = tuple(INDEX[k] for k in ("Cx", "Cz", "Cm", "Cxq", "Czq", "Cmq", "elevator"))


def total_coefficients(alpha, elevator, qhat, xcg, d: np.ndarray, model: str):
    """`coefficients` for factors ``d`` already parsed by
    `f16.uncertainty.factors` (the batched dynamics parse them once per call)."""
    s = static_coefficients(alpha, elevator, model=model)
    qhat = np.asarray(qhat, dtype=float)
    dx, dz, dm, dxq, dzq, dmq, de = (d[..., k] for k in _AERO_COLUMNS)
    cx = (1 + dx) * s.Cx0 + (1 + dxq) * s.Cxq * qhat
    cz = (1 + dz) * s.Cz0 + (1 + dzq) * s.Czq * qhat
    cm0 = (1 + dm) * s.Cm0
    if np.any(de):  # elevator effectiveness: scale the increments over δe = 0
        s0 = static_coefficients(alpha, np.zeros_like(np.asarray(elevator, dtype=float)),
                                 model=model)
        cx = cx + de * (s.Cx0 - s0.Cx0)
        cz = cz + de * (s.Cz0 - s0.Cz0)
        cm0 = cm0 + de * (s.Cm0 - s0.Cm0)
    cm = cm0 + (1 + dmq) * s.Cmq * qhat + cz * (XCG_REF - np.asarray(xcg))
    return cx, cz, cm
