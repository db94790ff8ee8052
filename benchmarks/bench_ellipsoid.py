"""Speed of the ellipsoid algorithm and of Monte Carlo, on problems of the F-16's size.

Part 1 — one ellipsoid iteration.  The problem is `robustlmi.testproblems.f16_sized`
(seed 0): two symmetric 10×10 decision matrices R and S (n = 110), ten "grid points" each
giving one bounded-real LMI in R and one in S (blocks of 17-20 rows), and the coupling LMI
[[R, I], [I, S]] ≻ 0 (20 rows): 21 blocks.  One uncertain scalar Δ ~ U(-1, 1) enters every grid
point's A matrix affinely, like Cmq in the F-16 model.  γ is fixed 2 % above the nominal
minimum, where the robust LMI is infeasible, so the ellipsoid, started at x = 0, updates on
every iteration (the most expensive kind).  On the same Δ stream it times

* ``rl.ellipsoid`` (the compiled kernel of `robustlmi.kernels`);
* the library at commit fd855a7 (before the kernel), unpacked from this repository's own git
  history by ``git archive fd855a7 robustlmi`` into a temporary folder as the package
  ``robustlmi_fd855a7`` and run on the same problem built by its own ``testproblems``;
* ``vectorized``: the plain implementation of Remarks 1-2 in whole-array NumPy (dense
  F(x, Δ) = F0 + Σ x_i F_i rebuilt with ``tensordot``, ``eigh`` of every block, ``einsum`` for
  the subgradient, nothing cached);
* ``loop``: the same recipe with Python loops over blocks and variables.

All four must give the same λ(k) and centres (asserted, 1e-8 relative).

Part 2 — the kernel's one-time JIT compilation: a fresh interpreter with an empty numba cache
runs a tiny ellipsoid problem, then a second one with the cache filled.

Part 3 — Monte Carlo at one fixed x (the nominal solution) on 10,000 common samples with
`robustlmi.probability_of_feasibility` against a per-sample loop of ``eigvalsh``; the
feasibility flags must agree on every sample.

Part 4 — the F-16 itself, built as ``f16-robust reproduce`` does (``f16.lpv_model``,
``f16.weighted_lpv_plant``, ``rl.lpv.nominal_hinf``, ``rl.lpv.robust_hinf_problem`` at the design
γ = 60/48.47·γ*, ball of radius 30 around the nominal solution, ε = 0.9, δ = 0.1, μ = 52.832):
central against deep cuts over several seeds (iterations, updates, time, and the probability
of feasibility of each solution on 10,000 common samples), and the Monte Carlo of the closed
loop LMI (20) at the nominal controller (``rl.lpv.probability_lmi20``'s problem) against a loop
of ``eigvalsh``.

Timings interleave the implementations round by round and keep the best of the repeats: on a
shared machine the minimum is the least disturbed by other processes.  Run
``python benchmarks/bench_ellipsoid.py --help``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from git_package import package_at
from machine_info import machine

import robustlmi as rl
from robustlmi import testproblems

REPO = Path(__file__).resolve().parent.parent
OLD_COMMIT = "fd855a7"


# ---------------------------------------------------------------------------- problem
def build_problem(seed: int, gamma_factor: float) -> tuple[rl.RobustLMI, rl.AffineLMI, dict]:
    """The benchmark's RobustLMI, its compiled data and a dict of γ, nominal γ, compile time."""
    synth = testproblems.f16_sized(seed, gamma_factor=gamma_factor)
    t0 = time.perf_counter()
    aff = synth.problem.compile()
    info = {"gamma": synth.gamma, "gamma_nominal": synth.gamma_min,
            "compile_s": time.perf_counter() - t0}
    return synth.problem, aff, info


def library_at(commit: str = OLD_COMMIT):
    """Import the ``robustlmi`` package of ``commit`` as ``robustlmi_<commit>``
    (`git_package.package_at`: unpacked from the repository's git history; its modules
    import each other relatively, so the renamed package is self-contained)."""
    return package_at("robustlmi", commit)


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


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(float(np.linalg.norm(b)), 1e-300))


