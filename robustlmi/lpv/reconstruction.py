"""Controller matrices at one grid point from a Lyapunov pair (R, S) satisfying (13)-(15).

Two constructions, both from ``M Nᵀ = I - R S`` (an SVD, `coupling_factors`):

* **The paper's formulas (16)-(18)** (`controller_matrices`), for regular plants
  (D12 of full column rank, D21 of full row rank) with D11 = 0:

      K = -(D12ᵀD12)⁻¹ (γ B2ᵀ R⁻¹ + D12ᵀ C1)
      L = -(γ S⁻¹ C2ᵀ + B1 D21ᵀ)(D21 D21ᵀ)⁻¹
      A_k = -N⁻¹ {Aᵀ + S(A + B2 K + L C2) R + S(B1 + L D21) B1ᵀ/γ + C1ᵀ(C1 + D12 K) R/γ} M⁻ᵀ
      B_k = N⁻¹ S L,   C_k = K R M⁻ᵀ,   D_k = 0.

* **The closed-loop LMI with P fixed**, for every plant (any D11, D12/D21 of any rank,
  D_k ≠ 0). With ``P = [[S, N], [Nᵀ, -Nᵀ R M⁻ᵀ]]``, (20) is affine in the controller
  matrices and feasible whenever (R, S) satisfies (13)-(15) strictly (Gahinet & Apkarian
  1994). It is stated after the congruence of Scherer, Gahinet & Chilali (1997), in which
  it reads ``Θ(R, S) + Γ G Λ + (Γ G Λ)ᵀ ≺ 0`` with ``G = [[Â, B̂], [Ĉ, D̂]]`` and no
  product with P (much better conditioned); the controller follows from G, M, N by
  explicit formulas (`controller_from_hats`). G comes either from two small SDPs
  (`controller_matrices_lmi`: the largest margin t*, then the smallest ‖G‖_F with
  margin t*/2) or from the explicit central solution of Iwasaki & Skelton (1994)
  (`controller_matrices_explicit`: no solver, larger gains).

Both design for D22 = 0; `loop_shift` gives the controller for the plant's own
D22 (the loop is unchanged). The Lyapunov matrix P of the closed loop is
`lyapunov_matrix`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..affine import AffineLMI, variable_slots
from ..checks import as_matrix, positive_float
from ..errors import InputError, SolverError
from ..uncertainty import UncertaintySet
from .plant import GeneralizedPlant, check_regular
from .synthesis import quiet_solve, solve_psd

_EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class CouplingFactors:
    """SVD factors of ``I - R S = M Nᵀ``.

    Attributes
    ----------
    M, N : ndarray, shape (n_x, n_x)
        ``M = U Σ^{1/2}``, ``N = V Σ^{1/2}`` with ``I - RS = U Σ Vᵀ``.
    M_inv_T, N_inv : ndarray
        ``M⁻ᵀ = U Σ^{-1/2}`` and ``N⁻¹ = Σ^{-1/2} Vᵀ``, exact from the SVD (no inversion).
    singular_values : ndarray
        Σ; its smallest entry measures how close (R, S) is to the coupling boundary.
    """

    M: np.ndarray
    N: np.ndarray
    M_inv_T: np.ndarray
    N_inv: np.ndarray
    singular_values: np.ndarray

    @classmethod
    def from_factors(cls, M: np.ndarray, N: np.ndarray) -> CouplingFactors:
        """Factors given as M, N (inverses computed; singular values of M Nᵀ)."""
        return cls(
            M=M,
            N=N,
            M_inv_T=np.linalg.inv(M).T,
            N_inv=np.linalg.inv(N),
            singular_values=np.linalg.svd(M @ N.T, compute_uv=False),
        )


def coupling_factors(R, S) -> CouplingFactors:
    """Factor ``I - R S = M Nᵀ`` by an SVD, balancing the two factors.

    Raises
    ------
    InputError
        If R, S are not square of one size, or ``I - RS`` is numerically singular
        (then the controller order would drop; R S ≈ I happens exactly on the
        boundary of (15)).
    """
    R = as_matrix("R", R, (None, None))
    nx = R.shape[0]
    if R.shape[1] != nx:
        raise InputError(f"R must be square; got shape {R.shape}")
    S = as_matrix("S", S, (nx, nx))
    U, s, Vt = np.linalg.svd(np.eye(nx) - R @ S)
    if s[-1] <= 100 * _EPS * max(s[0], 1.0):
        raise InputError(
            f"I - R S is singular (smallest singular value {s[-1]:.3g}): (R, S) lies on the "
            "boundary of (15); solve with a positive margin or a γ above the optimum"
        )
    root = np.sqrt(s)
    return CouplingFactors(
        M=U * root, N=Vt.T * root, M_inv_T=U / root, N_inv=Vt / root[:, None], singular_values=s
    )


def check_pair(R: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Refuse a Lyapunov pair that cannot satisfy (15): R, S symmetric, R ≻ 0, S ≻ 0, RS ⪰ I.

    Parameters
    ----------
    R, S : ndarray, shape (n_x, n_x)
        The pair (plant coordinates).

    Returns
    -------
    R, S : ndarray
        Their symmetric parts.

    Raises
    ------
    InputError
        Naming the first condition that fails and by how much.
    """
    for name, M in (("R", R), ("S", S)):
        scale = max(1.0, float(np.abs(M).max(initial=0.0)))
        if np.abs(M - M.T).max(initial=0.0) > 1e-8 * scale:
            raise InputError(
                f"{name} must be symmetric; got max |{name} - {name}ᵀ| = "
                f"{np.abs(M - M.T).max():.3g}"
            )
        low = float(np.linalg.eigvalsh(0.5 * (M + M.T))[0]) if M.size else 1.0
        if not low > 0:
            raise InputError(
                f"{name} must be positive definite (a Lyapunov matrix); got smallest "
                f"eigenvalue {low:.3g}"
            )
    R, S = 0.5 * (R + R.T), 0.5 * (S + S.T)
    eye = np.eye(R.shape[0])
    low = float(np.linalg.eigvalsh(np.block([[R, eye], [eye, S]]))[0]) if R.size else 1.0
    if low < -1e-9 * max(1.0, float(np.abs(R).max()), float(np.abs(S).max())):
        raise InputError(
            "R and S must satisfy the coupling (15) [[R, I], [I, S]] ⪰ 0; got smallest "
            f"eigenvalue {low:.3g} (solve (13)-(15) with robustlmi.lpv.nominal_hinf)"
        )
    return R, S


