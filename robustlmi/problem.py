"""Robust LMIs stated symbolically in CVXPY, and their deterministic SDP baselines.

A `RobustLMI` is a list of CVXPY PSD constraints (``expr << 0``,
``expr >> 0``, ``A << B``) that are affine in the decision variables and affine
in uncertain ``cvxpy.Parameter``s carrying distributions.  Each block is
normalised to "F ≺ 0".  A parameter that appears in the blocks without a
distribution is a fixed design constant (its current ``.value`` is used), which
is how a fixed performance level γ is stated.

The deterministic baselines impose every block at a finite set of Δ's (the
nominal point, the 2^p vertices, a k^p grid or a random scenario sample) and
solve one SDP with Clarabel.  Strict inequalities are imposed with a margin,
``F(x, Δ) ≼ -margin·I``; an optional feasibility radius bounds ``‖x‖₂ ≤ r`` like
MATLAB LMI Lab's (the paper used r = 10⁴).
"""

from __future__ import annotations

import difflib
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from . import cube, limits
from . import scenario as scen
from . import status as st
from .affine import (
    AffineLMI,
    PackedVariables,
    VariableSlot,
    canonical_coefficients,
    pack_values,
    unpack_values,
    variable_slots,
)
from .checks import (
    as_bool,
    as_generator,
    as_mapping,
    as_names,
    as_real_array,
    check_size,
    describe,
    nonnegative_float,
    open_unit_interval,
    positive_float,
    positive_int,
    power,
)
from .errors import InputError, NotAffineError
from .uncertainty import UncertaintySet, deterministic_rows

DEFAULT_MARGIN = 1e-6

CLARABEL_SETTINGS: frozenset[str] = frozenset(
    k for k in dir(clarabel.DefaultSettings()) if not k.startswith("_") and k != "default")
"""The names ``solver_options`` may use (Clarabel's settings)."""


class InaccurateSolutionWarning(UserWarning):
    """The solver returned ``optimal_inaccurate``: the numbers may be off."""


@dataclass
class SDPResult:
    """Result of a deterministic SDP (nominal, vertices, grid or scenario).

    Attributes
    ----------
    method : str
        ``"nominal"``, ``"vertices"``, ``"grid"``, ``"scenario"`` or ``"matrix_cube"``.
    status : str
        CVXPY's status word (``optimal``, ``optimal_inaccurate``, ``infeasible``,
        ``unbounded``, ...) or ``"solver_error"``.
    success : bool
        `robustlmi.status.is_success` of ``status``: True for ``optimal`` and
        ``optimal_inaccurate``.
    message : str
        What happened, and what to try where the solver failed.
    value : float or None
        Objective value (0 for a feasibility problem).
    variables : dict
        ``{Variable: ndarray}`` at the solution (empty when not solved).
    x : ndarray or None
        The packed decision vector (see `AffineLMI.pack`).
    n_scenarios : int
        Number of Δ values imposed.
    n_blocks : int
        Number of LMI blocks in the SDP: the Δ-dependent blocks once per Δ, the Δ-free
        blocks once (for the matrix cube: its relaxation's blocks).
    compile_time, solve_time : float
        Seconds to build the CVXPY problem and to solve it (CVXPY + Clarabel).
    iterations : int or None
        Clarabel's iteration count.
    seed : int, dict or None
        Seed of the scenario sample.
    coverage : str or None
        For the vertex, grid and matrix-cube methods, what the imposed points or box cover
        (`robustlmi.status.COVERAGE`): ``"exact"`` (no derived parameters),
        ``"over-bound"`` (derived parameters treated as independent within their bounds),
        ``"sampled only"`` (derived parameters without bounds: not a certificate).
    tightness : float or None
        For ``"matrix_cube"``: Ben-Tal & Nemirovski's ϑ(μ) (`robustlmi.cube.theta`):
        a point the relaxation rejects fails the robust LMI on the box scaled by ϑ about its
        centre. 1 means exact.
    rank : int or None
        For ``"matrix_cube"``: μ, the generic rank of the uncertain terms F_k(x).
    strategy : str or None
        For ``"scenario"``: ``"full"`` or ``"generation"`` (the one that ran).
    rounds : int or None
        For a ``"generation"`` scenario: SDPs solved.
    support : int or None
        For a scenario program with an objective: the size of the final working set, a
        support sub-sample (the solution on it satisfies all N samples).
    risk_bound : float or None
        For a scenario program with an objective: Garatti & Campi's (2022) a-posteriori bound
        ε(support) on the violation probability of the solution, at confidence 1 − ``beta``
        (`robustlmi.scenario.risk_bound`).
    beta : float or None
        The confidence parameter of ``risk_bound``.
    """

    method: str
    status: str
    success: bool
    message: str
    value: float | None
    variables: dict = field(default_factory=dict)
    x: np.ndarray | None = None
    n_scenarios: int = 0
    n_blocks: int = 0
    compile_time: float = 0.0
    solve_time: float = 0.0
    iterations: int | None = None
    seed: int | dict | None = None
    coverage: str | None = None
    tightness: float | None = None
    rank: int | None = None
    strategy: str | None = None
    rounds: int | None = None
    support: int | None = None
    risk_bound: float | None = None
    beta: float | None = None


