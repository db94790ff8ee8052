"""Uncertain LPV model of the longitudinal F-16 on 10 trim points of the paper's envelope.

Trim definition
---------------
Steady straight flight (q = 0) at a chosen airspeed V and angle of attack α, with throttle,
elevator **and altitude** solved (``f16.trim(V, alpha, gamma=...)``):

* **level flight** (flight-path angle γ = 0) where it needs at most `THROTTLE_DRY`
  (0.70) of throttle;
* otherwise the **steady descent** whose flight-path angle γ < 0 holds the throttle at
  `THROTTLE_DRY` (`design_trim`).

Why: at sea level the 160–200 ft/s, 20–45° envelope trims only on a thin curve, so the altitude
is the free unknown; and level flight at the upper angles of attack needs afterburner (throttle
above the 0.77 kink of the throttle gearing), where the linearised throttle → power-rate gain
is 17 times the dry one and the engine lag five times faster. A grid that mixes dry and
afterburner linearisations makes the interpolated LPV controller change violently between
neighbouring points (an earlier version of this grid did, and its gain-scheduled doublet
responses lagged badly); holding every grid point in the dry regime keeps the engine
dynamics the same across the grid, which is what linear interpolation of the gains assumes.
The simulation starts from the level trim at the design point (180 ft/s, 30°), which is a
level grid point.

Grid
----
With x_cg = 0.30 (the c.g. that reproduces the paper's ±80 % change of A(3,3) for ±100 %
Cmq) α = 20° is not reachable at h ≥ 0 for V ≤ 200 ft/s (it needs h ≈ −760 ft at 200 ft/s), so
the grid's lowest α is 25°. The 10 points are two per airspeed, the lowest level-trimmable
multiple of 5° and 10° above it — a sheared 5 × 2 grid that contains the paper's design point
(180 ft/s, 30°) and spans α 25–45°. The lower row is level flight; the upper row needs more
than 0.70 throttle level and is trimmed in a descent of about 8–12°. `trim_table` gives
altitudes, flight-path angles, controls and residuals; nothing in this docstring is used by
the code.

Uncertainty
-----------
``lpv_model(uncertain=names)`` adds the uncertain parts of A_f for any names of
`f16.UNCERTAIN_COEFFICIENTS`: ``A(δ)`` is the Jacobian of `f16.state_derivative`
at the **nominal** trim with Δ_k = b_k δ_k, δ ∈ [−1, 1]^p. The nominal trim, because the paper's
model is "A_f(ρ, Δ)" about fixed operating points ρ: the scheduling variables (V, α) and the
trims are what the controller is scheduled on, and Cmq, Czq and Cxq (which enter only through
q, zero at a trim) leave the trim unchanged anyway. Coefficients that change the force or
moment balance (Cm, Cz, Cx, elevator, c.g., thrust, mass) would move the trim (elevator,
throttle, altitude) if each perturbed aircraft were re-trimmed; that would make the grid
points, B_f and the trim inputs uncertain and mix the scheduling with the uncertainty. Holding
the nominal trim keeps B_2 and C_2 of the weighted plant certain and puts all uncertainty in
A, which is what the LMIs (13)–(15) assume; the price is that a perturbed model is the
linearisation about a point that is not its own equilibrium (the constant force and moment
imbalance is not part of a linear model about the nominal trim). The parts in which A is
affine are exact coefficient matrices (`LPVModel.A_delta`); ``Iyy`` and ``mass`` add
non-affine terms φ_j(δ) N_j (`LPVModel.nonaffine`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import brentq

from robustlmi.checks import as_real_array, real_number
from robustlmi.errors import InputError

from .linearize import Linearization, UncertainJacobians, linearize, uncertainty_jacobians
from .trim import TrimError, TrimResult, trim
from .uncertainty import BOUNDS, NONAFFINE, check_names

DESIGN_POINTS: tuple[tuple[float, float], ...] = (
    (160.0, 35.0), (160.0, 45.0),
    (170.0, 30.0), (170.0, 40.0),
    (180.0, 30.0), (180.0, 40.0),
    (190.0, 25.0), (190.0, 35.0),
    (200.0, 25.0), (200.0, 35.0),
)
"""The 10 scheduling points (V ft/s, α deg) of the study."""

DESIGN_POINT: tuple[float, float] = (180.0, 30.0)
"""The paper's design / simulation point (V ft/s, α deg)."""

XCG_STUDY: float = 0.30
"""Centre of gravity of the study [fraction of c̄]."""

