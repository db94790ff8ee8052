"""Stevens & Lewis simple atmosphere (the ``ADC`` routine).

``tfac = 1 - 0.703e-5 h``, temperature ``T = 519 tfac`` °R below 35,000 ft and 390 °R above,
density ``rho = rho0 tfac**4.14``, speed of sound ``sqrt(1.4 * 1716.3 T)``. Data:
``f16/aircraft/data/mass_geometry_atmosphere.json``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._data import load

_ATM = load("mass_geometry_atmosphere")["atmosphere_stevens_adc"]
RHO0: float = float(_ATM["rho0_slug_ft3"])
"""Sea-level density [slug/ft^3]."""


@dataclass(frozen=True)
class AirData:
    """Air data at a flight condition (arrays broadcast like the inputs).

    Attributes
    ----------
    rho : ndarray
        Density [slug/ft^3].
    mach : ndarray
        Mach number [-].
    qbar : ndarray
        Dynamic pressure ``0.5 rho V^2`` [lbf/ft^2].
    """

    rho: np.ndarray
    mach: np.ndarray
    qbar: np.ndarray


def density(h) -> np.ndarray:
    """Density [slug/ft^3] at altitude ``h`` [ft] (vectorised)."""
    tfac = 1.0 - 0.703e-5 * np.asarray(h, dtype=float)
    return RHO0 * tfac**4.14


def air_data(V, h) -> AirData:
    """Density, Mach number and dynamic pressure.

    Parameters
    ----------
    V : array_like
        True airspeed [ft/s].
    h : array_like
        Altitude [ft]; broadcasts with ``V``.

    Returns
    -------
    AirData
    """
    V = np.asarray(V, dtype=float)
    h = np.asarray(h, dtype=float)
    tfac = 1.0 - 0.703e-5 * h
    temp = np.where(h >= 35000.0, 390.0, 519.0 * tfac)
    rho = RHO0 * tfac**4.14
    mach = V / np.sqrt(1.4 * 1716.3 * temp)
    return AirData(rho=rho, mach=mach, qbar=0.5 * rho * V * V)
