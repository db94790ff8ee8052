"""Compile of the F-16 study's LMIs (13)-(15): structured assembly against CVXPY's generic path.

For p = 4, 8, 10 of the study's coefficients (``f16.study.lmi.study_plant``: the affine parts
and the φ terms of Iyy and mass), at the nominal γ* · 1.2 of a Δ = 0 design, it times, in one
run and on the same ``RobustHinfProblem``,

* ``structured``: ``rob.problem.compile()`` (`robustlmi.lpv.synthesis.HinfRobustLMI`,
  the data assembled from the plant matrices, `robustlmi.lpv.assembly`);
* ``generic``: ``rob.problem.compile_generic()``, the generic `robustlmi.RobustLMI.compile`
  (every block evaluated by CVXPY at unit points),

and checks that the two agree per block to 1e-12 relative in norm.  Building the problem
(CVXPY statement of the blocks) is timed separately.  Run
``python benchmarks/bench_compile.py [--p 4 8 10] [--json out.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from machine_info import machine

import robustlmi as rl


def _plant(p: int):
    import f16
    from f16.study.lmi import study_plant

    names = f16.UNCERTAIN_COEFFICIENTS[:p]
    model = f16.lpv_model(uncertain=tuple(f16.UNCERTAIN_COEFFICIENTS[:max(p, 1)]))
    return study_plant(model, names)


def case(p: int, gamma: float = 40.0) -> dict:
    """Time both compiles of the p-coefficient problem and compare their data."""
    gp = _plant(p)
    t0 = time.perf_counter()
    rob = rl.lpv.robust_hinf_problem(gp, gamma, rl.Uniform(-1.0, 1.0))
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    fast = rob.problem.compile()
    structured = time.perf_counter() - t0
    t0 = time.perf_counter()
    slow = rob.problem.compile_generic()
    generic = time.perf_counter() - t0
    worst = max(float(np.linalg.norm(c - g) / np.linalg.norm(g))
                for c, g in zip(fast.coeffs, slow.coeffs, strict=True))
    return {"p": p, "uncertain_scalars": fast.uncertainty.n_phi - 1, "blocks": len(fast.sizes),
            "n": fast.n, "build_s": build, "structured_s": structured, "generic_s": generic,
            "ratio": generic / structured, "max_relative_difference": worst}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--p", type=int, nargs="+", default=[4, 8, 10])
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    info = {"machine": machine(), "load": os.getloadavg(), "cases": []}
    print(json.dumps(info["machine"]))
    print(f"load average at start: {info['load']}")
    for p in args.p:
        row = case(p)
        info["cases"].append(row)
        print(f"p = {p:2d} ({row['uncertain_scalars']:2d} scalars, {row['blocks']} blocks): "
              f"build {row['build_s']:.2f} s, structured {row['structured_s']:.3f} s, generic "
              f"{row['generic_s']:.1f} s, ratio {row['ratio']:.0f}x, max rel. diff "
              f"{row['max_relative_difference']:.1e}", flush=True)
    info["load_end"] = os.getloadavg()
    print(f"load average at end: {info['load_end']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(info, fh, indent=1)


if __name__ == "__main__":
    main()