THROTTLE_DRY: float = 0.70
"""Largest throttle of a grid trim: below the afterburner kink of the gearing (0.77)."""


@dataclass(frozen=True)
class TrimRow:
    """One row of `trim_table`.

    Attributes
    ----------
    V : float
        Airspeed [ft/s].
    alpha_deg : float
        Angle of attack [deg].
    h : float
        Trim altitude [ft].
    gamma_deg : float
        Flight-path angle of the trim [deg] (0: level; < 0: descent).
    throttle : float
        Throttle [0..1].
    elevator : float
        Elevator [deg].
    pow : float
        Engine power [percent].
    residual : float
        max |ẋ| at the trim.
    a33_cmq_percent : float
        Change of A(3,3) for +100 % Cmq [percent].
    """

    V: float
    alpha_deg: float
    h: float
    gamma_deg: float
    throttle: float
    elevator: float
    pow: float
    residual: float
    a33_cmq_percent: float


@dataclass(frozen=True)
class InverseFactor:
    """φ(δ) = 1/(1 + b δ_i) − 1, or δ_t (1/(1 + b δ_i) − 1): how ``mass`` and ``Iyy`` enter.

    Callable on a batch of normalised factors ``δ`` of shape ``(..., p)`` (order of the
    model's ``uncertain`` names); returns shape ``(...)``. A picklable object rather than a
    closure, so that process pools and Dask can ship it.

    Attributes
    ----------
    index : int
        Position of the ``mass`` or ``Iyy`` factor in δ.
    bound : float
        Its relative bound b (< 1).
    times : int or None
        Position of the affine factor δ_t that multiplies it, if any.
    """

    index: int
    bound: float
    times: int | None = None

    def __call__(self, delta) -> np.ndarray:
        d = np.asarray(delta, dtype=float)
        r = 1.0 / (1.0 + self.bound * d[..., self.index]) - 1.0
        return r if self.times is None else d[..., self.times] * r

    @property
    def range(self) -> tuple[float, float]:
        """Exact range (low, high) of φ over δ ∈ [−1, 1]^p."""
        low = 1.0 / (1.0 + self.bound) - 1.0
        high = 1.0 / (1.0 - self.bound) - 1.0  # > -low
        return (low, high) if self.times is None else (-high, high)


@dataclass(frozen=True)
class ModelNonAffineTerm:
    """One non-affine part ``φ(δ) N`` of the aircraft's ``A_f(δ)`` and ``B_f(δ)`` over the grid.

    Not `robustlmi.lpv.NonAffineTerm`, which holds one term of a generalized plant's
    matrices at one grid point: `f16.control.interconnection.weighted_nonaffine_terms` turns
    each of these into those. ``f16.NonAffineTerm`` is this class's old name, kept as an
    alias.

    Attributes
    ----------
    name : str
        What φ is, e.g. ``"1/(1+Δ_Iyy) - 1"`` or ``"δ_Cm (1/(1+Δ_Iyy) - 1)"``.
    fn : InverseFactor
        φ as a function of the ``(S, p)`` batch of normalised factors δ.
    A : ndarray (m, 5, 5)
        Its coefficient in A_f at every grid point.
    B : ndarray (m, 5, 2)
        Its coefficient in B_f (the elevator column moves; the throttle column never does).
    bounds : tuple of float
        Range (low, high) of φ over δ ∈ [−1, 1]^p.
    """

    name: str
    fn: InverseFactor
    A: np.ndarray
    B: np.ndarray
    bounds: tuple[float, float]


NonAffineTerm = ModelNonAffineTerm
"""Old name of `ModelNonAffineTerm` (kept: ``f16.NonAffineTerm``)."""


