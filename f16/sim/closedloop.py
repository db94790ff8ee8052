r"""Right-hand side of the gain-scheduled nonlinear closed loop, for `f16.sim.imex`.

::

    γ_cmd ─────────────────────────────────────────────────┐
                                                           ▼
    x = [V, α, q, θ, pow, h] ──► y = [V−V₀, q−q₀, γ−γ₀, γ_cmd] ──► LPV controller K(ρ)
        ▲                                                              │ ρ = (V ft/s, α deg)
        │        throttle = clip(δth₀ + u₁, 0, 1)                      │ u = C_k(ρ) x_k + D_k(ρ) y
        └── F-16 ◄── elevator δe (actuator state) ◄── a/(s+a) ◄── clip(δe₀ + u₂, ±25°)

Explicit states (non-stiff): ``[V, α, q, θ, pow, h, δe]`` — airframe and engine
(`f16.state_derivative`, one Δ per sample) and the elevator actuator
``δe' = a (clip(δe₀ + u₂) − δe)`` (optionally rate limited). Implicit states (stiff): the
controller's, ``x_k' = A_k(ρ) x_k + B_k(ρ) y``. Controller matrices are interpolated at every
stage from the *measured* ρ = (V, α) with `robustlmi.lpv.LPVController.interpolation_weights`
(ρ outside the hull of the grid is replaced by its projection onto the hull, and the row is
flagged in `ClosedLoop.hull_exits`). A feedthrough ``D_k`` is used when the controller
has one (attribute ``D``, shape (m, n_u, n_y)).

The implicit stage ``(I − hγ A_k(ρ)) x_k = r + hγ B_k(ρ) y`` and the output
``u = C_k(ρ) x_k + D_k(ρ) y`` are computed per sample by one compiled kernel
(`_solve_stage`) that interpolates the matrices and factors the stage matrix by LU with
partial pivoting, 32 samples at a time in SIMD lanes. Every lane runs the same IEEE operations
(no fast-math), so a sample's numbers do not depend on the batch it is in.

Each stage of the integrator is one compiled pass over the rows (`_implicit_pass`,
`_explicit_pass`), ``_CHUNK`` rows at a time: measurements, the controller kernel, the
limits, the plant's right-hand side (`f16.aircraft.plant_kernel.plant_row`, equal to
`f16.state_derivative`) and the actuator — no NumPy temporaries and no Python call per
piece. Only the interpolation weights (`robustlmi.lpv.LPVController.interpolation_weights`)
are computed before the pass, once per stage for all controllers on the same grid.

A rate-dependent controller (a design with a parameter-dependent Lyapunov function,
`robustlmi.lpv.LPVController.has_rate_terms`) uses ``A_k(ρ, ρ̇) = A_k(ρ) + Σ_i ρ̇_i
rate_A_i(ρ)``. With ``scheduling_rate="measured"`` (the default) ρ̇ = (V̇ [ft/s²], α̇ [deg/s])
is the airframe's own derivative at the stage's state — exact and available before the
controller's stage solve, because V̇ and α̇ depend on the state only (the throttle drives the
engine state, the elevator command the actuator state) — and the kernels interpolate the
stacked matrices ``[A; rate_A_V; rate_A_α]`` with the weights ``[w, w ρ̇_V, w ρ̇_α]`` (B_k,
C_k, D_k padded with zeros, which adds exact zeros). With ``"zero"`` the rate terms are
dropped (ρ̇ = 0: the frozen controller). Controllers without rate terms are unaffected.

A controller that holds a plant table (``controller.table``, a
`robustlmi.lpv.FormulaTable`: a design's closed form fed by the plant on a fine grid) is not
interpolated: at every stage its matrices are computed for each row from the table at the
row's ρ (projected onto the hull of the controller's grid, flagged in `ClosedLoop.hull_exits`)
and measured ρ̇ (clipped onto its rate box, flagged in `ClosedLoop.rate_exits`;
ρ̇ = 0 with ``"zero"``), and the same kernels then run with every row its own "grid point"
of weight one.

Several controllers are simulated in one batch: consecutive blocks of rows belong to one
controller each (`ClosedLoop` ``blocks``); the plant is evaluated for all rows at once.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from robustlmi.lpv import LPVController

from ..aircraft import aero
from ..aircraft.dynamics import ELEVATOR_LIMITS_DEG, THROTTLE_LIMITS
from ..aircraft.plant_kernel import MODEL_CODES, plant_row, plant_rows
from ..aircraft.trim import TrimResult
from ..aircraft.uncertainty import UNCERTAIN_COEFFICIENTS
from ..control.interconnection import Weights

__all__ = ["N_EXPLICIT", "SCHEDULING_RATES", "ClosedLoop"]

N_EXPLICIT = 7
"""Explicit states per sample: the six of `f16.state_derivative` and δe [deg]."""

SCHEDULING_RATES = ("measured", "zero")
"""What a rate-dependent controller is given as ρ̇ (see the module notes)."""

_LANES = 32  # samples factored together (SIMD lanes); a multiple of the vector width


@numba.njit(cache=True, error_model="numpy")
def _interpolate(q, idx, w, M, out):  # pragma: no cover - compiled
    """out = Σ_c w[q, c] M[idx[q, c]] for flattened matrices M (m, size), in order of c."""
    for k in range(out.size):
        out[k] = 0.0
    for c in range(w.shape[1]):
        wc = w[q, c]
        j = idx[q, c]
        for k in range(out.size):
            out[k] += wc * M[j, k]


@numba.njit(cache=True, error_model="numpy")
def _row_times(Mf, i, cols, v, q):  # pragma: no cover - compiled
    """Row i of the flattened matrix Mf (rows of length ``cols``) times v[q]."""
    acc = 0.0
    for j in range(cols):
        acc += Mf[i * cols + j] * v[q, j]
    return acc


@numba.njit(cache=True, error_model="numpy")
def _output_row(q, idx, w, C, D, n, z, y, u, tc, td):  # pragma: no cover - compiled
    """u[q] = C(w) z[q] + D(w) y[q] (flattened C (m, n_u·n), D (m, n_u·n_y) or (m, 0): none)."""
    _interpolate(q, idx, w, C, tc)
    if D.shape[1] == 0:
        for o in range(u.shape[1]):
            u[q, o] = _row_times(tc, o, n, z, q)
        return
    _interpolate(q, idx, w, D, td)
    for o in range(u.shape[1]):
        u[q, o] = _row_times(tc, o, n, z, q) + _row_times(td, o, y.shape[1], y, q)


@numba.njit(cache=True, error_model="numpy")
def _same_simplex(idx, q0, L):  # pragma: no cover - compiled
    """True when rows q0 … q0 + L − 1 combine the same grid points (in the same order)."""
    for s in range(1, L):
        for c in range(idx.shape[1]):
            if idx[q0 + s, c] != idx[q0, c]:
                return False
    return True


@numba.njit(cache=True, error_model="numpy", inline="always")
def _load_rows(q0, nl, idx, w, A, B, n, y, r, hg, M, b, ta, tb):  # pragma: no cover
    """Stage systems of rows q0 … q0 + nl − 1 into lanes 0 … nl − 1 (any grid points)."""
    ny = y.shape[1]
    for s in range(nl):
        q = q0 + s
        _interpolate(q, idx, w, A, ta)
        _interpolate(q, idx, w, B, tb)
        for k in range(n * n):
            M[k, s] = -hg * ta[k]
        for i in range(n):
            M[i * n + i, s] += 1.0
            b[i, s] = r[q, i] + hg * _row_times(tb, i, ny, y, q)


# C901: one compiled pass over the lanes, in the bit-for-bit order of the row path
@numba.njit(cache=True, error_model="numpy", inline="always")
def _load_block(q0, idx, w, A, B, n, y, r, hg, M, b, wl, yl, acc, by):  # pragma: no cover  # noqa: C901
    """As `_load_rows` for a full block whose rows share their grid points, vectorised
    over the lanes; every lane performs the same operations in the same order, so the
    numbers equal `_load_rows`'s bit for bit."""
    L, K, ny = M.shape[1], w.shape[1], y.shape[1]
    for c in range(K):
        for s in range(L):
            wl[c, s] = w[q0 + s, c]
    for j in range(ny):
        for s in range(L):
            yl[j, s] = y[q0 + s, j]
    if K == 3:  # triangles: the same sums written out, so that they stay in registers
        i0, i1, i2 = idx[q0, 0], idx[q0, 1], idx[q0, 2]
        w0, w1, w2 = wl[0], wl[1], wl[2]
        for k in range(n * n):
            a0, a1, a2 = A[i0, k], A[i1, k], A[i2, k]
            Mk = M[k]
            for s in range(L):
                Mk[s] = -hg * (((0.0 + w0[s] * a0) + w1[s] * a1) + w2[s] * a2)
    else:
        for k in range(n * n):
            for s in range(L):
                acc[s] = 0.0
            for c in range(K):
                a = A[idx[q0, c], k]
                for s in range(L):
                    acc[s] += wl[c, s] * a
            for s in range(L):
                M[k, s] = -hg * acc[s]
    for i in range(n):
        for s in range(L):
            M[i * n + i, s] += 1.0
            by[s] = 0.0
        for j in range(ny):
            for s in range(L):
                acc[s] = 0.0
            for c in range(K):
                a = B[idx[q0, c], i * ny + j]
                for s in range(L):
                    acc[s] += wl[c, s] * a
            for s in range(L):
                by[s] += acc[s] * yl[j, s]
        for s in range(L):
            b[i, s] = r[q0 + s, i] + hg * by[s]


