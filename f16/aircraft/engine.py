"""Stevens & Lewis F-16 engine: thrust tables, throttle gearing and power lag.

Data: ``f16/aircraft/data/engine_thrust_model.json``. Thrust acts along the body x axis.
Power ``pow`` is in percent (0–100); the commanded power ``tgear(throttle)`` is 64.94 throttle
below throttle 0.77 (50 %) and 217.38 throttle − 117.38 above it.
"""

from __future__ import annotations

import numpy as np

from ._data import load

_ENG = load("engine_thrust_model")
_IDLE = np.asarray(_ENG["thrust_idle_lbf"], dtype=float)  # [mach][alt]
_MIL = np.asarray(_ENG["thrust_mil_lbf"], dtype=float)
_MAX = np.asarray(_ENG["thrust_max_lbf"], dtype=float)
_TG = _ENG["tgear"]


def tgear(throttle) -> np.ndarray:
    """Commanded power [percent] for a throttle position in [0, 1] (vectorised)."""
    t = np.asarray(throttle, dtype=float)
    lo, hi = _TG["thtl_le_0.77"], _TG["thtl_gt_0.77"]
    return np.where(
        t <= 0.77, lo["slope"] * t + lo["offset"], hi["slope"] * t + hi["offset"]
    )


def rtau(dp) -> np.ndarray:
    """Reciprocal power-lag time constant [1/s] for a power error ``dp`` [percent]."""
    dp = np.asarray(dp, dtype=float)
    return np.where(dp <= 25.0, 1.0, np.where(dp >= 50.0, 0.1, 1.9 - 0.036 * dp))


def power_rate(pow_, cpow) -> np.ndarray:
    """Rate of the actual power [percent/s] (the ``PDOT`` routine, vectorised).

    Parameters
    ----------
    pow_ : array_like
        Actual power [percent].
    cpow : array_like
        Commanded power ``tgear(throttle)`` [percent].
    """
    p = np.asarray(pow_, dtype=float)
    c = np.asarray(cpow, dtype=float)
    c_hi = c >= 50.0
    p_hi = p >= 50.0
    p2 = np.where(c_hi, np.where(p_hi, c, 60.0), np.where(p_hi, 40.0, c))
    inv_tau = np.where(p_hi, 5.0, rtau(p2 - p))
    return inv_tau * (p2 - p)


def _bilinear(table: np.ndarray, m: np.ndarray, dm: np.ndarray, i: np.ndarray, dh: np.ndarray):
    s = table[m, i] * (1 - dh) + table[m, i + 1] * dh
    t = table[m + 1, i] * (1 - dh) + table[m + 1, i + 1] * dh
    return s + (t - s) * dm


def thrust(pow_, h, mach) -> np.ndarray:
    """Engine thrust [lbf] (the ``THRUST`` routine, vectorised).

    Parameters
    ----------
    pow_ : array_like
        Actual power [percent], 0–100.
    h : array_like
        Altitude [ft]; the tables cover 0–50,000 ft (extrapolated linearly beyond).
    mach : array_like
        Mach number [-]; tables cover 0–1 (extrapolated linearly beyond).
    """
    p = np.asarray(pow_, dtype=float)
    h = np.asarray(h, dtype=float)
    mach = np.asarray(mach, dtype=float)
    sh = h / 1.0e4
    i = np.clip(np.floor(sh), 0, 4).astype(np.intp)
    dh = sh - i
    sm = 5.0 * mach
    m = np.clip(np.floor(sm), 0, 4).astype(np.intp)
    dm = sm - m
    t_mil = _bilinear(_MIL, m, dm, i, dh)
    t_idle = _bilinear(_IDLE, m, dm, i, dh)
    t_max = _bilinear(_MAX, m, dm, i, dh)
    return np.where(
        p < 50.0,
        t_idle + (t_mil - t_idle) * p * 0.02,
        t_mil + (t_max - t_mil) * (p - 50.0) * 0.02,
    )
