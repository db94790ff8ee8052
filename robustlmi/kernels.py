"""Compiled inner loops of the randomized methods (numba, JIT-compiled once, cached on disk).

This module is the only implementation of the iterations of Algorithm 1 (`run_batch`,
driven by `robustlmi.ellipsoid`) and of the stochastic subgradient method
(`run_gradient_batch`, driven by `robustlmi.gradient`); the Python side
(samples, stopping bookkeeping, progress, callback, checkpoints) is
`robustlmi.randomized_loop`.

One ellipsoid iteration, for the sample φ = φ(Δ(k)):

1. Every block's Y_b = Σ_j φ_j H_bj(x) is assembled from the blocks' φ-coefficients at the
   current x, H(x) = W·(1, x), which are recomputed (in place, exactly, from x) after every
   update.  Only upper triangles are stored (the coefficients are exactly symmetric), entry
   by entry with the φ_j innermost.
2. λ̄ = max_b λ_max(Y_b) is found exactly with few eigenvalue problems: each block keeps the top
   eigenvector v_b it had the last time its eigenpair was computed, the blocks are ranked by
   their Rayleigh quotients r_b = v_bᵀY_b v_b (a lower bound of λ_max(Y_b)), the top-ranked
   block gets an exact top eigenpair (`top_eigenpair`: ``dsyevr``'s steps compiled here),
   and every other block is *cleared*
   when a Cholesky factorisation of (λ* − τ_b)·I − Y_b succeeds, which proves
   λ_max(Y_b) < λ* (see `_cleared`).  A block that is not cleared gets its own exact
   eigenpair and replaces the current maximum if larger (ties go to the lower block index, as
   ``numpy.argmax`` does).  The result is the λ̄ and the maximising block of a full
   eigen-decomposition of every block; only the cost differs.
3. If λ̄ ≥ 0, the subgradient (9) g_i = vᵀF_i(Δ)v of the maximising block is formed from the
   sparse coefficients, and the ellipsoid is cut through its centre (7)-(8) or, for deep cuts,
   at depth α = λ̄/√(gᵀQg) (Bland, Goldfarb & Todd 1981); x and Q are updated in place.

The loop runs over a batch of samples and stops at the first iteration whose outcome needs
Python (a stopping case, a numerical breakdown), or after one iteration when ``single`` is set
(a callback is attached).
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np
from numba.core import event
from numba.core.registry import CPUDispatcher

_EPS = 2.220446049250313e-16  # machine epsilon of float64
_TINY = 2.2250738585072014e-308  # smallest normal float64


class _CompileClock(event.Listener):
    """Sums the wall time of numba's compilations in this process (outermost ones only: a
    kernel compiled while its caller compiles is inside the caller's time)."""

    def __init__(self) -> None:
        self.depth = 0
        self.seconds = 0.0
        self.count = 0
        self._start = 0.0

    def on_start(self, event) -> None:
        if self.depth == 0:
            self._start = time.perf_counter()
        self.depth += 1

    def on_end(self, event) -> None:
        self.depth -= 1
        self.count += 1
        if self.depth == 0:
            self.seconds += time.perf_counter() - self._start


_CLOCK = _CompileClock()
event.register("numba:compile", _CLOCK)


def jit_seconds() -> float:
    """Seconds this process has spent compiling numba kernels (of any package) so far.

    A kernel found in numba's on-disk cache costs nothing here; one compiled (the first run
    after install, an empty ``NUMBA_CACHE_DIR``, new argument types) adds its compile time.
    The difference of two calls around a piece of work says how much of its time was one-off
    compilation (e.g. a report's stage times).
    """
    return _CLOCK.seconds


def compiled_kernels() -> dict[str, int]:
    """This module's kernels that were compiled in this process rather than loaded from the
    disk cache: ``{name: number of type specialisations compiled}`` (empty when every kernel
    came from the cache or none has run)."""
    out = {}
    for name, obj in globals().items():
        if isinstance(obj, CPUDispatcher):
            misses = sum(obj.stats.cache_misses.values())
            if misses:
                out[name] = misses
    return out