# C901: one compiled pass over the lanes, in the bit-for-bit order of the row path
@numba.njit(cache=True, error_model="numpy", inline="always")
def _lu_solve(M, b, n, big, piv, f):  # pragma: no cover - compiled  # noqa: C901
    """Solve every lane's system M x = b in place (x in b): LU with partial pivoting (the
    first largest |pivot| of the column, as LAPACK's ``getrf``), all lanes at once."""
    L = M.shape[1]
    for j in range(n):
        jn = j * n
        for s in range(L):
            big[s] = abs(M[jn + j, s])
            piv[s] = j
        for i in range(j + 1, n):
            for s in range(L):  # branch-free, so that it vectorises over the lanes
                a = abs(M[i * n + j, s])
                larger = a > big[s]
                big[s] = a if larger else big[s]
                piv[s] = i if larger else piv[s]
        same = True
        for s in range(1, L):
            same = same and piv[s] == piv[0]
        if same:  # one pivot row for every lane: swap whole rows (the usual case)
            pn = piv[0] * n
            if pn != jn:
                for k in range(j, n):
                    for s in range(L):
                        t = M[pn + k, s]
                        M[pn + k, s] = M[jn + k, s]
                        M[jn + k, s] = t
                for s in range(L):
                    t = b[piv[0], s]
                    b[piv[0], s] = b[j, s]
                    b[j, s] = t
        else:
            for k in range(j, n):
                for s in range(L):
                    p = piv[s] * n + k
                    t = M[p, s]
                    M[p, s] = M[jn + k, s]
                    M[jn + k, s] = t
            for s in range(L):
                p = piv[s]
                t = b[p, s]
                b[p, s] = b[j, s]
                b[j, s] = t
        for i in range(j + 1, n):
            inn = i * n
            for s in range(L):
                f[s] = M[inn + j, s] / M[jn + j, s]
            for k in range(j + 1, n):
                for s in range(L):
                    M[inn + k, s] -= f[s] * M[jn + k, s]
            for s in range(L):
                b[i, s] -= f[s] * b[j, s]
    for i in range(n - 1, -1, -1):
        for k in range(i + 1, n):
            for s in range(L):
                b[i, s] -= M[i * n + k, s] * b[k, s]
        for s in range(L):
            b[i, s] /= M[i * n + i, s]


