"""The first ``f16-robust reproduce --quick`` after install against the second, in one run.

Each round runs the reproduction three times in fresh interpreters: with an empty
``NUMBA_CACHE_DIR`` (every kernel is compiled: the first run after install; the background
compile of `robustlmi.precompile` on), again with another empty cache and the background
compile off (``ROBUSTLMI_PRECOMPILE=0``: every kernel compiled inside its stage), and once
more with the first run's cache (the warm run).  It prints the wall times, the ratios to the
warm run and the stage times (from each run's ``report.json``), so that the stages that carry
the one-off compile show; with ``--base TREE`` each round also times the first run of another
tree (an earlier commit) against the same warm run.  Run
``python benchmarks/bench_cold_start.py [--rounds 1] [--base TREE] [--json out]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine_info import machine

REPO = Path(__file__).resolve().parent.parent


def _run(cache: str, out: Path, repo: Path = REPO, background: bool = True
         ) -> tuple[float, dict]:
    """Wall seconds of one ``reproduce --quick`` of the tree ``repo`` and its stage seconds."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(repo),
               ROBUSTLMI_PRECOMPILE="1" if background else "0")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "f16", "reproduce", "--quick", "--quiet", "--out",
                    str(out)], env=env, check=True, cwd=repo)
    wall = time.perf_counter() - t0
    report = json.loads((out / "report.json").read_text())
    return wall, _stage_seconds(report)


def _stage_seconds(report: dict) -> dict:
    """{stage: seconds} from a report.json's ``stages``."""
    return {k: v["seconds"] for k, v in report.get("stages", {}).items()
            if isinstance(v, dict) and isinstance(v.get("seconds"), int | float)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--repo", type=Path, default=REPO,
                        help="the tree to run (default: this one), e.g. a checkout of main")
    parser.add_argument("--base", type=Path, default=None,
                        help="another tree (e.g. a checkout of an earlier commit) whose first "
                             "run is timed in the same rounds, against the same warm run")
    parser.add_argument("--json", default=None)
    args = parser.parse_args()
    info = {"machine": machine(), "repo": str(args.repo), "load_start": os.getloadavg(),
            "rounds": []}
    print(json.dumps(info["machine"]), f"load {info['load_start']}", flush=True)
    for _ in range(args.rounds):
        with tempfile.TemporaryDirectory() as tmp:
            cache = str(Path(tmp) / "numba")
            cold, cold_stages = _run(cache, Path(tmp) / "cold", args.repo)
            plain, plain_stages = _run(str(Path(tmp) / "numba2"), Path(tmp) / "plain",
                                       args.repo, background=False)
            warm, warm_stages = _run(cache, Path(tmp) / "warm", args.repo)
            base = None if args.base is None else _run(str(Path(tmp) / "numba3"),
                                                       Path(tmp) / "base", args.base)
        row = {"cold_s": cold, "cold_no_background_s": plain, "warm_s": warm,
               "ratio": cold / warm, "ratio_no_background": plain / warm,
               "cold_stages": cold_stages, "cold_no_background_stages": plain_stages,
               "warm_stages": warm_stages}
        if base is not None:
            row |= {"base_cold_s": base[0], "base_ratio": base[0] / warm,
                    "base_cold_stages": base[1]}
        info["rounds"].append(row)
        print(f"cold {cold:.1f} s, cold without the background compile {plain:.1f} s, warm "
              f"{warm:.1f} s: ratios {cold / warm:.2f} and {plain / warm:.2f}"
              + ("" if base is None else f"; the base tree's cold run {base[0]:.1f} s, "
                 f"{base[0] / warm:.2f}"), flush=True)
        for stage, sec in cold_stages.items():
            w, p = warm_stages.get(stage), plain_stages.get(stage)
            print(f"  {stage:18s} cold {sec:6.1f} s  without background "
                  f"{p if p is None else round(p, 1)} s  warm {w if w is None else round(w, 1)} s")
    info["load_end"] = os.getloadavg()
    keys = ["ratio", "ratio_no_background"] + (["base_ratio"] if args.base else [])
    medians = {k: statistics.median(r[k] for r in info["rounds"]) for k in keys}
    print(f"load at end {info['load_end']}; medians over {args.rounds} rounds: "
          + ", ".join(f"{k} {v:.2f}" for k, v in medians.items()))
    if args.json:
        Path(args.json).write_text(json.dumps(info, indent=1))


if __name__ == "__main__":
    main()