# ---- return codes of run_batch (mapped to statuses by robustlmi.ellipsoid)
CONTINUE = 0  # the batch is used up (or one iteration done in single mode): nothing to stop for
FEASIBLE = 1  # case 1: run ≥ κ(l)
NO_SOLUTION = 2  # case 2: l ≥ l̄
MAX_ITER = 3  # iterations ≥ max_iter
BREAKDOWN = 4  # gᵀQg ≤ 0 or not finite
EMPTY = 5  # deep cut with α ≥ 1: E(k) holds no point that is feasible for Δ(k)
NONFINITE_X = 6  # the centre became non-finite
NONFINITE_LAMBDA = 7  # λ̄ is NaN or infinite (NaN/inf in F(x, Δ))
STOPS_BEFORE_CALLBACK = (BREAKDOWN, EMPTY, NONFINITE_X, NONFINITE_LAMBDA)

# ---- layout of the integer and float counters
K, L, RUN, KAPPA, POS, EIGENPAIRS, CHOLESKY = 0, 1, 2, 3, 4, 5, 6
LOG_VOL, DIAG = 0, 1  # natural log of vol E(k); the offending gᵀQg or α of a breakdown


@numba.njit(cache=True)
def kappa(l, eps, delta):
    """κ(l) of eq. (10), computed exactly as `robustlmi.kappa` does."""
    return math.ceil(math.log(math.pi**2 * (l + 1) ** 2 / (6 * delta)) / math.log(1 / eps))


@numba.njit(cache=True)
def stop_code(run, kap, l, l_bar, k, max_iter):
    """The stopping rule after an iteration: case 1 (``run ≥ κ(l)``), case 2 (``l ≥ l̄``), the
    iteration cap (``max_iter > 0``), else ``CONTINUE``; shared by both randomized kernels."""
    if run >= kap:
        return FEASIBLE
    if l >= l_bar:
        return NO_SOLUTION
    if max_iter > 0 and k >= max_iter:
        return MAX_ITER
    return CONTINUE


@numba.njit(cache=True)
def fill_h(xt, fill, H):
    """H = W·xt, xt = (1, x), with W's non-empty rows grouped by their column pattern.

    ``fill`` = (rows, start, length, dstart, cstart, coef, col, acc): the rows of group g are
    ``rows[start[g]:start[g+1]]``, all with the ``length[g]`` columns
    ``col[cstart[g]:cstart[g] + length[g]]`` (increasing), their coefficients stored
    entry-major at ``dstart[g]`` (entry l of row r at ``dstart[g] + l·R_g + r``).  Each row is
    summed in the order of its columns, exactly as a CSR product would (the same bits), by
    multiply-adds over contiguous slices of the group's rows (one entry of xt per column, no
    gather in the inner loop).  Empty rows of H stay 0.
    """
    rows, start, length, dstart, cstart, coef, col, acc = fill
    for g in range(length.size):
        o = start[g]
        R = start[g + 1] - o
        d0 = dstart[g]
        a = acc[o:o + R]
        a[:] = 0.0
        for e in range(length[g]):
            xe = xt[col[cstart[g] + e]]
            c = coef[d0 + e * R:d0 + (e + 1) * R]
            for r in range(R):
                a[r] += c[r] * xe
    for i in range(rows.size):
        H[rows[i]] = acc[i]


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _cholesky_pd(ybuf, y0, m, shift, L):
    """Whether shift·I − Y is positive definite, by Cholesky.

    Y is the m × m matrix in ybuf[y0:y0+m*m] of which only the upper triangle (row-major,
    q ≥ p) is read; L receives the factor (row-major lower triangle).  The inner products may
    be summed in any order and with fused multiply-adds, and each column is scaled by the
    reciprocal of its pivot (one more rounding per entry than a division): the backward-error
    bound that `_cleared` relies on holds for every order with γ_{m+2} in place of
    γ_{m+1}, which its allowance covers (and NaN still fails the test).
    """
    for j in range(m):
        Lj = L[j * m:j * m + j]
        d = shift - ybuf[y0 + j * m + j]
        for c in range(j):
            d -= Lj[c] * Lj[c]
        if not d > 0.0:  # also catches NaN
            return False
        d = math.sqrt(d)
        L[j * m + j] = d
        inv = 1.0 / d
        yrow = ybuf[y0 + j * m:y0 + (j + 1) * m]
        for i in range(j + 1, m):
            Li = L[i * m:i * m + j]
            s = -yrow[i]
            for c in range(j):
                s -= Li[c] * Lj[c]
            L[i * m + j] = s * inv
    return True


