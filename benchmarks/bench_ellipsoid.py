"""Speed of the ellipsoid iteration and of Monte Carlo, on a problem of the F-16's size.

The problem is :func:`robustlmi.testproblems.f16_sized` (seed 0): two symmetric
10×10 decision matrices R and S (n = 110), ten "grid points" each giving one
bounded-real LMI in R and one in S (blocks of 17-20 rows), and the coupling LMI
[[R, I], [I, S]] ≻ 0 (20 rows): 21 blocks.  One uncertain scalar Δ ~ U(-1, 1)
enters every grid point's A matrix affinely, like Cmq in the F-16 model.  γ is
fixed 2 % above the nominal minimum, where the robust LMI is infeasible (the
vertex SDP says so) and the nominal solution is feasible on about 20 % of the Δ,
so the ellipsoid, started at x = 0 (where the coupling block has λ̄ = 1), updates
on every iteration.

Part 1 runs :func:`robustlmi.ellipsoid` for a fixed number of iterations and,
on the same Δ sequence, the plain references of Remarks 1-2 that issue 2 names
(dense F(x, Δ) = F0 + Σ x_i F_i rebuilt every iteration, full eigendecomposition
of every block, nothing cached):

* ``loop``: the literal recipe.  Every iteration rebuilds the per-variable
  matrices F_i(Δ) = F_i0 + Δ F_i1 and F(x, Δ) = F_0(Δ) + Σ_i x_i F_i(Δ) block by
  block in Python loops, takes the full ``eigh`` of every block, and forms the
  subgradient (9) by the loop g_i = vᵀ F_i(Δ) v over i.
* ``vectorized``: the same algorithm written with whole-array NumPy operations
  (``tensordot`` for the sums, ``einsum`` for the subgradient).

Both use the updates (7)-(8) and must reproduce the library's centres to 1e-8.

Part 2 estimates the probability of feasibility of one fixed x (the nominal
solution) on 10,000 common samples with :func:`robustlmi.probability_of_feasibility`
(the library's exact low-rank Schur-complement sign test,
:meth:`robustlmi.AffineLMI.feasible`) and with a per-sample Python loop of
``np.linalg.eigvalsh`` over the blocks; the feasibility flags must agree on
every sample.  Run ``python benchmarks/bench_ellipsoid.py --help``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from machine_info import machine

import robustlmi as rl
from robustlmi import testproblems


# ---------------------------------------------------------------------------- problem
def build_problem(seed: int, gamma_factor: float) -> tuple[rl.RobustLMI, rl.AffineLMI, dict]:
    """The benchmark's RobustLMI, its compiled data and a dict of γ, nominal γ, compile time."""
    synth = testproblems.f16_sized(seed, gamma_factor=gamma_factor)
    t0 = time.perf_counter()
    aff = synth.problem.compile()
    info = {"gamma": synth.gamma, "gamma_nominal": synth.gamma_min,
            "compile_s": time.perf_counter() - t0}
    return synth.problem, aff, info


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


