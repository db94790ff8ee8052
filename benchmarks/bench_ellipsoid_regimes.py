"""The ellipsoid's time per iteration in its two regimes, against older libraries, in one run.

* ``held-out``: the worst case, `robustlmi.testproblems.f16_sized` (seed 0, γ = 1.02 ×
  the nominal minimum; n = 110, 21 blocks of 17-20 rows), started at x = 0 with radius 30 so
  that every iteration is an update.  Timed: this tree's ``rl.ellipsoid``, the library at
  ``--base`` (default 1c30c9c, before this round), the library at fd855a7 (turn 2), and the
  plain reference of the paper's Remarks 1-2 (``VectorizedReference`` of
  ``bench_ellipsoid.py``: dense rebuild, ``eigh`` of every block).  All on one Δ stream, the
  centres compared after the common iterations.
* ``f16``: the real run, the F-16 LMIs at the reproduction's design γ (ball of radius 30 about
  the nominal solution, ε = 0.9, δ = 0.1), one seed to its stop, this tree against ``--base``.

Each implementation is timed round by round (interleaved), best of ``--repeats``, in wall
time and in CPU time of this process (``time.process_time``: on a shared machine it leaves
out the time other processes held the core).  Run
``python benchmarks/bench_ellipsoid_regimes.py [--repeats 3] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import time

import numpy as np
from bench_ellipsoid import VectorizedReference, run_reference
from git_package import package_at
from machine_info import machine

import robustlmi as rl
from robustlmi import testproblems

TURN2 = "fd855a7"
OPTIONS = {"eps": 0.9, "delta": 0.1, "mu": 1e-300}


def _clock(fn) -> tuple[float, float, object]:
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w, time.process_time() - c, out


def _old_affine(lib, aff):
    """The same data as an AffineLMI of an older library."""
    return lib.AffineLMI(aff.coeffs, aff.slots, aff.uncertainty, aff.names)


def held_out(base: str, iters: int, ref_iters: int, repeats: int) -> dict:
    """Per-iteration wall and CPU time of every implementation on the worst case."""
    synth = testproblems.f16_sized(0, gamma_factor=1.02)
    aff = synth.problem.compile()
    x0 = np.zeros(aff.n)
    libs = {"this tree": (rl, aff, iters), base: None, TURN2: None}
    for commit in (base, TURN2):
        lib = package_at("robustlmi", commit)
        tp = importlib.import_module(f"{lib.__name__}.testproblems")
        libs[commit] = (lib, tp.f16_sized(0, gamma=synth.gamma).problem.compile(),
                        iters if commit == base else ref_iters)
    deltas = aff.uncertainty.sample(256 * (1 + ref_iters // 256), np.random.default_rng(1))
    ref = VectorizedReference(aff)
    best = {k: [np.inf, np.inf] for k in [*libs, "plain reference"]}
    results = {}
    for lib, a, _k in libs.values():
        lib.ellipsoid(a, x0, 30.0, max_iter=2, rng=1, **OPTIONS)  # compile or load the JIT
    for _ in range(repeats):
        for name, (lib, a, k) in libs.items():
            w, c, res = _clock(lambda lib=lib, a=a, k=k: lib.ellipsoid(
                a, x0, 30.0, max_iter=k, rng=1, **OPTIONS))
            best[name] = [min(best[name][0], w / k), min(best[name][1], c / k)]
            results[name] = res
        w, c, out = _clock(lambda: run_reference(ref, x0, 30.0, deltas[:ref_iters]))
        best["plain reference"] = [min(best["plain reference"][0], w / ref_iters),
                                   min(best["plain reference"][1], c / ref_iters)]
    mine = results["this tree"]
    if mine.updates != iters:
        raise RuntimeError(f"not every iteration updated ({mine.updates} of {iters})")
    short = rl.ellipsoid(aff, x0, 30.0, max_iter=ref_iters, rng=1, **OPTIONS)
    agree = {base: _rel(results[base].x, mine.x), TURN2: _rel(results[TURN2].x, short.x),
             "plain reference": _rel(out["x"], short.x)}
    return {"n": aff.n, "blocks": len(aff.sizes), "iterations": iters, "ref_iterations": ref_iters,
            "us_per_iteration": {k: [1e6 * v[0], 1e6 * v[1]] for k, v in best.items()},
            "ratios_wall": {k: v[0] / best["this tree"][0] for k, v in best.items()},
            "ratios_cpu": {k: v[1] / best["this tree"][1] for k, v in best.items()},
            "eigenpairs_per_iteration": mine.eigenpairs / mine.iterations,
            "relative_difference_of_centres": agree}


def _rel(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(float(np.linalg.norm(b)), 1e-300))


def f16_run(base: str, repeats: int) -> dict:
    """The reproduction's ellipsoid run (seed 0) with this tree and with ``base``."""
    from f16.aircraft.lpv_model import lpv_model
    from f16.control.interconnection import weighted_lpv_plant
    from f16.control.settings import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS
    from f16.paper.config import ReproduceConfig

    cfg = ReproduceConfig()
    gp = weighted_lpv_plant(lpv_model())
    nominal = rl.lpv.nominal_hinf(gp, radius=cfg.nominal_radius, margin=NOMINAL_MARGIN,
                                  solver_options=NOMINAL_SOLVER_OPTIONS)
    rob = rl.lpv.robust_hinf_problem(gp, cfg.gamma_factor * nominal.gamma, rl.Uniform(-1, 1))
    aff = rob.problem.compile()
    x0 = rob.x0((nominal.R, nominal.S))
    old = package_at("robustlmi", base)
    impls = {"this tree": (rl, aff), base: (old, _old_affine(old, aff))}
    best = {key: [np.inf, np.inf] for key in impls}
    runs = {}
    for _ in range(repeats):
        for name, (lib, a) in impls.items():
            w, c, res = _clock(lambda lib=lib, a=a: lib.ellipsoid(
                a, x0, cfg.radius, eps=cfg.eps, delta=cfg.delta, mu=cfg.mu, rng=0,
                max_iter=cfg.max_iter))
            best[name] = [min(best[name][0], w), min(best[name][1], c)]
            runs[name] = res
    mine = runs["this tree"]
    return {"status": mine.status, "iterations": mine.iterations, "updates": mine.updates,
            "same_iterations": mine.iterations == runs[base].iterations,
            "relative_difference": _rel(runs[base].x, mine.x),
            "seconds": {k: v for k, v in best.items()},
            "us_per_iteration_cpu": {k: 1e6 * v[1] / mine.iterations for k, v in best.items()},
            "ratio_cpu": best[base][1] / best["this tree"][1],
            "ratio_wall": best[base][0] / best["this tree"][0]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="1c30c9c")
    parser.add_argument("--iters", type=int, default=2000)
    parser.add_argument("--ref-iters", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-f16", action="store_true")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    out = {"machine": machine(), "load_start": os.getloadavg()}
    print(json.dumps(out["machine"]), f"load {out['load_start']}", flush=True)
    out["held_out"] = held_out(args.base, args.iters, args.ref_iters, args.repeats)
    print(json.dumps(out["held_out"], indent=1), flush=True)
    if not args.no_f16:
        out["f16"] = f16_run(args.base, args.repeats)
        print(json.dumps(out["f16"], indent=1), flush=True)
    out["load_end"] = os.getloadavg()
    print(f"load at end {out['load_end']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
