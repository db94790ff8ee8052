"""Piecewise-linear interpolation over a set of scheduling points, and projection onto their hull.

Axes are normalised by the range of the points (``z = (ρ − low) / span``), so that a volt and a
degree weigh the same; an axis on which all points agree has span 1 by convention (any other
value must match it exactly).

* Rectangular (tensor-product) grids: multilinear interpolation; the hull is the box, and the
  projection onto it is the clamp.
* Scattered points: the Delaunay triangulation of the normalised points; a point is located in
  the simplex whose smallest barycentric coordinate is largest (exactly the containing simplex
  for a point inside, and no tolerance is involved); the interpolation weights are its
  barycentric coordinates. The projection onto the hull is exact: the nearest point of a
  convex polytope lies in the relative interior of one simplex of its triangulated boundary
  (a facet, one of their edges, …, a vertex), so it is the nearest of the orthogonal
  projections onto those simplices' affine hulls that fall inside their simplex.

A point counts as *outside* when its distance to the hull (normalised axes) exceeds
`HULL_TOLERANCE`. The compiled kernels (numba, cached on disk) visit every simplex and
every boundary face per point: O(number of simplices) per point, which is what LPV grids of a
few dozen points need.
"""

from __future__ import annotations

import itertools

import numba
import numpy as np
from scipy.spatial import ConvexHull, Delaunay

from ..errors import InputError

HULL_TOLERANCE: float = 1e-9
"""Distance to the hull (range-normalised axes) beyond which a point is outside [-]."""

_FACE_EPS = 1e-12  # a projection this far outside a face (in its barycentrics) still counts


@numba.njit(cache=True, error_model="numpy")
def _locate(z, T, d, b):  # pragma: no cover - compiled
    """Simplex whose smallest barycentric coordinate of ``z`` is largest; that coordinate.

    ``T`` (n_simplex, (d + 1)·d) is SciPy's ``Delaunay.transform`` flattened; the winner's
    barycentric coordinates are left in ``b`` (d + 1). Ties go to the lower simplex index.
    """
    best = -np.inf
    kbest = 0
    for k in range(T.shape[0]):
        last = 1.0
        low = np.inf
        for i in range(d):
            acc = 0.0
            for j in range(d):
                acc += T[k, i * d + j] * (z[j] - T[k, d * d + j])
            last -= acc
            low = min(low, acc)
        low = min(low, last)
        if low > best:
            best = low
            kbest = k
    for i in range(d):  # recompute the winner's coordinates (same arithmetic)
        acc = 0.0
        for j in range(d):
            acc += T[kbest, i * d + j] * (z[j] - T[kbest, d * d + j])
        b[i] = acc
    last = 1.0
    for i in range(d):
        last -= b[i]
    b[d] = last
    return kbest, best


@numba.njit(cache=True, error_model="numpy")
def _nearest_on_faces(z, origin, basis, pinv, size, d, c, out):  # pragma: no cover - compiled
    """Nearest point to ``z`` over the boundary faces (into ``out``); its squared distance.

    Face f has ``size[f]`` vertices, origin ``origin[f]`` (d), edge basis ``basis[f]``
    (d × (d − 1) used columns, flattened d·d) and its pseudo-inverse ``pinv[f]``.
    """
    best = np.inf
    for f in range(origin.shape[0]):
        k = size[f] - 1
        total = 0.0
        inside = True
        for a in range(k):
            acc = 0.0
            for j in range(d):
                acc += pinv[f, a * d + j] * (z[j] - origin[f, j])
            c[a] = acc
            total += acc
            inside = inside and acc >= -_FACE_EPS
        if not inside or total > 1.0 + _FACE_EPS:
            continue
        d2 = 0.0
        for j in range(d):
            p = origin[f, j]
            for a in range(k):
                p += basis[f, j * d + a] * c[a]
            d2 += (z[j] - p) ** 2
        if d2 < best:
            best = d2
            for j in range(d):
                p = origin[f, j]
                for a in range(k):
                    p += basis[f, j * d + a] * c[a]
                out[j] = p
    return best


@numba.njit(cache=True, error_model="numpy")
def _scattered(rho, low, span, active, T, simplices, origin, basis, pinv, size, tol, clip,
               idx, w, outside, zp):  # pragma: no cover - compiled
    """Weights, outside flags and (``clip``) projections of every point ``rho`` (Q, s).

    Writes ``idx``/``w`` (Q, d + 1): the simplex's vertices and clipped, normalised
    barycentric coordinates at the point — or at its projection when ``clip`` and it is
    outside —, ``outside`` (Q,), and ``zp`` (Q, d): the normalised active coordinates used.
    """
    Q, s = rho.shape
    d = active.size
    z = np.empty(d)
    b = np.empty(d + 1)
    c = np.empty(d)
    proj = np.empty(d)
    for q in range(Q):
        extra2 = 0.0
        ia = 0
        for j in range(s):
            v = (rho[q, j] - low[j]) / span[j]
            if ia < d and active[ia] == j:
                z[ia] = v
                ia += 1
            else:
                extra2 += v * v
        k, worst = _locate(z, T, d, b)
        out = False
        if worst < 0.0 or extra2 > 0.0:
            d2 = 0.0
            if worst < 0.0:
                d2 = _nearest_on_faces(z, origin, basis, pinv, size, d, c, proj)
            out = np.sqrt(d2 + extra2) > tol
            if out and clip and worst < 0.0:
                for j in range(d):
                    z[j] = proj[j]
                k, worst = _locate(z, T, d, b)
        outside[q] = out
        total = 0.0
        for i in range(d + 1):
            b[i] = max(b[i], 0.0)
            total += b[i]
        for i in range(d + 1):
            w[q, i] = b[i] / total
            idx[q, i] = simplices[k, i]
        for j in range(d):
            zp[q, j] = z[j]


