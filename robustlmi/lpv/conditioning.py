"""Coordinates in which the synthesis LMIs are well conditioned, and the way back.

Plants that users bring mix time scales (poles from 0.01 to 1,000 rad/s) and units (an
output entry of 9,900 beside ones of 10⁻⁵); an SDP solver stated on such data stops short
of the optimum or fails. None of the changes below alters the problem:

* **State coordinates** ``x = T x̃``: the plant becomes ``(T⁻¹AT, T⁻¹B, CT)`` and the
  Lyapunov pair ``R = T R̃ Tᵀ``, ``S = T⁻ᵀ S̃ T⁻¹`` (LMIs (13)-(15) are congruences of each
  other). `state_scaling` balances the plant data (diagonal T, Osborne's
  iteration); `balancing_transform` makes a known pair (R, S) equal and diagonal,
  ``R̃ = S̃ = Σ`` (as in balanced truncation), which keeps near-optimal pairs of singular
  problems, where R → 0 or S → ∞ along some directions, within a solver's range.
* **Controls and measurements** ``u = S_u ũ``, ``y = S_y ỹ`` (diagonal): the null spaces
  in (13)-(14) do not change; the controller is mapped back by ``B_k S_y⁻¹``,
  ``S_u C_k``, ``S_u D_k S_y⁻¹``.
* **Performance channel** ``d = s_d d̃``, ``e = s_e ẽ`` with ``s_d s_e = 1`` so that the
  pair (R, S) is unchanged while ``γ̃ = γ s_d / s_e``: the level is brought to about 1.

`Conditioning` holds the three and maps plants, pairs, levels and controllers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .plant import GeneralizedPlant, GriddedPlant, NonAffineTerm, UncertainPlant


def state_scaling(plants: GriddedPlant, *, sweeps: int = 30) -> np.ndarray:
    """Diagonal state scaling ``x = diag(t) x̃`` that balances the plant data.

    One scaling serves every grid point (R and S are shared). Each t_i is chosen,
    Osborne-style as in MATLAB's ``ssbal``, so that the i-th row of
    ``[A B]`` and the i-th column of ``[A; C]`` have equal 1-norms in the sum of
    ``|·|`` over the grid points and the Δ coefficients. Powers of two avoid rounding.

    Parameters
    ----------
    plants : GriddedPlant
        The plants.
    sweeps : int
        Number of balancing sweeps.

    Returns
    -------
    ndarray, shape (n_x,)
        The diagonal of the scaling (dimensionless).
    """
    nx = plants.plants[0].nominal.n_x
    absA = np.zeros((nx, nx))
    absB = np.zeros((nx, 0))
    absC = np.zeros((0, nx))
    for plant in plants.plants:
        terms = [
            plant.nominal.matrices(),
            *plant.deltas,
            *(t.coefficients for t in plant.nonaffine),
        ]
        a = sum(np.abs(t["A"]) for t in terms if "A" in t)
        b = sum(
            np.abs(
                np.hstack([t.get("B1", 0 * plant.nominal.B1), t.get("B2", 0 * plant.nominal.B2)])
            )
            for t in terms
        )
        c = sum(
            np.abs(
                np.vstack([t.get("C1", 0 * plant.nominal.C1), t.get("C2", 0 * plant.nominal.C2)])
            )
            for t in terms
        )
        absA = absA + a
        absB = b if absB.size == 0 else absB + b
        absC = c if absC.size == 0 else absC + c
    np.fill_diagonal(absA, 0.0)
    t = np.ones(nx)
    for _ in range(sweeps):
        changed = False
        for i in range(nx):
            As = absA * t[None, :] / t[:, None]
            row = As[i].sum() + (absB[i].sum() / t[i] if absB.size else 0.0)
            col = As[:, i].sum() + (absC[:, i].sum() * t[i] if absC.size else 0.0)
            if row <= 0 or col <= 0:
                continue
            f = 2.0 ** np.round(0.5 * np.log2(row / col))
            if f != 1.0:
                t[i] *= f
                changed = True
        if not changed:
            break
    # Bound the dynamic range: a scaling beyond 1e±8 would itself cost accuracy.
    return np.clip(t, 2.0**-27, 2.0**27)


def scaled_matrices(matrices: Mapping[str, np.ndarray], t: np.ndarray) -> dict[str, np.ndarray]:
    """Plant matrices (or Δ coefficients) in the coordinates ``x = diag(t) x̃``."""
    out = {}
    for name, value in matrices.items():
        if name == "A":
            out[name] = value * t[None, :] / t[:, None]
        elif name in ("B1", "B2"):
            out[name] = value / t[:, None]
        elif name in ("C1", "C2"):
            out[name] = value * t[None, :]
        else:
            out[name] = value
    return out


def balancing_transform(R: np.ndarray, S: np.ndarray) -> np.ndarray:
    """T with ``T⁻¹ R T⁻ᵀ = Tᵀ S T = Σ`` diagonal (R, S symmetric positive definite).

    Raises
    ------
    InputError
        If R or S is not positive definite.
    """
    for name, M in (("R", R), ("S", S)):
        if np.linalg.eigvalsh(0.5 * (M + M.T))[0] <= 0:
            raise InputError(f"{name} must be positive definite to balance the pair")
    L = np.linalg.cholesky(0.5 * (R + R.T))  # R = L Lᵀ
    M = L.T @ S @ L
    w, U = np.linalg.eigh(0.5 * (M + M.T))  # Lᵀ S L = U Σ² Uᵀ
    sigma = np.sqrt(np.maximum(w, np.finfo(float).tiny))
    return (L @ U) / np.sqrt(sigma)[None, :]


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + np.swapaxes(M, -1, -2))


def _pow2(v: np.ndarray) -> np.ndarray:
    v = np.where(v > 0, v, 1.0)
    return 2.0 ** np.round(np.log2(v))


@dataclass(frozen=True)
class Conditioning:
    """Coordinates ``x = T x̃``, ``u = S_u ũ``, ``y = S_y ỹ``, ``d = d̃ / s_e``, ``e = s_e ẽ``.

    Attributes
    ----------
    T : ndarray, shape (n_x, n_x)
        State transformation (invertible).
    su, sy : ndarray, shapes (n_u,), (n_y,)
        Diagonals of S_u and S_y.
    gamma_scale : float
        ``s_e`` with ``s_d = 1/s_e``: the conditioned level is ``γ̃ = γ / s_e²``.
    """

    T: np.ndarray
    su: np.ndarray
    sy: np.ndarray
    gamma_scale: float = 1.0

    @property
    def Tinv(self) -> np.ndarray:
        """T⁻¹."""
        return np.linalg.inv(self.T)

    def matrices(self, m: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Plant matrices (or Δ coefficients, by linearity) in the new coordinates."""
        T, Ti = self.T, self.Tinv
        su, sy = self.su, self.sy
        se = self.gamma_scale
        sd = 1.0 / se
        rules = {
            "A": lambda v: Ti @ v @ T,
            "B1": lambda v: Ti @ v * sd,
            "B2": lambda v: Ti @ v * su[None, :],
            "C1": lambda v: v @ T / se,
            "C2": lambda v: (v @ T) / sy[:, None],
            "D11": lambda v: v * (sd / se),
            "D12": lambda v: v * su[None, :] / se,
            "D21": lambda v: v * sd / sy[:, None],
            "D22": lambda v: v * su[None, :] / sy[:, None],
        }
        return {name: rules[name](np.asarray(v, dtype=float)) for name, v in m.items()}

    def plant(self, plant: GeneralizedPlant) -> GeneralizedPlant:
        """The plant in the new coordinates (signal names kept)."""
        return plant.replace(**self.matrices(plant.matrices()))

    def gridded(self, gp: GriddedPlant) -> GriddedPlant:
        """Every grid point's plant (and its Δ coefficients) in the new coordinates."""
        plants = [
            UncertainPlant(
                self.plant(p.nominal),
                [self.matrices(c) for c in p.deltas],
                [NonAffineTerm(t.fn, self.matrices(t.coefficients), t.bounds) for t in p.nonaffine],
            )
            for p in gp.plants
        ]
        return GriddedPlant(gp.points, plants, gp.names)

    def pair_to_original(self, R_t: np.ndarray, S_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R, S) in the plant's coordinates from the conditioned (R̃, S̃) (or stacks of them)."""
        T, Ti = self.T, self.Tinv
        R = T @ R_t @ T.T
        S = Ti.T @ S_t @ Ti
        return _sym(R), _sym(S)

    def pair_to_conditioned(self, R: np.ndarray, S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R̃, S̃) from the plant's (R, S) (or stacks of them: coefficients of a basis)."""
        T, Ti = self.T, self.Tinv
        R_t = Ti @ R @ Ti.T
        S_t = T.T @ S @ T
        return _sym(R_t), _sym(S_t)

    def gamma_to_original(self, gamma_t: float) -> float:
        """γ from the conditioned level γ̃."""
        return float(gamma_t) * self.gamma_scale**2

    def gamma_to_conditioned(self, gamma: float) -> float:
        """γ̃ from the plant's level γ."""
        return float(gamma) / self.gamma_scale**2

    def controller_to_original(self, Ak, Bk, Ck, Dk):
        """Controller matrices acting on the plant's own y and u."""
        su, sy = self.su, self.sy
        return Ak, Bk / sy[None, :], su[:, None] * Ck, su[:, None] * Dk / sy[None, :]

    def factors_to_original(
        self, M_t: np.ndarray, N_t: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Factors ``M Nᵀ = I - R S`` in the plant's coordinates from ``M̃ Ñᵀ = I - R̃ S̃``."""
        return self.T @ M_t, self.Tinv.T @ N_t

    @classmethod
    def identity(cls, nx: int, nu: int, ny: int) -> Conditioning:
        """No change of coordinates."""
        return cls(np.eye(nx), np.ones(nu), np.ones(ny), 1.0)

    @classmethod
    def build(
        cls,
        gp: GriddedPlant,
        T: np.ndarray,
        gamma: float | None = None,
    ) -> Conditioning:
        """State transformation ``T``, control/measurement channels normalised after it.

        ``S_u`` makes the columns of ``[T⁻¹B2; D12]`` and ``S_y`` the rows of
        ``[C2 T, D21]`` of unit size (largest over the grid, powers of two); a level
        ``gamma`` (e.g. a first estimate of the optimum) sets ``s_e = √γ``.
        """
        Ti = np.linalg.inv(T)
        nom = gp.nominal()
        bu = np.max([np.linalg.norm(np.vstack([Ti @ p.B2, p.D12]), axis=0) for p in nom], axis=0)
        cy = np.max([np.linalg.norm(np.hstack([p.C2 @ T, p.D21]), axis=1) for p in nom], axis=0)
        scale = 1.0 if gamma is None or not np.isfinite(gamma) or gamma <= 0 else np.sqrt(gamma)
        return cls(np.array(T, dtype=float), 1.0 / _pow2(bu), _pow2(cy), float(scale))


def diagonal(t: np.ndarray) -> np.ndarray:
    """The matrix diag(t) (a state scaling as a transformation T)."""
    return np.diag(np.asarray(t, dtype=float))
