"""Generalized plants for induced-L2 (H-infinity) synthesis, eq. (11) of the paper.

A :class:`GeneralizedPlant` holds the nine matrices of

    x' = A x  + B1 d  + B2 u
    e  = C1 x + D11 d + D12 u
    y  = C2 x + D21 d + D22 u

with ``x`` the state (n_x), ``d`` the disturbance (n_d), ``u`` the control (n_u),
``e`` the controlled output (n_e) and ``y`` the measurement (n_y).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._checks import as_matrix
from ..errors import InputError


@dataclass(frozen=True, eq=False)
class GeneralizedPlant:
    """State-space data of a generalized plant (eq. 11).

    Parameters
    ----------
    A, B1, B2, C1, C2, D11, D12, D21, D22 : array_like
        The partitioned state-space matrices; shapes are checked against each
        other and a mismatch names the matrix and the expected shape.
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray

    def __post_init__(self) -> None:
        A = as_matrix("A", self.A, (None, None))
        nx = A.shape[0]
        if A.shape[1] != nx:
            raise InputError(f"A must be square; got shape {A.shape}")
        B1 = as_matrix("B1", self.B1, (nx, None))
        B2 = as_matrix("B2", self.B2, (nx, None))
        C1 = as_matrix("C1", self.C1, (None, nx))
        C2 = as_matrix("C2", self.C2, (None, nx))
        nd, nu, ne, ny = B1.shape[1], B2.shape[1], C1.shape[0], C2.shape[0]
        values = {
            "A": A,
            "B1": B1,
            "B2": B2,
            "C1": C1,
            "C2": C2,
            "D11": as_matrix("D11", self.D11, (ne, nd)),
            "D12": as_matrix("D12", self.D12, (ne, nu)),
            "D21": as_matrix("D21", self.D21, (ny, nd)),
            "D22": as_matrix("D22", self.D22, (ny, nu)),
        }
        for name, value in values.items():
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def from_statespace(cls, sys, *, n_d: int, n_u: int, n_e: int, n_y: int) -> GeneralizedPlant:
        """Partition a ``control.StateSpace`` with inputs ``[d; u]`` and outputs ``[e; y]``.

        Parameters
        ----------
        sys : control.StateSpace
            Continuous-time system with ``n_d + n_u`` inputs and ``n_e + n_y`` outputs.
        n_d, n_u, n_e, n_y : int
            Partition sizes: disturbances, controls, controlled outputs, measurements.
        """
        A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
        if B.shape[1] != n_d + n_u:
            raise InputError(f"sys must have n_d + n_u = {n_d + n_u} inputs; got {B.shape[1]}")
        if C.shape[0] != n_e + n_y:
            raise InputError(f"sys must have n_e + n_y = {n_e + n_y} outputs; got {C.shape[0]}")
        return cls(
            A=A,
            B1=B[:, :n_d],
            B2=B[:, n_d:],
            C1=C[:n_e],
            C2=C[n_e:],
            D11=D[:n_e, :n_d],
            D12=D[:n_e, n_d:],
            D21=D[n_e:, :n_d],
            D22=D[n_e:, n_d:],
        )

    @property
    def n_x(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def n_d(self) -> int:
        """Number of disturbance inputs."""
        return self.B1.shape[1]

    @property
    def n_u(self) -> int:
        """Number of control inputs."""
        return self.B2.shape[1]

    @property
    def n_e(self) -> int:
        """Number of controlled outputs."""
        return self.C1.shape[0]

    @property
    def n_y(self) -> int:
        """Number of measurements."""
        return self.C2.shape[0]

    def to_statespace(self):
        """Return the plant as a ``control.StateSpace`` with inputs [d; u], outputs [e; y]."""
        import control

        B = np.hstack([self.B1, self.B2])
        C = np.vstack([self.C1, self.C2])
        D = np.block([[self.D11, self.D12], [self.D21, self.D22]])
        return control.ss(self.A, B, C, D)


_MATRIX_NAMES = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22")


@dataclass(frozen=True, eq=False)
class UncertainPlant:
    """A generalized plant whose matrices are affine in uncertain scalars Δ_1..Δ_p.

    ``M(Δ) = M_0 + Σ_k Δ_k M_k`` for every matrix name M in (A, B1, ..., D22).

    Parameters
    ----------
    nominal : GeneralizedPlant
        The plant at Δ = 0 (the M_0 above).
    deltas : sequence of mapping
        ``deltas[k]`` maps matrix names to the coefficient ``M_k`` of Δ_k (same
        shape as the nominal matrix); names left out have a zero coefficient.
    """

    nominal: GeneralizedPlant
    deltas: tuple[dict[str, np.ndarray], ...]

    def __post_init__(self) -> None:
        if not isinstance(self.nominal, GeneralizedPlant):
            raise InputError(
                f"nominal must be a GeneralizedPlant; got {type(self.nominal).__name__}"
            )
        checked = []
        for k, coeffs in enumerate(self.deltas):
            entry = {}
            for name, value in dict(coeffs).items():
                if name not in _MATRIX_NAMES:
                    raise InputError(
                        f"deltas[{k}] has unknown matrix name {name!r}; expected one of "
                        f"{', '.join(_MATRIX_NAMES)}"
                    )
                shape = getattr(self.nominal, name).shape
                arr = as_matrix(f"deltas[{k}][{name!r}]", value, shape)
                arr.setflags(write=False)
                entry[name] = arr
            checked.append(entry)
        object.__setattr__(self, "deltas", tuple(checked))

    @property
    def n_delta(self) -> int:
        """Number of uncertain scalars p."""
        return len(self.deltas)

    @property
    def uncertain_matrices(self) -> frozenset[str]:
        """Names of the matrices that depend on Δ."""
        return frozenset(name for coeffs in self.deltas for name in coeffs)

    def matrix(self, name: str, delta=None) -> np.ndarray:
        """Return matrix ``name`` at ``delta`` (length p; None means Δ = 0)."""
        value = np.array(getattr(self.nominal, name))
        if delta is None:
            return value
        delta = np.asarray(delta, dtype=float).reshape(-1)
        if delta.size != self.n_delta:
            raise InputError(f"delta must have length {self.n_delta}; got {delta.size}")
        for d, coeffs in zip(delta, self.deltas, strict=True):
            if name in coeffs:
                value = value + d * coeffs[name]
        return value

    def at(self, delta=None) -> GeneralizedPlant:
        """Return the plant at ``delta`` (length p; None means Δ = 0)."""
        return GeneralizedPlant(**{name: self.matrix(name, delta) for name in _MATRIX_NAMES})


@dataclass(frozen=True, eq=False)
class GriddedPlant:
    """An LPV plant known on a grid of scheduling points ρ_j.

    Parameters
    ----------
    points : array_like, shape (m, s)
        Scheduling points, one row per grid point (units as the caller's, e.g.
        V in ft/s and α in degrees).
    plants : sequence of GeneralizedPlant or UncertainPlant
        The plant at each point; all with the same dimensions and, when
        uncertain, the same number of uncertain scalars.
    names : sequence of str, optional
        Names of the scheduling variables (for messages and plots).
    """

    points: np.ndarray
    plants: tuple[UncertainPlant, ...]
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim == 1:
            pts = pts.reshape(-1, 1)
        if pts.ndim != 2 or pts.shape[0] < 1 or not np.all(np.isfinite(pts)):
            raise InputError(f"points must be a finite (m, s) array; got shape {pts.shape}")
        plants = tuple(
            p if isinstance(p, UncertainPlant) else UncertainPlant(p, ()) for p in self.plants
        )
        if len(plants) != pts.shape[0]:
            raise InputError(
                f"plants must have one entry per point ({pts.shape[0]}); got {len(plants)}"
            )
        ref = plants[0]
        for j, plant in enumerate(plants):
            for name in _MATRIX_NAMES:
                got = getattr(plant.nominal, name).shape
                want = getattr(ref.nominal, name).shape
                if got != want:
                    raise InputError(
                        f"plants[{j}].{name} must have shape {want} like plants[0]; got {got}"
                    )
            if plant.n_delta != ref.n_delta:
                raise InputError(
                    f"plants[{j}] has {plant.n_delta} uncertain scalars; plants[0] has "
                    f"{ref.n_delta}"
                )
        names = tuple(self.names) or tuple(f"rho{i}" for i in range(pts.shape[1]))
        if len(names) != pts.shape[1]:
            raise InputError(f"names must have {pts.shape[1]} entries; got {len(names)}")
        pts.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "plants", plants)
        object.__setattr__(self, "names", names)

    @property
    def n_points(self) -> int:
        """Number of grid points m."""
        return self.points.shape[0]

    @property
    def n_delta(self) -> int:
        """Number of uncertain scalars p (0 for a certain plant)."""
        return self.plants[0].n_delta

    def nominal(self) -> list[GeneralizedPlant]:
        """The plants at Δ = 0, one per grid point."""
        return [p.nominal for p in self.plants]


def check_regular(plant: GeneralizedPlant, *, where: str = "plant", rtol: float = 1e-10) -> None:
    """Raise unless ``D12`` has full column rank and ``D21`` full row rank.

    These are the rank conditions of the regular induced-L2 problem: the
    controller formulas (16)-(18) invert ``D12ᵀ D12`` and ``D21 D21ᵀ``.

    Parameters
    ----------
    plant : GeneralizedPlant
        The plant to check.
    where : str
        How to name the plant in the message (e.g. ``"plants[3]"``).
    rtol : float
        Singular values below ``rtol`` times the largest one count as zero.
    """
    for name, mat, full, kind in (
        ("D12", plant.D12, plant.n_u, "column"),
        ("D21", plant.D21, plant.n_y, "row"),
    ):
        sv = np.linalg.svd(mat, compute_uv=False) if mat.size else np.zeros(0)
        scale = sv[0] if sv.size and sv[0] > 0 else 1.0
        rank = int(np.sum(sv > rtol * scale)) if sv.size and sv[0] > 0 else 0
        if rank < full:
            raise InputError(f"{where}.{name} must have full {kind} rank ({full}); got rank {rank}")