@numba.njit(cache=True)
def _cleared(ybuf, y0, m, level, L):
    """Prove λ_max(Y) < level by a Cholesky factorisation of (level − τ)·I − Y.

    If Cholesky completes on A = sI − Y, the computed factor is exact for A + E with
    ‖E‖₂ ≤ γ_{m+1}·trace(A)/(1 − γ_{m+1}) (Higham, *Accuracy and Stability*, Thm 10.3, with
    ‖|R|ᵀ|R|‖₂ ≤ ‖R‖_F² = trace(RᵀR)), so λ_max(Y) ≤ s + ‖E‖₂ + ε|s|; with the pivots
    reciprocals of `_cholesky_pd`, γ_{m+2} replaces γ_{m+1}.  With
    τ = 2(m + 2)·ε·(m|level| + Σ_p |Y_pp|) ≥ ‖E‖₂ + ε|s|, s = level − τ gives λ_max(Y) < level.
    A failure proves nothing; the caller then computes the eigenvalue.
    """
    trace_bound = m * abs(level)
    for p in range(m):
        trace_bound += abs(ybuf[y0 + p * m + p])
    tau = 2.0 * (m + 2) * _EPS * trace_bound
    return _cholesky_pd(ybuf, y0, m, level - tau, L)


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _tridiagonalize(ybuf, y0, m, exponent, A, d, e, tau, p, v):
    """Householder reduction 2^−exponent·Y = Q T Qᵀ of the symmetric Y whose upper triangle
    is ybuf[y0:y0+m*m] (row-major), as LAPACK's ``dsytrd`` with ``uplo = "L"``; the scaling
    by a power of two is exact.

    T's diagonal goes to d, its sub-diagonal to e; reflector k, H_k = I − τ_k v_k v_kᵀ with
    v_k = (0, …, 0, 1, A[k+2:, k]) (the 1 at k + 1), is kept in column k of the full
    row-major copy A and in tau.  Each step updates the whole trailing matrix, rows
    contiguous (twice the flops of one triangle, in vector instructions).
    """
    for r in range(m):
        for q in range(r, m):
            A[r * m + q] = math.ldexp(ybuf[y0 + r * m + q], -exponent)
            A[q * m + r] = A[r * m + q]
    for k in range(m - 2):
        k1 = k + 1
        alpha = A[k1 * m + k]
        sigma = 0.0
        for i in range(k + 2, m):
            sigma += A[i * m + k] * A[i * m + k]
        if sigma == 0.0:  # already tridiagonal in this column
            tau[k] = 0.0
            e[k] = alpha
            continue
        beta = -math.sqrt(alpha * alpha + sigma) if alpha >= 0.0 else math.sqrt(
            alpha * alpha + sigma)
        t = (beta - alpha) / beta
        tau[k] = t
        scale = 1.0 / (alpha - beta)
        v[k1] = 1.0
        A[k1 * m + k] = 1.0
        for i in range(k + 2, m):
            v[i] = A[i * m + k] * scale
            A[i * m + k] = v[i]
        e[k] = beta
        half = 0.0  # p = τ·A22·v and pᵀv
        for i in range(k1, m):
            row = A[i * m + k1:i * m + m]
            acc = 0.0
            for j in range(m - k1):
                acc += row[j] * v[k1 + j]
            p[i] = t * acc
            half += p[i] * v[i]
        half *= 0.5 * t
        for j in range(k1, m):  # w = p − (τ/2)(pᵀv)·v
            p[j] -= half * v[j]
        for i in range(k1, m):  # A22 −= v wᵀ + w vᵀ
            vi = v[i]
            wi = p[i]
            row = A[i * m + k1:i * m + m]
            for j in range(m - k1):
                row[j] -= vi * p[k1 + j] + wi * v[k1 + j]
    if m >= 2:
        e[m - 2] = A[(m - 1) * m + (m - 2)]
    for i in range(m):
        d[i] = A[i * m + i]


@numba.njit(cache=True)
def _count_below(d, e2, m, x, pivmin):
    """Eigenvalues of the tridiagonal T (diagonal d, squared sub-diagonal e2) below x: the
    negative pivots of T − xI (Sturm count, with LAPACK's ``pivmin`` guard)."""
    count = 0
    q = d[0] - x
    if abs(q) < pivmin:
        q = -pivmin
    if q < 0.0:
        count += 1
    for i in range(1, m):
        q = d[i] - x - e2[i - 1] / q
        if abs(q) < pivmin:
            q = -pivmin
        if q < 0.0:
            count += 1
    return count


