"""The compiled affine data of LMIs (13)-(15), assembled from the plant matrices.

`robustlmi.RobustLMI.compile` reads a block's coefficients off CVXPY by evaluating it at
``(uncertain scalars + 1)·(n + 1)`` unit points, which costs minutes when an LPV plant has
tens of uncertain scalars.  The gridded H∞ LMIs know their structure, so the same data
follow in closed form.  For a symmetric variable X with svec entry (a, b) the unit matrix is
``E_ab = e_a e_bᵀ + e_b e_aᵀ`` (a < b) or ``e_a e_aᵀ`` (a = b), and at every grid point and
for every φ_k (φ = (1, Δ, derived terms)) the x-dependent part of (13) is

    N_Rᵀ [[E A_kᵀ + A_k E, E C1_kᵀ, 0], [C1_k E, 0, 0], [0, 0, 0]] N_R
        = N_xᵀ E U_k + U_kᵀ E N_x,      U_k = A_kᵀ N_x + C1_kᵀ N_e,

with ``N_x, N_e`` the state and error rows of N_R; (14) is the same with
``U_k = A_k N_x + B1_k N_d`` (N_S's state and disturbance rows).  For ``E = E_ab`` this is
``T_ab + T_ba`` with ``T_ab = n_a u_bᵀ + u_b n_aᵀ`` (n_a, u_b the rows a of N_x and b of U_k),
computed for all (k, a, b) at once.  A basis ``R(ρ_j) = Σ_i f_i(ρ_j) R_i`` scales the
coefficients of R_i by f_i(ρ_j); a rate vertex adds ``∓ c_i N_xᵀ E N_x`` to φ_0's.  The
Δ-dependent constant parts ``N_Rᵀ [[0, 0, B1_k], [0, −γIδ_k0, D11_k], [B1_kᵀ, D11_kᵀ,
−γIδ_k0]] N_R`` are dense products.  The block order, the variable packing (``slots``) and the
φ order are the RobustLMI's, so the result is the same `robustlmi.AffineLMI`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

_SYSTEM = ("A", "B1", "C1", "D11")


@dataclass(frozen=True)
class PointData:
    """What the LMIs at one grid point need.

    Attributes
    ----------
    matrices : dict
        The plant's nominal A, B1, C1, D11 (the coordinates of the LMIs).
    terms : sequence of (int, mapping)
        ``(column of φ, {matrix name: coefficient})`` for every Δ_k and non-affine term
        (several terms may share a column; they add).
    NR, NS : ndarray
        The padded null-space bases of (13) and (14).
    """

    matrices: Mapping[str, np.ndarray]
    terms: Sequence[tuple[int, Mapping[str, np.ndarray]]]
    NR: np.ndarray
    NS: np.ndarray


def stacked_matrices(point: PointData, n_phi: int) -> dict[str, np.ndarray]:
    """A, B1, C1, D11 of every φ_k at one point, each of shape (n_phi, rows, cols)."""
    out = {}
    for name in _SYSTEM:
        nominal = np.asarray(point.matrices[name], dtype=float)
        stack = np.zeros((n_phi, *nominal.shape))
        stack[0] = nominal
        for column, raw in point.terms:
            if name in raw:
                stack[column] += np.asarray(raw[name], dtype=float)
        out[name] = stack
    return out


def svec_units(N: np.ndarray, U: np.ndarray) -> np.ndarray:
    """``N_xᵀ E_ab U + Uᵀ E_ab N_x`` for every svec entry (a ≤ b, row by row).

    Parameters
    ----------
    N : ndarray, shape (n_x, k)
        The state rows of the null-space basis.
    U : ndarray, shape (n_phi, n_x, k)
        One U_k per φ_k.

    Returns
    -------
    ndarray, shape (n_phi, n_x (n_x + 1) / 2, k, k)
    """
    T = np.einsum("ap,sbq->sabpq", N, U)
    T = T + np.swapaxes(T, -1, -2)
    a, b = np.triu_indices(N.shape[0])
    out = T[:, a, b] + T[:, b, a]
    diagonal = a == b
    out[:, diagonal] = T[:, a[diagonal], a[diagonal]]
    return out


def _constant_part(st: dict, N: np.ndarray, gamma: float, lmi: str) -> np.ndarray:
    """``Nᵀ C_k N`` for the x-free part C_k of (13) or (14), shape (n_phi, k, k)."""
    B1, D11 = st["B1"], st["D11"]
    n_phi, nx, nd = B1.shape
    ne = D11.shape[1]
    size = nx + ne + nd
    C = np.zeros((n_phi, size, size))
    if lmi == "13":  # rows (x, e, d)
        e, d = slice(nx, nx + ne), slice(nx + ne, size)
        C[:, :nx, d] = B1
        C[:, e, d] = D11
    else:  # (14): rows (x, d, e)
        d, e = slice(nx, nx + nd), slice(nx + nd, size)
        C[:, :nx, e] = np.swapaxes(st["C1"], -1, -2)
        C[:, d, e] = np.swapaxes(D11, -1, -2)
    C = C + np.swapaxes(C, -1, -2)
    C[0, nx:, nx:] -= gamma * np.eye(ne + nd)
    return np.einsum("ip,sij,jq->spq", N, C, N)


def _u_matrices(st: dict, N: np.ndarray, lmi: str) -> np.ndarray:
    """U_k of the module docstring for (13) or (14), shape (n_phi, n_x, k)."""
    nx = st["A"].shape[1]
    Nx = N[:nx]
    if lmi == "13":
        ne = st["C1"].shape[1]
        return (np.einsum("sba,bq->saq", st["A"], Nx)
                + np.einsum("sba,bq->saq", st["C1"], N[nx:nx + ne]))
    nd = st["B1"].shape[2]
    return (np.einsum("sab,bq->saq", st["A"], Nx)
            + np.einsum("sab,bq->saq", st["B1"], N[nx:nx + nd]))


def lmi_blocks(point: PointData, gamma: float, weights: np.ndarray, rates: np.ndarray,
               slots: Sequence[tuple[int, int] | None], n: int, n_phi: int, lmi: str) -> list:
    """The coefficients of (13) or (14) at one grid point, one array per rate vertex.

    Parameters
    ----------
    point : PointData
    gamma : float
        The performance level.
    weights : ndarray, shape (K,)
        ``f_i(ρ_j)`` of the basis at this point.
    rates : ndarray, shape (V, K)
        ``c_i`` of every distinct rate vertex (``basis.rate_coefficients(j)``).
    slots : sequence of (start, stop) or None
        Where R_i (for (13)) or S_i (for (14)) sits in x; None for a variable the problem
        does not use.
    n : int
        Length of x.
    n_phi : int
        Length of φ.
    lmi : {"13", "14"}

    Returns
    -------
    list of ndarray, each of shape (n_phi, n + 1, k, k)
    """
    st = stacked_matrices(point, n_phi)
    N = point.NR if lmi == "13" else point.NS
    nx = st["A"].shape[1]
    k = N.shape[1]
    units = svec_units(N[:nx], _u_matrices(st, N, lmi))
    base = np.zeros((n_phi, n + 1, k, k))
    base[:, 0] = _constant_part(st, N, gamma, lmi)
    for w, slot in zip(weights, slots, strict=True):
        if slot is not None and w != 0.0:
            base[:, 1 + slot[0]:1 + slot[1]] += w * units
    if not np.any(rates):
        return [base] * len(rates)
    sign = -1.0 if lmi == "13" else 1.0
    corner = svec_units(N[:nx], 0.5 * N[None, :nx])[0]  # N_xᵀ E_ab N_x
    out = []
    for c in rates:
        block = base.copy()
        for ci, slot in zip(c, slots, strict=True):
            if slot is not None and ci != 0.0:
                block[0, 1 + slot[0]:1 + slot[1]] += sign * ci * corner
        out.append(block)
    return out


def coupling_block(weights_r: np.ndarray, slots_r, slots_s, nx: int, n: int,
                   n_phi: int) -> np.ndarray:
    """The coefficients of (15), −[[R(ρ_j), I], [I, S(ρ_j)]] ≺ 0, shape (n_phi, n + 1, 2n_x, 2n_x).

    ``weights_r`` are the basis values f_i(ρ_j) (the same for R and S); ``slots_r``,
    ``slots_s`` as in `lmi_blocks`.
    """
    out = np.zeros((n_phi, n + 1, 2 * nx, 2 * nx))
    out[0, 0, :nx, nx:] = out[0, 0, nx:, :nx] = -np.eye(nx)
    a, b = np.triu_indices(nx)
    e = np.arange(a.size)
    unit = np.zeros((a.size, nx, nx))
    unit[e, a, b] = 1.0
    unit[e, b, a] = 1.0
    for w, sr, ss in zip(weights_r, slots_r, slots_s, strict=True):
        if w == 0.0:
            continue
        if sr is not None:
            out[0, 1 + sr[0]:1 + sr[1], :nx, :nx] -= w * unit
        if ss is not None:
            out[0, 1 + ss[0]:1 + ss[1], nx:, nx:] -= w * unit
    return out
