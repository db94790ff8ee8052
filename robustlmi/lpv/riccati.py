"""The exact Riccati path of `robustlmi.lpv.hinfsyn` for one regular plant.

For a single plant with D12 of full column rank and D21 of full row rank, the optimal
level and a γ-suboptimal controller follow from two Riccati equations (Doyle, Glover,
Khargonekar & Francis 1989; Glover & Doyle 1988), in O(n³) per level instead of the
O(n⁵)-O(n⁶) of an interior-point SDP. SLICOT's SB10AD (through slycot, as used by
``control.hinfsyn``) computes the controller at a given level (its ``job=4``); the level
is found here by bisection on "SB10AD returns a controller whose closed loop is stable",
to the relative tolerance `RICCATI_RTOL`.

SB10AD is sometimes wrong (a γ it accepts gives an unstable or too large loop), so every
answer is checked by an independent closed-loop H∞ norm
(`robustlmi.lpv.verify_controller`) and, for the optimum, by the norm that the
controller at the upper end of the bisection achieves: no controller can beat the
optimum, and the one built at ``γ_min (1 + RICCATI_RTOL)`` must reach it within
`OPTIMUM_RTOL`. When either check fails, `robustlmi.lpv.hinfsyn` takes the
LMI path instead and says so.

BLAS and LAPACK run single-threaded here (threadpoolctl): on a machine shared with other
work, multi-threaded LAPACK made each SB10AD call 20-50 times slower (measured 5-12 s
against 0.24 s at n = 100).
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from .plant import GeneralizedPlant
from .reconstruction import is_regular

RICCATI_RTOL: float = 1e-6
"""Relative tolerance of the bisection on γ: ``γ_hi / γ_lo - 1`` at its end."""

OPTIMUM_RTOL: float = 1e-4
"""The controller built at ``γ_min (1 + RICCATI_RTOL)`` must have a closed-loop norm in
``[γ_min (1 - OPTIMUM_RTOL), γ_min (1 + OPTIMUM_RTOL)]``."""

_BRACKET_STEP = 10.0  # factor of the search for a bracket of the optimum
_BRACKET_MAX = 40  # at most this many bracket steps (10^±20 around the start)


@dataclass(frozen=True)
class RiccatiController:
    """A controller from SB10AD at one level.

    Attributes
    ----------
    gamma : float
        The level it was built for (units of e over d).
    A, B, C, D : ndarray
        The controller matrices, shapes (n_x, n_x), (n_x, n_y), (n_u, n_x), (n_u, n_y).
    """

    gamma: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def available() -> bool:
    """True when slycot (SLICOT) is installed."""
    return importlib.util.find_spec("slycot") is not None


def not_applicable(gp, basis, radius, method: str) -> str | None:
    """Why the Riccati path does not apply to a call of hinfsyn, or None when it does."""
    if gp.n_points != 1:
        return f"a grid of {gp.n_points} points (one Lyapunov pair for all)"
    if basis is not None:
        return "a parameter-dependent Lyapunov basis"
    if gp.n_delta:
        return "an uncertain plant"
    if radius is not None:
        return "a feasibility radius (an LMI notion)"
    if method != "auto":
        return f"method={method!r} (an LMI reconstruction)"
    if not is_regular(gp.plants[0].nominal):
        return "a singular plant (D12 or D21 rank deficient)"
    if not available():
        return "slycot is not installed"
    return None


def sb10ad(plant: GeneralizedPlant, gamma: float) -> RiccatiController | None:
    """SB10AD's controller at level γ (``job=4``), or None when it finds none.

    None also when the closed loop SB10AD returns is not stable.
    """
    import slycot

    B = np.hstack([plant.B1, plant.B2])
    C = np.vstack([plant.C1, plant.C2])
    D = np.block([[plant.D11, plant.D12], [plant.D21, plant.D22]])
    args = (plant.n_x, B.shape[1], C.shape[0], plant.n_u, plant.n_y, float(gamma))
    try:
        with threadpool_limits(limits=1):
            out = slycot.sb10ad(*args, plant.A, B, C, D, job=4)
            stable = np.all(np.linalg.eigvals(out[5]).real < 0)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError):
        return None  # SLICOT's refusals come as SlycotArithmeticError / SlycotParameterError
    if not stable:
        return None
    return RiccatiController(float(gamma), *(np.array(m, dtype=float) for m in out[1:5]))


def _start(plant: GeneralizedPlant) -> float:
    """A first level of the right size: the plant's d → e gain scale."""
    a = max(1.0, float(np.linalg.norm(plant.A, 2)))
    scale = float(np.linalg.norm(plant.C1, 2) * np.linalg.norm(plant.B1, 2)) / a
    return max(scale, float(np.linalg.norm(plant.D11, 2)) if plant.D11.size else 0.0, 1e-6)


def _bracket(plant: GeneralizedPlant) -> tuple[float, RiccatiController, int] | str:
    """``(γ_lo, controller at γ_hi, calls)``, no controller at γ_lo; else why not (a str)."""
    gamma = _start(plant)
    found = sb10ad(plant, gamma)
    step = 1.0 / _BRACKET_STEP if found is not None else _BRACKET_STEP
    for calls in range(2, _BRACKET_MAX + 2):
        nxt = gamma * step
        ctrl = sb10ad(plant, nxt)
        if found is not None and ctrl is None:
            return nxt, found, calls
        if found is None and ctrl is not None:
            return gamma, ctrl, calls
        gamma, found = nxt, ctrl if ctrl is not None else found
    if found is not None:
        return f"SB10AD finds controllers down to γ = {gamma:.3g} (an infimum 0?)"
    return f"SB10AD finds no controller at any level up to {gamma:.3g}"


def optimum(plant: GeneralizedPlant, rtol: float = RICCATI_RTOL):
    """The optimal level by bisection on SB10AD, and the controller at its upper end.

    Returns
    -------
    (gamma_min, controller, steps) or str
        ``gamma_min`` is the upper end of the final bracket (a controller exists there),
        ``steps`` the number of SB10AD calls; a str saying why not when no bracket is
        found within 10^±40 of the plant's gain scale (no controller at any level, or
        controllers at every level: an infimum 0).
    """
    found = _bracket(plant)
    if isinstance(found, str):
        return found
    lo, best, steps = found
    while best.gamma / lo > 1.0 + rtol:
        mid = float(np.sqrt(lo * best.gamma))
        ctrl = sb10ad(plant, mid)
        steps += 1
        if ctrl is None:
            lo = mid
        else:
            best = ctrl
    return best.gamma, best, steps