# --------------------------------------------------------------------------- driver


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
    refs = {"loop": LoopReference(aff), "vectorized": VectorizedReference(aff)}
    best = dict.fromkeys(["library", *refs], np.inf)

    def run_lib(k: int) -> rl.EllipsoidResult:
        r = rl.ellipsoid(aff, x0, radius, eps=0.9, delta=0.1, mu=mu, rng=stream, max_iter=k)
        if r.status != "max_iter":
            raise RuntimeError(f"the run stopped early ({r.status}); lower --gamma-factor")
        return r

    for _ in range(repeats):
        res = run_lib(iters)
        best["library"] = min(best["library"], res.elapsed / iters)
        ref_out = {}
        for name, ref in refs.items():
            ref_out[name] = run_reference(ref, x0, radius, deltas[:m])
            best[name] = min(best[name], ref_out[name]["seconds"] / m)
    res_m = res if m == iters else run_lib(m)  # the references' iterates to compare
    part1 = {"iterations": iters, "updates": res.updates,
             "library_s_per_iter": best["library"]}
    for name, r in ref_out.items():
        diff = _rel(r["x"], res_m.x)
        if diff > 1e-8:
            raise AssertionError(f"{name} reference centre differs: relative {diff:.3g}")
        part1[f"{name}_s_per_iter"] = best[name]
        part1[f"{name}_iterations"] = m
        part1[f"{name}_rel_diff"] = diff
        part1[f"{name}_max_lambda_diff"] = float(np.max(np.abs(r["lam"] - res_m.history_lambda)))
        part1[f"{name}_ratio"] = best[name] / best["library"]
    out["ellipsoid"] = part1

    # ---- part 2: Monte Carlo at the nominal solution, on one common sample
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rl.InaccurateSolutionWarning)
        nom = problem.solve_nominal()
    if not nom.success:
        raise RuntimeError(f"nominal SDP: {nom.status}")
    samples = aff.uncertainty.sample(mc_samples, np.random.default_rng(seed + 2))
    tmc = dict.fromkeys(("cold", "warm", "loop"), np.inf)
    for _ in range(repeats):
        # cold: a fresh AffineLMI (same data, built outside the timer), so the time includes
        # H(x) and the per-x Schur reduction, as for a user testing a new point; the loop
        # reference computes its H(x) inside its timer too
        fresh = rl.AffineLMI(aff.coeffs, aff.slots, aff.uncertainty, aff.names)
        t0 = time.perf_counter()
        pr = rl.probability_of_feasibility(fresh, nom.x, mc_samples, samples=samples)
        tmc["cold"] = min(tmc["cold"], time.perf_counter() - t0)
        t0 = time.perf_counter()  # warm: second call at the same x (reduction cached)
        pr_warm = rl.probability_of_feasibility(fresh, nom.x, mc_samples, samples=samples)
        tmc["warm"] = min(tmc["warm"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        lam_loop = mc_loop(aff, nom.x, samples)
        tmc["loop"] = min(tmc["loop"], time.perf_counter() - t0)
    flags_loop = lam_loop < 0
    flags_lib = aff.feasible(nom.x, samples)
    n_diff = int(np.count_nonzero(flags_lib != flags_loop))
    if n_diff or pr.n_feasible != int(flags_loop.sum()) or pr_warm.p != pr.p:
        raise AssertionError(f"Monte Carlo disagrees on {n_diff} samples: library {pr.p}, "
                             f"loop {flags_loop.mean()}")
    margin = float(np.min(np.abs(lam_loop)))  # how close the nearest sample is to λ̄ = 0
    out["monte_carlo"] = {"samples": mc_samples, "p": pr.p, "low": pr.low, "high": pr.high,
                          "flags_differ": n_diff, "min_abs_lambda": margin,
                          "library_cold_s": tmc["cold"], "library_warm_s": tmc["warm"],
                          "loop_s": tmc["loop"], "ratio": tmc["loop"] / tmc["cold"],
                          "ratio_warm": tmc["loop"] / tmc["warm"]}
    out["loadavg_start"], out["loadavg_end"] = load0, os.getloadavg()
    return out


def _verdict(ratio: float, target: float = 5.0) -> str:
    return f"target ≥ {target:g}×: **{'met' if ratio >= target else 'missed'}**"


def to_markdown(r: dict) -> str:
    """The results as the Markdown that docs/benchmarks.md quotes."""
    pb, e, mc, mach = r["problem"], r["ellipsoid"], r["monte_carlo"], r["machine"]
    us = 1e6
    lines = [
        f"Problem: `testproblems.f16_sized(0)`, n = {pb['n']}, {pb['blocks']} blocks of "
        f"{min(pb['sizes'])}-{max(pb['sizes'])} rows, one affine Δ ~ U(-1, 1); "
        f"γ = {pb['gamma']:.4g} ({pb['gamma'] / pb['gamma_nominal']:.3g} × the nominal minimum "
        f"{pb['gamma_nominal']:.4g}). `RobustLMI.compile()`: {pb['compile_s']:.2f} s.",
        "",
        f"Ellipsoid, {e['iterations']} iterations from x = 0, radius 30 "
        f"({e['updates']} updates, {100 * e['updates'] / e['iterations']:.0f} %); "
        f"best of {r['repeats']} interleaved runs:",
        "",
        "| implementation | time / iteration [µs] | reference time / `rl.ellipsoid` time |",
        "|---|---|---|",
        f"| `rl.ellipsoid` | {us * e['library_s_per_iter']:.0f} | 1 |",
        f"| plain reference, Python loops ({e['loop_iterations']} it.) | "
        f"{us * e['loop_s_per_iter']:.0f} | **{e['loop_ratio']:.2f}** "
        f"({_verdict(e['loop_ratio'])}) |",
        f"| plain reference, vectorized NumPy ({e['vectorized_iterations']} it.) | "
        f"{us * e['vectorized_s_per_iter']:.0f} | **{e['vectorized_ratio']:.2f}** "
        f"({_verdict(e['vectorized_ratio'])}) |",
        "",
        f"Same iterates: relative difference of the final centres {e['loop_rel_diff']:.1e} "
        f"(loops), {e['vectorized_rel_diff']:.1e} (vectorized); largest |Δλ(k)| "
        f"{max(e['loop_max_lambda_diff'], e['vectorized_max_lambda_diff']):.1e}.",
        "",
        f"Monte Carlo, {mc['samples']:,} common samples at the nominal solution "
        f"(p̂ = {100 * mc['p']:.2f} %, 95 % CI [{100 * mc['low']:.2f}, {100 * mc['high']:.2f}]; "
        f"feasibility flags identical on all samples, nearest |λ̄| = {mc['min_abs_lambda']:.1e}); "
        f"best of {r['repeats']}:",
        "",
        "| implementation | time [s] | loop time / this |",
        "|---|---|---|",
        f"| `rl.probability_of_feasibility`, new x (H(x) and Schur reduction included) | "
        f"{mc['library_cold_s']:.4f} | **{mc['ratio']:.1f}** ({_verdict(mc['ratio'])}) |",
        f"| `rl.probability_of_feasibility`, same x again (reduction cached) | "
        f"{mc['library_warm_s']:.4f} | {mc['ratio_warm']:.1f} |",
        f"| per-sample loop of `eigvalsh` | {mc['loop_s']:.3f} | 1 |",
        "",
        f"Machine: {mach['nproc']} cores, {mach['cpu']}; Python {mach['python']}, "
        f"numpy {mach['numpy']}, scipy {mach['scipy']}, cvxpy {mach['cvxpy']}, "
        f"clarabel {mach['clarabel']}, OPENBLAS_NUM_THREADS={mach['OPENBLAS_NUM_THREADS']}; "
        f"load average {r['loadavg_start'][0]:.2f} at the start, {r['loadavg_end'][0]:.2f} "
        "at the end.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="about 15 s instead of about 1 min")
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
