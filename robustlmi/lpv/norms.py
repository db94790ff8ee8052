"""An independent H-infinity norm for checking synthesis results.

The norm is computed with the two-step algorithm of Bruinsma & Steinbuch (1990):
a lower bound from the frequency response at a few frequencies, then repeated
Hamiltonian eigenvalue tests whose imaginary-axis eigenvalues bracket the
frequencies where the largest singular value exceeds the current bound.

Why not ``control.norm(sys, "inf")`` (SLICOT AB13DD)? On the stiff closed loops
that near-optimal H∞ controllers produce (controller poles at 1e6-1e10 rad/s) it
has been seen to return values 20 % off; and ``control.hinfsyn``'s returned γ is
not always the norm its controller achieves. The algorithm here accepts false
imaginary-axis candidates (it only ever raises the bound by evaluating the
frequency response), and a logarithmic sweep spanning the system's own time
scales guards against a missed peak.

The sweep is coarse (200 points by default, plus every pole's natural and damped
frequency): it only seeds the lower bound. The Hamiltonian test certifies the final
value, so a denser sweep gives the same norm (the tests compare 200 and 2,000 points
on stiff loops to 1e-9).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

from ..checks import as_matrix, positive_int, real_number
from ..errors import InputError
from .plant import is_statespace


def _sigma_max(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, w) -> np.ndarray:
    """Largest singular value of ``C (jωI - A)^{-1} B + D`` at each frequency in ``w``."""
    w = np.atleast_1d(np.asarray(w, dtype=float))
    n = A.shape[0]
    # One batched solve for all frequencies: (jω I - A) X = B.
    M = 1j * w[:, None, None] * np.eye(n)[None] - A[None]
    G = C[None] @ np.linalg.solve(M, np.broadcast_to(B, (w.size, *B.shape))) + D[None]
    return np.linalg.norm(G, ord=2, axis=(1, 2))


def _sigma_max_log(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray):
    """``u ↦ σ_max(G(j e^u))`` for one frequency at a time: the computation of
    `_sigma_max` (the same LAPACK solve and SVD) without its batch set-up, for the
    local searches that evaluate one point per call."""
    neg_a = (-A).astype(complex)
    diag = np.arange(A.shape[0])
    Bc = B.astype(complex)
    gesv, gesdd = sla.get_lapack_funcs(("gesv", "gesdd"), (neg_a,))

    def sigma(u: float) -> float:
        M = neg_a.copy()
        M[diag, diag] += 1j * np.exp(u)
        _, _, X, info = gesv(M, Bc)
        if info != 0:  # singular (ω on a pole): the batched path handles it
            return float(_sigma_max(A, B, C, D, np.exp(u))[0])
        return float(gesdd(C @ X + D, compute_uv=0)[1][0])

    return sigma


def _refine(A, B, C, D, w0: float, lo: float, hi: float, s0: float | None = None) -> float:
    """Local maximum of σ_max on [lo, hi] (rad/s) near ``w0``, searched in log ω; ``s0`` is
    σ_max(w0) when the caller has it already (the sweep)."""
    if s0 is None:
        s0 = float(_sigma_max(A, B, C, D, w0)[0])
    if hi <= lo or lo <= 0:
        return s0
    sigma = _sigma_max_log(A, B, C, D)
    res = minimize_scalar(lambda u: -sigma(u), bounds=(np.log(lo), np.log(hi)),
                          method="bounded", options={"xatol": 1e-12})
    return float(max(-res.fun, s0))


def _as_abcd(sys, B, C, D):
    if is_statespace(sys):
        if B is not None or C is not None or D is not None:
            raise InputError("give a control.StateSpace alone, or the four matrices A, B, C, D")
        if getattr(sys, "dt", 0) not in (0, None):
            raise InputError(f"sys must be continuous-time (dt = 0); got dt = {sys.dt!r}")
        n, m, p = sys.nstates, sys.ninputs, sys.noutputs
        return (
            np.asarray(sys.A, dtype=float).reshape(n, n),
            np.asarray(sys.B, dtype=float).reshape(n, m),
            np.asarray(sys.C, dtype=float).reshape(p, n),
            np.asarray(sys.D, dtype=float).reshape(p, m),
        )
    if B is None or C is None or D is None:
        raise InputError(
            "hinf_norm takes a control.StateSpace or the four matrices A, B, C, D; got "
            f"{type(sys).__name__} and {sum(x is None for x in (B, C, D))} missing matrices"
        )
    return sys, B, C, D


def hinf_norm(
    sys, B=None, C=None, D=None, *, rtol: float = 1e-9, max_iter: int = 50, n_grid: int = 200
) -> float:
    """H∞ norm of a continuous-time system: ``hinf_norm(sys)`` or ``hinf_norm(A, B, C, D)``.

    A logarithmic frequency sweep spanning the system's time scales (including
    every pole's natural and damped frequency) is refined around its largest
    local maxima; the bound is then tested with the Hamiltonian of Bruinsma &
    Steinbuch, whose imaginary-axis eigenvalues (taken generously) give further
    frequencies to evaluate, until no frequency raises the bound.

    Parameters
    ----------
    sys : control.StateSpace or array_like
        The system, or its A matrix (then B, C, D follow).
    B, C, D : array_like, optional
        The other state-space matrices (time in seconds, frequencies in rad/s).
    rtol : float
        Relative tolerance of the Hamiltonian test level ``(1 + 2 rtol)·bound``.
    max_iter : int
        Maximum number of Hamiltonian tests.
    n_grid : int
        Points of the logarithmic sweep (it seeds the bound; the Hamiltonian test
        certifies it).

    Returns
    -------
    float
        ``sup_ω σ_max(G(jω))``; ``inf`` when ``A`` has an eigenvalue with
        non-negative real part (the system is not stable).
    """
    A, B, C, D = _as_abcd(sys, B, C, D)
    n_grid = positive_int("n_grid", n_grid)
    max_iter = positive_int("max_iter", max_iter)
    rtol = real_number("rtol", rtol, "a number in [0, 0.1]")
    if not 0.0 <= rtol <= 0.1:
        raise InputError(f"rtol must be a number in [0, 0.1]; got {rtol!r}")
    A = as_matrix("A", A, (None, None))
    n = A.shape[0]
    if A.shape != (n, n):
        raise InputError(f"A must be a square matrix; got shape {A.shape}")
    B = as_matrix("B", B, (n, None))
    C = as_matrix("C", C, (None, n))
    D = as_matrix("D", D, (C.shape[0], B.shape[1]))
    sd = float(np.linalg.norm(D, 2)) if D.size else 0.0
    if n == 0:
        return sd
    ev = np.linalg.eigvals(A)
    if np.max(ev.real) >= 0:
        return float("inf")
    if B.shape[1] == 0 or C.shape[0] == 0:
        return 0.0
    # A diagonal similarity keeps the norm and makes the solves better conditioned.
    A, T = sla.matrix_balance(A, permute=False)
    t = np.diag(T)
    B = B / t[:, None]
    C = C * t[None, :]
    mags = np.abs(ev)
    lo, hi = max(mags.min(), 1e-12) / 1e3, mags.max() * 1e3
    w = np.unique(np.concatenate([np.abs(ev.imag), mags, np.geomspace(lo, hi, n_grid)]))
    w = w[w > 0]
    s = _sigma_max(A, B, C, D, w)
    lower = max(sd, float(_sigma_max(A, B, C, D, 0.0)[0]), float(s.max()))
    # Refine the largest local maxima of the sweep between their neighbours.
    peaks = [
        i for i in range(w.size) if s[i] >= s[max(i - 1, 0)] and s[i] >= s[min(i + 1, w.size - 1)]
    ]
    for i in sorted(peaks, key=lambda i: -s[i])[:8]:
        lower = max(lower, _refine(A, B, C, D, w[i], w[max(i - 1, 0)],
                                   w[min(i + 1, w.size - 1)], float(s[i])))
    if lower == 0.0:
        return 0.0
    nd, ne = B.shape[1], C.shape[0]
    for _ in range(max_iter):
        g = (1.0 + 2.0 * rtol) * lower
        Rinv = np.linalg.inv(g * g * np.eye(nd) - D.T @ D)
        Ah = A + B @ Rinv @ D.T @ C
        H = np.block(
            [
                [Ah, B @ Rinv @ B.T],
                [-C.T @ (np.eye(ne) + D @ Rinv @ D.T) @ C, -Ah.T],
            ]
        )
        lam = np.linalg.eigvals(H)
        # Generous test for "on the imaginary axis": rounding moves eigenvalues of
        # a stiff H far, and a false candidate costs only an evaluation.
        cand = np.unique(np.abs(lam[np.abs(lam.real) <= 1e-3 * np.abs(lam)].imag))
        cand = cand[cand > 0]
        if cand.size == 0:
            return float(g)
        new = lower
        for wc in cand:
            new = max(new, _refine(A, B, C, D, wc, wc / 1.5, wc * 1.5))
        if new <= lower * (1.0 + rtol):
            return float(g)
        lower = new
    return float((1.0 + 2.0 * rtol) * lower)
