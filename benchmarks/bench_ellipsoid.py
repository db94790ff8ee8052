"""Speed of the ellipsoid iteration and of Monte Carlo, on a problem of the F-16's size.

The synthetic problem has the shape of the paper's section III: two symmetric
10×10 decision matrices R and S (n = 110), ten "grid points" each giving one
bounded-real LMI in R and one in S (blocks of 15-20 rows), and the coupling
LMI [[R, I], [I, S]] ≻ 0 (20 rows): 21 blocks.  One uncertain scalar Δ ~ U(-1, 1)
enters every grid point's A matrix affinely, like Cmq in the F-16 model.  The
performance level γ is fixed a little above the nominal minimum, so the nominal
solution is only partly robust and the ellipsoid, started at x = 0 (where the
coupling block has λ̄ = 1), updates on most iterations.

Part 1 runs :func:`robustlmi.ellipsoid` for a fixed number of iterations and,
on the same Δ sequence, plain reference implementations of Remarks 1-2:

* ``loop``: the literal recipe.  Every iteration rebuilds the per-variable
  matrices F_i(Δ) = F_i0 + Δ F_i1 and F(x, Δ) = F_0(Δ) + Σ_i x_i F_i(Δ) block by
  block in Python loops, takes the full ``eigh`` of every block, and forms the
  subgradient (9) by the loop g_i = vᵀ F_i(Δ) v over i.
* ``vectorized``: the same algorithm written with whole-array NumPy operations
  (``tensordot`` for the sums, ``einsum`` for the subgradient), still with a
  full ``eigh`` of every block and nothing cached between iterations.

Both use the updates (7)-(8) and must reproduce the project's centres.

Part 2 estimates the probability of feasibility of one fixed x (the nominal
solution) on 10,000 common samples with :func:`robustlmi.probability_of_feasibility`
and with a per-sample Python loop of ``np.linalg.eigvalsh`` over the blocks.

The script also times two candidate speed-ups that live only in this file (the
library is not modified): a sparse stacked coefficient matrix for the H(x)
rebuild the ellipsoid does after every update, and a batched Cholesky sign test
for Monte Carlo.  Run ``python benchmarks/bench_ellipsoid.py --help``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

import robustlmi as rl

NX = 10  # order of R and S
N_GRID = 10  # grid points: 2 blocks each, plus the coupling block = 21 blocks


# ---------------------------------------------------------------------------- problem
@dataclass
class GridPoint:
    """Random plant data of one grid point (A(Δ) = A0 + Δ·A1)."""

    A0: np.ndarray
    A1: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def make_plants(rng: np.random.Generator, n_grid: int = N_GRID, nx: int = NX) -> list[GridPoint]:
    """Random LPV-like plants that share a quadratic Lyapunov matrix.

    A0 = -I + K/2 + 0.05·N with one skew-symmetric K for all points (so the
    points resemble each other, as trim points of one aircraft do), and Δ moves
    row 3 of A (the "pitch damping" row) by up to ±0.5.
    """
    K = rng.normal(size=(nx, nx))
    K = K - K.T
    plants = []
    for _ in range(n_grid):
        nz = int(rng.integers(2, 6))
        nw = int(rng.integers(3, 6))  # block sizes nx + nz + nw in 15..20
        A0 = -np.eye(nx) + 0.5 * K + 0.05 * rng.normal(size=(nx, nx))
        A1 = np.zeros((nx, nx))
        A1[2, :] = 0.1 * rng.normal(size=nx)
        A1[2, 2] = 0.5
        B = 0.5 * rng.normal(size=(nx, nw))
        C = 0.5 * rng.normal(size=(nz, nx))
        D = 0.1 * rng.normal(size=(nz, nw))
        plants.append(GridPoint(A0, A1, B, C, D))
    return plants


def make_variables(nx: int = NX) -> tuple[cp.Variable, cp.Variable]:
    """R and S: two symmetric nx×nx Variables (x = (svec R, svec S), n = nx(nx+1))."""
    return (cp.Variable((nx, nx), symmetric=True, name="R"),
            cp.Variable((nx, nx), symmetric=True, name="S"))


def make_blocks(plants: list[GridPoint], R, S, delta, gamma) -> list:
    """Bounded-real LMIs in R and in S at every grid point, and [[R, I], [I, S]] ≻ 0."""
    blocks = []
    for g in plants:
        nx, nw = g.B.shape
        nz = g.C.shape[0]
        A = g.A0 + delta * g.A1
        AR = A @ R
        SA = S @ A
        Iz, Iw = np.eye(nz), np.eye(nw)
        blocks.append(cp.bmat([[AR + AR.T, R @ g.C.T, g.B],
                               [g.C @ R, -gamma * Iz, g.D],
                               [g.B.T, g.D.T, -gamma * Iw]]) << 0)
        blocks.append(cp.bmat([[SA + SA.T, S @ g.B, g.C.T],
                               [g.B.T @ S, -gamma * Iw, g.D.T],
                               [g.C, g.D, -gamma * Iz]]) << 0)
    nx = plants[0].A0.shape[0]
    blocks.append(cp.bmat([[R, np.eye(nx)], [np.eye(nx), S]]) >> 0)
    return blocks


def nominal_gamma(plants: list[GridPoint], margin: float = rl.DEFAULT_MARGIN) -> float:
    """Minimum γ of the nominal (Δ = 0) LMIs, by one Clarabel SDP (to ~1e-6 relative)."""
    R, S = make_variables()
    gamma = cp.Variable(name="gamma")
    cons = []
    for c in make_blocks(plants, R, S, 0.0, gamma):
        expr = c.args[0]  # constraint is expr ⪰ 0
        m = expr.shape[0]
        cons.append(expr >> margin * np.eye(m))
    prob = cp.Problem(cp.Minimize(gamma), cons)
    with warnings.catch_warnings():  # often optimal_inaccurate; γ only sets the scale
        warnings.simplefilter("ignore", UserWarning)
        prob.solve(solver=cp.CLARABEL)
    if prob.status not in ("optimal", "optimal_inaccurate"):
        raise RuntimeError(f"nominal min γ SDP: {prob.status}")
    return float(gamma.value)


def build_problem(seed: int, gamma_factor: float) -> tuple[rl.RobustLMI, rl.AffineLMI, dict]:
    """The benchmark's RobustLMI, its compiled data and a dict of γ, nominal γ, compile time."""
    rng = np.random.default_rng(seed)
    plants = make_plants(rng)
    gamma_nom = nominal_gamma(plants)
    gamma = gamma_factor * gamma_nom
    delta = cp.Parameter(name="delta")
    R, S = make_variables()
    problem = rl.RobustLMI(make_blocks(plants, R, S, delta, gamma),
                           {delta: rl.Uniform(-1.0, 1.0)})
    t0 = time.perf_counter()
    aff = problem.compile()
    info = {"gamma": gamma, "gamma_nominal": gamma_nom, "compile_s": time.perf_counter() - t0}
    return problem, aff, info


