r"""Weighted model-following interconnection for flight-path-angle command tracking.

The paper's reference [21] (the block diagram) is not available, so the interconnection is
designed here. All signals are perturbations about the trim; units are ft/s, rad, rad/s,
percent, throttle [-] and elevator [deg].

Block diagram
-------------
::

    d1 ──w_cmd──► γ_cmd ──► T_id(s) ──► γ_id ──(−)──┐
                     │                               ▼
                     │        u2 ─► act(s) ─► δe ─► G(ρ,Δ) ─► [V, q, γ] ── γ ─(+)► W_e(s) ─► e1
                     │        u1 (throttle) ──────►   │        V ──► W_V(s) ─► e2
                     │                                 │        w_th u1 ─► e3,  w_de u2 ─► e4
                     └──────────────────────────────► y4 = γ_cmd
    y1 = V + n_V d2,  y2 = q + n_q d3,  y3 = γ + n_γ d4

States (order 10): aircraft ``[V, α, q, θ, pow]`` (5), elevator actuator (1), ideal model
``[γ_id, γ_id']`` (2), tracking weight (1), airspeed weight (1).
Disturbances ``d = [γ command, V noise, q noise, γ noise]`` (normalised, unit size).
Controls ``u = [throttle, elevator command deg]``.
Errors ``e = [W_e (γ − γ_id), W_V V, w_th u1, w_de u2]``.
Measurements ``y = [V + noise, q + noise, γ + noise, γ_cmd]``.

Weights (`Weights`, defaults) and why
--------------------------------------------
``actuator_bandwidth = 20.2`` rad/s
    First-order elevator servo 20.2/(s + 20.2), the standard F-16 elevator actuator
    (Stevens & Lewis). It makes the plant see a realistic roll-off of elevator authority.
``command_scale = 0.1745`` rad (10°)
    d1 = 1 is a 10° flight-path command, the amplitude of the paper's doublet.
``model_frequency = 0.7`` rad/s, ``model_damping = 0.75``
    Ideal response T_id = ω²/(s² + 2ζωs + ω²): well damped (≈ 3 % overshoot) and inside 5 % of
    each doublet step 4.7 s after it, so it settles within each 5-s half of the paper's doublet.
    0.7 rad/s is just above the open-loop short-period frequency at (180 ft/s, 30°) (≈ 0.64
    rad/s; phugoid ≈ 0.2 rad/s): the flight path is asked to move about as fast as α can, not
    faster. A faster model is not flyable at 107 kt and 30° α, on the back side of the power
    curve, where a steady climb needs thrust (+10° of γ needs ≈ +0.15 throttle at 180 ft/s, a
    20° reversal ≈ 0.33): with 1 rad/s the linear loop tracked only by asking 1.5 (up) and 2.9
    (down) units of throttle for the ±10° doublet, where 0.36 (to full afterburner) and 0.64 (to
    idle) exist.
``tracking_gain = 1/0.0436`` per rad (1/2.5°), ``tracking_zero = 3.0``, ``tracking_pole = 0.2``
    W_e = k (s + z)/(s + p) (z, p in rad/s): 2.5° of model-following error per unit well above
    3 rad/s (beyond the ideal model's bandwidth), rising as z/ω
    through the ideal model's band (≈ 0.6° per unit at 0.7 rad/s) to k z/p = 15 k at low
    frequency (≈ 0.17° per unit). The low-frequency boost is limited to z/p = 15 on purpose:
    the measured γ carries 0.1° of noise that no controller can separate from γ at low
    frequency, so the noise alone costs k (z/p) n_γ in the norm; with z/p = 100 that floor
    set γ* and left the tracking channel with the weakest demand (a 10° command tolerated
    ≈ 100 % error at 1 rad/s). The pole keeps the weight stable (the LMIs need stabilisable,
    detectable weights).
``airspeed_gain = 0.1`` per ft/s, ``airspeed_bandwidth = 0.2`` rad/s
    W_V = k p/(s + p): airspeed deviations of ≈ 10 ft/s per 10° command are acceptable at low
    frequency (phugoid band and below), none is required above 0.2 rad/s, where the flight path
    is controlled by the elevator and the engine (1 s lag) cannot act anyway.
``throttle_weight = 25`` (per unit throttle), ``elevator_weight = 0.15`` per deg
    Constant control penalties (D12 full column rank), sized by what the ±10° doublet may use
    in the linear loop: one unit of cost per 0.04 of throttle and per 6.7° of elevator
    command. They hold the robust controller's linear doublet at the design point to ≈ 0.37
    throttle (the travel to full afterburner at the design trim is 0.36) and ≈ 27° of elevator
    command (17° nose-up and 33° nose-down travel from the trim); the controller built from the
    nominal (R, S) asks for more elevator (≈ 50°). A tuning compromise: the weights are static (the
    plant stays of order 10), so the steady throttle a climb genuinely needs is penalised as
    much as throttle activity is; lower throttle weights track better in the linear model
    only by commanding throttle the engine does not have.
``noise_V = 1.0`` ft/s, ``noise_q = 0.0017`` rad/s (0.1 °/s), ``noise_gamma = 0.0017`` rad (0.1°)
    Sensor noise levels (D21 full row rank), typical air-data / rate-gyro / INS accuracies.
    They keep the controller from differentiating the measurements without bound.

What the weights cannot fix
---------------------------
The engine: above the 0.77 throttle kink (afterburner) the linearised throttle → power gain is
17 times the dry one and the lag five times faster, so controllers designed at dry and at
afterburner points differ too much to be interpolated. The grid (`f16.lpv_model`) is
therefore held in the dry regime (level flight up to 0.70 throttle, else a steady descent);
the weights make every frozen grid-point loop track and keep the control demands within the
travel, and the scheduled nonlinear response is limited by the grid, not by them.

Only A depends on Δ; B1, B2, C1, C2 and all D are constant in Δ. D11 = 0 and D22 = 0 by
construction. The paper's Cmq factor enters A_f(3,3) only. The other uncertain factors
(`f16.UNCERTAIN_COEFFICIENTS`) also move B_f's elevator column (elevator effectiveness,
and every aerodynamic factor through the trim δe), but the elevator reaches the aircraft
through the actuator state, so that column sits inside the weighted A (column 6); B_f's
throttle column (the engine's power lag, which no uncertain factor touches) is B2's only
aircraft entry and stays certain. `uncertain_matrix` builds the weighted A coefficient
and refuses a throttle column that moves.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from robustlmi.errors import InputError, NotAffineError
from robustlmi.lpv import GeneralizedPlant, GriddedPlant, UncertainPlant

from .linearize import Linearization
from .lpv_model import LPVModel, lpv_model
from .uncertainty import NONAFFINE

STATE_NAMES: tuple[str, ...] = (
    "V", "alpha", "q", "theta", "pow", "elevator", "gamma_id", "gamma_id_dot", "x_We", "x_WV",
)
"""States of the weighted plant."""
DISTURBANCE_NAMES: tuple[str, ...] = ("gamma_cmd", "noise_V", "noise_q", "noise_gamma")
"""Normalised disturbance inputs d."""
CONTROL_NAMES: tuple[str, ...] = ("throttle", "elevator_cmd")
"""Control inputs u (throttle [-], elevator command [deg])."""
ERROR_NAMES: tuple[str, ...] = ("e_tracking", "e_airspeed", "e_throttle", "e_elevator")
"""Controlled outputs e."""
MEASUREMENT_NAMES: tuple[str, ...] = ("V_meas", "q_meas", "gamma_meas", "gamma_cmd")
"""Measurements y (ft/s, rad/s, rad, rad)."""


@dataclass(frozen=True)
class Weights:
    """Weights of the model-following interconnection (see the module docstring for why).

    Attributes
    ----------
    actuator_bandwidth : float
        Elevator servo bandwidth [rad/s].
    command_scale : float
        γ command per unit d1 [rad].
    model_frequency : float
        Ideal-model natural frequency ω [rad/s].
    model_damping : float
        Ideal-model damping ratio ζ [-].
    tracking_gain : float
        High-frequency gain k of W_e = k (s + z)/(s + p) [1/rad].
    tracking_zero : float
        Zero z of W_e [rad/s].
    tracking_pole : float
        Pole p of W_e [rad/s].
    airspeed_gain : float
        Low-frequency gain of W_V = k p/(s + p) [1/(ft/s)].
    airspeed_bandwidth : float
        Pole p of W_V [rad/s].
    throttle_weight : float
        Penalty on the throttle [1/unit throttle].
    elevator_weight : float
        Penalty on the elevator command [1/deg].
    noise_V : float
        V sensor noise per unit d2 [ft/s].
    noise_q : float
        q sensor noise per unit d3 [rad/s].
    noise_gamma : float
        γ sensor noise per unit d4 [rad].
    """

    actuator_bandwidth: float = 20.2
    command_scale: float = float(np.radians(10.0))
    model_frequency: float = 0.7
    model_damping: float = 0.75
    tracking_gain: float = float(1.0 / np.radians(2.5))
    tracking_zero: float = 3.0
    tracking_pole: float = 0.2
    airspeed_gain: float = 0.1
    airspeed_bandwidth: float = 0.2
    throttle_weight: float = 25.0
    elevator_weight: float = 0.15
    noise_V: float = 1.0
    noise_q: float = float(np.radians(0.1))
    noise_gamma: float = float(np.radians(0.1))

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not np.isfinite(value) or value <= 0:
                raise InputError(f"Weights.{name} must be a positive number; got {value!r}")


def ideal_model(weights: Weights | None = None):
    """Ideal flight-path response ``γ_id / γ_cmd = ω²/(s² + 2ζωs + ω²)``.

    Returns
    -------
    control.StateSpace
        Input γ_cmd [rad]; outputs ``[γ_id, γ_id']`` [rad, rad/s]; states ``[γ_id, γ_id']``
        (the same realisation as inside `generalized_plant`).
    """
    import control

    w = weights or Weights()
    wn, z = w.model_frequency, w.model_damping
    A = np.array([[0.0, 1.0], [-(wn**2), -2 * z * wn]])
    B = np.array([[0.0], [wn**2]])
    return control.ss(
        A, B, np.eye(2), np.zeros((2, 1)), inputs=["gamma_cmd"],
        outputs=["gamma_id", "gamma_id_dot"], states=["gamma_id", "gamma_id_dot"],
    )


def _matrices(A_f: np.ndarray, B_f: np.ndarray, w: Weights) -> dict[str, np.ndarray]:
    n = 10
    A = np.zeros((n, n))
    B1 = np.zeros((n, 4))
    B2 = np.zeros((n, 2))
    a = w.actuator_bandwidth
    wn, z = w.model_frequency, w.model_damping
    c_gamma = np.array([0.0, -1.0, 0.0, 1.0, 0.0])
    # aircraft, elevator from the actuator state, throttle direct
    A[:5, :5] = A_f
    A[:5, 5] = B_f[:, 1]
    B2[:5, 0] = B_f[:, 0]
    # actuator
    A[5, 5] = -a
    B2[5, 1] = a
    # ideal model
    A[6, 7] = 1.0
    A[7, 6] = -(wn**2)
    A[7, 7] = -2 * z * wn
    B1[7, 0] = wn**2 * w.command_scale
    # tracking weight on r = gamma - gamma_id
    A[8, :5] = c_gamma
    A[8, 6] = -1.0
    A[8, 8] = -w.tracking_pole
    # airspeed weight on V
    A[9, 0] = 1.0
    A[9, 9] = -w.airspeed_bandwidth
    C1 = np.zeros((4, n))
    k = w.tracking_gain
    C1[0, :5] = k * c_gamma
    C1[0, 6] = -k
    C1[0, 8] = k * (w.tracking_zero - w.tracking_pole)
    C1[1, 9] = w.airspeed_gain * w.airspeed_bandwidth
    D12 = np.zeros((4, 2))
    D12[2, 0] = w.throttle_weight
    D12[3, 1] = w.elevator_weight
    C2 = np.zeros((4, n))
    C2[0, 0] = 1.0
    C2[1, 2] = 1.0
    C2[2, :5] = c_gamma
    D21 = np.zeros((4, 4))
    D21[0, 1] = w.noise_V
    D21[1, 2] = w.noise_q
    D21[2, 3] = w.noise_gamma
    D21[3, 0] = w.command_scale
    return {
        "A": A, "B1": B1, "B2": B2, "C1": C1, "C2": C2,
        "D11": np.zeros((4, 4)), "D12": D12, "D21": D21, "D22": np.zeros((4, 2)),
    }


def uncertain_matrix(A_f: np.ndarray, B_f: np.ndarray) -> np.ndarray:
    """The weighted plant's A coefficient of an uncertain part (A_f, B_f) of the aircraft.

    Parameters
    ----------
    A_f : ndarray (5, 5)
        Coefficient in the aircraft's A.
    B_f : ndarray (5, 2)
        Coefficient in the aircraft's B (throttle, elevator); its throttle column must be
        zero (B2 is certain).

    Returns
    -------
    ndarray (10, 10)
        ``A_f`` in the aircraft block and the elevator column in the actuator column.

    Raises
    ------
    robustlmi.errors.InputError
        The throttle column is not zero, or the shapes are wrong.
    """
    A_f = np.asarray(A_f, dtype=float)
    B_f = np.asarray(B_f, dtype=float)
    if A_f.shape != (5, 5) or B_f.shape != (5, 2):
        raise InputError(f"A_f, B_f must be (5, 5), (5, 2); got {A_f.shape}, {B_f.shape}")
    if np.any(B_f[:, 0] != 0.0):
        raise InputError("the throttle column of an uncertain B_f part must be zero (B2 certain)")
    M = np.zeros((10, 10))
    M[:5, :5] = A_f
    M[:5, 5] = B_f[:, 1]
    return M


def generalized_plant(
    lin: Linearization, weights: Weights | None = None, *, uncertainty=None
) -> UncertainPlant:
    """Weighted open-loop plant at one trim, affine in the uncertain factors.

    Parameters
    ----------
    lin : Linearization
        Aircraft model at the point (from `f16.linearize`).
    weights : Weights, optional
        Interconnection weights (defaults: `Weights`).
    uncertainty : sequence of (A_f, B_f) pairs, optional
        The coefficient of each uncertain factor in the aircraft's A_f (5, 5) and B_f (5, 2);
        default: the paper's single Cmq factor, ``[(lin.A_cmq, 0)]``.

    Returns
    -------
    robustlmi.lpv.UncertainPlant
        ``nominal`` of order 10 with 4 disturbances, 2 controls, 4 errors, 4 measurements;
        ``deltas = ({"A": M_k}, ...)`` with `uncertain_matrix` of each pair.
    """
    if not isinstance(lin, Linearization):
        raise InputError(f"lin must be an f16.Linearization; got {type(lin).__name__}")
    w = weights or Weights()
    if not isinstance(w, Weights):
        raise InputError(f"weights must be an f16.interconnection.Weights; got {type(w).__name__}")
    if uncertainty is None:
        uncertainty = [(lin.A_cmq, np.zeros((5, 2)))]
    mats = _matrices(lin.A, lin.B, w)
    deltas = tuple({"A": uncertain_matrix(A_f, B_f)} for A_f, B_f in uncertainty)
    return UncertainPlant(nominal=GeneralizedPlant(**mats), deltas=deltas)


def weighted_lpv_plant(
    model: LPVModel | None = None, weights: Weights | None = None, *, uncertain=None
) -> GriddedPlant:
    """The gridded weighted plant over the LPV grid (points as (V ft/s, α deg)).

    Parameters
    ----------
    model : LPVModel, optional
        Default: `f16.lpv_model` (10 points, x_cg = 0.30, tables, Cmq uncertain).
    weights : Weights, optional
        Interconnection weights.
    uncertain : sequence of str, optional
        The model's uncertain names to keep (in the order given; δ of the plant follows it);
        default all of ``model.uncertain``. Each becomes one affine Δ_k of the plant, scaled
        by its bound (Δ_k ∈ [−1, 1]).

    Returns
    -------
    robustlmi.lpv.GriddedPlant

    Raises
    ------
    robustlmi.errors.NotAffineError
        ``mass`` or ``Iyy`` is among the names: they enter A non-affinely; use
        `weighted_affine_plant` and `weighted_nonaffine_terms` (the terms
        φ_t(δ) N_t) for them.
    robustlmi.errors.InputError
        A name that is not among ``model.uncertain``.
    """
    m = _model(model, uncertain)
    nonaffine = [n for n in m.uncertain if n in NONAFFINE]
    if nonaffine:
        raise NotAffineError(
            f"{nonaffine} enter A through 1/(1 + Δ), not affinely; this plant holds affine "
            "factors only: use weighted_affine_plant with weighted_nonaffine_terms"
        )
    return _gridded(m, weights)


def _gridded(m: LPVModel, weights: Weights | None) -> GriddedPlant:
    plants = [
        generalized_plant(
            lin, weights, uncertainty=list(zip(m.A_delta[:, j], m.B_delta[:, j], strict=True))
        )
        for j, lin in enumerate(m.linearizations)
    ]
    return GriddedPlant(points=m.points, plants=plants, names=("V_ft_s", "alpha_deg"))


def _model(model, uncertain) -> LPVModel:
    m = model if model is not None else lpv_model()
    if not isinstance(m, LPVModel):
        raise InputError(f"model must be an f16.LPVModel; got {type(m).__name__}")
    return m if uncertain is None else m.select(uncertain)


def weighted_nonaffine_terms(model: LPVModel, *, uncertain=None) -> list[list[tuple]]:
    """The non-affine terms of the weighted plant's A at every grid point.

    Parameters
    ----------
    model : LPVModel
        With ``mass`` or ``Iyy`` among its uncertain names.
    uncertain : sequence of str, optional
        As in `weighted_lpv_plant` (φ then reads δ in this order).

    Returns
    -------
    list (one per grid point) of list of (fn, {"A": N}, (low, high))
        φ_t as a function of the (S, p) batch of normalised δ, its weighted (10, 10)
        coefficient (`uncertain_matrix` of the term's A_f and B_f parts) and φ_t's exact
        range over [−1, 1]^p: the arguments of a non-affine term of ``robustlmi.lpv``. With the
        affine plant of the same names the weighted A is
        ``A(δ) = A_0 + Σ_k δ_k A_k + Σ_t φ_t(δ) N_t``.
    """
    m = _model(model, uncertain)
    return [
        [(t.fn, {"A": uncertain_matrix(t.A[j], t.B[j])}, t.bounds) for t in m.nonaffine]
        for j in range(m.n_points)
    ]


def weighted_affine_plant(model: LPVModel, weights: Weights | None = None, *, uncertain=None):
    """The gridded weighted plant of the affine part only (for use with
    `weighted_nonaffine_terms`): like `weighted_lpv_plant`, with ``mass`` and
    ``Iyy`` kept as Δ_k whose affine coefficient is zero."""
    return _gridded(_model(model, uncertain), weights)
