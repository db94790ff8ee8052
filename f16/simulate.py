r"""Gain-scheduled nonlinear closed-loop simulation, batched over Cmq samples (paper, IV.C).

The loop
--------
::

    γ_cmd(t) ─────────────────────────────────────────────┐
                                                           ▼
    x = [V, α, q, θ, pow, h] ──► y = [V−V₀, q−q₀, γ−γ₀, γ_cmd] ──► LPV controller K(ρ)
        ▲                                                              │ ρ = (V ft/s, α deg)
        │        throttle = clip(δth₀ + u₁, 0, 1)                      │ u = C_k(ρ) x_k
        └── F-16 ◄── elevator δe (actuator state) ◄── a/(s+a) ◄── clip(δe₀ + u₂, ±25°)

* Plant: :func:`f16.state_derivative` (nonlinear, with altitude), Cmq multiplied by
  ``1 + Δ``; Δ is fixed during a run.
* Controller: ``x_k' = A_k(ρ) x_k + B_k(ρ) y``, ``u = C_k(ρ) x_k`` with the matrices
  interpolated at every stage of every step from the *measured* (V, α) by
  :meth:`robustlmi.lpv.LPVController.evaluate_batch`. When ρ leaves the hull of the grid it
  is projected onto the hull (Euclidean, in the controller's range-normalised axes) and the
  sample is flagged in ``clipped``.
* Measurements and controls are those of the weighted plant
  (:data:`f16.interconnection.MEASUREMENT_NAMES`: ft/s, rad/s, rad, rad;
  :data:`~f16.interconnection.CONTROL_NAMES`: throttle [-], elevator command [deg]), as
  deviations from the trim at the design point.
* Elevator actuator: the weighted plant's first-order servo ``a/(s + a)``,
  ``a = Weights.actuator_bandwidth`` (20.2 rad/s); its input (the total elevator command) is
  limited to ±25°, so its output, the deflection, stays within ±25° too. An optional rate limit
  (``elevator_rate_limit``, deg/s; Stevens & Lewis use 60°/s) is off by default because the
  synthesis model has none. Throttle acts directly (the engine lag is in the model), limited
  to [0, 1].
* Command: a flight-path-angle doublet (:class:`Doublet`), by default +10° on [1 s, 6 s),
  −10° on [6 s, 11 s), 0 afterwards, 20 s in all, from the level trim at (180 ft/s, 30°).
  The ideal response is the interconnection's ideal model
  (:func:`f16.interconnection.ideal_model`) driven by the same command, computed by its exact
  zero-order-hold discretisation (exact, since the command is piecewise constant on the grid).

Integrator, and how the stiffness is handled
--------------------------------------------
Controllers (16)–(18) built near the nominal optimum have poles at 1e6–1e8 rad/s (I − RS is
nearly singular), robust ones at 1e3–1e4 rad/s; the airframe, engine and actuator are slower
than ≈ 50 rad/s. The closed loop is therefore integrated by a fixed-step additive
(implicit–explicit) Runge–Kutta method, Kennedy & Carpenter's ARK4(3)6L[2]SA (order 4,
6 stages, the pair SUNDIALS ships as ``ARK436L2SA``):

* explicit part: airframe, engine and actuator, evaluated at each stage with the controller
  output of that stage (4th-order explicit RK, real stability boundary ≈ 4.2/h);
* implicit part: the whole controller right-hand side ``A_k(ρ) x_k + B_k(ρ) y``. Its
  ESDIRK tableau (γ = 1/4) is L-stable and stiffly accurate, so modes with |λ| h ≫ 1 are
  damped (R(∞) = 0) instead of exploding. Because the implicit part has no component in the
  plant states, each stage's plant states, hence ρ, y and the interpolated matrices, are
  known before the implicit solve, and the stage equation is *linear*:
  ``(I − h/4 · A_k(ρ_i)) x_k,i = r_i + h/4 · B_k(ρ_i) y_i`` — one batched
  :func:`numpy.linalg.solve` of shape (N, n_k, n_k) per stage; no Newton iteration.
* conditioning: the stage derivative of the implicit part is recovered from the solve,
  ``(x_k,i − r_i)/(h/4)``, not re-evaluated as ``A_k x_k`` (which would multiply round-off
  by ‖A_k‖ ≈ 1e9); the step's controller state is the last stage (stiffly accurate), not a
  weighted sum of stiff derivatives. ``I − h/4 A_k`` is diagonally dominated by its fast
  modes and well conditioned where A_k is not (condition ≈ 1 + h‖A_k‖/4 relative to A_k's
  own spread, handled by LU with pivoting).
* caveat: an L-stable method also damps *unstable* fast modes (R(z) → 0 for z → +∞), which
  would hide a real, micro-second instability. :func:`simulate` therefore checks the
  controller's poles at the grid points and warns (:class:`FastUnstablePoleWarning`, and
  ``result.fast_unstable_poles``) when one has Re λ > 0.1/dt.

The step must divide the doublet's switching times so that no discontinuity of the command
falls inside a step (the order is then kept across the switches). The default dt = 0.01 s.

Departure
---------
After every step a sample whose new state is non-finite, whose α leaves the aerodynamic
tables' range (:data:`f16.aero.ALPHA_RANGE_DEG`, −10°…45°, beyond which the tables are only
extrapolated) or whose airspeed falls below ``v_min`` (default :data:`V_MIN_DEPARTURE`,
80 ft/s: less than half the trim speed, far below the 160 ft/s edge of the envelope) is
flagged as departed. The step is rejected for that sample: its state stays at the last valid
value for the rest of the run and it is dropped from all further computation, so it neither
stops nor perturbs the others (every sample's arithmetic is independent of the rest of the
batch).
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import scipy.linalg as sla
from tqdm.auto import tqdm

from robustlmi._checks import as_generator
from robustlmi.errors import InputError
from robustlmi.lpv import LPVController
from robustlmi.uncertainty import Distribution, TruncatedNormal, Uniform

from . import aero
from .dynamics import ELEVATOR_LIMITS_DEG, THROTTLE_LIMITS, state_derivative
from .interconnection import CONTROL_NAMES, MEASUREMENT_NAMES, Weights, ideal_model
from .lpv_model import DESIGN_POINT, XCG_STUDY
from .trim import TrimResult, trim

__all__ = [
    "DISTRIBUTIONS",
    "V_MIN_DEPARTURE",
    "Doublet",
    "FastUnstablePoleWarning",
    "SimulationResult",
    "simulate",
    "simulate_solve_ivp",
]

V_MIN_DEPARTURE: float = 80.0
"""Default airspeed below which a sample is declared departed [ft/s]."""

DISTRIBUTIONS: tuple[str, ...] = ("uniform", "normal")
"""Names accepted by ``distribution``: uniform on [-1, 1]; normal N(0, std²) truncated to it."""

_N_STATE = 6


class FastUnstablePoleWarning(UserWarning):
    """The controller has an unstable pole too fast for the step: the L-stable integrator
    would damp it, so the simulation would not show the (real) instability."""


def _tableau() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """ARK4(3)6L[2]SA (Kennedy & Carpenter 2003): explicit A, implicit A, b, c."""
    F = Fraction
    ae = [
        [],
        [F(1, 2)],
        [F(13861, 62500), F(6889, 62500)],
        [F(-116923316275, 2393684061468), F(-2731218467317, 15368042101831),
         F(9408046702089, 11113171139209)],
        [F(-451086348788, 2902428689909), F(-2682348792572, 7519795681897),
         F(12662868775082, 11960479115383), F(3355817975965, 11060851509271)],
        [F(647845179188, 3216320057751), F(73281519250, 8382639484533),
         F(552539513391, 3454668386233), F(3354512671639, 8306763924573), F(4040, 17871)],
    ]
    b = [F(82889, 524892), F(0), F(15625, 83664), F(69875, 102672), F(-2260, 8211), F(1, 4)]
    ai = [
        [],
        [F(1, 4)],
        [F(8611, 62500), F(-1743, 31250)],
        [F(5012029, 34652500), F(-654441, 2922500), F(174375, 388108)],
        [F(15267082809, 155376265600), F(-71443401, 120774400), F(730878875, 902184768),
         F(2285395, 8070912)],
        b[:5],
    ]
    s = 6
    AE = np.zeros((s, s))
    AI = np.zeros((s, s))
    for i in range(s):
        AE[i, :i] = [float(v) for v in ae[i]]
        AI[i, :i] = [float(v) for v in ai[i]]
        if i > 0:
            AI[i, i] = 0.25
    c = np.array([float(sum(ae[i], F(0))) for i in range(s)])
    return AE, AI, np.array([float(v) for v in b]), c


ARK_AE, ARK_AI, ARK_B, ARK_C = _tableau()
"""The ARK4(3)6L[2]SA coefficients used by :func:`simulate` (explicit A, implicit A, b, c)."""
_GAMMA = 0.25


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


@dataclass
class SimulationResult:
    """Batched closed-loop doublet simulation.

    Arrays are indexed ``[time, sample, ...]``.

    Attributes
    ----------
    t : ndarray (n_t,)
        Recorded times [s].
    states : ndarray (n_t, N, 6)
        ``[V ft/s, α rad, q rad/s, θ rad, pow percent, h ft]``; frozen after a departure.
    inputs : ndarray (n_t, N, 2)
        Applied ``[throttle 0..1, elevator deflection deg]`` (the actuator's output).
    elevator_command : ndarray (n_t, N)
        Total elevator command after the ±25° limit, the actuator's input [deg].
    controller_output : ndarray (n_t, N, 2)
        Raw controller output ``u = C_k x_k`` (throttle [-], elevator command [deg]), a
        deviation from the trim, before the limits.
    command : ndarray (n_t,)
        Flight-path-angle command, absolute (trim γ + doublet) [rad].
    ideal : ndarray (n_t,)
        Ideal-model response to the command, absolute [rad].
    cmq : ndarray (N,)
        The Cmq factors Δ (Cmq multiplied by 1 + Δ).
    departed : ndarray (N,) of bool
        Sample left the valid region (see the module notes).
    departure_time : ndarray (N,)
        Time of the departure [s]; NaN if none.
    departure_reason : ndarray (N,) of str
        ``"alpha"``, ``"airspeed"``, ``"non-finite"`` or ``""`` (no departure).
    clipped : ndarray (n_t, N) of bool
        ρ = (V, α) lay outside the hull of the controller grid at some stage of the step that
        starts at this time (the matrices were taken at its projection).
    trim : TrimResult
        The initial operating point.
    dt : float
        Integration step [s].
    doublet : Doublet
        The command.
    distribution : str
        How ``cmq`` was drawn (``"uniform"``, ``"normal"``, a distribution's repr, or
        ``"given"``).
    seed : int or None
        Seed that reproduces the samples (when known).
    controller_pole_max : float
        Largest controller pole magnitude over the grid [rad/s] (stiffness).
    fast_unstable_poles : bool
        The controller has an unstable pole faster than 0.1/dt (see the module notes).
    status, success, message : str, bool, str
        ``"completed"`` (every sample to the end) or ``"departed"`` (some were frozen);
        ``success`` is True for ``"completed"``.
    """

    t: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    elevator_command: np.ndarray
    controller_output: np.ndarray
    command: np.ndarray
    ideal: np.ndarray
    cmq: np.ndarray
    departed: np.ndarray
    departure_time: np.ndarray
    departure_reason: np.ndarray
    clipped: np.ndarray
    trim: TrimResult
    dt: float
    doublet: Doublet
    distribution: str
    seed: int | None
    controller_pole_max: float
    fast_unstable_poles: bool
    status: str = "completed"
    success: bool = True
    message: str = ""
    extras: dict = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return self.cmq.shape[0]

    @property
    def gamma(self) -> np.ndarray:
        """Flight-path angle θ − α [rad], shape (n_t, N)."""
        return self.states[..., 3] - self.states[..., 1]

    @property
    def clipped_any(self) -> np.ndarray:
        """Samples whose ρ left the grid hull at some time, shape (N,)."""
        return self.clipped.any(axis=0)

    @property
    def n_departed(self) -> int:
        """Number of departed samples."""
        return int(self.departed.sum())


# ---------------------------------------------------------------------------------------------
# Scheduling: hull test and projection onto the controller grid's convex hull
# ---------------------------------------------------------------------------------------------


class _Schedule:
    """Hull membership and projection of ρ in the controller's range-normalised axes."""

    def __init__(self, controller: LPVController) -> None:
        pts = np.asarray(controller.points, dtype=float)
        self.low = pts.min(axis=0)
        self.high = pts.max(axis=0)
        span = self.high - self.low
        self.span = np.where(span > 0, span, 1.0)
        self.box = controller.rectangular or pts.shape[1] == 1
        self.edges = None
        if not self.box:
            from scipy.spatial import ConvexHull

            z = (pts - self.low) / self.span
            hull = ConvexHull(z)
            self.eq = hull.equations  # outward normals n, offsets d: n·z + d ≤ 0 inside
            if z.shape[1] == 2:
                v = z[hull.vertices]  # counter-clockwise in 2-D
                self.edges = (v, np.roll(v, -1, axis=0))

    def project(self, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (ρ projected onto the hull, outside flags) for ρ of shape (Q, s)."""
        if self.box:
            out = np.any((rho < self.low) | (rho > self.high), axis=1)
            return np.clip(rho, self.low, self.high), out
        z = (rho - self.low) / self.span
        # A relative tolerance well above round-off and far below anything physical
        # (1e-9 of the grid's range is 4e-8 ft/s in V).
        out = np.any(z @ self.eq[:, :-1].T + self.eq[:, -1] > 1e-9, axis=1)
        if not out.any():
            return rho, out
        if self.edges is None:
            return rho, out  # the controller projects (clip=True) in > 2 dimensions
        p, q = self.edges
        zo = z[out][:, None, :]
        d = q - p
        s = np.clip(np.sum((zo - p) * d, axis=2) / np.sum(d * d, axis=1), 0.0, 1.0)
        cand = p + s[..., None] * d
        k = np.argmin(np.sum((cand - zo) ** 2, axis=2), axis=1)
        zp = cand[np.arange(k.size), k]
        # Pull onto the hull side of the boundary by a hair so the interpolator's own
        # point location never sees it as outside.
        centre = self.edges[0].mean(axis=0)
        zp = zp + 1e-12 * (centre - zp)
        res = rho.copy()
        res[out] = self.low + zp * self.span
        return res, out


# ---------------------------------------------------------------------------------------------
# The closed loop
# ---------------------------------------------------------------------------------------------


class _Loop:
    """Closed-loop right-hand sides shared by the batched integrator and the solve_ivp one."""

    def __init__(
        self,
        controller: LPVController,
        op: TrimResult,
        weights: Weights,
        xcg: float,
        model: str,
        doublet: Doublet,
        elevator_rate_limit: float | None,
    ) -> None:
        self.K = controller
        self.sched = _Schedule(controller)
        self.op = op
        self.x0 = op.x
        self.gamma0 = op.theta - op.alpha
        self.a = weights.actuator_bandwidth
        self.xcg = xcg
        self.model = model
        self.doublet = doublet
        self.rate = elevator_rate_limit
        self.nk = controller.n_k

    def matrices(self, xp: np.ndarray):
        """Controller matrices at the measured ρ = (V ft/s, α deg), and the clipped flags."""
        rho = np.stack([xp[:, 0], np.degrees(xp[:, 1])], axis=1)
        rho, out = self.sched.project(rho)
        A, B, C = self.K.evaluate_batch(rho, clip=True)
        return A, B, C, out

    def measure(self, xp: np.ndarray, t: float) -> np.ndarray:
        """Measurement vector y (ft/s, rad/s, rad, rad) of the weighted plant."""
        y = np.empty((xp.shape[0], 4))
        y[:, 0] = xp[:, 0] - self.x0[0]
        y[:, 1] = xp[:, 2] - self.x0[2]
        y[:, 2] = (xp[:, 3] - xp[:, 1]) - self.gamma0
        y[:, 3] = self.doublet(t)
        return y

    def actuation(self, u: np.ndarray, xa: np.ndarray):
        """Throttle and elevator command after the limits, from the controller output u."""
        thr = np.clip(self.op.throttle + u[:, 0], *THROTTLE_LIMITS)
        cmd = np.clip(self.op.elevator + u[:, 1], *ELEVATOR_LIMITS_DEG)
        return thr, cmd

    def explicit(self, xp, xa, u, delta):
        """Airframe and actuator derivatives (the explicit part)."""
        thr, cmd = self.actuation(u, xa)
        de = np.clip(xa, *ELEVATOR_LIMITS_DEG)
        dx = state_derivative(
            xp, np.stack([thr, de], axis=1), delta=delta, xcg=self.xcg, model=self.model
        )
        dxa = self.a * (cmd - xa)
        if self.rate is not None:
            dxa = np.clip(dxa, -self.rate, self.rate)
        return dx, dxa

    def rhs(self, t: float, z: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """Full closed-loop derivative of one sample ``[x (6), δe (1), x_k]`` (for solve_ivp)."""
        xp = z[None, :_N_STATE]
        xa = z[None, _N_STATE]
        xk = z[None, _N_STATE + 1 :]
        A, B, C, _ = self.matrices(xp)
        u = np.einsum("qij,qj->qi", C, xk)
        dx, dxa = self.explicit(xp, xa, u, delta)
        y = self.measure(xp, t)
        dk = np.einsum("qij,qj->qi", A, xk) + np.einsum("qij,qj->qi", B, y)
        return np.concatenate([dx[0], dxa, dk[0]])


# ---------------------------------------------------------------------------------------------
# Argument handling
# ---------------------------------------------------------------------------------------------


def _check_controller(controller) -> None:
    if not isinstance(controller, LPVController):
        raise InputError(
            f"controller must be a robustlmi.lpv.LPVController; got {type(controller).__name__}"
        )
    if controller.points.shape[1] != 2:
        raise InputError(
            "controller must be scheduled on 2 variables (V ft/s, alpha deg); got "
            f"{controller.points.shape[1]}"
        )
    n_y, n_u = controller.B.shape[2], controller.C.shape[1]
    if n_y != len(MEASUREMENT_NAMES) or n_u != len(CONTROL_NAMES):
        raise InputError(
            f"controller must take {len(MEASUREMENT_NAMES)} measurements {MEASUREMENT_NAMES} "
            f"and give {len(CONTROL_NAMES)} controls {CONTROL_NAMES}; got B_k with {n_y} "
            f"columns and C_k with {n_u} rows"
        )


def _samples(n_samples, cmq, distribution, std, rng) -> tuple[np.ndarray, str, int | None]:
    if cmq is not None:
        arr = np.asarray(cmq, dtype=float)
        if arr.ndim == 0:
            arr = arr.reshape(1)
        if arr.ndim != 1 or arr.size < 1 or not np.all(np.isfinite(arr)):
            raise InputError(
                f"cmq must be a non-empty 1-D array of finite factors; got shape {arr.shape}"
            )
        return arr.copy(), "given", None
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer):
        raise InputError(f"n_samples must be a positive integer; got {n_samples!r}")
    if n_samples < 1:
        raise InputError(f"n_samples must be a positive integer; got {n_samples}")
    gen, seed = as_generator(rng)
    if isinstance(distribution, Distribution):
        dist, name = distribution, repr(distribution)
    elif distribution == "uniform":
        dist, name = Uniform(-1.0, 1.0), "uniform"
    elif distribution == "normal":
        if not (np.isfinite(std) and std > 0):
            raise InputError(f"std must be a positive number; got {std!r}")
        dist, name = TruncatedNormal(0.0, std, -1.0, 1.0), f"normal(std={std:g})"
    else:
        raise InputError(
            f"distribution must be one of {DISTRIBUTIONS} or a robustlmi Distribution; "
            f"got {distribution!r}"
        )
    draws = np.asarray(dist.sample(int(n_samples), gen), dtype=float).reshape(int(n_samples), -1)
    if draws.shape[1] != 1:
        raise InputError(f"distribution must be scalar; it draws {draws.shape[1]} values")
    return draws[:, 0], name, seed


def _check_grid(dt, doublet: Doublet) -> int:
    if not (isinstance(dt, int | float | np.floating) and np.isfinite(dt) and dt > 0):
        raise InputError(f"dt must be a positive number of seconds; got {dt!r}")
    for name, value in (
        ("duration", doublet.duration),
        *(("switch time", s) for s in doublet.switch_times if s < doublet.duration),
    ):
        k = value / dt
        if abs(k - round(k)) > 1e-9 * max(1.0, k):
            raise InputError(
                f"dt must divide the doublet's {name} {value} s (so that no command step falls "
                f"inside an integration step); got dt = {dt}"
            )
    return round(doublet.duration / dt)


def _setup(controller, trim_point, xcg, model, weights, doublet):
    _check_controller(controller)
    aero.check_model(model)
    w = weights if weights is not None else Weights()
    if not isinstance(w, Weights):
        raise InputError(f"weights must be an f16.interconnection.Weights; got {type(w).__name__}")
    d = doublet if doublet is not None else Doublet()
    if not isinstance(d, Doublet):
        raise InputError(f"doublet must be an f16.simulate.Doublet; got {type(d).__name__}")
    if trim_point is None:
        op = trim(DESIGN_POINT[0], np.radians(DESIGN_POINT[1]), xcg=xcg, model=model)
    elif isinstance(trim_point, TrimResult):
        op = trim_point
    else:
        raise InputError(f"trim_point must be an f16.TrimResult or None; got {trim_point!r}")
    return op, w, d


def _pole_check(controller: LPVController, dt: float) -> tuple[float, bool]:
    eig = np.concatenate([np.linalg.eigvals(a) for a in controller.A])
    fast_unstable = bool(np.any(eig.real > 0.1 / dt))
    if fast_unstable:
        worst = float(eig.real.max())
        warnings.warn(
            f"controller has an unstable pole at Re λ = {worst:.3g} rad/s, far beyond the "
            f"step's resolution 1/dt = {1 / dt:.3g} rad/s: the L-stable integrator damps it, "
            "so the simulated loop looks stable while the continuous one is not",
            FastUnstablePoleWarning,
            stacklevel=3,
        )
    return float(np.max(np.abs(eig))), fast_unstable


def _ideal(weights: Weights, doublet: Doublet, t: np.ndarray, dt: float) -> np.ndarray:
    """Ideal-model γ_id on the grid t (exact ZOH: the command is constant within each step)."""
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


# ---------------------------------------------------------------------------------------------
# Public API
# ---------------------------------------------------------------------------------------------


def simulate(
    controller: LPVController,
    n_samples: int = 100,
    *,
    cmq=None,
    distribution: str | Distribution = "uniform",
    std: float = 0.5,
    rng: np.random.Generator | int | None = None,
    doublet: Doublet | None = None,
    dt: float = 0.01,
    trim_point: TrimResult | None = None,
    xcg: float = XCG_STUDY,
    model: str = "tables",
    weights: Weights | None = None,
    elevator_rate_limit: float | None = None,
    v_min: float = V_MIN_DEPARTURE,
    record_every: int = 1,
    progress: bool = False,
) -> SimulationResult:
    """Closed-loop doublet response of the nonlinear F-16 for N Cmq samples at once.

    Parameters
    ----------
    controller : robustlmi.lpv.LPVController
        Gain-scheduled controller on (V ft/s, α deg) with the weighted plant's 4 measurements
        and 2 controls (e.g. from :func:`robustlmi.lpv.synthesize_controller` on
        :func:`f16.interconnection.weighted_lpv_plant`).
    n_samples : int
        Number N of Cmq samples to draw (ignored when ``cmq`` is given).
    cmq : array_like (N,), optional
        Explicit Cmq factors Δ (Cmq multiplied by 1 + Δ), instead of drawing them.
    distribution : {"uniform", "normal"} or robustlmi Distribution
        Uniform on [-1, 1], or N(0, std²) truncated to [-1, 1], or any scalar distribution.
    std : float
        Standard deviation of the ``"normal"`` option [-].
    rng : numpy Generator, int or None
        Random source for the samples (the seed is recorded).
    doublet : Doublet, optional
        Command (default ±10°, steps at 1, 6, 11 s, 20 s long).
    dt : float
        Fixed step [s]; must divide the doublet's switching times and duration.
    trim_point : TrimResult, optional
        Initial trim; default ``f16.trim(180 ft/s, 30°, xcg=xcg)``, level flight at the
        design point. Measurements are deviations from it.
    xcg : float
        Centre of gravity [fraction of c̄] (default 0.30, the study's).
    model : {"tables", "morelli"}
        Aerodynamic model.
    weights : f16.interconnection.Weights, optional
        Source of the actuator bandwidth and the ideal model (must be those of the design).
    elevator_rate_limit : float, optional
        Elevator rate limit [deg/s]; None (default) for none.
    v_min : float
        Departure airspeed [ft/s].
    record_every : int
        Record every k-th step (the integration step is ``dt`` regardless).
    progress : bool
        Show a tqdm bar over the time steps.

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        Bad controller dimensions, sample count, distribution, step or options.

    Warns
    -----
    FastUnstablePoleWarning
        The controller has an unstable pole the step cannot resolve.
    """
    op, w, d = _setup(controller, trim_point, xcg, model, weights, doublet)
    n_steps = _check_grid(dt, d)
    if isinstance(record_every, bool) or not isinstance(record_every, int | np.integer):
        raise InputError(f"record_every must be a positive integer; got {record_every!r}")
    if record_every < 1 or n_steps % record_every:
        raise InputError(
            f"record_every must be a positive divisor of the {n_steps} steps; got {record_every}"
        )
    if elevator_rate_limit is not None and not elevator_rate_limit > 0:
        raise InputError(
            f"elevator_rate_limit must be > 0 deg/s or None; got {elevator_rate_limit}"
        )
    if not (np.isfinite(v_min) and v_min > 0):
        raise InputError(f"v_min must be a positive airspeed [ft/s]; got {v_min!r}")
    cmq_s, dist_name, seed = _samples(n_samples, cmq, distribution, std, rng)
    pole_max, fast_unstable = _pole_check(controller, dt)
    loop = _Loop(controller, op, w, xcg, model, d, elevator_rate_limit)
    N, nk, h = cmq_s.size, controller.n_k, float(dt)

    delta = np.zeros((N, len(aero.COEFFICIENTS)))
    delta[:, aero.COEFFICIENTS.index("Cmq")] = cmq_s
    xp = np.tile(op.x, (N, 1))
    xa = np.full(N, op.elevator)
    xk = np.zeros((N, nk))  # equilibrium with y = 0: the loop starts at the trim

    n_rec = n_steps // record_every + 1
    t_rec = np.arange(n_rec) * record_every * h
    states = np.empty((n_rec, N, _N_STATE))
    inputs = np.empty((n_rec, N, 2))
    elev_cmd = np.empty((n_rec, N))
    u_rec = np.empty((n_rec, N, 2))
    clipped = np.zeros((n_rec, N), dtype=bool)
    departed = np.zeros(N, dtype=bool)
    t_dep = np.full(N, np.nan)
    reason = np.full(N, "", dtype=object)
    lo_a, hi_a = np.radians(aero.ALPHA_RANGE_DEG)

    s = ARK_B.size
    fe_x = np.empty((s, N, _N_STATE))
    fe_a = np.empty((s, N))
    fi_k = np.empty((s, N, nk))
    eye = np.eye(nk)

    def record(k: int) -> None:
        states[k] = xp  # frozen samples keep their last valid state
        thr, cmd = loop.actuation(u_full, xa)
        inputs[k, :, 0] = thr
        inputs[k, :, 1] = np.clip(xa, *ELEVATOR_LIMITS_DEG)
        elev_cmd[k] = cmd
        u_rec[k] = u_full

    u_full = np.zeros((N, 2))
    bar = tqdm(range(n_steps), disable=not progress, desc="simulate", unit="step")
    with np.errstate(all="ignore"):  # a departing sample may overflow; it is caught below
        for n in bar:
            t = n * h
            idx = np.flatnonzero(~departed)
            if idx.size == 0:  # all frozen: keep recording their last states
                if n % record_every == 0:
                    record(n // record_every)
                continue
            full = idx.size == N
            sl = slice(None) if full else idx
            x0, a0, k0, dl = xp[sl], xa[sl], xk[sl], delta[sl]
            m = idx.size
            fx, fa, fk = fe_x[:, :m], fe_a[:, :m], fi_k[:, :m]
            clip_step = np.zeros(m, dtype=bool)
            # The command is constant on [t, t + h) (dt divides the switching times); take it
            # mid-step so the c = 1 stage does not see the next step's level.
            t_cmd = t + 0.5 * h
            for i in range(s):
                # plant and actuator stage values are explicit: the implicit part has none
                xs = x0 + h * np.tensordot(ARK_AE[i, :i], fx[:i], axes=1)
                as_ = a0 + h * (ARK_AE[i, :i] @ fa[:i])
                A, B, C, out = loop.matrices(xs)
                clip_step |= out
                y = loop.measure(xs, t_cmd)
                r = k0 + h * np.tensordot(ARK_AI[i, :i], fk[:i], axes=1)
                if i == 0:
                    ks = k0
                    fk[0] = np.einsum("qij,qj->qi", A, k0) + np.einsum("qij,qj->qi", B, y)
                else:
                    hg = h * _GAMMA
                    rhs = r + hg * np.einsum("qij,qj->qi", B, y)
                    ks = np.linalg.solve(eye - hg * A, rhs[..., None])[..., 0]
                    # derivative from the solve, not A_k x_k: no ‖A_k‖-sized round-off
                    fk[i] = (ks - r) / hg
                u = np.einsum("qij,qj->qi", C, ks)
                if i == 0:
                    u_full[sl] = u
                    if n % record_every == 0:
                        record(n // record_every)
                fx[i], fa[i] = loop.explicit(xs, as_, u, dl)
            x1 = x0 + h * np.tensordot(ARK_B, fx, axes=1)
            a1 = a0 + h * (ARK_B @ fa)
            k1 = ks  # stiffly accurate: the last stage is the step's controller state
            clipped[n // record_every, idx] |= clip_step
            ok = (
                np.all(np.isfinite(x1), axis=1)
                & np.isfinite(a1)
                & np.all(np.isfinite(k1), axis=1)
                & (x1[:, 1] >= lo_a)
                & (x1[:, 1] <= hi_a)
                & (x1[:, 0] >= v_min)
            )
            good = idx[ok]
            xp[good], xa[good], xk[good] = x1[ok], a1[ok], k1[ok]
            if not ok.all():
                bad = idx[~ok]
                departed[bad] = True
                t_dep[bad] = t + h
                xb = x1[~ok]
                finite = np.all(np.isfinite(xb), axis=1)
                for q, f, xq in zip(bad, finite, xb, strict=True):
                    reason[q] = (
                        "non-finite" if not f
                        else "alpha" if not lo_a <= xq[1] <= hi_a
                        else "airspeed" if xq[0] < v_min
                        else "non-finite"
                    )
    bar.close()
    # final record: the controller output at the final state
    idx = np.flatnonzero(~departed)
    if idx.size:
        _, _, C, out = loop.matrices(xp[idx])
        u_full[idx] = np.einsum("qij,qj->qi", C, xk[idx])
        clipped[-1, idx] |= out
    record(n_rec - 1)

    t_grid = np.arange(n_steps + 1) * h
    ideal = _ideal(w, d, t_grid, h)[::record_every] + loop.gamma0
    command = d(t_rec) + loop.gamma0
    nd = int(departed.sum())
    status = "departed" if nd else "completed"
    msg = (
        f"{N} samples, {n_steps} steps of {h:g} s (ARK4(3)6L[2]SA IMEX); "
        f"{nd} departed; {int(clipped.any(axis=0).sum())} left the grid hull (clipped); "
        f"controller poles up to {pole_max:.3g} rad/s"
    )
    return SimulationResult(
        t=t_rec, states=states, inputs=inputs, elevator_command=elev_cmd,
        controller_output=u_rec, command=command, ideal=ideal, cmq=cmq_s,
        departed=departed, departure_time=t_dep, departure_reason=reason, clipped=clipped,
        trim=op, dt=h, doublet=d,
        distribution=dist_name, seed=seed, controller_pole_max=pole_max,
        fast_unstable_poles=fast_unstable, status=status, success=nd == 0, message=msg,
    )


def simulate_solve_ivp(
    controller: LPVController,
    cmq: float = 0.0,
    *,
    doublet: Doublet | None = None,
    t_eval=None,
    method: str = "Radau",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    trim_point: TrimResult | None = None,
    xcg: float = XCG_STUDY,
    model: str = "tables",
    weights: Weights | None = None,
    elevator_rate_limit: float | None = None,
) -> SimulationResult:
    """One sample of the same closed loop integrated by :func:`scipy.integrate.solve_ivp`.

    The reference for :func:`simulate` (same right-hand side, limits and ρ projection),
    integrated piece by piece between the doublet's switching times so that the adaptive
    solver never steps across a discontinuity of the command. Departure is not checked.

    Parameters
    ----------
    controller : robustlmi.lpv.LPVController
        As in :func:`simulate`.
    cmq : float
        The Cmq factor Δ.
    doublet : Doublet, optional
        The command.
    t_eval : array_like, optional
        Output times [s] (default: every 0.01 s).
    method : str
        solve_ivp method; an implicit one (``"Radau"``, ``"BDF"``, ``"LSODA"``) for stiff
        controllers.
    rtol, atol : float
        solve_ivp tolerances (atol in the state units, applied to all states).
    trim_point, xcg, model, weights, elevator_rate_limit
        As in :func:`simulate`.

    Returns
    -------
    SimulationResult
        With N = 1; ``extras["nfev"]`` holds the number of right-hand-side evaluations.
    """
    from scipy.integrate import solve_ivp

    op, w, d = _setup(controller, trim_point, xcg, model, weights, doublet)
    cmq_v = float(cmq)
    if not np.isfinite(cmq_v):
        raise InputError(f"cmq must be a finite factor; got {cmq!r}")
    te = np.arange(round(d.duration / 0.01) + 1) * 0.01 if t_eval is None else np.asarray(
        t_eval, dtype=float
    )
    if te.ndim != 1 or te.size < 1 or np.any(np.diff(te) <= 0) or te[0] < 0 or te[-1] > d.duration:
        raise InputError(
            f"t_eval must be increasing times within [0, {d.duration}] s; got shape {te.shape}"
        )
    pole_max, fast_unstable = _pole_check(controller, 1e-3)
    loop = _Loop(controller, op, w, xcg, model, d, elevator_rate_limit)
    delta = np.zeros((1, len(aero.COEFFICIENTS)))
    delta[0, aero.COEFFICIENTS.index("Cmq")] = cmq_v
    z = np.concatenate([op.x, [op.elevator], np.zeros(controller.n_k)])
    bounds = [0.0, *[s for s in d.switch_times if 0 < s < d.duration], d.duration]
    zs = np.empty((te.size, z.size))
    nfev = 0
    for a, b in itertools.pairwise(bounds):
        last = b == d.duration
        sel = (te >= a) & ((te <= b) if last else (te < b))
        # the command on [a, b) is constant; evaluate it at the left end of the piece so the
        # solver's endpoint evaluations at b do not see the next level
        mid = 0.5 * (a + b)

        def fun(t, zz, mid=mid):
            return loop.rhs(mid, zz, delta)

        ts = te[sel]
        sol = solve_ivp(fun, (a, b), z, method=method, rtol=rtol, atol=atol,
                        t_eval=np.append(ts, b) if ts.size == 0 or ts[-1] < b else ts)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{a}, {b}] s: {sol.message}")
        zs[sel] = sol.y[:, : ts.size].T
        z = sol.y[:, -1]
        nfev += sol.nfev
    xp = zs[:, :_N_STATE]
    xa = zs[:, _N_STATE]
    xk = zs[:, _N_STATE + 1 :]
    _, _, C, out = loop.matrices(xp)
    u = np.einsum("qij,qj->qi", C, xk)
    thr, cmd = loop.actuation(u, xa)
    ideal_fine = _ideal(w, d, np.arange(round(d.duration / 1e-3) + 1) * 1e-3, 1e-3)
    ideal = np.interp(te, np.arange(ideal_fine.size) * 1e-3, ideal_fine) + loop.gamma0
    return SimulationResult(
        t=te, states=xp[:, None, :], inputs=np.stack([thr, np.clip(xa, *ELEVATOR_LIMITS_DEG)],
                                                     axis=1)[:, None, :],
        elevator_command=cmd[:, None], controller_output=u[:, None, :],
        command=(d(te) + loop.gamma0), ideal=ideal, cmq=np.array([cmq_v]),
        departed=np.zeros(1, dtype=bool), departure_time=np.full(1, np.nan),
        departure_reason=np.full(1, "", dtype=object),
        clipped=out[:, None], trim=op, dt=float("nan"), doublet=d, distribution="given",
        seed=None, controller_pole_max=pole_max, fast_unstable_poles=fast_unstable,
        message=f"solve_ivp {method}, rtol={rtol:g}, atol={atol:g}, {nfev} evaluations",
        extras={"nfev": nfev, "controller_states": xk},
    )
