"""Ben-Tal & Nemirovski's matrix-cube relaxation of a robust LMI over a box.

A block of a compiled robust LMI (`robustlmi.affine`) is

    F(x, φ) = F_0(x) + Σ_k φ_k F_k(x),      φ_k ∈ [lo_k, hi_k]  (k = 1 … q),

with F_k(x) = F_k0 + Σ_i x_i F_ki affine in x.  Rescaled to the centre c_k and half-width
h_k of each interval, φ_k = c_k + h_k δ_k with δ ∈ [−1, 1]^q, the block reads
F̃_0(x) + Σ_k δ_k F̃_k(x) with F̃_0 = F_0 + Σ_k c_k F_k and F̃_k = h_k F_k.  The relaxation
(Ben-Tal & Nemirovski, "On tractable approximations of uncertain linear matrix inequalities
affected by interval uncertainty", SIAM J. Optim. 12(3), 2002) imposes, per block,

    X_k ⪰ F̃_k(x),  X_k ⪰ −F̃_k(x)  (k = 1 … q),      F̃_0(x) + Σ_k X_k ≼ −τ·I.

It is an inner approximation: δ_k F̃_k ≼ X_k for |δ_k| ≤ 1 (a convex combination of the
two inequalities), so every accepted x satisfies F(x, φ) ≼ −τI on the whole box.  Its size is
polynomial: 1 + 2q blocks per block (fewer where F̃_k ≡ 0) against 2^q vertices.

Tightness: if the relaxation is infeasible at x on the box, the robust LMI is infeasible at
x on the box scaled about its centre by ϑ(μ), μ = max_k rank F̃_k(x) over the blocks with two
or more terms (a block with one term is relaxed exactly).  ϑ (`theta`) is

    1/ϑ(μ) = min { E|Σ_i α_i ξ_i²| : α ∈ R^μ, ‖α‖₁ = 1 },   ξ ~ N(0, I_μ),

ϑ(1) = 1 (exact for rank-one terms), ϑ(2) = π/2, ϑ(4) = 2, ϑ(μ) ≤ π√μ/2.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import integrate, optimize, stats

from . import limits
from . import status as st
from .affine import AffineLMI
from .checks import check_size, nonnegative_int
from .errors import InputError
from .uncertainty import deterministic_rows


@functools.lru_cache(maxsize=256)
def theta(mu: int) -> float:
    """Ben-Tal & Nemirovski's tightness factor ϑ(μ) of the matrix cube, computed exactly.

    The function α ↦ E|Σ α_i ξ_i²| is convex and invariant under permutations, so on each
    face of the ℓ₁ sphere (r entries ≥ 0, μ − r entries ≤ 0) its minimum lies at the
    symmetric point α = (a/r, …, a/r, −(1−a)/(μ−r), …): then Σ α_i ξ_i² = aX/r − (1−a)Y/s
    with X ~ χ²_r, Y ~ χ²_s (s = μ − r) independent.  For each r ≤ μ/2 this one-dimensional
    convex problem in a ∈ [0, 1] is minimised numerically (scipy), with the expectation
    E|U − V| = E[U] − E[V] + 2E[(V − U)⁺] integrated by quadrature over X, using the closed
    form E[(cY − u)⁺] = c·(s·P[χ²_{s+2} > u/c] − (u/c)·P[χ²_s > u/c]).  Faces with r = 0 or
    r = μ give E = 1.

    Parameters
    ----------
    mu : int
        The rank μ ≥ 0 (μ = 0: no uncertain term, ϑ = 1).

    Returns
    -------
    float
        ϑ(μ) ≥ 1 (to about 1e-9 relative; ϑ(2) = π/2, ϑ(4) = 2, ϑ(6) = 3π/4).
    """
    mu = nonnegative_int("mu", mu)
    best = 1.0
    for r in range(1, mu // 2 + 1):
        res = optimize.minimize_scalar(_expected_abs, bounds=(0.0, 1.0), args=(r, mu - r),
                                       method="bounded", options={"xatol": 1e-10})
        best = min(best, float(res.fun))
    return 1.0 / best


def _expected_abs(a: float, r: int, s: int) -> float:
    """E|aX/r − (1 − a)Y/s| for independent X ~ χ²_r, Y ~ χ²_s."""
    ua, vb = a / r, (1.0 - a) / s
    if vb == 0.0:
        return a

    def integrand(w: float) -> float:  # x = w²: the χ²_1 density's pole at 0 is removed
        x = w * w
        z = ua * x / vb
        excess = vb * (s * stats.chi2.sf(z, s + 2) - z * stats.chi2.sf(z, s))
        return stats.chi2.pdf(x, r) * 2.0 * w * excess

    tail, _ = integrate.quad(integrand, 0.0, np.inf, limit=200, epsabs=1e-13, epsrel=1e-11)
    return a - (1.0 - a) + 2.0 * tail


def intervals(aff: AffineLMI) -> tuple[np.ndarray, np.ndarray, str]:
    """Centre and half-width of every uncertain scalar of φ, and what the box covers.

    Parameters
    ----------
    aff : AffineLMI
        The compiled robust LMI.

    Returns
    -------
    centre, half : ndarray, shape (n_phi − 1,)
        The box of (Δ, derived) scalars: base entries on their distributions' support,
        derived entries within their `robustlmi.Derived` bounds.
    coverage : str
        ``"exact"`` without derived parameters, ``"over-bound"`` with them (treated as
        independent within their bounds, as `robustlmi.RobustLMI.solve_vertices` does).

    Raises
    ------
    InputError
        If a derived parameter has no bounds (the relaxation needs a box).
    """
    unc = aff.uncertainty
    base_low, base_high = unc.low, unc.high
    if not unc.derived:
        return 0.5 * (base_low + base_high), 0.5 * (base_high - base_low), st.EXACT
    # the rows at one base point span the derived bounds' vertices (their min and max)
    rows, coverage = deterministic_rows(unc, unc.nominal().reshape(1, -1))
    if coverage != st.OVER_BOUND:
        names = ", ".join(repr(p.name()) for p in unc.derived)
        raise InputError(
            f"solve_matrix_cube: the derived parameters ({names}) need bounds; the matrix "
            "cube needs a box, so give Derived(..., bounds=(low, high)) containing each one's "
            "range over the uncertainty box")
    derived = rows[:, 1 + unc.p :]
    lo = np.concatenate([base_low, derived.min(axis=0)])
    hi = np.concatenate([base_high, derived.max(axis=0)])
    return 0.5 * (lo + hi), 0.5 * (hi - lo), coverage


def rescaled_terms(aff: AffineLMI, centre: np.ndarray, half: np.ndarray) -> list[list]:
    """Per block, ``[F̃_0, (k, F̃_k), ...]`` as flat (n + 1, m·m) arrays; zero F̃_k left out.

    F̃_0 = F_0 + Σ_k c_k F_k and F̃_k = h_k F_k (the module docstring); column 0 of each
    array is the constant, column i the coefficient of x_i.
    """
    phi_c = np.concatenate(([1.0], centre))
    out = []
    for flat in aff._flat:
        terms = [np.tensordot(phi_c, flat, axes=([0], [0]))]
        for k in range(1, flat.shape[0]):
            if half[k - 1] > 0 and np.any(flat[k]):
                terms.append((k, half[k - 1] * flat[k]))
        out.append(terms)
    return out


def generic_rank(aff: AffineLMI, terms: list[list], rng=0) -> int:
    """μ: the largest rank of the F̃_k(x) over the blocks with two or more terms, at a random x.

    The rank of an affine matrix function is maximal, and the same, at almost every x, so a
    standard normal x gives the generic rank with probability one.  The rank tolerance is
    1e-9 of each matrix's largest singular value.  A block with a single uncertain term is
    relaxed exactly whatever its rank (X = −F̃_0 shows that F̃_0 ± F̃_1 ≼ 0, its two vertices,
    is all the relaxation asks), so it does not count; μ = 0 when no block has two terms.
    """
    x = np.random.default_rng(rng).standard_normal(aff.n)
    x1 = np.concatenate(([1.0], x))
    mu = 0
    for block_terms, m in zip(terms, aff.sizes, strict=True):
        if len(block_terms) < 3:  # F̃_0 and at most one term: exact
            continue
        for _, term in block_terms[1:]:
            mat = (x1 @ term).reshape(m, m)
            sv = np.linalg.svd(0.5 * (mat + mat.T), compute_uv=False)
            if sv[0] > 0:
                mu = max(mu, int(np.sum(sv > 1e-9 * sv[0])))
    return mu


def check_cube_size(aff: AffineLMI, terms: list[list]) -> int:
    """Refuse a relaxation that would not fit (`robustlmi.limits`); return its blocks."""
    blocks, nnz = 0, 0
    for block_terms, m in zip(terms, aff.sizes, strict=True):
        k = len(block_terms) - 1
        blocks += 1 + 2 * k
        nnz += sum(int((t != 0).any(axis=0).sum()) for _, t in block_terms[1:]) * 2
        nnz += int((block_terms[0] != 0).any(axis=0).sum()) + 3 * k * m * (m + 1) // 2
    check_size(f"solve_matrix_cube: {blocks:,} LMI blocks (n = {aff.n} plus the X_k), "
               f"{nnz:.3g} coefficient nonzeros",
               nbytes=nnz * limits.SDP_BYTES_PER_NONZERO + blocks * limits.SDP_BYTES_PER_BLOCK,
               seconds=nnz * limits.SDP_SECONDS_PER_NONZERO + blocks * limits.SDP_SECONDS_PER_BLOCK)
    return blocks


def theta_bound(mu: int) -> float:
    """Ben-Tal & Nemirovski's upper bound π√μ/2 on ϑ(μ) (for reference)."""
    return math.pi * math.sqrt(nonnegative_int("mu", mu)) / 2.0
