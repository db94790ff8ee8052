"""γ and time of ``rl.lpv.hinfsyn`` on the benchmark plants, against ``control.hinfsyn``.

For every plant of `robustlmi.lpv.example_plants.BENCHMARKS` (COMPleib aircraft,
helicopter, reactor, decentralised and distillation plants, textbook plants with D11 ≠ 0
and D22 ≠ 0, the badly scaled Wu et al. LPV example at ρ = 0.3):

* ``rl.lpv.hinfsyn(plant, backoff=1.05)``: status, γ_min, its distance to the independent
  reference of `robustlmi.lpv.example_plants.REFERENCE_GAMMA`, whether every closed
  loop verified, the fastest controller pole and the wall time;
* python-control's ``hinfsyn`` (SLICOT SB10AD, Riccati γ-iteration) where it applies
  (D12 of full column rank, D21 of full row rank): the γ it returns, the closed-loop norm
  its controller actually achieves (independent norm) and the wall time; "refused" where
  SLICOT rejects the plant.

Part 2 times `robustlmi.lpv.hinf_norm` on the verified closed loops (stiff ones
included: controller poles up to 1e9 rad/s) with the default 200-point sweep against a
2,000-point sweep, both certified by the same Hamiltonian test, and reports the largest
relative difference of the norms (issue 13's speed item).

Run ``python benchmarks/bench_hinfsyn.py [--plants AC2,HE1] [--out bench_hinfsyn.json]``;
it prints Markdown tables for ``docs/benchmarks.md``.

``--paths 10,20,40,100`` instead times hinfsyn's two paths on random regular plants of those
orders (3 disturbances, 2 controls, 3 controlled outputs, 2 measurements, one unstable mode;
benchmark plants by name too, e.g. ``--paths SCHERER,AC4``) against ``control.hinfsyn``
and, where installed, dkpy's ``HinfSynLmi`` (a benchmark-only
dependency: ``pip install --no-deps dkpy``), all in one run after one untimed warm-up call
of each (imports, first calls); the LMI path and dkpy only up
to ``--lmi-max`` states (dkpy up to ``--dkpy-max``), python-control up to ``--control-max``;
the LMI path's row also records its min-γ passes and the seconds of each step;
``--repeat k`` times the LMI path and dkpy k times each (interleaved, each call after a
garbage collection) and keeps the fastest. Each γ is
checked by an
independent closed-loop norm of its controller; ``--singular also`` (or ``only``) adds
plants with D21's second row zero (the LMI path and dkpy).
"""

from __future__ import annotations

import argparse
import gc
import json
import sys
import time
import warnings

import numpy as np
from machine_info import machine

import robustlmi as rl
from robustlmi.lpv import example_plants as ex

LOOPS: list = []  # verified closed loops (A, B, C, D), for part 2


def run_hinfsyn(plant) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        t0 = time.perf_counter()
        res = rl.lpv.hinfsyn(plant, backoff=1.05)
        seconds = time.perf_counter() - t0
    if res.controller is not None:
        c = res.controller
        cl = rl.lpv.closed_loop_matrices(plant, c.A[0], c.B[0], c.C[0], c.D[0])
        LOOPS.append((cl.A, cl.B, cl.C, cl.D))
    return {
        "status": res.status,
        "gamma_min": res.gamma_min,
        "verified": res.verified,
        "worst_over_gamma": None if res.check is None else res.check.worst / res.gamma,
        "pole_max": res.controller_pole_max,
        "method": res.method,
        "seconds": seconds,
    }


def run_control(plant) -> dict:
    import control

    if not rl.lpv.is_regular(plant):
        return {"status": "not applicable (singular D12/D21)"}
    P = plant.to_statespace()
    t0 = time.perf_counter()
    try:
        K, _, gam, _ = control.hinfsyn(P, plant.n_y, plant.n_u)
    except Exception as exc:  # SLICOT's refusals come as ValueError/ArithmeticError
        return {
            "status": f"refused: {str(exc).strip().splitlines()[0][:60]}",
            "seconds": time.perf_counter() - t0,
        }
    seconds = time.perf_counter() - t0
    achieved = rl.lpv.hinf_norm(rl.lpv.closed_loop(plant, K))  # inf: the loop is unstable
    return {"status": "ok", "gamma": float(gam), "achieved": float(achieved), "seconds": seconds}


