"""The gain-scheduled LPV controller: matrices at grid points, and at any ρ in between.

`synthesize_controller` builds one controller per grid point from a Lyapunov pair
(R, S) (`robustlmi.lpv.reconstruction`: the paper's formulas (16)-(18) for regular
plants with D11 = 0, the closed-loop LMI otherwise); `LPVController` holds them
and converts to python-control: a frozen ``control.StateSpace`` at any ρ
(`LPVController.statespace`) or a scheduled nonlinear I/O system whose extra
inputs are ρ (`LPVController.iosystem`), for ``control.input_output_response``.

Between grid points the matrices are interpolated entry by entry, unless the controller
holds a `ControllerFormula` (a design of a `ParametricPlant`
by the formulas): then they are rebuilt in closed form at R(ρ), S(ρ) and the plant at ρ.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..checks import as_matrix, as_real_array, positive_float
from ..errors import InputError, SolverError
from .conditioning import Conditioning
from .interpolation import Interpolator
from .lyapunov import LyapunovBasis
from .parametric import ParametricPlant
from .plant import GriddedPlant, PlantsLike, as_gridded
from .reconstruction import (
    FORMULA_MATRICES,
    CouplingFactors,
    check_pair,
    controller_matrices,
    controller_matrices_batch,
    controller_matrices_explicit,
    controller_matrices_lmi,
    coupling_factors,
    is_regular,
    rate_factors,
    rate_term,
)

METHODS = ("auto", "formulas", "lmi", "explicit")
"""Controller reconstructions accepted by `synthesize_controller`."""


FORMULA_METHODS = ("formulas", "explicit")
"""Reconstructions that `ControllerFormula` evaluates in closed form at any ρ."""


class RateOutsideBoundsWarning(UserWarning):
    """A rate ρ̇ outside the design's rate box was passed to a controller directly."""


