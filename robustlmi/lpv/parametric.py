"""Plants as functions of the scheduling parameters: `ParametricPlant`.

A gridded design promises its LMIs at the grid points only; a plant known as a function
``fn(ρ)`` can be evaluated anywhere in between, so that a design can be checked (and its
controller built) at any ρ of the scheduling set. The set is the box ``bounds``,
optionally cut by a predicate ``domain(ρ) -> bool`` (envelopes that are not boxes);
`ParametricPlant.sample` draws uniformly from it by rejection unless a
distribution is given.

Where no model exists, `ParametricPlant.from_gridded` wraps a
`GriddedPlant` by interpolation (piecewise linear, or cubic on a
rectangular grid) and reports the interpolation error it measures by leaving grid slices
out (`InterpolationAccuracy`): the error is stated, not hidden.

Everything here pickles when ``fn``, ``domain`` and the distribution do (module-level
functions or picklable objects), so that designs holding a ParametricPlant travel to the
workers of an ``executor=``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import RegularGridInterpolator

from ..checks import as_real_array, positive_int
from ..errors import InputError
from .interpolation import Interpolator
from .plant import MATRIX_NAMES, GeneralizedPlant, GriddedPlant, UncertainPlant

METHODS = ("linear", "spline")
"""Interpolation methods of `ParametricPlant.from_gridded`."""

_MAX_REJECTION_ROUNDS = 200  # rejection sampling gives up after this many batches


@dataclass(frozen=True)
class InterpolationAccuracy:
    """Interpolation error of a plant built from a grid, measured by leaving data out.

    For every interior grid slice (a grid point in one dimension; on a rectangular grid
    the points with one interior value of one axis; on scattered points one interior
    point) the interpolant built *without* it is compared with the data there. The
    spacing is then twice the grid's, so the numbers over-estimate the error of the full
    grid (about 4x for linear and 16x for cubic interpolation of a smooth plant).

    Attributes
    ----------
    method : str
        ``"linear"`` or ``"spline"``.
    max_relative : float
        Largest ``‖M_interp - M‖_F / max(‖M‖_F, 1e-300)`` over the matrices (and Δ
        coefficients) and the left-out points [-]; 0.0 where nothing could be left out.
    points : ndarray, shape (q, s)
        The left-out points.
    relative : ndarray, shape (q,)
        The largest relative error at each of them.
    """

    method: str
    max_relative: float
    points: np.ndarray
    relative: np.ndarray

    @property
    def worst_point(self) -> np.ndarray | None:
        """The left-out point with the largest error (None when nothing was left out)."""
        return None if self.relative.size == 0 else self.points[int(np.argmax(self.relative))]


def _as_uncertain(value, rho) -> UncertainPlant:
    if isinstance(value, UncertainPlant):
        return value
    if isinstance(value, GeneralizedPlant):
        return UncertainPlant(value, ())
    raise InputError(
        f"fn(rho) must return a GeneralizedPlant or UncertainPlant; at rho = "
        f"{np.asarray(rho).tolist()} it returned {type(value).__name__}"
    )


def _bounds(bounds) -> np.ndarray:
    b = as_real_array("bounds", bounds)
    b = b.reshape(1, 2) if b.shape == (2,) else b
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise InputError(
            f"bounds must have shape (s, 2), one (low, high) per variable; got {b.shape}"
        )
    if not np.all(np.isfinite(b)) or np.any(b[:, 0] > b[:, 1]):
        raise InputError(f"bounds must be finite with low <= high per row; got {b.tolist()}")
    return b


@dataclass(frozen=True, eq=False)
class ParametricPlant:
    """An LPV plant given as a function of the scheduling parameters ρ.

    Parameters
    ----------
    fn : callable
        ``fn(rho: ndarray (s,)) -> GeneralizedPlant | UncertainPlant``; the same sizes at
        every ρ. Units of ρ are the caller's.
    bounds : array_like, shape (s, 2)
        The box ``low_i <= ρ_i <= high_i``.
    names : sequence of str, optional
        Names of the scheduling variables.
    domain : callable, optional
        ``domain(rho: (s,)) -> bool``: the scheduling set is the part of the box where it
        is true (e.g. a sheared flight envelope). None: the whole box.
    distribution : callable, optional (keyword)
        ``distribution(n, rng) -> (n, s)`` samples of ρ; default uniform over the
        scheduling set (rejection from the box).
    interpolation_error : InterpolationAccuracy, optional (keyword)
        Set by `from_gridded`; None for a plant given by a model.
    """

    fn: Callable[[np.ndarray], GeneralizedPlant | UncertainPlant]
    bounds: np.ndarray
    names: tuple[str, ...] = ()
    domain: Callable[[np.ndarray], bool] | None = None
    distribution: Callable | None = field(default=None, kw_only=True)
    interpolation_error: InterpolationAccuracy | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise InputError(f"fn must be callable (rho -> plant); got {type(self.fn).__name__}")
        if self.domain is not None and not callable(self.domain):
            raise InputError(f"domain must be None or a callable; got {type(self.domain).__name__}")
        if self.distribution is not None and not callable(self.distribution):
            raise InputError("distribution must be None or a callable (n, rng) -> (n, s)")
        b = _bounds(self.bounds)
        names = tuple(str(n) for n in self.names) or tuple(f"rho{i}" for i in range(b.shape[0]))
        if len(names) != b.shape[0]:
            raise InputError(
                f"names must have {b.shape[0]} entries (one per bound); got {len(names)}"
            )
        b.setflags(write=False)
        object.__setattr__(self, "bounds", b)
        object.__setattr__(self, "names", names)

    @property
    def n_vars(self) -> int:
        """Number of scheduling variables s."""
        return self.bounds.shape[0]

    def _points(self, rho) -> np.ndarray:
        arr = as_real_array("rho", rho)
        s = self.n_vars
        if arr.ndim == 0 and s == 1:
            arr = arr.reshape(1, 1)
        elif arr.ndim == 1:
            arr = arr.reshape(-1, 1) if s == 1 and arr.size != 1 else arr.reshape(1, -1)
        if arr.ndim != 2 or arr.shape[1] != s or not np.all(np.isfinite(arr)):
            raise InputError(
                f"rho must be finite with {s} entries per point ({', '.join(self.names)}); "
                f"got shape {np.shape(rho)}"
            )
        return arr

    def contains(self, rho) -> np.ndarray:
        """Which points lie in the scheduling set (box and domain), shape (Q,) of bool."""
        pts = self._points(rho)
        span = np.maximum(self.bounds[:, 1] - self.bounds[:, 0], 1.0)
        tol = 1e-12 * span
        inside = np.all((pts >= self.bounds[:, 0] - tol) & (pts <= self.bounds[:, 1] + tol), axis=1)
        if self.domain is not None:
            inside &= np.array([bool(self.domain(p.copy())) for p in pts], dtype=bool)
        return inside

    def at(self, rho) -> UncertainPlant:
        """The plant at one ρ (s,) as an UncertainPlant (no Δ terms for a certain plant)."""
        pts = self._points(rho)
        if pts.shape[0] != 1:
            raise InputError(f"rho must be one point; got {pts.shape[0]} (use grid())")
        return _as_uncertain(self.fn(pts[0].copy()), pts[0])

    __call__ = at

    def grid(self, points) -> GriddedPlant:
        """The plant at the given points, as a `GriddedPlant`.

        Parameters
        ----------
        points : array_like, shape (m, s)
            Points of the scheduling set (for s = 1 also shape (m,)).

        Raises
        ------
        InputError
            If a point is outside the scheduling set or repeats another.
        """
        pts = self._points(points)
        outside = ~self.contains(pts)
        if outside.any():
            q = int(np.flatnonzero(outside)[0])
            raise InputError(
                f"points[{q}] = {pts[q].tolist()} lies outside the scheduling set (bounds "
                f"{self.bounds.tolist()}{' and domain' if self.domain else ''})"
            )
        if np.unique(pts, axis=0).shape[0] != pts.shape[0]:
            raise InputError("points must not repeat; got duplicate grid points")
        return GriddedPlant(pts, [self.at(p) for p in pts], self.names)

    def sample(self, n: int, rng=None) -> np.ndarray:
        """``n`` points of the scheduling set, shape (n, s).

        Uniform over the set (rejection from the box where a domain is given) unless a
        ``distribution`` was given, whose samples must lie in the set.

        Raises
        ------
        InputError
            If the domain accepts too few points of the box (fewer than n after
            200 batches) or the distribution returns points outside the set.
        """
        n = positive_int("n", n)
        gen = np.random.default_rng(rng)
        lo, hi = self.bounds[:, 0], self.bounds[:, 1]
        if self.distribution is not None:
            pts = self._points(self.distribution(n, gen))
            if pts.shape[0] != n or not self.contains(pts).all():
                raise InputError(
                    f"distribution(n, rng) must return {n} points of the scheduling set; got "
                    f"shape {pts.shape} with {int((~self.contains(pts)).sum())} outside"
                )
            return pts
        if self.domain is None:
            return lo + (hi - lo) * gen.random((n, self.n_vars))
        kept: list[np.ndarray] = []
        count = 0
        for _ in range(_MAX_REJECTION_ROUNDS):
            cand = lo + (hi - lo) * gen.random((max(n, 16), self.n_vars))
            good = cand[self.contains(cand)]
            kept.append(good)
            count += good.shape[0]
            if count >= n:
                return np.vstack(kept)[:n]
        raise InputError(
            f"domain accepted {count} of {_MAX_REJECTION_ROUNDS * max(n, 16)} uniform points "
            f"of the box: too small a part of bounds {self.bounds.tolist()} to sample "
            "(give a distribution, or tighter bounds)"
        )

    @classmethod
    def from_gridded(cls, gp: GriddedPlant, method: str = "linear") -> ParametricPlant:
        """A ParametricPlant interpolating a gridded one (when no model exists).

        Parameters
        ----------
        gp : GriddedPlant
            The data; every matrix and Δ coefficient is interpolated (non-affine Δ terms
            are not supported).
        method : {"linear", "spline"}
            ``"linear"``: piecewise linear (multilinear on a rectangular grid, Delaunay
            barycentric otherwise; exact at the points). ``"spline"``: cubic on a
            rectangular grid with at least 4 values per varying axis.

        Returns
        -------
        ParametricPlant
            Bounds: the grid's box; domain: the grid's convex hull for scattered points;
            ``interpolation_error`` measured by leaving slices out
            (`InterpolationAccuracy`).
        """
        if not isinstance(gp, GriddedPlant):
            raise InputError(f"gp must be a GriddedPlant; got {type(gp).__name__}")
        if method not in METHODS:
            raise InputError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
        if any(p.nonaffine for p in gp.plants):
            raise InputError("gp must not have non-affine Δ terms: they cannot be interpolated")
        fn = GridInterpolant(gp.points, _flatten(gp), gp.plants[0], method)
        bounds = np.stack([gp.points.min(axis=0), gp.points.max(axis=0)], axis=1)
        domain = None if fn.rectangular else HullDomain(gp.points, gp.names)
        error = _leave_out_error(gp, method)
        return cls(fn, bounds, gp.names, domain, interpolation_error=error)


def _flatten(gp: GriddedPlant) -> np.ndarray:
    """Every point's matrices and Δ coefficients as one row, shape (m, F)."""
    rows = []
    for p in gp.plants:
        parts = [np.ravel(getattr(p.nominal, n)) for n in MATRIX_NAMES]
        for coeffs in p.deltas:
            parts += [np.ravel(coeffs.get(n, np.zeros_like(getattr(p.nominal, n))))
                      for n in MATRIX_NAMES]
        rows.append(np.concatenate(parts))
    return np.array(rows)