# ---------------------------------------------------------------------------- part 1
def bench_iteration(aff: rl.AffineLMI, gamma: float, iters: int, ref_iters: int,
                    loop_iters: int, repeats: int, seed: int) -> dict:
    """Time per iteration of the library, the fd855a7 library and the two references."""
    old = library_at()
    old_tp = importlib.import_module(f"{old.__name__}.testproblems")
    old_aff = old_tp.f16_sized(seed, gamma=gamma).problem.compile()
    radius, mu = 30.0, 1e-300  # mu tiny: case 2 cannot stop the run
    x0 = np.zeros(aff.n)
    stream = seed + 1
    deltas = aff.uncertainty.sample(256 * math.ceil(iters / 256),
                                    np.random.default_rng(stream))[:iters]
    refs = {"vectorized": (VectorizedReference(aff), ref_iters),
            "loop": (LoopReference(aff), loop_iters)}
    best = dict.fromkeys(["library", "fd855a7", *refs], np.inf)
    options = {"eps": 0.9, "delta": 0.1, "mu": mu, "rng": stream}
    rl.ellipsoid(aff, x0, radius, max_iter=2, **options)  # JIT compile or cache load first
    out_refs = {}
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = rl.ellipsoid(aff, x0, radius, max_iter=iters, **options)
        best["library"] = min(best["library"], (time.perf_counter() - t0) / iters)
        t0 = time.perf_counter()
        res_old = old.ellipsoid(old_aff, x0, radius, max_iter=ref_iters, **options)
        best["fd855a7"] = min(best["fd855a7"], (time.perf_counter() - t0) / ref_iters)
        for name, (ref, k) in refs.items():
            out_refs[name] = run_reference(ref, x0, radius, deltas[:k])
            best[name] = min(best[name], out_refs[name]["seconds"] / k)
    if res.status != "max_iter":
        raise RuntimeError(f"the run stopped early ({res.status}); lower --gamma-factor")
    out = {"iterations": iters, "updates": res.updates,
           "eigenpairs_per_iteration": res.eigenpairs / res.iterations,
           "cholesky_per_iteration": res.cholesky_tests / res.iterations,
           "library_s_per_iter": best["library"]}
    others = {"fd855a7": (res_old.x, res_old.history_lambda, ref_iters)}
    others.update({k: (v["x"], v["lam"], refs[k][1]) for k, v in out_refs.items()})
    for name, (x, lam, k) in others.items():
        mine = rl.ellipsoid(aff, x0, radius, max_iter=k, **options)
        diff = _rel(x, mine.x)
        if diff > 1e-8:
            raise AssertionError(f"{name}: centre after {k} iterations differs by {diff:.3g}")
        out[name] = {"s_per_iter": best[name], "iterations": k, "rel_diff": diff,
                     "max_lambda_diff": float(np.max(np.abs(lam - mine.history_lambda))),
                     "ratio": best[name] / best["library"]}
    return out


# ---------------------------------------------------------------------------- part 2
_JIT_SCRIPT = """
import time
t0 = time.perf_counter()
import numpy as np, cvxpy as cp, robustlmi as rl
t1 = time.perf_counter()
P = cp.Variable((2, 2), symmetric=True)
d = cp.Parameter()
A = np.array([[-1.0, 1.0], [0.0, -2.0]]) + d * np.eye(2) * 0.3
problem = rl.RobustLMI([A.T @ P + P @ A + np.eye(2) << 0], {d: rl.Uniform(-1, 1)})
aff = problem.compile()
t2 = time.perf_counter()
rl.ellipsoid(aff, np.zeros(3), 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=0, max_iter=50)
rl.ellipsoid(aff, np.zeros(3), 10.0, eps=0.9, delta=0.1, mu=1e-6, rng=0, max_iter=50,
             cut="deep", early_update=True)
t3 = time.perf_counter()
print(t1 - t0, t3 - t2)
"""


