"""Synthetic robust LMIs with known structure for benchmarks, notebooks and tests.

Two families, both built from random but reproducible plant data (every builder
takes an ``rng``: a `numpy.random.Generator`, a non-negative int seed or
None):

* `f16_sized` has the shape of the paper's section III: two symmetric
  ``nx × nx`` variables R and S (n = nx(nx + 1), 110 for the default nx = 10),
  ``n_grid`` "grid points" each giving one bounded-real LMI in R and one in S
  (``nx + 10`` rows: 20 by default), and the coupling LMI
  [[R, I], [I, S]] ≻ 0: ``2·n_grid + 1`` blocks (21 by default).  They are the
  LMIs (13)-(15) of `robustlmi.lpv.robust_hinf_problem` for plants without
  a control input, where (13)-(14) reduce to the bounded-real LMIs.  One uncertain
  scalar Δ ~ U(-1, 1) moves one row of every A matrix, like Cmq in the F-16
  model.  γ is fixed a little above the nominal minimum, so the nominal solution
  is only partly robust.  ``benchmarks/bench_ellipsoid.py`` uses it.
* `lpv_bounded_real` is a robust bounded-real LMI with p uncertain
  parameters: P = Pᵀ ∈ R^{nx×nx}, grid points j with
  A_j(Δ) = A0_j + (1/p) Σ_k Δ_k A_jk (‖A_jk‖₂ = 0.6), Δ ~ U([-1, 1]^p), blocks
  [[A_jᵀP + PA_j + C_jᵀC_j, PB_j], [B_jᵀP, −γ²I]] ≺ 0 and P ≻ 0.  The 1/p
  scaling keeps the problem robustly feasible as p grows (not guaranteed for
  every draw: the vertex SDP, exact for an LMI affine in Δ, is the check).
  ``benchmarks/bench_scaling.py`` and ``examples/03_cost_growth.ipynb`` use it.

Nothing here is exported from `robustlmi`; import the module itself::

    from robustlmi import testproblems
    tp = testproblems.lpv_bounded_real(p=3, rng=0)
    tp.problem.solve_vertices(tp.objective)
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from .checks import as_generator, check_size, positive_float, positive_int
from .errors import InputError, SolverError
from .lpv.plant import GeneralizedPlant, GriddedPlant, UncertainPlant
from .lpv.synthesis import hinf_lmis, robust_hinf_problem
from .problem import DEFAULT_MARGIN, RobustLMI
from .status import is_success
from .uncertainty import Uniform

__all__ = [
    "LPVData",
    "SyntheticProblem",
    "f16_sized",
    "f16_sized_nominal_gamma",
    "f16_sized_plants",
    "lpv_bounded_real",
    "lpv_data",
    "lpv_robust_gamma",
]


@dataclass
class SyntheticProblem:
    """A synthetic robust LMI and the handles needed to use it.

    Attributes
    ----------
    problem : RobustLMI
        The robust LMI (every block stated as "≺ 0" or "≻ 0").
    variables : dict of str to cvxpy.Variable
        The decision variables by name (``"R"``, ``"S"`` or ``"P"``).
    parameter : cvxpy.Parameter
        The uncertain parameter Δ (scalar or a vector of length p).
    gamma : float
        The fixed performance level used in the blocks.
    gamma_min : float
        The reference minimum γ that ``gamma`` was derived from (the nominal
        minimum for `f16_sized`, the p = 1 robust minimum for
        `lpv_bounded_real`).
    objective : cvxpy.Minimize or None
        A natural objective for the deterministic SDPs (None: feasibility).
    description : str
        One line saying what the problem is.
    """

    problem: RobustLMI
    variables: dict[str, cp.Variable]
    parameter: cp.Parameter
    gamma: float
    gamma_min: float
    objective: cp.Minimize | None = None
    description: str = field(default="")


# --------------------------------------------------------------------------- F-16 sized
_NZ, _NW = 5, 5  # outputs and inputs of every f16_sized plant (at most 5 are active)


def f16_sized_plants(
    rng: np.random.Generator | int | None = 0, *, n_grid: int = 10, nx: int = 10
) -> GriddedPlant:
    """Random LPV-like plants that share a quadratic Lyapunov matrix.

    Each grid point j is a plant ``ẋ = A_j(Δ) x + B_j w``, ``z = C_j x + D_j w``
    with no control input (so the LMIs (13)-(14) of `robustlmi.lpv` are the
    plain bounded-real LMIs in R and in S).  ``A_j(Δ) = A0_j + Δ·A1_j`` with
    A0 = −I + K/2 + 0.05·N and one skew-symmetric K for all points (so the points
    resemble each other, as trim points of one aircraft do); Δ moves row 3 of A
    (the "pitch damping" row; row 1 when nx < 3) by up to ±0.5.  Each point
    draws nz ∈ {2..5} active outputs and nw ∈ {3..5} active inputs; the plants
    have 5 of each (a grid shares its dimensions), the inactive ones zero.  An
    inactive channel only adds a decoupled −γ eigenvalue to the LMIs, so it
    changes neither the feasible set nor λ̄ where λ̄ > −γ.

    Parameters
    ----------
    rng : numpy.random.Generator, int or None
        Source of the data (an int seeds ``numpy.random.default_rng``).
    n_grid : int
        Number of grid points (≥ 1).
    nx : int
        Order of the plants (≥ 1).

    Returns
    -------
    robustlmi.lpv.GriddedPlant
        Points 0, 1, ..., n_grid − 1; every plant an UncertainPlant with one Δ in A.
    """
    gen, _ = as_generator(rng)
    n_grid = positive_int("n_grid", n_grid)
    nx = positive_int("nx", nx)
    check_size(f"f16_sized_plants(n_grid={n_grid}, nx={nx})",
               nbytes=8.0 * n_grid * (3 * nx * nx + 10 * nx + 25) + 8.0 * nx * nx)
    row = 2 if nx >= 3 else 0
    K = gen.normal(size=(nx, nx))
    K = K - K.T
    plants = []
    for _ in range(n_grid):
        nz = int(gen.integers(2, 6))
        nw = int(gen.integers(3, 6))
        A0 = -np.eye(nx) + 0.5 * K + 0.05 * gen.normal(size=(nx, nx))
        A1 = np.zeros((nx, nx))
        A1[row, :] = 0.1 * gen.normal(size=nx)
        A1[row, row] = 0.5
        B, C, D = np.zeros((nx, _NW)), np.zeros((_NZ, nx)), np.zeros((_NZ, _NW))
        B[:, :nw] = 0.5 * gen.normal(size=(nx, nw))
        C[:nz] = 0.5 * gen.normal(size=(nz, nx))
        D[:nz, :nw] = 0.1 * gen.normal(size=(nz, nw))
        nominal = GeneralizedPlant(A0, B, np.zeros((nx, 0)), C, np.zeros((0, nx)), D,
                                   np.zeros((_NZ, 0)), np.zeros((0, _NW)), np.zeros((0, 0)))
        plants.append(UncertainPlant(nominal, ({"A": A1},)))
    return GriddedPlant(np.arange(n_grid, dtype=float).reshape(-1, 1), plants)


def _check_plants(plants) -> GriddedPlant:
    if not isinstance(plants, GriddedPlant):
        raise InputError(
            f"plants must be a GriddedPlant (see f16_sized_plants); got {type(plants).__name__}")
    return plants


def f16_sized_nominal_gamma(plants: GriddedPlant, margin: float = DEFAULT_MARGIN) -> float:
    """Minimum γ of the nominal (Δ = 0) LMIs (13)-(15) of ``plants``, by one SDP.

    Parameters
    ----------
    plants : robustlmi.lpv.GriddedPlant
        The grid points (`f16_sized_plants`).
    margin : float
        Strictness margin: every block is imposed as ``≼ −margin·I``.

    Returns
    -------
    float
        γ to about 1e-6 relative (Clarabel).

    Raises
    ------
    SolverError
        If the SDP is not solved.
    """
    margin = positive_float("margin", margin)
    lmis = hinf_lmis(_check_plants(plants), None, uncertain=False)
    cons = []
    for c in lmis.blocks:
        expr = c.args[0]  # the constraint is expr ⪰ 0
        cons.append(expr >> margin * np.eye(expr.shape[0]))
    _solve_min(cp.Problem(cp.Minimize(lmis.gamma), cons), "nominal minimum-γ SDP")
    return float(lmis.gamma.value)


def _solve_min(prob: cp.Problem, what: str) -> None:
    with warnings.catch_warnings():  # optimal_inaccurate is fine: γ only sets the scale
        warnings.simplefilter("ignore", UserWarning)
        prob.solve(solver=cp.CLARABEL)
    if not is_success(prob.status):
        raise SolverError(f"{what}: Clarabel returned {prob.status!r}")


def f16_sized(
    rng: np.random.Generator | int | None = 0,
    *,
    gamma: float | None = None,
    gamma_factor: float = 1.02,
    n_grid: int = 10,
    nx: int = 10,
) -> SyntheticProblem:
    """A robust LMI of the F-16 study's size and structure (n = 110, 21 blocks).

    The LMIs are `robustlmi.lpv.robust_hinf_problem` (13)-(15) of
    `f16_sized_plants`.

    Parameters
    ----------
    rng : numpy.random.Generator, int or None
        Source of the plant data (`f16_sized_plants`).
    gamma : float, optional
        Performance level.  By default ``gamma_factor`` × the nominal minimum,
        which costs one extra SDP (about 1 s at the default size).
    gamma_factor : float
        Used when ``gamma`` is None.  At the default 1.02 the nominal problem is
        feasible but the robust one is not: for ``rng=0`` the vertex SDP (exact,
        Δ enters affinely) is infeasible and the nominal solution is feasible on
        about 20 % of the Δ.  An ellipsoid run therefore updates on (nearly)
        every iteration, the most expensive kind, which suits timing.
    n_grid : int
        Number of grid points: ``2·n_grid + 1`` blocks.
    nx : int
        Order of R and S: n = nx(nx + 1).

    Returns
    -------
    SyntheticProblem
        ``variables`` holds ``"R"`` and ``"S"``; ``parameter`` is Δ ~ U(-1, 1)
        (shape (1,)); ``gamma_min`` is the nominal minimum γ (NaN when ``gamma``
        was given).
    """
    plants = f16_sized_plants(rng, n_grid=n_grid, nx=nx)
    if gamma is None:
        factor = positive_float("gamma_factor", gamma_factor)
        gamma_min = f16_sized_nominal_gamma(plants)
        gamma = factor * gamma_min
    else:
        gamma, gamma_min = positive_float("gamma", gamma), float("nan")
    rob = robust_hinf_problem(plants, gamma, Uniform(-1.0, 1.0))
    return SyntheticProblem(
        problem=rob.problem, variables={"R": rob.R, "S": rob.S}, parameter=rob.delta,
        gamma=float(gamma), gamma_min=gamma_min, objective=None,
        description=(f"F-16-sized robust LMI: n = {nx * (nx + 1)}, {2 * n_grid + 1} blocks, "
                     f"one Δ ~ U(-1, 1), γ = {gamma:.4g}"))


# ------------------------------------------------------------------------- LPV, p params
@dataclass(frozen=True)
class LPVData:
    """Grid-point data of `lpv_bounded_real`, for up to ``p_max`` parameters.

    Attributes
    ----------
    A0 : ndarray, shape (n_grid, nx, nx)
    Ak : ndarray, shape (n_grid, p_max, nx, nx)
        Δ-coefficients, each of spectral norm 0.6 (problem p uses the first p).
    B : ndarray, shape (n_grid, nx, nw)
    C : ndarray, shape (n_grid, nz, nx)
    """

    A0: np.ndarray
    Ak: np.ndarray
    B: np.ndarray
    C: np.ndarray

    @property
    def p_max(self) -> int:
        """Largest number of parameters the data supports."""
        return self.Ak.shape[1]

    @property
    def nx(self) -> int:
        """Order of P."""
        return self.A0.shape[1]


def lpv_data(
    rng: np.random.Generator | int | None = 0,
    p_max: int = 8,
    *,
    nx: int = 5,
    nw: int = 2,
    nz: int = 2,
    n_grid: int = 3,
) -> LPVData:
    """Random grid-point data for `lpv_bounded_real`.

    A0_j = −I + (K_j − K_jᵀ)/2 + 0.1·N_j (stable, nearly normal), A_jk = 0.6·E/‖E‖₂,
    B_j ~ N(0, 1), C_j ~ 0.5·N(0, 1).  Problems with different p built from the
    same data share A0, B, C and the first A_jk.

    Parameters
    ----------
    rng : numpy.random.Generator, int or None
        Source of the data.
    p_max : int
        Number of Δ-coefficients drawn per grid point.
    nx, nw, nz : int
        State, input and output dimensions.
    n_grid : int
        Number of grid points.

    Returns
    -------
    LPVData
    """
    gen, _ = as_generator(rng)
    p_max = positive_int("p_max", p_max)
    nx, nw, nz = positive_int("nx", nx), positive_int("nw", nw), positive_int("nz", nz)
    n_grid = positive_int("n_grid", n_grid)
    check_size(f"lpv_data(p_max={p_max}, nx={nx}, n_grid={n_grid})",
               nbytes=8.0 * n_grid * ((p_max + 2) * nx * nx + nx * nw + nz * nx))
    A0, Ak, B, C = [], [], [], []
    for _ in range(n_grid):  # the draw order is fixed: same seed, same problems
        K = gen.normal(size=(nx, nx))
        A0.append(-np.eye(nx) + 0.5 * (K - K.T) + 0.1 * gen.normal(size=(nx, nx)))
        coefs = []
        for _ in range(p_max):
            E = gen.normal(size=(nx, nx))
            coefs.append(0.6 * E / np.linalg.norm(E, 2))
        Ak.append(coefs)
        B.append(gen.normal(size=(nx, nw)))
        C.append(0.5 * gen.normal(size=(nz, nx)))
    return LPVData(np.array(A0), np.array(Ak), np.array(B), np.array(C))


def _lpv_block(P, A, B, C, g2):
    PA = P @ A
    nw = B.shape[1]
    return cp.bmat([[PA.T + PA + C.T @ C, P @ B], [B.T @ P, -g2 * np.eye(nw)]])


def lpv_robust_gamma(data: LPVData, margin: float = DEFAULT_MARGIN) -> float:
    """Minimum γ of the p = 1 vertex LMIs (Δ = ±1) of `lpv_bounded_real`.

    With the 1/p scaling, p = 1 has the largest perturbation along one direction,
    so γ a little above this value is in practice robustly feasible for every p
    (check with ``solve_vertices``).

    Parameters
    ----------
    data : LPVData
        The grid-point data.
    margin : float
        Strictness margin of the SDP.

    Returns
    -------
    float

    Raises
    ------
    SolverError
        If the SDP is not solved.
    """
    margin = positive_float("margin", margin)
    if not isinstance(data, LPVData):
        raise InputError(f"data must be an LPVData (see lpv_data); got {type(data).__name__}")
    nx, nw = data.nx, data.B.shape[2]
    P = cp.Variable((nx, nx), symmetric=True)
    g2 = cp.Variable()  # γ²
    cons = [P >> margin * np.eye(nx)]
    for j in range(data.A0.shape[0]):
        for s in (-1.0, 1.0):
            blk = _lpv_block(P, data.A0[j] + s * data.Ak[j, 0], data.B[j], data.C[j], g2)
            cons.append(blk << -margin * np.eye(nx + nw))
    _solve_min(cp.Problem(cp.Minimize(g2), cons), "robust minimum-γ SDP (p = 1)")
    return float(np.sqrt(g2.value))


def lpv_bounded_real(
    p: int,
    rng: np.random.Generator | int | None = 0,
    *,
    data: LPVData | None = None,
    gamma: float | None = None,
    gamma_factor: float = 1.1,
    p_max: int = 8,
    nx: int = 5,
    nw: int = 2,
    nz: int = 2,
    n_grid: int = 3,
) -> SyntheticProblem:
    """Robust bounded-real LMI with ``p`` affine uncertain parameters (n = nx(nx+1)/2).

    Parameters
    ----------
    p : int
        Number of uncertain parameters, 1 ≤ p ≤ ``data.p_max``.
    rng : numpy.random.Generator, int or None
        Source of the data when ``data`` is None (`lpv_data` with
        ``p_max``, ``nx``, ``nw``, ``nz``, ``n_grid``).
    data : LPVData, optional
        Reuse data (e.g. one draw for p = 1..8: pass ``lpv_data(...)``).
    gamma : float, optional
        Performance level.  By default ``gamma_factor`` × `lpv_robust_gamma`
        (one extra small SDP).  For the default data (``rng=0``) γ = 1.1 × the
        p = 1 robust minimum is robustly feasible for p = 1..8: the vertex SDP is
        ``optimal`` at each.
    gamma_factor : float
        Used when ``gamma`` is None.
    p_max, nx, nw, nz, n_grid : int
        Passed to `lpv_data` when ``data`` is None.  Keep ``p_max`` fixed
        (default 8) to get the same data for every p.

    Returns
    -------
    SyntheticProblem
        ``variables`` holds ``"P"``; ``parameter`` is Δ ∈ R^p, U([-1, 1]^p);
        ``objective`` is minimise trace P; ``gamma_min`` is the p = 1 robust
        minimum (NaN when ``gamma`` was given).
    """
    if data is None:
        data = lpv_data(rng, max(positive_int("p_max", p_max), positive_int("p", p)),
                        nx=nx, nw=nw, nz=nz, n_grid=n_grid)
    elif not isinstance(data, LPVData):
        raise InputError(f"data must be an LPVData (see lpv_data); got {type(data).__name__}")
    p = positive_int("p", p)
    if p > data.p_max:
        raise InputError(f"p must be at most data.p_max = {data.p_max}; got {p}")
    if gamma is None:
        gamma_min = lpv_robust_gamma(data)
        gamma = positive_float("gamma_factor", gamma_factor) * gamma_min
    else:
        gamma, gamma_min = positive_float("gamma", gamma), float("nan")
    n_pts, nx = data.A0.shape[0], data.nx
    P = cp.Variable((nx, nx), symmetric=True, name="P")
    d = cp.Parameter(p, name="delta")
    blocks = []
    for j in range(n_pts):
        A = data.A0[j] + sum(d[k] * data.Ak[j, k] for k in range(p)) / p
        blocks.append(_lpv_block(P, A, data.B[j], data.C[j], gamma**2) << 0)
    blocks.append(P >> 0)
    names = [f"bounded-real {j}" for j in range(n_pts)] + ["P > 0"]
    problem = RobustLMI(blocks, {d: Uniform(-1.0, 1.0)}, names=names)
    return SyntheticProblem(
        problem=problem, variables={"P": P}, parameter=d, gamma=float(gamma),
        gamma_min=gamma_min, objective=cp.Minimize(cp.trace(P)),
        description=(f"LPV robust bounded-real LMI: p = {p}, n = {nx * (nx + 1) // 2}, "
                     f"{n_pts + 1} blocks, Δ ~ U([-1, 1]^{p}), γ = {gamma:.4g}"))