def _unflatten(row: np.ndarray, ref: UncertainPlant) -> UncertainPlant:
    shapes = [getattr(ref.nominal, n).shape for n in MATRIX_NAMES]
    sizes = [int(np.prod(s)) for s in shapes]
    chunks, at = [], 0
    for _ in range(1 + ref.n_delta):
        mats = {}
        for name, shape, size in zip(MATRIX_NAMES, shapes, sizes, strict=True):
            mats[name] = row[at : at + size].reshape(shape)
            at += size
        chunks.append(mats)
    nominal = ref.nominal.replace(**chunks[0])
    return UncertainPlant(nominal, [dict(c) for c in chunks[1:]])


def _axes(points: np.ndarray) -> list[np.ndarray]:
    return [np.unique(points[:, i]) for i in range(points.shape[1])]


def _product_index(points: np.ndarray) -> np.ndarray | None:
    """Flat order of the points on their tensor grid, or None if they are not one."""
    axes = _axes(points)
    if int(np.prod([a.size for a in axes])) != points.shape[0]:
        return None
    idx = np.stack([np.searchsorted(a, points[:, i]) for i, a in enumerate(axes)], axis=1)
    flat = np.ravel_multi_index(idx.T, [a.size for a in axes])
    return None if np.unique(flat).size != points.shape[0] else flat


