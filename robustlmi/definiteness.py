"""Exact sign test F ≺ 0 for many samples of a block, by scaled Cholesky (numba, cached).

For a block F(Δ) = Σ_j φ_j(Δ) H_j, let A = −F, D = diag(A) and H = D^(-1/2) A D^(-1/2) (the
unit-diagonal scaling; A ≻ 0 ⇔ H ≻ 0 by Sylvester's law of inertia).  With u the unit
round-off, γ_k = ku/(1 − ku) and β = m·γ_{m+1}/(1 − m·γ_{m+1}):

* if a Cholesky factorisation of A − c·D completes (c = 4(β + u)), then A ≻ 0: the computed
  factor is exact for a perturbation of scaled norm ≤ β (Higham, *Accuracy and Stability of
  Numerical Algorithms*, Thm 10.3 with ‖|R̃ᵀ||R̃|‖₂ ≤ ‖R̃‖_F²), so λ_min(H) ≥ c − β > 0;
* if a Cholesky factorisation of A + c·D fails, then A is not positive definite: Cholesky
  succeeds whenever the scaled matrix has λ_min > β (Demmel 1989; Higham Thm 10.7), so
  λ_min(H) ≤ β(1 + c) − c < 0;
* a diagonal entry A_pp ≤ 0 already shows A ⊁ 0.

Only samples with |λ_min(H)| ≲ c (about 1e-13 for 30 × 30 blocks) are left undecided; the
caller settles them with the eigenvalues of H.  The test is exact where plain ``eigvalsh`` of F
is not: its error is of order m·u·‖F‖₂, which for badly scaled blocks (‖F‖ = 1e9 with
eigenvalues near 1e-8, as in the F-16's closed-loop LMI (20)) exceeds the eigenvalues whose
sign is asked for, while the scaled test resolves them.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_U = 2.0**-53

UNDECIDED = 2
"""Code of a sample that the two Cholesky tests left to the eigenvalues of H."""


def shift_for(m: int) -> float:
    """The relative diagonal shift c of the two Cholesky tests for an m × m block."""
    g = (m + 1) * _U / (1 - (m + 1) * _U)
    beta = m * g / (1 - m * g)
    return 4.0 * (beta + _U)


@numba.njit(cache=True)
def _cholesky_completes(A, m, d, shift, L):
    """Whether Cholesky of A + shift·diag(d) completes (A: m × m, row-major, lower used)."""
    for j in range(m):
        s = A[j * m + j] + shift * d[j]
        for c in range(j):
            s -= L[j * m + c] * L[j * m + c]
        if not s > 0.0:
            return False
        s = math.sqrt(s)
        L[j * m + j] = s
        for i in range(j + 1, m):
            t = A[i * m + j]
            for c in range(j):
                t -= L[i * m + c] * L[j * m + c]
            L[i * m + j] = t / s
    return True


@numba.njit(cache=True)
def classify(phis, H, m, shift, active, code):
    """Sign of F_s = Σ_j phis[s, j]·H[j] for every sample s with ``active[s]``.

    ``H`` has shape (n_phi, m*m).  Writes ``code[s]``: 1 if F_s ≺ 0, 0 if not,
    `UNDECIDED` if the Cholesky tests cannot tell (module docstring).
    """
    A = np.empty(m * m)
    L = np.empty(m * m)
    d = np.empty(m)
    nphi = phis.shape[1]
    for s in range(phis.shape[0]):
        if not active[s]:
            continue
        for e in range(m * m):
            v = 0.0
            for j in range(nphi):
                v += phis[s, j] * H[j, e]
            A[e] = -v
        positive = True
        for p in range(m):
            d[p] = A[p * m + p]
            if not d[p] > 0.0:
                positive = False
        if not positive:
            code[s] = 0
        elif _cholesky_completes(A, m, d, -shift, L):
            code[s] = 1
        elif not _cholesky_completes(A, m, d, shift, L):
            code[s] = 0
        else:
            code[s] = UNDECIDED


def negative_definite(phis: np.ndarray, H: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Whether F_s = Σ_j φ_sj H_j ≺ 0 for each active sample (inactive ones: False).

    Parameters
    ----------
    phis : ndarray, shape (S, n_phi)
        φ(Δ_s) for every sample.
    H : ndarray, shape (n_phi, m, m)
        The block's φ-coefficients (symmetric).
    active : ndarray of bool, shape (S,)
        Which samples to test.
    """
    n_phi, m, _ = H.shape
    code = np.zeros(phis.shape[0], dtype=np.int8)
    classify(np.ascontiguousarray(phis, dtype=float), np.ascontiguousarray(
        H.reshape(n_phi, m * m), dtype=float), m, shift_for(m), active, code)
    undecided = np.flatnonzero(code == UNDECIDED)
    if undecided.size:
        F = np.tensordot(phis[undecided], H, axes=([1], [0]))  # (U, m, m)
        scale = 1.0 / np.sqrt(np.abs(np.diagonal(-F, axis1=1, axis2=2)))
        Hs = -F * scale[:, :, None] * scale[:, None, :]
        code[undecided] = np.linalg.eigvalsh(Hs)[:, 0] > 0
    return code == 1