ENTRY_KERNELS = (_scattered,)
"""The compiled entry points (numba dispatchers) this module calls from Python: what
`robustlmi.precompile`'s ``interpolation`` warmer compiles."""


class Interpolator:
    """Interpolation weights and hull projection for a fixed set of points.

    Parameters
    ----------
    points : ndarray, shape (m, s)
        Distinct scheduling points.
    names : tuple of str
        Names of the scheduling variables (for error messages).
    """

    def __init__(self, points: np.ndarray, names: tuple[str, ...]) -> None:
        self.points = points
        self.names = names
        m, s = points.shape
        self.low = points.min(axis=0)
        self.high = points.max(axis=0)
        span = self.high - self.low
        self.span = np.where(span > 0, span, 1.0)
        self.active = span > 0
        self.axes = [np.unique(points[:, i]) for i in range(s)]
        sizes = [a.size for a in self.axes]
        self.rectangular = int(np.prod(sizes)) == m and self._is_product()
        if not self.rectangular:
            self._triangulate()

    # ---- construction -------------------------------------------------------------------

    def _is_product(self) -> bool:
        idx = np.stack(
            [np.searchsorted(a, self.points[:, i]) for i, a in enumerate(self.axes)], axis=1
        )
        sizes = [a.size for a in self.axes]
        flat = np.ravel_multi_index(idx.T, sizes)
        if np.unique(flat).size != self.points.shape[0]:
            return False
        self.grid_index = np.empty(self.points.shape[0], dtype=int)
        self.grid_index[flat] = np.arange(self.points.shape[0])
        return True

    def _triangulate(self) -> None:
        if self.active.sum() < 1:
            raise InputError("points must not repeat; got a single repeated point")
        z = (self.points[:, self.active] - self.low[self.active]) / self.span[self.active]
        if z.shape[1] == 1:
            raise InputError("points on one scheduling axis must be distinct; got repeated values")
        try:
            self.tri = Delaunay(z)
            hull = ConvexHull(z)
        except Exception as exc:  # scipy raises QhullError for degenerate sets
            raise InputError(
                f"scattered points must span their {z.shape[1]}-dimensional hull "
                f"(need ≥ {z.shape[1] + 1} points in general position): {exc}"
            ) from exc
        d = z.shape[1]
        self.transform = np.ascontiguousarray(self.tri.transform.reshape(-1, (d + 1) * d))
        self.simplices = np.ascontiguousarray(self.tri.simplices, dtype=np.int64)
        self.active_axes = np.flatnonzero(self.active).astype(np.int64)
        self._faces(z, hull.simplices)

    def _faces(self, z: np.ndarray, facets: np.ndarray) -> None:
        """Every simplex of the triangulated hull boundary, with its projector."""
        d = z.shape[1]
        faces = sorted(
            {tuple(sorted(c)) for f in facets for k in range(1, d + 1)
             for c in itertools.combinations(f.tolist(), k)}
        )
        nf = len(faces)
        self.face_origin = np.empty((nf, d))
        basis = np.zeros((nf, d, d))
        pinv = np.zeros((nf, d, d))
        self.face_size = np.empty(nf, dtype=np.int64)
        for f, verts in enumerate(faces):
            v = z[list(verts)]
            E = (v[1:] - v[0]).T  # (d, k - 1)
            self.face_origin[f] = v[0]
            self.face_size[f] = len(verts)
            if E.shape[1]:
                basis[f, :, : E.shape[1]] = E
                pinv[f, : E.shape[1]] = np.linalg.pinv(E)
        self.face_basis = basis.reshape(nf, d * d)
        self.face_pinv = pinv.reshape(nf, d * d)

    # ---- queries ------------------------------------------------------------------------

    def centres(self) -> np.ndarray:
        """Centre of every interpolation cell, shape (n_cells, s): the centroid of each
        simplex of the triangulation (scattered points), or the centre of each box of a
        rectangular grid (axes with one value keep it)."""
        if not self.rectangular:
            return self.points[self.simplices].mean(axis=1)
        mids = [0.5 * (a[1:] + a[:-1]) if a.size > 1 else a for a in self.axes]
        grids = np.meshgrid(*mids, indexing="ij")
        return np.stack([g.ravel() for g in grids], axis=1)

    def edge_midpoints(self) -> np.ndarray:
        """Midpoint of every edge of the interpolation cells, shape (n_edges, s).

        Edges of the Delaunay simplices (scattered points), or the segments between
        neighbouring values of one axis at every value of the others (rectangular grid).
        """
        if not self.rectangular:
            d = self.simplices.shape[1]
            pairs = {tuple(sorted((int(t[a]), int(t[b]))))
                     for t in self.simplices for a in range(d) for b in range(a + 1, d)}
            edges = np.array(sorted(pairs))
            return 0.5 * (self.points[edges[:, 0]] + self.points[edges[:, 1]])
        out = []
        for i, axis in enumerate(self.axes):
            if axis.size < 2:
                continue
            axes = list(self.axes)
            axes[i] = 0.5 * (axis[1:] + axis[:-1])
            grids = np.meshgrid(*axes, indexing="ij")
            out.append(np.stack([g.ravel() for g in grids], axis=1))
        return np.vstack(out) if out else np.empty((0, self.points.shape[1]))

    def locate(self, rho: np.ndarray, clip: bool):
        """Weights and hull test for points ``rho`` (Q, s).

        Returns
        -------
        indices : ndarray (Q, k) of int
            Grid points combined for each query (k = s + 1 scattered, 2**s rectangular).
        weights : ndarray (Q, k)
            Non-negative, summing to one: at the point, or at its projection onto the hull
            when ``clip`` and it is outside.
        outside : ndarray (Q,) of bool
            Farther than `HULL_TOLERANCE` from the hull.
        """
        if self.rectangular:
            outside = self._box_distance(rho) > HULL_TOLERANCE
            idx, w = self._multilinear(np.clip(rho, self.low, self.high))
            return idx, w, outside
        idx, w, outside, _ = self._scattered(rho, clip)
        return idx, w, outside

    def project(self, rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``rho`` with its outside points replaced by their projection; the outside flags."""
        if self.rectangular:
            outside = self._box_distance(rho) > HULL_TOLERANCE
            return np.where(outside[:, None], np.clip(rho, self.low, self.high), rho), outside
        _, _, outside, zp = self._scattered(rho, True)
        projected = rho.copy()
        moved = np.flatnonzero(outside)
        if moved.size:
            projected[moved] = self.low
            projected[np.ix_(moved, self.active_axes)] = (
                self.low[self.active_axes] + zp[moved] * self.span[self.active_axes]
            )
        return projected, outside

    def _box_distance(self, rho: np.ndarray) -> np.ndarray:
        z = (rho - self.low) / self.span
        zc = np.clip(z, 0.0, (self.high - self.low) / self.span)
        return np.sqrt(np.sum((z - zc) ** 2, axis=1))

    def _scattered(self, rho: np.ndarray, clip: bool):
        Q, d = rho.shape[0], self.active_axes.size
        idx = np.empty((Q, d + 1), dtype=np.int64)
        w = np.empty((Q, d + 1))
        outside = np.empty(Q, dtype=bool)
        zp = np.empty((Q, d))
        _scattered(
            np.ascontiguousarray(rho, dtype=float), self.low, self.span, self.active_axes,
            self.transform, self.simplices, self.face_origin, self.face_basis, self.face_pinv,
            self.face_size, HULL_TOLERANCE, clip, idx, w, outside, zp,
        )
        return idx, w, outside, zp

    def _multilinear(self, rho: np.ndarray):
        Q, s = rho.shape
        sizes = [a.size for a in self.axes]
        lo_idx, frac = [], []
        for i, a in enumerate(self.axes):
            if a.size == 1:
                lo_idx.append(np.zeros(Q, dtype=int))
                frac.append(np.zeros(Q))
                continue
            k = np.clip(np.searchsorted(a, rho[:, i], side="right") - 1, 0, a.size - 2)
            lo_idx.append(k)
            frac.append((rho[:, i] - a[k]) / (a[k + 1] - a[k]))
        corners = np.array(np.meshgrid(*[[0, 1]] * s, indexing="ij")).reshape(s, -1).T
        idx = np.empty((Q, corners.shape[0]), dtype=int)
        w = np.ones((Q, corners.shape[0]))
        for c, corner in enumerate(corners):
            multi = []
            for i in range(s):
                step = corner[i] if sizes[i] > 1 else 0
                multi.append(lo_idx[i] + step)
                w[:, c] *= frac[i] if corner[i] else 1.0 - frac[i]
                if sizes[i] == 1 and corner[i]:
                    w[:, c] = 0.0
            idx[:, c] = self.grid_index[np.ravel_multi_index(multi, sizes)]
        return idx, w

    def raise_outside(self, rho: np.ndarray, mask: np.ndarray) -> None:
        """Raise the error for the first point of ``rho`` flagged in ``mask``."""
        q = int(np.flatnonzero(mask)[0])
        bounds = ", ".join(
            f"{n} in [{lo:.6g}, {hi:.6g}]"
            for n, lo, hi in zip(self.names, self.low, self.high, strict=True)
        )
        raise InputError(
            f"rho[{q}] = {rho[q].tolist()} lies outside the hull of the grid ({bounds}"
            f"{'' if self.rectangular else ', scattered'}); pass clip=True to project it"
        )
