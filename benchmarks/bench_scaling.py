"""Cost growth of deterministic and randomized robust LMI methods with the number of parameters.

A synthetic LPV-like robust bounded-real problem,
`robustlmi.testproblems.lpv_bounded_real` (data ``lpv_data(seed, 8)``, so
every p shares A0, B, C and the first A_jk): a 5×5 symmetric P (n = 15),
three "grid points" j with A_j(Δ) = A0_j + (1/p) Σ_k Δ_k A_jk, Δ ~ U([-1, 1]^p),
and the blocks

    [[A_j(Δ)ᵀP + P A_j(Δ) + C_jᵀC_j, P B_j], [B_jᵀP, −γ² I]] ≺ 0   (j = 1, 2, 3),
    −P ≺ 0.

The perturbations are scaled by 1/p, so ‖Σ_k Δ_k A_jk / p‖ stays bounded and the
problem is robustly feasible for every p (the script checks it: the vertex SDP,
exact for an LMI affine in Δ, must be ``optimal``).  The deterministic methods
minimise trace(P); the nominal solution therefore lies on the boundary of the
nominal feasible set and is only partly robust, which gives the ellipsoid work.

For each p = 1, ..., 8 the script times, in one run:

* the nominal SDP (the ellipsoid's starting point);
* the vertex SDP: every block at each of the 2^p vertices;
* the scenario SDP at N = scenario_sample_size(0.1, 1e-3, n) samples;
* the ellipsoid (ε = 0.9, δ = 0.1) from the nominal solution;

and the Monte Carlo probability of feasibility of each solution on one common
sample of 10,000 Δ.  Run ``python benchmarks/bench_scaling.py --help``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

import matplotlib
import numpy as np
from machine_info import machine

import robustlmi as rl
from robustlmi import testproblems

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # after matplotlib.use("Agg")

EPS, DELTA, BETA = 0.9, 0.1, 1e-3


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    with warnings.catch_warnings():  # optimal_inaccurate shows in the table's status column
        warnings.simplefilter("ignore", UserWarning)
        out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def run_one(data: testproblems.LPVData, p: int, gamma: float, mc_samples: int, seed: int,
            radius: float) -> dict:
    """All four methods for one p; every number measured here."""
    synth = testproblems.lpv_bounded_real(p, data=data, gamma=gamma)
    problem, P, objective = synth.problem, synth.variables["P"], synth.objective
    aff, t_compile = _timed(problem.compile)
    n = aff.n
    common = aff.uncertainty.sample(mc_samples, np.random.default_rng(seed + 1000 + p))

    def prob(x) -> dict:
        if x is None:
            return {"p": None, "low": None, "high": None}
        r = rl.probability_of_feasibility(aff, x, mc_samples, samples=common)
        return {"p": r.p, "low": r.low, "high": r.high}

    row: dict = {"p": p, "n": n, "vertices": 2**p, "compile_s": t_compile}
    nom, t = _timed(problem.solve_nominal, objective)
    row["nominal"] = {"status": nom.status, "seconds": t, "blocks": nom.n_blocks,
                      "value": nom.value, **prob(nom.x)}
    ver, t = _timed(problem.solve_vertices, objective)
    row["vertices_sdp"] = {"status": ver.status, "seconds": t, "blocks": ver.n_blocks,
                           "build_s": ver.compile_time, "solve_s": ver.solve_time,
                           "value": ver.value, **prob(ver.x)}
    N = rl.scenario_sample_size(1 - EPS, BETA, n)
    sce, t = _timed(problem.solve_scenario, N, objective, rng=seed + p)
    row["scenario"] = {"status": sce.status, "seconds": t, "blocks": sce.n_blocks, "N": N,
                       "build_s": sce.compile_time, "solve_s": sce.solve_time,
                       "value": sce.value, **prob(sce.x)}
    if nom.x is None:
        row["ellipsoid"] = {"status": "no start (nominal failed)", "seconds": None}
    else:
        ell = rl.ellipsoid(aff, nom.x, radius, eps=EPS, delta=DELTA, mu=1e-12,
                           rng=seed + 2000 + p, max_iter=200_000)
        row["ellipsoid"] = {"status": ell.status, "seconds": ell.elapsed,
                            "iterations": ell.iterations, "updates": ell.updates,
                            "value": float(np.trace(aff.unpack(ell.x)[P])), **prob(ell.x)}
    return row


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.2f} %"


def to_markdown(rows: list[dict]) -> str:
    """The scaling table (GitHub Markdown)."""
    head = ("| p | vertex SDP: blocks | time [s] | status | P(feas.) | scenario SDP: N "
            "| time [s] | status | P(feas.) | ellipsoid: time [s] | iter. / upd. | status "
            "| P(feas.) | nominal SDP: time [s] | P(feas.) |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        v, s, e, nm = r["vertices_sdp"], r["scenario"], r["ellipsoid"], r["nominal"]
        et = "–" if e["seconds"] is None else f"{e['seconds']:.3f}"
        lines.append(
            f"| {r['p']} | {v['blocks']} | {v['seconds']:.2f} | {v['status']} | {_pct(v['p'])} "
            f"| {s['N']} | {s['seconds']:.2f} | {s['status']} | {_pct(s['p'])} "
            f"| {et} | {e.get('iterations', '–')} / {e.get('updates', '–')} | {e['status']} "
            f"| {_pct(e.get('p'))} | {nm['seconds']:.3f} | {_pct(nm['p'])} |")
    return head + "\n".join(lines) + "\n"


def plot_scaling(rows: list[dict], ax=None):
    """Wall time of each method against p on a log scale.

    Parameters
    ----------
    rows : list of dict
        Output of `run_one` for each p.
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new figure is made when None.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        _, ax = plt.subplots(figsize=(6.4, 4.2))
    ps = [r["p"] for r in rows]
    ax.semilogy(ps, [r["vertices_sdp"]["seconds"] for r in rows], "o-",
                label="vertex SDP (2^p × 4 blocks)")
    ax.semilogy(ps, [r["scenario"]["seconds"] for r in rows], "s-",
                label=f"scenario SDP (N = {rows[0]['scenario']['N']})")
    ell = [r["ellipsoid"]["seconds"] for r in rows]
    ok = [(q, t) for q, t in zip(ps, ell, strict=True) if t is not None]
    ax.semilogy([q for q, _ in ok], [t for _, t in ok], "^-", label="ellipsoid (from nominal)")
    ax.semilogy(ps, [r["nominal"]["seconds"] for r in rows], "x:", color="gray",
                label="nominal SDP (ellipsoid's start)")
    ax.set_xlabel("number of uncertain parameters p")
    ax.set_ylabel("wall time [s]")
    ax.set_xticks(ps)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title(f"robust bounded-real LMI, n = {rows[0]['n']}")
    return ax.figure