@numba.njit(cache=True)
def _log_det_slope(d, e2, m, x, pivmin):
    """d/dx ln|det(T − xI)| = Σ q_i′/q_i over the pivots q_i of T − xI (Newton's step for
    the characteristic polynomial is −1/this)."""
    q = d[0] - x
    if abs(q) < pivmin:
        q = -pivmin
    inv = 1.0 / q
    dq = -1.0
    slope = dq * inv
    for i in range(1, m):
        r = e2[i - 1] * inv
        dq = -1.0 + r * dq * inv
        q = d[i] - x - r
        if abs(q) < pivmin:
            q = -pivmin
        inv = 1.0 / q
        slope += dq * inv
    return slope


@numba.njit(cache=True)
def _top_tridiagonal_eigenvalue(d, e, e2, m):
    """(λ_max, ‖T‖ bound, pivmin) of the tridiagonal T; λ_max NaN if T is not finite.

    Six bisection steps from the Gershgorin interval, then Newton's method on the
    characteristic polynomial from above (monotone for a polynomial with real roots),
    accepted only when Sturm counts prove λ_max within 4ε‖T‖ of it; otherwise bisection
    to LAPACK's tolerance (``dstebz``: ε‖T‖ absolute, 2ε relative).
    """
    lo, hi, emax = np.inf, -np.inf, 0.0
    for i in range(m):
        r = 0.0
        if i > 0:
            r += abs(e[i - 1])
        if i < m - 1:
            r += abs(e[i])
            e2[i] = e[i] * e[i]
            emax = max(emax, e2[i])
        hi = max(hi, d[i] + r)
        lo = min(lo, d[i] - r)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return np.nan, 0.0, 0.0
    tnorm = max(abs(lo), abs(hi))
    pivmin = _TINY * max(1.0, emax)
    atol = _EPS * tnorm
    lo -= 2.0 * atol + 2.0 * pivmin
    hi += 2.0 * atol + 2.0 * pivmin
    for _ in range(6):
        mid = 0.5 * (lo + hi)
        if _count_below(d, e2, m, mid, pivmin) == m:
            hi = mid
        else:
            lo = mid
    x = hi
    for _ in range(40):
        step = -1.0 / _log_det_slope(d, e2, m, x, pivmin)
        if not (math.isfinite(step) and step <= 0.0) or x + step <= lo:
            break
        x += step
        if -step <= 2.0 * atol:
            break
    tol = 4.0 * atol + 2.0 * pivmin
    if (_count_below(d, e2, m, x + tol, pivmin) == m
            and _count_below(d, e2, m, x - tol, pivmin) < m):
        return x, tnorm, pivmin
    for _ in range(2100):
        if hi - lo <= max(atol, 2.0 * _EPS * max(abs(lo), abs(hi)), pivmin):
            break
        mid = 0.5 * (lo + hi)
        if _count_below(d, e2, m, mid, pivmin) == m:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi), tnorm, pivmin


@numba.njit(cache=True)
def _factor_shifted(d, e, m, lam, small, dd, du, du2, dl, piv):
    """T − lam·I = P L U by Gaussian elimination with partial pivoting (LAPACK's
    ``dgttrf``): U's three diagonals in dd, du, du2, the multipliers in dl, the row
    interchanges in piv; a zero pivot is replaced by ``small``."""
    for i in range(m):
        dd[i] = d[i] - lam
    for i in range(m - 1):
        du[i] = e[i]
        dl[i] = e[i]
    for i in range(m - 1):
        if abs(dd[i]) >= abs(dl[i]):
            piv[i] = 0
            if dd[i] == 0.0:
                dd[i] = small
            f = dl[i] / dd[i]
            dl[i] = f
            dd[i + 1] -= f * du[i]
            if i < m - 2:
                du2[i] = 0.0
        else:
            piv[i] = 1
            f = dd[i] / dl[i]
            dd[i] = dl[i]
            dl[i] = f
            tmp = du[i]
            du[i] = dd[i + 1]
            dd[i + 1] = tmp - f * dd[i + 1]
            if i < m - 2:
                du2[i] = du[i + 1]
                du[i + 1] = -f * du[i + 1]
    if dd[m - 1] == 0.0:
        dd[m - 1] = small


