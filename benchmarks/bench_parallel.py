"""Speed-up of a large Monte Carlo on local processes and a Dask LocalCluster, and task overheads.

Part 1 — per-task overhead: ``robustlmi.parallel.map_tasks`` of a function that returns its
argument at once, over many tasks, serially, on a 2-process ``ProcessPoolExecutor`` and on a
2-worker Dask ``LocalCluster`` (processes, one thread each, 127.0.0.1); the wall time divided
by the number of tasks is what one task costs the loop. Then the cost of sending the compiled
F-16-sized problem (``AffineLMI``, its pickle size printed) to the workers once: one
``map_shared`` call with one trivial task per worker.

Part 2 — the Monte Carlo probability of feasibility (``rl.probability_of_feasibility``) of the
nominal solution of ``robustlmi.testproblems.f16_sized(0)`` (n = 110, 21 blocks) on 10⁶
samples, in the default chunks of 65,536 samples: serially in this process, on 1 and 2 local
processes and on the 2-worker cluster. The implementations are interleaved round by round and
the best of the repeats is kept; every run must give the same count (asserted). Pools and
cluster are started before the timing (their start-up is printed apart).

Part 3 (``--campaign N``, run alone) — the nonlinear doublet campaign: ``f16.simulate`` of the
reproduction's robust (vertex-SDP) controller on N uniform Cmq samples (20-s doublet, recorded
every 0.1 s) serially, on 1 and on 2 local processes (4 chunks, the default split); the three
results must be bit-identical (asserted). Pools are warmed up (numba cache loaded in every
worker) before the timing.

Run ``python benchmarks/bench_parallel.py`` (about 2 min on 2 cores), ``--quick`` (10⁵
samples, about 30 s), or ``--campaign 10000`` (about 5 min).
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from machine_info import machine

import robustlmi as rl
from robustlmi import testproblems
from robustlmi.parallel import map_shared, map_tasks


def _echo(i: int) -> int:
    return i


def _nothing(shared, i: int) -> int:
    return i


def _timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def overheads(executors: dict, aff, n_tasks: int) -> dict:
    """Seconds per trivial task, and seconds to send ``aff`` to every worker once."""
    out = {"n_tasks": n_tasks, "pickle_bytes": len(pickle.dumps(aff))}
    for name, ex in executors.items():
        map_tasks(_echo, [(i,) for i in range(4)], executor=ex)  # warm: workers imported
        seconds, res = _timed(lambda ex=ex: map_tasks(_echo, [(i,) for i in range(n_tasks)],
                                                      executor=ex))
        assert res == list(range(n_tasks))
        workers = rl.parallel.worker_count(ex)
        send, _ = _timed(lambda ex=ex, w=workers: map_shared(_nothing, aff,
                                                             [(i,) for i in range(w)],
                                                             executor=ex))
        out[name] = {"per_task_s": seconds / n_tasks, "send_problem_s": send}
    return out


def monte_carlo(executors: dict, aff, x, n: int, repeats: int) -> dict:
    """Best wall time of each executor on the same n-sample Monte Carlo (interleaved)."""
    best = {name: float("inf") for name in executors}
    counts = {}
    for _ in range(repeats):
        for name, ex in executors.items():
            seconds, res = _timed(lambda ex=ex: rl.probability_of_feasibility(
                aff, x, n, rng=2024, executor=ex))
            best[name] = min(best[name], seconds)
            counts[name] = res.n_feasible
    assert len(set(counts.values())) == 1, counts
    return {"n_samples": n, "n_feasible": counts["serial"], "seconds": best}


def campaign(n: int, seed: int = 2024) -> dict:
    """Part 3: wall seconds of an n-sample campaign serially and on 1 and 2 processes."""
    import numpy as np
    from bench_simulation import build_controllers

    from f16 import SimulationSettings, simulate

    robust = build_controllers()[2]["robust"]
    cmq = np.random.default_rng(seed).uniform(-1.0, 1.0, n)
    seconds, results = {}, {}
    with ProcessPoolExecutor(1) as one, ProcessPoolExecutor(2) as two:
        for ex in (None, one, two):  # compile / load the numba cache everywhere first
            simulate(robust, cmq=cmq[:8], executor=ex, chunk_size=2)
        for name, ex in (("serial", None), ("1 process", one), ("2 processes", two)):
            seconds[name], results[name] = _timed(
                lambda ex=ex: simulate(robust, settings=SimulationSettings(record_every=10),
                                       cmq=cmq, executor=ex))
    ref = results["serial"]
    for name, res in results.items():
        assert np.array_equal(res.states, ref.states, equal_nan=True), name
        assert np.array_equal(res.departed, ref.departed), name
    return {"n": n, "seconds": seconds, "departed": int(ref.departed.sum())}


def _print_campaign(c: dict, load: tuple[float, float]) -> None:
    print(f"Doublet campaign of the robust controller, {c['n']:,} samples "
          f"({c['departed']} departed; bit-identical on every executor):\n")
    print("| executor | time [s] | speed-up over serial |\n|---|---|---|")
    for name, seconds in c["seconds"].items():
        print(f"| {name} | {seconds:.1f} | {c['seconds']['serial'] / seconds:.2f}× |")
    print(f"\nLoad average (1 min) before and after: {load[0]:.1f}, {load[1]:.1f} on "
          f"{os.cpu_count()} cores.")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="1e5 samples, 1 repeat")
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tasks", type=int, default=400, help="tasks of the overhead test")
    ap.add_argument("--json", type=Path,
                    default=Path(__file__).parent / "results" / "bench_parallel.json")
    ap.add_argument("--campaign", type=int, default=0,
                    help="run only part 3: a doublet campaign of this many samples")
    args = ap.parse_args()
    if args.campaign:
        load_before = os.getloadavg()[0]
        c = campaign(args.campaign)
        _print_campaign(c, (load_before, os.getloadavg()[0]))
        return
    n = 100_000 if args.quick else args.samples
    repeats = 1 if args.quick else args.repeats

    import distributed

    load_before = os.getloadavg()
    sp = testproblems.f16_sized(0)
    aff = sp.problem.compile()
    x = sp.problem.solve_nominal().x
    with ProcessPoolExecutor(1) as one, ProcessPoolExecutor(2) as two:
        t_pool, _ = _timed(lambda: [f.result() for f in
                                    [one.submit(int), two.submit(int), two.submit(int)]])
        t0 = time.perf_counter()
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      host="127.0.0.1", dashboard_address=None) as cluster, \
                distributed.Client(cluster) as client:
            client.wait_for_workers(2)
            t_cluster = time.perf_counter() - t0
            over = overheads({"serial": None, "2 processes": two, "Dask, 2 workers": client},
                             aff, args.tasks)
            mc = monte_carlo({"serial": None, "1 process": one, "2 processes": two,
                              "Dask, 2 workers": client}, aff, x, n, repeats)
    load = (load_before[0], os.getloadavg()[0])
    result = {"machine": machine(), "load_average_1min": load,
              "startup_s": {"pools": t_pool, "cluster": t_cluster},
              "overheads": over, "monte_carlo": mc}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2, default=str))

    print(f"Problem: `testproblems.f16_sized(0)`, n = {aff.n}, {len(aff.sizes)} blocks; "
          f"compiled AffineLMI pickles to {over['pickle_bytes'] / 2**20:.1f} MiB. Start-up: "
          f"process pools {t_pool:.2f} s, LocalCluster {t_cluster:.2f} s.\n")
    print(f"Per-task overhead ({args.tasks} tasks that return at once) and sending the "
          "problem to every worker once:\n")
    print("| executor | wall time per task [ms] | send the problem once [s] |\n|---|---|---|")
    for name in ("serial", "2 processes", "Dask, 2 workers"):
        o = over[name]
        print(f"| {name} | {1e3 * o['per_task_s']:.3f} | {o['send_problem_s']:.3f} |")
    p = mc["n_feasible"] / n
    print(f"\nMonte Carlo of the nominal solution, {n:,} samples (P = {p:.4f}, the same count "
          f"on every executor), best of {repeats}:\n")
    print("| executor | time [s] | speed-up over serial |\n|---|---|---|")
    serial = mc["seconds"]["serial"]
    for name, seconds in mc["seconds"].items():
        print(f"| {name} | {seconds:.2f} | {serial / seconds:.2f}× |")
    print(f"\nLoad average (1 min) before and after: {load[0]:.1f}, {load[1]:.1f} on "
          f"{os.cpu_count()} cores. results: {args.json}")


if __name__ == "__main__":
    main()
