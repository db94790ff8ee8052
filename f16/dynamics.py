"""Nonlinear longitudinal equations of motion of the F-16 (Stevens & Lewis), batched.

State ``x = [V, alpha, q, theta, pow, h]``:

===========  ==========  ===========================================
V            ft/s        true airspeed
alpha        rad         angle of attack
q            rad/s       pitch rate
theta        rad         pitch angle
pow          percent     actual engine power (0–100)
h            ft          altitude (for simulation; not in the LPV model)
===========  ==========  ===========================================

Input ``u = [throttle, elevator]`` with throttle in [0, 1] and elevator in degrees, positive
trailing edge down. Wings level, β = 0, p = r = 0. With ``U = V cos α``, ``W = V sin α``::

    U' = −q W − g sin θ + (q̄ S Cx + T)/m,     W' = q U + g cos θ + q̄ S Cz / m
    V' = (U U' + W W')/V,   α' = (U W' − W U')/V²,   q' = q̄ S c̄ Cm / Iyy
    θ' = q,   pow' = PDOT(pow, tgear(throttle)),   h' = V sin(θ − α)

The engine's angular momentum enters only through r, so it vanishes here.
Every function takes a leading batch of states, inputs and uncertainty factors Δ (NumPy
broadcasting, no Python loop), for Monte Carlo simulation over many Δ samples at once.

Uncertainty (`f16.uncertainty`): the aerodynamic and c.g. factors act inside
`f16.aero.coefficients`; ``thrust`` scales T, ``mass`` replaces m by (1 + Δ) m and
``Iyy`` replaces Iyy by (1 + Δ) Iyy. The state derivative is affine in every factor except
``mass`` and ``Iyy``, which enter through 1/(1 + Δ).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustlmi.errors import InputError

from . import aero, engine
from ._data import load
from .atmosphere import air_data
from .uncertainty import INDEX, factors

_MG = load("mass_geometry_atmosphere")
G: float = float(_MG["g_ft_s2"])
"""Gravity [ft/s^2]."""
MASS: float = 636.94
"""Mass [slug]: Stevens & Lewis' W = 20,490.4 lbf with g = 32.17 ft/s^2 (AeroBench's
1/m = 1.57e-3, UMN nlplant.c). The data file's 20,500 lbf / 32.17 = 637.24 slug is within 0.05 %,
but only 636.94 reproduces the published Table 3.6-3 trims to every printed digit."""
WEIGHT: float = MASS * G
"""Weight [lbf]."""
IYY: float = float(_MG["inertia_slug_ft2"]["Iyy"])
"""Pitch moment of inertia [slug ft^2]."""
S: float = float(_MG["geometry"]["S_ft2"])
"""Wing area [ft^2]."""
CBAR: float = float(_MG["geometry"]["cbar_ft"])
"""Mean aerodynamic chord [ft]."""
THROTTLE_LIMITS: tuple[float, float] = tuple(float(v) for v in _MG["limits_stevens"]["throttle"])
"""Throttle range [-]."""
ELEVATOR_LIMITS_DEG: tuple[float, float] = tuple(
    float(v) for v in _MG["limits_stevens"]["elevator_deg"]
)
"""Elevator deflection range [deg]."""

STATE_NAMES: tuple[str, ...] = ("V", "alpha", "q", "theta", "pow", "h")
"""Order of the state vector."""
INPUT_NAMES: tuple[str, ...] = ("throttle", "elevator")
"""Order of the input vector."""


@dataclass(frozen=True)
class Forces:
    """Intermediate quantities of one evaluation (arrays over the batch).

    Attributes
    ----------
    Cx, Cz, Cm : ndarray
        Total coefficients [-].
    thrust : ndarray
        Engine thrust [lbf].
    qbar : ndarray
        Dynamic pressure [lbf/ft^2].
    mach : ndarray
        Mach number [-].
    """

    Cx: np.ndarray
    Cz: np.ndarray
    Cm: np.ndarray
    thrust: np.ndarray
    qbar: np.ndarray
    mach: np.ndarray


def _split(x: np.ndarray, u: np.ndarray):
    if x.shape[-1] != 6:
        raise InputError(
            f"x must have a last axis of length 6 {STATE_NAMES}; got shape {x.shape}"
        )
    if u.shape[-1] != 2:
        raise InputError(
            f"u must have a last axis of length 2 {INPUT_NAMES}; got shape {u.shape}"
        )
    return x[..., 0], x[..., 1], x[..., 2], x[..., 3], x[..., 4], x[..., 5], u[..., 0], u[..., 1]


def forces(x, u, *, delta=None, xcg: float = aero.XCG_REF, model: str = "tables") -> Forces:
    """Aerodynamic coefficients, thrust and air data (see `state_derivative`).

    ``thrust`` is the engine's thrust times ``1 + Δ_thrust``.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    return _forces(x, u, factors(delta), xcg, model)


