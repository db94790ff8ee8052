"""Generalized plants for induced-L2 (H-infinity) synthesis, eq. (11) of the paper.

A `GeneralizedPlant` holds the nine matrices of

    x' = A x  + B1 d  + B2 u
    e  = C1 x + D11 d + D12 u
    y  = C2 x + D21 d + D22 u

with ``x`` the state (n_x), ``d`` the disturbance (n_d), ``u`` the control (n_u),
``e`` the controlled output (n_e) and ``y`` the measurement (n_y).

Plants also come as ``control.StateSpace`` objects partitioned like python-control's
``hinfsyn``: the last ``ncon`` inputs are the controls u and the last ``nmeas`` outputs the
measurements y. `as_plant` and `as_gridded` turn every accepted form into the
classes here; the signal names of a StateSpace are kept.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..checks import as_matrix
from ..errors import InputError

MATRIX_NAMES = ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22")
"""The nine matrices of a generalized plant, in the order of eq. (11)."""


def is_statespace(obj) -> bool:
    """True if ``obj`` is a ``control.StateSpace`` (python-control need not be imported)."""
    control = sys.modules.get("control")
    return control is not None and isinstance(obj, control.StateSpace)


def _generic_labels(labels: Sequence[str], prefix: str) -> bool:
    """True for python-control's default labels ``prefix[0], prefix[1], ...``."""
    return all(re.fullmatch(rf"{prefix}\[{i}\]", str(lab)) for i, lab in enumerate(labels))


def _names(given, count: int, prefix: str, what: str) -> tuple[str, ...]:
    names = tuple(str(n) for n in given) if given else tuple(f"{prefix}[{i}]" for i in range(count))
    if len(names) != count:
        raise InputError(f"{what} must have {count} entries; got {len(names)}")
    return names


