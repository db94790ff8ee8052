"""Distributions of uncertain parameters on boxes, and the set of them a problem uses.

Each uncertain ``cvxpy.Parameter`` carries a distribution whose support is a box
``low <= Δ <= high`` (entrywise for array parameters).  `UncertaintySet`
flattens all uncertain entries into one vector Δ of length p and gives samples,
the 2^p vertices of the box, a k^p grid and the nominal value, plus the vector
φ(Δ) = (1, Δ, derived(Δ)) that multiplies the compiled coefficients.

A quantity that is not affine in Δ (Δ², sin Δ, ...) is stated as its own
parameter with a `Derived` entry: the problem stays affine in the
parameters, and the sampler computes the derived value from the base ones.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from scipy import stats

from . import limits
from . import status as st
from .checks import (
    as_generator,
    as_mapping,
    as_real_array,
    check_size,
    describe,
    positive_int,
    power,
)
from .errors import InputError, TooLargeError

_SUPPORT_RTOL = 1e-12  # samples may exceed the box by this fraction of its width (rounding)
_SIGN_ATTRIBUTES = {"nonneg": (0.0, np.inf), "pos": (0.0, np.inf),
                    "nonpos": (-np.inf, 0.0), "neg": (-np.inf, 0.0)}


class Distribution:
    """Base class: a probability distribution supported on a box ``[low, high]``."""

    def __init__(self, low, high) -> None:
        self.low = as_real_array("low", low, nonempty=True)
        self.high = as_real_array("high", high, nonempty=True)
        try:
            np.broadcast(self.low, self.high)
        except ValueError as exc:
            raise InputError(
                f"low and high must broadcast; got shapes {self.low.shape} and {self.high.shape}"
            ) from exc
        if np.any(self.low >= self.high):
            raise InputError(
                f"low must be < high entrywise; got low={describe(low)}, high={describe(high)}")
        with np.errstate(over="ignore"):
            width = self.high - self.low
        if not np.all(np.isfinite(width)):
            raise InputError("high - low must be a finite width (below 1.8e308) entrywise; got "
                             f"low={describe(low)}, high={describe(high)}")

    def bind(self, shape: tuple[int, ...], name: str) -> Distribution:
        """Return a copy whose arrays have the parameter's ``shape`` (or raise)."""
        raise NotImplementedError

    @property
    def nominal(self) -> np.ndarray:
        """The nominal value (centre for Uniform, mean for TruncatedNormal)."""
        raise NotImplementedError

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Draw ``n`` samples; shape ``(n, *shape)``."""
        raise NotImplementedError

    def _broadcast(self, shape: tuple[int, ...], name: str, **arrays: np.ndarray) -> dict:
        out = {}
        for key, arr in arrays.items():
            try:
                out[key] = np.broadcast_to(arr, shape).astype(float)
            except ValueError as exc:
                raise InputError(
                    f"{key} of the distribution of parameter {name!r} must broadcast to the "
                    f"parameter's shape {shape}; got shape {arr.shape}"
                ) from exc
        return out


class Uniform(Distribution):
    """Uniform distribution on the box ``[low, high]``.

    Parameters
    ----------
    low, high : float or array_like
        Bounds (broadcast to the parameter's shape); ``low < high`` entrywise.
    """

    def bind(self, shape, name):
        b = self._broadcast(shape, name, low=self.low, high=self.high)
        return Uniform(b["low"], b["high"])

    @property
    def nominal(self) -> np.ndarray:
        return 0.5 * (self.low + self.high)

    def sample(self, n, rng):
        shape = np.broadcast(self.low, self.high).shape
        return rng.uniform(self.low, self.high, size=(n, *shape))

    def __repr__(self) -> str:
        return f"Uniform(low={self.low.tolist()}, high={self.high.tolist()})"


class TruncatedNormal(Distribution):
    """Normal distribution N(mean, std²) truncated to ``[low, high]``.

    Parameters
    ----------
    mean, std : float or array_like
        Mean and standard deviation of the untruncated normal; ``std > 0`` and
        ``low <= mean <= high``.
    low, high : float or array_like
        Truncation bounds, ``low < high``.
    """

    def __init__(self, mean, std, low, high) -> None:
        super().__init__(low, high)
        self.mean = as_real_array("mean", mean, nonempty=True)
        self.std = as_real_array("std", std, nonempty=True)
        try:
            np.broadcast(self.mean, self.std, self.low, self.high)
        except ValueError as exc:
            raise InputError(
                "mean, std, low and high must broadcast; got shapes "
                f"{self.mean.shape}, {self.std.shape}, {self.low.shape}, {self.high.shape}"
            ) from exc
        if np.any(self.std <= 0):
            raise InputError(f"std must be > 0; got {describe(std)}")
        if np.any(self.mean < self.low) or np.any(self.mean > self.high):
            raise InputError(f"mean must lie in [low, high]; got mean={describe(mean)}")

    def bind(self, shape, name):
        b = self._broadcast(
            shape, name, mean=self.mean, std=self.std, low=self.low, high=self.high
        )
        return TruncatedNormal(b["mean"], b["std"], b["low"], b["high"])

    @property
    def nominal(self) -> np.ndarray:
        return np.broadcast_to(self.mean, np.broadcast(self.mean, self.low).shape).copy()

    def sample(self, n, rng):
        a = (self.low - self.mean) / self.std
        b = (self.high - self.mean) / self.std
        shape = np.broadcast(self.mean, self.std, self.low, self.high).shape
        return stats.truncnorm.rvs(
            a, b, loc=self.mean, scale=self.std, size=(n, *shape), random_state=rng
        )

    def __repr__(self) -> str:
        return (
            f"TruncatedNormal(mean={self.mean.tolist()}, std={self.std.tolist()}, "
            f"low={self.low.tolist()}, high={self.high.tolist()})"
        )


@dataclass(frozen=True)
class Derived:
    """A parameter computed from uncertain base parameters, e.g. Δ² or sin Δ.

    Parameters
    ----------
    fn : callable
        Called with one array per base parameter in ``of``, each with a leading
        batch axis (shape ``(S, *param.shape)``); returns an array of shape
        ``(S, *derived.shape)`` of finite numbers.  It is called once when the
        uncertainty set is built, at the nominal Δ and the box's two extreme
        corners, so a function that is undefined on the box (``sqrt`` of a
        negative Δ, ``1 / Δ`` at 0) is refused then, not after many samples.
    of : tuple of cvxpy.Parameter
        The base parameters it depends on (they must carry distributions).
    bounds : (low, high), optional
        The range of the derived value over the base parameters' box (entrywise,
        broadcast to the derived parameter's shape), if known. Randomized methods and
        Monte Carlo always evaluate ``fn``; the vertex and grid SDPs then treat the
        derived parameter as independent within these bounds (a valid over-bound) —
        without bounds they only sample it at the base points (not a certificate).

    Examples
    --------
    >>> d = cp.Parameter(name="d"); d2 = cp.Parameter(name="d2")
    >>> uncertainty = {d: Uniform(-1, 1), d2: Derived(lambda v: v**2, of=(d,), bounds=(0, 1))}
    """

    fn: Callable[..., np.ndarray]
    of: tuple
    bounds: tuple | None = None

    def __init__(self, fn: Callable[..., np.ndarray], of, bounds=None) -> None:
        if not callable(fn):
            raise InputError(f"fn must be callable; got {type(fn).__name__}")
        of = (of,) if isinstance(of, cp.Parameter) else of
        if isinstance(of, str | bytes) or not isinstance(of, Iterable):
            raise InputError(f"of must be one or more cvxpy Parameters; got {of!r}")
        of = tuple(of)
        if not of or not all(isinstance(p, cp.Parameter) for p in of):
            raise InputError(f"of must be one or more cvxpy Parameters; got {of!r}")
        if bounds is not None:
            try:
                low, high = bounds
            except (TypeError, ValueError) as exc:
                raise InputError(f"bounds must be a pair (low, high); got {bounds!r}") from exc
            low, high = as_real_array("bounds[0]", low), as_real_array("bounds[1]", high)
            if np.any(np.asarray(low) >= np.asarray(high)):
                raise InputError(f"bounds must have low < high entrywise; got {bounds!r}")
            bounds = (low, high)
        object.__setattr__(self, "fn", fn)
        object.__setattr__(self, "of", of)
        object.__setattr__(self, "bounds", bounds)


def deterministic_rows(
    unc: UncertaintySet, deltas: np.ndarray, levels: int | None = None
) -> tuple[np.ndarray, str]:
    """Rows φ = (1, Δ, derived) of a vertex or grid SDP, and what they cover.

    Parameters
    ----------
    unc : UncertaintySet
        The problem's uncertainty.
    deltas : ndarray, shape (S, p)
        The base points (the box's vertices, or a grid).
    levels : int, optional
        None: each bounded derived scalar takes its two bounds (vertices); k: k equally
        spaced values between them (grid).

    Returns
    -------
    rows : ndarray, shape (R, n_phi)
    coverage : str
        `robustlmi.status.EXACT` without derived parameters,
        `OVER_BOUND` when every derived parameter has bounds (the
        rows are the base points times the bounds' vertices or grid: (Δ, φ) as independent),
        `SAMPLED_ONLY` otherwise (φ evaluated at the base points).

    Raises
    ------
    InputError
        If a derived value at a base point falls outside its bounds, or the rows would
        exceed the enumeration limit.
    """
    exact = unc.phi(deltas)
    specs = [unc._derived[p] for p in unc.derived]
    if not specs:
        return exact, st.EXACT
    if any(spec.bounds is None for spec in specs):
        return exact, st.SAMPLED_ONLY
    low = np.concatenate([np.broadcast_to(s.bounds[0], p.shape).ravel()
                          for s, p in zip(specs, unc.derived, strict=True)])
    high = np.concatenate([np.broadcast_to(s.bounds[1], p.shape).ravel()
                           for s, p in zip(specs, unc.derived, strict=True)])
    values = exact[:, 1 + unc.p :]
    tol = 1e-9 * np.maximum(1.0, np.abs(high - low))
    outside = np.any((values < low - tol) | (values > high + tol), axis=1)
    if np.any(outside):
        q = int(np.flatnonzero(outside)[0])
        raise InputError(
            f"derived values {values[q].tolist()} at Δ = {deltas[q].tolist()} fall outside "
            f"their bounds [{low.tolist()}, {high.tolist()}]: the bounds must contain the "
            "range of the derived parameters over the box"
        )
    axes = [(lo, hi) if levels is None else np.linspace(lo, hi, levels)
            for lo, hi in zip(low, high, strict=True)]
    n_rows = deltas.shape[0] * power(len(axes[0]) if axes else 1, low.size)
    check_size(f"{low.size} derived scalars treated as independent: {n_rows:.3g} points",
               nbytes=8 * (1 + unc.p + low.size) * n_rows)
    combos = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))
    base = exact[:, : 1 + unc.p]
    rows = np.concatenate(
        [np.repeat(base, combos.shape[0], axis=0), np.tile(combos, (base.shape[0], 1))], axis=1
    )
    return rows, st.OVER_BOUND


def _param_name(param: cp.Parameter) -> str:
    return param.name()


def _check_parameter(param: cp.Parameter, dist: Distribution) -> None:
    """Refuse parameters whose CVXPY attributes the distribution's support would violate."""
    name = _param_name(param)
    for attr, value in param.attributes.items():
        if value is None or value is False:
            continue
        if attr not in _SIGN_ATTRIBUTES:
            raise InputError(
                f"uncertain parameter {name!r} has attribute {attr}={value!r}; an uncertain "
                "parameter must be a plain cvxpy.Parameter (its entries are sampled "
                "independently), optionally nonneg/nonpos/pos/neg")
        lo, hi = _SIGN_ATTRIBUTES[attr]
        if np.any(dist.low < lo) or np.any(dist.high > hi) or (
                attr in ("pos", "neg") and np.any((dist.low == 0) | (dist.high == 0))):
            raise InputError(
                f"uncertain parameter {name!r} is declared {attr}=True but its distribution's "
                f"support [{dist.low.tolist()}, {dist.high.tolist()}] leaves that range")


class UncertaintySet:
    """All uncertain parameters of a problem, flattened into one vector Δ.

    Parameters
    ----------
    mapping : mapping of cvxpy.Parameter to Distribution or Derived
        Base parameters carry a `Distribution`; derived ones a
        `Derived`.  Δ stacks the base parameters' entries (C order) in
        the mapping's order; φ(Δ) = (1, Δ, derived entries).
    """

    def __init__(self, mapping: Mapping | None = None) -> None:
        mapping = as_mapping("uncertainty", mapping,
                             "{cvxpy.Parameter: Distribution or Derived}")
        self.base: list[cp.Parameter] = []
        self.derived: list[cp.Parameter] = []
        self._dist: dict[cp.Parameter, Distribution] = {}
        self._derived: dict[cp.Parameter, Derived] = {}
        for param, spec in mapping.items():
            if not isinstance(param, cp.Parameter):
                raise InputError(
                    f"uncertainty keys must be cvxpy Parameters; got {type(param).__name__}"
                )
            if isinstance(spec, Distribution):
                self.base.append(param)
                self._dist[param] = spec.bind(param.shape, _param_name(param))
                _check_parameter(param, self._dist[param])
            elif isinstance(spec, Derived):
                self.derived.append(param)
                self._derived[param] = spec
            else:
                raise InputError(
                    f"uncertainty[{_param_name(param)!r}] must be a Distribution or Derived; "
                    f"got {describe(spec)}"
                )
        for param, spec in self._derived.items():
            for base in spec.of:
                if base not in self._dist:
                    raise InputError(
                        f"Derived parameter {_param_name(param)!r} depends on "
                        f"{_param_name(base)!r}, which has no distribution"
                    )
        self._offsets = np.cumsum([0] + [p.size for p in self.base])
        self._derived_offsets = np.cumsum([0] + [p.size for p in self.derived])
        if self.derived:  # a Derived function undefined on the box fails here, not later
            self.values(np.stack([self.nominal(), self.low, self.high]))

    @property
    def parameters(self) -> list[cp.Parameter]:
        """Base then derived parameters, in φ order."""
        return self.base + self.derived

    @property
    def p(self) -> int:
        """Length of Δ (number of uncertain base scalars)."""
        return int(self._offsets[-1])

    @property
    def n_phi(self) -> int:
        """Length of φ(Δ): 1 + p + number of derived scalars."""
        return 1 + self.p + int(self._derived_offsets[-1])

    def distribution(self, param: cp.Parameter) -> Distribution:
        """The distribution of base parameter ``param``."""
        if param not in self._dist:
            raise InputError(f"{describe(param)} is not an uncertain base parameter of this set")
        return self._dist[param]

    def derived_of(self, param: cp.Parameter) -> tuple[cp.Parameter, ...]:
        """The base parameters a derived parameter is computed from."""
        if param not in self._derived:
            raise InputError(f"{describe(param)} is not a derived parameter of this set")
        return self._derived[param].of

    @property
    def low(self) -> np.ndarray:
        """Lower corner of the box, shape (p,)."""
        return self._stack(lambda d: d.low)

    @property
    def high(self) -> np.ndarray:
        """Upper corner of the box, shape (p,)."""
        return self._stack(lambda d: d.high)

    def nominal(self) -> np.ndarray:
        """Nominal Δ, shape (p,)."""
        return self._stack(lambda d: d.nominal)

    def _stack(self, get) -> np.ndarray:
        if not self.base:
            return np.zeros(0)
        return np.concatenate([np.ravel(get(self._dist[p])) for p in self.base])

    def entry_name(self, j: int) -> str:
        """Name of entry ``j`` of Δ: ``'d'`` for a scalar parameter, ``'a[1, 0]'`` otherwise."""
        i = int(np.searchsorted(self._offsets, j, side="right")) - 1
        param = self.base[i]
        if not param.shape:
            return _param_name(param)
        index = np.unravel_index(j - self._offsets[i], param.shape)
        return f"{_param_name(param)}[{', '.join(str(int(k)) for k in index)}]"

    def sample_bytes(self, n: int) -> int:
        """Predicted memory [bytes] of `sample` and of φ for ``n`` samples."""
        return 8 * n * (2 * self.p + self.n_phi) + 48 * n

    def sample(self, n: int, rng=None) -> np.ndarray:
        """Draw ``n`` samples of Δ, shape (n, p).

        Parameters
        ----------
        n : int
            Number of samples (at most ``robustlmi.limits.MAX_SAMPLE_SIZE``, and
            their arrays must fit in ``robustlmi.limits.MAX_MEMORY_BYTES``).
        rng : numpy.random.Generator, int or None
            Random source.

        Raises
        ------
        TooLargeError
            If the samples would not fit.
        """
        n = positive_int("n", n)
        self.check_sample_size("sample", n, name="n")
        gen, _ = as_generator(rng)
        if not self.base:
            return np.zeros((n, 0))
        cols = [self._dist[p].sample(n, gen).reshape(n, -1) for p in self.base]
        return np.concatenate(cols, axis=1)

    def check_sample_size(self, what: str, n: int, *, seconds: float = 0.0,
                          name: str = "n_samples") -> None:
        """Refuse ``n`` samples (and ``seconds`` of work on them) beyond the limits; ``name``
        is the caller's argument."""
        if n > limits.MAX_SAMPLE_SIZE:
            raise TooLargeError(
                f"{what}: {name} = {n:.3g} samples exceed robustlmi.limits.MAX_SAMPLE_SIZE = "
                f"{limits.MAX_SAMPLE_SIZE:.3g}; refused before starting")
        check_size(f"{what}: {n:,} samples of Δ ∈ R^{self.p}",
                   nbytes=self.sample_bytes(n), seconds=seconds)

    def vertices(self) -> np.ndarray:
        """All 2^p vertices of the box, shape (2^p, p); the last entry varies fastest."""
        p = self.p
        check_size(f"vertices: 2^{p} vertices of the box", nbytes=24 * p * power(2, p))
        if p > 63:  # only reachable with raised limits; 2^64 rows cannot be indexed
            raise TooLargeError(f"vertices: 2^{p} vertices cannot be enumerated")
        index = np.arange(2**p, dtype=">u8").view(np.uint8).reshape(-1, 8)
        bits = np.unpackbits(index, axis=1)[:, 64 - p :].astype(bool)  # most significant first
        return np.where(bits, self.high, self.low)

    def grid(self, k: int) -> np.ndarray:
        """Tensor grid with ``k`` equally spaced points per entry, shape (k^p, p).

        The last entry varies fastest; ``k = 1`` gives the nominal Δ.
        """
        k = positive_int("k", k)
        p = self.p
        check_size(f"grid(k={k}): {k}^{p} points", nbytes=16 * p * power(k, p))
        if k == 1 or p == 0:
            return self.nominal().reshape(1, -1)
        axes = [np.linspace(a, b, k) for a, b in zip(self.low, self.high, strict=True)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, p)

    def check_deltas(self, deltas, name: str = "deltas", *, in_support: bool = False,
                     nonempty: bool = False) -> np.ndarray:
        """Return ``deltas`` as an (S, p) array, or raise naming ``name``.

        Parameters
        ----------
        deltas : array_like, shape (S, p) or (p,)
            Values of Δ (a vector is one Δ).
        name : str
            The argument's name, for messages.
        in_support : bool
            Also require every Δ to lie in the box of the distributions (as samples
            of them do).
        nonempty : bool
            Also require S ≥ 1.
        """
        if (isinstance(deltas, np.ndarray) and deltas.dtype == np.float64 and deltas.ndim == 2
                and deltas.shape[1] == self.p):
            arr = deltas  # fast path for the solvers' inner loops
            if not np.isfinite(arr).all():
                raise InputError(f"{name} must be finite; got NaN or inf entries")
        else:
            arr = as_real_array(name, deltas)
            if arr.ndim <= 1 and arr.size == self.p:  # one Δ given as a vector
                arr = arr.reshape(1, self.p)
            if arr.ndim != 2 or arr.shape[1] != self.p:
                raise InputError(f"{name} must have shape (S, {self.p}); got {arr.shape}")
        if nonempty and arr.shape[0] == 0:
            raise InputError(f"{name} must contain at least one row; got 0")
        if in_support:
            self._check_support(arr, name)
        return arr

    def _check_support(self, arr: np.ndarray, name: str) -> None:
        low, high = self.low, self.high
        tol = _SUPPORT_RTOL * (high - low)
        bad = (arr < low - tol) | (arr > high + tol)
        if np.any(bad):
            s, j = (int(i) for i in np.argwhere(bad)[0])
            raise InputError(
                f"{name} must lie in the support of the distributions; {name}[{s}, {j}] = "
                f"{arr[s, j]:.6g} is outside [{low[j]:.6g}, {high[j]:.6g}] of "
                f"{self.entry_name(j)!r} ({int(bad.any(axis=1).sum())} of {arr.shape[0]} rows "
                "are outside)")

    def values(self, deltas) -> dict[cp.Parameter, np.ndarray]:
        """Values of every parameter (base and derived) for a batch Δ of shape (S, p)."""
        deltas = self.check_deltas(deltas)
        S = deltas.shape[0]
        out = {}
        for i, p in enumerate(self.base):
            block = deltas[:, self._offsets[i] : self._offsets[i + 1]]
            out[p] = block.reshape(S, *p.shape)
        for p in self.derived:
            out[p] = self._derived_value(p, [out[b] for b in self._derived[p].of], S)
        return out

    def _derived_value(self, p: cp.Parameter, args: list[np.ndarray], S: int) -> np.ndarray:
        name = _param_name(p)
        try:  # NumPy's floating warnings are replaced by the finiteness check below
            with np.errstate(all="ignore"):
                value = np.asarray(self._derived[p].fn(*args), dtype=float)
        except (ArithmeticError, TypeError, ValueError) as exc:
            raise InputError(
                f"the Derived function of {name!r} failed ({type(exc).__name__}: {exc}); it "
                f"must return a real array of shape {(S, *p.shape)}") from exc
        if value.shape != (S, *p.shape):
            raise InputError(
                f"Derived function of {name!r} must return shape "
                f"{(S, *p.shape)} for {S} samples; got {value.shape}"
            )
        if not np.isfinite(value).all():
            s = int(np.flatnonzero(~np.isfinite(value.reshape(S, -1)).all(axis=1))[0])
            at = ", ".join(f"{_param_name(b)}={a[s].tolist()}"
                           for b, a in zip(self._derived[p].of, args, strict=True))
            raise InputError(
                f"the Derived function of {name!r} returned NaN or inf at {at}; it must be "
                "finite on the whole uncertainty box")
        return value

    def phi(self, deltas) -> np.ndarray:
        """φ(Δ) = (1, Δ, derived(Δ)) for a batch, shape (S, n_phi)."""
        deltas = self.check_deltas(deltas)
        S = deltas.shape[0]
        if not self.derived:
            return np.concatenate([np.ones((S, 1)), deltas], axis=1)
        vals = self.values(deltas)
        cols = [np.ones((S, 1)), deltas] + [vals[p].reshape(S, -1) for p in self.derived]
        return np.concatenate(cols, axis=1)

    def with_distributions(self, mapping: Mapping) -> UncertaintySet:
        """A copy with some base parameters' distributions replaced (same parameters)."""
        mapping = as_mapping("distributions", mapping, "{cvxpy.Parameter: Distribution}")
        new = {p: self._dist[p] for p in self.base}
        for param, dist in mapping.items():
            if param not in self._dist:
                raise InputError(
                    f"distributions: {describe(param)} is not "
                    "an uncertain base parameter of this problem"
                )
            if not isinstance(dist, Distribution):
                raise InputError(
                    f"distributions: expected a Distribution; got {type(dist).__name__}"
                )
            new[param] = dist
        new.update(self._derived)
        return UncertaintySet(new)

    def describe(self) -> dict:
        """A JSON-friendly description of the distributions."""
        return {_param_name(p): repr(self._dist[p]) for p in self.base}