@dataclass(frozen=True, eq=False)
class ControllerFormula:
    """A design's controller in closed form at any ρ: (16)-(18) at R(ρ), S(ρ), plant at ρ.

    The controller is built in the design's coordinates (``conditioning``: those of
    `robustlmi.lpv.hinfsyn`'s steps 3-4) with the factors ``M`` constant and
    ``N(ρ) = (M⁻¹ (I - R(ρ) S(ρ)))ᵀ``, the same choice as on the grid
    (`robustlmi.lpv.reconstruction.rate_factors`): at a grid point it gives the
    stored matrices, and since M does not move and N(ρ), R(ρ), S(ρ) and the plant are
    smooth in ρ, so are the controller's coordinates (A_k, B_k, C_k are smooth in ρ
    wherever ``I - R S`` stays invertible). A rate-bounded design adds
    ``Σ_i ρ̇_i N⁻¹ S ∂R/∂ρ_i M⁻ᵀ`` to A_k (`robustlmi.lpv.reconstruction.rate_term`).

    Only the closed-form reconstructions apply: ``"formulas"`` (regular plants, D11 = 0)
    and, for a constant pair, ``"explicit"`` (no solver). The ``"lmi"`` reconstruction
    solves one SDP per point, so a controller built by it is interpolated between its
    grid points instead (build it on a fine grid); a plant that is singular at ρ (D12 or
    D21 rank deficient) or has D11 ≠ 0 there has no (16)-(18), and evaluating the formula
    there raises `InputError`.

    Attributes
    ----------
    plant : ParametricPlant
        The plant as a function of ρ (plant coordinates; Δ = 0 is used).
    R, S : ndarray, shape (K, n_x, n_x)
        Coefficients of the pair in the design's coordinates (K = 1: constant pair).
    gamma : float
        The level in the design's coordinates.
    M : ndarray, shape (n_x, n_x)
        The constant factor of ``I - R S = M Nᵀ`` (design coordinates).
    conditioning : Conditioning
        The design's coordinates (maps the plant in and the controller's y, u back).
    functions : tuple of (value_fn, gradient_fn)
        The basis (empty for a constant pair).
    method : {"formulas", "explicit"}
    """

    plant: ParametricPlant
    R: np.ndarray
    S: np.ndarray
    gamma: float
    M: np.ndarray
    conditioning: Conditioning
    functions: tuple = ()
    method: str = "formulas"

    def __post_init__(self) -> None:
        if self.method not in FORMULA_METHODS:
            raise InputError(
                f"method must be one of {', '.join(FORMULA_METHODS)} for a closed-form "
                f"controller; got {self.method!r} (the 'lmi' controller is interpolated)"
            )
        if self.method == "explicit" and len(self.functions) > 1:
            raise InputError("method 'explicit' needs a constant pair; got a basis")

    @classmethod
    def from_design(
        cls, plant, R, S, gamma: float, conditioning: Conditioning, basis=None,
        method: str = "formulas",
    ) -> ControllerFormula:
        """The formula of a design: its pair (plant coordinates, or basis coefficients),
        level, coordinates and basis (`LyapunovBasis` or None); M
        is the SVD factor of the grid averages, as `synthesize_controller` takes it."""
        if not isinstance(plant, ParametricPlant):
            raise InputError(f"plant must be a ParametricPlant; got {type(plant).__name__}")
        # The same operations, in the same order, as the gridded controller's
        # (synthesize_controller in these coordinates): the SVD gives the same M bit for bit.
        R_c, S_c = conditioning.pair_to_conditioned(np.asarray(R, float), np.asarray(S, float))
        if basis is not None and not basis.is_constant:
            functions = basis.functions
            M = coupling_factors(basis.mean(R_c), basis.mean(S_c)).M
        else:
            if basis is not None and R_c.ndim == 3:
                R_c, S_c = basis.combine(R_c, 0), basis.combine(S_c, 0)
            functions = ()
            M = coupling_factors(R_c, S_c).M
            R_c, S_c = R_c[None], S_c[None]
        g = conditioning.gamma_to_conditioned(gamma)
        return cls(plant, R_c, S_c, g, M, conditioning, tuple(functions), method)

    def pair(self, rho) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``R(ρ), S(ρ)`` and ``∂R/∂ρ_i, ∂S/∂ρ_i`` (shapes (n, n) and (s, n, n)), design
        coordinates."""
        rho = np.asarray(rho, dtype=float).reshape(-1)
        if not self.functions:
            zero = np.zeros((rho.size, *self.R.shape[1:]))
            return self.R[0], self.S[0], zero, zero
        f = np.array([float(v(rho.copy())) for v, _ in self.functions])
        g = np.array(
            [np.asarray(d(rho.copy()), dtype=float).reshape(-1) for _, d in self.functions]
        )
        R = np.einsum("k,kab->ab", f, self.R)
        S = np.einsum("k,kab->ab", f, self.S)
        return R, S, np.einsum("ki,kab->iab", g, self.R), np.einsum("ki,kab->iab", g, self.S)

    def factors(self, R: np.ndarray, S: np.ndarray) -> CouplingFactors:
        """``M`` and ``N = (M⁻¹ (I - R S))ᵀ`` at a point."""
        N = np.linalg.solve(self.M, np.eye(R.shape[0]) - R @ S).T
        return CouplingFactors.from_factors(self.M, N)

    def design_matrices(self, rho) -> tuple[np.ndarray, ...]:
        """``(A_k, B_k, C_k, D_k, rate_A)`` at ρ in the design's coordinates (ρ̇ = 0;
        rate_A of shape (s, n_k, n_k))."""
        nominal = self.plant.at(rho).at_zero()
        plant_c = self.conditioning.plant(nominal)
        R, S, dR, _ = self.pair(rho)
        f = self.factors(R, S)
        if self.method == "formulas":
            Ak, Bk, Ck = controller_matrices(plant_c, R, S, self.gamma, f)
            Dk = np.zeros((plant_c.n_u, plant_c.n_y))
        else:
            Ak, Bk, Ck, Dk = controller_matrices_explicit(plant_c, R, S, self.gamma, f)
        rate_A = np.stack([rate_term(S, dR[i], f) for i in range(dR.shape[0])])
        return Ak, Bk, Ck, Dk, rate_A

    def matrices(self, rho, rate=None) -> tuple[np.ndarray, ...]:
        """``(A_k, B_k, C_k, D_k)`` at ρ (and ρ̇ (s,), default zero) acting on the plant's
        own y and u."""
        Ak, Bk, Ck, Dk, rate_A = self.design_matrices(rho)
        if rate is not None:
            Ak = Ak + np.einsum("i,iab->ab", np.asarray(rate, dtype=float).reshape(-1), rate_A)
        return self.conditioning.controller_to_original(Ak, Bk, Ck, Dk)


    def tabulate(self, points, names=()) -> FormulaTable:
        """The formula fed by a table of the plant on ``points`` (see `FormulaTable`)."""
        return FormulaTable.build(self, points, names)


@dataclass(frozen=True, eq=False)
class FormulaTable:
    """A `ControllerFormula` fed by a plant table: (16)-(18) at ρ from tabulated data.

    Evaluating the plant at ρ can be slow (the F-16 trims the aircraft at every ρ), too slow
    for a simulation that needs the controller at every integration stage. The table holds,
    at every point of a fine grid, the nominal plant in the design's coordinates and the
    pair ``R, S, ∂R/∂ρ``; at a query ρ they are interpolated linearly (multilinearly on a
    rectangular grid, on the Delaunay triangulation otherwise, like `LPVController`), and
    the controller is *computed* from them by the closed form
    (`robustlmi.lpv.reconstruction.controller_matrices_batch`), not interpolated. A pair
    whose basis functions are affine in ρ is interpolated exactly; the plant's
    interpolation error is what `formula_table_accuracy` measures against the exact plant.
    At a table point the controller equals `ControllerFormula.matrices` there to rounding.

    Only ``method="formulas"`` (regular plants, D11 = 0 at every table point: checked
    when the table is built, `InputError` naming the point otherwise).

    Attributes
    ----------
    formula : ControllerFormula
    points : ndarray, shape (m, s)
        The table's points (the plant's units).
    plant : dict of str to ndarray
        `robustlmi.lpv.reconstruction.FORMULA_MATRICES`, stacked (m, ...), design
        coordinates.
    R, S : ndarray, shape (m, n_x, n_x)
    dR : ndarray, shape (m, s, n_x, n_x)
    names : tuple of str
    """

    formula: ControllerFormula
    points: np.ndarray
    plant: dict
    R: np.ndarray
    S: np.ndarray
    dR: np.ndarray
    names: tuple = ()
    _interp: Interpolator = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_interp", Interpolator(self.points, tuple(self.names)))

    @classmethod
    def build(cls, formula: ControllerFormula, points, names=()) -> FormulaTable:
        """Evaluate the plant (``formula.plant.at``, Δ = 0) and the pair at every point."""
        if not isinstance(formula, ControllerFormula):
            raise InputError(f"formula must be a ControllerFormula; got {type(formula).__name__}")
        if formula.method != "formulas":
            raise InputError(f"a FormulaTable needs method 'formulas'; got {formula.method!r}")
        pts = as_real_array("points", points)
        s = formula.plant.bounds.shape[0]
        if pts.ndim != 2 or pts.shape[1] != s or pts.shape[0] < s + 1:
            raise InputError(f"points must be an (m >= {s + 1}, {s}) array; got {pts.shape}")
        mats: dict[str, list] = {k: [] for k in FORMULA_MATRICES}
        pairs = []
        for j, rho in enumerate(pts):
            plant_c = formula.conditioning.plant(formula.plant.at(rho).at_zero())
            if not is_regular(plant_c) or np.any(plant_c.D11):
                raise InputError(
                    f"points[{j}] = {rho.tolist()}: the plant is singular or has D11 != 0 "
                    "there; the formulas (16)-(18) do not apply"
                )
            for k in FORMULA_MATRICES:
                mats[k].append(getattr(plant_c, k))
            pairs.append(formula.pair(rho)[:3])
        R, S, dR = (np.stack(m) for m in zip(*pairs, strict=True))
        names = tuple(names) or tuple(f"rho{i}" for i in range(s))
        return cls(formula, pts, {k: np.stack(v) for k, v in mats.items()}, R, S, dR, names)

    def data(self, rho) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray]:
        """The interpolated plant, R, S and ∂R at ``rho`` (Q, s), clipped onto the table's
        hull."""
        idx, w, _ = self._interp.locate(np.atleast_2d(np.asarray(rho, dtype=float)), clip=True)

        def interp(T: np.ndarray) -> np.ndarray:
            return np.einsum("qc,qc...->q...", w, T[idx])

        plant = {k: interp(v) for k, v in self.plant.items()}
        return plant, interp(self.R), interp(self.S), interp(self.dR)

    def matrices_batch(self, rho, rate=None) -> tuple[np.ndarray, ...]:
        """``(A_k, B_k, C_k, D_k)`` at ρ (Q, s) and ρ̇ (Q, s) (None: zero) on the plant's
        own y and u: (16)-(18) from the interpolated table (D_k = 0)."""
        f = self.formula
        plant, R, S, dR = self.data(rho)
        Ak, Bk, Ck, rate_A = controller_matrices_batch(plant, R, S, f.gamma, f.M, dR)
        if rate is not None:
            r = np.asarray(rate, dtype=float).reshape(Ak.shape[0], -1)
            Ak = Ak + np.einsum("qi,qiab->qab", r, rate_A)
        Dk = np.zeros((Ak.shape[0], Ck.shape[1], Bk.shape[2]))
        return f.conditioning.controller_to_original(Ak, Bk, Ck, Dk)

    def rate_terms_batch(self, rho) -> np.ndarray:
        """``rate_A_i(ρ)`` (Q, s, n_k, n_k): the part of A_k that multiplies ρ̇_i."""
        plant, R, S, dR = self.data(rho)
        return controller_matrices_batch(plant, R, S, self.formula.gamma, self.formula.M,
                                         dR)[3]


def formula_table_accuracy(table: FormulaTable, rho) -> dict:
    """How far the table's controller is from the exact formula at ``rho`` (Q, s).

    At each point the plant is evaluated exactly (``table.formula.plant.at``) and
    compared with the table's interpolated plant, and the two controllers with each other.

    Returns
    -------
    dict
        ``plant_rel`` (Q,): ``max_k ‖X_k,table − X_k‖₂ / ‖X_k‖₂`` over the plant matrices
        (nonzero ones, design coordinates); ``pair_rel`` (Q,): the same over R(ρ), S(ρ)
        (zero for basis functions affine in ρ); ``controller_rel`` (Q,): the same over A_k,
        B_k, C_k (plant's units); their maxima ``plant_rel_max``, ``pair_rel_max``,
        ``controller_rel_max``.
    """
    pts = np.atleast_2d(as_real_array("rho", rho))
    plant, R, S, _ = table.data(pts)
    tab = table.matrices_batch(pts)
    p_rel, r_rel, k_rel = [], [], []
    for q, r in enumerate(pts):
        exact = table.formula.conditioning.plant(table.formula.plant.at(r).at_zero())
        p_rel.append(max(_rel(plant[k][q], getattr(exact, k)) for k in FORMULA_MATRICES))
        R_ex, S_ex, _, _ = table.formula.pair(r)
        r_rel.append(max(_rel(R[q], R_ex), _rel(S[q], S_ex)))
        ex = table.formula.matrices(r)
        k_rel.append(max(_rel(tab[i][q], ex[i]) for i in range(3)))
    p_rel, r_rel, k_rel = np.array(p_rel), np.array(r_rel), np.array(k_rel)
    return {"plant_rel": p_rel, "pair_rel": r_rel, "controller_rel": k_rel,
            "plant_rel_max": float(p_rel.max()), "pair_rel_max": float(r_rel.max()),
            "controller_rel_max": float(k_rel.max())}


def _rel(approx: np.ndarray, exact: np.ndarray) -> float:
    scale = np.linalg.norm(exact, 2) if exact.size else 0.0
    return 0.0 if scale == 0 else float(np.linalg.norm(approx - exact, 2) / scale)


@dataclass(eq=False)
class LPVController:
    """Gain-scheduled controller ``x_k' = A_k(ρ) x_k + B_k(ρ) y``, ``u = C_k(ρ) x_k + D_k(ρ) y``.

    The matrices are known at the grid points and interpolated linearly in
    between: multilinearly on a rectangular (tensor-product) grid, and on the
    Delaunay triangulation of the points (axes normalised by their range) for
    scattered points. At a grid point itself the stored matrices are returned exactly.

    Parameters
    ----------
    points : array_like, shape (m, s)
        Scheduling points (the plant's units).
    A, B, C : array_like, shapes (m, n_k, n_k), (m, n_k, n_y), (m, n_u, n_k)
        Controller matrices at each point.
    names : sequence of str, optional
        Names of the scheduling variables.
    gamma : float, optional
        Performance level of the design.
    factors : CouplingFactors, optional
        The M, N used (needed for the closed-loop Lyapunov matrix P).
    D : array_like, shape (m, n_u, n_y), optional (keyword)
        Feedthrough D_k at each point; zero when not given.
    input_names, output_names : sequence of str, optional (keyword)
        Names of the controller's inputs (the plant's measurements y) and outputs (the
        plant's controls u); default ``y[i]``, ``u[i]``.
    rate_A : array_like, shape (m, s, n_k, n_k), optional (keyword)
        Rate terms of a design with a parameter-dependent Lyapunov function:
        ``A_k(ρ, ρ̇) = A_k(ρ) + Σ_i ρ̇_i rate_A_i(ρ)`` (interpolated like A). Only A_k
        depends on ρ̇; B_k, C_k, D_k do not. None: the controller does not use ρ̇.
    rate_bounds : array_like, shape (s, 2), optional (keyword)
        The design's rate box ``(low_i, high_i)`` [units of ρ_i per second]; None: no
        box (a constant pair, or unknown). A direct `statespace` or
        `evaluate` call with ρ̇ outside it warns (`RateOutsideBoundsWarning`);
        `iosystem` and `clip_rates` clip such rates onto the box and count
        them in `rate_clips` (flights leave the box; the guarantee holds only in it).
    formula : ControllerFormula, optional (keyword)
        The design in closed form: then `evaluate_batch` (and everything built on
        it) rebuilds the controller at ρ from R(ρ), S(ρ) and the plant at ρ instead of
        interpolating (``interpolate=True`` still interpolates).
    table : FormulaTable, optional (keyword)
        The formula fed by a plant table on a fine grid, for simulations
        (``f16.simulate`` computes the controller from it at every stage); the other
        methods do not use it.
    index_grid : bool, optional (keyword)
        True when the points are only the index 0, ..., m-1 of a plain list of plants
        (set by `robustlmi.lpv.hinfsyn`): ρ is then not a scheduling value.

    Attributes
    ----------
    rate_clips : int
        Rates clipped onto the rate box so far (by `iosystem` and
        `clip_rates`).

    Notes
    -----
    **Supplying ρ̇.** A rate-dependent controller needs ρ̇ at run time, in the units of
    ρ per second: measured (a sensor of the scheduling variable's rate), estimated (e.g.
    a filtered derivative of the measured ρ), or zero. With the true ρ̇ (within the
    design's rate bounds) the closed loop has the induced-L2 gain certified by the
    design; with ρ̇ = 0 the controller is the frozen one, whose frozen closed loops at the
    grid points still meet γ, but the time-varying guarantee is lost.
    """

    points: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    names: tuple[str, ...] = ()
    gamma: float | None = None
    factors: CouplingFactors | None = None
    D: np.ndarray | None = field(default=None, kw_only=True)
    input_names: tuple[str, ...] = field(default=(), kw_only=True)
    output_names: tuple[str, ...] = field(default=(), kw_only=True)
    rate_A: np.ndarray | None = field(default=None, kw_only=True)
    rate_bounds: np.ndarray | None = field(default=None, kw_only=True)
    formula: ControllerFormula | None = field(default=None, kw_only=True)
    table: FormulaTable | None = field(default=None, kw_only=True)
    rate_clips: int = field(default=0, init=False)
    index_grid: bool = field(default=False, kw_only=True)
    _interp: Interpolator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        pts = as_real_array("points", self.points)
        if pts.ndim == 1:
            pts = pts.reshape(-1, 1)
        if pts.ndim != 2 or pts.shape[0] < 1:
            raise InputError(f"points must be an (m, s) array; got shape {pts.shape}")
        m, s = pts.shape
        A = as_real_array("A", self.A)
        if A.ndim != 3 or A.shape[0] != m or A.shape[1] != A.shape[2]:
            raise InputError(f"A must have shape ({m}, n_k, n_k); got {A.shape}")
        nk = A.shape[1]
        B = as_real_array("B", self.B)
        if B.ndim != 3 or B.shape[:2] != (m, nk):
            raise InputError(f"B must have shape ({m}, {nk}, n_y); got {B.shape}")
        C = as_real_array("C", self.C)
        if C.ndim != 3 or C.shape[0] != m or C.shape[2] != nk:
            raise InputError(f"C must have shape ({m}, n_u, {nk}); got {C.shape}")
        nu, ny = C.shape[1], B.shape[2]
        D = np.zeros((m, nu, ny)) if self.D is None else as_real_array("D", self.D)
        if D.shape != (m, nu, ny):
            raise InputError(f"D must have shape ({m}, {nu}, {ny}); got {D.shape}")
        names = tuple(self.names) or tuple(f"rho{i}" for i in range(s))
        if len(names) != s:
            raise InputError(f"names must have {s} entries; got {len(names)}")
        inputs = tuple(self.input_names) or tuple(f"y[{i}]" for i in range(ny))
        outputs = tuple(self.output_names) or tuple(f"u[{i}]" for i in range(nu))
        if len(inputs) != ny:
            raise InputError(f"input_names must have {ny} entries (n_y); got {len(inputs)}")
        if len(outputs) != nu:
            raise InputError(f"output_names must have {nu} entries (n_u); got {len(outputs)}")
        if self.rate_A is not None:
            rate_A = as_real_array("rate_A", self.rate_A)
            if rate_A.shape != (m, s, nk, nk):
                raise InputError(
                    f"rate_A must have shape ({m}, {s}, {nk}, {nk}); got {rate_A.shape}"
                )
            self.rate_A = rate_A
        if self.rate_bounds is not None:
            rb = as_real_array("rate_bounds", self.rate_bounds)
            if rb.shape != (s, 2) or np.any(rb[:, 0] > rb[:, 1]):
                raise InputError(f"rate_bounds must be ({s}, 2) rows low <= high; got {rb.shape}")
            self.rate_bounds = rb
        self._check_formula()
        self.points, self.A, self.B, self.C, self.D, self.names = pts, A, B, C, D, names
        self.input_names, self.output_names = inputs, outputs
        self._interp = Interpolator(pts, names)

    def _check_formula(self) -> None:
        if self.formula is not None and not isinstance(self.formula, ControllerFormula):
            raise InputError(
                f"formula must be a ControllerFormula; got {type(self.formula).__name__}"
            )
        if self.table is not None and not isinstance(self.table, FormulaTable):
            raise InputError(f"table must be a FormulaTable; got {type(self.table).__name__}")

    @property
    def n_k(self) -> int:
        """Controller order."""
        return self.A.shape[1]

    @property
    def n_y(self) -> int:
        """Number of controller inputs (the plant's measurements)."""
        return self.B.shape[2]

    @property
    def n_u(self) -> int:
        """Number of controller outputs (the plant's controls)."""
        return self.C.shape[1]

    @property
    def has_rate_terms(self) -> bool:
        """True when A_k depends on ρ̇ (a rate-bounded design)."""
        return self.rate_A is not None and bool(np.any(self.rate_A))

    @property
    def has_feedthrough(self) -> bool:
        """True when some D_k is nonzero."""
        return bool(np.any(self.D))

    @property
    def rectangular(self) -> bool:
        """True when the points form a tensor-product grid (multilinear interpolation)."""
        return self._interp.rectangular

    def cell_centres(self) -> np.ndarray:
        """Scheduling points between the grid points: the centre of every interpolation cell.

        The centroid of each simplex of the Delaunay triangulation the interpolation uses
        (scattered points), or the centre of each box of a rectangular grid. There the
        interpolated matrices are furthest from the grid points' data, so these are the
        points at which to check a gridded design between the points it was verified at.

        Returns
        -------
        ndarray, shape (n_cells, s)
            In the plant's units.
        """
        return self._interp.centres()

    def edge_midpoints(self) -> np.ndarray:
        """Midpoints of the interpolation cells' edges, shape (n_edges, s): with the cell
        centres, the points where a gridded design is weakest (see
        `robustlmi.lpv.interpolation.Interpolator.edge_midpoints`)."""
        return self._interp.edge_midpoints()

    def project(self, rho) -> tuple[np.ndarray, np.ndarray]:
        """Nearest points of the grid's convex hull, and which points were outside it.

        The distance is Euclidean in the range-normalised axes ``(ρ − low) / span`` (an axis
        on which all grid points agree counts with span 1). On a rectangular grid the hull is
        the box and the projection is the clamp; for scattered points it is the exact
        projection onto the polytope (see `robustlmi.lpv.interpolation`).

        Parameters
        ----------
        rho : array_like, shape (Q, s)
            Scheduling points (the plant's units); for s = 1 also shape (Q,).

        Returns
        -------
        rho_on_hull : ndarray, shape (Q, s)
            ``rho`` where it is not outside; the nearest hull point where it is.
        outside : ndarray (Q,) of bool
            Farther than `robustlmi.lpv.interpolation.HULL_TOLERANCE` (10⁻⁹ of the
            grid's range) from the hull.
        """
        return self._interp.project(self._rho(rho))

    def interpolation_weights(
        self, rho, *, clip: bool = False, return_outside: bool = False
    ) -> tuple[np.ndarray, ...]:
        """Grid points and weights of the interpolation at many scheduling points.

        Every interpolated matrix is ``M(ρ_q) = Σ_c weights[q, c] · M[indices[q, c]]``
        (the grid point data combined by `evaluate_batch`).

        Parameters
        ----------
        rho : array_like, shape (Q, s)
            Scheduling points (the plant's units); for s = 1 also shape (Q,).
        clip : bool
            As in `evaluate_batch`: raise for a point outside the hull, or use its
            projection (`project`).
        return_outside : bool
            Also return the outside flags of `project` (before the projection).

        Returns
        -------
        indices : ndarray (Q, k) of int
            Grid point indices (k = s + 1 for scattered points, 2**s on a rectangular grid).
        weights : ndarray (Q, k)
            Non-negative weights summing to one.
        outside : ndarray (Q,) of bool
            Only with ``return_outside``.
        """
        arr = self._rho(rho)
        idx, w, outside = self._interp.locate(arr, clip=clip)
        if not clip and outside.any():
            self._interp.raise_outside(arr, outside)
        return (idx, w, outside) if return_outside else (idx, w)

    def _rho(self, rho) -> np.ndarray:
        if rho is None:
            if self.points.shape[0] != 1:
                raise InputError(
                    f"rho is required: the controller has {self.points.shape[0]} grid points"
                )
            return self.points.copy()
        arr = as_real_array("rho", rho)
        s = self.points.shape[1]
        if arr.ndim == 0 and s == 1:
            arr = arr.reshape(1, 1)
        elif arr.ndim == 1:
            arr = arr.reshape(-1, 1) if s == 1 and arr.size != 1 else arr.reshape(1, -1)
        if arr.ndim != 2 or arr.shape[1] != s:
            raise InputError(f"rho must have {s} entries per point; got shape {np.shape(rho)}")
        return arr

    def evaluate_batch(
        self, rho, *, clip: bool = False, feedthrough: bool = False, rate=None,
        interpolate: bool = False,
    ):
        """(A_k, B_k, C_k) — and D_k with ``feedthrough=True`` — at many points.

        Interpolated between the grid points, or, when the controller holds a
        `formula` (and ``interpolate`` is False), rebuilt in closed form at each ρ
        (`ControllerFormula`; ``clip`` then clips ρ onto the plant's bounds box,
        and a point outside it raises without ``clip``).

        Parameters
        ----------
        rho : array_like, shape (Q, s)
            Scheduling points (the plant's units); for s = 1 also shape (Q,).
        clip : bool
            False: a point outside the hull of the grid raises. True: it is
            replaced by its projection onto the hull (`project`) first, for
            simulations that stray out of the envelope.
        feedthrough : bool
            Also return D_k (shape (Q, n_u, n_y)).
        rate : array_like, shape (Q, s) or (s,), optional
            ρ̇ at each point [units of ρ per second]; None = zero. Only a rate-bounded
            design's A_k depends on it (see the class notes).
        interpolate : bool
            Interpolate the grid data even when a formula is held.

        Returns
        -------
        A, B, C[, D] : ndarray
            Shapes (Q, n_k, n_k), (Q, n_k, n_y), (Q, n_u, n_k)[, (Q, n_u, n_y)].
        """
        rho = self._rho(rho)
        if self.formula is not None and not interpolate:
            return self._exact_batch(rho, clip, feedthrough, self._rate(rate, rho.shape[0]))
        idx, w = self.interpolation_weights(rho, clip=clip)
        mats = (self.A, self.B, self.C, self.D) if feedthrough else (self.A, self.B, self.C)
        rates = self._rate(rate, rho.shape[0])
        if rates is not None and self.rate_A is not None:
            mats = (self.A, *mats[1:], self.rate_A)
        # Gather the corner matrices and contract with the weights in one einsum each.
        out = [np.einsum("qc,qc...->q...", w, M[idx]) for M in mats]
        # At a grid point return its matrices exactly (barycentric weights round).
        hit = np.all(rho[:, None, :] == self.points[None, :, :], axis=2)
        q, j = np.nonzero(hit)
        for M, stored in zip(out, mats, strict=True):
            M[q] = stored[j]
        if rates is not None and self.rate_A is not None:
            out[0] = out[0] + np.einsum("qi,qiab->qab", rates, out.pop())
        return tuple(out)

    def _exact_batch(self, rho, clip: bool, feedthrough: bool, rates) -> tuple[np.ndarray, ...]:
        bounds = self.formula.plant.bounds
        if clip:
            rho = np.clip(rho, bounds[:, 0], bounds[:, 1])
        else:
            bad = np.any((rho < bounds[:, 0]) | (rho > bounds[:, 1]), axis=1)
            if bad.any():
                q = int(np.flatnonzero(bad)[0])
                raise InputError(
                    f"rho[{q}] = {rho[q].tolist()} lies outside the plant's bounds "
                    f"{bounds.tolist()}; pass clip=True to clip it"
                )
        mats = [
            self.formula.matrices(r, None if rates is None else rates[q])
            for q, r in enumerate(rho)
        ]
        out = tuple(np.stack(m) for m in zip(*mats, strict=True))
        return out if feedthrough else out[:3]

    def rate_outside(self, rate) -> np.ndarray:
        """Which rates (Q, s) lie outside the rate box, shape (Q,) (all False without one)."""
        r = np.atleast_2d(as_real_array("rate", rate))
        if self.rate_bounds is None:
            return np.zeros(r.shape[0], dtype=bool)
        lo, hi = self.rate_bounds[:, 0], self.rate_bounds[:, 1]
        tol = 1e-12 * np.maximum(hi - lo, 1.0)
        return np.any((r < lo - tol) | (r > hi + tol), axis=1)

    def clip_rates(self, rate) -> np.ndarray:
        """Rates (Q, s) clipped onto the rate box; adds the number clipped to
        `rate_clips` (simulation: rates outside the box are clipped, not refused)."""
        r = np.atleast_2d(as_real_array("rate", rate)).astype(float)
        if self.rate_bounds is None:
            return r
        self.rate_clips += int(self.rate_outside(r).sum())
        return np.clip(r, self.rate_bounds[:, 0], self.rate_bounds[:, 1])

    def _warn_rate(self, rate) -> None:
        if rate is None or self.rate_bounds is None:
            return
        r = as_real_array("rate", rate)
        s = self.points.shape[1]
        if r.size % s == 0 and self.rate_outside(r.reshape(-1, s)).any():
            warnings.warn(
                f"rate {np.ravel(rate).tolist()} lies outside the design's rate box "
                f"{self.rate_bounds.tolist()}: the controller there is an extrapolation and "
                "the design's guarantee does not hold (simulations clip it: clip_rates)",
                RateOutsideBoundsWarning,
                stacklevel=3,
            )

    def _rate(self, rate, count: int) -> np.ndarray | None:
        if rate is None:
            return None
        s = self.points.shape[1]
        r = as_real_array("rate", rate)
        if r.ndim <= 1:
            if r.size != s:
                raise InputError(
                    f"rate must have {s} entries (one per scheduling variable); got {r.size}"
                )
            r = np.broadcast_to(r.reshape(1, s), (count, s))
        if r.shape != (count, s):
            raise InputError(f"rate must have shape ({count}, {s}) like rho; got {r.shape}")
        return r

    def evaluate(self, rho=None, *, clip: bool = False, feedthrough: bool = False, rate=None):
        """(A_k, B_k, C_k[, D_k]) at one point (see `evaluate_batch`); a rate outside
        the rate box warns (`RateOutsideBoundsWarning`)."""
        self._warn_rate(rate)
        arr = self._rho(rho)
        if arr.shape[0] != 1:
            raise InputError(f"rho must be one point; got {arr.shape[0]} (use evaluate_batch)")
        out = self.evaluate_batch(arr, clip=clip, feedthrough=feedthrough, rate=rate)
        return tuple(M[0] for M in out)

    def statespace(self, rho=None, rate=None, *, clip: bool = False, name: str = "K"):
        """The frozen controller at ρ as a ``control.StateSpace`` (D may be nonzero).

        With a `formula` (a design by the formulas of a ParametricPlant) the
        matrices are the closed form at R(ρ), S(ρ) and the plant at ρ; else they are
        interpolated between the grid points (see `ControllerFormula` for the
        "lmi" reconstruction and singular plants).

        Parameters
        ----------
        rho : array_like, shape (s,), optional
            Scheduling point; None for a controller of one grid point.
        rate : array_like, shape (s,), optional
            ρ̇ [units of ρ per second] (default zero). A design with a constant Lyapunov
            pair gives a controller that does not depend on ρ̇; a rate-bounded design's
            A_k does (``A_k(ρ) + Σ_i ρ̇_i rate_A_i(ρ)``; see the class notes for how to
            supply ρ̇ in simulation). Outside the design's rate box it warns
            (`RateOutsideBoundsWarning`) and is used as given.
        clip : bool
            Project ρ onto the hull of the grid (the plant's bounds box with a formula)
            instead of raising.
        name : str
            System name.

        Returns
        -------
        control.StateSpace
            Inputs named like the plant's measurements, outputs like its controls.
        """
        import control  # python-control costs ~1 s to import; only loaded when used

        A, B, C, D = self.evaluate(rho, clip=clip, feedthrough=True, rate=rate)
        return control.ss(
            A,
            B,
            C,
            D,
            inputs=list(self.input_names),
            outputs=list(self.output_names),
            states=[f"xk[{i}]" for i in range(self.n_k)],
            name=name,
        )

    def iosystem(self, *, name: str = "K", clip: bool = True):
        """The scheduled controller as a python-control nonlinear I/O system.

        Inputs: the measurements (`input_names`) followed by the scheduling
        variables (`names`) and, for a rate-bounded design (`has_rate_terms`),
        their rates ``<name>_dot`` (measured, estimated or zero: see the class notes;
        rates outside the design's rate box are clipped onto it and counted in
        `rate_clips`);
        outputs: the controls (`output_names`); state: x_k. At every instant the
        matrices are interpolated at the current ρ (projected onto the hull of the grid
        when ``clip``), so that ``control.input_output_response`` simulates the
        gain-scheduled loop with any scheduling signal.

        Returns
        -------
        control.NonlinearIOSystem
        """
        import control  # python-control costs ~1 s to import; only loaded when used

        ny = self.n_y
        s = self.points.shape[1]
        rated = self.has_rate_terms

        def matrices(u):
            u = np.asarray(u, dtype=float)
            rho = u[ny : ny + s]
            rate = self.clip_rates(u[ny + s : ny + 2 * s])[0] if rated else None
            return self.evaluate(rho, clip=clip, feedthrough=True, rate=rate)

        def update(t, x, u, params):
            A, B, _, _ = matrices(u)
            return A @ x + B @ u[:ny]

        def output(t, x, u, params):
            _, _, C, D = matrices(u)
            return C @ x + D @ u[:ny]

        return control.nlsys(
            update,
            output,
            inputs=[
                *self.input_names,
                *self.names,
                *([f"{n}_dot" for n in self.names] if rated else []),
            ],
            outputs=list(self.output_names),
            states=[f"xk[{i}]" for i in range(self.n_k)],
            name=name,
        )

    def pole_magnitude_max(self) -> float:
        """Largest controller pole magnitude over the grid points [rad/s] (its fastest pole)."""
        return float(max(np.max(np.abs(np.linalg.eigvals(a)), initial=0.0) for a in self.A))


def synthesize_controller(
    plants: PlantsLike,
    R,
    S,
    gamma: float,
    *,
    method: str = "auto",
    solver_options=None,
    factors: CouplingFactors | None = None,
    basis: LyapunovBasis | None = None,
) -> LPVController:
    """Controller at every grid point of ``plants`` (nominal data, Δ = 0) from (R, S, γ).

    Parameters
    ----------
    plants : GriddedPlant, GeneralizedPlant, UncertainPlant or sequence of them
        The gridded plant (see `robustlmi.lpv.as_gridded`).
    R, S : array_like, shape (n_x, n_x)
        Lyapunov pair satisfying (13)-(15) at level ``gamma`` (plant coordinates).
    gamma : float
        Performance level γ > 0.
    method : {"auto", "formulas", "lmi", "explicit"}
        ``"formulas"``: the paper's (16)-(18) (regular plants, D11 = 0; D_k = 0);
        ``"lmi"``: the closed-loop LMI with P fixed, solved for the smallest gains at half
        the largest margin (any plant; D_k may be nonzero);
        ``"explicit"``: the closed-loop LMI's explicit central solution (no solver; needs
        [B2; D12] of full column rank and [C2, D21] of full row rank; larger gains);
        ``"auto"``: the formulas where they apply at every point, else the LMI.
    solver_options : mapping, optional
        Clarabel settings of the controller LMI.
    factors : CouplingFactors, optional
        Factors ``M Nᵀ = I - R S`` to use (default: the SVD ones).
    basis : LyapunovBasis, optional
        For a parameter-dependent pair: R, S are then the coefficients (K, n_x, n_x).
        The controller uses ``M`` constant (the SVD factor of the grid's average pair)
        and ``N(ρ) = (M⁻¹ (I - R S))ᵀ``: the closed-loop LMI at every rate vertex ("lmi",
        also "auto"), or the formulas (16)-(18) at every point ("formulas");
        its A_k depends on ρ̇ (``rate_A``, see
        `robustlmi.lpv.reconstruction.rate_term`).

    Returns
    -------
    LPVController
        With the plant's signal names (inputs y, outputs u).
    """
    gp: GriddedPlant = as_gridded(plants)
    gamma = positive_float("gamma", gamma)
    nx = gp.plants[0].nominal.n_x
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    if basis is not None:
        R = as_real_array("R", R)
        S = as_real_array("S", S)
        if R.shape != (basis.K, nx, nx) or S.shape != (basis.K, nx, nx):
            raise InputError(
                f"R and S must be the basis coefficients, shape ({basis.K}, {nx}, {nx}); got "
                f"{R.shape} and {S.shape}"
            )
        if not basis.is_constant:
            return _rate_controller(gp, R, S, gamma, method, solver_options, basis)
        R, S = basis.combine(R, 0), basis.combine(S, 0)
    R, S = check_pair(as_matrix("R", R, (nx, nx)), as_matrix("S", S, (nx, nx)))
    nominal = gp.nominal()
    if method == "auto":
        simple = all(is_regular(p) and not np.any(p.D11) for p in nominal)
        method = "formulas" if simple else "lmi"
    f = coupling_factors(R, S) if factors is None else factors
    mats = []
    for j, plant in enumerate(nominal):
        try:
            if method == "formulas":
                Ak, Bk, Ck = controller_matrices(plant, R, S, gamma, f)
                Dk = np.zeros((plant.n_u, plant.n_y))
            elif method == "lmi":
                Ak, Bk, Ck, Dk = controller_matrices_lmi(
                    plant, R, S, gamma, f, solver_options=solver_options
                )
            else:
                Ak, Bk, Ck, Dk = controller_matrices_explicit(plant, R, S, gamma, f)
        except (InputError, SolverError) as exc:
            raise type(exc)(f"plants[{j}]: {exc}") from exc
        mats.append((Ak, Bk, Ck, Dk))
    return _assemble(gp, mats, gamma, factors=f)


def _assemble(gp: GriddedPlant, mats, gamma: float, **extra) -> LPVController:
    """The LPVController of per-point ``(A_k, B_k, C_k, D_k)``, named like the plant's signals."""
    A, B, C, D = (np.stack(m) for m in zip(*mats, strict=True))
    ref = gp.nominal()[0]
    return LPVController(gp.points, A, B, C, gp.names, gamma=gamma, D=D,
                         input_names=ref.y_names, output_names=ref.u_names, **extra)


def _rate_controller(gp, R, S, gamma, method, solver_options, basis) -> LPVController:
    """Controller of a parameter-dependent pair, ``M`` constant and ``N(ρ_j)``
    (`robustlmi.lpv.reconstruction.rate_factors`), plus the rate term of A_k.

    ``"formulas"``: (16)-(18) at every point with ``R(ρ_j), S(ρ_j)`` and those factors. The
    congruence of ``Ṗ`` adds ``-Ṙ`` and ``+Ṡ`` to the diagonal blocks of the congruent
    closed-loop LMI, i.e. to (13) and (14), and ``-S Ṙ`` off the diagonal, which the rate
    term of A_k cancels; that the result is negative at every rate vertex is checked by
    the tests (the closed-loop LMI with P(ρ) and Ṗ from finite differences), not proved
    here. In closed form at any point: the controller of a design can be built on a finer
    grid than the design's (the same R, S, basis functions and rate bounds on the new
    points; its frozen loops there need (13)-(15) to hold there, which
    `robustlmi.lpv.lmi_max_eigenvalues` checks). ``"lmi"``: per point, one solution G
    of the closed-loop LMI at every rate vertex (any plant; one SDP per point)."""
    if method not in ("auto", "lmi", "formulas"):
        raise InputError(
            f"method must be 'auto', 'formulas' or 'lmi' for a parameter-dependent Lyapunov "
            f"pair; got {method!r} (the explicit solution assumes a constant pair)"
        )
    nominal = gp.nominal()
    method = "lmi" if method == "auto" else method
    _, factors = rate_factors(R, S, basis)
    vertices = basis.rate_vertices()
    s = gp.points.shape[1]
    mats, rate_A = [], []
    for j, (plant, f) in enumerate(zip(nominal, factors, strict=True)):
        Rj, Sj = basis.combine(R, j), basis.combine(S, j)
        dR, dS = basis.partials(R, j), basis.partials(S, j)
        try:
            if method == "formulas":
                Ak, Bk, Ck = controller_matrices(plant, Rj, Sj, gamma, f)
                Dk = np.zeros((plant.n_u, plant.n_y))
            else:
                rates = [(np.einsum("i,iab->ab", v, dR), np.einsum("i,iab->ab", v, dS))
                         for v in vertices if np.any(v)]
                Ak, Bk, Ck, Dk = controller_matrices_lmi(
                    plant, Rj, Sj, gamma, f, solver_options=solver_options, rates=rates
                )
        except (InputError, SolverError) as exc:
            raise type(exc)(f"plants[{j}]: {exc}") from exc
        mats.append((Ak, Bk, Ck, Dk))
        rate_A.append(np.stack([rate_term(Sj, dR[i], f) for i in range(s)]))
    return _assemble(gp, mats, gamma, rate_A=np.stack(rate_A), rate_bounds=basis.rate_bounds)
