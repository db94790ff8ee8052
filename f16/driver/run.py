"""The run driver both pipelines share (``reproduce`` and ``study``); it knows neither.

* `Context` — what every stage needs (settings, stage store, output folder, what to
  print, the executor) and the run's record (seconds, reused stages, warnings per stage);
* `run_command` — opens the executor, runs the pipeline's stages with a resumable
  `StageStore`, writes ``report.json`` (strict JSON) and ``report.md``;
* `to_json` — strict JSON values (NumPy to Python, null for every non-finite float);
* `save_figure` — a Matplotlib figure written atomically as PNG;
* `recording_warnings` — a computation and the warnings it raised, counted.
"""

from __future__ import annotations

import json
import math
import sys
import time
import warnings
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import robustlmi as rl

from .store import StageStore, claim_folder, write_text_atomic


@dataclass
class Context:
    """What every stage needs (settings, storage, output folder, what to print) and the record.

    Attributes
    ----------
    config : frozen dataclass
        The run's settings (``ReproduceConfig``, ``StudyConfig``): the stages draw their
        random streams from its ``rng(stage)``.
    store : StageStore
        Where stored stages are saved and, when resuming, loaded from.
    out : Path
        Output directory.
    progress : bool
        Show progress bars (ellipsoid, closed loop, simulation).
    verbose : bool
        Print the stage lines (started, done, reused, damaged file set aside) on stderr.
    timings : dict
        Seconds per stage (for a reused stage: what it took when it was computed).
    reused : list of str
        Stages loaded from the store, in order.
    stored : list of str
        Stages that are saved to the store (the others are recomputed on every run).
    warnings : dict
        Per stage, the warnings raised inside it: dicts with ``category``, ``message`` and
        ``count`` (for a reused stage: those of the run that computed it).
    executor : concurrent.futures.Executor or None
        Where the parallel loops run (Monte Carlo chunks, frozen-Δ norms, the simulation's
        sample chunks); None: serially here. The numbers do not depend on it.
    """

    config: Any
    store: StageStore
    out: Path
    progress: bool = True
    verbose: bool = True
    timings: dict[str, float] = field(default_factory=dict)
    reused: list[str] = field(default_factory=list)
    stored: list[str] = field(default_factory=list)
    warnings: dict[str, list[dict]] = field(default_factory=dict)
    executor: Any = None

    def cached(self, name: str, compute: Callable[[], dict]) -> dict:
        """Stage ``name``: loaded from the store, or computed (see `run`) and saved."""
        self.stored.append(name)
        data = self.store.load(name)
        if data is not None:
            self.timings[name] = float(data.pop("__seconds__", 0.0))
            self.warnings[name] = list(data.pop("__warnings__", []))
            self.reused.append(name)
            self.say(f"stage {name}: reused from {self.store.path(name)} (computed in "
                     f"{self.timings[name]:.1f} s by an earlier run)")
            return data
        data = self.run(name, compute)
        self.store.save(name, data | {"__seconds__": self.timings[name],
                                      "__warnings__": self.warnings[name]})
        return data

    def run(self, name: str, compute: Callable[[], Any]) -> Any:
        """Run stage ``name``: its lines, its time and the warnings it raised are recorded."""
        self.say(f"stage {name} ...")
        t0 = time.perf_counter()
        data, self.warnings[name] = recording_warnings(compute)
        self.timings[name] = time.perf_counter() - t0
        n = sum(w["count"] for w in self.warnings[name])
        extra = f" ({n} warning{'s' if n > 1 else ''}, listed in the report)" if n else ""
        self.say(f"stage {name}: done in {self.timings[name]:.1f} s{extra}")
        return data

    def say(self, text: str) -> None:
        """Print a stage line on stderr (without breaking a progress bar) when verbose."""
        if self.verbose:
            from tqdm.auto import tqdm

            tqdm.write(text, file=sys.stderr)


def recording_warnings(compute: Callable[[], Any]) -> tuple[Any, list[dict]]:
    """``compute()`` and the warnings it raised, counted by (category, message).

    Deprecation warnings (about library versions, not about this run) are left out.
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        value = compute()
    counts = Counter((w.category.__name__, str(w.message)) for w in caught)
    return value, [{"category": c, "message": m, "count": k} for (c, m), k in counts.items()]


def run_command(config, stages, render, stage_format: int, *, command: str, out,
                resume: bool, progress: bool, verbose: bool, workers, scheduler) -> dict:
    """The driver shared by ``reproduce`` and ``study``: open the executor, run ``stages(ctx)``
    with a resumable `StageStore` keyed by ``config`` and ``stage_format``, write
    ``report.json`` (strict JSON) and ``render(report)`` as ``report.md``; return the report.

    ``out`` is refused (`OutputFolderError`) if another command wrote
    it (its ``manifest.json``), and nothing is written there before the executor is open (a
    scheduler that does not answer leaves no empty ``stages/`` behind)."""
    spec = rl.parallel.executor_spec(workers, scheduler)
    out = Path(out)
    claim_folder(out, command, write=False)
    key = (config.stage_key() if hasattr(config, "stage_key") else asdict(config)) | {
        "stage_format": stage_format}
    t0 = time.perf_counter()
    with rl.parallel.open_executor(spec) as executor:
        out.mkdir(parents=True, exist_ok=True)
        claim_folder(out, command)
        ctx = Context(config, StageStore(out, key, resume=resume), out, progress=progress,
                      verbose=verbose, executor=executor)
        ctx.store.log = ctx.say
        report = stages(ctx)
    ctx.timings["total"] = time.perf_counter() - t0
    report["command"] = command
    report["executor"] = spec.describe()
    report["timings"] = dict(ctx.timings)
    report["reused_stages"] = list(ctx.reused)
    report["paths"] = {"report_md": str(out / "report.md"), "report_json": str(out / "report.json")}
    report = to_json(report)
    write_text_atomic(out / "report.json", json.dumps(report, indent=2, allow_nan=False))
    write_text_atomic(out / "report.md", render(report))
    if resume:
        computed = [s for s in ctx.stored if s not in ctx.reused]
        ctx.say(f"resume: reused {len(ctx.reused)} stored stage(s) "
                f"({', '.join(ctx.reused) or 'none'}); computed {len(computed)} "
                f"({', '.join(computed) or 'none'})")
    return report

def to_json(obj: Any) -> Any:
    """``obj`` with NumPy values as Python ones and every non-finite float as None.

    The result passes ``json.dumps(..., allow_nan=False)``: report.json says null where a
    number does not exist, never NaN or Infinity.
    """
    if isinstance(obj, Mapping):
        return {str(k): to_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_json(obj.tolist())
    if isinstance(obj, np.generic):
        return to_json(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    if obj is None or isinstance(obj, str | bool | int | float):
        return obj
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def save_figure(fig, path: Path) -> None:
    """Write ``fig`` (a Matplotlib figure) as PNG at ``path`` via a temporary name and a rename."""
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    tmp.replace(path)
