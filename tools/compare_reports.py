"""Compare two ``report.json`` files bit for bit, leaving out what varies from run to run.

Left out: every key containing ``seconds`` and every ``elapsed`` (wall times),
``timings``, ``peak_rss_mb``, ``paths`` (they name the output folder), ``executor``, the
study's ``p_star`` (the first p where a randomized search took less wall time than the vertex
SDP: a comparison of measured times) and any key containing ``version``. A string that holds
a measured time (a ``not_run`` row's prediction "... and 9 min") is compared with its durations
masked, and the source paths the report's notes name are read in the layout of issue 22
(`MOVED`: ``f16/simulate.py`` is ``f16/sim/simulate.py``). Numbers are compared with
``==`` (bit for bit), never with a tolerance.

Usage::

    python tools/compare_reports.py BASELINE/report.json NEW/report.json

Exit status 0 when equal, 1 with one line per difference (at most 50) otherwise.
"""

from __future__ import annotations

import json
import re
import sys
from typing import Any

SKIP = {"timings", "peak_rss_mb", "paths", "executor", "elapsed", "p_star"}
MOVED = {
    "`f16/interconnection.py`": "`f16/control/interconnection.py`",
    "`f16/lpv_model.py`": "`f16/aircraft/lpv_model.py`",
    "`f16/simulate.py`": "`f16/sim/simulate.py`",
    "`VERTEX_SOLVER_OPTIONS` in `f16/reproduce.py`":
        "`VERTEX_SOLVER_OPTIONS` in `f16/control/settings.py`",
}
"""Source paths named in a report's text before the move into rooms, and where they are now."""

_DURATION = re.compile(r"\b\d+(\.\d+)?\s*(s|ms|min|h|µs|days?|hours?)\b")


def skipped(key: str) -> bool:
    """Whether ``key`` holds a run-dependent value (time, memory, paths, versions)."""
    return key in SKIP or "seconds" in key or "version" in key.lower()


def differences(a: Any, b: Any, where: str = "") -> list[str]:
    """Every place where ``a`` and ``b`` differ, as ``path: a != b``."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            if skipped(key):
                continue
            if key not in a or key not in b:
                out.append(f"{where}/{key}: only in {'new' if key in b else 'baseline'}")
                continue
            out += differences(a[key], b[key], f"{where}/{key}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in differences(x, y, f"{where}[{i}]")]
    if isinstance(a, str) and isinstance(b, str):
        for old, new in MOVED.items():
            a, b = a.replace(old, new), b.replace(old, new)
        a, b = _DURATION.sub("<time>", a), _DURATION.sub("<time>", b)
    if type(a) is not type(b) or a != b:
        return [f"{where}: {a!r} != {b!r}"]
    return []


def main(argv: list[str]) -> int:
    """Compare the two files named in ``argv``; print the differences."""
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[0], file=sys.stderr)
        return 2
    with open(argv[0], encoding="utf-8") as fa, open(argv[1], encoding="utf-8") as fb:
        diff = differences(json.load(fa), json.load(fb))
    for line in diff[:50]:
        print(line)
    print(f"{argv[0]} vs {argv[1]}: "
          + ("identical (times, memory, paths and versions left out)" if not diff
             else f"{len(diff)} difference(s)"))
    return 1 if diff else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