def _blocks_list(blocks) -> list:
    if isinstance(blocks, cp.constraints.constraint.Constraint):
        return [blocks]
    try:
        out = list(blocks)
    except TypeError as exc:
        raise InputError(
            f"blocks must be a CVXPY constraint or a list of them; got {type(blocks).__name__}"
        ) from exc
    if not out:
        raise InputError("blocks must contain at least one LMI constraint; got none")
    return out


class RobustLMI(PackedVariables):
    """A robust LMI F(x, Δ) ≺ 0 for all Δ in the uncertainty box (eq. 1).

    Parameters
    ----------
    blocks : cvxpy constraint or list of them
        PSD constraints ``expr << 0``, ``expr >> 0`` or ``A << B``; each is one
        diagonal block of F, normalised to ``F_b ≺ 0``.
    uncertainty : mapping of cvxpy.Parameter to Distribution or Derived, optional
        The uncertain parameters and their distributions.
    names : list of str, optional
        Labels of the blocks (for messages and reports).
    """

    def __init__(self, blocks, uncertainty: Mapping | None = None, *, names=None) -> None:
        self.blocks = _blocks_list(blocks)
        self.uncertainty = (
            uncertainty if isinstance(uncertainty, UncertaintySet) else UncertaintySet(uncertainty)
        )
        if names is None:
            names = [f"block {b}" for b in range(len(self.blocks))]
        self.names = as_names("names", names, len(self.blocks))
        self._exprs = [self._normalised(b, c) for b, c in enumerate(self.blocks)]
        # dicts keyed by the leaves keep first-appearance order; `in` on a list would
        # call cvxpy's == (which builds a constraint) instead of comparing identity
        variables = list(dict.fromkeys(v for e in self._exprs for v in e.variables()))
        params = list(dict.fromkeys(p for e in self._exprs for p in e.parameters()))
        for var in variables:
            self._check_variable(var)
        uncertain = set(self.uncertainty.parameters)
        self._check_all_used(set(params))
        self.fixed_parameters = [p for p in params if p not in uncertain]
        self._fixed_values()
        self.slots: list[VariableSlot] = variable_slots(variables)
        self._compiled: AffineLMI | None = None
        self._compiled_fixed: list | None = None

    # -------------------------------------------------------------- validation
    def _check_all_used(self, in_blocks: set) -> None:
        """Refuse uncertain parameters that no block uses (they would add a dimension to Δ)."""
        unc = self.uncertainty
        used = set(in_blocks)
        for p in unc.derived:
            if p in in_blocks:
                used.update(unc.derived_of(p))
        for p in unc.parameters:
            if p not in used:
                raise InputError(
                    f"uncertainty has parameter {p.name()!r}, which no block uses; remove it "
                    "from the mapping (an unused parameter would add a dimension to Δ)")

    def _fixed_values(self) -> list[np.ndarray]:
        """The fixed parameters' current values, checked to be set and finite."""
        values = []
        for p in self.fixed_parameters:
            if p.value is None:
                raise InputError(
                    f"parameter {p.name()!r} appears in the blocks but has no distribution in "
                    "uncertainty and no value; give it a distribution (uncertain) or a value "
                    "(fixed constant)"
                )
            value = np.array(p.value, dtype=float)
            if not np.isfinite(value).all():
                raise InputError(f"parameter {p.name()!r} has a NaN or inf value; a fixed "
                                 "parameter must have a finite value")
            values.append(value)
        return values

    def _normalised(self, b: int, con) -> cp.Expression:
        """Return F_b with the block stated as F_b ≺ 0."""
        if not isinstance(con, cp.constraints.PSD):
            raise InputError(
                f"blocks[{b}] must be a PSD constraint (expr << 0, expr >> 0 or A << B); "
                f"got {type(con).__name__}"
            )
        expr = con.args[0]  # the constraint is expr ⪰ 0
        if len(expr.shape) != 2 or expr.shape[0] != expr.shape[1]:
            raise InputError(f"blocks[{b}] must be square; got shape {expr.shape}")
        if expr.shape[0] == 0:
            raise InputError(f"blocks[{b}] is empty (shape {expr.shape})")
        if expr.is_complex():
            raise InputError(f"blocks[{b}] is complex; robustlmi handles real symmetric LMIs "
                             "(write a Hermitian LMI as its real 2m × 2m equivalent)")
        for const in expr.constants():
            data = const.value.data if sp.issparse(const.value) else const.value
            if not np.isfinite(data).all():
                raise InputError(f"blocks[{b}] contains a constant with NaN or inf entries")
        if not expr.is_affine():
            raise NotAffineError(
                f"blocks[{b}] is not affine in the variables; an LMI block must be affine "
                "(products of variables, or nonlinear functions of them, are not allowed)"
            )
        with cp.utilities.scopes.dpp_scope():  # parameters count as affine, not as constants
            parameter_affine = expr.is_affine()
        if not (expr.is_dpp() and parameter_affine):
            raise NotAffineError(
                f"blocks[{b}] is not affine in its parameters (a product of parameters, or a "
                "nonlinear function of one, multiplies a variable). State each nonlinear "
                "function of the uncertainty as its own cvxpy Parameter with a Derived entry, "
                "e.g. uncertainty={d: Uniform(-1, 1), d2: Derived(lambda v: v**2, of=(d,))}"
            )
        return -expr

    @staticmethod
    def _check_variable(var: cp.Variable) -> None:
        extra = [k for k, v in var.attributes.items() if v and k not in ("symmetric",)]
        extra = [k for k in extra if not (k == "integer" and var.attributes[k] is False)]
        if extra:
            raise InputError(
                f"variable {var.name()!r} has attribute(s) {extra}; only plain or "
                "symmetric=True variables are supported (state P >> 0 as a block instead)"
            )

    # ---------------------------------------------------------------- compile
    def compile(self) -> AffineLMI:
        """Compile to NumPy affine data (see `robustlmi.affine`).

        The coefficients are read off CVXPY's parametrised canonicalisation of
        each block (`robustlmi.affine.canonical_coefficients`: one tensor per
        block, exact because every block is affine in x and in the parameters),
        then checked against CVXPY's evaluation at random points.  The result is
        cached until a fixed parameter's value changes.
        `compile_by_evaluation` gives the same data the slow way.
        """
        fixed = self._fixed_values()
        if self._compiled is not None and all(
            np.array_equal(a, b) for a, b in zip(fixed, self._compiled_fixed, strict=True)
        ):
            return self._compiled
        unc = self.uncertainty
        params = unc.parameters
        evaluations = unc.n_phi * (self.n + 1)
        q = unc.n_phi - 1
        check_size(f"compile: {len(self._exprs)} blocks, n = {self.n}, {q} uncertain "
                   f"scalar{'' if q == 1 else 's'}",
                   nbytes=16.0 * evaluations * sum(e.shape[0] ** 2 for e in self._exprs),
                   seconds=len(self._exprs) * (limits.COMPILE_SECONDS_PER_BLOCK + evaluations
                                               * limits.COMPILE_SECONDS_PER_EVALUATION))
        saved_params = {p: p.value for p in params}
        saved_vars = {v: v.value for v in self.variables}
        try:
            coeffs = [self._extract(b, expr, params) for b, expr in enumerate(self._exprs)]
        finally:
            for p, val in saved_params.items():
                p.value = val
            for v, val in saved_vars.items():
                v.value = val
        aff = AffineLMI(coeffs, self.slots, unc, self.names)
        self._verify(aff)  # cache only data that passed the check
        self._compiled, self._compiled_fixed = aff, fixed
        return aff

    def _set_theta(self, params, theta: np.ndarray) -> None:
        pos = 0
        for p in params:
            p.value = theta[pos : pos + p.size].reshape(p.shape) if p.shape else theta[pos]
            pos += p.size

    def _set_x(self, x: np.ndarray) -> None:
        for var, val in unpack_values(self.slots, x).items():
            var.value = val

    def _extract(self, b: int, expr: cp.Expression, params) -> np.ndarray:
        fixed = list(zip(self.fixed_parameters, self._fixed_values(), strict=True))
        return _symmetric_part(b, self.names[b],
                               canonical_coefficients(expr, self.slots, params, fixed))

    def compile_by_evaluation(self) -> list[np.ndarray]:
        """Every block's coefficients read off CVXPY's evaluation of the block at unit values
        of x and of the parameters (the reference of `compile`'s canonicalisation)."""
        params = self.uncertainty.parameters
        saved = {p: p.value for p in params} | {v: v.value for v in self.variables}
        try:
            return [self._extract_by_evaluation(b, e, params) for b, e in enumerate(self._exprs)]
        finally:
            for obj, val in saved.items():
                obj.value = val

    def _extract_by_evaluation(self, b: int, expr: cp.Expression, params) -> np.ndarray:
        n, q = self.n, sum(p.size for p in params)
        m = expr.shape[0]
        table = np.empty((q + 1, n + 1, m, m))
        eye_x, eye_t = np.eye(n), np.eye(q)
        for t in range(q + 1):
            self._set_theta(params, np.zeros(q) if t == 0 else eye_t[t - 1])
            for i in range(n + 1):
                self._set_x(np.zeros(n) if i == 0 else eye_x[i - 1])
                table[t, i] = expr.value
        # F = Σ_k φ_k (C_k0 + Σ_i x_i C_ki) with φ = (1, θ): undo the evaluation grid
        coeffs = table.copy()
        coeffs[:, 1:] -= table[:, :1]
        coeffs[1:] -= coeffs[:1]
        return _symmetric_part(b, self.names[b], coeffs)

    def _verify(self, aff: AffineLMI) -> None:
        """Check the data against CVXPY at random (x, θ) of both signs (catches non-affine Δ)."""
        rng = np.random.default_rng(0)
        params = self.uncertainty.parameters
        q = sum(p.size for p in params)
        saved = {p: p.value for p in params} | {v: v.value for v in self.variables}
        try:
            for sign in (1.0, -1.0, 0.5):
                self._verify_at(aff, params, sign * rng.uniform(0.2, 1.5, q),
                                rng.uniform(-1, 1, self.n))
        finally:
            for obj, val in saved.items():
                obj.value = val

    def _verify_at(self, aff: AffineLMI, params, theta: np.ndarray, x: np.ndarray) -> None:
        phi = np.concatenate([[1.0], theta])
        self._set_theta(params, theta)
        self._set_x(x)
        for b, expr in enumerate(self._exprs):
            direct = expr.value
            c = aff.coeffs[b]
            compiled = np.tensordot(phi, c[:, 0] + np.tensordot(x, c[:, 1:], (0, 1)), (0, 0))
            scale = max(1.0, float(np.max(np.abs(c))))
            if not np.allclose(direct, compiled, rtol=1e-8, atol=1e-8 * scale):
                raise NotAffineError(
                    f"blocks[{b}] ({self.names[b]}) is not affine in the uncertain "
                    "parameters. State each nonlinear function of the uncertainty as its "
                    "own Parameter with a Derived entry in uncertainty"
                )

    # ---------------------------------------------------------- deterministic
    def solve_nominal(self, objective=None, **options) -> SDPResult:
        """Solve at the nominal Δ with Clarabel (options: see `solve_at`)."""
        _check_sdp_options("solve_nominal", options)
        deltas = self.uncertainty.nominal().reshape(1, -1)
        return self.solve_at(deltas, objective, method="nominal", **options)

    def solve_vertices(self, objective=None, **options) -> SDPResult:
        """Impose every block at all 2^p vertices of the box (exact for Δ-affine LMIs).

        Derived parameters with bounds are treated as independent within them (the
        vertices of the (Δ, φ) box: an over-bound); without bounds they are evaluated at
        the vertices only. ``result.coverage`` says which.
        """
        p = self.uncertainty.p
        self.check_sdp_size(f"solve_vertices: 2^{p} vertices", power(2, p))
        rows, coverage = deterministic_rows(self.uncertainty, self.uncertainty.vertices())
        _check_sdp_options("solve_vertices", options)
        result = self.solve_at(None, objective, method="vertices", phis=rows, **options)
        result.coverage = coverage
        return result

    def solve_grid(self, k: int, objective=None, **options) -> SDPResult:
        """Impose every block on a grid of ``k`` points per uncertain entry (k^p points).

        Bounded derived parameters get k points between their bounds too; see
        `solve_vertices` and ``result.coverage``.
        """
        k, p = positive_int("k", k), self.uncertainty.p
        self.check_sdp_size(f"solve_grid(k={k}): {k}^{p} points", power(k, p))
        rows, coverage = deterministic_rows(self.uncertainty, self.uncertainty.grid(k), levels=k)
        _check_sdp_options("solve_grid", options)
        result = self.solve_at(None, objective, method="grid", phis=rows, **options)
        result.coverage = coverage
        return result

    def solve_matrix_cube(self, objective=None, **options) -> SDPResult:
        """Ben-Tal & Nemirovski's matrix-cube relaxation over the uncertainty box.

        Per block, with the box rescaled to centre ± half-width (`robustlmi.cube`):
        ``X_k ⪰ ±F̃_k(x)`` for every uncertain scalar k that enters the block, and
        ``F̃_0(x) + Σ_k X_k ≼ −margin·I``.  Polynomial size (1 + 2q blocks per block with q
        terms) and an inner approximation: every accepted x satisfies the robust LMI at every
        Δ of the box (for the distributions' supports).  Derived parameters are treated as
        independent within their bounds, as `solve_vertices` does; ``result.coverage``
        says so.

        Parameters
        ----------
        objective
            As in `solve_at`.
        **options
            ``margin``, ``radius``, ``solver_options`` of `solve_at` (any other name is
            refused with `InputError` before any work).

        Returns
        -------
        SDPResult
            ``method="matrix_cube"``; ``tightness`` = ϑ(μ) and ``rank`` = μ, the generic rank
            of the F̃_k(x) over the blocks with two or more terms (a block with one term is
            relaxed exactly): a point the relaxation rejects fails the robust LMI on the box
            scaled by ϑ(μ) about its centre (ϑ(1) = 1: exact for rank-one terms).

        Raises
        ------
        InputError
            For a bad argument, or a derived parameter without bounds.
        TooLargeError
            If the relaxation would exceed `robustlmi.limits`.
        """
        t0 = time.perf_counter()
        _check_sdp_options("solve_matrix_cube", options)
        margin = nonnegative_float("margin", options.get("margin", DEFAULT_MARGIN))
        radius = options.get("radius")
        solver_options = options.get("solver_options")
        if radius is not None:
            radius = positive_float("radius", radius)
        solver_options = _solver_options(solver_options)
        objective = self._objective(objective)
        aff = self.compile()
        centre, half, coverage = cube.intervals(aff)
        terms = cube.rescaled_terms(aff, centre, half)
        n_blocks = cube.check_cube_size(aff, terms)
        xexpr = self._pack_expression()
        constraints = []
        for block_terms, m in zip(terms, aff.sizes, strict=True):
            total = self._block(block_terms[0], m, xexpr)
            for _, term in block_terms[1:]:
                X = cp.Variable((m, m), symmetric=True)
                Fk = self._block(term, m, xexpr)
                constraints += [Fk - X << 0, -Fk - X << 0]
                total = total + X
            constraints.append(total << -margin * np.eye(m))
        mu = cube.generic_rank(aff, terms)
        result = SDPResult(method="matrix_cube", status="", success=False, message="",
                           value=None, n_scenarios=0, n_blocks=n_blocks, coverage=coverage,
                           tightness=cube.theta(mu), rank=mu)
        result = self._run_sdp(objective, constraints, xexpr, radius, solver_options, result, t0)
        if result.success:
            result.message += f"; rank μ = {mu}, tightness ϑ(μ) = {result.tightness:.4g}"
        return result

    def solve_scenario(self, n_samples: int, objective=None, rng=None, *,
                       strategy: str = "auto", beta: float | None = None, initial: int = 5,
                       add: int = 10, max_rounds: int | None = None,
                       prune: bool = True, **options) -> SDPResult:
        """Impose every block at ``n_samples`` random Δ (the scenario program).

        See `robustlmi.scenario_sample_size` for the N that gives a Campi-Garatti
        guarantee, and `robustlmi.scenario` for the strategies and the risk bound.

        Parameters
        ----------
        n_samples : int
            N, the number of samples of Δ.
        objective : cvxpy objective or None
            As in `solve_at`; needed for ``support`` and ``risk_bound``.
        rng : numpy.random.Generator, int or None
            Source of the samples (both strategies draw the same N samples).
        strategy : {"auto", "full", "generation"}
            ``"full"``: one SDP with every sample.  ``"generation"``: constraint generation
            (start with every block of the first ``initial`` samples, add the violated
            blocks of the ``add`` most violated of the N samples per round, re-solve, until
            all N hold): the same optimal value, proven by the final check over all N.
            ``"auto"``: ``"full"`` while N × blocks ≤ `robustlmi.scenario.AUTO_FULL_BLOCKS`,
            else ``"generation"``.
        beta : float, optional
            Confidence parameter of ``risk_bound`` (default
            `robustlmi.scenario.DEFAULT_BETA` = 1e-6).
        initial, add, max_rounds : int
            Constraint generation's first working set (every block of the first ``initial``
            samples), the most violated samples whose violated blocks are added per round,
            and cap on the rounds (None: until all N hold).
        prune : bool
            Re-solve on the samples active at the solution (one more, small SDP) and keep
            that smaller support sub-sample if its solution holds at all N and has the same
            value (default True: without it, ``"full"``'s working set is all N and its risk
            bound 1).
        **options
            ``margin``, ``radius``, ``solver_options`` of `solve_at`.

        Returns
        -------
        SDPResult
            ``strategy``, ``rounds``; with an objective and a solution, ``support`` (the size
            of the final support sub-sample) and ``risk_bound`` = ε(support) at confidence
            1 − ``beta`` (Garatti & Campi 2022, `robustlmi.scenario.risk_bound`).

        Raises
        ------
        TooLargeError
            Before any work: for ``"full"`` if the SDP with all N samples would not fit; for
            ``"generation"`` if the N samples or the first round would not (a later round
            that outgrows the limits raises it then).
        """
        n_samples = positive_int("n_samples", n_samples)
        _check_sdp_options("solve_scenario", options)
        scen.choose_strategy(strategy, 1, 1)  # a bad name is refused before the compile
        beta = scen.DEFAULT_BETA if beta is None else open_unit_interval("beta", beta)
        initial, add = positive_int("initial", initial), positive_int("add", add)
        if max_rounds is not None:
            max_rounds = positive_int("max_rounds", max_rounds)
        aff = self.compile()
        chosen = scen.choose_strategy(strategy, n_samples, len(aff.sizes))
        prune = as_bool("prune", prune)
        margin = nonnegative_float("margin", options.get("margin", DEFAULT_MARGIN))
        if chosen == "full":
            self.check_sdp_size(f"solve_scenario({n_samples:,}, strategy='full')", n_samples)
        else:
            self.uncertainty.check_sample_size(  # each round tests x on all N samples
                f"solve_scenario({n_samples:,}, strategy='generation')", n_samples,
                seconds=n_samples * len(aff.sizes) * limits.SAMPLE_SECONDS_PER_BLOCK)
            self.check_sdp_size(f"solve_scenario(strategy='generation'): first round of "
                                f"{min(initial, n_samples)}", min(initial, n_samples))
        gen, seed = as_generator(rng)
        deltas = self.uncertainty.sample(n_samples, gen)

        def solve(rows: np.ndarray, blocks: np.ndarray | None = None) -> SDPResult:
            return self.solve_at(deltas[rows], objective, method="scenario", blocks=blocks,
                                 **options)

        if chosen == "full":
            result, working = solve(np.arange(n_samples)), np.arange(n_samples)
            result.strategy, result.rounds = "full", 1
        else:
            result, working = scen.generate(solve, aff, deltas, margin, initial=initial,
                                            add=add, max_rounds=max_rounds)
        if result.success and prune:
            result, working = scen.prune(solve, aff, deltas, margin, result, working)
        result.n_scenarios, result.seed, result.beta = n_samples, seed, beta
        if result.success and objective is not None:
            result.support = int(working.size)
            result.risk_bound = scen.risk_bound(result.support, n_samples, beta)
            result.message += (f"; support {result.support} of {n_samples}, risk bound "
                               f"{result.risk_bound:.4g} at confidence 1 - {beta:g} "
                               "(Garatti & Campi 2022)")
        return result

    def check_sdp_size(self, what: str, n_points: float) -> None:
        """Refuse an SDP imposing every block at ``n_points`` Δ that would not fit.

        The memory and time are predicted from the compiled blocks' nonzero
        coefficients with the cost models of `robustlmi.limits`.

        Raises
        ------
        TooLargeError
            With the predicted size, before any work on the SDP.
        """
        aff = self.compile()
        nnz, nbytes, seconds = limits.sdp_cost(aff, n_points, n_points * len(aff.sizes))
        count = f"{n_points:,.0f}" if n_points < 1e15 else f"{n_points:.3g}"
        check_size(
            f"{what}: {len(aff.sizes)} LMI blocks (n = {self.n}) at each of {count} Δ, "
            f"{nnz:.3g} coefficient nonzeros", nbytes=nbytes, seconds=seconds)

    def solve_at(
        self,
        deltas,
        objective=None,
        *,
        method: str = "custom",
        margin: float = DEFAULT_MARGIN,
        radius: float | None = None,
        solver_options: Mapping | None = None,
        phis: np.ndarray | None = None,
        blocks: np.ndarray | None = None,
    ) -> SDPResult:
        """Solve one SDP imposing every block at each Δ in ``deltas``.

        Parameters
        ----------
        deltas : array_like, shape (S, p) or None
            The Δ values (S ≥ 1; None when ``phis`` is given).
        objective : cvxpy.Minimize, cvxpy.Maximize, scalar Expression or None
            What to optimise (an Expression is minimised); None = feasibility.
            It must follow CVXPY's DCP rules and use only the blocks' variables.
        method : str
            Label of the result.
        margin : float
            Strictness margin: ``F ≼ -margin·I``.
        radius : float or None
            Feasibility radius: ``‖x‖₂ ≤ radius``.
        solver_options : mapping, optional
            Clarabel settings (e.g. ``tol_gap_rel``, ``tol_feas``, ``max_iter``;
            the names in `CLARABEL_SETTINGS`).
        phis : ndarray, shape (S, n_phi), optional
            The rows φ = (1, Δ, derived values) to impose directly (the vertex and grid
            methods pass them with derived parameters treated as independent).
        blocks : ndarray of bool, shape (S, n_blocks), optional
            Impose block b at the s-th Δ only where ``blocks[s, b]`` (constraint generation
            adds only the violated blocks of a sample); Δ-free blocks are imposed once
            whatever it says. Default: every block at every Δ.

        Raises
        ------
        InputError
            For a bad argument.
        TooLargeError
            If the SDP would exceed `robustlmi.limits`.
        """
        t0 = time.perf_counter()
        if phis is None:
            phis = self.uncertainty.phi(self.uncertainty.check_deltas(deltas, nonempty=True))
        else:
            phis = as_real_array("phis", phis)
            if phis.ndim != 2 or phis.shape[1] != self.uncertainty.n_phi or not len(phis):
                raise InputError(f"phis must have shape (S, {self.uncertainty.n_phi}) with S ≥ 1; "
                                 f"got {phis.shape}")
        if not isinstance(method, str):
            raise InputError(f"method must be a string label; got {describe(method)}")
        margin = nonnegative_float("margin", margin)
        if radius is not None:
            radius = positive_float("radius", radius)
        solver_options = _solver_options(solver_options)
        objective = self._objective(objective)
        self.check_sdp_size(f"{method} SDP", phis.shape[0])
        aff = self.compile()
        keep = _block_mask(blocks, phis.shape[0], len(aff.sizes))
        xexpr = self._pack_expression()
        constraints = []
        varies = [bool(np.any(c[1:])) for c in aff._flat]
        for c, m, v in zip(aff._flat, aff.sizes, varies, strict=True):
            if not v:  # a Δ-free block is the same at every Δ: imposed once
                constraints.append(self._block(c[0], m, xexpr) << -margin * np.eye(m))
        for phi, row in zip(phis, keep, strict=True):
            for c, m, v, k in zip(aff._flat, aff.sizes, varies, row, strict=True):
                if v and k:
                    H = np.tensordot(phi, c, axes=([0], [0]))  # (n + 1, m*m)
                    constraints.append(self._block(H, m, xexpr) << -margin * np.eye(m))
        result = SDPResult(method=method, status="", success=False, message="", value=None,
                           n_scenarios=len(phis), n_blocks=len(constraints))
        return self._run_sdp(objective, constraints, xexpr, radius, solver_options, result, t0)

    def _block(self, H: np.ndarray, m: int, xexpr) -> cp.Expression:
        """The symmetric m × m expression H[0] + Σ_i x_i H[i] (H of shape (n + 1, m·m))."""
        flat = H[0] + (H[1:].T @ xexpr if self.n else 0)
        F = cp.reshape(flat, (m, m), order="C")
        return 0.5 * (F + F.T)

    def _run_sdp(self, objective, constraints: list, xexpr, radius: float | None,
                 solver_options: dict, result: SDPResult, t0: float) -> SDPResult:
        """Solve ``objective`` under ``constraints`` (and ‖x‖ ≤ radius) with Clarabel.

        Fills ``result``'s status, success, message, value, variables (the problem's own
        variables only), x, times and iterations; never ignores a solver status.
        """
        method = result.method
        if radius is not None and self.n:
            constraints = [*constraints, cp.norm(xexpr, 2) <= radius]
        prob = cp.Problem(objective, constraints)
        t1 = time.perf_counter()
        result.compile_time = t1 - t0
        try:
            with warnings.catch_warnings():
                # CVXPY's generic "Solution may be inaccurate" is replaced by the status
                # (and one InaccurateSolutionWarning below, which says what it means).
                warnings.filterwarnings("ignore", "Solution may be inaccurate", UserWarning)
                prob.solve(solver=cp.CLARABEL, **solver_options)
        except cp.error.SolverError as exc:
            result.status = st.SOLVER_ERROR
            result.solve_time = time.perf_counter() - t1
            result.message = (
                f"Clarabel failed ({exc}). Try: a feasibility radius (radius=1e4), a smaller "
                "margin, rescaling the data so entries are O(1), or looser solver_options "
                "(tol_gap_rel, tol_feas)."
            )
            return result
        result.solve_time = time.perf_counter() - t1
        result.status = str(prob.status)
        stats = prob.solver_stats
        result.iterations = getattr(stats, "num_iters", None) if stats else None
        result.success = st.is_success(result.status)
        if result.success:
            result.value = float(prob.value)
            result.variables = {v: np.array(v.value) for v in self.variables}
            result.x = pack_values(self.slots, result.variables) if self.n else np.zeros(0)
            result.message = f"{method}: {result.status}, {result.n_blocks} LMI blocks"
            if result.status == st.OPTIMAL_INACCURATE:
                warnings.warn(
                    f"{method} SDP solved only to reduced accuracy (optimal_inaccurate); "
                    "check the certificate by eigenvalues before trusting it",
                    InaccurateSolutionWarning,
                    stacklevel=3,
                )
        else:
            result.message = f"{method}: {result.status}; no solution returned"
        return result

    def _objective(self, objective):
        if objective is None:
            return cp.Minimize(0)
        if isinstance(objective, cp.Minimize | cp.Maximize):
            obj = objective
        elif isinstance(objective, cp.Expression) and objective.is_scalar():
            obj = cp.Minimize(objective)
        else:
            raise InputError(
                "objective must be cvxpy.Minimize, cvxpy.Maximize or a scalar Expression; got "
                + (f"an expression of shape {objective.shape}"
                   if isinstance(objective, cp.Expression) else type(objective).__name__)
            )
        uncertain = set(self.uncertainty.parameters)
        if any(p in uncertain for p in obj.parameters()):
            raise InputError("objective must not depend on uncertain parameters")
        if not obj.is_dcp():
            raise InputError("objective must follow CVXPY's DCP rules (minimise a convex or "
                             "maximise a concave expression)")
        known = set(self.variables)
        extra = [v.name() for v in obj.variables() if v not in known]
        if extra:
            raise InputError(f"objective uses variable(s) {extra} that no block contains")
        return obj

    def _pack_expression(self) -> cp.Expression | None:
        """x as a CVXPY expression of the original variables (svec for symmetric ones)."""
        if not self.slots:
            return None
        parts = []
        for slot in self.slots:
            var = slot.variable
            if slot.symmetric:
                m = var.shape[0]
                rows, cols = np.triu_indices(m)
                # column-major position of (i, j) in vec(var)
                select = sp.csr_matrix(
                    (np.ones(rows.size), (np.arange(rows.size), cols * m + rows)),
                    shape=(rows.size, m * m),
                )
                parts.append(select @ cp.vec(var, order="F"))
            else:
                parts.append(cp.vec(var, order="C"))
        return cp.hstack(parts) if len(parts) > 1 else parts[0]


