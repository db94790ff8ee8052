"""The run driver both pipelines share (``reproduce`` and ``study``); it knows neither.

* `Context` — what every stage needs (settings, stage store, output folder, what to
  print, the executor) and the run's record (seconds, reused stages, warnings per stage);
  `Context.cached` stores and reloads typed stage records (`f16.driver.records`);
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
from numba.core import event as numba_event

import robustlmi as rl
from robustlmi.precompile import Precompile

from .store import OlderStageError, StageStore, claim_folder, write_text_atomic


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
    compile_seconds : dict
        Per stage, the seconds this process spent JIT-compiling numba kernels inside it
        (`compiling`): a one-off cost, included in ``timings``, that a later run with
        numba's disk cache does not pay (for a reused stage: that of the run that computed it).
    precompile : robustlmi.precompile.Precompile or None
        The background compile of the run's kernels (the first run after install), or None.
    warmers : dict
        Per stage, the warmers (`robustlmi.precompile`) whose kernels it calls: the stage
        waits for them before it starts.
    compile_wait : dict
        Per stage, the seconds it waited for the background compile (`warmers`): a one-off
        cost like ``compile_seconds``, included in ``timings``.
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
    compile_seconds: dict[str, float] = field(default_factory=dict)
    precompile: Any = None
    warmers: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    compile_wait: dict[str, float] = field(default_factory=dict)

    def cached(self, name: str, compute: Callable[[], Any], record: type | None = None) -> Any:
        """Stage ``name``: loaded from the store, or computed (see `run`) and saved.

        With ``record`` (a `StageRecord` class) ``compute`` returns such a record: it is
        stored as ``record.to_json()`` and a stored one is rebuilt by ``record.from_json``
        (one written by an older version, with other fields, is recomputed). Without, the
        stage is a plain dict.
        """
        self.stored.append(name)
        data = self.store.load(name)
        if data is not None:
            seconds = float(data.pop("__seconds__", 0.0))
            warned = list(data.pop("__warnings__", []))
            compiled = float(data.pop("__compile_seconds__", 0.0))
            waited = float(data.pop("__compile_wait_seconds__", 0.0))
            try:
                value = data if record is None else record.from_json(data)
            except OlderStageError as exc:
                self.store.older(name, str(exc))
            else:
                self.timings[name], self.warnings[name] = seconds, warned
                self.compile_seconds[name], self.compile_wait[name] = compiled, waited
                self.reused.append(name)
                self.say(f"stage {name}: reused from {self.store.path(name)} (computed in "
                         f"{self.timings[name]:.1f} s by an earlier run)")
                return value
        value = self.run(name, compute)
        data = value if record is None else value.to_json()
        self.store.save(name, data | {"__seconds__": self.timings[name],
                                      "__warnings__": self.warnings[name],
                                      "__compile_seconds__": self.compile_seconds[name],
                                      "__compile_wait_seconds__": self.compile_wait[name]})
        return value

    def run(self, name: str, compute: Callable[[], Any]) -> Any:
        """Run stage ``name``: its lines, its time and the warnings it raised are recorded."""
        self.say(f"stage {name} ...")
        t0 = time.perf_counter()
        waited = 0.0 if self.precompile is None else self.precompile.wait(
            self.warmers.get(name, ()))
        (data, self.warnings[name]), jit = compiling(lambda: recording_warnings(compute))
        self.timings[name] = time.perf_counter() - t0
        self.compile_seconds[name], self.compile_wait[name] = jit, waited
        n = sum(w["count"] for w in self.warnings[name])
        one_off = ([f"a one-off {jit:.1f} s JIT compile"] if jit >= 0.05 else []) + (
            [f"{waited:.1f} s waiting for the background JIT compile"] if waited >= 0.05 else [])
        notes = ([f"{n} warning{'s' if n > 1 else ''}, listed in the report"] if n else []) + (
            ["including " + " and ".join(one_off)] if one_off else [])
        extra = f" ({'; '.join(notes)})" if notes else ""
        self.say(f"stage {name}: done in {self.timings[name]:.1f} s{extra}")
        return data

    def say(self, text: str) -> None:
        """Print a stage line on stderr (without breaking a progress bar) when verbose."""
        if self.verbose:
            from tqdm.auto import tqdm

            tqdm.write(text, file=sys.stderr)


def compiling(compute: Callable[[], Any]) -> tuple[Any, float]:
    """``compute()`` and the seconds this process spent JIT-compiling numba functions in it.

    Measured with numba's event API (``numba:compile`` events fire only when a function is
    compiled, not when numba's disk cache supplies it); nested compiles are counted once.
    Compiles in other processes (a process pool's workers) are not seen.
    """
    with numba_event.install_recorder("numba:compile") as recorder:
        value = compute()
    seconds, depth, start = 0.0, 0, 0.0
    for stamp, ev in recorder.buffer:
        if ev.is_start:
            if depth == 0:
                start = stamp
            depth += 1
        elif depth > 0:
            depth -= 1
            if depth == 0:
                seconds += stamp - start
    return value, seconds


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
                resume: bool, progress: bool, verbose: bool, workers, scheduler,
                warmers: Mapping[str, tuple[str, ...]] | None = None) -> dict:
    """The driver shared by ``reproduce`` and ``study``: open the executor, run ``stages(ctx)``
    with a resumable `StageStore` keyed by ``config`` and ``stage_format``, write
    ``report.json`` (strict JSON) and ``render(report)`` as ``report.md``; return the report.

    ``out`` is refused (`OutputFolderError`) if another command wrote
    it (its ``manifest.json``), and nothing is written there before the executor is open (a
    scheduler that does not answer leaves no empty ``stages/`` behind).

    ``warmers`` (per stage, in run order, the `robustlmi.precompile` warmers of the kernels
    it calls) starts a serial run's background compile (`robustlmi.precompile.Precompile`:
    only those not in numba's disk cache, only with a spare core); each stage waits for its
    own before it starts. A run on an executor compiles in its workers as before."""
    spec = rl.parallel.executor_spec(workers, scheduler)
    out = Path(out)
    claim_folder(out, command, write=False)
    key = (config.stage_key() if hasattr(config, "stage_key") else asdict(config)) | {
        "stage_format": stage_format}
    t0 = time.perf_counter()
    warmers = dict(warmers or {}) if spec.kind == "serial" else {}
    order = list(dict.fromkeys(w for ws in warmers.values() for w in ws))
    with Precompile(order) as background, rl.parallel.open_executor(spec) as executor:
        out.mkdir(parents=True, exist_ok=True)
        claim_folder(out, command)
        ctx = Context(config, StageStore(out, key, resume=resume), out, progress=progress,
                      verbose=verbose, executor=executor, precompile=background,
                      warmers=warmers)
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