# C901: one compiled pass over the lanes, in the bit-for-bit order of the row path
@numba.njit(cache=True, error_model="numpy")
def _output_block(q0, idx, C, D, n, b, wl, yl, u, acc, cz, dy):  # pragma: no cover  # noqa: C901
    """u of a full block whose rows share their grid points (x_k in the lanes of ``b``),
    vectorised over the lanes, bit for bit equal to `_output_row`."""
    L, K = b.shape[1], wl.shape[0]
    ny = yl.shape[0]
    for o in range(u.shape[1]):
        for s in range(L):
            cz[s] = 0.0
            dy[s] = 0.0
        for i in range(n):
            for s in range(L):
                acc[s] = 0.0
            for c in range(K):
                a = C[idx[q0, c], o * n + i]
                for s in range(L):
                    acc[s] += wl[c, s] * a
            for s in range(L):
                cz[s] += acc[s] * b[i, s]
        if D.shape[1] == 0:
            for s in range(L):
                u[q0 + s, o] = cz[s]
            continue
        for j in range(ny):
            for s in range(L):
                acc[s] = 0.0
            for c in range(K):
                a = D[idx[q0, c], o * ny + j]
                for s in range(L):
                    acc[s] += wl[c, s] * a
            for s in range(L):
                dy[s] += acc[s] * yl[j, s]
        for s in range(L):
            u[q0 + s, o] = cz[s] + dy[s]


# The two stage functions are compiled on their own, their helpers inlined into them at
# numba IR level: inlining the stages too into their passes took about 8 % more compile
# time (numba's inliner copies a callee block by block, each copy with the whole scope).
@numba.njit(cache=True, error_model="numpy")
def _solve_stage(idx, w, A, B, C, D, n, y, r, hg, z, u):  # pragma: no cover - compiled
    """For every row q, with M(w) = Σ_c w[q, c] M[idx[q, c]] (M = A, B, C, D flattened):

    z[q] = (I − hg A(w))⁻¹ (r[q] + hg B(w) y[q]),   u[q] = C(w) z[q] + D(w) y[q],

    ``_LANES`` rows at a time, one per SIMD lane (`_lu_solve`). A full block of rows
    that share their grid points (the usual case: the samples of a campaign stay close) is
    loaded and read out vectorised; any other block row by row — the same numbers either way.
    """
    Q, K = w.shape
    ny, nu = y.shape[1], u.shape[1]
    L = _LANES
    M = np.empty((n * n, L))
    b = np.empty((n, L))
    big, f, acc, cz, dy = np.empty(L), np.empty(L), np.empty(L), np.empty(L), np.empty(L)
    piv = np.empty(L, dtype=np.int64)
    wl, yl = np.empty((K, L)), np.empty((ny, L))
    ta, tb = np.empty(n * n), np.empty(n * ny)
    tc, td = np.empty(nu * n), np.empty(D.shape[1])
    for q0 in range(0, Q, L):
        nl = min(L, Q - q0)
        block = nl == L and _same_simplex(idx, q0, L)
        if block:
            _load_block(q0, idx, w, A, B, n, y, r, hg, M, b, wl, yl, acc, cz)
        else:
            _load_rows(q0, nl, idx, w, A, B, n, y, r, hg, M, b, ta, tb)
            for s in range(nl, L):  # idle lanes solve the identity
                for k in range(n * n):
                    M[k, s] = 0.0
                for i in range(n):
                    M[i * n + i, s] = 1.0
                    b[i, s] = 0.0
        _lu_solve(M, b, n, big, piv, f)
        for s in range(nl):
            for i in range(n):
                z[q0 + s, i] = b[i, s]
        if block:
            _output_block(q0, idx, C, D, n, b, wl, yl, u, acc, cz, dy)
        else:
            for s in range(nl):
                _output_row(q0 + s, idx, w, C, D, n, z, y, u, tc, td)


