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
   block gets an exact top eigenpair (LAPACK ``dsyevr``), and every other block is *cleared*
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

import llvmlite.binding as llb
import numba
import numpy as np
from numba import types
from numba.extending import get_cython_function_address

# LAPACK's dsyevr (one selected eigenpair) from SciPy's bundled LAPACK, bound by symbol name so
# that the compiled functions can be cached on disk (a raw address could not).
llb.add_symbol(
    "robustlmi_dsyevr", get_cython_function_address("scipy.linalg.cython_lapack", "dsyevr")
)
_dsyevr = types.ExternalFunction("robustlmi_dsyevr", types.void(*([types.voidptr] * 21)))

_EPS = 2.220446049250313e-16  # machine epsilon of float64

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
    """H = W·xt, xt = (1, x), with W's non-empty rows grouped by their number of entries.

    ``fill`` = (rows, start, length, dstart, coef, col, acc): the rows of group g are
    ``rows[start[g]:start[g+1]]``, each with ``length[g]`` entries stored entry-major at
    ``dstart[g]`` (entry l of row r at ``dstart[g] + l·R_g + r``), columns in increasing
    order.  Each row is summed in the order of its columns, as a CSR product would, while the
    loops have fixed trip counts (no mispredicted row ends); empty rows of H stay 0.
    """
    rows, start, length, dstart, coef, col, acc = fill
    for g in range(length.size):
        o = start[g]
        R = start[g + 1] - o
        for r in range(R):
            acc[o + r] = 0.0
        for e in range(length[g]):
            d = dstart[g] + e * R
            for r in range(R):
                acc[o + r] += coef[d + r] * xt[col[d + r]]
    for i in range(rows.size):
        H[rows[i]] = acc[i]


@numba.njit(cache=True, fastmath={"reassoc", "contract"})
def _cholesky_pd(ybuf, y0, m, shift, L):
    """Whether shift·I − Y is positive definite, by Cholesky.

    Y is the m × m matrix in ybuf[y0:y0+m*m] of which only the upper triangle (row-major,
    q ≥ p) is read; L receives the factor (row-major lower triangle).  The inner products may
    be summed in any order and with fused multiply-adds: the backward-error bound that
    `_cleared` relies on holds for every order (and NaN still fails the test).
    """
    for j in range(m):
        d = shift - ybuf[y0 + j * m + j]
        for c in range(j):
            d -= L[j * m + c] * L[j * m + c]
        if not d > 0.0:  # also catches NaN
            return False
        d = math.sqrt(d)
        L[j * m + j] = d
        for i in range(j + 1, m):
            s = -ybuf[y0 + j * m + i]
            for c in range(j):
                s -= L[i * m + c] * L[j * m + c]
            L[i * m + j] = s / d
    return True


@numba.njit(cache=True)
def _cleared(ybuf, y0, m, level, L):
    """Prove λ_max(Y) < level by a Cholesky factorisation of (level − τ)·I − Y.

    If Cholesky completes on A = sI − Y, the computed factor is exact for A + E with
    ‖E‖₂ ≤ γ_{m+1}·trace(A)/(1 − γ_{m+1}) (Higham, *Accuracy and Stability*, Thm 10.3, with
    ‖|R|ᵀ|R|‖₂ ≤ ‖R‖_F² = trace(RᵀR)), so λ_max(Y) ≤ s + ‖E‖₂ + ε|s|.  With
    τ = 2(m + 2)·ε·(m|level| + Σ_p |Y_pp|) ≥ ‖E‖₂ + ε|s|, s = level − τ gives λ_max(Y) < level.
    A failure proves nothing; the caller then computes the eigenvalue.
    """
    trace_bound = m * abs(level)
    for p in range(m):
        trace_bound += abs(ybuf[y0 + p * m + p])
    tau = 2.0 * (m + 2) * _EPS * trace_bound
    return _cholesky_pd(ybuf, y0, m, level - tau, L)