def lyapunov_matrix(R, S, factors: CouplingFactors | None = None) -> np.ndarray:
    """Closed-loop Lyapunov matrix ``P = [[S, N], [Nᵀ, -Nᵀ R M⁻ᵀ]]`` consistent with M, N.

    Parameters
    ----------
    R, S : array_like, shape (n_x, n_x)
        The Lyapunov pair.
    factors : CouplingFactors, optional
        The factors ``M Nᵀ = I - R S`` used by the controller (the SVD ones by default).
    """
    R = as_matrix("R", R, (None, None))
    S = as_matrix("S", S, R.shape)
    f = coupling_factors(R, S) if factors is None else factors
    X = -f.N.T @ R @ f.M_inv_T
    P = np.block([[S, f.N], [f.N.T, 0.5 * (X + X.T)]])
    return 0.5 * (P + P.T)


def rate_factors(R, S, basis) -> tuple[np.ndarray, list[CouplingFactors]]:
    """Factors ``M N(ρ_j)ᵀ = I - R(ρ_j) S(ρ_j)`` of a parameter-dependent pair, every grid point.

    ``M`` is constant (the SVD factor of ``I - R̄ S̄`` for the grid averages R̄, S̄, so that
    Ṁ = 0) and ``N(ρ_j) = (M⁻¹ (I - R(ρ_j) S(ρ_j)))ᵀ``: the factors of the rate-bounded
    controller (`robustlmi.lpv.synthesize_controller` with a basis) and of its
    closed-loop Lyapunov matrix ``P(ρ)`` (`lyapunov_matrix`, `lyapunov_rate`).

    Parameters
    ----------
    R, S : ndarray, shape (K, n_x, n_x)
        The basis coefficients.
    basis : LyapunovBasis
        The basis evaluated on the grid.

    Returns
    -------
    M : ndarray, shape (n_x, n_x)
    factors : list of CouplingFactors
        One per grid point (``M`` and ``N(ρ_j)``).
    """
    M = coupling_factors(basis.mean(R), basis.mean(S)).M
    out = []
    for j in range(basis.n_points):
        Rj, Sj = basis.combine(R, j), basis.combine(S, j)
        N = np.linalg.solve(M, np.eye(Rj.shape[0]) - Rj @ Sj).T
        out.append(CouplingFactors.from_factors(M, N))
    return M, out