def random_regular(n: int, seed: int = 1, singular: bool = False):
    """Random plant of order n (the draws of random_plant(seed, n, 3, 2, 3, 2, unstable=True))."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n))
    A = A - (np.max(np.linalg.eigvals(A).real) - 0.5) * np.eye(n)
    B1, B2 = rng.normal(size=(n, 3)), rng.normal(size=(n, 2))
    C1, C2 = rng.normal(size=(3, n)), rng.normal(size=(2, n))
    D12, D21 = rng.normal(size=(3, 2)), rng.normal(size=(2, 3))
    if singular:
        D21[1] = 0.0
    return rl.lpv.GeneralizedPlant(A, B1, B2, C1, C2, np.zeros((3, 3)), D12, D21, np.zeros((2, 2)))


def _timed(fn):
    # Collect the previous call's garbage first: interleaved with dkpy, our median time on
    # MIXSENS doubled (43 -> 90 ms) from collecting dkpy's CVXPY objects inside our call.
    gc.collect()
    t0 = time.perf_counter()
    try:
        out = fn()
    except Exception as exc:  # the peers' failures are reported, not raised
        return {
            "status": f"failed: {str(exc).strip().splitlines()[0][:50]}",
            "seconds": time.perf_counter() - t0,
        }
    return {**out, "seconds": time.perf_counter() - t0}


def _ours(plant, path: str) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        res = rl.lpv.hinfsyn(plant, path=path)
    return {
        "status": res.status,
        "gamma": res.gamma_min,
        "verified": bool(res.verified),
        "passes": len(res.passes),
        "steps": {k: round(v, 3) for k, v in res.seconds.items()},
    }


def _python_control(plant) -> dict:
    import control

    K, _, gam, _ = control.hinfsyn(plant.to_statespace(), plant.n_y, plant.n_u)
    return {
        "status": "ok",
        "gamma": float(gam),
        "achieved": rl.lpv.hinf_norm(rl.lpv.closed_loop(plant, K)),
    }


def _dkpy(plant) -> dict:
    import dkpy

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        K, _, gam, info = dkpy.HinfSynLmi().synthesize(plant.to_statespace(), plant.n_y, plant.n_u)
    if K is None:  # dkpy returns no controller unless CVXPY's status is "optimal"
        return {"status": f"no controller (objective {info.get('result', float('nan')):.6g})"}
    return {
        "status": "ok",
        "gamma": float(gam),
        "achieved": rl.lpv.hinf_norm(rl.lpv.closed_loop(plant, K)),
    }


def paths_case(
    orders,
    lmi_max: int,
    singular: str,
    control_max: int,
    dkpy_max: int | None = None,
    repeat: int = 1,
) -> list[dict]:
    """Both hinfsyn paths, python-control and dkpy on random plants, one run.

    ``singular``: "no" (regular plants only), "also" or "only" (D21's second row zero of
    the random plants; benchmark plants by name run once). dkpy runs up to ``dkpy_max``
    states (default ``lmi_max``); the LMI path and dkpy are timed ``repeat`` times each
    (interleaved), the fastest kept.
    """
    dkpy_max = lmi_max if dkpy_max is None else dkpy_max
    import importlib.util

    has_dkpy = importlib.util.find_spec("dkpy") is not None
    warm = ex.benchmark_plant("SCHERER")  # imports and first calls, untimed
    _ours(warm, "lmi")
    if has_dkpy:
        _dkpy(warm)
    cases = [(n, False) for n in orders] if singular != "only" else []
    cases += [(n, True) for n in orders if isinstance(n, int)] if singular != "no" else []
    rows = []
    for n, sing in cases:
        plant = ex.benchmark_plant(n) if isinstance(n, str) else random_regular(n, singular=sing)
        sing = sing or not rl.lpv.is_regular(plant)
        row = {"n": n if isinstance(n, int) else f"{n} ({plant.n_x})", "singular": sing}
        n = plant.n_x
        if not sing:
            row["riccati"] = _timed(lambda p=plant: _ours(p, "riccati"))
            if n <= control_max:
                row["control"] = _timed(lambda p=plant: _python_control(p))
        if n <= lmi_max:
            for _ in range(repeat):
                lmi = _timed(lambda p=plant: _ours(p, "lmi"))
                if lmi["seconds"] < row.get("lmi", {"seconds": np.inf})["seconds"]:
                    row["lmi"] = lmi
                if has_dkpy and n <= dkpy_max:
                    dk = _timed(lambda p=plant: _dkpy(p))
                    if dk["seconds"] < row.get("dkpy", {"seconds": np.inf})["seconds"]:
                        row["dkpy"] = dk
        rows.append(row)
        print(
            f"n={n} singular={sing}: "
            + ", ".join(
                f"{k} {v.get('gamma', v['status'])} ({v['seconds']:.2f} s)"
                for k, v in row.items()
                if isinstance(v, dict)
            ),
            file=sys.stderr,
        )
    return rows


def print_paths(rows: list[dict]) -> None:
    """The paths case as a Markdown table, every time as a ratio to python-control's."""
    print(
        "| n_x | D21 | hinfsyn Riccati γ_min [s] | hinfsyn LMI γ_min [s] | control.hinfsyn γ "
        "(its loop) [s] | dkpy γ (its loop) [s] | Riccati / control | LMI / dkpy |"
    )
    print("|---:|---|---|---|---|---|---:|---:|")

    def cell(r, key):
        v = r.get(key)
        if v is None:
            return "—"
        if "gamma" not in v:
            return f"{v['status']} ({v['seconds']:.2f} s)"
        loop = f" ({fmt(v['achieved'])})" if "achieved" in v else ""
        k = v.get("passes", 0)
        passes = f", {k} min-γ pass{'es' if k > 1 else ''}" if k else ""
        return f"{fmt(v['gamma'])}{loop} ({v['seconds']:.2f} s{passes})"

    def ratio(r, a, b):
        if a not in r or b not in r or "gamma" not in r[a] or "gamma" not in r[b]:
            return "—"
        return f"{r[a]['seconds'] / r[b]['seconds']:.3g}"

    for r in rows:
        print(
            f"| {r['n']} | {'singular' if r['singular'] else 'full rank'} | "
            f"{cell(r, 'riccati')} | {cell(r, 'lmi')} | {cell(r, 'control')} | "
            f"{cell(r, 'dkpy')} | {ratio(r, 'riccati', 'control')} | {ratio(r, 'lmi', 'dkpy')} |"
        )