def bench_jit() -> dict:
    """Seconds of the first ellipsoid calls with an empty numba cache and with a full one."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(REPO))
        runs = []
        for _ in range(2):
            out = subprocess.run([sys.executable, "-c", _JIT_SCRIPT], env=env, check=True,
                                 capture_output=True, text=True).stdout.split()
            runs.append([float(v) for v in out])
    return {"import_s": runs[1][0], "first_call_empty_cache_s": runs[0][1],
            "first_call_cached_s": runs[1][1]}


# ---------------------------------------------------------------------------- part 3
def bench_monte_carlo(problem, aff, mc_samples: int, repeats: int, seed: int) -> dict:
    """Library Monte Carlo at the nominal solution against the per-sample eigvalsh loop."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rl.InaccurateSolutionWarning)
        nom = problem.solve_nominal()
    if not nom.success:
        raise RuntimeError(f"nominal SDP: {nom.status}")
    samples = aff.uncertainty.sample(mc_samples, np.random.default_rng(seed + 2))
    tmc = dict.fromkeys(("cold", "warm", "loop"), np.inf)
    for _ in range(repeats):
        # cold: a fresh AffineLMI (same data, built outside the timer), so the time includes
        # H(x) and the per-x Schur reduction, as for a user testing a new point
        fresh = rl.AffineLMI(aff.coeffs, aff.slots, aff.uncertainty, aff.names)
        t0 = time.perf_counter()
        pr = rl.probability_of_feasibility(fresh, nom.x, mc_samples, samples=samples)
        tmc["cold"] = min(tmc["cold"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        pr_warm = rl.probability_of_feasibility(fresh, nom.x, mc_samples, samples=samples)
        tmc["warm"] = min(tmc["warm"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        lam_loop = mc_loop(aff, nom.x, samples)
        tmc["loop"] = min(tmc["loop"], time.perf_counter() - t0)
    flags_loop = lam_loop < 0
    n_diff = int(np.count_nonzero(aff.feasible(nom.x, samples) != flags_loop))
    if n_diff or pr.n_feasible != int(flags_loop.sum()) or pr_warm.p != pr.p:
        raise AssertionError(f"Monte Carlo disagrees on {n_diff} samples")
    return {"samples": mc_samples, "p": pr.p, "low": pr.low, "high": pr.high,
            "flags_differ": n_diff, "min_abs_lambda": float(np.min(np.abs(lam_loop))),
            "library_cold_s": tmc["cold"], "library_warm_s": tmc["warm"],
            "loop_s": tmc["loop"], "ratio": tmc["loop"] / tmc["cold"],
            "ratio_warm": tmc["loop"] / tmc["warm"]}


# ---------------------------------------------------------------------------- part 4
def bench_f16(seeds: int, mc_samples: int, repeats: int) -> dict:
    """Central against deep cuts on the F-16 at the design γ; the LMI (20) Monte Carlo."""
    from f16.interconnection import weighted_lpv_plant
    from f16.lpv_model import lpv_model
    from f16.reproduce import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS, ReproduceConfig
    from robustlmi.lpv.closedloop import lmi20_problem

    cfg = ReproduceConfig()
    gp = weighted_lpv_plant(lpv_model())
    nominal = rl.lpv.nominal_hinf(gp, radius=cfg.nominal_radius, margin=NOMINAL_MARGIN,
                                  solver_options=NOMINAL_SOLVER_OPTIONS)
    gamma = cfg.gamma_factor * nominal.gamma
    uniform = rl.Uniform(-1.0, 1.0)
    rob = rl.lpv.robust_hinf_problem(gp, gamma, uniform)
    aff = rob.problem.compile()
    x0 = rob.x0((nominal.R, nominal.S))
    common = aff.uncertainty.sample(mc_samples, np.random.default_rng(2024))
    runs = []
    for seed in range(seeds):
        for cut in ("central", "deep"):
            res = rl.ellipsoid(aff, x0, cfg.radius, eps=cfg.eps, delta=cfg.delta, mu=cfg.mu,
                               rng=seed, cut=cut, max_iter=cfg.max_iter)
            prob = rl.probability_of_feasibility(aff, res.x, mc_samples, samples=common)
            runs.append({"seed": seed, "cut": cut, "status": res.status,
                         "iterations": res.iterations, "updates": res.updates,
                         "seconds": res.elapsed, "eigenpairs": res.eigenpairs,
                         "p": prob.p, "low": prob.low, "n": prob.n})
    ctrl = rl.lpv.synthesize_controller(gp, nominal.R, nominal.S, gamma)
    p20 = lmi20_problem(gp, ctrl, nominal.R, nominal.S, uniform, gamma).compile()
    samples = p20.uncertainty.sample(mc_samples, np.random.default_rng(7))
    t = {"library": np.inf, "eigvalsh": np.inf}
    for _ in range(repeats):
        fresh = rl.AffineLMI(p20.coeffs, p20.slots, p20.uncertainty, p20.names)
        t0 = time.perf_counter()
        flags = fresh.feasible(np.empty(0), samples)
        t["library"] = min(t["library"], time.perf_counter() - t0)
        t0 = time.perf_counter()
        lam = mc_loop(p20, np.empty(0), samples)
        t["eigvalsh"] = min(t["eigvalsh"], time.perf_counter() - t0)
    norm = max(np.linalg.norm(c[0, 0], 2) for c in p20.coeffs)
    m = max(p20.sizes)
    reliable = np.abs(lam) > 100 * m * np.finfo(float).eps * norm
    return {"n": aff.n, "blocks": len(aff.sizes), "gamma_star": nominal.gamma, "gamma": gamma,
            "runs": runs, "lmi20": {
                "samples": mc_samples, "blocks": len(p20.sizes), "size": m,
                "p": float(flags.mean()), "library_s": t["library"], "eigvalsh_s": t["eigvalsh"],
                "ratio": t["eigvalsh"] / t["library"],
                "flags_differ": int(np.count_nonzero(flags != (lam < 0))),
                "flags_differ_where_eigvalsh_reliable": int(np.count_nonzero(
                    (flags != (lam < 0)) & reliable)),
                "eigvalsh_unreliable": int(np.count_nonzero(~reliable))}}


# --------------------------------------------------------------------------- driver
def bench(args) -> dict:
    """Run every part; return every measured number."""
    load0 = os.getloadavg()
    problem, aff, info = build_problem(args.seed, args.gamma_factor)
    import numba

    out = {"machine": machine() | {"numba": numba.__version__},
           "problem": {"n": aff.n, "blocks": len(aff.sizes), "sizes": aff.sizes, **info},
           "repeats": args.repeats}
    out["ellipsoid"] = bench_iteration(aff, info["gamma"], args.iters, args.ref_iters,
                                       args.loop_iters, args.repeats, args.seed)
    out["jit"] = bench_jit()
    out["monte_carlo"] = bench_monte_carlo(problem, aff, args.mc_samples, args.repeats,
                                           args.seed)
    if args.f16_seeds:
        out["f16"] = bench_f16(args.f16_seeds, args.mc_samples, args.repeats)
    out["loadavg_start"], out["loadavg_end"] = load0, os.getloadavg()
    return out


def _verdict(ratio: float, target: float) -> str:
    return f"target ≥ {target:g}×: **{'met' if ratio >= target else 'missed'}**"


def _iteration_table(r: dict) -> list[str]:
    e, us = r["ellipsoid"], 1e6
    rows = [
        ("`rl.ellipsoid` (compiled kernel)", e["iterations"], e["library_s_per_iter"], None),
        (f"library at commit {OLD_COMMIT}", e["fd855a7"]["iterations"],
         e["fd855a7"]["s_per_iter"], (e["fd855a7"]["ratio"], 8)),
        ("plain reference, vectorized NumPy", e["vectorized"]["iterations"],
         e["vectorized"]["s_per_iter"], (e["vectorized"]["ratio"], 20)),
        ("plain reference, Python loops", e["loop"]["iterations"], e["loop"]["s_per_iter"],
         (e["loop"]["ratio"], None)),
    ]
    lines = ["| implementation | iterations timed | time / iteration [µs] | "
             "its time / `rl.ellipsoid`'s |", "|---|---|---|---|"]
    for name, k, sec, ratio in rows:
        if ratio is None:
            cell = "1"
        else:
            cell = f"**{ratio[0]:.1f}**" + (f" ({_verdict(*ratio)})" if ratio[1] else "")
        lines.append(f"| {name} | {k} | {us * sec:.0f} | {cell} |")
    return lines


def _f16_tables(f: dict) -> list[str]:
    lines = [f"F-16 (n = {f['n']}, {f['blocks']} blocks), design γ = {f['gamma']:.4g} "
             f"(γ* = {f['gamma_star']:.4g}); probability on {f['runs'][0]['n']:,} common "
             "samples:", "",
             "| seed | cut | status | iterations | updates | time [s] | P(feasible) |",
             "|---|---|---|---|---|---|---|"]
    for run in f["runs"]:
        lines.append(f"| {run['seed']} | {run['cut']} | {run['status']} | {run['iterations']} "
                     f"| {run['updates']} | {run['seconds']:.2f} | {100 * run['p']:.2f} % |")
    it = {c: [r["iterations"] for r in f["runs"] if r["cut"] == c] for c in ("central", "deep")}
    saving = 1 - np.mean(it["deep"]) / np.mean(it["central"])
    lines += ["", f"Mean iterations: central {np.mean(it['central']):.0f}, deep "
              f"{np.mean(it['deep']):.0f} (**{100 * saving:.0f} % fewer**); deep fewer on "
              f"{sum(d < c for d, c in zip(it['deep'], it['central'], strict=True))} of "
              f"{len(it['deep'])} seeds.", ""]
    p = f["lmi20"]
    lines += [f"LMI (20) at the nominal controller, {p['samples']:,} samples, {p['blocks']} "
              f"blocks of {p['size']} rows (P = {100 * p['p']:.2f} %): library "
              f"`AffineLMI.feasible` {p['library_s']:.3f} s, per-sample `eigvalsh` loop "
              f"{p['eigvalsh_s']:.2f} s: **{p['ratio']:.0f}×**; flags differ on "
              f"{p['flags_differ']} samples ({p['flags_differ_where_eigvalsh_reliable']} where "
              f"`eigvalsh` is reliable, i.e. |λ̄| > 100·m·ε·‖F‖; it is not on "
              f"{p['eigvalsh_unreliable']})."]
    return lines


def to_markdown(r: dict) -> str:
    """The results as the Markdown that docs/benchmarks.md quotes."""
    pb, e, mc, mach, jit = r["problem"], r["ellipsoid"], r["monte_carlo"], r["machine"], r["jit"]
    worst = max(e[k]["rel_diff"] for k in ("fd855a7", "vectorized", "loop"))
    dlam = max(e[k]["max_lambda_diff"] for k in ("fd855a7", "vectorized", "loop"))
    lines = [
        f"Problem: `testproblems.f16_sized(0)`, n = {pb['n']}, {pb['blocks']} blocks of "
        f"{min(pb['sizes'])}-{max(pb['sizes'])} rows, one affine Δ ~ U(-1, 1); "
        f"γ = {pb['gamma']:.4g} ({pb['gamma'] / pb['gamma_nominal']:.3g} × the nominal minimum "
        f"{pb['gamma_nominal']:.4g}). `RobustLMI.compile()`: {pb['compile_s']:.2f} s.",
        "",
        f"Ellipsoid from x = 0, radius 30, every iteration an update; best of {r['repeats']} "
        f"interleaved runs; the kernel needed {e['eigenpairs_per_iteration']:.2f} exact "
        f"eigenpairs and {e['cholesky_per_iteration']:.1f} Cholesky tests per iteration "
        f"(instead of {pb['blocks']} eigenpairs):",
        "",
        *_iteration_table(r),
        "",
        f"Same iterates: relative difference of the centres ≤ {worst:.1e}, largest |Δλ(k)| "
        f"{dlam:.1e}.",
        "",
        f"JIT: importing robustlmi {jit['import_s']:.1f} s; the first ellipsoid calls (every "
        f"kernel variant) {jit['first_call_empty_cache_s']:.1f} s with an empty numba cache "
        f"(compilation, once per installation), {jit['first_call_cached_s']:.2f} s from the "
        "cache.",
        "",
        f"Monte Carlo, {mc['samples']:,} common samples at the nominal solution "
        f"(p̂ = {100 * mc['p']:.2f} %; flags identical on all samples, nearest "
        f"|λ̄| = {mc['min_abs_lambda']:.1e}): library {mc['library_cold_s']:.4f} s (new x), "
        f"{mc['library_warm_s']:.4f} s (same x again), `eigvalsh` loop {mc['loop_s']:.2f} s: "
        f"**{mc['ratio']:.0f}×** ({mc['ratio_warm']:.0f}× warm).",
        "",
    ]
    if "f16" in r:
        lines += [*_f16_tables(r["f16"]), ""]
    lines.append(
        f"Machine: {mach['nproc']} cores, {mach['cpu']}; Python {mach['python']}, numpy "
        f"{mach['numpy']}, scipy {mach['scipy']}, numba {mach['numba']}, cvxpy {mach['cvxpy']}, "
        f"OPENBLAS_NUM_THREADS={mach['OPENBLAS_NUM_THREADS']}; load average "
        f"{r['loadavg_start'][0]:.2f} at the start, {r['loadavg_end'][0]:.2f} at the end.")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="a smoke run (about 1 min) instead of the full one (about 5 min)")
    ap.add_argument("--iters", type=int, help="library iterations (default 2000; quick 300)")
    ap.add_argument("--ref-iters", type=int, help="iterations of the fd855a7 library and the "
                    "vectorized reference (default 300; quick 60)")
    ap.add_argument("--loop-iters", type=int, help="iterations of the loop reference "
                    "(default 100; quick 20)")
    ap.add_argument("--mc-samples", type=int, help="Monte Carlo samples (default 10,000; "
                    "quick 2,000)")
    ap.add_argument("--repeats", type=int, help="timed repeats (default 3; quick 1)")
    ap.add_argument("--f16-seeds", type=int, help="seeds of the F-16 deep/central comparison "
                    "(default 5; quick 1; 0 skips part 4)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gamma-factor", type=float, default=1.02,
                    help="γ as a multiple of the nominal minimum (default 1.02)")
    ap.add_argument("--json", type=Path, default=Path(__file__).parent / "results"
                    / "bench_ellipsoid.json")
    args = ap.parse_args(argv)
    q = args.quick
    defaults = {"iters": (300, 2000), "ref_iters": (60, 300), "loop_iters": (20, 100),
                "mc_samples": (2_000, 10_000), "repeats": (1, 3), "f16_seeds": (1, 5)}
    for key, (quick, full) in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, quick if q else full)
    t0 = time.perf_counter()
    r = bench(args)
    r["wall_s"] = time.perf_counter() - t0
    r["argv"] = sys.argv[1:] if argv is None else argv
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(r, indent=2, default=str))
    print(to_markdown(r))
    print(f"total wall time {r['wall_s']:.1f} s; results in {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