_THRUST, _MASS, _IYY = INDEX["thrust"], INDEX["mass"], INDEX["Iyy"]


def _forces(x: np.ndarray, u: np.ndarray, d: np.ndarray, xcg, model: str) -> Forces:
    V, alpha, q, _theta, pw, h, _thtl, de = _split(x, u)
    air = air_data(V, h)
    qhat = q * CBAR / (2.0 * V)
    cx, cz, cm = aero.total_coefficients(alpha, de, qhat, xcg, d, model)
    t = engine.thrust(pw, h, air.mach) * (1 + d[..., _THRUST])
    return Forces(Cx=cx, Cz=cz, Cm=cm, thrust=t, qbar=air.qbar, mach=air.mach)


def state_derivative(
    x,
    u,
    *,
    delta=None,
    xcg: float = aero.XCG_REF,
    model: str = "tables",
    saturate: bool = False,
) -> np.ndarray:
    """Time derivative of the longitudinal state, vectorised over a batch.

    Parameters
    ----------
    x : array_like, shape (..., 6)
        States ``[V ft/s, alpha rad, q rad/s, theta rad, pow percent, h ft]``.
    u : array_like, shape (..., 2)
        Inputs ``[throttle 0..1, elevator deg]``.
    delta : None, mapping or array_like, optional
        Relative uncertainty factors: each named quantity is multiplied by ``1 + delta``.
        A mapping ``{name: value or samples}`` with any names of
        `f16.UNCERTAIN_COEFFICIENTS` (values broadcast with the batch), or an array whose
        last axis has length 6 (order `f16.aero.COEFFICIENTS`) or
        ``len(UNCERTAIN_COEFFICIENTS)`` (that order). See `f16.uncertainty.factors`.
    xcg : float or array_like
        Centre of gravity [fraction of c̄]; broadcasts with the batch.
    model : {"tables", "morelli"}
        Aerodynamic model.
    saturate : bool
        Clip throttle to [0, 1] and elevator to ±25 deg before use.

    Returns
    -------
    ndarray, shape = broadcast of the batch shapes + (6,)
        ``[V', alpha', q', theta', pow', h']`` in the units of ``x`` per second.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    aero.check_model(model)
    if saturate:
        u = np.stack(
            [np.clip(u[..., 0], *THROTTLE_LIMITS), np.clip(u[..., 1], *ELEVATOR_LIMITS_DEG)],
            axis=-1,
        )
    V, alpha, q, theta, pw, _h, thtl, _de = _split(x, u)
    d = factors(delta)
    f = _forces(x, u, d, xcg, model)
    mass = MASS * (1 + d[..., _MASS])
    iyy = IYY * (1 + d[..., _IYY])
    ca, sa = np.cos(alpha), np.sin(alpha)
    st, ct = np.sin(theta), np.cos(theta)
    Uv, Wv = V * ca, V * sa
    qs = f.qbar * S
    udot = -q * Wv - G * st + (qs * f.Cx + f.thrust) / mass
    wdot = q * Uv + G * ct + qs * f.Cz / mass
    vdot = (Uv * udot + Wv * wdot) / V
    adot = (Uv * wdot - Wv * udot) / (V * V)
    qdot = qs * CBAR * f.Cm / iyy
    pdot = engine.power_rate(pw, engine.tgear(thtl))
    hdot = V * np.sin(theta - alpha)
    shape = np.broadcast_shapes(vdot.shape, adot.shape, qdot.shape, pdot.shape)
    out = np.empty((*shape, 6))
    out[..., 0] = vdot
    out[..., 1] = adot
    out[..., 2] = qdot
    out[..., 3] = q
    out[..., 4] = pdot
    out[..., 5] = hdot
    return out
