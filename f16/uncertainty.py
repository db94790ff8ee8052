"""The uncertain quantities of the longitudinal F-16 model: names, bounds, reasons, parsing.

Every name of `UNCERTAIN_COEFFICIENTS` is a relative factor Δ: the quantity it names is
multiplied by ``1 + Δ`` (`f16.state_derivative` accepts any subset in its ``delta``
mapping). The study (``f16-robust study``) adds them in the order of the tuple; the uncertain
LPV model (`f16.lpv_model`) scales each by its relative bound, Δ_k = b_k δ_k with
δ ∈ [−1, 1]^p.

Order
-----
The eight quantities in which the model is affine first, the two that enter through
1/(1 + Δ) last, so that p ≤ 8 is exactly affine (the vertex SDP is then exact) and p = 9, 10
show what non-affine dependence adds. Within the affine ones: the paper's Cmq, then the other
pitch-axis quantities that shape the short-period motion the controller fights (static
pitching moment, elevator power), then the normal force and its damping, the axial force and
its damping, and thrust (speed axis, phugoid); then pitch inertia and mass.

The c.g. position is not among them: it multiplies the total Cz in the moment transfer
Cz (x_cgr − x_cg), so an uncertain c.g. would make the model bilinear in (Cz, x_cg), not affine;
it stays the model's ``xcg`` argument (the study's 0.30).

Bounds and reasons
------------------
Sources: [P] the paper (Cmq ±100 %; "the aerodynamic data are derived from low-speed static and
dynamic wind tunnel tests conducted with subscaled models", NASA TP-1538 via Stevens & Lewis);
[SL] Stevens & Lewis, *Aircraft Control and Simulation* (the model and its mass properties);
[M] Morelli (1998)'s global polynomial fit of the same wind-tunnel data, shipped as
``model="morelli"``: where two published models of one data set disagree, the data is not
known better than that (the disagreement over the design envelope is computed in
``docs/uncertain_model.md``). The bounds are engineering judgement built on these facts, not
values taken from a published uncertainty model of this data set.

Where the quantities enter
--------------------------
The aerodynamic factors and the thrust factor enter the equations of motion jointly affinely
(hence so does the Jacobian); ``Iyy`` and ``mass`` enter through ``1/(1 + Δ)``, which
makes the Jacobian non-affine in them (`NONAFFINE`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from robustlmi.errors import InputError


@dataclass(frozen=True)
class UncertainCoefficient:
    """One uncertain quantity of the model.

    Attributes
    ----------
    name : str
        Key in ``delta`` mappings.
    bound : float
        Relative bound b: the factor ``1 + Δ`` ranges over ``[1 − b, 1 + b]``.
    multiplies : str
        The term of the model that ``1 + Δ`` multiplies.
    affine : bool
        Whether the state derivative (and its Jacobian) is affine in Δ.
    reason : str
        The physical reason for the bound, with its sources.
    """

    name: str
    bound: float
    multiplies: str
    affine: bool
    reason: str


COEFFICIENT_TABLE: tuple[UncertainCoefficient, ...] = (
    UncertainCoefficient(
        "Cmq", 1.00, "pitch damping Cmq(α) q̂ in Cm", True,
        "The paper's ±100 % [P]. Damping derivatives come from dynamic (oscillating-model) "
        "wind-tunnel tests of a subscale model [P]; at high α they depend on the frequency and "
        "amplitude of the motion, which a single value per α cannot hold.",
    ),
    UncertainCoefficient(
        "Cm", 0.20, "static pitching moment Cm0(α, δe) (whole table)", True,
        "High-α aerodynamics cannot be modelled accurately [P]: separated flow and vortex "
        "breakdown over the wing and strakes, measured on a subscale model at low speed. With "
        "relaxed static stability Cm0 is small, so a small absolute error is a large relative "
        "one (the tables and [M] differ by a large fraction of it).",
    ),
    UncertainCoefficient(
        "elevator", 0.25, "elevator increments Cx0(α,δe)−Cx0(α,0), Cz0(α,δe)−Cz0(α,0), "
        "Cm0(α,δe)−Cm0(α,0) together", True,
        "Elevator effectiveness: at high α the all-moving tail works in the wing and strake "
        "wake, which subscale low-speed tests [P] reproduce only approximately; one factor for "
        "the three increments because they are one surface's force.",
    ),
    UncertainCoefficient(
        "Cz", 0.10, "normal force Cz0(α, δe) (whole table)", True,
        "The best-measured coefficient (lift, where the tables and [M] agree best), but past "
        "the stall the normal force depends on the separated flow.",
    ),
    UncertainCoefficient(
        "Czq", 1.00, "normal-force damping Czq(α) q̂ in Cz (and in Cm through the c.g.)", True,
        "Same dynamic tests, same damping table and the same ±100 % as the paper's Cmq [P].",
    ),
    UncertainCoefficient(
        "Cx", 0.20, "axial force Cx0(α, δe) (whole table)", True,
        "Axial force at high α is a small difference of large pressure forces, sensitive to the "
        "Reynolds number of the subscale low-speed tests [P].",
    ),
    UncertainCoefficient(
        "Cxq", 1.00, "axial-force damping Cxq(α) q̂ in Cx", True,
        "Same dynamic tests, same damping table and the same ±100 % as the paper's Cmq [P].",
    ),
    UncertainCoefficient(
        "thrust", 0.10, "engine thrust T(pow, h, M)", True,
        "Installed thrust differs from the engine deck (engine-to-engine scatter, inlet "
        "recovery at high α, bleed); ±10 %.",
    ),
    UncertainCoefficient(
        "Iyy", 0.10, "pitch moment of inertia Iyy (q' ∝ 1/Iyy)", False,
        "Loading: fuel state and stores change Iyy around [SL]'s single value 55,814 slug ft².",
    ),
    UncertainCoefficient(
        "mass", 0.15, "mass m (U', W' force terms ∝ 1/m)", False,
        "Fuel: [SL]'s weight 20,490 lbf is one fuel state; ±15 % (±3,100 lbf) is roughly half "
        "an F-16's internal fuel (about 7,000 lb).",
    ),
)
"""The uncertain quantities, in the order the study adds them."""

UNCERTAIN_COEFFICIENTS: tuple[str, ...] = tuple(c.name for c in COEFFICIENT_TABLE)
"""Names accepted in every ``delta`` mapping, in the study's order (also the order of the last
axis of a ``delta`` array of this length)."""

LEGACY_ORDER: tuple[str, ...] = ("Cx", "Cz", "Cm", "Cxq", "Czq", "Cmq")
"""Order of the last axis of a ``delta`` array of length 6 (the original six table factors)."""

NONAFFINE: tuple[str, ...] = tuple(c.name for c in COEFFICIENT_TABLE if not c.affine)
"""Names that enter the model through ``1/(1 + Δ)``."""

BOUNDS: dict[str, float] = {c.name: c.bound for c in COEFFICIENT_TABLE}
"""Default relative bound of each name."""

INDEX: dict[str, int] = {name: k for k, name in enumerate(UNCERTAIN_COEFFICIENTS)}
"""Position of each name along the last axis of `factors`."""

_FROM_LEGACY = np.array(  # source column of each factor in [legacy array, 0]
    [LEGACY_ORDER.index(name) if name in LEGACY_ORDER else len(LEGACY_ORDER)
     for name in UNCERTAIN_COEFFICIENTS]
)
_NONAFFINE_COLUMNS = tuple(INDEX[name] for name in NONAFFINE)


def coefficient(name: str) -> UncertainCoefficient:
    """The entry of `COEFFICIENT_TABLE` called ``name``."""
    (name,) = check_names([name], "name")
    return COEFFICIENT_TABLE[INDEX[name]]


def check_names(names, argument: str = "uncertain") -> tuple[str, ...]:
    """Validate a sequence of uncertain names (a single string counts as one name).

    Returns
    -------
    tuple of str
        The names, in the given order.

    Raises
    ------
    robustlmi.errors.InputError
        A name that is not in `UNCERTAIN_COEFFICIENTS`, a repeated name, or not a
        sequence of strings.
    """
    if isinstance(names, str):
        names = (names,)
    if not isinstance(names, Iterable) or isinstance(names, Mapping):
        raise InputError(
            f"{argument} must be a sequence of names from {UNCERTAIN_COEFFICIENTS}; "
            f"got {type(names).__name__}"
        )
    out = tuple(names)
    bad = [n for n in out if not isinstance(n, str) or n not in INDEX]
    if bad:
        raise InputError(
            f"{argument} must contain names from {UNCERTAIN_COEFFICIENTS}; got unknown {bad!r}"
        )
    repeated = sorted({n for n in out if out.count(n) > 1})
    if repeated:
        raise InputError(f"{argument} must not repeat a name; got {repeated!r} more than once")
    return out


def factors(delta, batch_shape: tuple[int, ...] = ()) -> np.ndarray:
    """Return the relative factors Δ as an array ``(..., len(UNCERTAIN_COEFFICIENTS))``.

    Parameters
    ----------
    delta : None, mapping or array_like
        ``None`` (all zero); a mapping ``{name: value}`` with names from
        `UNCERTAIN_COEFFICIENTS` (values broadcast; missing names are zero); or an array
        whose last axis has length 6 (order `LEGACY_ORDER`) or
        ``len(UNCERTAIN_COEFFICIENTS)`` (that order).
    batch_shape : tuple of int
        Shape of the zero array returned for ``None`` (a mapping broadcasts with it too).

    Returns
    -------
    ndarray
        Last axis in the order of `UNCERTAIN_COEFFICIENTS`.

    Raises
    ------
    robustlmi.errors.InputError
        Unknown names, a wrong last axis, values that are not finite, or a mass or inertia
        factor ``1 + Δ`` that is not positive.
    """
    n = len(UNCERTAIN_COEFFICIENTS)
    if delta is None:
        return np.zeros((*batch_shape, n))
    if isinstance(delta, Mapping):
        unknown = sorted(set(delta) - set(INDEX), key=str)
        if unknown:
            raise InputError(f"delta keys must be among {UNCERTAIN_COEFFICIENTS}; got {unknown}")
        try:
            values = {k: np.asarray(v, dtype=float) for k, v in delta.items()}
        except (TypeError, ValueError) as exc:
            raise InputError(f"delta values must be real numbers or arrays; {exc}") from exc
        shape = np.broadcast_shapes(batch_shape, *(v.shape for v in values.values()))
        out = np.zeros((*shape, n))
        for k, v in values.items():
            out[..., INDEX[k]] = v
    else:
        try:
            arr = np.asarray(delta, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"delta must be a mapping or a real array; {exc}") from exc
        if arr.ndim == 0 or arr.shape[-1] not in (len(LEGACY_ORDER), n):
            raise InputError(
                f"delta must have a last axis of length {len(LEGACY_ORDER)} (order "
                f"{LEGACY_ORDER}) or {n} (order {UNCERTAIN_COEFFICIENTS}); got shape {arr.shape}"
            )
        if not np.isfinite(np.sum(arr)):  # one reduction; NaN and ±inf propagate
            raise InputError("delta must be finite; got NaN or infinite factors")
        if arr.shape[-1] != n:  # the six table factors: no mass or inertia to check
            zero = np.zeros((*arr.shape[:-1], 1))
            return np.take(np.concatenate([arr, zero], axis=-1), _FROM_LEGACY, axis=-1)
        out = arr
    if not np.isfinite(np.sum(out)):
        raise InputError("delta must be finite; got NaN or infinite factors")
    low = min(float(np.min(out[..., k])) for k in _NONAFFINE_COLUMNS) if out.size else 0.0
    if low <= -1.0:
        raise InputError(
            f"delta of {NONAFFINE} must be > -1 (a positive mass and inertia); got {low}"
        )
    return out
