"""Argument checks shared by the public functions (internal).

Each helper raises :class:`robustlmi.errors.InputError` with a message that names
the argument, says what was expected and shows what came.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import InputError


def as_real_array(name: str, value: Any, *, ndim: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite float array, or raise naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a real array; got {type(value).__name__}") from exc
    if ndim is not None and arr.ndim != ndim:
        raise InputError(f"{name} must be {ndim}-dimensional; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite; got NaN or inf entries")
    return arr


def as_matrix(name: str, value: Any, shape: tuple[int | None, int | None]) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array of ``shape`` (None = any size)."""
    arr = as_real_array(name, value)
    if arr.ndim == 1 and shape[1] == 1:
        arr = arr.reshape(-1, 1)
    if arr.ndim != 2:
        raise InputError(f"{name} must be a matrix; got an array of shape {arr.shape}")
    for got, want in zip(arr.shape, shape, strict=True):
        if want is not None and got != want:
            expected = tuple("any" if s is None else s for s in shape)
            raise InputError(f"{name} must have shape {expected}; got {arr.shape}")
    return arr


def positive_float(name: str, value: Any) -> float:
    """Return ``value`` as a float > 0."""
    try:
        val = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a positive number; got {value!r}") from exc
    if not np.isfinite(val) or val <= 0:
        raise InputError(f"{name} must be a positive number; got {value!r}")
    return val


def open_unit_interval(name: str, value: Any) -> float:
    """Return ``value`` as a float in (0, 1)."""
    try:
        val = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must lie in (0, 1); got {value!r}") from exc
    if not 0.0 < val < 1.0:
        raise InputError(f"{name} must lie in (0, 1); got {value!r}")
    return val


def positive_int(name: str, value: Any) -> int:
    """Return ``value`` as an int >= 1."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InputError(f"{name} must be a positive integer; got {value!r}")
    return int(value)


def as_generator(rng: np.random.Generator | int | None) -> tuple[np.random.Generator, Any]:
    """Return ``(generator, seed)`` for an ``rng`` argument.

    ``seed`` reproduces the stream: the int given (or drawn here from OS entropy
    when ``rng`` is None), or, for a Generator, a copy of its bit generator's
    state at the time of the call (``g.bit_generator.state = seed`` restores it;
    an entropy value alone would not, once the generator has been used or
    spawned).
    """
    if isinstance(rng, np.random.Generator):
        return rng, rng.bit_generator.state
    if rng is None:
        seed = int(np.random.SeedSequence().entropy)
        return np.random.default_rng(seed), seed
    if isinstance(rng, int | np.integer) and not isinstance(rng, bool) and rng >= 0:
        return np.random.default_rng(int(rng)), int(rng)
    raise InputError(f"rng must be a numpy Generator, a non-negative int or None; got {rng!r}")