@numba.njit(cache=True)
def _solve_factored(m, y, dd, du, du2, dl, piv):
    """y ← (T − lam·I)⁻¹ y from `_factor_shifted`'s factors (LAPACK's ``dgttrs``)."""
    for i in range(m - 1):
        if piv[i] == 0:
            y[i + 1] -= dl[i] * y[i]
        else:
            tmp = y[i]
            y[i] = y[i + 1]
            y[i + 1] = tmp - dl[i] * y[i]
    y[m - 1] /= dd[m - 1]
    if m >= 2:
        y[m - 2] = (y[m - 2] - du[m - 2] * y[m - 1]) / dd[m - 2]
    for i in range(m - 3, -1, -1):
        y[i] = (y[i] - du[i] * y[i + 1] - du2[i] * y[i + 2]) / dd[i]


@numba.njit(cache=True)
def _tridiagonal_vector(d, e, m, lam, small, y, dd, du, du2, dl, piv):
    """Unit eigenvector y of T for its eigenvalue lam: three steps of inverse iteration from
    (1, …, 1), with T − lam·I factored once."""
    _factor_shifted(d, e, m, lam, small, dd, du, du2, dl, piv)
    for i in range(m):
        y[i] = 1.0
    for _ in range(3):
        _solve_factored(m, y, dd, du, du2, dl, piv)
        norm = 0.0
        for i in range(m):
            norm += y[i] * y[i]
        inv = 1.0 / math.sqrt(norm)
        for i in range(m):
            y[i] *= inv


@numba.njit(cache=True)
def top_eigenpair(ybuf, y0, m, v_out, v0, ws):
    """Largest eigenvalue of Y = ybuf[y0:y0+m*m] (m × m, only its upper triangle read,
    row-major); its unit eigenvector goes to v_out[v0:v0+m].  NaN if Y is not finite.
    Y is first scaled by a power of two into [−1, 1) (exact), as LAPACK scales.

    The same steps as LAPACK's ``dsyevr`` for one eigenpair, compiled here (no library call,
    no block-size queries: at the F-16's 20 rows it takes 0.6 of ``dsyevr``'s time):
    Householder tridiagonalisation (`_tridiagonalize`), the largest eigenvalue of the
    tridiagonal matrix to ε‖Y‖ (`_top_tridiagonal_eigenvalue`), inverse iteration for its
    eigenvector (`_tridiagonal_vector`) and the reflectors applied back to it.
    """
    A, d, e, e2, tau, p, v, y, dd, du, du2, dl, piv = ws[:13]
    big = 0.0
    for r in range(m):
        for q in range(r, m):
            a = abs(ybuf[y0 + r * m + q])
            if not math.isfinite(a):
                return np.nan
            big = max(big, a)
    for i in range(m):
        v_out[v0 + i] = 0.0
    if big == 0.0:  # Y = 0: λ = 0, any unit vector
        v_out[v0] = 1.0
        return 0.0
    exponent = math.frexp(big)[1]  # entries scaled into [-1, 1): no overflow, no underflow
    _tridiagonalize(ybuf, y0, m, exponent, A, d, e, tau, p, v)
    lam, tnorm, pivmin = _top_tridiagonal_eigenvalue(d, e, e2, m)
    _tridiagonal_vector(d, e, m, lam, _EPS * tnorm + pivmin, y, dd, du, du2, dl, piv)
    for k in range(m - 3, -1, -1):  # y ← H_k y, k = m − 3, …, 0: the eigenvector of Y
        t = tau[k]
        if t != 0.0:
            acc = 0.0
            for i in range(k + 1, m):
                acc += A[i * m + k] * y[i]
            acc *= t
            for i in range(k + 1, m):
                y[i] -= acc * A[i * m + k]
    for i in range(m):
        v_out[v0 + i] = y[i]
    return math.ldexp(lam, exponent)


def new_workspace(max_m: int) -> tuple:
    """Scratch arrays of `top_eigenpair` and, last, of the Cholesky test for blocks up to
    max_m."""
    vectors = [np.empty(max_m) for _ in range(11)]  # d, e, e², τ, p, v, y, and the LU's four
    return (np.empty(max_m * max_m), *vectors, np.empty(max_m, dtype=np.int64),
            np.empty(max_m * max_m))


