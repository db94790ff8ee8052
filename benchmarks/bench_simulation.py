"""Benchmark: batched closed-loop doublet simulation vs a loop of per-sample solve_ivp runs.

Builds the two LPV controllers on the F-16 weighted plant (10 grid points):

* nominal: (R, S) of the nominal LMIs (13)-(15) (Δ = 0, radius 1e4) at γ*(1 + 1e-3), from a
  feasibility solve. The controller at γ* itself (``nominal_hinf``'s R, S) currently has an
  unstable pole near +3e5 rad/s at the grid points (I − RS is singular to 1e-7 there), which the
  L-stable integrator would silently damp; the interior point 0.1 % above γ* has poles up to
  ≈ 6e6 rad/s, all stable, and stable closed loops at every point.
* robust: (R, S) of the vertex SDP (Δ = ±1 at every point, exact for this affine problem) at
  1.24 γ*; poles up to ≈ 3e4 rad/s. (The randomized ellipsoid solution belongs to the
  reproduction pipeline; the simulation does not care where R, S come from.)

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
from f16.simulate import simulate, simulate_solve_ivp
from robustlmi import lpv
from robustlmi.lpv.synthesis import _radius_block, hinf_lmis, state_scaling
from robustlmi.problem import RobustLMI


def build_controllers():
    """Nominal and robust LPV controllers (see the module docstring)."""
    gp = weighted_lpv_plant()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # nominal_hinf warns about the optimum's controller
        nom = lpv.nominal_hinf(gp)
    g_star = nom.gamma
    g_nom = g_star * (1 + 1e-3)
    feas = hinf_lmis(gp, g_nom, uncertain=False, scaling=state_scaling(gp))
    sol = RobustLMI([*feas.blocks, _radius_block(feas, 1e4)]).solve_nominal(margin=1e-9)
    if not sol.success:
        raise RuntimeError(f"nominal feasibility solve: {sol.status}")
    Rn, Sn = feas.unscale(sol.variables[feas.R], sol.variables[feas.S])
    k_nom = lpv.synthesize_controller(gp, Rn, Sn, g_nom)
    g_rob = 1.24 * g_star
    prob = lpv.robust_hinf_problem(gp, g_rob, rl.Uniform(-1, 1))
    vert = prob.problem.solve_vertices()
    if not vert.success:
        raise RuntimeError(f"vertex SDP at 1.24 γ*: {vert.status}")
    k_rob = lpv.synthesize_controller(gp, vert.variables[prob.R], vert.variables[prob.S], g_rob)
    return g_star, (g_nom, k_nom), (g_rob, k_rob)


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