def lyapunov_rate(R, S, dR, dS, factors: CouplingFactors) -> np.ndarray:
    """``Ṗ`` of ``P = [[S, N], [Nᵀ, -Nᵀ R M⁻ᵀ]]`` with M constant and ``N = (M⁻¹(I - RS))ᵀ``.

    Parameters
    ----------
    R, S : ndarray, shape (n_x, n_x)
        The pair at the point.
    dR, dS : ndarray, shape (n_x, n_x)
        ``Ṙ = Σ_i ρ̇_i ∂R/∂ρ_i`` and ``Ṡ`` at the point, for one ρ̇.
    factors : CouplingFactors
        ``M`` and ``N`` at the point (`rate_factors`).

    Returns
    -------
    ndarray, shape (2 n_x, 2 n_x)
        ``[[Ṡ, Ṅ], [Ṅᵀ, sym(-(Ṅᵀ R + Nᵀ Ṙ) M⁻ᵀ)]]`` with ``Ṅᵀ = -M⁻¹ (Ṙ S + R Ṡ)``
        (P's lower-right block is symmetrised as in `lyapunov_matrix`).
    """
    Nt_dot = -np.linalg.solve(factors.M, dR @ S + R @ dS)
    X = -(Nt_dot @ R + factors.N.T @ dR) @ factors.M_inv_T
    P = np.block([[dS, Nt_dot.T], [Nt_dot, 0.5 * (X + X.T)]])
    return 0.5 * (P + P.T)


def is_regular(plant: GeneralizedPlant, rtol: float = 1e-10) -> bool:
    """True when D12 has full column rank and D21 full row rank."""
    try:
        check_regular(plant, rtol=rtol)
    except InputError:
        return False
    return True


def _checked(plant, R, S, gamma):
    if not isinstance(plant, GeneralizedPlant):
        raise InputError(f"plant must be a GeneralizedPlant; got {type(plant).__name__}")
    gamma = positive_float("gamma", gamma)
    nx = plant.n_x
    return as_matrix("R", R, (nx, nx)), as_matrix("S", S, (nx, nx)), gamma