# C901: one compiled pass over the lanes, in the bit-for-bit order of the row path
@numba.njit(cache=True, error_model="numpy", inline="always")
def _rhs_block(q0, idx, w, A, B, n, zk, y, fz, wl, yl, zl, acc, fa, fb):  # pragma: no cover  # noqa: C901
    """fz of a full block whose rows share their grid points, vectorised over the lanes, bit
    for bit equal to the row path of `_rhs_stage` (same products, same order); leaves
    the block's weights, measurements and states in ``wl``, ``yl``, ``zl``."""
    L, K, ny = zl.shape[1], w.shape[1], y.shape[1]
    for c in range(K):
        for s in range(L):
            wl[c, s] = w[q0 + s, c]
    for j in range(ny):
        for s in range(L):
            yl[j, s] = y[q0 + s, j]
    for j in range(n):
        for s in range(L):
            zl[j, s] = zk[q0 + s, j]
    for i in range(n):
        for s in range(L):
            fa[s] = 0.0
            fb[s] = 0.0
        if K == 3:  # as in _load_block
            i0, i1, i2 = idx[q0, 0], idx[q0, 1], idx[q0, 2]
            w0, w1, w2 = wl[0], wl[1], wl[2]
            for j in range(n):
                k = i * n + j
                a0, a1, a2 = A[i0, k], A[i1, k], A[i2, k]
                zj = zl[j]
                for s in range(L):
                    fa[s] += (((0.0 + w0[s] * a0) + w1[s] * a1) + w2[s] * a2) * zj[s]
        else:
            for j in range(n):
                for s in range(L):
                    acc[s] = 0.0
                for c in range(K):
                    a = A[idx[q0, c], i * n + j]
                    for s in range(L):
                        acc[s] += wl[c, s] * a
                for s in range(L):
                    fa[s] += acc[s] * zl[j, s]
        for j in range(ny):
            for s in range(L):
                acc[s] = 0.0
            for c in range(K):
                a = B[idx[q0, c], i * ny + j]
                for s in range(L):
                    acc[s] += wl[c, s] * a
            for s in range(L):
                fb[s] += acc[s] * yl[j, s]
        for s in range(L):
            fz[q0 + s, i] = fa[s] + fb[s]


@numba.njit(cache=True, error_model="numpy")
def _rhs_stage(idx, w, A, B, C, D, n, zk, y, fz, u):  # pragma: no cover - compiled
    """fz[q] = A(w) zk[q] + B(w) y[q] and u[q] = C(w) zk[q] + D(w) y[q] for every row;
    full blocks of ``_LANES`` rows on the same grid points vectorised over the lanes
    (`_rhs_block`, `_output_block`), other rows one by one — the same numbers."""
    Q, K = w.shape
    ny, nu = y.shape[1], u.shape[1]
    L = _LANES
    ta, tb = np.empty(n * n), np.empty(n * ny)
    tc, td = np.empty(nu * n), np.empty(D.shape[1])
    wl, yl, zl = np.empty((K, L)), np.empty((ny, L)), np.empty((n, L))
    acc, fa, fb, cz, dy = np.empty(L), np.empty(L), np.empty(L), np.empty(L), np.empty(L)
    for q0 in range(0, Q, L):
        nl = min(L, Q - q0)
        if nl == L and _same_simplex(idx, q0, L):
            _rhs_block(q0, idx, w, A, B, n, zk, y, fz, wl, yl, zl, acc, fa, fb)
            _output_block(q0, idx, C, D, n, zl, wl, yl, u, acc, cz, dy)
            continue
        for q in range(q0, q0 + nl):
            _interpolate(q, idx, w, A, ta)
            _interpolate(q, idx, w, B, tb)
            for i in range(n):
                fz[q, i] = _row_times(ta, i, n, zk, q) + _row_times(tb, i, ny, y, q)
            _output_row(q, idx, w, C, D, n, zk, y, u, tc, td)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _output(idx, w, C, D, n, zk, y, u):  # pragma: no cover - compiled
    """u[q] = C(w) zk[q] + D(w) y[q] for every row."""
    tc, td = np.empty(u.shape[1] * n), np.empty(D.shape[1])
    for q in range(w.shape[0]):
        _output_row(q, idx, w, C, D, n, zk, y, u, tc, td)


