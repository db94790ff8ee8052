"""Steady straight (wings-level) trim of the longitudinal F-16.

Two definitions, both with q = 0 and θ = α + γ:

* ``trim(V, h=h)`` — flight at airspeed V and altitude h; unknowns (throttle, elevator, α).
* ``trim(V, alpha)`` — flight at airspeed V and angle of attack α; unknowns
  (throttle, elevator, h). This is how the paper's envelope 160–200 ft/s, 20–45° is reached:
  at sea level only a thin band of it trims, while with the altitude free level flight exists
  over a diagonal band (e.g. (180 ft/s, 30°) at about 7,600 ft).

The three equations V' = α' = q' = 0 (pow = tgear(throttle) makes pow' = 0, θ' = q = 0) are
solved by bounded least squares from several starts and then polished by Newton steps with a
central-difference Jacobian, so the reported residual max |ẋ| (over V, α, q, θ, pow) is at the
round-off level. A trim whose controls leave the limits (throttle 0–1, elevator ±25°), whose
α leaves `f16.aircraft.aero.ALPHA_MODEL_RANGE_DEG` (the tables' −10°…45° plus one linearly
extrapolated 5° cell at each end, as the book's look-ups extrapolate: its Table 3.6-2 trims at
130 ft/s at α = 45.6°), or whose altitude leaves 0–50,000 ft raises `TrimError` with
the best residual found. `TrimResult.extrapolated` tells whether a trim lies on the
extrapolation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from robustlmi.checks import real_number
from robustlmi.errors import InputError

from . import aero, engine
from .dynamics import ELEVATOR_LIMITS_DEG, THROTTLE_LIMITS, state_derivative
from .plant_kernel import MODEL_CODES, N_FACTORS, plant_rows

ALTITUDE_RANGE_FT: tuple[float, float] = (0.0, 50000.0)
"""Altitudes accepted for trim [ft] (the span of the engine tables)."""

RESIDUAL_TOL: float = 1e-8
"""Largest accepted residual max |ẋ| of a trim."""


class TrimError(ValueError):
    """No trim exists (or none was found) for the requested flight condition."""


@dataclass(frozen=True)
class TrimResult:
    """An operating point of the longitudinal F-16.

    Attributes
    ----------
    V : float
        True airspeed [ft/s].
    alpha : float
        Angle of attack [rad].
    q : float
        Pitch rate [rad/s] (zero).
    theta : float
        Pitch angle [rad] (α + γ).
    pow : float
        Engine power [percent].
    h : float
        Altitude [ft].
    throttle : float
        Throttle [0..1].
    elevator : float
        Elevator [deg, + trailing edge down].
    residual : float
        max |ẋ| over (V, α, q, θ, pow) at the solution [mixed units per second].
    gamma : float
        Flight-path angle [rad].
    xcg : float
        Centre of gravity [fraction of c̄].
    model : str
        Aerodynamic model.
    status, success, message
        Solver outcome (``"optimal"`` when the residual is below `RESIDUAL_TOL`).
    """

    V: float
    alpha: float
    q: float
    theta: float
    pow: float
    h: float
    throttle: float
    elevator: float
    residual: float
    gamma: float
    xcg: float
    model: str
    status: str = "optimal"
    success: bool = True
    message: str = ""

    @property
    def x(self) -> np.ndarray:
        """State ``[V, alpha, q, theta, pow, h]``."""
        return np.array([self.V, self.alpha, self.q, self.theta, self.pow, self.h])

    @property
    def u(self) -> np.ndarray:
        """Input ``[throttle, elevator]``."""
        return np.array([self.throttle, self.elevator])

    @property
    def alpha_deg(self) -> float:
        """Angle of attack [deg]."""
        return float(np.degrees(self.alpha))

    @property
    def extrapolated(self) -> bool:
        """Whether the trim uses the tables beyond their edges (α outside −10°…45° or
        |δe| > 24°), where the look-ups extrapolate the end cells linearly."""
        lo, hi = aero.ALPHA_RANGE_DEG
        de_lo, de_hi = float(aero.DE_GRID_DEG[0]), float(aero.DE_GRID_DEG[-1])
        return not (lo <= self.alpha_deg <= hi and de_lo <= self.elevator <= de_hi)


def _state(V, alpha, h, thtl, gamma):
    return np.array([V, alpha, 0.0, alpha + gamma, float(engine.tgear(thtl)), h])


def trim(
    V: float,
    alpha: float | None = None,
    *,
    h: float | None = None,
    gamma: float = 0.0,
    xcg: float = 0.35,
    model: str = "tables",
) -> TrimResult:
    """Trim the F-16 in steady straight flight.

    Parameters
    ----------
    V : float
        True airspeed [ft/s], > 0.
    alpha : float, optional
        Angle of attack [rad] inside `f16.aircraft.aero.ALPHA_MODEL_RANGE_DEG` (−15°…50°: the
        tables' −10°…45° and one extrapolated cell each side); give it to solve for the
        altitude. Give either ``alpha`` or ``h``, not both.
    h : float, optional
        Altitude [ft] in 0–50,000; give it to solve for α.
    gamma : float
        Flight-path angle [rad], |γ| < π/2 (0 = level flight).
    xcg : float
        Centre of gravity [fraction of c̄], in [0, 1].
    model : {"tables", "morelli"}
        Aerodynamic model.

    Returns
    -------
    TrimResult

    Raises
    ------
    robustlmi.errors.InputError
        Bad arguments (V ≤ 0, α outside the model's range, both or neither of alpha/h, ...).
    TrimError
        No trim within the limits; the message gives the best residual.
    """
    problem = _TrimProblem.checked(V, alpha, h, gamma, xcg, model)
    best, best_bounded = _search(problem)
    _, z, r, inside = best
    if not inside or r > RESIDUAL_TOL:
        raise TrimError(_no_trim_message(problem, z, r, inside, best_bounded))
    a, hh = problem.unpack(z)
    x = _state(problem.V, a, hh, z[0], problem.gamma)
    res = float(np.max(np.abs(state_derivative(x, z[:2], xcg=problem.xcg,
                                               model=problem.model)[:5])))
    return TrimResult(
        V=problem.V, alpha=float(a), q=0.0, theta=float(a + problem.gamma), pow=float(x[4]),
        h=float(hh), throttle=float(z[0]), elevator=float(z[1]), residual=res,
        gamma=problem.gamma, xcg=problem.xcg, model=problem.model, status="optimal",
        success=True, message=f"trimmed {problem.what()}; residual {res:.2e}",
    )


class _TrimProblem:
    """One trim problem: unknowns ``z = [throttle, elevator deg, alpha rad | h/1e4]`` (α is
    solved when ``h`` is given, the altitude when ``alpha`` is), the residual (V̇, α̇, q̇) from
    the compiled plant (equal to `f16.state_derivative`, without its per-call overhead: the
    solver calls it thousands of times), the bounds and the starting points."""

    def __init__(self, V: float, gamma: float, xcg: float, model: str, solve_h: bool,
                 fixed: float) -> None:
        self.V, self.gamma, self.xcg, self.model = V, gamma, xcg, model
        self.solve_h, self.fixed = solve_h, fixed
        self._code, self._nominal = MODEL_CODES[model], np.zeros((1, N_FACTORS))
        self._xd, self._u = np.empty((1, 6)), np.empty((1, 2))
        lo_a, hi_a = (np.radians(a) for a in aero.ALPHA_MODEL_RANGE_DEG)
        if solve_h:
            third_lo, third_hi = ALTITUDE_RANGE_FT[0] / 1e4, ALTITUDE_RANGE_FT[1] / 1e4
            self.thirds = [0.0, 0.5, 1.0, 1.5, 2.5]
        else:
            third_lo, third_hi = lo_a, hi_a
            self.thirds = list(np.radians([2.0, 10.0, 20.0, 30.0, 40.0, 47.0]))
        self.lower = [THROTTLE_LIMITS[0], ELEVATOR_LIMITS_DEG[0], third_lo]
        self.upper = [THROTTLE_LIMITS[1], ELEVATOR_LIMITS_DEG[1], third_hi]

    @classmethod
    def checked(cls, V, alpha, h, gamma, xcg, model) -> _TrimProblem:
        """The problem of `trim`'s arguments, each checked (InputError naming it)."""
        aero.check_model(model)
        V = real_number("V", V)
        if V <= 0:
            raise InputError(f"V must be a positive airspeed in ft/s; got {V}")
        gamma = real_number("gamma", gamma)
        if abs(gamma) >= np.pi / 2:
            raise InputError(f"gamma must satisfy |gamma| < pi/2 rad; got {gamma}")
        xcg = real_number("xcg", xcg)
        if not 0.0 <= xcg <= 1.0:
            raise InputError(f"xcg must be a fraction of cbar in [0, 1]; got {xcg}")
        lo_a, hi_a = (np.radians(a) for a in aero.ALPHA_MODEL_RANGE_DEG)
        if (alpha is None) == (h is None):
            raise InputError(
                "give exactly one of alpha (altitude is solved) or h (alpha is solved); got "
                f"alpha={alpha!r}, h={h!r}"
            )
        if alpha is not None:
            alpha = real_number("alpha", alpha)
            if not lo_a <= alpha <= hi_a:
                raise InputError(
                    f"alpha must be inside the model's range [{lo_a:.6f}, {hi_a:.6f}] rad "
                    f"({aero.ALPHA_MODEL_RANGE_DEG} deg: the tables and one extrapolated "
                    f"cell); got {alpha} rad ({np.degrees(alpha):.3f} deg)"
                )
            return cls(V, gamma, xcg, model, True, alpha)
        h = real_number("h", h)
        if not ALTITUDE_RANGE_FT[0] <= h <= ALTITUDE_RANGE_FT[1]:
            raise InputError(f"h must be in {ALTITUDE_RANGE_FT} ft; got {h}")
        return cls(V, gamma, xcg, model, False, h)

    def unpack(self, z) -> tuple[float, float]:
        """(α [rad], h [ft]) of the unknowns ``z``."""
        if self.solve_h:
            return self.fixed, z[2] * 1e4
        return z[2], self.fixed

    def residual(self, z) -> np.ndarray:
        """(V̇, α̇, q̇) at the unknowns ``z``."""
        a, hh = self.unpack(z)
        x = _state(self.V, a, hh, z[0], self.gamma)
        self._u[0, 0], self._u[0, 1] = z[0], z[1]
        plant_rows(x[None], self._u, self._nominal, self.xcg, self._code, self._xd)
        return self._xd[0, :3].copy()

    def what(self) -> str:
        """The flight condition in words (for the messages)."""
        return f"V={self.V} ft/s, " + (f"alpha={np.degrees(self.fixed):.4g} deg" if self.solve_h
                                       else f"h={self.fixed} ft")


def _search(problem: _TrimProblem) -> tuple[tuple, tuple]:
    """Bounded least squares from every start, each polished by Newton steps.

    Returns ``best`` = (key, z, residual, inside the bounds) of the polished solutions and
    ``best_bounded`` = (residual, z) of the bounded least-squares ones; the search stops at
    the first start value of the third unknown that gives a trim inside the bounds.
    """
    lower, upper = problem.lower, problem.upper
    best = None
    best_bounded = None
    for third in problem.thirds:
        for thtl0 in (0.2, 0.6):
            z0 = np.array([thtl0, -3.0, third])
            sol = least_squares(
                problem.residual, z0, bounds=(lower, upper), x_scale=[0.1, 1.0, 0.1],
                xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=400,
            )
            rb = float(np.max(np.abs(problem.residual(sol.x))))
            if best_bounded is None or rb < best_bounded[0]:
                best_bounded = (rb, sol.x)
            z = _polish(problem.residual, sol.x)
            r = float(np.max(np.abs(problem.residual(z))))
            inside = all(lower[k] - 1e-12 <= z[k] <= upper[k] + 1e-12 for k in range(3))
            key = (not inside, r)
            if best is None or key < best[0]:
                best = (key, z, r, inside)
        if best[3] and best[2] <= RESIDUAL_TOL:
            break
    return best, best_bounded


def _no_trim_message(problem: _TrimProblem, z, r: float, inside: bool, best_bounded) -> str:
    """Why no trim was found: the limits, and the best residual within them."""
    rb, zb = best_bounded
    ab, hb = problem.unpack(zb)
    text = (
        f"no trim for {problem.what()}, gamma={problem.gamma} rad, xcg={problem.xcg}, "
        f"model={problem.model!r} within "
        f"throttle {THROTTLE_LIMITS}, elevator {ELEVATOR_LIMITS_DEG} deg, "
        + (f"h {ALTITUDE_RANGE_FT} ft" if problem.solve_h
           else f"alpha {aero.ALPHA_MODEL_RANGE_DEG} deg")
        + f"; best residual max|xdot| within the limits = {rb:.3e} at throttle={zb[0]:.4f}, "
        f"elevator={zb[1]:.3f} deg, alpha={np.degrees(ab):.3f} deg, h={hb:.1f} ft"
    )
    if not inside and r <= RESIDUAL_TOL:
        a_u, h_u = problem.unpack(z)
        text += (
            f" (the equations balance only outside the limits: throttle={z[0]:.4f}, "
            f"elevator={z[1]:.3f} deg, alpha={np.degrees(a_u):.3f} deg, h={h_u:.1f} ft)"
        )
    return text


def _polish(fun, z: np.ndarray, iterations: int = 8) -> np.ndarray:
    """Newton steps with a central-difference Jacobian, keeping the best iterate."""
    z = np.array(z, dtype=float)
    f = fun(z)
    best_z, best_r = z.copy(), np.max(np.abs(f))
    steps = np.array([1e-6, 1e-5, 1e-7])
    for _ in range(iterations):
        J = np.empty((3, 3))
        for k in range(3):
            dz = np.zeros(3)
            dz[k] = steps[k]
            J[:, k] = (fun(z + dz) - fun(z - dz)) / (2 * steps[k])
        try:
            z_new = z - np.linalg.solve(J, f)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(z_new)) or np.max(np.abs(z_new - z)) > 10.0:
            break  # an unbounded Newton step has left the model's domain: keep the best so far
        z = z_new
        f = fun(z)
        r = np.max(np.abs(f))
        if r < best_r:
            best_z, best_r = z.copy(), r
        if r < 1e-13:
            break
    return best_z
