"""Parameter-dependent Lyapunov functions: basis functions and rate bounds.

A parameter-dependent pair ``R(ρ) = Σ_k f_k(ρ) R_k``, ``S(ρ) = Σ_k f_k(ρ) S_k`` with the
scheduling rates bounded, ``low_i ≤ ρ̇_i ≤ high_i``, replaces the constant pair of the
paper's (13)-(15) (Wu, Yang, Packard & Becker 1996; Apkarian & Adams 1998). Along a
trajectory ``Ṙ = Σ_i ρ̇_i ∂R/∂ρ_i``; the LMIs are affine in ρ̇, so that imposing them at
every vertex of the rate box imposes them for every admissible rate.

`LyapunovBasis` holds the basis evaluated at the grid points (values and gradients,
checked against finite differences of the values), the rate bounds and their vertices,
and combines coefficient matrices ``R_k`` (NumPy arrays or CVXPY expressions) into
``R(ρ_j)`` and ``Σ_i ρ̇_i ∂R/∂ρ_i (ρ_j)``. It depends on nothing else in ``robustlmi.lpv``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

BasisFunction = tuple[Callable[[np.ndarray], float], Callable[[np.ndarray], np.ndarray]]
"""One basis function: ``(value_fn, gradient_fn)``, ``value_fn(rho) -> float``,
``gradient_fn(rho) -> (s,)`` (∂f/∂ρ_i in 1/[unit of ρ_i])."""

_FD_STEP = 1e-6  # relative step of the finite-difference check of the gradients
_FD_RTOL = 1e-4  # accepted relative disagreement (central differences are O(h²))


@dataclass(frozen=True)
class LyapunovBasis:
    """A Lyapunov basis evaluated on a grid, with the rate bounds.

    Attributes
    ----------
    values : ndarray, shape (m, K)
        ``f_k(ρ_j)``.
    gradients : ndarray, shape (m, K, s)
        ``∂f_k/∂ρ_i (ρ_j)``.
    rate_bounds : ndarray, shape (s, 2), or None
        ``(low_i, high_i)`` of ρ̇_i [units of ρ_i per second]; None: arbitrarily fast ρ
        (then every gradient is zero).
    functions : tuple of (value_fn, gradient_fn)
        The basis itself, for evaluation between grid points (empty for the constant basis).
    """

    values: np.ndarray
    gradients: np.ndarray
    rate_bounds: np.ndarray | None
    functions: tuple = ()

    @property
    def K(self) -> int:
        """Number of basis functions."""
        return self.values.shape[1]

    @property
    def n_points(self) -> int:
        """Number of grid points m."""
        return self.values.shape[0]

    @property
    def is_constant(self) -> bool:
        """True when R(ρ) is the same matrix at every grid point and never varies (K = 1)."""
        return (
            self.K == 1
            and not np.any(self.gradients)
            and bool(np.all(self.values == self.values[0, 0]))
        )

    def rate_vertices(self) -> np.ndarray:
        """Vertices of the rate box, shape (2^s', s) (s' = variables with low < high)."""
        s = self.gradients.shape[2]
        if self.rate_bounds is None:
            return np.zeros((1, s))
        axes = [sorted({float(lo), float(hi)}) for lo, hi in self.rate_bounds]
        return np.array(list(itertools.product(*axes)), dtype=float).reshape(-1, s)

    def rate_coefficients(self, j: int) -> np.ndarray:
        """Distinct ``c_k = Σ_i ρ̇_i ∂f_k/∂ρ_i (ρ_j)`` over the rate vertices, shape (n_v, K).

        ``Ṙ(ρ_j) = Σ_k c_k R_k`` at a vertex; one row of zeros where nothing varies.
        """
        c = self.rate_vertices() @ self.gradients[j].T  # (V, K)
        _, first = np.unique(np.round(c, 14), axis=0, return_index=True)
        return c[np.sort(first)]

    def combine(self, coeffs, j: int):
        """``R(ρ_j) = Σ_k f_k(ρ_j) R_k`` (coefficients: a sequence of K arrays/expressions)."""
        return _weighted(self.values[j], coeffs)

    def derivative(self, coeffs, j: int, rate) -> object:
        """``Σ_i ρ̇_i ∂R/∂ρ_i (ρ_j)`` for the rate vector ``rate`` (s,)."""
        return _weighted(self.gradients[j] @ np.asarray(rate, dtype=float), coeffs)

    def partials(self, coeffs: np.ndarray, j: int) -> np.ndarray:
        """``∂R/∂ρ_i (ρ_j)`` for every i, shape (s, n, n), from NumPy coefficients (K, n, n)."""
        return np.einsum("ki,kab->iab", self.gradients[j], np.asarray(coeffs, dtype=float))

    def at_points(self, coeffs: np.ndarray) -> np.ndarray:
        """``R(ρ_j)`` at every grid point, shape (m, n, n), from coefficients (K, n, n)."""
        return np.einsum("jk,kab->jab", self.values, np.asarray(coeffs, dtype=float))

    def mean(self, coeffs: np.ndarray) -> np.ndarray:
        """The average of ``R(ρ_j)`` over the grid (one representative matrix)."""
        return self.at_points(coeffs).mean(axis=0)

    def evaluate(self, rho) -> tuple[np.ndarray, np.ndarray]:
        """``(f_k(ρ), ∂f_k/∂ρ(ρ))`` at any ρ (s,): shapes (K,) and (K, s)."""
        rho = np.asarray(rho, dtype=float).reshape(-1)
        if not self.functions:
            return np.ones(1), np.zeros((1, rho.size))
        vals = np.array([float(f(rho)) for f, _ in self.functions])
        grads = np.array([np.asarray(g(rho), dtype=float).reshape(-1) for _, g in self.functions])
        return vals, grads


def _weighted(weights: np.ndarray, coeffs):
    out = None
    for w, c in zip(weights, coeffs, strict=True):
        if w == 0.0:
            continue
        term = c if w == 1.0 else float(w) * c
        out = term if out is None else out + term
    return 0.0 * coeffs[0] if out is None else out


def constant_basis(n_points: int, n_vars: int) -> LyapunovBasis:
    """The basis {1} without rate bounds: constant R, S (the paper's (13)-(15))."""
    return LyapunovBasis(np.ones((n_points, 1)), np.zeros((n_points, 1, n_vars)), None)


def _rate_bounds(rate_bounds, s: int, names: Sequence[str]) -> np.ndarray:
    try:
        rb = np.asarray(rate_bounds, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"rate_bounds must be one (low, high) pair per scheduling variable ({s}); got "
            f"{rate_bounds!r}"
        ) from exc
    if rb.shape != (s, 2):
        raise InputError(
            f"rate_bounds must be one (low, high) pair per scheduling variable, shape ({s}, 2) "
            f"for {', '.join(names)}; got shape {rb.shape}"
        )
    if not np.all(np.isfinite(rb)):
        raise InputError(f"rate_bounds must be finite numbers; got {rate_bounds!r}")
    for i, (lo, hi) in enumerate(rb):
        if not lo <= 0.0 <= hi:
            raise InputError(
                f"rate_bounds[{i}] ({names[i]}) must satisfy low <= 0 <= high (a frozen "
                f"parameter, ρ̇ = 0, is an admissible trajectory); got ({lo:g}, {hi:g})"
            )
    return rb


def _evaluate_pair(k: int, pair, rho: np.ndarray) -> tuple[float, np.ndarray]:
    value_fn, gradient_fn = pair
    s = rho.size
    try:
        v = np.asarray(value_fn(rho), dtype=float)
        g = np.asarray(gradient_fn(rho), dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"basis[{k}] could not be evaluated at ρ = {rho.tolist()}: {exc}") from exc
    if v.size != 1 or not np.isfinite(v).all():
        raise InputError(
            f"basis[{k}] value_fn must return one finite number; at ρ = {rho.tolist()} it "
            f"returned {v!r}"
        )
    if g.size != s or not np.isfinite(g).all():
        raise InputError(
            f"basis[{k}] gradient_fn must return {s} finite numbers (∂f/∂ρ_i); at "
            f"ρ = {rho.tolist()} it returned shape {g.shape}"
        )
    return float(v.reshape(())), g.reshape(s)


def _check_gradient(k: int, pair, rho: np.ndarray, grad: np.ndarray, span: np.ndarray) -> None:
    """Central finite differences of value_fn against gradient_fn at one point."""
    value_fn = pair[0]
    for i in range(rho.size):
        h = _FD_STEP * span[i]
        up, down = rho.copy(), rho.copy()
        up[i] += h
        down[i] -= h
        fd = (
            float(np.asarray(value_fn(up), dtype=float).reshape(()))
            - float(np.asarray(value_fn(down), dtype=float).reshape(()))
        ) / (2 * h)
        scale = max(abs(fd), abs(grad[i]), 1.0 / span[i])
        if abs(fd - grad[i]) > _FD_RTOL * scale:
            raise InputError(
                f"basis[{k}] gradient_fn disagrees with finite differences of its value_fn at "
                f"ρ = {rho.tolist()}: ∂f/∂ρ_{i} = {grad[i]:.6g} returned, {fd:.6g} measured"
            )


def lyapunov_basis(basis, rate_bounds, points, names: Sequence[str] = ()) -> LyapunovBasis:
    """Validate ``basis`` and ``rate_bounds`` (as `robustlmi.lpv.hinfsyn` takes them).

    Parameters
    ----------
    basis : None or sequence of (value_fn, gradient_fn)
        None: constant R, S. Else ``R(ρ) = Σ_k f_k(ρ) R_k`` with ``value_fn(rho: (s,)) ->
        float`` and ``gradient_fn(rho) -> (s,)``; each gradient is checked against central
        finite differences of its value at every grid point.
    rate_bounds : None or array_like, shape (s, 2)
        One ``(low, high)`` per scheduling variable [units of ρ_i per second], with
        ``low <= 0 <= high``. None: arbitrarily fast parameters, allowed only when no basis
        function varies on the grid.
    points : array_like, shape (m, s)
        The grid.
    names : sequence of str, optional
        Names of the scheduling variables (for messages).

    Returns
    -------
    LyapunovBasis

    Raises
    ------
    InputError
        Naming the argument, what was expected and what came.
    """
    pts = np.asarray(points, dtype=float)
    pts = pts.reshape(-1, 1) if pts.ndim == 1 else pts
    m, s = pts.shape
    names = tuple(names) or tuple(f"rho{i}" for i in range(s))
    rb = None if rate_bounds is None else _rate_bounds(rate_bounds, s, names)
    if basis is None:
        return LyapunovBasis(np.ones((m, 1)), np.zeros((m, 1, s)), rb)
    if isinstance(basis, str | bytes) or not isinstance(basis, Sequence) or len(basis) == 0:
        raise InputError(
            "basis must be None or a non-empty sequence of (value_fn, gradient_fn) pairs; got "
            f"{type(basis).__name__}"
        )
    pairs = []
    for k, pair in enumerate(basis):
        if not (isinstance(pair, Sequence) and len(pair) == 2 and all(map(callable, pair))):
            raise InputError(
                f"basis[{k}] must be a pair (value_fn, gradient_fn) of callables; got {pair!r}"
            )
        pairs.append(tuple(pair))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = np.where(hi > lo, hi - lo, np.maximum(1.0, np.abs(hi)))
    values = np.empty((m, len(pairs)))
    grads = np.empty((m, len(pairs), s))
    for j, rho in enumerate(pts):
        for k, pair in enumerate(pairs):
            values[j, k], grads[j, k] = _evaluate_pair(k, pair, rho.copy())
            _check_gradient(k, pair, rho.copy(), grads[j, k], span)
    if rb is None and np.any(grads):
        raise InputError(
            "rate_bounds must be given with a parameter-dependent basis (one (low, high) per "
            "scheduling variable): with arbitrarily fast ρ the terms ρ̇ ∂R/∂ρ are unbounded; "
            "got rate_bounds=None"
        )
    return LyapunovBasis(values, grads, rb, tuple(pairs))