SDP_OPTIONS: tuple[str, ...] = ("margin", "radius", "solver_options")
"""The options the solve_* methods pass on to `RobustLMI.solve_at`."""


def _check_sdp_options(method: str, options: Mapping) -> None:
    """Refuse an option name that `RobustLMI.solve_at` does not take (before any work)."""
    unknown = sorted(set(options) - set(SDP_OPTIONS))
    if unknown:
        raise InputError(f"{method}: unknown option(s) {unknown}; the options are "
                         f"{list(SDP_OPTIONS)} (Clarabel settings go in solver_options)")


def _block_mask(blocks, n_points: int, n_blocks: int) -> np.ndarray:
    """`RobustLMI.solve_at`'s ``blocks`` as an (S, n_blocks) bool array (all True if None)."""
    if blocks is None:
        return np.ones((n_points, n_blocks), dtype=bool)
    arr = np.asarray(blocks)
    if arr.dtype != bool or arr.shape != (n_points, n_blocks):
        raise InputError(f"blocks must be a bool array of shape ({n_points}, {n_blocks}) "
                         f"(Δ points, blocks); got {describe(blocks)}")
    return arr


def _solver_options(options) -> dict:
    """Check ``solver_options`` against Clarabel's settings."""
    options = as_mapping("solver_options", options, "{Clarabel setting: value}")
    for key in options:
        if not isinstance(key, str) or key not in CLARABEL_SETTINGS:
            close = difflib.get_close_matches(str(key), CLARABEL_SETTINGS, n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise InputError(f"solver_options: {key!r} is not a Clarabel setting{hint}")
    return options


def _symmetric_part(b: int, name: str, coeffs: np.ndarray) -> np.ndarray:
    """The coefficients' symmetric part, or InputError if block b is not symmetric."""
    scale = max(1.0, float(np.max(np.abs(coeffs))))
    if not np.allclose(coeffs, np.swapaxes(coeffs, -1, -2), rtol=0, atol=1e-9 * scale):
        raise InputError(
            f"blocks[{b}] ({name}) is not symmetric; write the full symmetric "
            "expression, e.g. A.T @ P + P @ A rather than A.T @ P"
        )
    return 0.5 * (coeffs + np.swapaxes(coeffs, -1, -2))


def as_affine(problem) -> AffineLMI:
    """Return the `AffineLMI` of a RobustLMI (compiling it) or the AffineLMI itself."""
    if isinstance(problem, AffineLMI):
        return problem
    if isinstance(problem, RobustLMI):
        return problem.compile()
    raise InputError(f"problem must be a RobustLMI or AffineLMI; got {type(problem).__name__}")