class GridInterpolant:
    """``rho -> UncertainPlant`` interpolating gridded data (picklable; see from_gridded).

    Parameters
    ----------
    points : ndarray, shape (m, s)
    data : ndarray, shape (m, F)
        Flattened matrices (`_flatten`).
    ref : UncertainPlant
        A plant with the shapes and signal names.
    method : {"linear", "spline"}
    """

    def __init__(self, points, data, ref: UncertainPlant, method: str) -> None:
        self.points = np.asarray(points, dtype=float)
        self.data = np.asarray(data, dtype=float)
        self.ref = ref
        self.method = method
        flat = _product_index(self.points)
        self.rectangular = flat is not None
        if method == "spline":
            axes = _axes(self.points)
            if flat is None or any(1 < a.size < 4 for a in axes):
                raise InputError(
                    "method='spline' needs a rectangular grid with at least 4 values on every "
                    "varying axis; use method='linear'"
                )
            self._axes = [a for a in axes if a.size > 1]
            self._active = np.array([a.size > 1 for a in axes])
            values = np.empty((self.points.shape[0], self.data.shape[1]))
            values[flat] = self.data
            self._values = values.reshape(*[a.size for a in self._axes], -1)
        self._interp = None

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in ("_interp",)} | {"_interp": None}

    def row(self, rho: np.ndarray) -> np.ndarray:
        """The flattened data at one ρ (s,)."""
        rho = np.asarray(rho, dtype=float).reshape(1, -1)
        if self.method == "spline":
            if self._interp is None:
                self._interp = RegularGridInterpolator(self._axes, self._values, method="cubic")
            return self._interp(rho[:, self._active])[0]
        if self._interp is None:
            self._interp = Interpolator(self.points, tuple(f"rho{i}" for i in range(rho.size)))
        idx, w, outside = self._interp.locate(rho, clip=True)
        if outside[0]:
            self._interp.raise_outside(rho, outside)
        return np.einsum("c,cf->f", w[0], self.data[idx[0]])

    def __call__(self, rho) -> UncertainPlant:
        return _unflatten(self.row(rho), self.ref)


