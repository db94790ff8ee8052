"""Argument checks shared by the public functions, and by clients such as `f16`.

Each helper raises `robustlmi.errors.InputError` (or its subclass
`TooLargeError`) with a message that names the
argument, says what was expected and shows what came.  The rules are the same
everywhere: a number is a real, finite int or float (not a bool, a string,
None or a complex); an integer is an ``int`` or NumPy integer (not a bool and
not a float such as ``3.0``); an array holds real, finite numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from . import limits
from .errors import InputError, TooLargeError


def describe(value: Any) -> str:
    """A short description of ``value`` for messages: its repr, or its type if long."""
    text = repr(value)
    return text if len(text) <= 60 else f"a {type(value).__name__}"


# ------------------------------------------------------------------------ numbers
def real_number(name: str, value: Any, expected: str = "a real number") -> float:
    """Return ``value`` as a finite float, refusing bools, strings, None and complex."""
    if isinstance(value, bool | np.bool_ | str | bytes) or value is None:
        raise InputError(f"{name} must be {expected}; got {describe(value)}")
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"{name} must be {expected}; got {describe(value)}")
    val = float(value) if not isinstance(value, int) or abs(value) < 2**1023 else math.inf
    if not math.isfinite(val):
        raise InputError(f"{name} must be {expected}; got {describe(value)}")
    return val


def as_bool(name: str, value: Any) -> bool:
    """Return ``value`` if it is a bool (``True``/``False``, NumPy's included), else raise.

    A truthy string or number is refused: ``progress="no"`` would otherwise mean True.
    """
    if not isinstance(value, bool | np.bool_):
        raise InputError(f"{name} must be True or False; got {describe(value)}")
    return bool(value)


def positive_float(name: str, value: Any) -> float:
    """Return ``value`` as a finite float > 0."""
    val = real_number(name, value, "a positive number")
    if val <= 0:
        raise InputError(f"{name} must be a positive number; got {describe(value)}")
    return val


def nonnegative_float(name: str, value: Any) -> float:
    """Return ``value`` as a finite float >= 0."""
    val = real_number(name, value, "a number >= 0")
    if val < 0:
        raise InputError(f"{name} must be a number >= 0; got {describe(value)}")
    return val


def open_unit_interval(name: str, value: Any) -> float:
    """Return ``value`` as a float in (0, 1)."""
    val = real_number(name, value, "a number in (0, 1)")
    if not 0.0 < val < 1.0:
        raise InputError(f"{name} must be a number in (0, 1); got {describe(value)}")
    return val


def integer(name: str, value: Any, *, minimum: int | None = None,
            expected: str = "an integer") -> int:
    """Return ``value`` as an int (a Python or NumPy integer, not a bool or a float)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InputError(f"{name} must be {expected}; got {describe(value)}")
    if minimum is not None and value < minimum:
        raise InputError(f"{name} must be {expected}; got {describe(value)}")
    return int(value)


def positive_int(name: str, value: Any) -> int:
    """Return ``value`` as an int >= 1."""
    return integer(name, value, minimum=1, expected="a positive integer")


def nonnegative_int(name: str, value: Any) -> int:
    """Return ``value`` as an int >= 0."""
    return integer(name, value, minimum=0, expected="an integer >= 0")


# ------------------------------------------------------------------------- arrays
def as_real_array(name: str, value: Any, *, ndim: int | None = None,
                  nonempty: bool = False) -> np.ndarray:
    """Return ``value`` as a finite float array, or raise naming ``name``.

    Strings, bools, complex numbers and objects NumPy cannot turn into numbers
    are refused (NumPy would turn ``"1.5"`` into 1.5 and ``True`` into 1.0).
    """
    if isinstance(value, str | bytes) or value is None:
        raise InputError(f"{name} must be a real array; got {describe(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nesting
        raise InputError(f"{name} must be a real array; got {describe(value)}") from exc
    if raw.dtype.kind in "bUSc" or (raw.dtype.kind == "O" and _has_bad_items(raw)):
        what = {"b": "booleans", "U": "strings", "S": "bytes", "c": "complex numbers"}.get(
            raw.dtype.kind, "non-numeric entries")
        raise InputError(f"{name} must be a real array; got {what}")
    try:
        arr = raw.astype(float, copy=False)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a real array; got {describe(value)}") from exc
    if ndim is not None and arr.ndim != ndim:
        raise InputError(f"{name} must be {ndim}-dimensional; got shape {arr.shape}")
    if nonempty and arr.size == 0:
        raise InputError(f"{name} must not be empty; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite; got NaN or inf entries")
    return arr


def _has_bad_items(raw: np.ndarray) -> bool:
    return any(isinstance(v, bool | np.bool_ | str | bytes | complex) or v is None
               for v in raw.flat)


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


# ----------------------------------------------------------------------- mappings
def as_mapping(name: str, value: Any, expected: str) -> dict:
    """Return ``value`` (a mapping, or None for an empty one) as a dict."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise InputError(f"{name} must be a mapping {expected}; got {type(value).__name__}")
    return dict(value)


def as_names(name: str, value: Any, count: int) -> list[str]:
    """Return ``value`` as a list of ``count`` strings."""
    if isinstance(value, str | bytes) or not isinstance(value, list | tuple):
        raise InputError(f"{name} must be a list of {count} strings; got {describe(value)}")
    if len(value) != count or not all(isinstance(v, str) for v in value):
        raise InputError(f"{name} must be a list of {count} strings; got {describe(value)}")
    return list(value)


# ------------------------------------------------------------------------- random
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
    raise InputError(
        f"rng must be a numpy Generator, a non-negative int or None; got {describe(rng)}")


# ----------------------------------------------------------------- size refusals
def format_bytes(nbytes: float) -> str:
    """``1.5e9`` -> ``'1.4 GiB'``."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= size:
            return f"{nbytes / size:.3g} {unit}"
    return f"{nbytes:.0f} bytes"


def format_seconds(seconds: float) -> str:
    """``7200`` -> ``'2 h'``."""
    for unit, size in (("years", 365.25 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= size:
            return f"{seconds / size:.3g} {unit}"
    return f"{seconds:.3g} s"


def power(base: float, exponent: float) -> float:
    """``base ** exponent`` as a float, capped at 1e300 instead of overflowing."""
    if base <= 0:
        return 0.0
    return math.exp(min(exponent * math.log(base), 690.0))


def check_size(what: str, *, nbytes: float = 0.0, seconds: float = 0.0) -> None:
    """Refuse work whose predicted memory or time exceeds `robustlmi.limits`.

    Parameters
    ----------
    what : str
        The work, with its size (``"solve_grid(k=2000): 21 blocks at 2000 points"``).
    nbytes, seconds : float
        Predicted memory [bytes] and time [s] (lower bounds).

    Raises
    ------
    TooLargeError
        Naming the prediction, the limit and how to raise it.
    """
    nbytes, seconds = min(nbytes, 1e300), min(seconds, 1e300)
    over = []
    if nbytes > limits.MAX_MEMORY_BYTES:
        over.append(f"at least {format_bytes(nbytes)} of memory (limit "
                    f"robustlmi.limits.MAX_MEMORY_BYTES = {format_bytes(limits.MAX_MEMORY_BYTES)})")
    if seconds > limits.MAX_SECONDS:
        over.append(f"at least {format_seconds(seconds)} (limit robustlmi.limits.MAX_SECONDS "
                    f"= {format_seconds(limits.MAX_SECONDS)})")
    if over:
        raise TooLargeError(
            f"{what}: refused before starting; it would need {' and '.join(over)}. "
            "Make the problem smaller, or raise the limit if the machine can take it.")
