r"""Compiled (numba) right-hand side of the F-16 plant, row by row, for the campaigns.

`plant_rows` evaluates `f16.state_derivative` — atmosphere (`f16.atmosphere`),
aerodynamic model (`f16.aero`, ``"tables"`` or ``"morelli"``), uncertainty factors
(`f16.uncertainty`), engine (`f16.engine`) and the equations of motion
(`f16.dynamics`) — for a batch of rows in one compiled loop, without NumPy temporaries or
per-call Python overhead. It is what the closed-loop campaigns (`f16.closedloop`) call at
every stage; `f16.state_derivative` stays the public, broadcasting NumPy reference.

The arithmetic follows the NumPy functions operation by operation (same association, same
table data read from those modules, no fast-math, no fused multiply-add), so the two agree to
the last few ulps — the only possible differences are the elementary functions (sin, cos,
pow) of two libm implementations; the tests compare them on random states, inputs and factors
over the envelope for both models. A row's numbers do not depend on the other rows.

Inputs are used as given (no saturation, no checks): the callers pass checked factors
(`f16.uncertainty.factors`) and limited inputs.
"""

from __future__ import annotations

import numba
import numpy as np

from . import aero, engine
from .atmosphere import RHO0
from .dynamics import CBAR, IYY, MASS, G, S
from .uncertainty import INDEX, UNCERTAIN_COEFFICIENTS

__all__ = ["MODEL_CODES", "plant_rows"]

MODEL_CODES: dict[str, int] = {"tables": 0, "morelli": 1}
"""The ``model`` argument of `plant_rows` for each name of `f16.aero.MODELS`."""

N_FACTORS = len(UNCERTAIN_COEFFICIENTS)

# table data, read from the modules that own it (compile-time constants of the kernel)
_A0 = float(aero.ALPHA_GRID_DEG[0])
_A_STEP = float(aero.ALPHA_GRID_DEG[1] - aero.ALPHA_GRID_DEG[0])
_A_LAST = aero.ALPHA_GRID_DEG.size - 2
_E0 = float(aero.DE_GRID_DEG[0])
_E_STEP = float(aero.DE_GRID_DEG[1] - aero.DE_GRID_DEG[0])
_E_LAST = aero.DE_GRID_DEG.size - 2
_CX = np.ascontiguousarray(aero._CX)
_CM = np.ascontiguousarray(aero._CM)
_CZ = np.ascontiguousarray(aero._CZ)
_CZ_DE = aero._CZ_DE
_DXQ = np.ascontiguousarray(aero._DAMP["CXq"])
_DZQ = np.ascontiguousarray(aero._DAMP["CZq"])
_DMQ = np.ascontiguousarray(aero._DAMP["Cmq"])
_PX = np.ascontiguousarray(aero._POLY["Cx0"])
_PZ = np.ascontiguousarray(aero._POLY["Cz0"])
_PM = np.ascontiguousarray(aero._POLY["Cm0"])
_PXQ = np.ascontiguousarray(aero._POLY["Cxq"])
_PZQ = np.ascontiguousarray(aero._POLY["Czq"])
_PMQ = np.ascontiguousarray(aero._POLY["Cmq"])
_XCG_REF = aero.XCG_REF
_IDLE = np.ascontiguousarray(engine._IDLE)
_MIL = np.ascontiguousarray(engine._MIL)
_MAX = np.ascontiguousarray(engine._MAX)
_TG_LO_SLOPE = float(engine._TG["thtl_le_0.77"]["slope"])
_TG_LO_OFFSET = float(engine._TG["thtl_le_0.77"]["offset"])
_TG_HI_SLOPE = float(engine._TG["thtl_gt_0.77"]["slope"])
_TG_HI_OFFSET = float(engine._TG["thtl_gt_0.77"]["offset"])
_RAD2DEG = 180.0 / np.pi  # numpy.degrees multiplies by this constant
_DEG2RAD = np.pi / 180.0  # numpy.radians
_K = (INDEX["Cx"], INDEX["Cz"], INDEX["Cm"], INDEX["Cxq"], INDEX["Czq"], INDEX["Cmq"],
      INDEX["elevator"], INDEX["thrust"], INDEX["mass"], INDEX["Iyy"])