@numba.njit(cache=True)
def top_eigenpair(ybuf, y0, m, v_out, v0, ws_a, ws_w, ws_work, ws_iwork, ws_int, ws_dbl, ws_chr,
                  ws_isuppz):
    """Largest eigenvalue of Y = ybuf[y0:y0+m*m] (m × m) by LAPACK dsyevr; its unit
    eigenvector goes to v_out[v0:v0+m].  Only the upper triangle of Y (row-major) is read:
    it is the lower triangle (``uplo = "L"``) of the same memory in LAPACK's column-major
    order.  Returns NaN if LAPACK fails."""
    for i in range(m * m):
        ws_a[i] = ybuf[y0 + i]
    ws_int[0] = m  # n
    ws_int[1] = m  # lda
    ws_int[2] = m  # il
    ws_int[3] = m  # iu
    ws_int[4] = 0  # m found
    ws_int[5] = m  # ldz
    ws_int[6] = ws_work.size
    ws_int[7] = ws_iwork.size
    ws_int[8] = 0  # info
    _dsyevr(ws_chr[0:].ctypes, ws_chr[1:].ctypes, ws_chr[2:].ctypes, ws_int[0:].ctypes,
            ws_a.ctypes, ws_int[1:].ctypes, ws_dbl[0:].ctypes, ws_dbl[1:].ctypes,
            ws_int[2:].ctypes, ws_int[3:].ctypes, ws_dbl[2:].ctypes, ws_int[4:].ctypes,
            ws_w.ctypes, v_out[v0:].ctypes, ws_int[5:].ctypes, ws_isuppz.ctypes,
            ws_work.ctypes, ws_int[6:].ctypes, ws_iwork.ctypes, ws_int[7:].ctypes,
            ws_int[8:].ctypes)
    if ws_int[8] != 0 or ws_int[4] != 1:
        return np.nan
    return ws_w[0]


def new_workspace(max_m: int) -> tuple:
    """Scratch arrays of `top_eigenpair` and the Cholesky test for blocks up to max_m."""
    return (
        np.empty(max_m * max_m),  # a (overwritten by LAPACK)
        np.empty(max_m),  # w
        np.empty(26 * max_m + 64),  # work
        np.empty(10 * max_m + 64, dtype=np.int32),  # iwork
        np.zeros(9, dtype=np.int32),  # integer arguments
        np.zeros(3),  # vl, vu, abstol (0: LAPACK's default tolerance)
        np.array([ord("V"), ord("I"), ord("L")], dtype=np.int8),  # jobz, range, uplo
        np.empty(2, dtype=np.int32),  # isuppz
        np.empty(max_m * max_m),  # Cholesky factor
    )


@numba.njit(cache=True)
def assemble(phi, H, hoff, sizes, yoff, ybuf, vbuf, voff, rq):
    """Y_b = Σ_j φ_j H_bj for every block b (upper triangle, row-major, into ybuf) and the
    Rayleigh quotient rq[b] = v_bᵀY_b v_b of the block's cached eigenvector."""
    nphi = phi.size
    for b in range(sizes.size):
        m = sizes[b]
        base = hoff[b]
        y0 = yoff[b]
        e = 0
        for p in range(m):
            for q in range(p, m):
                val = 0.0
                for j in range(nphi):
                    val += phi[j] * H[base + e * nphi + j]
                ybuf[y0 + p * m + q] = val
                e += 1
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
def max_eigenvalue(ybuf, sizes, yoff, voff, vbuf, rq, early, ws):
    """(λ̄, block, eigenpairs, Cholesky tests) over the assembled blocks, exactly.

    The maximising block's unit eigenvector is left in vbuf at voff[block].  ``early``:
    Remark 1's variant, the first block in index order with λ_max ≥ 0, if any (otherwise
    the maximum, as without it).
    """
    a, w, work, iwork, wi, wd, wc, isuppz, L = ws
    nb = sizes.size
    n_eig = 0
    n_chol = 0
    if early:
        for b in range(nb):
            m = sizes[b]
            n_chol += 1
            if _cleared(ybuf, yoff[b], m, 0.0, L):
                continue
            n_eig += 1
            lam_b = top_eigenpair(ybuf, yoff[b], m, vbuf, voff[b], a, w, work, iwork, wi, wd,
                                  wc, isuppz)
            if not np.isfinite(lam_b) or lam_b >= 0.0:
                return lam_b, b, n_eig, n_chol
    order = np.argsort(-rq)
    best = order[0]
    n_eig += 1
    lam = top_eigenpair(ybuf, yoff[best], sizes[best], vbuf, voff[best], a, w, work, iwork, wi,
                        wd, wc, isuppz)
    if not np.isfinite(lam):
        return lam, best, n_eig, n_chol
    for j in range(1, nb):
        b = order[j]
        m = sizes[b]
        if rq[b] < lam:
            n_chol += 1
            if _cleared(ybuf, yoff[b], m, lam, L):
                continue
        n_eig += 1
        lam_b = top_eigenpair(ybuf, yoff[b], m, vbuf, voff[b], a, w, work, iwork, wi, wd, wc,
                              isuppz)
        if not np.isfinite(lam_b):
            return lam_b, b, n_eig, n_chol
        if lam_b > lam or (lam_b == lam and b < best):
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
    Qg[:] = np.dot(Q, g)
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
            if not np.all(np.isfinite(x)):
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
            if not np.all(np.isfinite(x)):
                code = NONFINITE_X
                break
            fill_h(xt, fill, H)
        code = stop_code(run, kap, l, l_bar, k, max_iter)
        if code != CONTINUE or single:
            break
    ints[K], ints[L], ints[RUN], ints[KAPPA], ints[POS] = k, l, run, kap, pos
    return code
