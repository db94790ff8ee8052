"""Symmetric matrix <-> vector maps.

``svec`` stacks the upper triangle of a symmetric matrix row by row with no
scaling of the off-diagonal entries, so ``svec(M)`` has ``m(m+1)/2`` entries and
``smat(svec(M)) == M``.  This is the packing of a symmetric decision matrix into
the vector x of eq. (1): a symmetric n_x-by-n_x matrix contributes
``n_x(n_x+1)/2`` entries, which gives the paper's n = n_x² + n_x for (R, S).
"""

from __future__ import annotations

import math

import numpy as np

from .checks import as_real_array
from .errors import InputError


def svec(M) -> np.ndarray:
    """Upper triangle of a symmetric matrix, row by row, no scaling.

    Parameters
    ----------
    M : array_like, shape (m, m)
        Symmetric matrix (checked to relative tolerance 1e-10).

    Returns
    -------
    numpy.ndarray, shape (m(m+1)/2,)
    """
    arr = as_real_array("M", M, ndim=2)
    m = arr.shape[0]
    if arr.shape != (m, m):
        raise InputError(f"M must be square; got shape {arr.shape}")
    scale = max(1.0, float(np.max(np.abs(arr)))) if arr.size else 1.0
    if not np.allclose(arr, arr.T, rtol=0.0, atol=1e-10 * scale):
        raise InputError("M must be symmetric; got a matrix with M != M.T")
    rows, cols = np.triu_indices(m)
    return arr[rows, cols].copy()


def smat(v) -> np.ndarray:
    """Inverse of `svec`: the symmetric matrix whose upper triangle is ``v``.

    Parameters
    ----------
    v : array_like, shape (m(m+1)/2,)

    Returns
    -------
    numpy.ndarray, shape (m, m)
    """
    arr = as_real_array("v", v, ndim=1)
    m = svec_dim(arr.size)
    out = np.zeros((m, m))
    rows, cols = np.triu_indices(m)
    out[rows, cols] = arr
    out[cols, rows] = arr
    return out


def svec_dim(length: int) -> int:
    """Return m such that ``length == m(m+1)/2``, or raise."""
    m = (math.isqrt(8 * length + 1) - 1) // 2
    if m * (m + 1) // 2 != length:
        raise InputError(f"v must have length m(m+1)/2 for some m; got length {length}")
    return m