def fmt(x, spec=".6g") -> str:
    return "—" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--plants", default=",".join(ex.BENCHMARKS), help="comma-separated names (default: all)"
    )
    parser.add_argument("--out", default=None, help="write the rows as JSON here")
    parser.add_argument("--paths", default=None, help="orders n, e.g. 10,20,40,100: the paths case")
    parser.add_argument("--lmi-max", type=int, default=20, help="largest n for the LMI path")
    parser.add_argument(
        "--singular", choices=("no", "also", "only"), default="no", help="singular plants"
    )
    parser.add_argument(
        "--control-max", type=int, default=100, help="largest n for control.hinfsyn"
    )
    parser.add_argument(
        "--dkpy-max", type=int, default=None, help="largest n for dkpy (default: --lmi-max)"
    )
    parser.add_argument(
        "--repeat", type=int, default=1, help="time the LMI path and dkpy this often, keep best"
    )
    args = parser.parse_args(argv)
    if args.paths:
        orders = [int(n) if n.isdigit() else n for n in args.paths.split(",")]
        rows = paths_case(
            orders, args.lmi_max, args.singular, args.control_max, args.dkpy_max, args.repeat
        )
        print(f"machine: {json.dumps(machine())}\n")
        print_paths(rows)
        if args.out:
            with open(args.out, "w", encoding="utf-8") as fh:
                json.dump({"machine": machine(), "paths": rows}, fh, indent=2)
        return 0
    names = [n for n in args.plants.split(",") if n]
    unknown = [n for n in names if n not in ex.BENCHMARKS]
    if unknown:
        print(f"unknown plants: {', '.join(unknown)}; known: {', '.join(ex.BENCHMARKS)}")
        return 2
    rows = []
    for name in names:
        plant = ex.benchmark_plant(name)
        ref, source = ex.REFERENCE_GAMMA[name]
        ours, theirs = run_hinfsyn(plant), run_control(plant)
        rows.append(
            {
                "plant": name,
                "n_x": plant.n_x,
                "reference": ref,
                "source": source,
                "hinfsyn": ours,
                "control": theirs,
            }
        )
        print(
            f"{name}: {ours['status']} γ_min={fmt(ours['gamma_min'])} "
            f"({ours['seconds']:.2f} s); control: {theirs['status']}",
            file=sys.stderr,
        )
    print(f"machine: {json.dumps(machine())}\n")
    print(
        "| plant | n_x | reference γ | hinfsyn γ_min | rel. to ref. | verified | fastest "
        "pole [rad/s] | time [s] | control.hinfsyn γ | its loop's norm | time [s] |"
    )
    print("|---|---:|---:|---:|---:|:---:|---:|---:|---:|---:|---:|")
    for r in rows:
        o, c = r["hinfsyn"], r["control"]
        rel = (
            None
            if o["gamma_min"] is None or not r["reference"]
            else o["gamma_min"] / r["reference"] - 1
        )
        if c["status"] == "ok":
            ca = fmt(c["achieved"]) if np.isfinite(c["achieved"]) else "∞ (unstable loop)"
            cg, ct = fmt(c["gamma"]), f"{c['seconds']:.2f}"
        else:
            cg, ca, ct = c["status"], "", fmt(c.get("seconds"), ".2f")
        print(
            f"| {r['plant']} | {r['n_x']} | {fmt(r['reference'])} | {fmt(o['gamma_min'])} | "
            f"{fmt(rel, '+.1e')} | {'yes' if o['verified'] else o['status']} | "
            f"{fmt(o['pole_max'], '.3g')} | {o['seconds']:.2f} | {cg} | {ca} | {ct} |"
        )
    sweep = compare_sweeps(LOOPS)
    print(
        f"\nPart 2: hinf_norm on the {sweep['loops']} verified closed loops, 3 repeats "
        "(best kept)\n"
    )
    print("| sweep | total time [s] | ratio | max rel. difference of the norms |")
    print("|---|---:|---:|---:|")
    print(f"| 2,000 points | {sweep['dense_s']:.3f} | 1 | — |")
    print(
        f"| 200 points (default) | {sweep['coarse_s']:.3f} | "
        f"{sweep['dense_s'] / sweep['coarse_s']:.2f}× faster | {sweep['max_rel_diff']:.1e} |"
    )
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            json.dump({"machine": machine(), "rows": rows, "sweep": sweep}, fh, indent=2)
    return 0


def compare_sweeps(loops, repeats: int = 3) -> dict:
    """Best-of-``repeats`` time of every loop's norm with 200 and with 2,000 sweep points."""
    best = {}
    norms = {}
    for n_grid in (2000, 200):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            norms[n_grid] = [rl.lpv.hinf_norm(*abcd, n_grid=n_grid) for abcd in loops]
            times.append(time.perf_counter() - t0)
        best[n_grid] = min(times)
    diff = max(abs(a - b) / b for a, b in zip(norms[200], norms[2000], strict=True))
    return {"loops": len(loops), "dense_s": best[2000], "coarse_s": best[200], "max_rel_diff": diff}


if __name__ == "__main__":
    raise SystemExit(main())