@numba.njit(cache=True)
def assemble(phi, H, hoff, sizes, yoff, ybuf, vbuf, voff, rq):
    """Y_b = Σ_j φ_j H_bj for every block b (upper triangle, row-major, into ybuf) and the
    Rayleigh quotient rq[b] = v_bᵀY_b v_b of the block's cached eigenvector."""
    nphi = phi.size
    for b in range(sizes.size):
        m = sizes[b]
        y0 = yoff[b]
        h = H[hoff[b]:hoff[b + 1]]
        e = 0
        for p in range(m):
            row = ybuf[y0 + p * m + p:y0 + (p + 1) * m]  # row p from the diagonal on
            for q in range(m - p):
                hq = h[(e + q) * nphi:(e + q + 1) * nphi]
                val = 0.0
                for j in range(nphi):
                    val += phi[j] * hq[j]
                row[q] = val
            e += m - p
        rq[b] = _rayleigh(ybuf, y0, m, vbuf, voff[b])


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _rayleigh(ybuf, y0, m, vbuf, v0):
    """vᵀYv from the upper triangle of Y (used only to rank blocks: any rounding will do)."""
    r = 0.0
    for p in range(m):
        row = 0.5 * ybuf[y0 + p * m + p] * vbuf[v0 + p]
        for q in range(p + 1, m):
            row += ybuf[y0 + p * m + q] * vbuf[v0 + q]
        r += 2.0 * vbuf[v0 + p] * row
    return r


@numba.njit(cache=True)
def _descending(r):
    """Indices that sort r in decreasing order, ties in index order (a stable insertion sort:
    a few dozen blocks, and far less to compile than ``np.argsort``)."""
    order = np.empty(r.size, dtype=np.int64)
    for i in range(r.size):
        j = i
        while j > 0 and r[order[j - 1]] < r[i]:
            order[j] = order[j - 1]
            j -= 1
        order[j] = i
    return order


@numba.njit(cache=True)
def _all_finite(x):
    """Whether every entry of x is finite."""
    for v in x:
        if not math.isfinite(v):
            return False
    return True


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _matvec(Q, g, out):
    """out = Q·g for a C-ordered square Q (in place of BLAS: as fast at these sizes, and far
    less to compile)."""
    n = g.size
    for i in range(n):
        row = Q[i]
        s = 0.0
        for j in range(n):
            s += row[j] * g[j]
        out[i] = s


@numba.njit(cache=True)
def max_eigenvalue(ybuf, sizes, yoff, voff, vbuf, rq, early, ws):
    """(λ̄, block, eigenpairs, Cholesky tests) over the assembled blocks, exactly.

    The maximising block's unit eigenvector is left in vbuf at voff[block].  ``early``:
    Remark 1's variant, the first block in index order with λ_max ≥ 0, if any (otherwise
    the maximum, as without it).
    """
    L = ws[-1]
    nb = sizes.size
    n_eig = 0
    n_chol = 0
    order = _descending(rq)
    best = -1
    lam = 0.0
    # steps 0 … nb−1: Remark 1's scan in index order against 0 (only with ``early``);
    # steps nb … 2nb−1: the search in Rayleigh-quotient order.  One call site of the
    # eigenpair, so that it is compiled once.
    j = 0 if early else nb
    while j < 2 * nb:
        scan = j < nb
        b = j if scan else order[j - nb]
        j += 1
        m = sizes[b]
        if scan or (best >= 0 and rq[b] < lam):
            n_chol += 1
            if _cleared(ybuf, yoff[b], m, 0.0 if scan else lam, L):
                continue
        n_eig += 1
        lam_b = top_eigenpair(ybuf, yoff[b], m, vbuf, voff[b], ws)
        if not np.isfinite(lam_b) or (scan and lam_b >= 0.0):
            return lam_b, b, n_eig, n_chol
        if not scan and (best < 0 or lam_b > lam or (lam_b == lam and b < best)):
            lam = lam_b
            best = b
    return lam, best, n_eig, n_chol