_KX, _KZ, _KM, _KXQ, _KZQ, _KMQ, _KE, _KT, _KMASS, _KIYY = _K


@numba.njit(cache=True, error_model="numpy")
def _cell(x, x0, step, last):  # pragma: no cover - compiled
    """Cell index clamped to the end cells and the unclamped fraction (aero._cell)."""
    s = (x - x0) / step
    fl = np.floor(s)
    i = last if fl > last else (int(fl) if fl >= 0 else 0)  # NaN: 0 (the result stays NaN)
    return i, s - i


@numba.njit(cache=True, error_model="numpy")
def _lookup1(t, i, f):  # pragma: no cover - compiled
    return t[i] + f * (t[i + 1] - t[i])


@numba.njit(cache=True, error_model="numpy")
def _lookup2(t, i, f, j, g):  # pragma: no cover - compiled
    t00 = t[j, i]
    t01 = t[j, i + 1]
    t10 = t[j + 1, i]
    t11 = t[j + 1, i + 1]
    return (1 - g) * (t00 + f * (t01 - t00)) + g * (t10 + f * (t11 - t10))


@numba.njit(cache=True, error_model="numpy")
def _poly(c, a):  # pragma: no cover - compiled
    """Horner, highest coefficient first (aero._poly)."""
    n = c.size
    out = 0.0 + c[n - 1]
    for k in range(n - 2, -1, -1):
        out = out * a + c[k]
    return out


@numba.njit(cache=True, error_model="numpy")
def _static(alpha, de, morelli):  # pragma: no cover - compiled
    """(Cx0, Cz0, Cm0, Cxq, Czq, Cmq) at one (α rad, δe deg) (aero.static_coefficients)."""
    if not morelli:
        a = alpha * _RAD2DEG
        i, f = _cell(a, _A0, _A_STEP, _A_LAST)
        j, g = _cell(de, _E0, _E_STEP, _E_LAST)
        return (_lookup2(_CX, i, f, j, g), _lookup1(_CZ, i, f) + _CZ_DE * de / 25.0,
                _lookup2(_CM, i, f, j, g), _lookup1(_DXQ, i, f), _lookup1(_DZQ, i, f),
                _lookup1(_DMQ, i, f))
    a = alpha
    d = de * _DEG2RAD
    ax, m = _PX, _PM
    cx0 = ax[0] + ax[1] * a + ax[2] * (d * d) + ax[3] * d + ax[4] * a * d + ax[5] * (a * a)
    cx0 = cx0 + ax[6] * a**3.0  # numpy's a**3 is pow(a, 3.0)
    cz0 = _poly(_PZ[:5], a) + _PZ[5] * d
    cm0 = m[0] + m[1] * a + m[2] * d + m[3] * a * d + m[4] * (d * d) + m[5] * (a * a) * d
    cm0 = cm0 + m[6] * d**3.0 + m[7] * a * (d * d)
    return cx0, cz0, cm0, _poly(_PXQ, a), _poly(_PZQ, a), _poly(_PMQ, a)


@numba.njit(cache=True, error_model="numpy")
def _bilinear(t, m, dm, i, dh):  # pragma: no cover - compiled
    s = t[m, i] * (1 - dh) + t[m, i + 1] * dh
    u = t[m + 1, i] * (1 - dh) + t[m + 1, i + 1] * dh
    return s + (u - s) * dm


@numba.njit(cache=True, error_model="numpy")
def _thrust(p, h, mach):  # pragma: no cover - compiled
    """Engine thrust [lbf] (engine.thrust)."""
    sh = h / 1.0e4
    fl = np.floor(sh)
    i = 4 if fl > 4 else (int(fl) if fl >= 0 else 0)
    dh = sh - i
    sm = 5.0 * mach
    fl = np.floor(sm)
    m = 4 if fl > 4 else (int(fl) if fl >= 0 else 0)
    dm = sm - m
    t_mil = _bilinear(_MIL, m, dm, i, dh)
    t_idle = _bilinear(_IDLE, m, dm, i, dh)
    if p < 50.0:
        return t_idle + (t_mil - t_idle) * p * 0.02
    t_max = _bilinear(_MAX, m, dm, i, dh)
    return t_mil + (t_max - t_mil) * (p - 50.0) * 0.02


