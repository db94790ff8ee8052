"""The cost of a parameter-dependent Lyapunov function on the F-16 (issue 11, items 4-5).

1. Rate bounds from the airframe: the constant-Lyapunov ``hinfsyn`` controller flies the
   nonlinear doublet campaign (``f16.simulate``, 20 Cmq samples); the largest |V̇| [ft/s²]
   and |α̇| [deg/s] seen, times a margin of 2, are the rate bounds.
2. ``hinfsyn`` (min γ, controller, frozen-loop check) with constant R, S (k = 1, the
   paper) and with the basis {1, V̂, α̂} (V̂ = (V - 180)/20, α̂ = (α - 35)/10).
3. The ellipsoid algorithm (the reproduction's ε, δ, μ, radius, central cuts) on the
   robust problem (13)-(15) at ``gamma_factor`` times each γ_min, from the pair that
   certifies γ_min: iterations, seconds, status, and the Monte Carlo probability.

Run ``python benchmarks/bench_rate_bounded.py`` (minutes on 2 cores; ``--samples`` sets
the Monte Carlo size, default 10,000). Prints JSON.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings

from machine_info import machine

import robustlmi as rl
from f16.interconnection import weighted_lpv_plant
from f16.lpv_model import lpv_model
from f16.rate_bounded import doublet_rates, lyapunov_basis_functions, rate_bounds
from f16.reproduce import ReproduceConfig
from f16.simulate import simulate


def basis():
    """The basis {1, V̂, α̂} (one place: `f16.rate_bounded`)."""
    return lyapunov_basis_functions()


def design(gp, **kwargs):
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = rl.lpv.hinfsyn(gp, **kwargs)
    return res, time.perf_counter() - t0


def airframe_rate_bounds(res) -> tuple[list[tuple[float, float]], dict]:
    """Twice the largest |V̇|, |α̇| of the constant design's nonlinear doublet campaign
    (`f16.rate_bounded.doublet_rates` and `f16.rate_bounded.rate_bounds`)."""
    seen = doublet_rates(simulate(res.controller, 20, rng=0))
    return rate_bounds(seen), seen


def randomized(gp, cfg, res, gamma, basis_fns, rates, n_samples):
    rob = rl.lpv.robust_hinf_problem(
        gp, gamma, rl.Uniform(-1, 1), basis=basis_fns, rate_bounds=rates
    )
    aff = rob.problem.compile()
    x0 = rob.x0(res)
    t0 = time.perf_counter()
    run = rl.ellipsoid(aff, x0, cfg.radius, eps=cfg.eps, delta=cfg.delta, mu=cfg.mu, rng=0)
    seconds = time.perf_counter() - t0
    prob = rl.probability_of_feasibility(aff, run.x, n_samples, rng=1)
    return {
        "n": aff.n,
        "blocks": len(rob.problem.blocks),
        "gamma": gamma,
        "status": run.status,
        "iterations": run.iterations,
        "updates": run.updates,
        "max_updates": run.max_updates,
        "seconds": seconds,
        "probability": {"p": prob.p, "low": prob.low, "high": prob.high, "n": prob.n},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10_000)
    args = parser.parse_args()
    cfg = ReproduceConfig()
    gp = weighted_lpv_plant(lpv_model())
    out: dict = {"machine": machine()}
    runs = {}
    runs["k=1"] = design(gp)
    rates, out["doublet_rates"] = airframe_rate_bounds(runs["k=1"][0])
    out["rate_bounds"] = rates
    runs["{1, V, alpha}"] = design(gp, basis=basis(), rate_bounds=rates)
    for name, (res, seconds) in runs.items():
        entry = {
            "gamma_min": res.gamma_min,
            "status": res.status,
            "verified": res.verified,
            "worst_frozen_norm": None if res.check is None else res.check.worst,
            "seconds": seconds,
        }
        if res.R_min is not None:
            fns, rb = (None, None) if name == "k=1" else (basis(), rates)
            entry["ellipsoid"] = randomized(
                gp,
                cfg,
                (res.R_min, res.S_min),
                cfg.gamma_factor * res.gamma_min,
                fns,
                rb,
                args.samples,
            )
        out[name] = entry
        print(json.dumps({name: entry}, default=float), flush=True)
    print(json.dumps(out, indent=2, default=float))


if __name__ == "__main__":
    main()