@dataclass(frozen=True, eq=False)
class GeneralizedPlant:
    """State-space data of a generalized plant (eq. 11).

    Parameters
    ----------
    A, B1, B2, C1, C2, D11, D12, D21, D22 : array_like
        The partitioned state-space matrices; shapes are checked against each
        other and a mismatch names the matrix and the expected shape. Any rank of
        D12 and D21 is accepted (singular problems), and any D11, D22.
    input_names : sequence of str, optional
        Names of the inputs ``[d; u]`` (default ``d[i]``, then ``u[i]``).
    output_names : sequence of str, optional
        Names of the outputs ``[e; y]`` (default ``e[i]``, then ``y[i]``).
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
    input_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()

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
        object.__setattr__(
            self,
            "input_names",
            _names(self.input_names, nd + nu, "", "input_names")
            if self.input_names
            else tuple(f"d[{i}]" for i in range(nd)) + tuple(f"u[{i}]" for i in range(nu)),
        )
        object.__setattr__(
            self,
            "output_names",
            _names(self.output_names, ne + ny, "", "output_names")
            if self.output_names
            else tuple(f"e[{i}]" for i in range(ne)) + tuple(f"y[{i}]" for i in range(ny)),
        )

    @classmethod
    def from_statespace(
        cls,
        sys,
        *,
        n_d: int | None = None,
        n_u: int | None = None,
        n_e: int | None = None,
        n_y: int | None = None,
        nmeas: int | None = None,
        ncon: int | None = None,
    ) -> GeneralizedPlant:
        """Partition a ``control.StateSpace`` with inputs ``[d; u]`` and outputs ``[e; y]``.

        Give either all four sizes ``n_d, n_u, n_e, n_y`` or, as for
        ``control.hinfsyn(P, nmeas, ncon)``, the numbers of measurements ``nmeas``
        (the last outputs) and controls ``ncon`` (the last inputs). The system's
        signal names are kept unless they are python-control's generic ``u[i]``/``y[i]``.

        Parameters
        ----------
        sys : control.StateSpace
            Continuous-time system.
        n_d, n_u, n_e, n_y : int, optional
            Partition sizes: disturbances, controls, controlled outputs, measurements.
        nmeas, ncon : int, optional
            Numbers of measurements and controls (python-control's convention).
        """
        if not is_statespace(sys):
            raise InputError(f"sys must be a control.StateSpace; got {type(sys).__name__}")
        if getattr(sys, "dt", 0) not in (0, None):
            raise InputError(f"sys must be continuous-time (dt = 0); got dt = {sys.dt!r}")
        A, B, C, D = (
            np.atleast_2d(np.asarray(m, dtype=float)) for m in (sys.A, sys.B, sys.C, sys.D)
        )
        n_in, n_out = sys.ninputs, sys.noutputs
        A, B, C = (
            A.reshape(sys.nstates, sys.nstates),
            B.reshape(sys.nstates, n_in),
            C.reshape(n_out, sys.nstates),
        )
        D = D.reshape(n_out, n_in)
        if nmeas is not None or ncon is not None:
            if nmeas is None or ncon is None or n_d is not None or n_u is not None:
                raise InputError(
                    "give nmeas and ncon together (python-control's hinfsyn convention), or "
                    f"n_d, n_u, n_e, n_y; got nmeas={nmeas!r}, ncon={ncon!r}"
                )
            for name, val, total, rest in (
                ("nmeas", nmeas, n_out, "controlled output"),
                ("ncon", ncon, n_in, "disturbance input"),
            ):
                top = total - 1  # at least one e and one d remain: there is a gain to bound
                if (
                    isinstance(val, bool)
                    or not isinstance(val, int | np.integer)
                    or not (0 <= val <= top)
                ):
                    raise InputError(
                        f"{name} must be an integer in [0, {top}] (sys has {total} "
                        f"{'outputs' if name == 'nmeas' else 'inputs'}; at least one must "
                        f"remain a {rest}); got {val!r}"
                    )
            n_u, n_y = int(ncon), int(nmeas)
            n_d, n_e = n_in - n_u, n_out - n_y
        if None in (n_d, n_u, n_e, n_y):
            raise InputError("give nmeas and ncon, or all of n_d, n_u, n_e, n_y")
        if B.shape[1] != n_d + n_u:
            raise InputError(f"sys must have n_d + n_u = {n_d + n_u} inputs; got {B.shape[1]}")
        if C.shape[0] != n_e + n_y:
            raise InputError(f"sys must have n_e + n_y = {n_e + n_y} outputs; got {C.shape[0]}")
        inputs = list(getattr(sys, "input_labels", []))
        outputs = list(getattr(sys, "output_labels", []))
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
            input_names=() if _generic_labels(inputs, "u") else tuple(inputs),
            output_names=() if _generic_labels(outputs, "y") else tuple(outputs),
        )

    def matrices(self) -> dict[str, np.ndarray]:
        """The nine matrices by name (A, B1, ..., D22)."""
        return {name: getattr(self, name) for name in MATRIX_NAMES}

    def replace(self, **matrices) -> GeneralizedPlant:
        """A copy with some matrices replaced (signal names kept)."""
        return GeneralizedPlant(
            **{**self.matrices(), **matrices},
            input_names=self.input_names,
            output_names=self.output_names,
        )

    @property
    def d_names(self) -> tuple[str, ...]:
        """Names of the disturbance inputs d."""
        return self.input_names[: self.n_d]

    @property
    def u_names(self) -> tuple[str, ...]:
        """Names of the control inputs u."""
        return self.input_names[self.n_d :]

    @property
    def e_names(self) -> tuple[str, ...]:
        """Names of the controlled outputs e."""
        return self.output_names[: self.n_e]

    @property
    def y_names(self) -> tuple[str, ...]:
        """Names of the measurements y."""
        return self.output_names[self.n_e :]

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

    def to_statespace(self, name: str = "P"):
        """Return the plant as a ``control.StateSpace`` with inputs [d; u], outputs [e; y].

        The signal names are the plant's (`input_names`, `output_names`);
        ``control.hinfsyn(P, plant.n_y, plant.n_u)`` accepts the result.
        """
        import control  # python-control costs ~1 s to import; only loaded when used

        B = np.hstack([self.B1, self.B2])
        C = np.vstack([self.C1, self.C2])
        D = np.block([[self.D11, self.D12], [self.D21, self.D22]])
        return control.ss(
            self.A,
            B,
            C,
            D,
            inputs=list(self.input_names),
            outputs=list(self.output_names),
            states=[f"x[{i}]" for i in range(self.n_x)],
            name=name,
        )


_MATRIX_NAMES = MATRIX_NAMES


@dataclass(frozen=True, eq=False)
class NonAffineTerm:
    """A non-affine function φ(Δ) of the uncertain scalars and the matrices it multiplies.

    Parameters
    ----------
    fn : callable
        Maps a batch of Δ, shape (S, p), to φ, shape (S,) (e.g. ``lambda d: 1 / (1 + 0.3 *
        d[:, 0]) - 1`` for an uncertain inverse inertia).
    coefficients : mapping
        ``{matrix name: N}`` like an entry of ``UncertainPlant.deltas``.
    bounds : (low, high), optional
        The range of φ over the Δ box, if known: vertex and grid SDPs then treat φ as an
        independent parameter in ``[low, high]`` (a valid over-bound); without bounds they
        can only sample it. Randomized methods and Monte Carlo always evaluate ``fn``.
    """

    fn: Callable[[np.ndarray], np.ndarray]
    coefficients: dict
    bounds: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if not callable(self.fn):
            raise InputError(f"fn must be callable; got {type(self.fn).__name__}")
        if not isinstance(self.coefficients, Mapping) or not self.coefficients:
            raise InputError(
                "coefficients must be a non-empty mapping {matrix name: matrix}; got "
                f"{type(self.coefficients).__name__}"
            )
        if self.bounds is not None:
            try:
                low, high = (float(b) for b in self.bounds)
            except (TypeError, ValueError) as exc:
                raise InputError(f"bounds must be (low, high); got {self.bounds!r}") from exc
            if not (np.isfinite(low) and np.isfinite(high) and low < high):
                raise InputError(f"bounds must be finite with low < high; got {self.bounds!r}")
            object.__setattr__(self, "bounds", (low, high))

    def __call__(self, deltas: np.ndarray) -> np.ndarray:
        """φ at a batch of Δ (shape (S, p)), checked to have shape (S,)."""
        deltas = np.atleast_2d(np.asarray(deltas, dtype=float))
        value = np.asarray(self.fn(deltas), dtype=float)
        if value.shape != (deltas.shape[0],):
            raise InputError(
                f"NonAffineTerm fn must map Δ of shape {deltas.shape} to shape "
                f"({deltas.shape[0]},); got {value.shape}"
            )
        return value


def _checked_coefficients(what: str, coeffs, nominal: GeneralizedPlant) -> dict:
    entry = {}
    for name, value in dict(coeffs).items():
        if name not in _MATRIX_NAMES:
            raise InputError(
                f"{what} has unknown matrix name {name!r}; expected one of "
                f"{', '.join(_MATRIX_NAMES)}"
            )
        shape = getattr(nominal, name).shape
        arr = as_matrix(f"{what}[{name!r}]", value, shape)
        arr.setflags(write=False)
        entry[name] = arr
    return entry


@dataclass(frozen=True, eq=False)
class UncertainPlant:
    """A generalized plant whose matrices depend on uncertain scalars Δ_1..Δ_p.

    ``M(Δ) = M_0 + Σ_k Δ_k M_k + Σ_j φ_j(Δ) N_j`` for every matrix name M in (A, B1, ..., D22):
    affine terms M_k and non-affine terms φ_j(Δ) N_j (`NonAffineTerm`).

    Parameters
    ----------
    nominal : GeneralizedPlant
        The M_0 above (the plant at Δ = 0 when every φ_j(0) = 0).
    deltas : sequence of mapping
        ``deltas[k]`` maps matrix names to the coefficient ``M_k`` of Δ_k (same
        shape as the nominal matrix); names left out have a zero coefficient.
    nonaffine : sequence of NonAffineTerm, optional
        The terms φ_j(Δ) N_j; ``fn`` receives Δ of shape (S, p).
    """

    nominal: GeneralizedPlant
    deltas: tuple[dict[str, np.ndarray], ...]
    nonaffine: tuple[NonAffineTerm, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.nominal, GeneralizedPlant):
            raise InputError(
                f"nominal must be a GeneralizedPlant; got {type(self.nominal).__name__}"
            )
        checked = tuple(
            _checked_coefficients(f"deltas[{k}]", coeffs, self.nominal)
            for k, coeffs in enumerate(self.deltas)
        )
        terms = []
        for j, term in enumerate(self.nonaffine):
            if not isinstance(term, NonAffineTerm):
                raise InputError(
                    f"nonaffine[{j}] must be a NonAffineTerm; got {type(term).__name__}"
                )
            coeffs = _checked_coefficients(
                f"nonaffine[{j}].coefficients", term.coefficients, self.nominal
            )
            terms.append(NonAffineTerm(term.fn, coeffs, term.bounds))
        if terms and not checked:
            raise InputError("nonaffine terms need uncertain scalars: deltas must not be empty")
        object.__setattr__(self, "deltas", checked)
        object.__setattr__(self, "nonaffine", tuple(terms))

    @property
    def n_delta(self) -> int:
        """Number of uncertain scalars p."""
        return len(self.deltas)

    @property
    def uncertain_matrices(self) -> frozenset[str]:
        """Names of the matrices that depend on Δ."""
        names = {name for coeffs in self.deltas for name in coeffs}
        return frozenset(names | {name for t in self.nonaffine for name in t.coefficients})

    def phi(self, delta) -> np.ndarray:
        """φ_j(Δ) of every non-affine term at one Δ (length p), shape (n_nonaffine,)."""
        d = self._delta(delta)
        return np.array([float(t(d.reshape(1, -1))[0]) for t in self.nonaffine])

    def _delta(self, delta) -> np.ndarray:
        d = np.asarray(delta, dtype=float).reshape(-1)
        if d.size != self.n_delta:
            raise InputError(f"delta must have length {self.n_delta}; got {d.size}")
        return d

    def matrix(self, name: str, delta=None) -> np.ndarray:
        """Return matrix ``name`` at ``delta`` (length p; None means M_0)."""
        value = np.array(getattr(self.nominal, name))
        if delta is None:
            return value
        delta = self._delta(delta)
        for d, coeffs in zip(delta, self.deltas, strict=True):
            if name in coeffs:
                value = value + d * coeffs[name]
        for phi, term in zip(self.phi(delta), self.nonaffine, strict=True):
            if name in term.coefficients:
                value = value + phi * term.coefficients[name]
        return value

    def at(self, delta=None) -> GeneralizedPlant:
        """Return the plant at ``delta`` (length p; None means the M_0 plant)."""
        if delta is None:
            return self.nominal
        return self.nominal.replace(**{name: self.matrix(name, delta) for name in _MATRIX_NAMES})

    def at_zero(self) -> GeneralizedPlant:
        """The plant at Δ = 0 (M_0 plus the non-affine terms' φ_j(0) N_j)."""
        if not self.nonaffine:
            return self.nominal
        return self.at(np.zeros(self.n_delta))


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
        if isinstance(self.plants, GeneralizedPlant | UncertainPlant) or not isinstance(
                self.plants, Sequence):
            raise InputError("plants must be a sequence of GeneralizedPlant or UncertainPlant, "
                             f"one per point; got {type(self.plants).__name__}")
        for j, p in enumerate(self.plants):
            if not isinstance(p, UncertainPlant | GeneralizedPlant):
                raise InputError(f"plants[{j}] must be a GeneralizedPlant or UncertainPlant; "
                                 f"got {type(p).__name__}")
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
        return [p.at_zero() for p in self.plants]


def check_distinct_points(points: np.ndarray) -> None:
    """Refuse a grid with a repeated point where a controller is scheduled on it.

    A `GriddedPlant` may repeat a point: the LMIs (13)-(15) do not see the points,
    and a repeated point is how a multi-model set (e.g. one plant per Δ vertex at each
    grid point) is imposed with one Lyapunov pair. A controller scheduled on the grid
    cannot have two plants at one ρ, so `robustlmi.lpv.hinfsyn` calls this first.

    Raises
    ------
    InputError
        Naming the repeated point and its rows.
    """
    _, first, counts = np.unique(points, axis=0, return_index=True, return_counts=True)
    if np.all(counts == 1):
        return
    k = int(np.argmax(counts > 1))
    dup = [int(i) for i in np.flatnonzero(np.all(points == points[first[k]], axis=1))]
    raise InputError(
        f"points must be distinct; got the point {points[first[k]].tolist()} at rows "
        f"{dup} (one plant per scheduling point)"
    )


def check_synthesis_plant(plant: GeneralizedPlant, where: str = "plants") -> None:
    """Refuse a plant on which no output-feedback synthesis is possible.

    Raises
    ------
    InputError
        If the plant has no states (a static plant), no control input (n_u = 0), no
        measurement (n_y = 0), no disturbance (n_d = 0) or no controlled output (n_e = 0).
    """
    if plant.n_x == 0:
        raise InputError(
            f"{where} has no states (n_x = 0): a static plant is not handled by the state-space "
            "synthesis (its gain D11 + D12 K (I - D22 K)⁻¹ D21 is a static design problem); "
            "expected n_x ≥ 1"
        )
    for name, count, what in (
        ("ncon (n_u)", plant.n_u, "no control input: no feedback is possible"),
        ("nmeas (n_y)", plant.n_y, "no measurement: no feedback is possible"),
        ("n_d", plant.n_d, "no disturbance input: there is no gain to bound"),
        ("n_e", plant.n_e, "no controlled output: there is no gain to bound"),
    ):
        if count == 0:
            raise InputError(f"{where} has {name} = 0, {what}; expected at least 1")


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


PlantsLike = GriddedPlant | GeneralizedPlant | UncertainPlant | Sequence
"""What the synthesis functions accept as ``plants`` (see `as_gridded`)."""


def as_plant(
    plant, *, nmeas: int | None = None, ncon: int | None = None, where: str = "plant"
) -> GeneralizedPlant | UncertainPlant:
    """Return one plant as a `GeneralizedPlant` (or the `UncertainPlant` given).

    Parameters
    ----------
    plant : GeneralizedPlant, UncertainPlant or control.StateSpace
        A ``control.StateSpace`` needs ``nmeas`` and ``ncon`` (python-control's
        ``hinfsyn`` convention: the last ``nmeas`` outputs are measured, the last
        ``ncon`` inputs are controls).
    nmeas, ncon : int, optional
        Numbers of measurements and controls of a StateSpace plant.
    where : str
        How to name the plant in messages.
    """
    if isinstance(plant, GeneralizedPlant | UncertainPlant):
        if nmeas is not None and nmeas != plant_dims(plant)[1]:
            raise InputError(
                f"nmeas={nmeas!r} does not match {where}'s {plant_dims(plant)[1]} measurements"
            )
        if ncon is not None and ncon != plant_dims(plant)[0]:
            raise InputError(
                f"ncon={ncon!r} does not match {where}'s {plant_dims(plant)[0]} controls"
            )
        return plant
    if is_statespace(plant):
        if nmeas is None or ncon is None:
            raise InputError(
                f"{where} is a control.StateSpace: give nmeas= and ncon= (the numbers of "
                "measured outputs and control inputs, last in its outputs and inputs)"
            )
        return GeneralizedPlant.from_statespace(plant, nmeas=nmeas, ncon=ncon)
    raise InputError(
        f"{where} must be a GeneralizedPlant, UncertainPlant or control.StateSpace; got "
        f"{type(plant).__name__}"
    )


def plant_dims(plant: GeneralizedPlant | UncertainPlant) -> tuple[int, int]:
    """(n_u, n_y) of a plant."""
    nom = plant.nominal if isinstance(plant, UncertainPlant) else plant
    return nom.n_u, nom.n_y


def as_gridded(
    plants: PlantsLike, *, nmeas: int | None = None, ncon: int | None = None, grid=None
) -> GriddedPlant:
    """Return ``plants`` as a `GriddedPlant`.

    Parameters
    ----------
    plants : GriddedPlant, GeneralizedPlant, UncertainPlant, control.StateSpace or sequence of them
        A single plant becomes a one-point grid at ρ = 0; a sequence of m plants becomes
        a gridded LPV plant (one plant per grid point) at the points ``grid``, by default
        the index 0, 1, ..., m-1 (one scheduling variable).
    nmeas, ncon : int, optional
        Numbers of measurements and controls, needed for ``control.StateSpace`` plants.
    grid : array_like, shape (m, s) or (m,), optional
        The scheduling values of a sequence of plants (or of a single plant).
    """
    if isinstance(plants, GriddedPlant):
        if nmeas is not None or ncon is not None:
            for j, p in enumerate(plants.plants):
                as_plant(p, nmeas=nmeas, ncon=ncon, where=f"plants[{j}]")
        return plants
    if isinstance(plants, GeneralizedPlant | UncertainPlant) or is_statespace(plants):
        at = np.zeros((1, 1)) if grid is None else _grid_points(grid, 1)
        return GriddedPlant(at, [as_plant(plants, nmeas=nmeas, ncon=ncon)])
    if isinstance(plants, str | bytes) or not isinstance(plants, Sequence):
        raise InputError(
            "plants must be a GriddedPlant, a GeneralizedPlant/UncertainPlant/control.StateSpace "
            f"or a list of them; got {type(plants).__name__}"
        )
    if not plants:
        raise InputError("plants must contain at least one plant; got an empty sequence")
    checked = [
        as_plant(p, nmeas=nmeas, ncon=ncon, where=f"plants[{j}]") for j, p in enumerate(plants)
    ]
    if grid is None:
        return GriddedPlant(np.arange(len(checked), dtype=float).reshape(-1, 1), checked)
    return GriddedPlant(_grid_points(grid, len(checked)), checked)


def _grid_points(grid, m: int) -> np.ndarray:
    """``grid`` as an (m, s) array of finite points, one row per plant."""
    try:
        pts = None if isinstance(grid, str | bytes) else np.asarray(grid, dtype=float)
    except (TypeError, ValueError):
        pts = None
    if pts is not None and pts.ndim == 1:
        pts = pts.reshape(-1, 1)
    if pts is None or pts.ndim != 2 or pts.shape[0] != m or not np.all(np.isfinite(pts)):
        shape = f"{type(grid).__name__} {grid!r:.40}" if pts is None else f"shape {pts.shape}"
        raise InputError(
            f"grid must be {m} finite scheduling points, shape ({m}, s) or ({m},), one per "
            f"plant; got {shape}"
        )
    return pts