def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="p = 1..4, 2,000 samples (~20 s)")
    ap.add_argument("--p-max", type=int, help="largest p (default 8; quick 4)")
    ap.add_argument("--mc-samples", type=int, help="Monte Carlo samples (default 10,000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--gamma-factor", type=float, default=1.1,
                    help="γ as a multiple of the p = 1 robust minimum (default 1.1)")
    ap.add_argument("--radius", type=float, default=10.0, help="ellipsoid E(0) radius")
    ap.add_argument("--plot", type=Path, default=Path(__file__).resolve().parents[1] / "docs"
                    / "img" / "bench_scaling.png")
    ap.add_argument("--json", type=Path, default=Path(__file__).parent / "results"
                    / "bench_scaling.json")
    args = ap.parse_args(argv)
    p_max = args.p_max or (4 if args.quick else 8)
    mc = args.mc_samples or (2_000 if args.quick else 10_000)
    # always draw the data for at least 8 parameters: --quick solves the same problems
    data = testproblems.lpv_data(args.seed, max(p_max, 8))
    t0 = time.perf_counter()
    load0 = os.getloadavg()
    gamma_min = testproblems.lpv_robust_gamma(data)
    gamma = args.gamma_factor * gamma_min
    rows = []
    for p in range(1, p_max + 1):
        rows.append(run_one(data, p, gamma, mc, args.seed, args.radius))
        print(f"p = {p} done ({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    result = {"machine": machine(), "gamma": gamma, "gamma_min_p1": gamma_min,
              "radius": args.radius,
              "mc_samples": mc, "rows": rows, "wall_s": time.perf_counter() - t0,
              "loadavg_start": load0, "loadavg_end": os.getloadavg(),
              "argv": sys.argv[1:] if argv is None else argv}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2, default=str))
    fig = plot_scaling(rows)
    args.plot.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.plot, dpi=120, bbox_inches="tight")
    plt.close(fig)
    m = result["machine"]
    print(f"γ = {gamma:.4g} ({args.gamma_factor} × the p = 1 robust minimum {gamma_min:.4g}), "
          f"n = {rows[0]['n']}, Monte Carlo on {mc:,} common samples per p; "
          f"ellipsoid ε = {EPS}, δ = {DELTA}, radius {args.radius}; scenario β = {BETA}.\n")
    print(to_markdown(rows))
    print(f"Machine: {m['nproc']} cores, {m['cpu']}; Python {m['python']}, numpy {m['numpy']}, "
          f"scipy {m['scipy']}, cvxpy {m['cvxpy']}, clarabel {m['clarabel']}; load average "
          f"{load0[0]:.2f} at the start, {result['loadavg_end'][0]:.2f} at the end; "
          f"total {result['wall_s']:.1f} s.")
    print(f"plot: {args.plot}; results: {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
