"""The flight-path-angle command of the doublet campaigns and the ideal model's response to it.

The command (`Doublet`) is piecewise constant. The ideal response is the
interconnection's ideal model (`f16.interconnection.ideal_model`) driven by the same
command, computed by its exact zero-order-hold discretisation on a grid whose step divides the
switching times (exact, since the command is then constant within every step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from robustlmi.errors import InputError

from .interconnection import Weights, ideal_model

__all__ = ["Doublet", "ideal_response"]


@dataclass(frozen=True)
class Doublet:
    """Flight-path-angle doublet command about the trim.

    ``+amplitude`` on ``[start, start + width)``, ``−amplitude`` on
    ``[start + width, start + 2 width)``, zero elsewhere; the run lasts ``duration``.

    Attributes
    ----------
    amplitude_deg : float
        Doublet amplitude [deg] (paper: ±10°).
    start : float
        Time of the first step [s].
    width : float
        Duration of each half [s].
    duration : float
        Length of the run [s].
    """

    amplitude_deg: float = 10.0
    start: float = 1.0
    width: float = 5.0
    duration: float = 20.0

    def __post_init__(self) -> None:
        for name in ("amplitude_deg", "start", "width", "duration"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise InputError(f"Doublet.{name} must be finite; got {value!r}")
        if self.start < 0 or self.width <= 0 or self.duration <= 0:
            raise InputError(
                "Doublet needs start >= 0, width > 0 and duration > 0; got "
                f"start={self.start}, width={self.width}, duration={self.duration}"
            )

    @property
    def switch_times(self) -> tuple[float, float, float]:
        """Times of the three steps [s]."""
        return (self.start, self.start + self.width, self.start + 2 * self.width)

    @property
    def levels_deg(self) -> tuple[float, float, float]:
        """Command level after each step [deg]."""
        return (self.amplitude_deg, -self.amplitude_deg, 0.0)

    def __call__(self, t) -> np.ndarray:
        """Command γ_cmd(t) [rad] (deviation from the trim γ), right-continuous."""
        t = np.asarray(t, dtype=float)
        t1, t2, t3 = self.switch_times
        a = np.radians(self.amplitude_deg)
        return np.where((t >= t1) & (t < t2), a, np.where((t >= t2) & (t < t3), -a, 0.0))

    def steps(self, dt: float) -> int:
        """Number of steps of length ``dt`` in the run, checking that ``dt`` divides the
        duration and every switching time inside it (so no command step falls inside a step).

        Raises
        ------
        InputError
            ``dt`` is not a positive number dividing those times.
        """
        if not (isinstance(dt, int | float | np.floating) and np.isfinite(dt) and dt > 0):
            raise InputError(f"dt must be a positive number of seconds; got {dt!r}")
        for name, value in (
            ("duration", self.duration),
            *(("switch time", s) for s in self.switch_times if s < self.duration),
        ):
            k = value / dt
            if abs(k - round(k)) > 1e-9 * max(1.0, k):
                raise InputError(
                    f"dt must divide the doublet's {name} {value} s (so that no command step "
                    f"falls inside an integration step); got dt = {dt}"
                )
        return round(self.duration / dt)


def ideal_response(weights: Weights, doublet: Doublet, t: np.ndarray, dt: float) -> np.ndarray:
    """Ideal-model γ_id [rad] (deviation from the trim) at the times ``t = k dt``.

    Parameters
    ----------
    weights : f16.interconnection.Weights
        Source of the ideal model.
    doublet : Doublet
        The command; constant within every step of ``dt``.
    t : ndarray (n,)
        The grid ``0, dt, 2 dt, …`` [s].
    dt : float
        Grid step [s].
    """
    sys = ideal_model(weights)
    A, B = np.asarray(sys.A), np.asarray(sys.B)
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2:] = A, B
    E = sla.expm(M * dt)
    Phi, Gam = E[:2, :2], E[:2, 2]
    cmd = doublet(t)
    x = np.zeros(2)
    out = np.empty(t.size)
    for k in range(t.size):
        out[k] = x[0]
        x = Phi @ x + Gam * cmd[k]
    return out