@numba.njit(cache=True, error_model="numpy")
def _power_rate(p, thtl):  # pragma: no cover - compiled
    """PDOT at power p [%] and throttle thtl (engine.power_rate of engine.tgear)."""
    if thtl <= 0.77:
        c = _TG_LO_SLOPE * thtl + _TG_LO_OFFSET
    else:
        c = _TG_HI_SLOPE * thtl + _TG_HI_OFFSET
    p_hi = p >= 50.0
    if c >= 50.0:
        p2 = c if p_hi else 60.0
    else:
        p2 = 40.0 if p_hi else c
    if p_hi:
        inv_tau = 5.0
    else:
        dp = p2 - p
        inv_tau = 1.0 if dp <= 25.0 else (0.1 if dp >= 50.0 else 1.9 - 0.036 * dp)
    return inv_tau * (p2 - p)


@numba.njit(cache=True, error_model="numpy")
def plant_row(x, thtl, de, d, r, xcg, morelli, out):  # pragma: no cover - compiled
    """``out[r, :6] = f16.state_derivative(x[r, :6], [thtl, de], delta=d[r], xcg, model)``.

    ``x`` (Q, ≥ 6) states, ``thtl`` [-] and ``de`` [deg] the inputs of row r, ``d`` (Q, p)
    factors in the order of `f16.UNCERTAIN_COEFFICIENTS`, ``out`` (Q, ≥ 6); rows are
    indexed rather than sliced (a view per row costs as much as a table look-up).
    """
    V, alpha, q, theta, pw, h = x[r, 0], x[r, 1], x[r, 2], x[r, 3], x[r, 4], x[r, 5]
    # atmosphere
    tfac = 1.0 - 0.703e-5 * h
    temp = 390.0 if h >= 35000.0 else 519.0 * tfac
    rho = RHO0 * tfac**4.14
    mach = V / np.sqrt(1.4 * 1716.3 * temp)
    qbar = 0.5 * rho * V * V
    qhat = q * CBAR / (2.0 * V)
    # aerodynamics
    cx0, cz0, cm0s, cxq, czq, cmq = _static(alpha, de, morelli)
    cx = (1 + d[r, _KX]) * cx0 + (1 + d[r, _KXQ]) * cxq * qhat
    cz = (1 + d[r, _KZ]) * cz0 + (1 + d[r, _KZQ]) * czq * qhat
    cm0 = (1 + d[r, _KM]) * cm0s
    de_factor = d[r, _KE]
    if de_factor != 0.0:
        ex0, ez0, em0, _, _, _ = _static(alpha, 0.0, morelli)
        cx = cx + de_factor * (cx0 - ex0)
        cz = cz + de_factor * (cz0 - ez0)
        cm0 = cm0 + de_factor * (cm0s - em0)
    cm = cm0 + (1 + d[r, _KMQ]) * cmq * qhat + cz * (_XCG_REF - xcg)
    thrust = _thrust(pw, h, mach) * (1 + d[r, _KT])
    # equations of motion
    mass = MASS * (1 + d[r, _KMASS])
    iyy = IYY * (1 + d[r, _KIYY])
    ca, sa = np.cos(alpha), np.sin(alpha)
    st, ct = np.sin(theta), np.cos(theta)
    Uv, Wv = V * ca, V * sa
    qs = qbar * S
    udot = -q * Wv - G * st + (qs * cx + thrust) / mass
    wdot = q * Uv + G * ct + qs * cz / mass
    out[r, 0] = (Uv * udot + Wv * wdot) / V
    out[r, 1] = (Uv * wdot - Wv * udot) / (V * V)
    out[r, 2] = qs * CBAR * cm / iyy
    out[r, 3] = q
    out[r, 4] = _power_rate(pw, thtl)
    out[r, 5] = V * np.sin(theta - alpha)


@numba.njit(cache=True, error_model="numpy")
def plant_rows(x, u, d, xcg, morelli, out):  # pragma: no cover - compiled
    """`plant_row` for every row: x (Q, ≥ 6), u (Q, 2), d (Q, p), out (Q, ≥ 6)."""
    for r in range(x.shape[0]):
        plant_row(x, u[r, 0], u[r, 1], d, r, xcg, morelli, out)
