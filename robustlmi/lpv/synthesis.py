"""Gridded induced-L2 synthesis LMIs (13)-(15) for one quadratic Lyapunov pair (R, S).

At every grid point ρ_j the plant (11) gives two projected LMIs,

    N_Rᵀ [[R Aᵀ + A R, R C1ᵀ, B1], [C1 R, -γI, D11], [B1ᵀ, D11ᵀ, -γI]] N_R ≺ 0   (13)
    N_Sᵀ [[Aᵀ S + S A, S B1, C1ᵀ], [B1ᵀ S, -γI, D11ᵀ], [C1, D11, -γI]] N_S ≺ 0   (14)

with ``N_R = diag(null([B2ᵀ D12ᵀ]), I_nd)`` and ``N_S = diag(null([C2 D21]), I_ne)``,
and one coupling LMI ``[[R, I], [I, S]] ⪰ 0`` (15) shared by all points (imposed
strictly, so that I - RS is invertible and a controller of full order exists).

These are the LMIs of Gahinet & Apkarian (1994) in their general form: D11 enters
them, and they need no rank condition on D12 or D21 — the null-space bases take
care of singular problems (noise-free measurements, unweighted controls). They do
not involve D22: a plant with D22 ≠ 0 has the same LMIs, and the controller is
loop-shifted afterwards (`robustlmi.lpv.reconstruction`).

The matrices may be affine in uncertain scalars Δ_k, ``A_j(Δ) = A_j0 + Σ_k Δ_k A_jk``;
the LMIs are then affine in Δ for fixed (R, S, γ) and are stated with one
``cvxpy.Parameter`` of shape (p,) whose entries are the Δ_k.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import clarabel
import cvxpy as cp
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from .. import limits
from .. import status as st
from ..affine import AffineLMI, canonical_coefficients, unpack_values, variable_slots
from ..checks import as_matrix, check_size, positive_float
from ..errors import InputError, NotAffineError, SolverError
from ..problem import CLARABEL_SETTINGS, InaccurateSolutionWarning, RobustLMI, SDPResult
from ..uncertainty import Derived, Distribution, UncertaintySet
from . import assembly as asm
from .conditioning import scaled_matrices, state_scaling
from .lyapunov import LyapunovBasis, constant_basis, lyapunov_basis
from .plant import GeneralizedPlant, NonAffineTerm, PlantsLike, as_gridded

# Matrices whose uncertainty would make the null-space bases N_R, N_S depend on Δ.
_BASIS_MATRICES = ("B2", "C2", "D12", "D21")

# Clarabel settings for min γ: tighter than the defaults (1e-8) because the
# optimum sits where ‖R‖, ‖S‖ grow large and the defaults stop 1e-4 short.
DEFAULT_SOLVER_OPTIONS = {
    "tol_gap_abs": 1e-9,
    "tol_gap_rel": 1e-9,
    "tol_feas": 1e-9,
    "max_iter": 400,
}


def null_space_bases(plant: GeneralizedPlant) -> tuple[np.ndarray, np.ndarray]:
    """Padded orthonormal null-space bases N_R and N_S of LMIs (13) and (14).

    Parameters
    ----------
    plant : GeneralizedPlant
        The plant at one grid point.

    Returns
    -------
    N_R : ndarray, shape (n_x + n_e + n_d, k_R)
        ``diag(null([B2ᵀ D12ᵀ]), I_nd)``.
    N_S : ndarray, shape (n_x + n_d + n_e, k_S)
        ``diag(null([C2 D21]), I_ne)``.
    """
    NR = sla.null_space(np.hstack([plant.B2.T, plant.D12.T]))
    NS = sla.null_space(np.hstack([plant.C2, plant.D21]))
    return sla.block_diag(NR, np.eye(plant.n_d)), sla.block_diag(NS, np.eye(plant.n_e))


def _zero_like(nominal: dict, names: Sequence[str]) -> dict:
    return {n: np.zeros_like(nominal[n]) for n in names}


def _block13(R, gamma, d: dict, with_gamma: bool):
    ne, nd = d["C1"].shape[0], d["B1"].shape[1]
    gI_e = gamma * np.eye(ne) if with_gamma else np.zeros((ne, ne))
    gI_d = gamma * np.eye(nd) if with_gamma else np.zeros((nd, nd))
    A, B1, C1, D11 = d["A"], d["B1"], d["C1"], d["D11"]
    return cp.bmat(
        [
            [R @ A.T + A @ R, R @ C1.T, B1],
            [C1 @ R, -gI_e, D11],
            [B1.T, D11.T, -gI_d],
        ]
    )


def _block14(S, gamma, d: dict, with_gamma: bool):
    ne, nd = d["C1"].shape[0], d["B1"].shape[1]
    gI_e = gamma * np.eye(ne) if with_gamma else np.zeros((ne, ne))
    gI_d = gamma * np.eye(nd) if with_gamma else np.zeros((nd, nd))
    A, B1, C1, D11 = d["A"], d["B1"], d["C1"], d["D11"]
    return cp.bmat(
        [
            [A.T @ S + S @ A, S @ B1, C1.T],
            [B1.T @ S, -gI_d, D11.T],
            [C1, D11, -gI_e],
        ]
    )


@dataclass
class HinfLMIs:
    """The CVXPY statement of LMIs (13)-(15).

    Attributes
    ----------
    blocks : list of cvxpy constraints
        ``2m + 1`` PSD constraints: (13) and (14) at each grid point, then (15).
    names : list of str
        Labels of the blocks, e.g. ``"(13) at point 3"``.
    R, S : cvxpy.Variable
        Symmetric (n_x, n_x) variables, in the scaled coordinates ``x = diag(t) x̃``:
        the plant's ``R = T R̃ T``, ``S = T⁻¹ S̃ T⁻¹`` with ``T = diag(scaling)``.
    gamma : cvxpy.Variable or cvxpy.Parameter
        The performance level (a Variable for min γ, a Parameter for a fixed γ).
    delta : cvxpy.Parameter or None
        The uncertain scalars Δ, shape (p,); None for a certain plant.
    scaling : ndarray, shape (n_x,)
        The state scaling t (ones when unscaled).
    phi : tuple of cvxpy.Parameter
        One scalar parameter per distinct non-affine term φ_j(Δ) (terms with the same
        function and bounds share it across grid points).
    derived : dict
        ``{phi_j: robustlmi.Derived}``: how each φ_j follows from Δ (with its bounds).
    """

    blocks: list
    names: list[str]
    R: cp.Variable
    S: cp.Variable
    gamma: cp.Variable | cp.Parameter
    delta: cp.Parameter | None
    scaling: np.ndarray
    phi: tuple = ()
    derived: dict = field(default_factory=dict)
    Rs: tuple = ()
    Ss: tuple = ()
    basis: LyapunovBasis | None = None

    def values(self, variables: dict) -> tuple[np.ndarray, np.ndarray]:
        """(R̃, S̃) from solved variables: (n_x, n_x), or (K, n_x, n_x) with a basis."""
        if self.basis is None:
            return variables[self.R], variables[self.S]
        return (
            np.stack([variables[v] for v in self.Rs]),
            np.stack([variables[v] for v in self.Ss]),
        )

    def unscale(self, R_tilde: np.ndarray, S_tilde: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map scaled values (R̃, S̃) back to the plant's coordinates (R, S) (or stacks of them)."""
        t = self.scaling
        R = t[:, None] * np.asarray(R_tilde) * t[None, :]
        S = np.asarray(S_tilde) / t[:, None] / t[None, :]
        return _sym(R), _sym(S)

    def scale(self, R: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Map (R, S) in the plant's coordinates to the scaled variables (R̃, S̃)."""
        t = self.scaling
        return np.asarray(R) / t[:, None] / t[None, :], t[:, None] * np.asarray(S) * t[None, :]


def _sym(M: np.ndarray) -> np.ndarray:
    """Symmetric part of a matrix or of a stack of matrices."""
    return 0.5 * (M + np.swapaxes(M, -1, -2))


def _corner(M, size: int):
    """``M`` (n, n) padded with zeros to (size, size): the state block of (13)/(14)."""
    n = M.shape[0]
    if size == n:
        return M
    return cp.bmat(
        [[M, np.zeros((n, size - n))], [np.zeros((size - n, n)), np.zeros((size - n,) * 2)]]
    )


def _checked_basis(basis, gp) -> LyapunovBasis:
    if basis is None:
        return constant_basis(gp.n_points, gp.points.shape[1])
    if not isinstance(basis, LyapunovBasis):
        raise InputError(
            "basis must be a LyapunovBasis (robustlmi.lpv.lyapunov_basis); got "
            f"{type(basis).__name__}"
        )
    if basis.gradients.shape[0] != gp.n_points or basis.gradients.shape[2] != gp.points.shape[1]:
        raise InputError(
            f"basis must be evaluated on the plant's grid ({gp.n_points} points, "
            f"{gp.points.shape[1]} variables); got values of shape {basis.values.shape}"
        )
    return basis


def hinf_lmis(
    plants: PlantsLike,
    gamma: float | cp.Variable | cp.Parameter | None = None,
    *,
    uncertain: bool = True,
    scaling: np.ndarray | None = None,
    basis: LyapunovBasis | None = None,
) -> HinfLMIs:
    """State LMIs (13)-(15) over all grid points as CVXPY constraints.

    With a parameter-dependent ``basis`` (``R(ρ) = Σ_k f_k(ρ) R_k``, the same for S) and
    its rate bounds, (13) and (14) are stated at every grid point and every distinct
    vertex of the rate box,

        N_Rᵀ ([[R Aᵀ + A R - Ṙ, R C1ᵀ, B1], ...]) N_R ≺ 0,   Ṙ = Σ_i ρ̇_i ∂R/∂ρ_i,
        N_Sᵀ ([[Aᵀ S + S A + Ṡ, S B1, C1ᵀ], ...]) N_S ≺ 0,

    (R is the inverse side: ``P⁻¹`` has R as its state block and d(P⁻¹)/dt = -P⁻¹ Ṗ P⁻¹,
    hence the opposite sign), and (15) at every grid point.

    Parameters
    ----------
    plants : GriddedPlant, GeneralizedPlant, UncertainPlant or sequence of them
        The gridded plant (see `as_gridded`).
    gamma : float, cvxpy.Variable, cvxpy.Parameter or None
        Performance level (induced L2 gain bound, units of e over d). None makes a
        new scalar Variable (for min γ); a float makes a Parameter holding it.
    uncertain : bool
        True: the Δ-dependence of the plants is kept through a Parameter ``delta``.
        False: the LMIs are stated at Δ = 0 only.
    scaling : array_like, shape (n_x,), optional
        Diagonal state scaling t (see `state_scaling`); None = no scaling.
    basis : LyapunovBasis, optional
        From `robustlmi.lpv.lyapunov_basis`; None = constant R, S (one (15)).

    Returns
    -------
    HinfLMIs

    Raises
    ------
    NotAffineError
        If ``uncertain`` and any of B2, C2, D12, D21 depends on Δ: the null-space
        bases would then depend on Δ and (13)-(14) would not be affine in Δ.
    InputError
        For a non-positive fixed γ or a bad scaling.
    """
    gp = as_gridded(plants)
    nx = gp.plants[0].nominal.n_x
    gamma = _gamma_variable(gamma)
    t = _checked_scaling(scaling, nx)
    p = gp.n_delta if uncertain else 0
    if p:
        _check_affine_basis(gp)
    delta = cp.Parameter(p, name="delta") if p else None
    terms = _distinct_terms(gp) if p else []
    phi = tuple(cp.Parameter(name=f"phi{i}") for i in range(len(terms)))
    which = {_term_key(term): param for term, param in zip(terms, phi, strict=True)}
    derived = {
        param: Derived(term, of=(delta,), bounds=term.bounds)
        for term, param in zip(terms, phi, strict=True)
    }
    given = basis
    basis = _checked_basis(basis, gp)
    Rs = _pair_variables("R", basis.K, nx)
    Ss = _pair_variables("S", basis.K, nx)
    blocks, names = [], []
    for j, plant in enumerate(gp.plants):
        multipliers = [delta[k] for k in range(p)]
        if p:
            multipliers += [which[_term_key(term)] for term in plant.nonaffine]
        _point_blocks(plant, j, (Rs, Ss), gamma, t, multipliers, basis, blocks, names)
    _coupling_blocks(basis, Rs, Ss, blocks, names)
    return HinfLMIs(
        blocks,
        names,
        Rs[0],
        Ss[0],
        gamma,
        delta,
        t,
        phi,
        derived,
        Rs,
        Ss,
        None if given is None else basis,
    )


def _gamma_variable(gamma):
    """γ as a CVXPY Variable (None: min γ) or Parameter (a fixed positive level)."""
    if gamma is None:
        return cp.Variable(name="gamma")
    if not isinstance(gamma, cp.Variable | cp.Parameter):
        return cp.Parameter(name="gamma", value=positive_float("gamma", gamma))
    if isinstance(gamma, cp.Parameter) and gamma.value is not None and gamma.value <= 0:
        raise InputError(f"gamma must be a positive number; got {gamma.value!r}")
    return gamma


def _checked_scaling(scaling, nx: int) -> np.ndarray:
    """The diagonal state scaling t (ones for None), n_x positive finite numbers."""
    if scaling is None:
        return np.ones(nx)
    t = np.asarray(scaling, dtype=float).reshape(-1)
    if t.shape != (nx,) or not np.all(np.isfinite(t)) or np.any(t <= 0):
        raise InputError(f"scaling must be {nx} positive finite numbers; got {scaling!r}")
    return t


def _check_affine_basis(gp) -> None:
    """Refuse Δ in B2, C2, D12, D21: the null-space bases would depend on Δ."""
    for j, plant in enumerate(gp.plants):
        bad = sorted(set(_BASIS_MATRICES) & plant.uncertain_matrices)
        if bad:
            raise NotAffineError(
                f"plants[{j}] has uncertain {', '.join(bad)}: the null-space bases N_R of "
                "[B2ᵀ D12ᵀ] and N_S of [C2 D21] would depend on Δ, so (13)-(14) are not "
                "affine in Δ; only A, B1, C1, D11 (and D22) may be uncertain"
            )


def _pair_variables(name: str, K: int, nx: int) -> tuple:
    """The K symmetric coefficients of R (or S): named R, or R0, R1, ... with a basis."""
    return tuple(
        cp.Variable((nx, nx), symmetric=True, name=name if K == 1 else f"{name}{k}")
        for k in range(K)
    )


def _point_blocks(plant, j: int, pair, gamma, t, multipliers, basis, blocks, names) -> None:
    """(13) and (14) at grid point j (every rate vertex), appended to ``blocks``/``names``.

    ``multipliers`` are the CVXPY scalars of the uncertain terms (Δ_k, then φ_j), in the
    order of ``plant.deltas`` and ``plant.nonaffine``; empty at Δ = 0.
    """
    Rs, Ss = pair
    R, S = basis.combine(Rs, j), basis.combine(Ss, j)
    nom = scaled_matrices((plant.nominal if multipliers else plant.at_zero()).matrices(), t)
    NR, NS = null_space_bases(GeneralizedPlant(**nom))
    F13 = _block13(R, gamma, nom, True)
    F14 = _block14(S, gamma, nom, True)
    coefficients = list(plant.deltas) + [term.coefficients for term in plant.nonaffine]
    for mult, raw in zip(multipliers, coefficients[: len(multipliers)], strict=True):
        coeff = scaled_matrices({**_zero_like(nom, ("A", "B1", "C1", "D11")), **raw}, t)
        if any(np.any(coeff[n]) for n in ("A", "B1", "C1", "D11")):
            F13 = F13 + mult * _block13(R, gamma, coeff, False)
            F14 = F14 + mult * _block14(S, gamma, coeff, False)
    rates = basis.rate_coefficients(j)
    for which_lmi, F, N, coeffs, sign in (
        ("(13)", F13, NR, Rs, -1.0),
        ("(14)", F14, NS, Ss, 1.0),
    ):
        for v, c in enumerate(rates):
            Fv = F if not np.any(c) else F + sign * _corner(_weighted_sum(c, coeffs), F.shape[0])
            blocks.append(N.T @ Fv @ N << 0)
            names.append(
                f"{which_lmi} at point {j}" + (f", rate vertex {v}" if len(rates) > 1 else "")
            )


def _coupling_blocks(basis, Rs, Ss, blocks, names) -> None:
    """(15) once for a constant pair, else at every grid point."""
    nx = Rs[0].shape[0]
    eye = np.eye(nx)
    for j in range(1 if basis.is_constant else basis.n_points):
        R, S = basis.combine(Rs, j), basis.combine(Ss, j)
        blocks.append(cp.bmat([[R, eye], [eye, S]]) >> 0)
        names.append("(15)" if basis.is_constant else f"(15) at point {j}")


def _weighted_sum(c: np.ndarray, coeffs):
    terms = [float(w) * v for w, v in zip(c, coeffs, strict=True) if w != 0.0]
    out = terms[0]
    for term in terms[1:]:
        out = out + term
    return out


def _term_key(term: NonAffineTerm) -> tuple:
    """Terms with the same function and bounds are the same φ_j at every grid point."""
    return (id(term.fn), term.bounds)


def _distinct_terms(gp) -> list[NonAffineTerm]:
    seen: dict[tuple, NonAffineTerm] = {}
    for plant in gp.plants:
        for term in plant.nonaffine:
            seen.setdefault(_term_key(term), term)
    return list(seen.values())


def _radius_block(lmis: HinfLMIs, radius: float):
    """‖(svec R, svec S, γ)‖₂ ≤ radius in the plant's coordinates, as an LMI.

    Stated on the unscaled variables so that the radius means what LMI Lab's
    feasibility radius means (the paper's 10⁴), whatever the state scaling.
    """
    t = lmis.scaling
    rows, cols = np.triu_indices(t.size)
    wR = t[rows] * t[cols]
    parts = [cp.multiply(wR, R[rows, cols]) for R in lmis.Rs or (lmis.R,)]
    parts += [cp.multiply(1.0 / wR, S[rows, cols]) for S in lmis.Ss or (lmis.S,)]
    if isinstance(lmis.gamma, cp.Variable):
        parts.append(cp.reshape(lmis.gamma, (1,), order="C"))
    x = cp.hstack(parts)
    n = x.shape[0]
    col = cp.reshape(x, (n, 1), order="C")
    return cp.bmat([[radius * np.eye(n), col], [col.T, np.reshape(radius, (1, 1))]]) >> 0


def lmi_max_eigenvalues(
    plants: PlantsLike, R, S, gamma: float, delta=None, basis: LyapunovBasis | None = None
) -> np.ndarray:
    """λ_max of every block of (13)-(15) at (R, S, γ), computed in the plant's coordinates.

    The independent (NumPy) check of a solution: every entry negative means that the
    pair satisfies the strict LMIs at level γ. The blocks come in the order of
    `hinf_lmis`: (13) and (14) at each grid point (and rate vertex), then (15),
    whose entries are ``-λ_min([[R, I], [I, S]])``.

    Parameters
    ----------
    plants : GriddedPlant or plant(s)
        The gridded plant.
    R, S : array_like, shape (n_x, n_x), or (K, n_x, n_x) with a basis
        The Lyapunov pair (plant coordinates), or its coefficients R_k, S_k.
    gamma : float
        The level γ.
    delta : array_like, shape (p,), optional
        Uncertainty value; None = Δ = 0.
    basis : LyapunovBasis, optional
        The basis of a parameter-dependent pair (see `hinf_lmis`).

    Returns
    -------
    ndarray, shape (n_blocks,)
    """
    gp = as_gridded(plants)
    gamma = positive_float("gamma", gamma)
    nx = gp.plants[0].nominal.n_x
    given = basis
    basis = _checked_basis(basis, gp)
    if given is None:
        Rs = as_matrix("R", R, (nx, nx))[None]
        Ss = as_matrix("S", S, (nx, nx))[None]
    else:
        Rs = _stack("R", R, (basis.K, nx, nx))
        Ss = _stack("S", S, (basis.K, nx, nx))
    out = []
    for j, plant in enumerate(gp.plants):
        Rj, Sj = basis.combine(Rs, j), basis.combine(Ss, j)
        d = (plant.at_zero() if delta is None else plant.at(delta)).matrices()
        NR, NS = null_space_bases(GeneralizedPlant(**d))
        ne, nd = d["C1"].shape[0], d["B1"].shape[1]
        A, B1, C1, D11 = d["A"], d["B1"], d["C1"], d["D11"]
        F13 = np.block(
            [
                [Rj @ A.T + A @ Rj, Rj @ C1.T, B1],
                [C1 @ Rj, -gamma * np.eye(ne), D11],
                [B1.T, D11.T, -gamma * np.eye(nd)],
            ]
        )
        F14 = np.block(
            [
                [A.T @ Sj + Sj @ A, Sj @ B1, C1.T],
                [B1.T @ Sj, -gamma * np.eye(nd), D11.T],
                [C1, D11, -gamma * np.eye(ne)],
            ]
        )
        rates = basis.rate_coefficients(j)
        for N, F, coeffs, sign in ((NR, F13, Rs, -1.0), (NS, F14, Ss, 1.0)):
            for c in rates:
                Fv = F.copy()
                Fv[:nx, :nx] += sign * np.einsum("k,kab->ab", c, coeffs)
                G = N.T @ Fv @ N
                out.append(float(np.linalg.eigvalsh(0.5 * (G + G.T))[-1]) if G.size else -np.inf)
    eye = np.eye(nx)
    for j in range(1 if basis.is_constant else gp.n_points):
        coupling = np.block([[basis.combine(Rs, j), eye], [eye, basis.combine(Ss, j)]])
        out.append(-float(np.linalg.eigvalsh(0.5 * (coupling + coupling.T))[0]))
    return np.array(out)


def _stack(name: str, value, shape: tuple[int, int, int]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise InputError(
            f"{name} must be the {shape[0]} finite coefficient matrices of the basis, shape "
            f"{shape}; got shape {arr.shape}"
        )
    return arr


def _pbh_failures(plant: GeneralizedPlant, tol: float = 1e-9) -> list[str]:
    """Closed-right-half-plane modes that u cannot reach or y cannot see (PBH test)."""
    issues = []
    nx = plant.n_x
    for lam in np.linalg.eigvals(plant.A):
        if lam.real < -tol * max(1.0, abs(lam)):
            continue
        M = plant.A - lam * np.eye(nx)
        scale = max(1.0, float(np.abs(M).max()))
        if np.linalg.matrix_rank(np.hstack([M, plant.B2]), tol=1e-9 * scale) < nx:
            issues.append(f"the mode λ = {lam:.4g} is not stabilizable from u")
        if np.linalg.matrix_rank(np.vstack([M, plant.C2]), tol=1e-9 * scale) < nx:
            issues.append(f"the mode λ = {lam:.4g} is not detectable from y")
    return sorted(set(issues))


def diagnose_infeasible(plants: PlantsLike) -> str:
    """Why no stabilizing controller may exist: the PBH test at every grid point."""
    gp = as_gridded(plants)
    found = []
    for j, plant in enumerate(gp.nominal()):
        found += [f"plants[{j}]: {m}" for m in _pbh_failures(plant)]
    if found:
        return "no stabilizing controller exists: " + "; ".join(found[:6])
    return (
        "(A, B2) is stabilizable and (C2, A) detectable at every grid point, so each point "
        "alone has a stabilizing controller; one quadratic pair (R, S) for all points may "
        "not exist (try a finer region, or a parameter-dependent Lyapunov function)"
    )


@dataclass
class NominalHinfResult:
    """Result of `nominal_hinf`.

    Attributes
    ----------
    gamma : float or None
        Minimum performance level found (induced L2 gain bound, units of e over d).
    R, S : ndarray or None
        The Lyapunov pair in the plant's coordinates; with a basis its coefficients
        R_k, S_k, shape (K, n_x, n_x).
    status : str
        ``"optimal"``; ``"optimal_inaccurate"`` when Clarabel met only its reduced
        tolerances (γ is then not certified as the optimum: a warning is issued);
        ``"verification_failed"`` when the returned (R, S, γ) does not satisfy its own
        LMIs in the plant's coordinates even after raising the margin; or CVXPY's
        failure word (``infeasible``, ``unbounded``, ``solver_error``...).
    success : bool
        `robustlmi.status.is_success` of ``status``.
    message : str
        What happened, including the self-check.
    verified : bool or None
        True if every block of (13)-(15) holds strictly at (R, S, γ), evaluated with
        NumPy in the plant's coordinates (`lmi_max_eigenvalues`): the pair then
        passes its own robust-LMI test at Δ = 0. None when not checked.
    lmi_max_eigenvalues : ndarray or None
        The numbers of that check (all negative when it passes).
    radius_active : bool or None
        True when the feasibility radius bounds the solution (the norm of
        ``(svec R, svec S, γ)`` reaches it): a larger radius may lower γ, and for
        problems whose infimum is not attained it always does.
    margin, radius : float, float or None
        Strictness margin actually used (raised from the requested one when the
        self-check needed it) and feasibility radius.
    scaling : ndarray
        The state scaling used.
    coupling_min_eig : float or None
        Smallest eigenvalue of [[R, I], [I, S]] (distance from the coupling boundary),
        in the scaled coordinates.
    sdp : SDPResult or None
        The raw result of `RobustLMI.solve_nominal`.
    """

    gamma: float | None
    R: np.ndarray | None
    S: np.ndarray | None
    status: str
    success: bool
    message: str
    verified: bool | None = None
    lmi_max_eigenvalues: np.ndarray | None = None
    radius_active: bool | None = None
    margin: float = 0.0
    radius: float | None = None
    scaling: np.ndarray = field(default_factory=lambda: np.ones(0))
    coupling_min_eig: float | None = None
    sdp: SDPResult | None = None


_TOLERANCES = ("tol_gap_abs", "tol_gap_rel", "tol_feas")
_TOLERANCE_LADDER = (1e-9, 1e-8, 3e-8, 1e-7)
"""Clarabel tolerances tried in turn while it stalls short of them (``optimal_inaccurate``):
the optimum's large ‖R‖, ‖S‖ make 1e-9 unreachable on some plants and machines (the F-16 stalls
between 1e-8 and 3e-8 with Clarabel 0.11.1)."""


def _looser(opts: Mapping) -> dict | None:
    """``opts`` with the next tolerance of `_TOLERANCE_LADDER`, or None at its end."""
    now = max(float(opts[key]) for key in _TOLERANCES)
    nxt = [tol for tol in _TOLERANCE_LADDER if tol > now * (1 + 1e-9)]
    return {**opts, **dict.fromkeys(_TOLERANCES, nxt[0])} if nxt else None


_MARGIN_STEPS = 100.0  # factor by which the margin grows when the self-check fails
_MARGIN_MAX = 1e-5  # largest margin tried


def _solve_min_gamma(gp, t, radius, margin, opts, basis=None) -> tuple[SDPResult, HinfLMIs]:
    """min γ subject to (13)-(15) (and the radius): Clarabel on the compiled data.

    Without a radius the compiled affine data go to Clarabel as they are
    (`clarabel_nominal`); with one through CVXPY (`robustlmi.RobustLMI.solve_nominal`, the
    same blocks and margin, and the radius's cone). The two are tested equal.
    """
    lmis = hinf_lmis(gp, None, uncertain=False, scaling=t, basis=basis)
    blocks, names = list(lmis.blocks), list(lmis.names)
    if radius is not None:
        blocks.append(_radius_block(lmis, radius))
        names.append("radius")
    problem = RobustLMI(blocks, names=names)
    if radius is None:
        return clarabel_nominal(problem, lmis.gamma, margin, opts), lmis
    with warnings.catch_warnings():
        # The inaccurate case is reported once, by the caller, with what it means for γ.
        warnings.simplefilter("ignore", InaccurateSolutionWarning)
        sdp = problem.solve_nominal(cp.Minimize(lmis.gamma), margin=margin, solver_options=opts)
    return sdp, lmis


_CLARABEL_STATUS = {  # Clarabel's words as CVXPY (and so robustlmi.status) names them
    "Solved": st.OPTIMAL,
    "AlmostSolved": st.OPTIMAL_INACCURATE,
    "PrimalInfeasible": st.INFEASIBLE,
    "AlmostPrimalInfeasible": st.INFEASIBLE_INACCURATE,
    "DualInfeasible": st.UNBOUNDED,
    "AlmostDualInfeasible": st.UNBOUNDED_INACCURATE,
    "MaxIterations": st.USER_LIMIT,
    "MaxTime": st.USER_LIMIT,
}


def _psd_rows(H: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b)`` of ``-(H[0] + Σ x_i H[i]) - margin I ⪰ 0`` in Clarabel's PSD triangle cone.

    ``s = b - A x`` is the upper triangle of the matrix, column by column, off-diagonal
    entries times √2 (Clarabel's ``PSDTriangleConeT``).
    """
    m = H.shape[-1]
    rows, cols = np.tril_indices(m)
    i, j = cols, rows  # (i, j), i ≤ j, ordered by column j
    w = np.where(i == j, 1.0, np.sqrt(2.0))
    A = H[1:, i, j].T * w[:, None]
    b = -(H[0, i, j] + margin * (i == j)) * w
    return A, b


def _clarabel_settings(opts: Mapping):
    """Clarabel's settings from ``opts`` (InputError for a name or value it refuses)."""
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for key, value in opts.items():
        if key not in CLARABEL_SETTINGS:
            raise InputError(f"solver_options: {key!r} is not a Clarabel setting")
        try:
            setattr(settings, key, value)
        except (TypeError, ValueError) as exc:
            raise InputError(f"solver_options[{key!r}]: {value!r} is not accepted ({exc})") from exc
    return settings


def _objective_vector(aff: AffineLMI, minimize) -> np.ndarray:
    """``q`` with ``qᵀx = minimize(x) - minimize(0)`` in the packing of ``aff`` (zeros for None).

    ``minimize`` is a scalar variable of the blocks or an affine scalar expression of their
    variables (e.g. ``-t`` or ``trace(R) + trace(S)``), read off CVXPY's canonicalisation
    as the blocks are (`robustlmi.affine.canonical_coefficients`).
    """
    q = np.zeros(aff.n)
    if minimize is None:
        return q
    if isinstance(minimize, cp.Variable) and minimize.size == 1:
        slot = next((s for s in aff.slots if s.variable is minimize), None)
        if slot is not None:
            q[slot.start] = 1.0
            return q
    ids = {s.variable.id for s in aff.slots}
    if (minimize.size != 1 or not minimize.is_affine() or minimize.parameters()
            or any(v.id not in ids for v in minimize.variables())):
        raise InputError("minimize must be a scalar affine expression of the blocks' variables "
                         f"(no parameters); got {minimize}")
    coeffs = canonical_coefficients(cp.reshape(minimize, (1, 1), order="F"), aff.slots, [], [])
    return coeffs[0, 1:, 0, 0]


def _least_norm_rows(aff: AffineLMI, least_norm, minimize):
    """``(A, b, q)`` of min ``w`` with ``‖vec least_norm‖₂ ≤ w`` (w appended to x): SOC rows."""
    slot = next((s for s in aff.slots if s.variable is least_norm), None)
    if slot is None or slot.symmetric or minimize is not None:
        raise InputError("least_norm must be a plain (non-symmetric) variable of the blocks, "
                         f"with minimize=None; got {least_norm}")
    size = slot.stop - slot.start
    rows = np.arange(size + 1)
    cols = np.concatenate([[aff.n], np.arange(slot.start, slot.stop)])
    A = sp.csc_matrix((-np.ones(size + 1), (rows, cols)), shape=(size + 1, aff.n + 1))
    q = np.zeros(aff.n + 1)
    q[aff.n] = 1.0
    return A, np.zeros(size + 1), q


def _fixed_values_vector(aff: AffineLMI, fixed: Mapping | None) -> tuple[np.ndarray, np.ndarray]:
    """``(x0, keep)``: the held scalar variables' values in x (zeros elsewhere) and the free
    entries of x."""
    x0, keep = np.zeros(aff.n), np.ones(aff.n, dtype=bool)
    for var, value in (fixed or {}).items():
        slot = next((s for s in aff.slots if s.variable is var), None)
        if slot is None or slot.stop - slot.start != 1:
            raise InputError(f"fixed: {var} is not a scalar variable of the blocks")
        x0[slot.start], keep[slot.start] = float(value), False
    return x0, keep


def _checked_affine(problem: RobustLMI | AffineLMI) -> AffineLMI:
    """The compiled data of ``problem``, after the size guard of a nominal SDP."""
    if isinstance(problem, AffineLMI):
        nnz, nbytes, seconds = limits.sdp_cost(problem, 1, len(problem.sizes))
        check_size(f"nominal SDP: {len(problem.sizes)} LMI blocks (n = {problem.n}), "
                   f"{nnz:.3g} coefficient nonzeros", nbytes=nbytes, seconds=seconds)
        return problem
    problem.check_sdp_size("nominal SDP", 1)
    return problem.compile()


def clarabel_nominal(
    problem: RobustLMI | AffineLMI,
    minimize: cp.Expression | None,
    margin: float,
    opts: Mapping,
    *,
    least_norm: cp.Variable | None = None,
    only: Sequence[int] | None = None,
    fixed: Mapping | None = None,
) -> SDPResult:
    """The blocks of ``problem`` at Δ = 0, each ``≼ -margin I``, solved by Clarabel directly.

    ``problem`` is a `RobustLMI` (compiled here) or its compiled data (an `AffineLMI`
    built in closed form, e.g. `robustlmi.lpv.reconstruction.lmi20_affine`).

    What ``problem.solve_nominal(cp.Minimize(minimize), margin=margin,
    solver_options=opts)`` solves (its size guard first; ``minimize=None``: feasibility),
    without CVXPY's canonicalisation of the compiled data, most of the time of a small
    SDP. ``minimize`` is a scalar variable of the blocks or an affine scalar expression
    of their variables (`_objective_vector`; ``result.value`` then omits its constant
    term). ``least_norm``, a variable of the blocks: minimise ``‖least_norm‖_F`` instead
    (``minimize`` None; a second-order cone, as CVXPY states
    ``cp.Minimize(cp.norm(least_norm, "fro"))``). ``only``: the indices of the blocks
    imposed (default all); ``fixed``: ``{scalar variable: value}`` held at those values
    (folded into the data). Both reuse the problem's one compile. 1 × 1 blocks are
    Clarabel's nonnegative cone. Clarabel's status is mapped as CVXPY maps it; a status
    without a solution is a failure (``success`` False).
    """
    t0 = time.perf_counter()
    settings = _clarabel_settings(opts)
    aff = _checked_affine(problem)
    chosen = range(len(aff.coeffs)) if only is None else list(only)
    parts = [_psd_rows(aff.coeffs[i][0], margin) for i in chosen]
    A = sp.csc_matrix(np.vstack([a for a, _ in parts]))
    b = np.concatenate([v for _, v in parts])
    q = _objective_vector(aff, minimize)
    cones = [clarabel.NonnegativeConeT(1) if m == 1 else clarabel.PSDTriangleConeT(m)
             for m in (aff.sizes[i] for i in chosen)]
    x0, keep = _fixed_values_vector(aff, fixed)
    if least_norm is not None:
        A_soc, b_soc, q = _least_norm_rows(aff, least_norm, minimize)
        A = sp.vstack([sp.hstack([A, sp.csc_matrix((A.shape[0], 1))]), A_soc], format="csc")
        b = np.concatenate([b, b_soc])
        cones.append(clarabel.SecondOrderConeT(A_soc.shape[0]))
        x0, keep = np.append(x0, 0.0), np.append(keep, True)
    b = b - A @ x0  # s = b - A (x0 + x_free)
    A, q = A[:, np.flatnonzero(keep)].tocsc(), q[keep]
    result = SDPResult(method="nominal", status="", success=False, message="", value=None,
                       n_scenarios=1, n_blocks=len(cones))
    t1 = time.perf_counter()
    result.compile_time = t1 - t0
    solution = clarabel.DefaultSolver(sp.csc_matrix((q.size, q.size)), q, A, b, cones,
                                      settings).solve()
    result.solve_time = time.perf_counter() - t1
    result.status = _CLARABEL_STATUS.get(str(solution.status), st.SOLVER_ERROR)
    result.iterations = int(solution.iterations)
    result.success = st.is_success(result.status)
    if not result.success:
        result.message = f"nominal: {result.status} (Clarabel: {solution.status}); no solution"
        return result
    x0[keep] = np.asarray(solution.x, dtype=float)
    result.x = x0[: aff.n]
    result.value = float(solution.obj_val)
    result.variables = unpack_values(aff.slots, result.x)
    result.message = f"nominal: {result.status}, {result.n_blocks} LMI blocks"
    return result


def solve_psd(
    blocks: list | RobustLMI | AffineLMI,
    minimize: cp.Expression | None,
    opts: Mapping,
    what: str,
    *,
    least_norm: cp.Variable | None = None,
    only: Sequence[int] | None = None,
    fixed: Mapping | None = None,
    through_cvxpy: bool = False,
) -> tuple[str, dict | None]:
    """``(status, {variable: value} or None)`` of min ``minimize`` subject to PSD ``blocks``.

    Clarabel on the compiled blocks (`clarabel_nominal`, margin 0; ``least_norm``,
    ``only``, ``fixed`` as there; a `RobustLMI` is compiled once for all its solves; an
    `AffineLMI` is used as it is), or,
    with ``through_cvxpy``, the same problem through CVXPY (the path this replaced, for
    the tests; ``fixed`` as equality constraints). The values are None unless the status
    is a success.

    Raises
    ------
    SolverError
        If Clarabel fails (naming ``what``), on both paths.
    """
    problem = blocks if isinstance(blocks, RobustLMI | AffineLMI) else None
    if through_cvxpy:
        if isinstance(blocks, AffineLMI):
            raise InputError("through_cvxpy needs the CVXPY blocks; got compiled data")
        chosen = list(blocks.blocks if problem is not None else blocks)
        chosen = chosen if only is None else [chosen[i] for i in only]
        chosen += [var == value for var, value in (fixed or {}).items()]
        objective = cp.norm(least_norm, "fro") if least_norm is not None else minimize
        cvx = cp.Problem(cp.Minimize(0 if objective is None else objective), chosen)
        quiet_solve(cvx, {"solver": cp.CLARABEL, **opts}, what)
        ok = st.is_success(cvx.status)
        return cvx.status, {v: v.value for v in cvx.variables()} if ok else None
    sdp = clarabel_nominal(problem or RobustLMI(blocks), minimize, 0.0, opts,
                           least_norm=least_norm, only=only, fixed=fixed)
    if sdp.status == st.SOLVER_ERROR:
        raise SolverError(f"Clarabel failed on the {what}: {sdp.message}")
    return sdp.status, sdp.variables if sdp.success else None


def quiet_solve(problem: cp.Problem, opts: dict, what: str) -> None:
    """Solve with CVXPY, its status left to the caller: no raw "Solution may be inaccurate".

    CVXPY's generic warning is dropped because every caller reads ``problem.status``
    (``optimal_inaccurate`` included) and checks the point it uses; `hinfsyn`
    reports an inaccurate optimum with its own warning and advice.

    Raises
    ------
    SolverError
        If Clarabel fails (naming ``what``).
    """
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "Solution may be inaccurate", UserWarning)
            problem.solve(**opts)
    except cp.error.SolverError as exc:
        raise SolverError(f"Clarabel failed on the {what}: {exc}") from exc


def _failure_message(gp, sdp: SDPResult) -> str:
    """What a failed min-γ SDP says, with the likely reason and what to try."""
    why = diagnose_infeasible(gp)
    if not why.startswith("no stabilizing") and not sdp.status.startswith(st.INFEASIBLE):
        why = "try the radius (radius=1e4) or hinfsyn, which conditions the problem first"
    return f"min γ subject to (13)-(15): {sdp.status}. {sdp.message.rstrip('.')}. {why}"


def nominal_hinf(
    plants: PlantsLike,
    *,
    radius: float | None = 1e4,
    margin: float = 1e-9,
    scale: bool = True,
    solver_options: Mapping | None = None,
    verify: bool = True,
    basis: LyapunovBasis | None = None,
) -> NominalHinfResult:
    """Minimum γ subject to LMIs (13)-(15) at Δ = 0 (Clarabel), checked in the plant's coordinates.

    Any plant is accepted: D11 ≠ 0, D22 ≠ 0, D12 and D21 of any rank. For the
    controller, its closed-loop check and the conditioning a near-optimal design
    needs, use `robustlmi.lpv.hinfsyn`, which calls this function.

    Parameters
    ----------
    plants : GriddedPlant, GeneralizedPlant, UncertainPlant, control.StateSpace or sequence
        The gridded plant (see `robustlmi.lpv.as_gridded`); uncertain plants are
        taken at Δ = 0.
    radius : float or None
        Feasibility radius: ``‖(svec R, svec S, γ)‖₂ ≤ radius`` in the plant's
        coordinates, like LMI Lab's (the paper's 10⁴ gave γ = 48.47). None = unbounded (the
        SDP then goes to Clarabel directly from the compiled data: `clarabel_nominal`).
    margin : float
        Strictness margin of the LMIs (in the scaled coordinates). When the returned
        (R, S, γ) fails the self-check (the solver's tolerance exceeded the margin),
        the SDP is solved again with the margin raised 100-fold, up to 1e-5.
    scale : bool
        Balance the states first (`robustlmi.lpv.state_scaling`); R, S are
        returned unscaled.
    solver_options : mapping, optional
        Clarabel settings, merged over `DEFAULT_SOLVER_OPTIONS`. Without explicit
        tolerances, a solve that stalls short of them (``optimal_inaccurate``) is repeated
        with the tolerances loosened step by step (1e-8, 3e-8, 1e-7); the message says so.
    verify : bool
        Check every block of (13)-(15) at the returned (R, S, γ) with NumPy in the
        plant's coordinates (`lmi_max_eigenvalues`), raising the margin until it
        passes. With the defaults the returned pair passes its own robust-LMI test at Δ = 0.
    basis : LyapunovBasis, optional
        A parameter-dependent pair with rate bounds (`robustlmi.lpv.lyapunov_basis`);
        R and S are then returned as their coefficients, shape (K, n_x, n_x).

    Returns
    -------
    NominalHinfResult
    """
    gp = as_gridded(plants)
    nominal = gp.nominal()
    if radius is not None:
        radius = positive_float("radius", radius)
    margin = float(margin)
    if not np.isfinite(margin) or margin < 0:
        raise InputError(f"margin must be a number >= 0; got {margin!r}")
    t = state_scaling(gp) if scale else np.ones(nominal[0].n_x)
    opts = {**DEFAULT_SOLVER_OPTIONS, **dict(solver_options or {})}
    loosen = not any(key in (solver_options or {}) for key in _TOLERANCES)
    notes: list[str] = []
    while True:
        sdp, lmis = _solve_min_gamma(gp, t, radius, margin, opts, basis)
        looser = _looser(opts) if loosen and sdp.status == st.OPTIMAL_INACCURATE else None
        if looser is not None:
            notes.append(
                f"Clarabel stalled short of tolerance {opts['tol_gap_rel']:.0e} "
                f"(optimal_inaccurate): solved again at {looser['tol_gap_rel']:.0e}"
            )
            opts = looser
            continue
        result = _nominal_result(gp, sdp, lmis, margin, radius, t)
        if not sdp.success or not verify:
            break
        lam = lmi_max_eigenvalues(gp, result.R, result.S, result.gamma, basis=basis)
        result.lmi_max_eigenvalues = lam
        result.verified = bool(np.all(lam < 0))
        if result.verified or margin >= _MARGIN_MAX:
            break
        worst = int(np.argmax(lam))
        notes.append(
            f"with margin {margin:.0e} the solution violated {lmis.names[worst]} by "
            f"{lam[worst]:.2g} in the plant's coordinates (solver tolerance): solved again"
        )
        margin = min(_MARGIN_MAX, max(margin, 1e-12) * _MARGIN_STEPS)
    if not sdp.success:
        result.message = _failure_message(gp, sdp)
        return result
    notes.insert(
        0,
        f"γ = {result.gamma:.8g}, ‖R‖ = {_norm2(result.R):.3g}, ‖S‖ = {_norm2(result.S):.3g}",
    )
    if sdp.status != st.OPTIMAL:
        notes.append(
            "Clarabel reached only its reduced tolerances (optimal_inaccurate): γ is an "
            "estimate, not a certified optimum"
        )
        warnings.warn(
            f"nominal_hinf: optimal_inaccurate, γ = {result.gamma:.8g} is not certified",
            InaccurateSolutionWarning,
            stacklevel=2,
        )
    if result.radius_active:
        notes.append(
            "the feasibility radius is active: a larger radius (or None) may give a lower γ"
        )
    if result.verified is True:
        notes.append(f"self-check passed: (13)-(15) hold strictly at γ (margin {margin:.0e})")
    elif result.verified is False:
        notes.append(
            "self-check FAILED: (R, S) violates (13)-(15) at γ in the plant's coordinates by "
            f"{float(np.max(result.lmi_max_eigenvalues)):.3g}"
        )
        result.status = st.VERIFICATION_FAILED
        result.success = False
    result.message = "; ".join(notes)
    return result


def _norm2(M: np.ndarray) -> float:
    """Spectral norm of a matrix, or the largest over a stack of coefficients."""
    return float(np.max(np.linalg.norm(np.reshape(M, (-1, *M.shape[-2:])), 2, axis=(1, 2))))


def _nominal_result(gp, sdp, lmis, margin, radius, t) -> NominalHinfResult:
    result = NominalHinfResult(
        gamma=None,
        R=None,
        S=None,
        status=sdp.status,
        success=sdp.success,
        message=sdp.message,
        margin=margin,
        radius=radius,
        scaling=t,
        sdp=sdp,
    )
    if not sdp.success:
        return result
    gamma = float(sdp.variables[lmis.gamma])
    Rt, St = lmis.values(sdp.variables)
    result.gamma = gamma
    result.R, result.S = lmis.unscale(Rt, St)
    nx = Rt.shape[-1]
    if lmis.basis is None:
        pairs = [(Rt, St)]
    else:
        pairs = list(zip(lmis.basis.at_points(Rt), lmis.basis.at_points(St), strict=True))
    result.coupling_min_eig = min(
        float(np.linalg.eigvalsh(np.block([[r, np.eye(nx)], [np.eye(nx), q]]))[0]) for r, q in pairs
    )
    if radius is not None:
        iu = np.triu_indices(nx)
        x = np.concatenate(
            [
                np.reshape(result.R, (-1, nx, nx))[:, iu[0], iu[1]].ravel(),
                np.reshape(result.S, (-1, nx, nx))[:, iu[0], iu[1]].ravel(),
                [gamma],
            ]
        )
        result.radius_active = bool(np.linalg.norm(x) >= radius * (1 - 1e-3))
    return result


@dataclass(frozen=True)
class _Structure:
    """What `HinfRobustLMI` needs to assemble (13)-(15) (see
    `robustlmi.lpv.assembly`)."""

    lmis: HinfLMIs
    basis: LyapunovBasis
    points: tuple[tuple[Mapping, Mapping, tuple, np.ndarray, np.ndarray], ...]


def _structure(gp, lmis: HinfLMIs) -> _Structure:
    """The nominal matrices, Δ and φ terms (by uncertainty parameter) and null-space bases of
    every grid point, exactly as `hinf_lmis` states them."""
    p = 0 if lmis.delta is None else lmis.delta.size
    which = dict(zip((_term_key(t) for t in _distinct_terms(gp)) if p else (), lmis.phi,
                     strict=True))
    t = lmis.scaling
    points = []
    for plant in gp.plants:
        nom = scaled_matrices((plant.nominal if p else plant.at_zero()).matrices(), t)
        NR, NS = null_space_bases(GeneralizedPlant(**nom))
        terms = [((lmis.delta, k), scaled_matrices(raw, t))
                 for k, raw in enumerate(plant.deltas[:p])]
        if p:
            terms += [((which[_term_key(term)], 0), scaled_matrices(term.coefficients, t))
                      for term in plant.nonaffine]
        points.append((nom, tuple(terms), NR, NS))
    return _Structure(lmis, _checked_basis(lmis.basis, gp), tuple(points))


class HinfRobustLMI(RobustLMI):
    """The `RobustLMI` of (13)-(15) whose `compile` assembles the affine
    data from the plant matrices (`robustlmi.lpv.assembly`) instead of reading them off
    CVXPY: the same `AffineLMI` (blocks, variable packing, φ order), in a
    fraction of the time when the plant has many uncertain scalars.  Everything else (the
    CVXPY blocks, the deterministic solves) is the RobustLMI's.

    Parameters
    ----------
    blocks, uncertainty, names
        As for `RobustLMI` (the blocks of `hinf_lmis`).
    structure : _Structure
        The grid points' data (built by `robust_hinf_problem`).
    """

    def __init__(self, blocks, uncertainty=None, *, names=None, structure: _Structure) -> None:
        super().__init__(blocks, uncertainty, names=names)
        self._structure = structure
        self._assembled: tuple[float, AffineLMI] | None = None

    def compile(self) -> AffineLMI:
        """The affine data of (13)-(15) at the current γ, assembled from the plant matrices
        (cached until ``gamma.value`` changes); equal to the generic
        `robustlmi.RobustLMI.compile` of the same blocks to rounding."""
        gamma = positive_float("gamma", self._structure.lmis.gamma.value)
        if self._assembled is None or self._assembled[0] != gamma:
            coeffs = _assemble(self._structure, gamma, self.slots, self.uncertainty)
            self._assembled = gamma, AffineLMI(coeffs, self.slots, self.uncertainty, self.names)
        return self._assembled[1]

    def compile_generic(self) -> AffineLMI:
        """The generic compile through CVXPY (`robustlmi.RobustLMI.compile`), for checks."""
        return super().compile()


def _assemble(structure: _Structure, gamma: float, slots, unc) -> list[np.ndarray]:
    """Every block's coefficients (n_phi, n + 1, m, m), in `hinf_lmis`'s block order."""
    lmis, basis = structure.lmis, structure.basis
    column, start = {}, 1
    for param in unc.parameters:
        column[param] = start
        start += param.size
    where = {s.variable: (s.start, s.stop) for s in slots}
    n, n_phi = slots[-1].stop, unc.n_phi
    slots_r = [where.get(v) for v in lmis.Rs]
    slots_s = [where.get(v) for v in lmis.Ss]
    check_size(f"compile: {len(lmis.blocks)} blocks, n = {n}, {n_phi - 1} uncertain scalars",
               nbytes=16.0 * n_phi * (n + 1) * sum(b.args[0].shape[0] ** 2 for b in lmis.blocks))
    coeffs = []
    for j, (nom, terms, NR, NS) in enumerate(structure.points):
        point = asm.PointData(nom, [(column[par] + k, raw) for (par, k), raw in terms], NR, NS)
        rates = basis.rate_coefficients(j)
        for lmi, sl in (("13", slots_r), ("14", slots_s)):
            coeffs += asm.lmi_blocks(point, gamma, basis.values[j], rates, sl, n, n_phi, lmi)
    nx = lmis.R.shape[0]
    for j in range(1 if basis.is_constant else basis.n_points):
        coeffs.append(asm.coupling_block(basis.values[j], slots_r, slots_s, nx, n, n_phi))
    return [0.5 * (c + np.swapaxes(c, -1, -2)) for c in coeffs]


def interior_affine(gp, lmis: HinfLMIs, bound: float, t: cp.Variable) -> AffineLMI:
    """The compiled data of the interior-pair SDP's blocks, assembled from the plant matrices.

    The blocks of `robustlmi.lpv.design._interior_pair` at the fixed γ of ``lmis`` (from
    `hinf_lmis` on ``gp``, no Δ), in its order: (13) and (14) ⪰ t I at every point (and
    rate vertex), ``[[R(ρ_j), c I], [c I, S(ρ_j)]] ⪰ 0`` with ``c = 1 + 10 t`` for every
    pair, ``R(ρ_j), S(ρ_j) ≼ bound I``, then ``t ≤ 1``; x = (R or R_k, S or S_k, t). (13)
    and (14) come from `_assemble` (`robustlmi.lpv.assembly`), the rest in closed form:
    the same data as `robustlmi.RobustLMI.compile` of the CVXPY blocks, without CVXPY.
    """
    structure = _structure(gp, lmis)
    slots = variable_slots([*lmis.Rs, *lmis.Ss, t])
    unc = UncertaintySet(None)
    n, nx, col = slots[-1].stop, lmis.R.shape[0], slots[-1].start + 1  # col: t's column
    where = {s.variable: (s.start, s.stop) for s in slots}
    slots_r, slots_s = [where[v] for v in lmis.Rs], [where[v] for v in lmis.Ss]
    hinf = _assemble(structure, float(lmis.gamma.value), slots, unc)
    margins = [c for c, name in zip(hinf, lmis.names, strict=True) if not name.startswith("(15)")]
    for c in margins:
        c[0, col] += np.eye(c.shape[-1])  # -(13) + t I ≼ 0
    weights = [[1.0]] if lmis.basis is None else list(structure.basis.values)
    swap = np.block([[np.zeros((nx, nx)), np.eye(nx)], [np.eye(nx), np.zeros((nx, nx))]])
    couplings, bounds = [], []
    for w in weights:
        block = asm.coupling_block(np.asarray(w, float), slots_r, slots_s, nx, n, 1)
        block[0, col] = -COUPLING_WEIGHT * swap
        couplings.append(block)
        for part in (slice(None, nx), slice(nx, None)):  # R(ρ_j) - bound I, S(ρ_j) - bound I
            M = -block[:, :, part, part].copy()
            M[0, col] = 0.0
            M[0, 0] = -bound * np.eye(nx)
            bounds.append(M)
    last = np.zeros((1, n + 1, 1, 1))
    last[0, 0], last[0, col] = -1.0, 1.0  # t - 1 ≤ 0
    coeffs = margins + couplings + bounds + [last]
    names = [f"interior block {b}" for b in range(len(coeffs))]
    return AffineLMI(coeffs, slots, unc, names)


COUPLING_WEIGHT = 10.0
"""Relative coupling margin c - 1 per unit of LMI margin t of the interior pair (c = 1 + 10 t)."""


@dataclass
class RobustHinfProblem:
    """Fixed-γ robust feasibility problem (13)-(15) in (R, S) only.

    Attributes
    ----------
    problem : RobustLMI
        The robust LMI blocks; decision vector x = (svec R, svec S) of length
        n = n_x² + n_x, or (svec R_1, ..., svec R_K, svec S_1, ..., svec S_K) of length
        K (n_x² + n_x) with a basis of K functions.
    R, S : cvxpy.Variable
        The Lyapunov variables (plant coordinates: no scaling, so that x and an
        ellipsoid radius mean the same as in the paper); the first coefficients R_1, S_1
        with a basis.
    gamma : cvxpy.Parameter
        The fixed performance level; change ``gamma.value`` to re-use the problem.
    delta : cvxpy.Parameter or None
        The uncertain scalars Δ, shape (p,).
    Rs, Ss : tuple of cvxpy.Variable
        Every coefficient (one each without a basis).
    basis : LyapunovBasis or None
        The basis and rate bounds (None: constant R, S).
    """

    problem: RobustLMI
    R: cp.Variable
    S: cp.Variable
    gamma: cp.Parameter
    delta: cp.Parameter | None
    Rs: tuple = ()
    Ss: tuple = ()
    basis: LyapunovBasis | None = None

    @property
    def n(self) -> int:
        """Number of decision variables (K (n_x² + n_x); K = 1 without a basis)."""
        return self.problem.compile().n

    def x0(self, nominal: NominalHinfResult | tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """Pack a nominal solution (a `NominalHinfResult` or ``(R, S)``) into x.

        With a basis, R and S are the coefficient stacks, shape (K, n_x, n_x).
        """
        if isinstance(nominal, NominalHinfResult):
            if nominal.R is None or nominal.S is None:
                raise InputError(f"nominal has no solution (status {nominal.status!r})")
            R, S = nominal.R, nominal.S
        else:
            R, S = nominal
        if self.basis is None:
            return self.problem.compile().pack({self.R: np.asarray(R), self.S: np.asarray(S)})
        K, nx = self.basis.K, self.R.shape[0]
        R = _stack("R", R, (K, nx, nx))
        S = _stack("S", S, (K, nx, nx))
        values = {v: R[k] for k, v in enumerate(self.Rs)} | {v: S[k] for k, v in enumerate(self.Ss)}
        return self.problem.compile().pack(values)

    def unpack(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(R, S)`` from a decision vector x (coefficient stacks with a basis)."""
        values = self.problem.compile().unpack(x)
        if self.basis is None:
            return values[self.R], values[self.S]
        return np.stack([values[v] for v in self.Rs]), np.stack([values[v] for v in self.Ss])


def robust_hinf_problem(
    plants: PlantsLike,
    gamma: float,
    uncertainty: Distribution | Mapping | None = None,
    *,
    basis=None,
    rate_bounds=None,
) -> RobustHinfProblem:
    """Build the fixed-γ robust feasibility problem (13)-(15) for the ellipsoid algorithm.

    Parameters
    ----------
    plants : GriddedPlant, GeneralizedPlant, UncertainPlant or sequence of them
        The uncertain gridded plant.
    gamma : float
        Performance level (> 0).
    uncertainty : Distribution or mapping, optional
        Distribution of Δ (e.g. ``rl.Uniform(-1, 1)``, broadcast to shape (p,)),
        or a mapping ``{"delta": distribution}``. Required when the plant is uncertain.
    basis : None, sequence of (value_fn, gradient_fn) or LyapunovBasis
        A parameter-dependent pair as in `robustlmi.lpv.hinfsyn`: the blocks are
        (13)/(14) at every grid point and rate vertex and (15) at every grid point, and
        the decision vector grows to K (n_x² + n_x).
    rate_bounds : None or array_like, shape (s, 2)
        One ``(low, high)`` per scheduling variable (with a varying basis).

    Returns
    -------
    RobustHinfProblem
    """
    gp = as_gridded(plants)
    gamma = positive_float("gamma", gamma)
    if not isinstance(basis, LyapunovBasis) and (basis is not None or rate_bounds is not None):
        basis = lyapunov_basis(basis, rate_bounds, gp.points, gp.names)
        if basis.functions == ():
            basis = None  # only rate bounds: the constant pair does not see them
    lmis = hinf_lmis(gp, gamma, uncertain=True, basis=basis)
    mapping = None
    if lmis.delta is not None:
        if isinstance(uncertainty, Mapping):
            if set(uncertainty) != {"delta"}:
                raise InputError(
                    f"uncertainty mapping must have the single key 'delta'; got {list(uncertainty)}"
                )
            uncertainty = uncertainty["delta"]
        if not isinstance(uncertainty, Distribution):
            raise InputError(
                f"uncertainty must be a distribution of the {gp.n_delta} uncertain scalars "
                f"(e.g. rl.Uniform(-1, 1)); got {type(uncertainty).__name__}"
            )
        mapping = {lmis.delta: uncertainty, **lmis.derived}
    elif uncertainty is not None:
        raise InputError("uncertainty was given but the plants have no uncertain scalars")
    problem = HinfRobustLMI(lmis.blocks, mapping, names=lmis.names,
                            structure=_structure(gp, lmis))
    return RobustHinfProblem(
        problem, lmis.R, lmis.S, lmis.gamma, lmis.delta, lmis.Rs, lmis.Ss, lmis.basis
    )