@dataclass(frozen=True)
class LPVModel:
    """Uncertain LPV model ``A_f(ρ_j, δ)``, ``B_f(ρ_j, δ)``, ``C_f`` on a grid.

    ``M(δ) = M0[j] + Σ_k δ_k M_delta[k, j] + Σ_t φ_t(δ) N_t[j]`` for M = A, B, with δ ∈ [−1, 1]^p
    the normalised factors of `uncertain` (Δ_k = bounds[k] δ_k) and the terms φ_t N_t of
    `nonaffine` (only for ``mass`` and ``Iyy``). See the module docstring for why the
    Jacobian is taken at the nominal trim.

    Attributes
    ----------
    points : ndarray (m, 2)
        Scheduling points (V ft/s, α deg).
    trims : tuple of TrimResult
        Operating points (nominal).
    linearizations : tuple of Linearization
        Nominal linear models at the points.
    A0, A1 : ndarray (m, 5, 5)
        Nominal A_f and its coefficient for the relative Cmq factor (the paper's model
        ``A0 + Δ_Cmq A1``, whatever `uncertain` holds).
    B : ndarray (m, 5, 2)
        Nominal B_f.
    C : ndarray (3, 5)
        C_f (outputs V, q, γ).
    xcg : float
        Centre of gravity [fraction of c̄].
    model : str
        Aerodynamic model.
    uncertain : tuple of str
        The uncertain names, in the order of δ.
    bounds : tuple of float
        One relative bound per uncertain name.
    A_delta : ndarray (p, m, 5, 5)
        Affine coefficient of δ_k in A_f (zero for ``mass`` and ``Iyy``).
    B_delta : ndarray (p, m, 5, 2)
        Affine coefficient of δ_k in B_f (its throttle column is zero).
    nonaffine : tuple of ModelNonAffineTerm
        The terms that ``mass`` and ``Iyy`` add (empty when neither is uncertain).
    A_force, B_force : ndarray (m, 5, 5), (m, 5, 2)
        The parts of A0 and B0 proportional to 1/m (rows V', α'), which ``mass`` scales.
    """

    points: np.ndarray
    trims: tuple[TrimResult, ...]
    linearizations: tuple[Linearization, ...]
    A0: np.ndarray
    A1: np.ndarray
    B: np.ndarray
    C: np.ndarray
    xcg: float
    model: str
    uncertain: tuple[str, ...]
    bounds: tuple[float, ...]
    A_delta: np.ndarray
    B_delta: np.ndarray
    nonaffine: tuple[ModelNonAffineTerm, ...]
    A_force: np.ndarray
    B_force: np.ndarray

    @property
    def n_points(self) -> int:
        """Number of grid points."""
        return self.points.shape[0]

    @property
    def n_delta(self) -> int:
        """Number of uncertain factors p."""
        return len(self.uncertain)

    @property
    def is_affine(self) -> bool:
        """Whether A_f and B_f are affine in δ (no ``mass`` or ``Iyy``)."""
        return not self.nonaffine

    def select(self, names) -> LPVModel:
        """The same model with only ``names`` uncertain (in that order), without re-trimming.

        Parameters
        ----------
        names : sequence of str
            A subset of `uncertain`.

        Returns
        -------
        LPVModel
            Equal to ``lpv_model(points, uncertain=names, bounds=...)`` with this model's
            bounds.
        """
        names = check_names(names, "names")
        missing = [n for n in names if n not in self.uncertain]
        if missing:
            raise InputError(f"names {missing} are not among model.uncertain={self.uncertain}")
        cols = [self.uncertain.index(n) for n in names]
        bounds = tuple(self.bounds[k] for k in cols)
        A_delta, B_delta = self.A_delta[cols], self.B_delta[cols]
        parts = [
            UncertainJacobians(names, bounds, A_delta[:, j], B_delta[:, j], self.A_force[j],
                               self.B_force[j])
            for j in range(self.n_points)
        ]
        return replace(
            self, uncertain=names, bounds=bounds, A_delta=A_delta, B_delta=B_delta,
            nonaffine=_nonaffine_terms(names, bounds, self.A0, self.B, parts) if names else (),
        )

    def _delta(self, delta) -> np.ndarray:
        d = np.asarray(delta, dtype=float)
        p = self.n_delta
        if d.ndim not in (1, 2) or d.shape[-1] != p:
            raise InputError(
                f"delta must have shape ({p},) or (S, {p}) (order {self.uncertain}); "
                f"got {d.shape}"
            )
        if not np.all(np.isfinite(d)) or np.any(np.abs(d) > 1.0):
            raise InputError("delta must be finite and inside the box [-1, 1]^p")
        return d

    def _assemble(self, d: np.ndarray, M0: np.ndarray, M_delta: np.ndarray, part: str):
        out = np.tensordot(d, M_delta, axes=(-1, 0)) + M0  # (..., m, r, c)
        for term in self.nonaffine:
            phi = np.asarray(term.fn(d))
            out = out + phi[..., None, None, None] * getattr(term, part)
        return out

    def A(self, delta) -> np.ndarray:
        """A_f at every grid point for normalised factors δ.

        Parameters
        ----------
        delta : array_like (p,) or (S, p)
            δ ∈ [−1, 1]^p in the order of `uncertain`.

        Returns
        -------
        ndarray (m, 5, 5) or (S, m, 5, 5)
            The Jacobian ∂f/∂x of `f16.state_derivative` at each nominal trim with
            ``delta = {name_k: bounds[k] δ_k}``.
        """
        return self._assemble(self._delta(delta), self.A0, self.A_delta, "A")

    def B_at(self, delta) -> np.ndarray:
        """B_f at every grid point for normalised factors δ (shapes as `A`)."""
        return self._assemble(self._delta(delta), self.B, self.B_delta, "B")

    def index(self, V: float, alpha_deg: float) -> int:
        """Index of the grid point (V ft/s, α deg); raises if it is not on the grid."""
        hits = np.flatnonzero(
            np.all(np.isclose(self.points, [V, alpha_deg], atol=1e-9), axis=1)
        )
        if hits.size == 0:
            raise InputError(
                f"(V, alpha_deg) must be one of the grid points {self.points.tolist()}; "
                f"got ({V}, {alpha_deg})"
            )
        return int(hits[0])

    def statespace(self, j: int, cmq: float = 0.0):
        """``control.StateSpace`` of point ``j`` at Cmq factor ``cmq``."""
        return self.linearizations[j].statespace(cmq)