def controller_matrices(
    plant: GeneralizedPlant, R, S, gamma: float, factors: CouplingFactors | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Controller (16)-(18) at one grid point (regular plant, D11 = 0).

    Parameters
    ----------
    plant : GeneralizedPlant
        The nominal plant at the point.
    R, S : array_like, shape (n_x, n_x)
        Symmetric Lyapunov pair satisfying (13)-(15).
    gamma : float
        Performance level γ > 0 used in (13)-(14).
    factors : CouplingFactors, optional
        Precomputed factors of I - RS (shared by all grid points).

    Returns
    -------
    A_k, B_k, C_k : ndarray
        Shapes (n_x, n_x), (n_x, n_y), (n_u, n_x); D_k = 0. With D22 ≠ 0 the
        loop-shifted ``A_k - B_k D22 C_k`` is returned (`loop_shift`).

    Raises
    ------
    InputError
        If D11 ≠ 0 or D12, D21 are rank deficient (use `controller_matrices_lmi`).
    """
    R, S, gamma = _checked(plant, R, S, gamma)
    if np.any(plant.D11):
        raise InputError(
            "D11 must be zero for the controller formulas (16)-(18); got "
            f"max |D11| = {np.max(np.abs(plant.D11)):.3g} (use controller_matrices_lmi)"
        )
    check_regular(plant)
    f = coupling_factors(R, S) if factors is None else factors
    A, B1, B2, C1, C2 = plant.A, plant.B1, plant.B2, plant.C1, plant.C2
    D12, D21 = plant.D12, plant.D21
    K = -np.linalg.solve(D12.T @ D12, gamma * np.linalg.solve(R, B2).T + D12.T @ C1)
    L = -np.linalg.solve(D21 @ D21.T, (gamma * np.linalg.solve(S, C2.T) + B1 @ D21.T).T).T
    inner = (
        A.T
        + S @ (A + B2 @ K + L @ C2) @ R
        + S @ (B1 + L @ D21) @ B1.T / gamma
        + C1.T @ (C1 + D12 @ K) @ R / gamma
    )
    Ak = -f.N_inv @ inner @ f.M_inv_T
    Bk = f.N_inv @ S @ L
    Ck = K @ R @ f.M_inv_T
    if np.any(plant.D22):
        Ak = Ak - Bk @ plant.D22 @ Ck
    return Ak, Bk, Ck



FORMULA_MATRICES = ("A", "B1", "B2", "C1", "C2", "D12", "D21", "D22")
"""The plant matrices that (16)-(18) read (D11 must be zero)."""


def _mT(X: np.ndarray) -> np.ndarray:
    return np.swapaxes(X, -1, -2)


def controller_matrices_batch(
    plant: dict, R: np.ndarray, S: np.ndarray, gamma: float, M: np.ndarray, dR=None
) -> tuple[np.ndarray, ...]:
    """(16)-(18) at Q points at once: `controller_matrices` with ``M`` constant and
    ``N_q = (M⁻¹ (I - R_q S_q))ᵀ`` (the factors of `rate_factors`), stacked.

    The same operations as `controller_matrices` per point, batched (NumPy's stacked
    solves); no regularity check (the caller checks the plants once, e.g.
    `robustlmi.lpv.FormulaTable`).

    Parameters
    ----------
    plant : dict of str to ndarray
        `FORMULA_MATRICES`, each stacked over the Q points, e.g. ``A`` (Q, n_x, n_x).
    R, S : ndarray, shape (Q, n_x, n_x)
        The pair at each point.
    gamma : float
        The level.
    M : ndarray, shape (n_x, n_x)
        The constant factor of ``I - R S = M Nᵀ``.
    dR : ndarray, shape (Q, s, n_x, n_x), optional
        ``∂R/∂ρ_i`` at each point: then the rate terms ``N⁻¹ S ∂R/∂ρ_i M⁻ᵀ``
        (`rate_term`) are returned too.

    Returns
    -------
    A_k, B_k, C_k : ndarray
        Shapes (Q, n_x, n_x), (Q, n_x, n_y), (Q, n_u, n_x) (loop-shifted for D22 ≠ 0).
    rate_A : ndarray, shape (Q, s, n_x, n_x)
        Only with ``dR``.
    """
    A, B1, B2, C1, C2 = (plant[k] for k in ("A", "B1", "B2", "C1", "C2"))
    D12, D21, D22 = plant["D12"], plant["D21"], plant["D22"]
    n = A.shape[-1]
    K = -np.linalg.solve(_mT(D12) @ D12, gamma * _mT(np.linalg.solve(R, B2)) + _mT(D12) @ C1)
    rhs = _mT(gamma * np.linalg.solve(S, _mT(C2)) + B1 @ _mT(D21))
    L = -_mT(np.linalg.solve(D21 @ _mT(D21), rhs))
    inner = (
        _mT(A)
        + S @ (A + B2 @ K + L @ C2) @ R
        + S @ (B1 + L @ D21) @ _mT(B1) / gamma
        + _mT(C1) @ (C1 + D12 @ K) @ R / gamma
    )
    M_inv_T = np.linalg.inv(M).T
    N = _mT(np.linalg.solve(M, np.eye(n) - R @ S))
    N_inv = np.linalg.inv(N)
    Ak = -N_inv @ inner @ M_inv_T
    Bk = N_inv @ S @ L
    Ck = K @ R @ M_inv_T
    if np.any(D22):
        Ak = Ak - Bk @ D22 @ Ck
    if dR is None:
        return Ak, Bk, Ck
    rate_A = (N_inv @ S)[:, None] @ dR @ M_inv_T
    return Ak, Bk, Ck, rate_A


def _sgc_parts(plant: GeneralizedPlant, S: np.ndarray, R: np.ndarray, gamma: float):
    """Θ, Γ, Λ of the Scherer-Gahinet-Chilali form ``Θ + Γ G Λ + (Γ G Λ)ᵀ ≺ 0`` of (20).

    With ``Π₁ = [[R, I], [Mᵀ, 0]]`` the congruence ``diag(Π₁, I, I)`` takes (20) for the
    closed loop with Lyapunov matrix P (``P⁻¹ = [[R, M], [Mᵀ, ·]]``) to this form, where
    ``Â = S(A + B2 D_k C2)R + N B_k C2 R + S B2 C_k Mᵀ + N A_k Mᵀ``, ``B̂ = S B2 D_k + N B_k``,
    ``Ĉ = D_k C2 R + C_k Mᵀ``, ``D̂ = D_k`` (D22 = 0).
    """
    A, B1, B2, C1, C2 = plant.A, plant.B1, plant.B2, plant.C1, plant.C2
    D11, D12, D21 = plant.D11, plant.D12, plant.D21
    n, nu, ny, nd, ne = plant.n_x, plant.n_u, plant.n_y, plant.n_d, plant.n_e
    AR, SA = A @ R, S @ A
    Theta = np.block(
        [
            [AR + AR.T, A, B1, R @ C1.T],
            [A.T, SA + SA.T, S @ B1, C1.T],
            [B1.T, B1.T @ S, -gamma * np.eye(nd), D11.T],
            [C1 @ R, C1, D11, -gamma * np.eye(ne)],
        ]
    )
    Gamma = np.block(
        [
            [np.zeros((n, n)), B2],
            [np.eye(n), np.zeros((n, nu))],
            [np.zeros((nd, n + nu))],
            [np.zeros((ne, n)), D12],
        ]
    )
    Lam = np.block(
        [
            [np.eye(n), np.zeros((n, n + nd + ne))],
            [np.zeros((ny, n)), C2, D21, np.zeros((ny, ne))],
        ]
    )
    return 0.5 * (Theta + Theta.T), Gamma, Lam


def controller_from_hats(plant: GeneralizedPlant, R, S, G: np.ndarray, factors: CouplingFactors):
    """Controller matrices (D22 = 0) from ``G = [[Â, B̂], [Ĉ, D̂]]`` and the factors M, N."""
    n = plant.n_x
    Ah, Bh, Ch, Dh = G[:n, :n], G[:n, n:], G[n:, :n], G[n:, n:]
    A, B2, C2 = plant.A, plant.B2, plant.C2
    M, MiT, Ni = factors.M, factors.M_inv_T, factors.N_inv
    Dk = Dh
    Ck = (Ch - Dk @ C2 @ R) @ MiT
    Bk = Ni @ (Bh - S @ B2 @ Dk)
    Ak = Ni @ (Ah - S @ (A + B2 @ Dk @ C2) @ R - factors.N @ Bk @ C2 @ R - S @ B2 @ Ck @ M.T) @ MiT
    return Ak, Bk, Ck, Dk


def _margin(Theta, Gamma, Lam, G) -> float:
    F = Gamma @ G @ Lam
    return float(np.linalg.eigvalsh(Theta + F + F.T)[-1])


def controller_matrices_lmi(
    plant: GeneralizedPlant,
    R,
    S,
    gamma: float,
    factors: CouplingFactors | None = None,
    *,
    solver_options: Mapping | None = None,
    rates: Sequence[tuple[np.ndarray, np.ndarray]] = (),
    through_cvxpy: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Controller at one grid point from the closed-loop LMI (20) with P fixed (any plant).

    (20) in the congruent form ``Θ + Γ G Λ + (Γ G Λ)ᵀ ≺ 0`` (see the module notes) is
    affine in ``G = [[Â, B̂], [Ĉ, D̂]]``. First the largest t with ``... ≼ -t I`` is found
    (‖G‖_F ≤ 10⁸; where the explicit central solution has a margin, it gives t without
    an SDP), then the smallest ‖G‖_F with margin t/2: a controller satisfying (20)
    strictly with moderate gains. The second SDP goes to Clarabel directly from its
    compiled blocks (`robustlmi.lpv.synthesis.solve_psd`).

    For a parameter-dependent pair, ``rates`` lists ``(Ṙ, Ṡ)`` at the vertices of the
    rate box; the congruence of ``A_clᵀP + P A_cl + Ṗ`` adds ``diag(-Ṙ, Ṡ, 0, 0)`` to Θ and
    ``-(S Ṙ + N Ṁᵀ)`` to the block of Â, and one G is sought for every vertex at once.
    The returned A_k is the one for ρ̇ = 0; the rate term ``N⁻¹ (S Ṙ + N Ṁᵀ) M⁻ᵀ`` is
    added by the caller (`rate_term`).

    Parameters
    ----------
    plant : GeneralizedPlant
        The plant at the point (any D11; D12, D21 of any rank; D22 is handled by
        `loop_shift` on the result).
    R, S : array_like, shape (n_x, n_x)
        Lyapunov pair satisfying (13)-(15) strictly at ``gamma``.
    gamma : float
        Performance level γ > 0.
    factors : CouplingFactors, optional
        Factors of I - RS (shared by all grid points; the controller state follows them).
    solver_options : mapping, optional
        Clarabel settings.
    through_cvxpy : bool
        Solve the least-‖G‖_F SDP through CVXPY (the path the direct solve replaced,
        kept for the tests).

    Returns
    -------
    A_k, B_k, C_k, D_k : ndarray
        Shapes (n_x, n_x), (n_x, n_y), (n_u, n_x), (n_u, n_y), for the plant's own D22.

    Raises
    ------
    SolverError
        If no margin t > 0 is found ((R, S) does not satisfy (13)-(15) strictly at γ, or
        the SDP is beyond the solver's accuracy).
    """
    R, S, gamma = _checked(plant, R, S, gamma)
    f = coupling_factors(R, S) if factors is None else factors
    Theta, Gamma, Lam = _sgc_parts(plant, S, R, gamma)
    n = plant.n_x
    thetas = [Theta]
    for dR, dS in rates:
        extra = np.zeros_like(Theta)
        extra[:n, :n] = -np.asarray(dR)
        extra[n : 2 * n, n : 2 * n] = np.asarray(dS)
        thetas.append(Theta + 0.5 * (extra + extra.T))
    opts = {"solver": cp.CLARABEL, **dict(solver_options or {})}
    G = cp.Variable((plant.n_x + plant.n_u, plant.n_x + plant.n_y), name="G")
    try:  # a feasible G and its margin without a solver, when the ranks allow
        if rates:
            raise InputError("the explicit solution serves one Θ only")
        G_best = _explicit_hats(Theta, Gamma, Lam, 2.0)
        t_best = -_margin(Theta, Gamma, Lam, G_best)
    except (InputError, SolverError, np.linalg.LinAlgError):
        G_best, t_best = None, -np.inf
    if not t_best > 0:
        t = cp.Variable(name="t")
        eye = np.eye(Theta.shape[0])
        first = cp.Problem(
            cp.Maximize(t),
            [lmi << -t * eye for lmi in _lmi20_blocks(thetas, Gamma, Lam, G)]
            + [t <= 1.0, cp.norm(G, "fro") <= 1e8],
        )
        _solve(first, opts)
        t_best = float(t.value) if t.value is not None else -np.inf
        if first.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or t_best <= 0:
            raise SolverError(
                "the closed-loop LMI (20) with P from (R, S) has no strictly feasible "
                f"controller within the solver's accuracy (largest margin {t_best:.3g}, "
                f"{first.status})"
            )
        G_best = np.array(G.value)
    least = _least_norm_hats(thetas, Gamma, Lam, G, 0.5 * t_best, dict(solver_options or {}),
                             through_cvxpy)
    if least is not None:
        G_best = least
    design = plant.replace(D22=np.zeros_like(plant.D22))
    return loop_shift(*controller_from_hats(design, R, S, G_best, f), plant.D22)


def _lmi20_blocks(thetas, Gamma, Lam, G) -> list:
    """``Θ_k + Γ G Λ + (Γ G Λ)ᵀ`` for each Θ_k, as CVXPY expressions of G."""
    FG = Gamma @ G @ Lam
    return [th + FG + FG.T for th in thetas]


def lmi20_affine(thetas, Gamma, Lam, G: cp.Variable, margin: float) -> AffineLMI:
    """The compiled data of ``Θ_k + Γ G Λ + (Γ G Λ)ᵀ ≼ -margin I`` (one block per Θ_k).

    In closed form: the coefficient of ``G_ij`` (x in C order, as
    `robustlmi.affine.variable_slots` packs a plain variable) is ``γ_i λ_jᵀ + λ_j γ_iᵀ``
    with γ_i the column i of Γ and λ_j the row j of Λ; the constant is ``Θ_k + margin I``.
    Equal to `robustlmi.RobustLMI.compile` of the same CVXPY blocks, without CVXPY.
    """
    m = Gamma.shape[0]
    outer = np.einsum("ai,jb->ijab", Gamma, Lam).reshape(-1, m, m)
    linear = outer + np.swapaxes(outer, -1, -2)
    coeffs = [np.concatenate([(th + margin * np.eye(m))[None], linear])[None] for th in thetas]
    names = [f"(20) with Θ_{k}" for k in range(len(thetas))]
    return AffineLMI(coeffs, variable_slots([G]), UncertaintySet(None), names)


def _least_norm_hats(thetas, Gamma, Lam, G, margin: float, opts, through_cvxpy: bool):
    """The least-‖G‖_F solution of (20) with ``margin`` (Clarabel on `lmi20_affine`, or
    through CVXPY for the tests) if it meets (20) strictly, else None."""
    if through_cvxpy:
        eye = np.eye(Gamma.shape[0])
        problem = [lmi << -margin * eye for lmi in _lmi20_blocks(thetas, Gamma, Lam, G)]
    else:
        problem = lmi20_affine(thetas, Gamma, Lam, G, margin)
    try:
        _, values = solve_psd(problem, None, opts, "controller LMI", least_norm=G,
                              through_cvxpy=through_cvxpy)
    except SolverError:
        return None  # keep the feasible G found first
    if values is None:
        return None
    G_least = np.asarray(values[G])
    return G_least if max(_margin(th, Gamma, Lam, G_least) for th in thetas) < 0 else None


def controller_matrices_explicit(
    plant: GeneralizedPlant,
    R,
    S,
    gamma: float,
    factors: CouplingFactors | None = None,
    *,
    rho_factor: float = 2.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Controller at one grid point from the explicit central solution of (20) (no solver).

    For ``Θ + Γ G Λ + (Γ G Λ)ᵀ ≺ 0`` with Γ of full column rank and Λ of full row rank,
    Iwasaki & Skelton (1994) give ``G = -ρ Γᵀ Φ Λᵀ (Λ Φ Λᵀ)⁻¹`` with
    ``Φ = (ρ Γ Γᵀ - Θ)⁻¹ ≻ 0``; ρ is ``rho_factor`` times the smallest value making Φ
    positive definite. Gains grow with ρ.

    Raises
    ------
    InputError
        If ``[B2; D12]`` lacks full column rank or ``[C2, D21]`` full row rank.
    SolverError
        If the result does not satisfy (20) strictly (numerical breakdown).
    """
    R, S, gamma = _checked(plant, R, S, gamma)
    f = coupling_factors(R, S) if factors is None else factors
    Theta, Gamma, Lam = _sgc_parts(plant, S, R, gamma)
    G = _explicit_hats(Theta, Gamma, Lam, rho_factor)
    if _margin(Theta, Gamma, Lam, G) >= 0:
        raise SolverError("the explicit controller does not satisfy (20) strictly (rounding)")
    design = plant.replace(D22=np.zeros_like(plant.D22))
    return loop_shift(*controller_from_hats(design, R, S, G, f), plant.D22)


def rate_term(S: np.ndarray, dR: np.ndarray, factors: CouplingFactors) -> np.ndarray:
    """``N⁻¹ S ∂R M⁻ᵀ``: the part of A_k that multiplies one ρ̇_i (M constant, so Ṁ = 0).

    With ``P(ρ)`` built from ``R(ρ), S(ρ)`` and the factors ``M`` (constant) and
    ``N(ρ) = ((M⁻¹ (I - R S))ᵀ``, the congruence of ``Ṗ`` by ``[[R, I], [Mᵀ, 0]]`` is
    ``[[-Ṙ, ·], [-(S Ṙ), Ṡ]]``; the controller for ρ̇ ≠ 0 is
    ``A_k(ρ, ρ̇) = A_k(ρ, 0) + Σ_i ρ̇_i N⁻¹ S ∂R/∂ρ_i M⁻ᵀ``.
    """
    return factors.N_inv @ S @ dR @ factors.M_inv_T


def _explicit_hats(Theta, Gamma, Lam, rho_factor: float) -> np.ndarray:
    """Central solution ``G = -ρ Γᵀ Φ Λᵀ (Λ Φ Λᵀ)⁻¹``, ``Φ = (ρ Γ Γᵀ - Θ)⁻¹``."""
    m = Gamma.shape[1]
    U, sv, _ = np.linalg.svd(Gamma)
    if sv.size < m or sv[-1] <= 1e-12 * max(1.0, sv[0]):
        raise InputError("[B2; D12] must have full column rank for the explicit controller")
    if np.linalg.matrix_rank(Lam) < Lam.shape[0]:
        raise InputError("[C2, D21] must have full row rank for the explicit controller")
    Q, Q2 = U[:, :m], U[:, m:]  # range(Γ) and null(Γᵀ), orthonormal
    Wi = np.linalg.inv(Q.T @ Gamma)  # Γ = Q W with W invertible
    T11, T12, T22 = Q.T @ Theta @ Q, Q.T @ Theta @ Q2, Q2.T @ Theta @ Q2
    Sc = T11 + T12 @ np.linalg.solve(-T22, T12.T) if T22.size else T11
    K = Wi @ Sc @ Wi.T  # ρ W Wᵀ ≻ Sc  <=>  ρ > λ_max(W⁻¹ Sc W⁻ᵀ)
    rho_min = float(np.linalg.eigvalsh(0.5 * (K + K.T))[-1])
    rho = rho_factor * max(rho_min, 0.0) + 1e-9 * max(1.0, abs(rho_min))
    Phi = np.linalg.inv(rho * Gamma @ Gamma.T - Theta)
    return -rho * Gamma.T @ Phi @ Lam.T @ np.linalg.inv(Lam @ Phi @ Lam.T)


def _solve(problem: cp.Problem, opts: dict) -> None:
    quiet_solve(problem, opts, "controller LMI")


def loop_shift(Ak, Bk, Ck, Dk, D22) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Controller for a plant with feedthrough D22 from one designed for D22 = 0.

    The designed controller K0 sees ``y - D22 u``; the returned K sees y and gives
    the same loop: with ``Z = (I + D_k D22)⁻¹``,
    ``A = A_k - B_k D22 Z C_k``, ``B = B_k (I - D22 Z D_k)``, ``C = Z C_k``, ``D = Z D_k``.

    Raises
    ------
    InputError
        If ``I + D_k D22`` is singular (the loop would not be well posed).
    """
    D22 = np.asarray(D22, dtype=float)
    if not np.any(D22):
        return Ak, Bk, Ck, Dk
    nu = Dk.shape[0]
    E = np.eye(nu) + Dk @ D22
    if np.linalg.cond(E) > 1e12:
        raise InputError("I + D_k D22 is singular: the loop with this D22 is not well posed")
    Z = np.linalg.inv(E)
    return (
        Ak - Bk @ D22 @ Z @ Ck,
        Bk @ (np.eye(D22.shape[0]) - D22 @ Z @ Dk),
        Z @ Ck,
        Z @ Dk,
    )
