"""Benchmark: batched closed-loop doublet simulation vs a loop of per-sample solve_ivp runs.

Builds the two LPV controllers of the reproduction on the F-16 weighted plant (10 grid points),
at the design level γ = (60/48.47)·γ*:

* nominal: the (R, S) of ``nominal_hinf`` (radius 1e4, margin and tolerances of
  ``f16.reproduce``);
* robust: the (R, S) of the vertex SDP (Δ = ±1 at every point, exact for this affine problem).
  (The randomized ellipsoid solution belongs to the reproduction pipeline; the simulation does
  not care where R, S come from.)

Then 100 uniform Cmq samples × 2 controllers × 20 s, once batched (``f16.simulate.simulate``,
fixed step 0.01 s) and once as a loop of per-sample ``solve_ivp`` runs (LSODA, rtol 1e-6,
atol 1e-9, the fastest of BDF/LSODA/Radau here) of the same right-hand side. The loop is timed
on ``--loop-samples`` samples per controller and extrapolated linearly to 100 (each run is
independent, so the cost is linear in the count). Prints the times, the ratio, the agreement
on the timed samples and the metric summaries; ``--figure PATH`` saves Figure 2.

Run: ``python benchmarks/bench_simulation.py [--loop-samples 5] [--figure fig2.png]``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import robustlmi as rl
from f16.interconnection import weighted_lpv_plant
from f16.metrics import doublet_metrics, summarize
from f16.plots import plot_doublet_responses
from f16.reproduce import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS
from f16.simulate import simulate, simulate_solve_ivp
from robustlmi import lpv


def build_controllers():
    """Nominal and robust LPV controllers (see the module docstring)."""
    gp = weighted_lpv_plant()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rl.InaccurateSolutionWarning)
        nom = lpv.nominal_hinf(gp, radius=1e4, margin=NOMINAL_MARGIN,
                               solver_options=NOMINAL_SOLVER_OPTIONS)
    g_star = nom.gamma
    gamma = 60 / 48.47 * g_star
    k_nom = lpv.synthesize_controller(gp, nom.R, nom.S, gamma)
    prob = lpv.robust_hinf_problem(gp, gamma, rl.Uniform(-1, 1))
    vert = prob.problem.solve_vertices(margin=NOMINAL_MARGIN, radius=1e4)
    if not vert.success:
        raise RuntimeError(f"vertex SDP at the design γ: {vert.status}")
    k_rob = lpv.synthesize_controller(gp, *prob.unpack(vert.x), gamma)
    return g_star, (gamma, k_nom), (gamma, k_rob)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--loop-samples", type=int, default=5)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--figure", default=None)
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    g_star, (g_nom, k_nom), (g_rob, k_rob) = build_controllers()
    print(f"controllers built in {time.perf_counter() - t0:.1f} s: γ* = {g_star:.4f}; "
          f"nominal at {g_nom:.4f} (poles ≤ {k_nom.pole_magnitude_max():.3g} rad/s), "
          f"robust at {g_rob:.4f} (poles ≤ {k_rob.pole_magnitude_max():.3g} rad/s)")

    rng = np.random.default_rng(args.seed)
    cmq = rng.uniform(-1, 1, args.samples)
    results, t_batch = {}, {}
    for name, k in (("nominal", k_nom), ("robust", k_rob)):
        t1 = time.perf_counter()
        results[name] = simulate(k, cmq=cmq)
        t_batch[name] = time.perf_counter() - t1
    total_batch = sum(t_batch.values())
    print(f"batched: {args.samples} samples × 2 controllers × 20 s: {total_batch:.1f} s "
          f"(nominal {t_batch['nominal']:.1f} s, robust {t_batch['robust']:.1f} s)")

    loop_total = 0.0
    for name, k in (("nominal", k_nom), ("robust", k_rob)):
        r = results[name]
        times, devs = [], []
        for i in range(args.loop_samples):
            t1 = time.perf_counter()
            ref = simulate_solve_ivp(k, cmq[i], t_eval=r.t, method="LSODA", rtol=1e-6, atol=1e-9)
            times.append(time.perf_counter() - t1)
            # compare up to the departure of the batched sample (it is frozen there)
            keep = r.t < (r.departure_time[i] if r.departed[i] else np.inf)
            devs.append(np.degrees(np.max(np.abs(r.gamma[keep, i] - ref.gamma[keep, 0]))))
        per = float(np.mean(times))
        est = per * args.samples
        loop_total += est
        print(f"solve_ivp loop, {name}: {per:.2f} s per sample (mean of {args.loop_samples}, "
              f"min {min(times):.2f}, max {max(times):.2f}) → {est:.0f} s for {args.samples} "
              f"(extrapolated); max |Δγ| batched vs solve_ivp on them: {max(devs):.3g}°")
    print(f"ratio (loop / batched): {loop_total / total_batch:.1f}×")

    for name, r in results.items():
        s = summarize(doublet_metrics(r))
        print(f"\n{name} controller: {r.message}\n{s.table()}")
    if args.figure:
        fig = plot_doublet_responses(
            [results["nominal"], results["robust"]],
            titles=["(a) nominal controller", "(b) robust controller"],
        )
        fig.savefig(args.figure, dpi=120, bbox_inches="tight")
        print(f"figure saved to {args.figure}")


if __name__ == "__main__":
    main()