class HullDomain:
    """``rho -> bool``: inside the convex hull of scattered points (picklable)."""

    def __init__(self, points, names: Sequence[str]) -> None:
        self.points = np.asarray(points, dtype=float)
        self.names = tuple(names)
        self._interp = None

    def __getstate__(self) -> dict:
        return {"points": self.points, "names": self.names, "_interp": None}

    def __call__(self, rho) -> bool:
        if self._interp is None:
            self._interp = Interpolator(self.points, self.names)
        _, outside = self._interp.project(np.asarray(rho, dtype=float).reshape(1, -1))
        return not bool(outside[0])


def _relative(a: np.ndarray, b: np.ndarray, ref: UncertainPlant) -> float:
    """Largest relative Frobenius error over the matrices of two flattened rows."""
    shapes = [getattr(ref.nominal, n).shape for n in MATRIX_NAMES] * (1 + ref.n_delta)
    worst, at = 0.0, 0
    for shape in shapes:
        size = int(np.prod(shape))
        x, y = a[at : at + size], b[at : at + size]
        at += size
        worst = max(worst, float(np.linalg.norm(x - y) / max(np.linalg.norm(y), 1e-300)))
    return worst


def _leave_out_error(gp: GriddedPlant, method: str) -> InterpolationAccuracy:
    """Interpolation error at left-out interior slices (see `InterpolationAccuracy`)."""
    data, pts, ref = _flatten(gp), gp.points, gp.plants[0]
    groups: list[np.ndarray] = []
    if _product_index(pts) is not None:
        for i, axis in enumerate(_axes(pts)):
            groups += [np.flatnonzero(pts[:, i] == v) for v in axis[1:-1]]
    else:
        hull = Interpolator(pts, gp.names)
        boundary = set(np.unique(hull.tri.convex_hull).tolist())
        groups = [np.array([j]) for j in range(pts.shape[0]) if j not in boundary]
    out_pts, errs = [], []
    for g in groups:
        keep = np.setdiff1d(np.arange(pts.shape[0]), g)
        try:
            fn = GridInterpolant(pts[keep], data[keep], ref, method)
            rows = [fn.row(pts[j]) for j in g]
        except (InputError, ValueError):
            continue  # too few points left for this method: not measurable there
        for j, r in zip(g, rows, strict=True):
            out_pts.append(pts[j])
            errs.append(_relative(r, data[j], ref))
    s = pts.shape[1]
    points = np.array(out_pts).reshape(-1, s)
    rel = np.array(errs)
    return InterpolationAccuracy(method, float(rel.max(initial=0.0)), points, rel)