_THR_LO, _THR_HI = THROTTLE_LIMITS
_DE_LO, _DE_HI = ELEVATOR_LIMITS_DEG


@numba.njit(cache=True, error_model="numpy")
def _clamp(v, lo, hi):  # pragma: no cover - compiled
    """``min(max(v, lo), hi)`` with NaN kept (as `_limit`)."""
    if v < lo:
        v = lo
    if v > hi:
        v = hi
    return v


@numba.njit(cache=True, error_model="numpy")
def _explicit_rows(x, u, delta, thr0, de0, a, rate, xcg, model, f):  # pragma: no cover
    """Airframe, engine and actuator derivatives f (Q, 7) of every row, from the controller
    output u (Q, 2): the limits of `ClosedLoop.actuation`, the plant
    (`f16.aircraft.plant_kernel.plant_row`) and ``δe' = a (cmd − δe)``, limited to ±rate
    (``inf``: no rate limit)."""
    for r in range(x.shape[0]):
        thr = _clamp(thr0 + u[r, 0], _THR_LO, _THR_HI)
        cmd = _clamp(de0 + u[r, 1], _DE_LO, _DE_HI)
        xa = x[r, 6]
        plant_row(x, thr, _clamp(xa, _DE_LO, _DE_HI), delta, r, xcg, model, f)
        f[r, 6] = _clamp(a * (cmd - xa), -rate, rate)


_CHUNK = 8 * _LANES  # rows per pass of the fused stage kernels (a multiple of the lanes)


@numba.njit(cache=True, error_model="numpy")
def _measure_rows(x, ref, cmd, y):  # pragma: no cover - compiled
    """y = [V − V₀, q − q₀, (θ − α) − γ₀, γ_cmd] of every row (ref = (V₀, q₀, γ₀))."""
    v0, q0, g0 = ref
    for r in range(x.shape[0]):
        y[r, 0] = x[r, 0] - v0
        y[r, 1] = x[r, 2] - q0
        y[r, 2] = (x[r, 3] - x[r, 1]) - g0
        y[r, 3] = cmd


@numba.njit(cache=True, error_model="numpy")
def _implicit_pass(idx, w, A, B, C, D, n, x, r, hg, cmd, ref, delta, act, z, f):  # pragma: no cover
    """The implicit stage of every row: measurements, the controller's stage solve
    (`_solve_stage`) and the explicit derivatives (`_explicit_rows`) at its
    output, ``_CHUNK`` rows at a time so that a chunk's data stays in cache. ``act`` =
    (throttle₀, δe₀, a, rate, x_cg, model code)."""
    Q = x.shape[0]
    y = np.empty((Q, 4))
    u = np.empty((Q, 2))
    thr0, de0, a, rate, xcg, model = act
    for c0 in range(0, Q, _CHUNK):
        c1 = min(Q, c0 + _CHUNK)
        _measure_rows(x[c0:c1], ref, cmd, y[c0:c1])
        _solve_stage(idx[c0:c1], w[c0:c1], A, B, C, D, n, y[c0:c1], r[c0:c1], hg, z[c0:c1],
                     u[c0:c1])
        _explicit_rows(x[c0:c1], u[c0:c1], delta[c0:c1], thr0, de0, a, rate, xcg, model,
                       f[c0:c1])


@numba.njit(cache=True, error_model="numpy")
def _explicit_pass(idx, w, A, B, C, D, n, x, zk, cmd, ref, delta, act, fz, f):  # pragma: no cover
    """The explicit (first) stage of every row: measurements, the controller's derivatives
    and output (`_rhs_stage`) and the explicit derivatives, chunk by chunk."""
    Q = x.shape[0]
    y = np.empty((Q, 4))
    u = np.empty((Q, 2))
    thr0, de0, a, rate, xcg, model = act
    for c0 in range(0, Q, _CHUNK):
        c1 = min(Q, c0 + _CHUNK)
        _measure_rows(x[c0:c1], ref, cmd, y[c0:c1])
        _rhs_stage(idx[c0:c1], w[c0:c1], A, B, C, D, n, zk[c0:c1], y[c0:c1], fz[c0:c1],
                   u[c0:c1])
        _explicit_rows(x[c0:c1], u[c0:c1], delta[c0:c1], thr0, de0, a, rate, xcg, model,
                       f[c0:c1])


@numba.njit(cache=True, error_model="numpy")
def _output_pass(idx, w, C, D, n, x, zk, cmd, ref, u):  # pragma: no cover - compiled
    """u = C(w) zk + D(w) y of every row, y measured from x."""
    y = np.empty((x.shape[0], 4))
    _measure_rows(x, ref, cmd, y)
    _output(idx, w, C, D, n, zk, y, u)


ENTRY_KERNELS = (_output_pass, _explicit_pass, _implicit_pass)
"""The compiled passes (numba dispatchers) `ClosedLoop` calls from Python: what
`f16.sim.precompile`'s warmer compiles."""