def _check_points(points) -> np.ndarray:
    pts = as_real_array("points", points)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 1:
        raise InputError(f"points must be an (m, 2) array of (V ft/s, alpha deg); got {pts.shape}")
    return pts


def design_trim(
    V: float, alpha_deg: float, *, xcg: float = XCG_STUDY, model: str = "tables",
    throttle_max: float = THROTTLE_DRY,
) -> TrimResult:
    """Level trim at (V, α) if it needs at most ``throttle_max``, else the descent that does.

    Parameters
    ----------
    V : float
        Airspeed [ft/s].
    alpha_deg : float
        Angle of attack [deg].
    xcg : float
        Centre of gravity [fraction of c̄].
    model : {"tables", "morelli"}
        Aerodynamic model.
    throttle_max : float
        Throttle of the descent trim [0..1].

    Returns
    -------
    TrimResult
        With ``gamma`` = 0 (level) or the flight-path angle < 0 that gives ``throttle_max``.

    Raises
    ------
    f16.aircraft.trim.TrimError
        No level trim, or no descent steeper than 0 and shallower than 30° holds the throttle.
    """
    alpha = np.radians(alpha_deg)
    level = trim(V, alpha, xcg=xcg, model=model)
    if level.throttle <= throttle_max:
        return level

    def excess(gamma: float) -> float:
        try:
            return trim(V, alpha, gamma=gamma, xcg=xcg, model=model).throttle - throttle_max
        except TrimError:  # too steep: even idle thrust is too much
            return -1.0

    steep = np.radians(-30.0)
    if excess(steep) >= 0:
        raise TrimError(
            f"no descent shallower than 30° trims (V, alpha) = ({V}, {alpha_deg}°) at throttle "
            f"{throttle_max}"
        )
    gamma = brentq(excess, steep, 0.0, xtol=1e-12)
    return trim(V, alpha, gamma=gamma, xcg=xcg, model=model)


def _check_bounds(names: tuple[str, ...], bounds) -> tuple[float, ...]:
    if bounds is None:
        bounds = {}
    if not isinstance(bounds, Mapping):
        raise InputError(f"bounds must be a mapping {{name: relative bound}}; got {bounds!r}")
    extra = sorted(set(bounds) - set(names), key=str)
    if extra:
        raise InputError(f"bounds names {extra} are not among uncertain={names}")
    out = []
    for name in names:
        try:
            b = float(bounds.get(name, BOUNDS[name]))
        except (TypeError, ValueError) as exc:
            raise InputError(f"bounds[{name!r}] must be a number; got {bounds[name]!r}") from exc
        if not np.isfinite(b) or b <= 0 or (name in NONAFFINE and b >= 1):
            want = "in (0, 1)" if name in NONAFFINE else "finite and > 0"
            raise InputError(f"bounds[{name!r}] must be {want}; got {b}")
        out.append(b)
    return tuple(out)


