"""Benchmark: the batched nonlinear doublet campaign, against per-sample solve_ivp and at scale.

Builds the two LPV controllers of the reproduction on the F-16 weighted plant (10 grid points),
at the design level γ = (60/48.47)·γ*:

* nominal: the (R, S) of ``nominal_hinf`` (radius 1e4, margin and tolerances of
  ``f16.reproduce``);
* robust: the (R, S) of the vertex SDP (Δ = ±1 at every point, exact for this affine problem).

Then, in one run, on the default 20-s, ±10° doublet (fixed step 0.01 s):

1. compile time of the numba kernels in a fresh process with an empty cache (``--no-cold`` to
   skip), and the fixed cost of a call: a 1-step and a 1-sample run;
2. ``--samples`` uniform Cmq samples × 2 controllers: in one ``simulate_controllers`` batch,
   as two ``simulate`` calls, and with the unoptimised NumPy loop that the tests keep as the
   reference (``tests/f16/test_simulate_reference.py``), with the largest deviation from it;
3. a loop of per-sample ``solve_ivp`` runs (LSODA, rtol 1e-6, atol 1e-9) of the same
   right-hand side, timed on ``--loop-samples`` samples per controller and extrapolated
   linearly (each run is independent), with its agreement;
4. a ``--big``-sample campaign of the robust controller, recorded every 0.1 s, serial: this
   code against the previous path — ``f16`` at commit ``--old`` (default f45785e, before the
   compiled plant and the fused stage kernels), unpacked from git history and run in the same
   process (`git_package`) — wall and CPU seconds, their ratio and the largest deviation
   between the two; with ``--workers N`` also on a ``ProcessPoolExecutor`` (4 chunks);
5. the plant's right-hand side alone on the campaign's final states: the compiled kernel
   (`f16.plant_kernel.plant_rows`) against `f16.state_derivative`, per row.

Prints everything, writes ``benchmarks/results/bench_simulation.json`` and, with
``--figure PATH``, Figure 2.

Run: ``python benchmarks/bench_simulation.py [--samples 100] [--loop-samples 3] [--big 10000]
[--old f45785e] [--workers 0] [--figure fig2.png]``; ``--quick`` for a smoke run (≈ 2 min).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from git_package import package_at
from machine_info import machine

import robustlmi as rl
from f16 import UNCERTAIN_COEFFICIENTS, state_derivative
from f16.command import Doublet
from f16.interconnection import weighted_lpv_plant
from f16.metrics import doublet_metrics, summarize
from f16.plant_kernel import MODEL_CODES, plant_rows
from f16.plots import plot_doublet_responses
from f16.reproduce import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS
from f16.simulate import simulate, simulate_controllers, simulate_solve_ivp
from f16.trim import trim
from robustlmi import lpv

ROOT = Path(__file__).resolve().parents[1]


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
    return g_star, gamma, {"nominal": k_nom, "robust": k_rob}


def _reference_module():
    """The unoptimised loop kept in the tests (loaded by path: tests are not a package)."""
    path = ROOT / "tests" / "f16" / "test_simulate_reference.py"
    spec = importlib.util.spec_from_file_location("simulation_reference", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _timed(fn, *args, **kwargs):
    t = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t


def cold_compile_seconds() -> float:
    """First call of the compiled kernels in a fresh process with an empty numba cache."""
    code = (
        "import time, numpy as np; from f16.simulate import simulate, Doublet; "
        "from robustlmi.lpv import LPVController; from f16 import DESIGN_POINTS; "
        "p = np.array(DESIGN_POINTS); m = len(p); "
        "k = LPVController(p, -np.tile(np.eye(2), (m, 1, 1)), np.ones((m, 2, 4)), "
        "np.zeros((m, 2, 2))); "
        "t = time.perf_counter(); simulate(k, cmq=[0.0], doublet=Doublet(start=0.0, "
        "width=0.01, duration=0.01)); print(time.perf_counter() - t)"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
        run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)
    return float(run.stdout.strip().splitlines()[-1])


def _timed_cpu(fn, *args, **kwargs):
    """(result, wall seconds, CPU seconds of this process)."""
    t, c = time.perf_counter(), time.process_time()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t, time.process_time() - c


def plant_per_row(x: np.ndarray, u: np.ndarray, repeats: int = 5) -> dict:
    """Best-of-``repeats`` time per row [ns] of the compiled plant and of the NumPy one."""
    d = np.zeros((x.shape[0], len(UNCERTAIN_COEFFICIENTS)))
    d[:, UNCERTAIN_COEFFICIENTS.index("Cmq")] = np.linspace(-1, 1, x.shape[0])
    out = np.empty((x.shape[0], 6))
    best = {"compiled_ns": np.inf, "numpy_ns": np.inf}
    for _ in range(repeats):
        _, t = _timed(plant_rows, x, u, d, 0.30, MODEL_CODES["tables"], out)
        best["compiled_ns"] = min(best["compiled_ns"], t / x.shape[0] * 1e9)
        ref, t = _timed(state_derivative, x, u, delta=d, xcg=0.30)
        best["numpy_ns"] = min(best["numpy_ns"], t / x.shape[0] * 1e9)
    best["max_rel_difference"] = float(np.max(np.abs(out - ref) / np.maximum(np.abs(ref),
                                                                              1e-300)))
    return best


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--loop-samples", type=int, default=3)
    ap.add_argument("--big", type=int, default=10_000)
    ap.add_argument("--workers", type=int, default=0,
                    help="also run the big campaign on N processes (0: skip)")
    ap.add_argument("--old", default="f45785e",
                    help="commit of the previous path for the big campaign")
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-compile measurement")
    ap.add_argument("--quick", action="store_true", help="20 samples, 1 loop sample, big 1000")
    ap.add_argument("--big-only", action="store_true",
                    help="only part 4 (the big campaign against the previous path) and part 5")
    ap.add_argument("--figure", default=None)
    ap.add_argument("--json", type=Path,
                    default=Path(__file__).parent / "results" / "bench_simulation.json")
    args = ap.parse_args(argv)
    if args.quick:
        args.samples, args.loop_samples, args.big = 20, 1, 1000
    res: dict = {"machine": machine(), "load_average_start": os.getloadavg()}

    g_star, gamma, ctrls = build_controllers()
    print(f"controllers: γ* = {g_star:.4f}, design γ = {gamma:.4f}; poles ≤ "
          + ", ".join(f"{n} {k.pole_magnitude_max():.3g}" for n, k in ctrls.items()) + " rad/s")
    op = trim(180.0, np.radians(30.0), xcg=0.30)
    d = Doublet()
    rng = np.random.default_rng(args.seed)
    cmq = rng.uniform(-1, 1, args.samples)

    k = ctrls["robust"]
    ref_mod = _reference_module()
    if not args.big_only:
        results = _small_parts(args, res, ctrls, op, d, cmq, ref_mod)

    # 4. at scale: this code against the previous path, in one run ---------------------------
    big_campaign(args, res, k, rng, ref_mod)

    res["load_average_end"] = os.getloadavg()
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(res, indent=2, default=float))
    print(f"\nresults: {args.json}; load average {res['load_average_start']} → "
          f"{res['load_average_end']}")
    if args.big_only:
        return
    for name, r in results.items():
        print(f"\n{name} controller: {r.message}\n{summarize(doublet_metrics(r)).table()}")
    if args.figure:
        fig = plot_doublet_responses([results["nominal"], results["robust"]],
                                     titles=["(a) nominal controller", "(b) robust controller"])
        fig.savefig(args.figure, dpi=120, bbox_inches="tight")
        print(f"figure saved to {args.figure}")


def _small_parts(args, res, ctrls, op, d, cmq, ref_mod) -> dict:
    """Parts 1–3: compile and fixed costs, the 2-controller campaign, solve_ivp."""
    k = ctrls["robust"]
    # 1. compile and fixed costs ----------------------------------------------------------
    if not args.no_cold:
        res["cold_compile_s"] = cold_compile_seconds()
        print("first call with an empty numba cache (fresh process): "
              f"{res['cold_compile_s']:.1f} s")
    simulate(k, cmq=[0.0], doublet=Doublet(duration=0.1))  # warm (kernels from the cache)
    one_step = Doublet(start=0.0, width=0.01, duration=0.01)
    _, res["one_step_s"] = _timed(simulate, k, cmq=[0.0], doublet=one_step)
    _, res["one_sample_s"] = _timed(simulate, k, cmq=[0.3])
    _, res["one_sample_reference_s"] = _timed(ref_mod.reference_simulate, k, [0.3], doublet=d,
                                              op=op)
    print(f"fixed cost: 1 step {res['one_step_s']:.2f} s; 1 sample × 20 s "
          f"{res['one_sample_s']:.2f} s (unoptimised loop {res['one_sample_reference_s']:.2f} s)")

    # 2. the campaign: one batch, separate calls, the unoptimised loop --------------------
    results, res["batch_s"] = _timed(simulate_controllers, list(ctrls.values()), cmq=cmq)
    results = dict(zip(ctrls, results, strict=True))
    res["separate_s"] = {}
    for name, c in ctrls.items():
        _, res["separate_s"][name] = _timed(simulate, c, cmq=cmq)
    res["reference_s"], res["reference_deviation"] = {}, {}
    for name, c in ctrls.items():
        ref, res["reference_s"][name] = _timed(ref_mod.reference_simulate, c, cmq, doublet=d,
                                               op=op)
        res["reference_deviation"][name] = ref_mod._deviation(
            {k: getattr(results[name], k) for k in ref_mod._KEYS}, ref)["states"]
    ref_total = sum(res["reference_s"].values())
    print(f"{args.samples} samples × 2 controllers: one batch {res['batch_s']:.1f} s; separate "
          f"calls {sum(res['separate_s'].values()):.1f} s; unoptimised loop {ref_total:.1f} s "
          f"({ref_total / res['batch_s']:.1f}×); largest state deviation from it "
          + ", ".join(f"{n} {v:.1e}" for n, v in res["reference_deviation"].items()))

    # 3. per-sample solve_ivp ---------------------------------------------------------------
    res["solve_ivp"] = {}
    loop_total = 0.0
    for name, c in ctrls.items():
        r = results[name]
        times, devs = [], []
        for i in range(args.loop_samples):
            ref, dt = _timed(simulate_solve_ivp, c, cmq[i], t_eval=r.t, method="LSODA",
                             rtol=1e-6, atol=1e-9)
            times.append(dt)
            keep = r.t < (r.departure_time[i] if r.departed[i] else np.inf)
            devs.append(np.degrees(np.max(np.abs(r.gamma[keep, i] - ref.gamma[keep, 0]))))
        per = float(np.mean(times))
        loop_total += per * args.samples
        res["solve_ivp"][name] = {"per_sample_s": per, "min_s": min(times),
                                  "max_s": max(times), "max_dgamma_deg": max(devs)}
        print(f"solve_ivp loop, {name}: {per:.2f} s per sample ({min(times):.2f}–"
              f"{max(times):.2f}) → {per * args.samples:.0f} s for {args.samples} "
              f"(extrapolated); max |Δγ| vs the batch {max(devs):.3g}°")
    res["solve_ivp_ratio"] = loop_total / res["batch_s"]
    print(f"ratio solve_ivp loop / one batch: {res['solve_ivp_ratio']:.0f}×")

    return results


def big_campaign(args, res, k, rng, ref_mod) -> None:
    """Part 4 (this code against the previous path on ``--big`` samples) and part 5."""
    big = rng.uniform(-1, 1, args.big)
    old = package_at("f16", args.old)
    old_sim = importlib.import_module(f"{old.__name__}.simulate")
    old_simulate = old_sim.simulate
    old_simulate(k, cmq=[0.0], doublet=old_sim.Doublet(duration=0.1))  # compile its kernels
    res["big_old_commit"] = args.old
    res["big_load_average_before"] = os.getloadavg()
    r_big, res["big_serial_s"], res["big_serial_cpu_s"] = _timed_cpu(simulate, k, cmq=big,
                                                                      record_every=10)
    r_old, res["big_old_s"], res["big_old_cpu_s"] = _timed_cpu(old_simulate, k, cmq=big,
                                                                record_every=10)
    res["big_load_average_after"] = os.getloadavg()
    res["big_ratio"] = res["big_old_s"] / res["big_serial_s"]
    res["big_cpu_ratio"] = res["big_old_cpu_s"] / res["big_serial_cpu_s"]
    res["big_deviation_from_old"] = ref_mod._deviation(
        {key: getattr(r_big, key) for key in ref_mod._KEYS},
        {key: getattr(r_old, key) for key in ref_mod._KEYS})
    res["big_flags_equal"] = bool(np.array_equal(r_big.clipped, r_old.clipped)
                                  and np.array_equal(r_big.departed, r_old.departed))
    print(f"{args.big} samples × 20 s, robust controller, serial (recorded every 0.1 s): "
          f"{res['big_serial_s']:.1f} s ({res['big_serial_cpu_s']:.1f} s CPU); previous path "
          f"(f16 at {args.old}) {res['big_old_s']:.1f} s ({res['big_old_cpu_s']:.1f} s CPU): "
          f"**{res['big_ratio']:.2f}×** wall, {res['big_cpu_ratio']:.2f}× CPU; "
          f"{r_big.n_departed} departed; largest deviation from the previous path "
          f"{max(res['big_deviation_from_old'].values()):.1e} (flags equal: "
          f"{res['big_flags_equal']}); load average {res['big_load_average_before']} → "
          f"{res['big_load_average_after']}")
    if args.workers:
        with ProcessPoolExecutor(args.workers) as pool:
            r_par, res["big_workers_s"] = _timed(simulate, k, cmq=big, record_every=10,
                                                 executor=pool)
        res["big_identical"] = bool(np.array_equal(r_par.states, r_big.states))
        print(f"same on {args.workers} processes (4 chunks): {res['big_workers_s']:.1f} s "
              f"(identical to serial: {res['big_identical']})")

    # 5. the plant alone -----------------------------------------------------------------------
    xf = r_big.states[-1]
    uf = r_big.inputs[-1]
    res["plant_per_row"] = plant_per_row(xf, uf)
    p = res["plant_per_row"]
    print(f"plant right-hand side on the {args.big} final states: compiled "
          f"{p['compiled_ns']:.0f} ns per row, f16.state_derivative {p['numpy_ns']:.0f} ns "
          f"({p['numpy_ns'] / p['compiled_ns']:.1f}×), largest relative difference "
          f"{p['max_rel_difference']:.1e}")


if __name__ == "__main__":
    main()