@numba.njit(cache=True)
def subgradient(phi, v, v0, b, m, hoff, indptr, indices, coef, g):
    """g_i = vᵀ F_i(Δ) v (eq. 9) for block b, from its upper-triangle CSR rows."""
    g[:] = 0.0
    nphi = phi.size
    r = hoff[b]
    for p in range(m):
        for q in range(p, m):
            vv = v[v0 + p] * v[v0 + q]
            if p != q:
                vv *= 2.0
            for j in range(nphi):
                wgt = phi[j] * vv
                for jj in range(indptr[r], indptr[r + 1]):
                    c = indices[jj]
                    if c > 0:
                        g[c - 1] += coef[jj] * wgt
                r += 1


@numba.njit(cache=True)
def cut(x, Q, g, lam, deep, Qg):
    """Cut E = {z : (z − x)ᵀQ⁻¹(z − x) ≤ 1} by gᵀ(z − x) ≤ −depth·√(gᵀQg), in place.

    Central cut (deep False): updates (7)-(8).  Deep cut: α = lam/√(gᵀQg) and the
    minimum-volume ellipsoid of Bland, Goldfarb & Todd (1981),
    x⁺ = x − (1 + nα)/(n + 1)·Qg/√(gᵀQg),
    Q⁺ = n²(1 − α²)/(n² − 1)·(Q − 2(1 + nα)/((n + 1)(1 + α))·QggᵀQ/(gᵀQg)).

    Returns ``(code, value)``: (CONTINUE, ln vol E⁺ − ln vol E) on success,
    (BREAKDOWN, gᵀQg) if gᵀQg is not a positive finite number, (EMPTY, α) if α ≥ 1.
    """
    n = x.size
    _matvec(Q, g, Qg)
    gQg = 0.0
    for i in range(n):
        gQg += g[i] * Qg[i]
    if not (gQg > 0.0 and gQg < np.inf):
        return BREAKDOWN, gQg
    sq = math.sqrt(gQg)
    nn = n * n / (n * n - 1.0)
    if deep:
        alpha = max(lam, 0.0) / sq
        if alpha >= 1.0:
            return EMPTY, alpha
        step = (1.0 + n * alpha) / (n + 1) / sq
        coef = 2.0 * (1.0 + n * alpha) / ((n + 1) * (1.0 + alpha)) / gQg
        scale = nn * (1.0 - alpha * alpha)
        log_ratio = 0.5 * n * math.log(scale) + 0.5 * math.log(
            (n - 1) * (1.0 - alpha) / ((n + 1) * (1.0 + alpha)))
        for i in range(n):
            x[i] -= step * Qg[i]
    else:
        d = (n + 1) * sq
        coef = 2.0 / ((n + 1) * gQg)
        scale = nn
        log_ratio = math.log(n / (n + 1)) + 0.5 * (n - 1) * math.log(nn)
        for i in range(n):
            x[i] -= Qg[i] / d
    for i in range(n):
        for j in range(n):
            Q[i, j] = scale * (Q[i, j] - coef * (Qg[i] * Qg[j]))
    return CONTINUE, log_ratio


@numba.njit(cache=True)
def run_batch(phis, data, fill, xt, Q, H, vbuf, ints, floats, hist_lam, hist_upd, hist_blk,
              hist_vol, eps, delta, l_bar, max_iter, early, deep, single, ws, work):
    """Iterate Algorithm 1 over the samples phis[ints[POS]:] until a stop or the batch ends.

    ``ints`` = (k, l, run, κ(l), pos, eigenpairs, Cholesky tests) and ``floats`` =
    (ln vol E, diagnostic) are updated in place, as are x = xt[1:], Q, H, the eigenvector
    cache vbuf and the histories at index k.
    ``max_iter`` ≤ 0 means no cap.  Returns a code of this module.
    """
    indptr, indices, coef, hoff, sizes, yoff, voff = data
    ybuf, rq, g, Qg, vstar = work
    x = xt[1:]
    k, l, run, kap, pos = ints[K], ints[L], ints[RUN], ints[KAPPA], ints[POS]
    log_vol = floats[LOG_VOL]
    code = CONTINUE
    while pos < phis.shape[0]:
        phi = phis[pos]
        pos += 1
        assemble(phi, H, hoff, sizes, yoff, ybuf, vbuf, voff, rq)
        lam, b, n_eig, n_chol = max_eigenvalue(ybuf, sizes, yoff, voff, vbuf, rq, early, ws)
        ints[EIGENPAIRS] += n_eig
        ints[CHOLESKY] += n_chol
        updated = False
        if not np.isfinite(lam):
            code = NONFINITE_LAMBDA
        elif lam >= 0.0:
            m = sizes[b]
            for i in range(m):
                vstar[i] = vbuf[voff[b] + i]
            subgradient(phi, vstar, 0, b, m, hoff, indptr, indices, coef, g)
            c, value = cut(x, Q, g, lam, deep, Qg)
            if c != CONTINUE:
                code = c
                floats[DIAG] = value
            else:
                updated = True
                log_vol += value
                l += 1
                run = 0
                kap = kappa(l, eps, delta)
        else:
            run += 1
        hist_lam[k] = lam
        hist_upd[k] = updated
        hist_blk[k] = b
        hist_vol[k] = log_vol
        k += 1
        if code != CONTINUE:
            break
        if updated:
            if not _all_finite(x):
                code = NONFINITE_X
                break
            fill_h(xt, fill, H)
        code = stop_code(run, kap, l, l_bar, k, max_iter)
        if code != CONTINUE or single:
            break
    ints[K], ints[L], ints[RUN], ints[KAPPA], ints[POS] = k, l, run, kap, pos
    floats[LOG_VOL] = log_vol
    return code


