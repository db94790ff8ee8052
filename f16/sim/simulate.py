r"""Gain-scheduled nonlinear closed-loop simulation, batched over uncertain samples (IV.C).

What runs
---------
* Plant: `f16.state_derivative` (nonlinear, with altitude), Cmq multiplied by
  ``1 + Δ`` (the paper's campaign: ``cmq=`` or drawn samples), or any of
  `f16.UNCERTAIN_COEFFICIENTS` multiplied by their own ``1 + Δ_k`` (``deltas=``); Δ is
  fixed during a run. Every run starts at the *nominal* trim, so a coefficient that moves the
  force or moment balance starts its sample off equilibrium (as in the uncertain LPV model).
  The closed loop — measurements, limits, elevator actuator, scheduled controller — is
  `f16.sim.closedloop.ClosedLoop`: controller matrices interpolated at every stage from
  the measured (V, α), projected onto the grid's hull
  (`robustlmi.lpv.LPVController.project`) when ρ leaves it, flagged in ``clipped``.
* Measurements and controls are those of the weighted plant
  (`f16.control.interconnection.MEASUREMENT_NAMES`: ft/s, rad/s, rad, rad;
  `CONTROL_NAMES`: throttle [-], elevator command [deg]), as
  deviations from the trim at the design point.
* Elevator actuator: the weighted plant's first-order servo ``a/(s + a)``,
  ``a = Weights.actuator_bandwidth`` (20.2 rad/s); its input (the total elevator command) is
  limited to ±25°, so its output, the deflection, stays within ±25° too. An optional rate limit
  (``elevator_rate_limit``, deg/s; Stevens & Lewis use 60°/s) is off by default because the
  synthesis model has none. Throttle acts directly (the engine lag is in the model), limited
  to [0, 1].
* Command: a flight-path-angle doublet (`f16.control.command.Doublet`), by default +10° on
  [1 s, 6 s), −10° on [6 s, 11 s), 0 afterwards, 20 s in all, from the level trim at
  (180 ft/s, 30°); the ideal response is `f16.control.command.ideal_response`.

Integrator, and how the stiffness is handled
--------------------------------------------
Controllers (16)–(18) built near the nominal optimum have poles at 1e6–1e8 rad/s (I − RS is
nearly singular), robust ones at 1e3–1e4 rad/s; the airframe, engine and actuator are slower
than ≈ 50 rad/s. The loop is integrated by the fixed-step IMEX Runge–Kutta solver
`f16.sim.imex.IMEXRungeKutta` with Kennedy & Carpenter's ARK4(3)6L[2]SA (order 4):
airframe, engine and actuator explicitly (4th-order explicit RK, real stability boundary
≈ 4.2/h), the controller states implicitly (L-stable, stiffly accurate ESDIRK, γ = 1/4), so
modes with |λ| h ≫ 1 are damped instead of exploding. The implicit part has no component in
the plant states, so each stage's ρ, y and interpolated matrices are known before the
controller's stage equation, which is linear: ``(I − h/4 · A_k(ρ_i)) x_k,i = r_i + h/4 · B_k y_i``
— no Newton iteration. ``I − h/4 A_k`` is diagonally dominated by its fast modes and well
conditioned where A_k is not (LU with partial pivoting).

Caveat: an L-stable method also damps *unstable* fast modes (R(z) → 0 for z → +∞), which
would hide a real, micro-second instability. `simulate` therefore checks the
controller's poles at the grid points and warns (`FastUnstablePoleWarning`, and
``result.fast_unstable_poles``) when one has Re λ > 0.1/dt.

The step must divide the doublet's switching times so that no discontinuity of the command
falls inside a step (the order is then kept across the switches); the command is held over
each step. The default dt = 0.01 s.

Departure
---------
After every step a sample whose new state is non-finite, whose α leaves the aerodynamic
tables' range (`f16.aircraft.aero.ALPHA_RANGE_DEG`, −10°…45°, beyond which the tables are only
extrapolated) or whose airspeed falls below ``v_min`` (default `V_MIN_DEPARTURE`,
80 ft/s: less than half the trim speed, far below the 160 ft/s edge of the envelope) is
flagged as departed. The step is rejected for that sample: its state stays at the last valid
value for the rest of the run and it is dropped from all further computation, so it neither
stops nor perturbs the others.

Batches, controllers and executors
----------------------------------
Every sample's arithmetic is independent of the rest of the batch (elementwise operations, and
a compiled controller kernel whose SIMD lanes all run the same IEEE operations), so a sample
gives the same numbers alone, in a batch, in a chunk on another process, or beside other
controllers. `simulate_controllers` runs several controllers on the same samples in one
batch (the plant's right-hand side is then evaluated once per stage for all of them), and
``executor=`` runs fixed-size chunks of samples as independent tasks
(`robustlmi.parallel.map_tasks`), assembled in order.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robustlmi import progress as progress_bars
from robustlmi.checks import as_generator, positive_int
from robustlmi.errors import InputError
from robustlmi.lpv import LPVController
from robustlmi.parallel import chunk_slices, map_tasks
from robustlmi.uncertainty import Distribution, TruncatedNormal, Uniform

from ..aircraft import aero
from ..aircraft.dynamics import ELEVATOR_LIMITS_DEG
from ..aircraft.lpv_model import DESIGN_POINT, XCG_STUDY
from ..aircraft.trim import TrimResult, trim
from ..aircraft.uncertainty import INDEX, UNCERTAIN_COEFFICIENTS, check_names, factors
from ..control.command import Doublet, ideal_response
from ..control.interconnection import CONTROL_NAMES, MEASUREMENT_NAMES, Weights
from .closedloop import N_EXPLICIT, SCHEDULING_RATES, ClosedLoop, delta_cmq
from .imex import ARK436L2SA, IMEXRungeKutta

__all__ = [
    "DISTRIBUTIONS",
    "V_MIN_DEPARTURE",
    "Doublet",
    "FastUnstablePoleWarning",
    "SimulationResult",
    "SimulationSettings",
    "simulate",
    "simulate_controllers",
    "simulate_solve_ivp",
]

V_MIN_DEPARTURE: float = 80.0
"""Default airspeed below which a sample is declared departed [ft/s]."""

DISTRIBUTIONS: tuple[str, ...] = ("uniform", "normal")
"""Names accepted by ``distribution``: uniform on [-1, 1]; normal N(0, std²) truncated to it."""

_N_STATE = 6
_TASKS = 4  # default number of chunks on an executor (a fixed split: see simulate_controllers)


class FastUnstablePoleWarning(UserWarning):
    """The controller has an unstable pole too fast for the step: the L-stable integrator
    would damp it, so the simulation would not show the (real) instability."""


@dataclass(frozen=True)
class SimulationSettings:
    """How a doublet campaign is flown: one frozen object shared by `simulate`,
    `simulate_controllers` and `simulate_solve_ivp`.

    The samples (``cmq``, ``deltas``, ``distribution``, ``std``, ``rng``) and where the work
    runs (``progress``, ``executor``, ``chunk_size``) stay keywords of the functions.

    Attributes
    ----------
    doublet : Doublet, optional
        Command (default `Doublet()`: ±10°, steps at 1, 6, 11 s, 20 s long).
    dt : float
        Fixed step [s]; must divide the doublet's switching times and duration.
    trim_point : TrimResult, optional
        Initial trim; default ``f16.trim(180 ft/s, 30°, xcg=xcg)``, level flight at the
        design point. Measurements are deviations from it.
    xcg : float
        Centre of gravity [fraction of c̄] (default 0.30, the study's).
    model : {"tables", "morelli"}
        Aerodynamic model.
    weights : f16.control.interconnection.Weights, optional
        Source of the actuator bandwidth and the ideal model (must be those of the design).
    elevator_rate_limit : float, optional
        Elevator rate limit [deg/s]; None (default) for none.
    scheduling_rate : {"measured", "zero"}
        ρ̇ given to a rate-dependent controller (a design with a parameter-dependent
        Lyapunov function, ``controller.has_rate_terms``): "measured" (default) = the
        airframe's own (V̇ [ft/s²], α̇ [deg/s]) at every stage, "zero" = the rate terms
        dropped (the frozen controller). No effect on other controllers (see
        `f16.sim.closedloop`).
    v_min : float
        Departure airspeed [ft/s].
    record_every : int
        Record every k-th step (the integration step is ``dt`` regardless).
    """

    doublet: Doublet | None = None
    dt: float = 0.01
    trim_point: TrimResult | None = None
    xcg: float = XCG_STUDY
    model: str = "tables"
    weights: Weights | None = None
    elevator_rate_limit: float | None = None
    scheduling_rate: str = "measured"
    v_min: float = V_MIN_DEPARTURE
    record_every: int = 1

    def replace(self, **changes) -> SimulationSettings:
        """A copy with ``changes`` (field names as keywords)."""
        return dataclasses.replace(self, **changes)


SETTING_NAMES: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(SimulationSettings))
"""The fields of `SimulationSettings`: also accepted, deprecated, as keywords of the
simulation functions (one release), where they override ``settings``."""


def _resolve_settings(settings, legacy: dict, where: str) -> SimulationSettings:
    """``settings`` with the deprecated keywords ``legacy`` applied (a DeprecationWarning)."""
    if settings is None:
        settings = SimulationSettings()
    elif not isinstance(settings, SimulationSettings):
        raise InputError(f"settings must be an f16.SimulationSettings; got "
                         f"{type(settings).__name__}")
    unknown = sorted(set(legacy) - set(SETTING_NAMES))
    if unknown:
        raise InputError(f"{where}() got unexpected keyword argument(s) {unknown}; its settings "
                         f"are the fields of SimulationSettings: {', '.join(SETTING_NAMES)}")
    if not legacy:
        return settings
    given = ", ".join(f"{k}=..." for k in legacy)
    warnings.warn(f"{where}({given}) is deprecated: pass settings=SimulationSettings({given})",
                  DeprecationWarning, stacklevel=3)
    return settings.replace(**legacy)


def _resolve_deltas(deltas, delta, where: str):
    """``deltas=``, or its deprecated alias ``delta=`` (a DeprecationWarning)."""
    if delta is None:
        return deltas
    if deltas is not None:
        raise InputError(f"{where}: give deltas (delta is its deprecated alias), not both")
    warnings.warn(f"{where}(delta=...) is deprecated: the Δ factors are deltas=",
                  DeprecationWarning, stacklevel=3)
    return delta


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
        Raw controller output ``u = C_k x_k + D_k y`` (throttle [-], elevator command [deg]),
        a deviation from the trim, before the limits; frozen after a departure.
    command : ndarray (n_t,)
        Flight-path-angle command, absolute (trim γ + doublet) [rad].
    ideal : ndarray (n_t,)
        Ideal-model response to the command, absolute [rad].
    cmq : ndarray (N,)
        The Cmq factors Δ (Cmq multiplied by 1 + Δ); the ``"Cmq"`` column of ``delta``.
    departed : ndarray (N,) of bool
        Sample left the valid region (see the module notes).
    departure_time : ndarray (N,)
        Time of the departure [s]; NaN if none.
    departure_reason : ndarray (N,) of str
        ``"alpha"``, ``"airspeed"``, ``"non-finite"`` or ``""`` (no departure).
    clipped : ndarray (n_t, N) of bool
        ρ = (V, α) lay outside the hull of the controller grid at some stage of the steps from
        this record to the next (the matrices were taken at its projection).
    trim : TrimResult
        The initial operating point.
    dt : float
        Integration step [s].
    doublet : Doublet
        The command.
    distribution : str
        How ``cmq`` was drawn (``"uniform"``, ``"normal"``, a distribution's repr, or
        ``"given"``: ``cmq=`` or ``delta=``).
    seed : int or None
        Seed that reproduces the samples (when known).
    controller_pole_max : float
        Largest controller pole magnitude over the grid [rad/s] (stiffness).
    fast_unstable_poles : bool
        The controller has an unstable pole faster than 0.1/dt (see the module notes).
    status, success, message : str, bool, str
        ``"completed"`` (every sample to the end) or ``"departed"`` (some were frozen);
        ``success`` is True for ``"completed"``.
    delta : ndarray (N, len(f16.UNCERTAIN_COEFFICIENTS))
        Every sample's relative factors Δ_k, columns in the order of
        `f16.UNCERTAIN_COEFFICIENTS` (zero: nominal); built from ``cmq`` when not given.
        ``dict(zip(UNCERTAIN_COEFFICIENTS, result.delta.T))`` is a valid ``delta=`` argument.
    rate_clipped : ndarray (N,) of bool
        A rate-dependent controller was given ρ̇ outside its rate box
        (``controller.rate_bounds``) at some stage: ρ̇ was clipped onto the box there (flights
        leave the box; the design's guarantee holds only inside it). All False otherwise.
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
    delta: np.ndarray | None = None
    rate_clipped: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.rate_clipped is None:
            self.rate_clipped = np.zeros(np.asarray(self.cmq).reshape(-1).size, dtype=bool)
        if self.delta is None:
            self.delta = delta_cmq(np.asarray(self.cmq, dtype=float).reshape(-1))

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
# Argument handling
# ---------------------------------------------------------------------------------------------


def _check_controller(controller, name: str = "controller") -> None:
    if not isinstance(controller, LPVController):
        raise InputError(
            f"{name} must be a robustlmi.lpv.LPVController; got {type(controller).__name__}"
        )
    if controller.points.shape[1] != 2:
        raise InputError(
            f"{name} must be scheduled on 2 variables (V ft/s, alpha deg); got "
            f"{controller.points.shape[1]}"
        )
    n_y, n_u = controller.B.shape[2], controller.C.shape[1]
    if n_y != len(MEASUREMENT_NAMES) or n_u != len(CONTROL_NAMES):
        raise InputError(
            f"{name} must take {len(MEASUREMENT_NAMES)} measurements {MEASUREMENT_NAMES} "
            f"and give {len(CONTROL_NAMES)} controls {CONTROL_NAMES}; got B_k with {n_y} "
            f"columns and C_k with {n_u} rows"
        )
    D = getattr(controller, "D", None)
    if D is not None and np.shape(D) != (controller.A.shape[0], n_u, n_y):
        raise InputError(
            f"{name}.D must have shape ({controller.A.shape[0]}, {n_u}, {n_y}); got "
            f"{np.shape(D)}"
        )


def _given_deltas(deltas) -> np.ndarray:
    """The ``deltas=`` mapping as factors (N, len(UNCERTAIN_COEFFICIENTS)), checked."""
    if not isinstance(deltas, Mapping) or not deltas:
        raise InputError(
            "deltas must be a non-empty mapping {name: array (N,) of relative factors} with "
            f"names from {UNCERTAIN_COEFFICIENTS}; got {type(deltas).__name__}"
            + (" (empty)" if isinstance(deltas, Mapping) else "")
        )
    check_names(list(deltas), "deltas")
    values = {}
    for name, v in deltas.items():
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"deltas[{name!r}] must be real factors; {exc}") from exc
        if arr.ndim > 1:
            raise InputError(
                f"deltas[{name!r}] must be a number or a 1-D array (N,); got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)):
            raise InputError(f"deltas[{name!r}] must be finite; got NaN or infinite factors")
        values[name] = arr
    try:
        shape = np.broadcast_shapes(*(v.shape for v in values.values()))
    except ValueError:
        shapes = {k: v.shape for k, v in values.items()}
        raise InputError(
            f"deltas' arrays must all have the same length N (or be numbers); got {shapes}"
        ) from None
    n = shape[0] if shape else 1
    if n < 1:
        raise InputError("deltas' arrays must not be empty; got length 0")
    return factors(values, (n,))


def _samples(n_samples, cmq, deltas, distribution, std, rng) -> tuple[np.ndarray, str, Any]:
    """Factors (N, len(UNCERTAIN_COEFFICIENTS)) of every sample, how they came, the seed."""
    if deltas is not None:
        if cmq is not None:
            raise InputError("give cmq or deltas, not both (deltas={'Cmq': ...} holds Cmq too)")
        return _given_deltas(deltas), "given", None
    if cmq is not None:
        arr = np.asarray(cmq, dtype=float)
        if arr.ndim == 0:
            arr = arr.reshape(1)
        if arr.ndim != 1 or arr.size < 1 or not np.all(np.isfinite(arr)):
            raise InputError(
                f"cmq must be a non-empty 1-D array of finite factors; got shape {arr.shape}"
            )
        return delta_cmq(arr), "given", None
    n_samples = positive_int("n_samples", n_samples)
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
    return delta_cmq(draws[:, 0]), name, seed


def _setup(trim_point, xcg, model, weights, doublet):
    aero.check_model(model)
    w = weights if weights is not None else Weights()
    if not isinstance(w, Weights):
        raise InputError(f"weights must be an f16.Weights; got {type(w).__name__}")
    d = doublet if doublet is not None else Doublet()
    if not isinstance(d, Doublet):
        raise InputError(f"doublet must be an f16.Doublet; got {type(d).__name__}")
    if trim_point is None:
        op = trim(DESIGN_POINT[0], np.radians(DESIGN_POINT[1]), xcg=xcg, model=model)
    elif isinstance(trim_point, TrimResult):
        op = trim_point
    else:
        raise InputError(f"trim_point must be an f16.TrimResult or None; got {trim_point!r}")
    return op, w, d


def _check_scheduling_rate(scheduling_rate) -> None:
    if scheduling_rate not in SCHEDULING_RATES:
        raise InputError(
            f"scheduling_rate must be one of {', '.join(map(repr, SCHEDULING_RATES))}; got "
            f"{scheduling_rate!r}"
        )


def _check_options(record_every, n_steps, elevator_rate_limit, v_min) -> None:
    if positive_int("record_every", record_every) and n_steps % record_every:
        raise InputError(
            f"record_every must be a positive divisor of the {n_steps} steps; got {record_every}"
        )
    if elevator_rate_limit is not None and not elevator_rate_limit > 0:
        raise InputError(
            f"elevator_rate_limit must be > 0 deg/s or None; got {elevator_rate_limit}"
        )
    if not (np.isfinite(v_min) and v_min > 0):
        raise InputError(f"v_min must be a positive airspeed [ft/s]; got {v_min!r}")


def _check_memory(n_rec: int, rows: int) -> None:
    """Refuse a run whose recorded trajectories would not fit in half the physical memory."""
    need = n_rec * rows * (11 * 8 + 1)  # states 6, inputs 2, command 1, output 2; clipped
    try:
        phys = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - platform dependent
        return
    if need > phys / 2:
        raise InputError(
            f"the recorded trajectories would take {need / 2**30:.1f} GiB ({n_rec} records × "
            f"{rows} sample runs), more than half of this machine's {phys / 2**30:.1f} GiB; "
            "record fewer times (record_every) or simulate fewer samples per call"
        )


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
            stacklevel=4,
        )
    return float(np.max(np.abs(eig))), fast_unstable


# ---------------------------------------------------------------------------------------------
# The time loop over one batch (a whole campaign, or one chunk of it on an executor)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Campaign:
    """Everything a batch needs besides its samples (sent once per task)."""

    controllers: tuple[LPVController, ...]
    op: TrimResult
    weights: Weights
    xcg: float
    model: str
    doublet: Doublet
    dt: float
    n_steps: int
    rate: float | None
    v_min: float
    record_every: int
    scheduling_rate: str = "measured"


_RECORDED = ("states", "inputs", "elevator_command", "controller_output", "clipped")
_PER_SAMPLE = ("departed", "departure_time", "departure_reason", "rate_clipped")


def _run_batch(spec: _Campaign, delta: np.ndarray, progress: bool = False) -> dict:
    """Integrate every controller on the samples' factors ``delta`` (N, p); rows ``c·N + q``
    (controller c)."""
    n_c, N = len(spec.controllers), delta.shape[0]
    R, h, re = n_c * N, spec.dt, spec.record_every
    loop = ClosedLoop(spec.controllers, [N] * n_c, np.tile(delta, (n_c, 1)), spec.op,
                      spec.weights, spec.xcg, spec.model, spec.rate, spec.scheduling_rate)
    solver = IMEXRungeKutta(loop, ARK436L2SA)
    x, z = loop.initial_state()
    n_rec = spec.n_steps // re + 1
    out = {
        "states": np.empty((n_rec, R, _N_STATE)),
        "inputs": np.empty((n_rec, R, 2)),
        "elevator_command": np.empty((n_rec, R)),
        "controller_output": np.empty((n_rec, R, 2)),
        "clipped": np.zeros((n_rec, R), dtype=bool),
        "departed": np.zeros(R, dtype=bool),
        "departure_time": np.full(R, np.nan),
        "departure_reason": np.full(R, "", dtype=object),
        "rate_clipped": np.zeros(R, dtype=bool),
    }
    u_last = np.zeros((R, 2))
    lo_a, hi_a = np.radians(aero.ALPHA_RANGE_DEG)
    active = np.arange(R)

    def record(k: int, cmd: float) -> None:
        if active.size:
            u_last[active] = loop.output(x[active], z[active], cmd)
            out["clipped"][k, active] |= loop.hull_exits
        out["states"][k] = x[:, :_N_STATE]  # frozen samples keep their last valid state
        thr, ecmd = loop.actuation(u_last)
        out["inputs"][k, :, 0] = thr
        out["inputs"][k, :, 1] = np.clip(x[:, _N_STATE], *ELEVATOR_LIMITS_DEG)
        out["elevator_command"][k] = ecmd
        out["controller_output"][k] = u_last

    bar = progress_bars.bar(spec.n_steps, "simulate", "step", iterable=range(spec.n_steps),
                            disable=not progress)
    with np.errstate(all="ignore"):  # a departing sample may overflow; it is caught below
        for n in bar:
            t = n * h
            # the command is constant on [t, t + h) (dt divides the switching times)
            cmd = float(spec.doublet(t + 0.5 * h))
            loop.hull_exits[:] = False
            if n % re == 0:
                record(n // re, cmd)
            if active.size == 0:
                continue
            every = active.size == R
            x1, z1 = solver.step(t, x if every else x[active], z if every else z[active], h,
                                 cmd)
            out["clipped"][n // re, active] |= loop.hull_exits
            out["rate_clipped"][active] |= loop.rate_exits
            ok = (
                np.all(np.isfinite(x1), axis=1)
                & np.all(np.isfinite(z1), axis=1)
                & (x1[:, 1] >= lo_a)
                & (x1[:, 1] <= hi_a)
                & (x1[:, 0] >= spec.v_min)
            )
            if every and ok.all():  # the usual step: every sample advances (new arrays)
                x, z = x1, z1
                continue
            x[active[ok]], z[active[ok]] = x1[ok], z1[ok]
            if not ok.all():
                _depart(out, active[~ok], x1[~ok, :_N_STATE], t + h, lo_a, hi_a, spec.v_min)
                active = active[ok]
                loop.select(active)
    bar.close()
    loop.hull_exits[:] = False
    record(n_rec - 1, float(spec.doublet(spec.n_steps * h)))
    out["rate_clipped"][active] |= loop.rate_exits
    return out


def _depart(out: dict, bad: np.ndarray, xb: np.ndarray, t: float, lo_a, hi_a, v_min) -> None:
    out["departed"][bad] = True
    out["departure_time"][bad] = t
    finite = np.all(np.isfinite(xb), axis=1)
    for q, f, xq in zip(bad, finite, xb, strict=True):
        out["departure_reason"][q] = (
            "non-finite" if not f
            else "alpha" if not lo_a <= xq[1] <= hi_a
            else "airspeed" if xq[0] < v_min
            else "non-finite"
        )


def _split(raw: dict, n_c: int) -> list[dict]:
    """Per-controller views of a batch's arrays (rows c·N … (c+1)·N − 1)."""
    N = raw["departed"].size // n_c
    parts = []
    for c in range(n_c):
        rows = slice(c * N, (c + 1) * N)
        parts.append({k: raw[k][:, rows] for k in _RECORDED}
                     | {k: raw[k][rows] for k in _PER_SAMPLE})
    return parts


def _assemble(chunks: list[list[dict]], n_c: int) -> list[dict]:
    """Concatenate the chunks' per-controller arrays along the sample axis, in order."""
    if len(chunks) == 1:
        return chunks[0]
    return [
        {k: np.concatenate([ch[c][k] for ch in chunks], axis=1) for k in _RECORDED}
        | {k: np.concatenate([ch[c][k] for ch in chunks]) for k in _PER_SAMPLE}
        for c in range(n_c)
    ]


def _run_chunk(spec: _Campaign, delta: np.ndarray) -> list[dict]:
    """One executor task: a chunk of samples for every controller (module level: picklable)."""
    return _split(_run_batch(spec, delta), len(spec.controllers))


# ---------------------------------------------------------------------------------------------
# Public API
# ---------------------------------------------------------------------------------------------


def simulate_controllers(
    controllers: Sequence[LPVController],
    n_samples: int = 100,
    *,
    settings: SimulationSettings | None = None,
    cmq=None,
    deltas: Mapping[str, Any] | None = None,
    distribution: str | Distribution = "uniform",
    std: float = 0.5,
    rng: np.random.Generator | int | None = None,
    progress: bool = False,
    executor: Any = None,
    chunk_size: int | None = None,
    delta: Mapping[str, Any] | None = None,
    **legacy: Any,
) -> list[SimulationResult]:
    """Closed-loop doublet responses of several controllers on the same samples, at once.

    The results equal those of `simulate` for each controller alone (every sample's
    arithmetic is independent of the batch, see the module notes); the plant's right-hand
    side is evaluated once per stage for all controllers, which removes most of the fixed cost
    of separate runs.

    Parameters
    ----------
    controllers : sequence of robustlmi.lpv.LPVController
        Gain-scheduled controllers on (V ft/s, α deg) with the weighted plant's 4 measurements
        and 2 controls; orders may differ. A feedthrough ``D_k`` (attribute ``D``, shape
        (m, 2, 4)) is used when present.
    n_samples, settings, cmq, deltas, distribution, std, rng, delta, **legacy
        As in `simulate`.
    progress : bool
        Show a tqdm bar: over the time steps when serial, over the tasks on an executor.
    executor : None, concurrent.futures.Executor or Dask Client
        Where to run (`robustlmi.parallel.map_tasks`): None integrates the whole batch
        here; an executor runs chunks of ``chunk_size`` samples (all controllers each) as
        independent tasks. Results are identical either way.
    chunk_size : int, optional
        Samples per task on an executor (default: the samples split into 4 chunks — a split
        that depends on N only, never on the number of workers). Each task pays the fixed
        per-step cost of the batch loop (≈ 3 s for a 20-s doublet here), so prefer a few large
        chunks per worker.

    Returns
    -------
    list of SimulationResult
        One per controller, in order.

    Raises
    ------
    InputError
        Bad controllers, samples (``deltas``: unknown or repeated names, arrays of different
        lengths or more than one axis, non-finite factors, a mass or inertia factor
        ``1 + Δ ≤ 0``; ``cmq`` and ``deltas`` together), settings, or recorded trajectories
        too large for this machine's memory.
    """
    cfg = _resolve_settings(settings, legacy, "simulate_controllers")
    deltas = _resolve_deltas(deltas, delta, "simulate_controllers")
    ctrls = list(controllers) if isinstance(controllers, Sequence) else None
    if not ctrls:
        raise InputError(
            "controllers must be a non-empty sequence of robustlmi.lpv.LPVController; got "
            f"{controllers!r}"
        )
    for i, k in enumerate(ctrls):
        _check_controller(k, f"controllers[{i}]" if len(ctrls) > 1 else "controller")
    op, w, d = _setup(cfg.trim_point, cfg.xcg, cfg.model, cfg.weights, cfg.doublet)
    n_steps = d.steps(cfg.dt)
    record_every = cfg.record_every
    _check_options(record_every, n_steps, cfg.elevator_rate_limit, cfg.v_min)
    _check_scheduling_rate(cfg.scheduling_rate)
    delta_s, dist_name, seed = _samples(n_samples, cmq, deltas, distribution, std, rng)
    cmq_s = delta_s[:, INDEX["Cmq"]].copy()
    N, h = delta_s.shape[0], float(cfg.dt)
    n_rec = n_steps // record_every + 1
    _check_memory(n_rec, N * len(ctrls))
    if chunk_size is not None:
        chunk_size = positive_int("chunk_size", chunk_size)
    poles = [_pole_check(k, h) for k in ctrls]
    spec = _Campaign(tuple(ctrls), op, w, float(cfg.xcg), cfg.model, d, h, n_steps,
                     cfg.elevator_rate_limit, float(cfg.v_min), int(record_every),
                     cfg.scheduling_rate)
    if executor is None:
        parts = _split(_run_batch(spec, delta_s, progress), len(ctrls))
    else:
        size = chunk_size or -(-N // _TASKS)
        tasks = [(spec, delta_s[sl]) for sl in chunk_slices(N, size)]
        chunks = map_tasks(_run_chunk, tasks, executor=executor, progress=progress,
                           desc="simulate")
        parts = _assemble(chunks, len(ctrls))

    t_rec = np.arange(n_rec) * record_every * h
    gamma0 = op.theta - op.alpha
    ideal = ideal_response(w, d, np.arange(n_steps + 1) * h, h)[::record_every] + gamma0
    command = d(t_rec) + gamma0
    results = []
    for k, p, (pole_max, fast) in zip(ctrls, parts, poles, strict=True):
        nd = int(p["departed"].sum())
        msg = (
            f"{N} samples, {n_steps} steps of {h:g} s ({ARK436L2SA.name} IMEX); "
            f"{nd} departed; {int(p['clipped'].any(axis=0).sum())} left the grid hull "
            f"(clipped); controller poles up to {pole_max:.3g} rad/s"
            + (f"; rate terms given ρ̇ {cfg.scheduling_rate}" if k.has_rate_terms else "")
            + (f"; {int(p['rate_clipped'].sum())} left the rate box (ρ̇ clipped onto it)"
               if k.has_rate_terms and k.rate_bounds is not None else "")
        )
        results.append(SimulationResult(
            t=t_rec, command=command, ideal=ideal, cmq=cmq_s.copy(), trim=op, dt=h, doublet=d,
            distribution=dist_name, seed=seed, controller_pole_max=pole_max,
            fast_unstable_poles=fast, status="departed" if nd else "completed",
            success=nd == 0, message=msg, delta=delta_s.copy(), **p,
        ))
    return results


def simulate(
    controller: LPVController,
    n_samples: int = 100,
    *,
    settings: SimulationSettings | None = None,
    cmq=None,
    deltas: Mapping[str, Any] | None = None,
    distribution: str | Distribution = "uniform",
    std: float = 0.5,
    rng: np.random.Generator | int | None = None,
    progress: bool = False,
    executor: Any = None,
    chunk_size: int | None = None,
    delta: Mapping[str, Any] | None = None,
    **legacy: Any,
) -> SimulationResult:
    """Closed-loop doublet response of the nonlinear F-16 for N uncertainty samples at once.

    Parameters
    ----------
    controller : robustlmi.lpv.LPVController
        Gain-scheduled controller on (V ft/s, α deg) with the weighted plant's 4 measurements
        and 2 controls (e.g. from `robustlmi.lpv.synthesize_controller` on
        `f16.control.interconnection.weighted_lpv_plant`); a feedthrough ``D_k`` (attribute
        ``D``, shape (m, 2, 4)) is used when present.
    n_samples : int
        Number N of Cmq samples to draw (ignored when ``cmq`` or ``deltas`` is given).
    settings : SimulationSettings, optional
        How the campaign is flown: doublet, step, trim point, c.g., aerodynamic model,
        weights, elevator rate limit, scheduling rate, departure speed, recording (default
        `SimulationSettings()`).
    cmq : array_like (N,), optional
        Explicit Cmq factors Δ (Cmq multiplied by 1 + Δ), instead of drawing them.
    deltas : mapping {name: array_like (N,)}, optional
        Explicit factors Δ of several uncertain quantities, instead of ``cmq`` or drawing:
        names from `f16.UNCERTAIN_COEFFICIENTS`, the quantity multiplied by ``1 + Δ``
        (sample q: ``1 + deltas[name][q]``); all arrays of one length N, a number applies to
        every sample, missing names are nominal (Δ = 0). ``deltas={"Cmq": c}`` is ``cmq=c``.
        Example: ``deltas={"Cmq": c, "Cm": 0.2 * d, "mass": 0.15 * e}``.
    distribution : {"uniform", "normal"} or robustlmi Distribution
        Uniform on [-1, 1], or N(0, std²) truncated to [-1, 1], or any scalar distribution.
    std : float
        Standard deviation of the ``"normal"`` option [-].
    rng : numpy Generator, int or None
        Random source for the samples (the seed is recorded).
    progress : bool
        Show a tqdm bar (over the time steps; over the tasks on an executor).
    executor : None, concurrent.futures.Executor or Dask Client
        Run chunks of samples as parallel tasks (see `simulate_controllers`); the
        results are identical to a serial run.
    chunk_size : int, optional
        Samples per task on an executor.
    delta : mapping, optional
        Deprecated alias of ``deltas`` (a DeprecationWarning; to be removed).
    **legacy
        Deprecated: the fields of `SimulationSettings` as keywords (``doublet=``, ``dt=``,
        ``trim_point=``, ``xcg=``, ``model=``, ``weights=``, ``elevator_rate_limit=``,
        ``scheduling_rate=``, ``v_min=``, ``record_every=``) keep working for one release,
        with a DeprecationWarning; they override the same fields of ``settings``.

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        Bad controller dimensions, sample count, distribution, ``deltas`` (see
        `simulate_controllers`), settings, or an unknown keyword.

    Warns
    -----
    FastUnstablePoleWarning
        The controller has an unstable pole the step cannot resolve.
    """
    cfg = _resolve_settings(settings, legacy, "simulate")
    deltas = _resolve_deltas(deltas, delta, "simulate")
    return simulate_controllers(
        [controller], n_samples, settings=cfg, cmq=cmq, deltas=deltas,
        distribution=distribution, std=std, rng=rng, progress=progress, executor=executor,
        chunk_size=chunk_size,
    )[0]


def simulate_solve_ivp(
    controller: LPVController,
    cmq: float = 0.0,
    *,
    settings: SimulationSettings | None = None,
    t_eval=None,
    method: str = "Radau",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    **legacy: Any,
) -> SimulationResult:
    """One sample of the same closed loop integrated by `scipy.integrate.solve_ivp`.

    The reference for `simulate` (same right-hand side, limits and ρ projection),
    integrated piece by piece between the doublet's switching times so that the adaptive
    solver never steps across a discontinuity of the command. Departure is not checked.

    Parameters
    ----------
    controller : robustlmi.lpv.LPVController
        As in `simulate`.
    cmq : float
        The Cmq factor Δ.
    settings : SimulationSettings, optional
        As in `simulate`; its ``dt``, ``v_min`` and ``record_every`` are not used (the solver
        adapts its steps, departure is not checked, ``t_eval`` sets the output times).
    t_eval : array_like, optional
        Output times [s] (default: every 0.01 s).
    method : str
        solve_ivp method; an implicit one (``"Radau"``, ``"BDF"``, ``"LSODA"``) for stiff
        controllers.
    rtol, atol : float
        solve_ivp tolerances (atol in the state units, applied to all states).
    **legacy
        Deprecated settings keywords, as in `simulate`.

    Returns
    -------
    SimulationResult
        With N = 1; ``extras["nfev"]`` holds the number of right-hand-side evaluations.
    """
    from scipy.integrate import solve_ivp

    cfg = _resolve_settings(settings, legacy, "simulate_solve_ivp")
    _check_controller(controller)
    _check_scheduling_rate(cfg.scheduling_rate)
    op, w, d = _setup(cfg.trim_point, cfg.xcg, cfg.model, cfg.weights, cfg.doublet)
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
    loop = ClosedLoop([controller], [1], delta_cmq(np.array([cmq_v])), op, w, cfg.xcg,
                      cfg.model, cfg.elevator_rate_limit, cfg.scheduling_rate)
    x, z = loop.initial_state()
    state = np.concatenate([x[0], z[0]])
    bounds = [0.0, *[s for s in d.switch_times if 0 < s < d.duration], d.duration]
    zs = np.empty((te.size, state.size))
    nfev = 0
    for a, b in itertools.pairwise(bounds):
        last = b == d.duration
        sel = (te >= a) & ((te <= b) if last else (te < b))
        # the command is constant on [a, b): its value mid-piece, so the solver's endpoint
        # evaluations at b do not see the next level
        cmd = float(d(0.5 * (a + b)))

        def fun(t, s, cmd=cmd):
            return loop.rhs(s, cmd)

        ts = te[sel]
        sol = solve_ivp(fun, (a, b), state, method=method, rtol=rtol, atol=atol,
                        t_eval=np.append(ts, b) if ts.size == 0 or ts[-1] < b else ts)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{a}, {b}] s: {sol.message}")
        zs[sel] = sol.y[:, : ts.size].T
        state = sol.y[:, -1]
        nfev += sol.nfev
    xs, xk = zs[:, :N_EXPLICIT], zs[:, N_EXPLICIT:]
    cmd_t = d(te)
    u = np.empty((te.size, 2))
    out = np.zeros(te.size, dtype=bool)
    for i in range(te.size):
        loop.hull_exits[:] = False
        u[i] = loop.output(xs[i : i + 1], xk[i : i + 1], float(cmd_t[i]))[0]
        out[i] = loop.hull_exits[0]
    thr, cmd = loop.actuation(u)
    ideal_fine = ideal_response(w, d, np.arange(round(d.duration / 1e-3) + 1) * 1e-3, 1e-3)
    ideal = np.interp(te, np.arange(ideal_fine.size) * 1e-3, ideal_fine) + loop.gamma0
    xa = xs[:, _N_STATE]
    return SimulationResult(
        t=te, states=xs[:, None, :_N_STATE],
        inputs=np.stack([thr, np.clip(xa, *ELEVATOR_LIMITS_DEG)], axis=1)[:, None, :],
        elevator_command=cmd[:, None], controller_output=u[:, None, :],
        command=(d(te) + loop.gamma0), ideal=ideal, cmq=np.array([cmq_v]),
        departed=np.zeros(1, dtype=bool), departure_time=np.full(1, np.nan),
        departure_reason=np.full(1, "", dtype=object),
        clipped=out[:, None], trim=op, dt=float("nan"), doublet=d, distribution="given",
        seed=None, controller_pole_max=pole_max, fast_unstable_poles=fast_unstable,
        message=f"solve_ivp {method}, rtol={rtol:g}, atol={atol:g}, {nfev} evaluations",
        extras={"nfev": nfev, "controller_states": xk},
    )
