"""The weighted F-16 plant as a function of (V, α): `parametric_model`.

Beside the gridded `weighted_lpv_plant`, the same
weighted generalized plant at *any* (V, α) of the envelope: trimmed
(`f16.aircraft.lpv_model.design_trim`: level flight up to the dry throttle, else the
descent that holds it), linearised, its uncertain coefficients' Jacobians taken at the
nominal trim, and weighted — exactly what the grid holds at its points. Each point is
computed once (cached); the object pickles (the cache is not sent), so designs holding it
travel to the workers of ``executor=``.

The envelope is sheared (the band of `f16.DESIGN_POINTS`: higher α at lower V), so
the scheduling set is the convex hull of the design points inside their box.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from robustlmi.errors import InputError
from robustlmi.lpv import ParametricPlant, UncertainPlant
from robustlmi.lpv.interpolation import Interpolator
from robustlmi.lpv.parametric import HullDomain

from ..aircraft import DESIGN_POINTS, XCG_STUDY, lpv_model
from .interconnection import Weights, weighted_lpv_plant

NAMES = ("V_ft_s", "alpha_deg")
"""The scheduling variables: airspeed [ft/s] and angle of attack [deg]."""


class WeightedPlantAt:
    """``rho = (V ft/s, α deg) -> UncertainPlant``: the weighted plant at one point (cached).

    Parameters
    ----------
    xcg, model, uncertain, bounds :
        As `f16.lpv_model` (affine coefficients only: ``mass`` and ``Iyy`` enter A
        non-affinely and are refused by `weighted_lpv_plant`).
    weights : Weights, optional
        The interconnection weights.
    """

    def __init__(self, xcg: float, model: str, uncertain: tuple, bounds, weights) -> None:
        self.xcg, self.model, self.uncertain = float(xcg), model, tuple(uncertain)
        self.bounds = None if bounds is None else dict(bounds)
        self.weights = weights
        self._cache: dict[tuple, UncertainPlant] = {}

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_cache": {}}

    def __call__(self, rho) -> UncertainPlant:
        r = np.asarray(rho, dtype=float).reshape(-1)
        if r.size != 2:
            raise InputError(f"rho must be (V ft/s, alpha deg); got shape {np.shape(rho)}")
        key = tuple(float(v) for v in r)
        if key not in self._cache:
            m = lpv_model([key], xcg=self.xcg, model=self.model, uncertain=self.uncertain,
                          bounds=self.bounds)
            self._cache[key] = weighted_lpv_plant(m, self.weights).plants[0]
        return self._cache[key]


def parametric_model(
    points=DESIGN_POINTS,
    *,
    xcg: float = XCG_STUDY,
    model: str = "tables",
    uncertain=("Cmq",),
    bounds: Mapping[str, float] | None = None,
    weights: Weights | None = None,
) -> ParametricPlant:
    """The weighted F-16 plant as a `robustlmi.lpv.ParametricPlant` of (V, α).

    Parameters
    ----------
    points : array_like (m, 2)
        Points (V ft/s, α deg) whose convex hull is the scheduling set (default the 10
        design points: the sheared band of the study).
    xcg, model, uncertain, bounds :
        As `f16.lpv_model`.
    weights : Weights, optional
        Interconnection weights (default `Weights`).

    Returns
    -------
    ParametricPlant
        ``fn(rho)`` equals ``weighted_lpv_plant(lpv_model([rho], ...)).plants[0]``; bounds
        the points' box, domain their hull; names ``("V_ft_s", "alpha_deg")``.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
        raise InputError(f"points must be an (m >= 3, 2) array of (V ft/s, alpha deg); got "
                         f"shape {pts.shape}")
    if weights is not None and not isinstance(weights, Weights):
        raise InputError(f"weights must be an f16 Weights; got {type(weights).__name__}")
    fn = WeightedPlantAt(xcg, model, tuple(uncertain), bounds, weights)
    box = np.stack([pts.min(axis=0), pts.max(axis=0)], axis=1)
    return ParametricPlant(fn, box, NAMES, HullDomain(pts, NAMES))


TABLE_STEP = (2.5, 1.25)
"""Default spacing (ΔV ft/s, Δα deg) of `table_points`: the plant table of the
rate-bounded controller's formula kernel (`robustlmi.lpv.FormulaTable`)."""


def table_points(points=DESIGN_POINTS, step=TABLE_STEP) -> np.ndarray:
    """A fine grid of the scheduling set: the lattice of spacing ``step`` in the points' box
    that lies in their convex hull, and the points themselves (so that the table's hull is
    the scheduling set's).

    Parameters
    ----------
    points : array_like (m, 2)
        The points (V ft/s, α deg) whose hull is the scheduling set.
    step : (float, float)
        Lattice spacing (ft/s, deg), both > 0.

    Returns
    -------
    ndarray (q, 2)
        Distinct points, the lattice's first, in lexicographic order.
    """
    pts = np.asarray(points, dtype=float)
    st = np.asarray(step, dtype=float).reshape(-1)
    if st.size != 2 or not np.all(np.isfinite(st)) or np.any(st <= 0):
        raise InputError(f"step must be two spacings > 0 (ft/s, deg); got {step!r}")
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    axes = [np.arange(lo[i], hi[i] + 0.5 * st[i], st[i]) for i in range(2)]
    lattice = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 2)
    _, outside = Interpolator(pts, NAMES).project(lattice)
    both = np.concatenate([lattice[~outside], pts])
    return np.unique(np.round(both, 9), axis=0)