@numba.njit(cache=True)
def run_gradient_batch(phis, data, fill, xt, H, vbuf, ints, floats, hist_lam, hist_upd,
                       hist_blk, inner_radius, eps, delta, l_bar, max_iter, early, single, ws,
                       work):
    """Iterate the stochastic subgradient method over phis[ints[POS]:] (see
    `robustlmi.gradient`): λ̄ and its block exactly as in `run_batch`; if λ̄ ≥ 0,
    x ← x − (λ̄ + r‖g‖)/‖g‖² · g with g the subgradient (9) and r = ``inner_radius``.

    A zero subgradient at λ̄ ≥ 0 proves that no x satisfies F(x, Δ(k)) ≺ 0 (x minimises the
    convex λ̄[F(·, Δ(k))]): code EMPTY.  Other codes and counters as in `run_batch`;
    ``floats`` = (Σ step lengths, diagnostic).
    """
    indptr, indices, coef, hoff, sizes, yoff, voff = data
    ybuf, rq, g, _, vstar = work
    x = xt[1:]
    k, l, run, kap, pos = ints[K], ints[L], ints[RUN], ints[KAPPA], ints[POS]
    code = CONTINUE
    while pos < phis.shape[0]:
        phi = phis[pos]
        pos += 1
        assemble(phi, H, hoff, sizes, yoff, ybuf, vbuf, voff, rq)
        lam, b, n_eig, n_chol = max_eigenvalue(ybuf, sizes, yoff, voff, vbuf, rq, early, ws)
        ints[EIGENPAIRS] += n_eig
        ints[CHOLESKY] += n_chol
        updated = False
        if not np.isfinite(lam):
            code = NONFINITE_LAMBDA
        elif lam >= 0.0:
            m = sizes[b]
            for i in range(m):
                vstar[i] = vbuf[voff[b] + i]
            subgradient(phi, vstar, 0, b, m, hoff, indptr, indices, coef, g)
            gg = 0.0
            for i in range(g.size):
                gg += g[i] * g[i]
            if not gg < np.inf:
                code = BREAKDOWN
                floats[DIAG] = gg
            elif gg == 0.0:
                code = EMPTY
                floats[DIAG] = lam
            else:
                norm = math.sqrt(gg)
                step = (lam + inner_radius * norm) / gg
                for i in range(g.size):
                    x[i] -= step * g[i]
                floats[LOG_VOL] += step * norm
                updated = True
                l += 1
                run = 0
                kap = kappa(l, eps, delta)
        else:
            run += 1
        hist_lam[k] = lam
        hist_upd[k] = updated
        hist_blk[k] = b
        k += 1
        if code != CONTINUE:
            break
        if updated:
            if not _all_finite(x):
                code = NONFINITE_X
                break
            fill_h(xt, fill, H)
        code = stop_code(run, kap, l, l_bar, k, max_iter)
        if code != CONTINUE or single:
            break
    ints[K], ints[L], ints[RUN], ints[KAPPA], ints[POS] = k, l, run, kap, pos
    return code