def _nonaffine_terms(names, bounds, A0, B0, parts) -> tuple[ModelNonAffineTerm, ...]:
    """The terms φ N that ``Iyy`` (row q') and ``mass`` (force rows V', α') add."""
    A_k = np.stack([u.A for u in parts], axis=1)  # (p, m, 5, 5)
    B_k = np.stack([u.B for u in parts], axis=1)
    rows = {"Iyy": slice(2, 3), "mass": slice(0, 2)}
    terms = []
    for name in NONAFFINE:
        if name not in names:
            continue
        i = names.index(name)
        sel = rows[name]
        if name == "Iyy":
            NA, NB = np.zeros_like(A0), np.zeros_like(B0)
            NA[:, sel], NB[:, sel] = A0[:, sel], B0[:, sel]
        else:
            NA = np.stack([u.A_force for u in parts])
            NB = np.stack([u.B_force for u in parts])
        fn = InverseFactor(i, bounds[i])
        terms.append(ModelNonAffineTerm(f"1/(1+Δ_{name}) - 1", fn, NA, NB, fn.range))
        for k, other in enumerate(names):
            if other in NONAFFINE:
                continue
            NA, NB = np.zeros_like(A0), np.zeros_like(B0)
            NA[:, sel], NB[:, sel] = A_k[k][:, sel], B_k[k][:, sel]
            if not (np.any(NA) or np.any(NB)):
                continue
            fn = InverseFactor(i, bounds[i], times=k)
            terms.append(
                ModelNonAffineTerm(f"δ_{other} (1/(1+Δ_{name}) - 1)", fn, NA, NB, fn.range)
            )
    return tuple(terms)


def lpv_model(
    points=DESIGN_POINTS,
    *,
    xcg: float = XCG_STUDY,
    model: str = "tables",
    uncertain=("Cmq",),
    bounds: Mapping[str, float] | None = None,
) -> LPVModel:
    """Trim (`design_trim`) and linearise at every point; assemble the LPV model.

    Parameters
    ----------
    points : array_like (m, 2)
        Scheduling points (V ft/s, α deg); default `DESIGN_POINTS`.
    xcg : float
        Centre of gravity [fraction of c̄]; default 0.30.
    model : {"tables", "morelli"}
        Aerodynamic model.
    uncertain : sequence of str
        Names from `f16.UNCERTAIN_COEFFICIENTS` (the order of δ); default the paper's
        ``("Cmq",)``, which gives exactly the paper's model ``A0 + δ A1``.
    bounds : mapping, optional
        Relative bounds that replace the defaults of `f16.aircraft.uncertainty.BOUNDS` for some
        names (``mass`` and ``Iyy`` below 1).

    Returns
    -------
    LPVModel
        ``A(δ)`` is the Jacobian of `f16.state_derivative` at the nominal trims (module
        docstring: why nominal).

    Raises
    ------
    robustlmi.errors.InputError
        Unknown or repeated names, bad bounds.
    f16.aircraft.trim.TrimError
        A point does not trim.
    """
    pts = _check_points(points)
    xcg = real_number("xcg", xcg)
    names = check_names(uncertain)
    bnds = _check_bounds(names, bounds)
    trims = tuple(design_trim(V, a, xcg=xcg, model=model) for V, a in pts)
    lins = tuple(linearize(op) for op in trims)
    parts = [uncertainty_jacobians(op, names, bnds) for op in trims]
    A0 = np.stack([lin.A for lin in lins])
    B0 = np.stack([lin.B for lin in lins])
    p, m = len(names), len(trims)
    return LPVModel(
        points=pts,
        trims=trims,
        linearizations=lins,
        A0=A0,
        A1=np.stack([lin.A_cmq for lin in lins]),
        B=B0,
        C=lins[0].C.copy(),
        xcg=float(xcg),
        model=model,
        uncertain=names,
        bounds=bnds,
        A_delta=np.stack([u.A for u in parts], axis=1) if p else np.zeros((0, m, 5, 5)),
        B_delta=np.stack([u.B for u in parts], axis=1) if p else np.zeros((0, m, 5, 2)),
        nonaffine=_nonaffine_terms(names, bnds, A0, B0, parts) if p else (),
        A_force=np.stack([u.A_force for u in parts]),
        B_force=np.stack([u.B_force for u in parts]),
    )


def trim_table(
    points=DESIGN_POINTS, *, xcg: float = XCG_STUDY, model: str = "tables"
) -> list[TrimRow]:
    """The trim altitudes, controls, residuals and A(3,3) sensitivity at the grid points."""
    m = lpv_model(points, xcg=xcg, model=model)
    return [
        TrimRow(
            V=op.V, alpha_deg=op.alpha_deg, h=op.h, gamma_deg=float(np.degrees(op.gamma)),
            throttle=op.throttle,
            elevator=op.elevator, pow=op.pow, residual=op.residual,
            a33_cmq_percent=lin.a33_cmq_percent,
        )
        for op, lin in zip(m.trims, m.linearizations, strict=True)
    ]