def _limit(v: np.ndarray, bounds: tuple[float, float]) -> np.ndarray:
    """``numpy.clip(v, *bounds)`` (same values, NaN kept) without its per-call overhead."""
    return np.minimum(np.maximum(v, bounds[0]), bounds[1])


def _flat_feedthrough(controller: LPVController) -> np.ndarray:
    """The controller's D_k flattened to (m, n_u·n_y); (m, 0) when it has none."""
    D = getattr(controller, "D", None)
    m = controller.A.shape[0]
    if D is None:
        return np.zeros((m, 0))
    return np.ascontiguousarray(D, dtype=float).reshape(m, -1)


def _kernel_data(controller: LPVController, with_rate: bool) -> tuple[np.ndarray, ...]:
    """Flattened (m, rows·cols) A_k, B_k, C_k, D_k for the kernels; ``with_rate``: A stacked
    with the rate terms, ``[A; rate_A_1; …; rate_A_s]`` (m (s + 1) rows), and B, C, D padded
    with zero rows to match."""
    mats = [np.ascontiguousarray(M).reshape(M.shape[0], -1)
            for M in (controller.A, controller.B, controller.C)]
    mats.append(_flat_feedthrough(controller))
    if not with_rate:
        return tuple(mats)
    s = controller.rate_A.shape[1]
    rate = [np.ascontiguousarray(controller.rate_A[:, i]).reshape(mats[0].shape) for i in range(s)]
    pad = [np.vstack([M, np.zeros((s * M.shape[0], M.shape[1]))]) for M in mats[1:]]
    return (np.vstack([mats[0], *rate]), *pad)


