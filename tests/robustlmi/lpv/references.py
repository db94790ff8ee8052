"""Independent H∞ references for the synthesis tests (no LMI, no robustlmi solver).

* `riccati_gamma` — bisection on the two-Riccati test of Doyle, Glover, Khargonekar &
  Francis (1989) in the form of Zhou, Doyle & Glover (1996, ch. 17) for regular plants with
  D11 = 0 and D22 = 0 (cross terms C1ᵀD12, B1D21ᵀ allowed): a γ-suboptimal controller exists
  iff the stabilising solutions X∞, Y∞ ≥ 0 exist and ρ(X∞Y∞) < γ². Riccati solutions come
  from the ordered Schur form of the Hamiltonian (SciPy), not from SLICOT.
* `regularised` — the plant with D12, D21 augmented by ε·I (new controlled outputs
  ε x and ε u, new disturbances ε w in x and y): regular, with an infimum γ(ε) ≥ γ(0) that
  tends to the singular plant's as ε → 0.
* `slicot_achieved` — the closed-loop norm that python-control's ``hinfsyn`` (SLICOT
  SB10AD) controller for the ε-regularised plant achieves on the *original* plant (an
  upper bound on the original infimum; SB10AD's own γ is not always the norm its controller
  achieves, so it is not used).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from robustlmi.lpv import GeneralizedPlant, closed_loop, hinf_norm


def regularised(p: GeneralizedPlant, eps: float) -> GeneralizedPlant:
    """``p`` with e extended by (ε u, ε x) and d by (w_y, w_x): D12, D21 of full rank."""
    nx, nd, nu, ne, ny = p.n_x, p.n_d, p.n_u, p.n_e, p.n_y
    B1 = np.hstack([p.B1, np.zeros((nx, ny)), eps * np.eye(nx)])
    D21 = np.hstack([p.D21, eps * np.eye(ny), np.zeros((ny, nx))])
    D11 = np.zeros((ne + nu + nx, nd + ny + nx))
    D11[:ne, :nd] = p.D11
    C1 = np.vstack([p.C1, np.zeros((nu, nx)), eps * np.eye(nx)])
    D12 = np.vstack([p.D12, eps * np.eye(nu), np.zeros((nx, nu))])
    return GeneralizedPlant(p.A, B1, p.B2, C1, p.C2, D11, D12, D21, p.D22)


def _stable_riccati(H: np.ndarray):
    n = H.shape[0] // 2
    try:
        _, U, k = sla.schur(H, sort="lhp")
    except np.linalg.LinAlgError:
        return None
    if k != n:
        return None
    U11, U21 = U[:n, :n], U[n:, :n]
    if np.linalg.cond(U11) > 1e12:
        return None
    X = np.linalg.solve(U11.T, U21.T).T
    return 0.5 * (X + X.T)


def suboptimal(p: GeneralizedPlant, g: float) -> bool:
    """True if a controller with closed-loop norm < g exists (regular, D11 = 0, D22 = 0)."""
    A, B1, B2, C1, C2, D12, D21 = p.A, p.B1, p.B2, p.C1, p.C2, p.D12, p.D21
    R1, R2 = D12.T @ D12, D21 @ D21.T
    Ax = A - B2 @ np.linalg.solve(R1, D12.T @ C1)
    Qx = C1.T @ (np.eye(C1.shape[0]) - D12 @ np.linalg.solve(R1, D12.T)) @ C1
    Hx = np.block([[Ax, B1 @ B1.T / g**2 - B2 @ np.linalg.solve(R1, B2.T)], [-Qx, -Ax.T]])
    Ay = A - B1 @ D21.T @ np.linalg.solve(R2, C2)
    Qy = B1 @ (np.eye(B1.shape[1]) - D21.T @ np.linalg.solve(R2, D21)) @ B1.T
    Hy = np.block([[Ay.T, C1.T @ C1 / g**2 - C2.T @ np.linalg.solve(R2, C2)], [-Qy, -Ay]])
    X, Y = _stable_riccati(Hx), _stable_riccati(Hy)
    if X is None or Y is None:
        return False
    for Z in (X, Y):
        if np.linalg.eigvalsh(Z)[0] < -1e-9 * max(1.0, np.abs(Z).max()):
            return False
    return bool(np.max(np.abs(np.linalg.eigvals(X @ Y))) < g**2)


def riccati_gamma(p: GeneralizedPlant, *, lo: float = 1e-8, hi: float = 1e6, rtol=1e-8):
    """Optimal γ of a regular plant (D11 = 0, D22 = 0) by bisection on `suboptimal`."""
    if np.any(p.D11) or np.any(p.D22):
        raise ValueError("riccati_gamma needs D11 = 0 and D22 = 0")
    while not suboptimal(p, hi):
        hi *= 10.0
        if hi > 1e12:
            return np.inf
    while hi / lo > 1 + rtol:
        mid = np.sqrt(lo * hi)
        if suboptimal(p, mid):
            hi = mid
        else:
            lo = mid
    return hi


def slicot_achieved(p: GeneralizedPlant, eps: float | None = None) -> tuple[float, float]:
    """(SB10AD's γ, the norm its controller achieves on ``p``) for ``p`` or its ε-regularisation."""
    import control

    design = p if eps is None else regularised(p, eps)
    K, _, gam, _ = control.hinfsyn(design.to_statespace(), design.n_y, design.n_u)
    return float(gam), hinf_norm(closed_loop(p, K))
