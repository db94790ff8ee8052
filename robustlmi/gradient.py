"""The stochastic subgradient method of Calafiore & Polyak with Oishi's stopping rule.

Calafiore & Polyak (IEEE Trans. Automat. Control 46(11), 2001) find a point of a robust LMI
with one sample at a time: at a sample Δ(k) that x(k) violates, step along a subgradient of a
convex measure of the violation, with Polyak's step lengthened by the radius r of a ball assumed
to lie in the solution set.  Here the measure is λ̄[F(x, Δ)] itself, the quantity Algorithm 1
evaluates, with the subgradient (9), and the update is projection-free:

    x(k+1) = x(k) − (λ(k) + r‖g‖)/‖g‖² · g      if λ(k) = λ̄[F(x(k), Δ(k))] ≥ 0,

and x(k+1) = x(k) otherwise.  The run stops

* in case 1 ("feasible") with Oishi's rule: κ(l) consecutive feasible samples since the l-th
  update (eq. 10).  The guarantee is the ellipsoid's: the output x satisfies
  Prob{Δ : F(x, Δ) ≺ 0} > ε except with probability at most δ, because each candidate x(l) is
  fixed before the samples that test it are drawn (ε^κ(l) ≤ 6δ/(π²(l + 1)²), summed over l);
* in case 2 ("no_solution") after l̄ = ⌊R²/r²⌋ + 1 updates, which proves that the robust
  solution set contains no ball of radius r whose centre lies within R of x(0).  Proof: let
  B(x*, r) ⊆ S with ‖x(0) − x*‖ ≤ R.  At an update, z = x* + r·g/‖g‖ ∈ S, so by convexity
  0 > λ̄[F(z, Δ(k))] ≥ λ(k) + gᵀ(z − x(k)), i.e. gᵀ(x(k) − x*) > λ(k) + r‖g‖.  With the step
  t = (λ(k) + r‖g‖)/‖g‖², ‖x(k+1) − x*‖² = ‖x(k) − x*‖² − 2t·gᵀ(x(k) − x*) + t²‖g‖²
  < ‖x(k) − x*‖² − (λ(k) + r‖g‖)²/‖g‖² ≤ ‖x(k) − x*‖² − r².  So at most R²/r² updates
  can happen (Polyak's finite convergence argument);
* also when a violated sample has a zero subgradient ("no_solution": x(k) minimises the convex
  λ̄[F(·, Δ(k))] with a value ≥ 0, so no x satisfies F(x, Δ(k)) ≺ 0), at ``max_iter``, or on a
  numerical breakdown ("numerical_error").

With ``margin=τ`` the method runs on F(x, Δ) + τI ≺ 0 (`robustlmi.AffineLMI.with_margin`),
so that its answer satisfies Prob{Δ : F(x, Δ) ≺ −τI} > ε; τ = 0 is the default.

Each iteration costs the ellipsoid's λ̄ evaluation and one O(n) step (no n × n matrix), through
the same compiled kernel (`robustlmi.kernels.run_gradient_batch`).

The inner radius r is what makes the method converge: with a valid r (a ball of radius r
inside {x : F(x, Δ) ≺ −τI for every Δ}) it stops after at most R²/r² updates.
`inner_radius` estimates a valid r from the problem: at a point x_c with slack
s = −max_Δ λ̄[F(x_c, Δ)] (e.g. an SDP solution that imposed a larger margin, or a max-margin
solve), every x with ‖x − x_c‖ ≤ (s − τ)/L is robustly feasible, where L bounds the
Lipschitz constant of λ̄[F(·, Δ)] in x over the box (Weyl: |λ̄(A + E) − λ̄(A)| ≤ ‖E‖₂ ≤
‖E‖_F).  The method's public name is `stochastic_subgradient`; `gradient` is the
same function under its former name.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field

import numpy as np

from . import kernels as K
from . import randomized_loop as loop
from . import status as st
from .checks import (
    as_generator,
    check_size,
    nonnegative_float,
    open_unit_interval,
    positive_float,
    positive_int,
)
from .cube import intervals
from .ellipsoid import kappa
from .errors import InputError
from .problem import as_affine
from .uncertainty import deterministic_rows


@dataclass
class GradientResult:
    """Outcome of `stochastic_subgradient`.

    Attributes
    ----------
    x : ndarray, shape (n,)
        The final point (the probabilistic solution when ``status == "feasible"``).
    status : str
        ``"feasible"``, ``"no_solution"``, ``"max_iter"``, ``"numerical_error"`` or
        ``"stopped"``.
    success : bool
        `robustlmi.status.is_success` of ``status``.
    message : str
        Account of the stop.
    iterations, updates : int
        Samples drawn and steps taken.
    max_updates : int
        l̄ = ⌊R²/r²⌋ + 1 (case 2).
    kappa : int
        κ(l) at the stop.
    eps, delta : float
        The guarantee's parameters.
    radius, inner_radius : float
        R and r.
    path_length : float
        Σ of the step lengths ‖x(k+1) − x(k)‖.
    seed : int, dict or None
        Seed of the Δ stream.
    early_update : bool
        Whether the step used the first violated block (Remark 1) instead of the maximum.
    elapsed : float
        Wall time in seconds.
    eigenpairs : int
        Exact top eigenpairs computed.
    history_lambda, history_update, history_block : ndarray, shape (iterations,)
        λ(k), whether iteration k stepped, and the block of λ(k) (with a margin, λ(k) is
        the shifted λ̄[F + τI]).
    margin : float or list of float
        The margin τ of F(x, Δ) ≺ −τI (one number, or one per block); 0 by default.
    """

    x: np.ndarray
    status: str
    success: bool
    message: str
    iterations: int
    updates: int
    max_updates: int
    kappa: int
    eps: float
    delta: float
    radius: float
    inner_radius: float
    path_length: float
    seed: int | dict | None
    early_update: bool
    elapsed: float
    eigenpairs: int
    history_lambda: np.ndarray = field(repr=False)
    history_update: np.ndarray = field(repr=False)
    history_block: np.ndarray = field(repr=False)
    margin: float | list[float] = 0.0

    def summary(self) -> dict:
        """The scalar fields as a JSON-friendly dict."""
        return {k: v for k, v in asdict(self).items()
                if k not in ("x", "history_lambda", "history_update", "history_block")}


def max_steps(radius: float, inner_radius: float) -> int:
    """l̄ = ⌊R²/r²⌋ + 1: more updates than R²/r² prove case 2 (module docstring)."""
    radius = positive_float("radius", radius)
    inner_radius = positive_float("inner_radius", inner_radius)
    if inner_radius > radius:
        raise InputError(f"inner_radius must be at most radius = {radius:g} (a ball inside the "
                         f"search region); got {inner_radius:g}")
    ratio = (radius / inner_radius) ** 2
    if not math.isfinite(ratio) or ratio > 2**62:
        raise InputError(f"radius / inner_radius = {radius / inner_radius:.3g} is too large: "
                         "at most 2^31 (l̄ = (R/r)² must be an int64)")
    return math.floor(ratio) + 1


def stochastic_subgradient(
    problem,
    x0,
    radius: float,
    inner_radius: float,
    *,
    eps: float,
    delta: float,
    rng=None,
    max_iter: int | None = None,
    early_update: bool = False,
    margin=0.0,
    progress: bool = False,
    callback: Callable[[dict], bool | None] | None = None,
) -> GradientResult:
    """Find a probabilistic solution of a robust LMI by stochastic subgradient steps.

    Parameters
    ----------
    problem : RobustLMI or AffineLMI
        The robust LMI F(x, Δ) ≺ 0; Δ is sampled from its distributions.
    x0 : array_like, shape (n,), or mapping {Variable: value}
        Starting point (e.g. the nominal solution).
    radius : float
        R: the search region is the ball of radius R around x0 (case 2's statement).
    inner_radius : float
        r: the radius of a ball assumed to lie in the robust solution set; it lengthens
        every step by r (Calafiore & Polyak's step).  Larger r: longer steps and an earlier
        case 2 (l̄ = ⌊R²/r²⌋ + 1); too large an r for the problem makes the steps overshoot.
    eps, delta : float
        Required probability of feasibility ε and confidence δ, both in (0, 1).
    rng : numpy.random.Generator, int or None
        Source of the Δ samples.
    max_iter : int, optional
        Cap on the iterations (samples).  A cap below l̄ = ⌊R²/r²⌋ + 1 can stop the run
        before either of its rules holds (status ``"max_iter"``); the message then compares
        the two.
    early_update : bool
        Step on the first violated block (Remark 1's variant).
    margin : float or array_like, shape (n_blocks,)
        τ ≥ 0: find x with F(x, Δ) ≺ −τI instead of ≺ 0 (one τ, or one per block); the
        answer then satisfies Prob{Δ : F(x, Δ) ≺ −τI} > ε.  Default 0.
    progress : bool
        Two tqdm bars: the feasible run against κ(l), the updates against l̄.
    callback : callable, optional
        Called after every iteration with a dict (k, l, lam, updated, kappa, run, x);
        return True to stop (status ``"stopped"``).

    Returns
    -------
    GradientResult
    """
    aff = as_affine(problem)
    tau = aff.margins(margin)
    aff = aff.with_margin(tau)
    n = aff.n
    if n < 1:
        raise InputError("the subgradient method needs n >= 1 decision variables; got 0")
    x = (aff.pack(x0) if isinstance(x0, Mapping) else aff.check_x(x0, "x0")).copy()
    l_bar = max_steps(radius, inner_radius)
    eps = open_unit_interval("eps", eps)
    delta = open_unit_interval("delta", delta)
    if max_iter is not None:
        max_iter = positive_int("max_iter", max_iter)
    if callback is not None and not callable(callback):
        raise InputError(f"callback must be callable; got {type(callback).__name__}")
    gen, seed = as_generator(rng)
    state = loop.RunState(aff, x, None, kappa(0, eps, delta))

    def step(phis: np.ndarray, single: bool) -> int:
        hist = state.hist
        return K.run_gradient_batch(
            phis, state.data, state.fill, state.xt, state.H, state.vbuf, state.ints,
            state.floats, hist[0], hist[1], hist[2], float(inner_radius), eps, delta, l_bar,
            0 if max_iter is None else max_iter, early_update, single, state.ws, state.work)

    bar = loop.Progress(progress, l_bar, int(state.ints[K.KAPPA]), max_iter, "gradient")
    code, status, message = loop.drive(aff, state, gen, step, l_bar=l_bar, max_iter=max_iter,
                                       progress=bar, callback=callback, point_name="point")
    if not status:
        status = loop.STATUS[code]
        message = _stop_message(aff, code, state, eps, delta, l_bar, max_iter, radius,
                                inner_radius)
    message += loop.margin_note(tau)
    if status == st.MAX_ITER:
        message += (f"; the cap max_iter = {max_iter:,} is below the convergence bound "
                    f"l̄ = ⌊(R/r)²⌋ + 1 = {l_bar:,} updates (R = {radius:g}, r = "
                    f"{inner_radius:g}): a larger cap, a larger valid r (inner_radius()) or "
                    "a smaller R is needed")
    lam, upd, blk, _ = state.histories()
    return GradientResult(
        x=state.x.copy(), status=status, success=st.is_success(status), message=message,
        iterations=state.k, updates=state.l, max_updates=l_bar,
        kappa=int(state.ints[K.KAPPA]), eps=eps, delta=delta, radius=float(radius),
        inner_radius=float(inner_radius), path_length=float(state.floats[0]), seed=seed,
        early_update=early_update, elapsed=state.elapsed,
        eigenpairs=int(state.ints[K.EIGENPAIRS]), history_lambda=lam, history_update=upd,
        history_block=blk, margin=loop.margin_record(tau))


def _stop_message(aff, code, state, eps, delta, l_bar, max_iter, radius, inner_radius) -> str:
    common = loop.common_message(aff, code, state, eps, delta, max_iter, "point")
    if common is not None:
        return common
    k = state.k
    where = f"iteration {k} ({aff.names[int(state.hist[2][k - 1])]})" if k else "the start"
    if code == K.NO_SOLUTION:
        return (f"case 2: {l_bar} updates (more than R²/r² = ({radius:g}/{inner_radius:g})²): "
                f"the robust solution set holds no ball of radius {inner_radius:g} centred "
                f"within {radius:g} of x0")
    if code == K.EMPTY:
        return (f"the subgradient vanishes at a violated sample ({where}): no x satisfies "
                "F(x, Δ(k)) ≺ 0, so the robust LMI has no solution")
    raise AssertionError(f"unknown kernel code {code}")


gradient = stochastic_subgradient
"""The former name of `stochastic_subgradient` (the same function)."""


@dataclass(frozen=True)
class InnerRadius:
    """A ball B(centre, radius) inside the robust solution set (see `inner_radius`).

    Attributes
    ----------
    radius : float
        r = (slack − margin)/lipschitz (0 when the slack does not exceed the margin).
    slack : float
        s = −max λ̄[F(centre, Δ)] over the box.
    lipschitz : float
        L ≥ sup over the box and x of the Lipschitz constant of λ̄[F(·, Δ)] (packed x).
    margin : float
        τ: the ball lies in {x : F(x, Δ) ≼ −τI for every Δ of the box}.
    """

    radius: float
    slack: float
    lipschitz: float
    margin: float

    def iteration_bound(self, R: float) -> float:
        """(R/r)²: the most updates `stochastic_subgradient` makes from within R."""
        return math.inf if self.radius <= 0 else (positive_float("R", R) / self.radius) ** 2


def lipschitz_bound(problem) -> float:
    """L: a bound on the Lipschitz constant in x of λ̄[F(x, Δ)] over the uncertainty box.

    λ̄ of block b moves by at most ‖Σ_i h_i F_bi(φ)‖_F = ‖M_b(φ) h‖ ≤ σ̄(M_b(φ))‖h‖, where
    M_b(φ) = Σ_k φ_k M_bk (columns vec F_bki) is affine in φ; with φ_k = c_k + h_k δ_k on
    the box (derived parameters within their bounds), σ̄(M_b(φ)) ≤ σ̄(Σ_k φc_k M_bk) +
    Σ_k h_k σ̄(M_bk).  L is the largest bound over the blocks.
    """
    aff = as_affine(problem)
    centre, half, _ = intervals(aff)
    phi_c = np.concatenate(([1.0], centre))
    weights = np.concatenate(([0.0], half))
    bound = 0.0
    for c in aff.coeffs:
        M = c[:, 1:].reshape(c.shape[0], c.shape[1] - 1, -1)  # (n_phi, n, m²)
        value = np.linalg.norm(np.tensordot(phi_c, M, axes=([0], [0])), 2)
        value += sum(w * np.linalg.norm(M[k], 2) for k, w in enumerate(weights) if w)
        bound = max(bound, float(value))
    return bound


def worst_over_box(problem, x) -> float:
    """max λ̄[F(x, φ)] over the vertices of the (Δ, derived) box: the worst case over the
    box, λ̄ being convex in φ (derived parameters treated as independent within bounds)."""
    aff = as_affine(problem)
    x = aff.check_x(x)
    unc = aff.uncertainty
    rows, coverage = deterministic_rows(unc, unc.vertices())
    if unc.derived and coverage != "over-bound":
        raise InputError("worst_over_box: every derived parameter needs bounds")
    check_size(f"worst_over_box: {len(rows):,} vertices", nbytes=8.0 * len(rows) * max(
        m * m for m in aff.sizes))
    worst = -math.inf
    for c in aff.coeffs:
        H = c[:, 0] + np.tensordot(x, c[:, 1:], axes=([0], [1]))  # (n_phi, m, m)
        mats = np.tensordot(rows, H, axes=([1], [0]))
        worst = max(worst, float(np.linalg.eigvalsh(mats)[:, -1].max()))
    return worst


def inner_radius(problem, centre, *, margin: float = 0.0, slack: float | None = None
                 ) -> InnerRadius:
    """Estimate a valid inner radius r for `stochastic_subgradient` from a point.

    Parameters
    ----------
    problem : RobustLMI or AffineLMI
        The robust LMI.
    centre : array_like, shape (n,), or mapping {Variable: value}
        A robustly feasible point, e.g. a vertex, matrix-cube or max-margin SDP solution.
    margin : float
        τ of the subgradient run (the ball lies in {F ≼ −τI on the box}).
    slack : float, optional
        s = −max λ̄[F(centre, Δ)] over the box, if known (e.g. the margin the SDP imposed,
        which the matrix cube certifies on the whole box); computed over the box's vertices
        by `worst_over_box` otherwise (2^p of them).

    Returns
    -------
    InnerRadius
        r = (s − τ)/L with L from `lipschitz_bound`; r = 0 when s ≤ τ.
    """
    aff = as_affine(problem)
    x = aff.pack(centre) if isinstance(centre, Mapping) else aff.check_x(centre, "centre")
    margin = nonnegative_float("margin", margin)
    s = -worst_over_box(aff, x) if slack is None else float(slack)
    L = lipschitz_bound(aff)
    r = (s - margin) / L if L > 0 and s > margin else 0.0
    return InnerRadius(radius=r, slack=s, lipschitz=L, margin=margin)