# ------------------------------------------------------------------- references
def central_cut(x: np.ndarray, Q: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Updates (7)-(8), written out from the paper."""
    n = x.size
    Qg = Q @ g
    gQg = float(g @ Qg)
    x_new = x - Qg / ((n + 1) * math.sqrt(gQg))
    Q_new = (n * n / (n * n - 1.0)) * (Q - (2.0 / ((n + 1) * gQg)) * np.outer(Qg, Qg))
    return x_new, 0.5 * (Q_new + Q_new.T)


class LoopReference:
    """Remarks 1-2 taken literally: per-variable matrices and Python loops.

    ``C[b][k][i]`` is the m_b×m_b coefficient of φ_k x_i in block b (i = 0: the
    constant), as separate matrices.
    """

    def __init__(self, aff: rl.AffineLMI) -> None:
        self.n = aff.n
        self.C = [[[np.array(c[k, i]) for i in range(aff.n + 1)] for k in range(c.shape[0])]
                  for c in aff.coeffs]

    def step(self, x: np.ndarray, d: float) -> tuple[float, np.ndarray | None]:
        """λ(k) and, if λ ≥ 0, the subgradient (9)."""
        best, best_v, best_Fi = -np.inf, None, None
        for Cb in self.C:
            Fi = [Cb[0][i] + d * Cb[1][i] for i in range(self.n + 1)]  # F_i(Δ)
            F = Fi[0].copy()
            for i in range(self.n):
                F += x[i] * Fi[i + 1]
            w, V = np.linalg.eigh(F)
            if w[-1] > best:
                best, best_v, best_Fi = float(w[-1]), V[:, -1], Fi
        if best < 0:
            return best, None
        v = best_v
        g = np.empty(self.n)
        for i in range(self.n):
            g[i] = v @ best_Fi[i + 1] @ v
        return best, g


class VectorizedReference:
    """The same algorithm with whole-array NumPy: dense rebuild, full eigh, no caching."""

    def __init__(self, aff: rl.AffineLMI) -> None:
        self.coeffs = [np.ascontiguousarray(c) for c in aff.coeffs]  # (2, n + 1, m, m)

    def step(self, x: np.ndarray, d: float) -> tuple[float, np.ndarray | None]:
        """λ(k) and, if λ ≥ 0, the subgradient (9)."""
        xt = np.concatenate([[1.0], x])
        best, best_v, best_Fi = -np.inf, None, None
        for c in self.coeffs:
            Fi = c[0] + d * c[1]  # (n + 1, m, m): F_0(Δ), F_1(Δ), ...
            F = np.tensordot(xt, Fi, axes=(0, 0))
            w, V = np.linalg.eigh(F)
            if w[-1] > best:
                best, best_v, best_Fi = float(w[-1]), V[:, -1], Fi
        if best < 0:
            return best, None
        return best, np.einsum("j,ijk,k->i", best_v, best_Fi[1:], best_v)


def run_reference(ref, x0: np.ndarray, radius: float, deltas: np.ndarray) -> dict:
    """Fixed number of iterations of Algorithm 1's inner loop (no stopping rule)."""
    x = x0.copy()
    Q = radius**2 * np.eye(x.size)
    lams = np.empty(len(deltas))
    t0 = time.perf_counter()
    for k, d in enumerate(deltas):
        lam, g = ref.step(x, float(d[0]))
        lams[k] = lam
        if g is not None:
            x, Q = central_cut(x, Q, g)
    return {"x": x, "lam": lams, "seconds": time.perf_counter() - t0}


class SparseAffineLMI(rl.AffineLMI):
    """Candidate fix: H(x) for all blocks by one sparse mat-vec (see docs/benchmarks.md).

    The library rebuilds H_b(x) = F_b0 + Σ_i x_i F_bi block by block with
    ``np.tensordot`` on a strided slice, which copies every block's coefficient
    array on every update.  Here all blocks' coefficients are stacked once into a
    CSR matrix W of shape (Σ_b n_phi·m_b², n + 1), and H(x) = W @ (1, x).
    """

    def __init__(self, aff: rl.AffineLMI) -> None:
        super().__init__(aff.coeffs, aff.slots, aff.uncertainty, aff.names)
        cols = [np.moveaxis(f, 1, -1).reshape(-1, self.n + 1) for f in self._flat]
        self._W = sp.csr_matrix(np.concatenate(cols, axis=0))
        self._splits = np.cumsum([c.shape[0] for c in cols])[:-1]

    def _fixed_x(self, x: np.ndarray) -> list[np.ndarray]:
        if self._cache_x is None or not np.array_equal(self._cache_x, x):
            h = self._W @ np.concatenate([[1.0], x])
            self._cache_H = [part.reshape(f.shape[0], -1)
                             for part, f in zip(np.split(h, self._splits), self._flat,
                                                strict=True)]
            self._cache_x = x.copy()
        return self._cache_H


# ---------------------------------------------------------------------- Monte Carlo
def mc_loop(aff: rl.AffineLMI, x: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """λ̄ per sample by a Python loop over samples and blocks (``eigvalsh`` each)."""
    H = [(c[:, 0] + np.tensordot(x, c[:, 1:], axes=(0, 1))) for c in aff.coeffs]  # (2, m, m)
    lam = np.empty(len(deltas))
    for s, d in enumerate(deltas[:, 0]):
        best = -np.inf
        for h in H:
            best = max(best, np.linalg.eigvalsh(h[0] + d * h[1])[-1])
        lam[s] = best
    return lam


def mc_cholesky(aff: rl.AffineLMI, x: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """Candidate fix: feasibility flags by a batched Cholesky of −F (no eigenvalues).

    Uses NumPy's Cholesky gufunc with invalid values ignored, so a matrix that is
    not positive definite gives NaNs instead of an exception for the whole batch.
    """
    from numpy.linalg import _umath_linalg

    phi = aff.uncertainty.phi(deltas)
    H = aff._fixed_x(x)
    ok = np.ones(len(deltas), dtype=bool)
    for m, blocks in aff._groups.items():
        stacked = np.stack([H[b] for b in blocks], axis=1)
        mats = -np.tensordot(phi, stacked, axes=([1], [0])).reshape(-1, len(blocks), m, m)
        with np.errstate(invalid="ignore"):
            L = _umath_linalg.cholesky_lo(mats, signature="d->d")
        ok &= np.all(np.isfinite(L[..., -1, -1]), axis=1)
    return ok


def mc_schur_cholesky(aff: rl.AffineLMI, x: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """Candidate fix: Cholesky sign test on the Δ-dependent part only (Schur complement).

    At fixed x, rows/columns K of a block that no Δ-coefficient touches are
    constant.  F ≺ 0 ⇔ F_KK ≺ 0 (checked once) and the Schur complement
    F_JJ(Δ) − F_JK F_KK⁻¹ F_KJ ≺ 0, which is affine in Δ with the same
    coefficients on J.  For the bounded-real blocks here only the 10 state rows
    depend on Δ, so each sample costs a 10×10 Cholesky instead of a 17-20-row
    eigendecomposition.  The test is exact; only λ̄'s sign is obtained.
    """
    from numpy.linalg import _umath_linalg

    phi = aff.uncertainty.phi(deltas)
    H = aff._fixed_x(x)
    ok = np.ones(len(deltas), dtype=bool)
    for h, m in zip(H, aff.sizes, strict=True):
        Hk = h.reshape(-1, m, m)  # (n_phi, m, m): constant and Δ-coefficients at this x
        touched = np.any(Hk[1:] != 0, axis=(0, 1)) | np.any(Hk[1:] != 0, axis=(0, 2))
        J, K = np.flatnonzero(touched), np.flatnonzero(~touched)
        base = Hk[0][np.ix_(J, J)]
        if K.size:
            try:
                L = np.linalg.cholesky(-Hk[0][np.ix_(K, K)])
            except np.linalg.LinAlgError:
                ok[:] = False  # a constant principal block is not ≺ 0: no Δ is feasible
                continue
            if J.size == 0:
                continue  # the block does not depend on Δ and is ≺ 0
            W = np.linalg.solve(L, Hk[0][np.ix_(K, J)])  # L⁻¹ F_KJ
            base = base + W.T @ W  # F_JJ − F_JK F_KK⁻¹ F_KJ  (F_KK = −L Lᵀ)
        coef = np.concatenate([base[None], Hk[1:][:, J][:, :, J]]).reshape(len(Hk), -1)
        mats = -(phi @ coef).reshape(-1, J.size, J.size)
        with np.errstate(invalid="ignore"):
            Lb = _umath_linalg.cholesky_lo(mats, signature="d->d")
        ok &= np.isfinite(Lb[:, -1, -1])
    return ok


# --------------------------------------------------------------------------- driver
def machine() -> dict:
    """nproc, CPU model and library versions."""
    import clarabel

    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "cpu": cpu, "python": platform.python_version(),
            "numpy": np.__version__, "cvxpy": cp.__version__, "clarabel": clarabel.__version__,
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "unset")}


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(float(np.linalg.norm(b)), 1e-300))


def bench(iters: int, ref_iters: int, mc_samples: int, repeats: int, seed: int,
          gamma_factor: float) -> dict:
    """Run both parts; return every measured number.

    Every implementation is timed ``repeats`` times, the implementations
    interleaved round by round, and the best (smallest) time is kept: on a shared
    machine the minimum is the least disturbed by other processes.
    """
    load0 = os.getloadavg()
    problem, aff, info = build_problem(seed, gamma_factor)
    radius, mu = 30.0, 1e-300  # mu tiny: case 2 cannot stop the run
    x0 = np.zeros(aff.n)
    out = {"machine": machine(), "problem": {
        "n": aff.n, "blocks": len(aff.sizes), "sizes": aff.sizes, **info},
        "repeats": repeats}

    # ---- part 1: ellipsoid iterations on one Δ stream
    stream = seed + 1
    n_draw = 256 * math.ceil(iters / 256)  # the library draws batches of 256 from its rng
    deltas = aff.uncertainty.sample(n_draw, np.random.default_rng(stream))[:iters]
    m = min(ref_iters, iters)
    sparse_aff = SparseAffineLMI(aff)
    refs = {"loop": LoopReference(aff), "vectorized": VectorizedReference(aff)}
    best = dict.fromkeys(["project", "sparse", *refs], np.inf)

    def run_lib(a: rl.AffineLMI, k: int) -> rl.EllipsoidResult:
        r = rl.ellipsoid(a, x0, radius, eps=0.9, delta=0.1, mu=mu, rng=stream, max_iter=k)
        if r.status != "max_iter":
            raise RuntimeError(f"the run stopped early ({r.status}); lower --gamma-factor")
        return r

    for _ in range(repeats):
        res = run_lib(aff, iters)
        best["project"] = min(best["project"], res.elapsed / iters)
        res_sp = run_lib(sparse_aff, iters)
        best["sparse"] = min(best["sparse"], res_sp.elapsed / iters)
        ref_out = {}
        for name, ref in refs.items():
            ref_out[name] = run_reference(ref, x0, radius, deltas[:m])
            best[name] = min(best[name], ref_out[name]["seconds"] / m)
    res_m = res if m == iters else run_lib(aff, m)  # the references' iterates to compare
    part1 = {"iterations": iters, "updates": res.updates,
             "project_s_per_iter": best["project"],
             "sparse_candidate_s_per_iter": best["sparse"],
             "sparse_candidate_rel_diff": _rel(res_sp.x, res.x)}
    for name, r in ref_out.items():
        diff = _rel(r["x"], res_m.x)
        if diff > 1e-8:
            raise AssertionError(f"{name} reference centre differs: relative {diff:.3g}")
        part1[f"{name}_s_per_iter"] = best[name]
        part1[f"{name}_iterations"] = m
        part1[f"{name}_rel_diff"] = diff
        part1[f"{name}_max_lambda_diff"] = float(np.max(np.abs(r["lam"] - res_m.history_lambda)))
        part1[f"{name}_ratio"] = best[name] / best["project"]
        part1[f"{name}_ratio_sparse"] = best[name] / best["sparse"]
    out["ellipsoid"] = part1

    # ---- part 2: Monte Carlo at the nominal solution, on one common sample
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rl.InaccurateSolutionWarning)
        nom = problem.solve_nominal()
    if not nom.success:
        raise RuntimeError(f"nominal SDP: {nom.status}")
    samples = aff.uncertainty.sample(mc_samples, np.random.default_rng(seed + 2))
    aff._fixed_x(nom.x)  # H(x) is computed once per x on every side: time the per-sample work
    tmc = dict.fromkeys(("project", "loop", "cholesky", "schur"), np.inf)
    for _ in range(repeats):
        t0 = time.perf_counter()
        pr = rl.probability_of_feasibility(aff, nom.x, mc_samples, samples=samples)
        tmc["project"] = min(tmc["project"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        lam_loop = mc_loop(aff, nom.x, samples)
        tmc["loop"] = min(tmc["loop"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        ok = mc_cholesky(aff, nom.x, samples)
        tmc["cholesky"] = min(tmc["cholesky"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        ok_schur = mc_schur_cholesky(aff, nom.x, samples)
        tmc["schur"] = min(tmc["schur"], time.perf_counter() - t0)
    p_loop = float(np.mean(lam_loop < 0))
    if p_loop != pr.p or abs(float(lam_loop.max()) - pr.worst) > 1e-9 * max(1, abs(pr.worst)):
        raise AssertionError(f"Monte Carlo disagrees: project {pr.p}, loop {p_loop}")
    if float(ok.mean()) != pr.p:
        raise AssertionError(f"Cholesky test disagrees: {ok.mean()} vs {pr.p}")
    lib_ok = lam_loop < 0
    if not np.array_equal(ok_schur, lib_ok):
        raise AssertionError(f"Schur test disagrees on {np.count_nonzero(ok_schur != lib_ok)} "
                             "samples")
    out["monte_carlo"] = {"samples": mc_samples, "p": pr.p, "low": pr.low, "high": pr.high,
                          "worst": pr.worst, "project_s": tmc["project"], "loop_s": tmc["loop"],
                          "ratio": tmc["loop"] / tmc["project"],
                          "cholesky_candidate_s": tmc["cholesky"],
                          "ratio_cholesky": tmc["loop"] / tmc["cholesky"],
                          "schur_candidate_s": tmc["schur"],
                          "ratio_schur": tmc["loop"] / tmc["schur"]}
    out["loadavg_start"], out["loadavg_end"] = load0, os.getloadavg()
    return out


def to_markdown(r: dict) -> str:
    """The results as the Markdown that docs/benchmarks.md quotes."""
    pb, e, mc, mach = r["problem"], r["ellipsoid"], r["monte_carlo"], r["machine"]
    us = 1e6
    lines = [
        f"Problem: n = {pb['n']}, {pb['blocks']} blocks of {min(pb['sizes'])}-"
        f"{max(pb['sizes'])} rows, one affine Δ ~ U(-1, 1); γ = {pb['gamma']:.4g} "
        f"({pb['gamma'] / pb['gamma_nominal']:.3g} × the nominal minimum "
        f"{pb['gamma_nominal']:.4g}). `RobustLMI.compile()`: {pb['compile_s']:.2f} s.",
        "",
        f"Ellipsoid, {e['iterations']} iterations from x = 0, radius 30 "
        f"({e['updates']} updates, {100 * e['updates'] / e['iterations']:.0f} %); "
        f"best of {r['repeats']} interleaved runs:",
        "",
        "| implementation | time / iteration [µs] | reference time / `rl.ellipsoid` time |",
        "|---|---|---|",
        f"| `rl.ellipsoid` (library as is) | {us * e['project_s_per_iter']:.0f} | 1 |",
        f"| plain reference, Python loops ({e['loop_iterations']} it.) | "
        f"{us * e['loop_s_per_iter']:.0f} | **{e['loop_ratio']:.2f}** |",
        f"| plain reference, vectorized NumPy ({e['vectorized_iterations']} it.) | "
        f"{us * e['vectorized_s_per_iter']:.0f} | **{e['vectorized_ratio']:.2f}** |",
        f"| candidate fix: sparse stacked H(x) (in this file) | "
        f"{us * e['sparse_candidate_s_per_iter']:.0f} | loops / this "
        f"{e['loop_ratio_sparse']:.2f}, vectorized / this {e['vectorized_ratio_sparse']:.2f} |",
        "",
        f"Same iterates: relative difference of the final centres {e['loop_rel_diff']:.1e} "
        f"(loops), {e['vectorized_rel_diff']:.1e} (vectorized), "
        f"{e['sparse_candidate_rel_diff']:.1e} (sparse candidate); largest |Δλ(k)| "
        f"{max(e['loop_max_lambda_diff'], e['vectorized_max_lambda_diff']):.1e}.",
        "",
        f"Monte Carlo, {mc['samples']:,} common samples at the nominal solution "
        f"(p̂ = {100 * mc['p']:.2f} %, 95 % CI [{100 * mc['low']:.2f}, {100 * mc['high']:.2f}], "
        f"identical in all four); best of {r['repeats']}:",
        "",
        "| implementation | time [s] | loop time / this |",
        "|---|---|---|",
        f"| `rl.probability_of_feasibility` | {mc['project_s']:.3f} | **{mc['ratio']:.2f}** |",
        f"| per-sample loop of `eigvalsh` | {mc['loop_s']:.3f} | 1 |",
        f"| candidate fix: batched Cholesky sign test (in this file) | "
        f"{mc['cholesky_candidate_s']:.3f} | {mc['ratio_cholesky']:.2f} |",
        f"| candidate fix: Schur complement on the Δ rows + Cholesky (in this file) | "
        f"{mc['schur_candidate_s']:.3f} | {mc['ratio_schur']:.2f} |",
        "",
        f"Machine: {mach['nproc']} cores, {mach['cpu']}; Python {mach['python']}, "
        f"numpy {mach['numpy']}, cvxpy {mach['cvxpy']}, clarabel {mach['clarabel']}, "
        f"OPENBLAS_NUM_THREADS={mach['OPENBLAS_NUM_THREADS']}; load average "
        f"{r['loadavg_start'][0]:.2f} at the start, {r['loadavg_end'][0]:.2f} at the end.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="about 20 s instead of 2-3 min")
    ap.add_argument("--iters", type=int, help="ellipsoid iterations (default 1000; quick 200)")
    ap.add_argument("--ref-iters", type=int,
                    help="iterations of the references (default 300; quick 60)")
    ap.add_argument("--mc-samples", type=int, help="Monte Carlo samples (default 10,000; "
                    "quick 2,000)")
    ap.add_argument("--repeats", type=int, help="timed repeats (default 3; quick 1)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gamma-factor", type=float, default=1.02,
                    help="γ as a multiple of the nominal minimum (default 1.02)")
    ap.add_argument("--json", type=Path, default=Path(__file__).parent / "results"
                    / "bench_ellipsoid.json")
    args = ap.parse_args(argv)
    q = args.quick
    iters = args.iters or (200 if q else 1000)
    ref_iters = args.ref_iters or (60 if q else 300)
    mc = args.mc_samples or (2_000 if q else 10_000)
    repeats = args.repeats or (1 if q else 3)
    t0 = time.perf_counter()
    r = bench(iters, ref_iters, mc, repeats, args.seed, args.gamma_factor)
    r["wall_s"] = time.perf_counter() - t0
    r["argv"] = sys.argv[1:] if argv is None else argv
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(r, indent=2, default=str))
    print(to_markdown(r))
    print(f"total wall time {r['wall_s']:.1f} s; results in {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