class ClosedLoop:
    """Closed-loop right-hand side in the form `f16.sim.imex.IMEXProblem` asks for.

    Rows of the batch are samples, in consecutive blocks of ``blocks[c]`` rows per controller c. The
    stage functions take the command γ_cmd [rad] (held over the step) as their extra
    argument. Before stepping a subset of the rows (the others frozen), call `select`.

    Parameters
    ----------
    controllers : sequence of robustlmi.lpv.LPVController
        On (V ft/s, α deg), with the weighted plant's 4 measurements and 2 controls.
    blocks : sequence of int
        Number of rows of each controller.
    delta : ndarray (N, p)
        Uncertainty factors of every row, as `f16.state_derivative` takes them.
    op : TrimResult
        The trim: initial state and the origin of the measurements and controls.
    weights : f16.control.interconnection.Weights
        Source of the actuator bandwidth.
    xcg : float
        Centre of gravity [fraction of c̄].
    model : str
        Aerodynamic model.
    elevator_rate_limit : float or None
        Actuator rate limit [deg/s].
    scheduling_rate : {"measured", "zero"}
        ρ̇ given to rate-dependent controllers (see the module notes).

    Attributes
    ----------
    rate_exits : ndarray (n_selected,) of bool
        ρ̇ lay outside a rate-dependent controller's rate box at some stage since the flags
        were cleared (it was clipped onto the box).
    hull_exits : ndarray (n_selected,) of bool
        Rows whose ρ was projected onto the hull at a stage since it was last cleared.
    n_z : int
        Controller states per row (the largest order; smaller ones are padded with zeros).
    """

    def __init__(
        self,
        controllers: Sequence[LPVController],
        blocks: Sequence[int],
        delta: np.ndarray,
        op: TrimResult,
        weights: Weights,
        xcg: float,
        model: str,
        elevator_rate_limit: float | None,
        scheduling_rate: str = "measured",
    ) -> None:
        self.controllers = list(controllers)
        # controllers given the measured ρ̇ (their kernel data carry the rate terms)
        self.rated = [scheduling_rate == "measured" and k.has_rate_terms
                      for k in self.controllers]
        # controllers computed at every stage from a plant table (formula kernel, see the
        # module notes) instead of interpolated
        self.tables = [getattr(k, "table", None) for k in self.controllers]
        self.data = [None if t is not None else _kernel_data(k, r) for k, r, t in
                     zip(self.controllers, self.rated, self.tables, strict=True)]
        self.orders = [k.n_k for k in self.controllers]
        # controllers on the same grid share one interpolation call per stage (the weights
        # of a row do not depend on the other rows)
        first = self.controllers[0]
        self.shared_grid = all(np.array_equal(k.points, first.points) for k in self.controllers)
        self.n_z = max(k.n_k for k in self.controllers)
        self.starts = np.concatenate([[0], np.cumsum(blocks)]).astype(int)
        self.delta_all = np.asarray(delta, dtype=float)
        self.op = op
        self.x0 = op.x
        self.gamma0 = op.theta - op.alpha
        self.a = weights.actuator_bandwidth
        self.xcg = xcg
        self.model = aero.check_model(model)
        self.rate = elevator_rate_limit
        self._ref = (float(self.x0[0]), float(self.x0[2]), float(self.gamma0))
        self._act = (float(op.throttle), float(op.elevator), float(self.a),
                     np.inf if elevator_rate_limit is None else float(elevator_rate_limit),
                     float(xcg), MODEL_CODES[self.model])
        self.select(np.arange(self.starts[-1]))

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Explicit (N, 7) and implicit (N, n_z) states at the trim, controller at rest."""
        n = self.starts[-1]
        x = np.empty((n, N_EXPLICIT))
        x[:, :6] = self.op.x
        x[:, 6] = self.op.elevator
        return x, np.zeros((n, self.n_z))  # equilibrium with y = 0

    def select(self, rows: np.ndarray) -> None:
        """Restrict the stage functions to ``rows`` (sorted indices of the full batch)."""
        rows = np.asarray(rows)
        self.delta = self.delta_all[rows]
        cut = np.searchsorted(rows, self.starts)
        self.groups = [
            (c, slice(int(cut[c]), int(cut[c + 1])))
            for c in range(len(self.controllers)) if cut[c + 1] > cut[c]
        ]
        self.hull_exits = np.zeros(rows.size, dtype=bool)
        self.rate_exits = np.zeros(rows.size, dtype=bool)

    # ---- pieces ---------------------------------------------------------------------------

    def measure(self, x: np.ndarray, cmd: float) -> np.ndarray:
        """Measurements y (ft/s, rad/s, rad, rad) of the weighted plant, shape (N, 4)."""
        y = np.empty((x.shape[0], 4))
        _measure_rows(x, self._ref, float(cmd), y)
        return y

    def actuation(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Throttle [-] and total elevator command [deg] after the limits, from u."""
        thr = _limit(self.op.throttle + u[:, 0], THROTTLE_LIMITS)
        cmd = _limit(self.op.elevator + u[:, 1], ELEVATOR_LIMITS_DEG)
        return thr, cmd

    def _weights(self, c: int, x: np.ndarray, rows: slice):
        rho = np.empty((x[rows].shape[0], 2))
        rho[:, 0] = x[rows, 0]
        np.degrees(x[rows, 1], out=rho[:, 1])
        if not np.isfinite(rho).all():  # a row going non-finite: any ρ will do, it is dropped
            rho[~np.all(np.isfinite(rho), axis=1)] = self.controllers[c].points[0]
        idx, w, out = self.controllers[c].interpolation_weights(
            rho, clip=True, return_outside=True
        )
        self.hull_exits[rows] |= out
        return idx, w

    def _stage_weights(self, x: np.ndarray):
        """``(c, rows, idx, w, data)`` of every controller group at the rows' ρ (one
        interpolation call for all groups when the controllers share their grid); extended
        with the measured ρ̇ for the rate-dependent groups (`_with_rate`). A controller
        with a plant table gets its matrices computed at each row's ρ (`_table_group`)."""
        plain = [(c, rows) for c, rows in self.groups if self.tables[c] is None]
        if self.shared_grid and len(plain) > 1:
            idx, w = self._weights(plain[0][0], x, slice(None))
            groups = [(c, rows, idx[rows], w[rows]) for c, rows in plain]
        else:
            groups = [(c, rows, *self._weights(c, x, rows)) for c, rows in plain]
        out = [(c, rows, *self._with_rate(c, x, rows, idx, w), self.data[c]) if self.rated[c]
               else (c, rows, idx, w, self.data[c]) for c, rows, idx, w in groups]
        out += [self._table_group(c, x, rows) for c, rows in self.groups
                if self.tables[c] is not None]
        return out

    def _table_group(self, c: int, x: np.ndarray, rows: slice):
        """The group of controller c with its matrices computed at every row's ρ from
        its plant table (`robustlmi.lpv.FormulaTable`): ρ projected onto the hull of
        the controller's grid (flagged in `hull_exits`), ρ̇ measured and clipped onto the
        rate box (flagged in `rate_exits`) when rated; then each row is its own "grid
        point" of weight one for the kernels."""
        k = self.controllers[c]
        rho = np.empty((x[rows].shape[0], 2))
        rho[:, 0] = x[rows, 0]
        np.degrees(x[rows, 1], out=rho[:, 1])
        bad = ~np.all(np.isfinite(rho), axis=1)
        rho[bad] = k.points[0]  # a row going non-finite: any ρ will do, it is dropped
        rho, out = k.project(rho)
        self.hull_exits[rows] |= out
        rate = None
        if self.rated[c]:
            rate = self.rho_dot(x, rows)
            rate[bad] = 0.0
            box = k.rate_bounds
            if box is not None:
                self.rate_exits[rows] |= np.any((rate < box[:, 0]) | (rate > box[:, 1]), axis=1)
                rate = np.clip(rate, box[:, 0], box[:, 1])
        A, B, C, D = self.tables[c].matrices_batch(rho, rate)
        n = rho.shape[0]
        data = tuple(np.ascontiguousarray(M.reshape(n, -1)) for M in (A, B, C, D))
        return (c, rows, np.arange(n, dtype=np.int64)[:, None], np.ones((n, 1)), data)

    def rho_dot(self, x: np.ndarray, rows: slice = slice(None)) -> np.ndarray:
        """ρ̇ = (V̇ [ft/s²], α̇ [deg/s]) of the rows at the explicit states x (N, 7): the
        airframe's derivative, which does not depend on the controls (see the module notes)."""
        xr = x[rows]
        u = np.empty((xr.shape[0], 2))
        u[:, 0] = self.op.throttle  # any throttle: it drives only the engine state
        u[:, 1] = _limit(xr[:, 6], ELEVATOR_LIMITS_DEG)
        f = np.empty((xr.shape[0], 6))
        plant_rows(xr, u, self.delta[rows], self.xcg, MODEL_CODES[self.model], f)
        out = np.empty((xr.shape[0], 2))
        out[:, 0] = f[:, 0]
        np.degrees(f[:, 1], out=out[:, 1])
        return out

    def _with_rate(self, c: int, x: np.ndarray, rows: slice, idx: np.ndarray, w: np.ndarray):
        """Weights ``[w, w ρ̇_1, …]`` on the points ``[idx, idx + m, …]`` of the stacked
        kernel data of `_kernel_data`. A ρ̇ outside the controller's rate box
        (``controller.rate_bounds``) is clipped onto it and flagged in `rate_exits`."""
        rd = self.rho_dot(x, rows)
        box = self.controllers[c].rate_bounds
        if box is not None:
            self.rate_exits[rows] |= np.any((rd < box[:, 0]) | (rd > box[:, 1]), axis=1)
            rd = np.clip(rd, box[:, 0], box[:, 1])
        m = self.controllers[c].A.shape[0]
        s = rd.shape[1]
        idx_x = np.concatenate([idx + i * m for i in range(s + 1)], axis=1)
        w_x = np.concatenate([w, *(w * rd[:, i : i + 1] for i in range(s))], axis=1)
        return np.ascontiguousarray(idx_x), np.ascontiguousarray(w_x)

    def _columns(self, arr: np.ndarray, rows: slice, nk: int) -> np.ndarray:
        """The first nk columns of ``arr[rows]``, contiguous (a view when nk is the width)."""
        return arr[rows] if nk == arr.shape[1] else np.ascontiguousarray(arr[rows, :nk])

    # ---- the IMEXProblem interface ----------------------------------------------------------

    def output(self, x: np.ndarray, z: np.ndarray, cmd: float) -> np.ndarray:
        """Controller output u = C_k x_k + D_k y, shape (N, 2) (deviation from the trim)."""
        u = np.empty((x.shape[0], 2))
        for c, rows, idx, w, data in self._stage_weights(x):
            _, _, C, D = data
            nk = self.orders[c]
            _output_pass(idx, w, C, D, nk, x[rows], self._columns(z, rows, nk), float(cmd),
                         self._ref, u[rows])
        return u

    def explicit_stage(self, t: float, x: np.ndarray, z: np.ndarray, cmd: float):
        """Both derivatives at known states (the first stage of a step)."""
        fz = np.zeros_like(z)  # padding columns of lower-order controllers stay zero
        f = np.empty_like(x)
        for c, rows, idx, w, data in self._stage_weights(x):
            nk = self.orders[c]
            fc = fz[rows] if nk == z.shape[1] else np.empty((idx.shape[0], nk))
            _explicit_pass(idx, w, *data, nk, x[rows], self._columns(z, rows, nk),
                           float(cmd), self._ref, self.delta[rows], self._act, fc, f[rows])
            if nk != z.shape[1]:
                fz[rows, :nk] = fc
        return f, fz

    def implicit_stage(self, t: float, x: np.ndarray, r: np.ndarray, hg: float, cmd: float):
        """Controller states solving the stage equation, and the explicit derivatives."""
        z = np.zeros_like(r)
        f = np.empty_like(x)
        for c, rows, idx, w, data in self._stage_weights(x):
            nk = self.orders[c]
            zc = z[rows] if nk == r.shape[1] else np.empty((idx.shape[0], nk))
            _implicit_pass(idx, w, *data, nk, x[rows], self._columns(r, rows, nk),
                           float(hg), float(cmd), self._ref, self.delta[rows], self._act, zc,
                           f[rows])
            if nk != r.shape[1]:
                z[rows, :nk] = zc
        return z, f

    def rhs(self, state: np.ndarray, cmd: float) -> np.ndarray:
        """Derivative of one sample's ``[x (7), x_k]`` (for `scipy.integrate.solve_ivp`)."""
        x = state[None, :N_EXPLICIT]
        z = state[None, N_EXPLICIT:]
        fx, fz = self.explicit_stage(0.0, x, z, cmd)
        return np.concatenate([fx[0], fz[0]])


def delta_cmq(cmq: np.ndarray) -> np.ndarray:
    """Uncertainty factors (N, len(UNCERTAIN_COEFFICIENTS)) with Cmq multiplied by
    ``1 + cmq`` and every other factor nominal (the order `f16.state_derivative` takes
    without conversion)."""
    delta = np.zeros((cmq.size, len(UNCERTAIN_COEFFICIENTS)))
    delta[:, UNCERTAIN_COEFFICIENTS.index("Cmq")] = cmq
    return delta
