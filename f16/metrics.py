"""Doublet-response metrics of a batched simulation against the ideal model.

Definitions (all on the flight-path angle γ = θ − α, in degrees, relative to the trim):

overshoot [percent]
    For each step k of the doublet (0 → +A at t₁, +A → −A at t₂, −A → 0 at t₃), from the
    new level L_k and the step size ΔL_k = L_k − L_{k−1}:
    ``max(0, max_{t in [t_k, t_{k+1})} sign(ΔL_k)(γ − L_k)) / |ΔL_k| · 100``;
    the reported value is the largest over the three steps.
step_settling_time [s], one per step
    For step k, the time from t_k after which γ stays within ``band`` (default 5 %) of
    |ΔL_k| around L_k until the next step t_{k+1} (for the last step: the end of the run),
    i.e. settling within each half-period of the doublet. NaN when the response is still
    outside the band at the end of that interval ("not settled").
settling_time [s]
    The largest of the step settling times; NaN when some step did not settle (``settled``
    is then False).
rms_error [deg]
    Root mean square of γ − γ_ideal over the run (trapezoidal time average).
max_error [deg]
    Largest |γ − γ_ideal|.
elevator_peak [deg], throttle_peak [-]
    Largest deviation of the applied elevator deflection / throttle from the trim.
elevator_saturation [fraction]
    Fraction of the recorded times the elevator command sits on its ±25° limit.

Departed samples get NaN metrics and are excluded from the summaries, which count them.
Summaries never hold NaN: a median or percentile over no finite value is None, and the
settling of each step is summarised over the samples that settled, with their count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustlmi.errors import InputError

from .dynamics import ELEVATOR_LIMITS_DEG

__all__ = [
    "METRIC_NAMES", "DoubletMetrics", "MetricSummary", "StepSettling", "doublet_metrics",
    "summarize",
]

METRIC_NAMES: tuple[str, ...] = (
    "overshoot", "settling_time", "rms_error", "max_error", "elevator_peak", "throttle_peak",
    "elevator_saturation",
)
"""Per-sample metrics of `DoubletMetrics`, in the order of the summaries."""


@dataclass(frozen=True)
class DoubletMetrics:
    """Per-sample doublet metrics (arrays of shape (N,); NaN for departed samples).

    Attributes
    ----------
    overshoot : ndarray
        Largest overshoot over the three steps [percent of the step].
    settling_time : ndarray
        Largest settling time over the steps [s]; NaN if some step does not settle.
    settled : ndarray of bool
        Every step settled before the next one.
    step_settling_time : ndarray, shape (N, n_steps)
        Settling time of each step [s]; NaN where that step did not settle (or departed).
    steps : tuple of (float, float, float)
        ``(t_k [s], level before [deg], level after [deg])`` of each step inside the run.
    rms_error, max_error : ndarray
        RMS and largest |γ − γ_ideal| [deg].
    elevator_peak : ndarray
        Largest |δe − δe_trim| [deg].
    throttle_peak : ndarray
        Largest |δth − δth_trim| [-].
    elevator_saturation : ndarray
        Fraction of time the elevator command is at ±25° [-].
    departed : ndarray of bool
        The sample departed (its metrics are NaN).
    ideal_overshoot, ideal_settling_time : float
        The same two measures for the ideal response [percent, s], for reference
        (``ideal_settling_time`` NaN if the ideal response does not settle in some step).
    ideal_step_settling_time : ndarray, shape (n_steps,)
        The ideal response's settling time of each step [s] (NaN: not settled).
    band : float
        Settling band [fraction of the step].
    """

    overshoot: np.ndarray
    settling_time: np.ndarray
    settled: np.ndarray
    step_settling_time: np.ndarray
    steps: tuple[tuple[float, float, float], ...]
    rms_error: np.ndarray
    max_error: np.ndarray
    elevator_peak: np.ndarray
    throttle_peak: np.ndarray
    elevator_saturation: np.ndarray
    departed: np.ndarray
    ideal_overshoot: float
    ideal_settling_time: float
    ideal_step_settling_time: np.ndarray
    band: float


@dataclass(frozen=True)
class StepSettling:
    """Settling of one doublet step over the samples that did not depart.

    Attributes
    ----------
    time : float
        Time of the step [s].
    level_from, level_to : float
        Command before and after the step [deg].
    n_settled : int
        Samples whose response settled before the next step (or the end of the run).
    n_samples : int
        Samples that did not depart.
    median, p95 : float or None
        Median and 95th percentile of the settling time over the settled samples [s];
        None when no sample settled.
    ideal : float or None
        Settling time of the ideal response [s]; None when it does not settle.
    """

    time: float
    level_from: float
    level_to: float
    n_settled: int
    n_samples: int
    median: float | None
    p95: float | None
    ideal: float | None


@dataclass(frozen=True)
class MetricSummary:
    """Summary of `DoubletMetrics` over the samples that did not depart.

    Attributes
    ----------
    median, p95 : dict
        Median and 95th percentile of each metric in `METRIC_NAMES` over the samples
        with a finite value (settling time: over the samples where every step settled);
        None where there is none.
    n_samples, n_departed, n_unsettled : int
        Sample count, departed samples, samples with a step that did not settle.
    steps : tuple of StepSettling
        Settling of each doublet step.
    ideal_overshoot : float
        The ideal response's overshoot [percent].
    ideal_settling_time : float or None
        The ideal response's largest step settling time [s]; None if a step does not settle.
    band : float
        Settling band [fraction of the step].
    """

    median: dict
    p95: dict
    n_samples: int
    n_departed: int
    n_unsettled: int
    steps: tuple[StepSettling, ...]
    ideal_overshoot: float
    ideal_settling_time: float | None
    band: float

    def table(self) -> str:
        """A small Markdown table of the summary ("–" where no sample has a value)."""
        rows = ["| metric | median | 95th percentile |", "|---|---|---|"]
        rows += [f"| {k} | {_fmt(self.median[k])} | {_fmt(self.p95[k])} |" for k in METRIC_NAMES]
        rows += [
            f"| settling [s], step at {s.time:g} s ({s.level_from:+g}° → {s.level_to:+g}°), "
            f"{s.n_settled}/{s.n_samples} settled | {_fmt(s.median)} | {_fmt(s.p95)} |"
            for s in self.steps
        ]
        rows.append(
            f"\n{self.n_samples} samples, {self.n_departed} departed, "
            f"{self.n_unsettled} with a step not settled; ideal: overshoot "
            f"{self.ideal_overshoot:.3g} %, settling {_fmt(self.ideal_settling_time)} s"
        )
        return "\n".join(rows)


def _fmt(v: float | None) -> str:
    return "–" if v is None else f"{v:.4g}"


def _finite_or_none(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def _step_measures(t, g, switch, levels, duration, band):
    """Overshoot [%] and per-step settling times [s] of response(s) g (n_t, M) to the doublet.

    Returns the overshoot (M,), the settling times (M, n_steps) with NaN where a step did not
    settle, and the steps ``(t_k, level before, level after)`` inside the run.
    """
    over = np.zeros(g.shape[1])
    times, steps = [], []
    prev = 0.0
    ends = [*switch[1:], duration]
    for tk, end, level in zip(switch, ends, levels, strict=True):
        step = level - prev
        if tk >= t[-1] or step == 0:
            prev = level
            continue
        steps.append((float(tk), float(prev), float(level)))
        prev = level
        seg = (t >= tk - 1e-12) & (t < end - 1e-12) if end < t[-1] else (t >= tk - 1e-12)
        ts, gs = t[seg], g[seg]
        over = np.maximum(over, np.max(np.sign(step) * (gs - level), axis=0) / abs(step) * 100)
        outside = np.abs(gs - level) > band * abs(step)
        # last index outside the band; settled from the following sample on
        any_out = outside.any(axis=0)
        last = outside.shape[0] - 1 - np.argmax(outside[::-1], axis=0)
        never = any_out & (last == outside.shape[0] - 1)
        tset = np.where(any_out, ts[np.minimum(last + 1, ts.size - 1)] - tk, 0.0)
        times.append(np.where(never, np.nan, tset))
    settle = np.column_stack(times) if times else np.zeros((g.shape[1], 0))
    return np.maximum(over, 0.0), settle, tuple(steps)


def doublet_metrics(result, *, band: float = 0.05) -> DoubletMetrics:
    """Per-sample metrics of a `f16.simulate.SimulationResult` (see the module notes).

    Parameters
    ----------
    result : SimulationResult
        A batched doublet simulation.
    band : float
        Settling band as a fraction of each step (0 < band < 1).

    Returns
    -------
    DoubletMetrics
    """
    from .simulate import SimulationResult

    if not isinstance(result, SimulationResult):
        raise InputError(f"result must be an f16.simulate.SimulationResult; got {type(result)}")
    if not (0 < band < 1):
        raise InputError(f"band must lie in (0, 1); got {band!r}")
    t = result.t
    g0 = result.trim.theta - result.trim.alpha
    g = np.degrees(result.gamma - g0)
    gi = np.degrees(result.ideal - g0)
    d = result.doublet
    switch, levels = d.switch_times, d.levels_deg
    over, step_settle, steps = _step_measures(t, g, switch, levels, d.duration, band)
    io, ideal_steps, _ = _step_measures(t, gi[:, None], switch, levels, d.duration, band)
    settled = ~np.any(np.isnan(step_settle), axis=1)
    settle = np.max(step_settle, axis=1) if steps else np.zeros(g.shape[1])
    err = g - gi[:, None]
    span = t[-1] - t[0]
    rms = np.sqrt(np.trapezoid(err**2, t, axis=0) / span) if span > 0 else np.abs(err[0])
    elev = np.max(np.abs(result.inputs[..., 1] - result.trim.elevator), axis=0)
    thr = np.max(np.abs(result.inputs[..., 0] - result.trim.throttle), axis=0)
    lim = max(abs(v) for v in ELEVATOR_LIMITS_DEG)
    sat = np.mean(np.abs(result.elevator_command) >= lim - 1e-9, axis=0)
    dep = result.departed.copy()

    def nan_dep(a):
        a = np.asarray(a, dtype=float).copy()
        a[dep] = np.nan
        return a

    step_settle = step_settle.copy()
    step_settle[dep] = np.nan
    return DoubletMetrics(
        overshoot=nan_dep(over), settling_time=nan_dep(settle), settled=settled & ~dep,
        step_settling_time=step_settle, steps=steps,
        rms_error=nan_dep(rms), max_error=nan_dep(np.max(np.abs(err), axis=0)),
        elevator_peak=nan_dep(elev), throttle_peak=nan_dep(thr),
        elevator_saturation=nan_dep(sat), departed=dep, ideal_overshoot=float(io[0]),
        ideal_settling_time=float(np.max(ideal_steps[0])) if steps else 0.0,
        ideal_step_settling_time=ideal_steps[0].copy(), band=band,
    )


def summarize(metrics: DoubletMetrics) -> MetricSummary:
    """Median, 95th percentile and counts of `doublet_metrics` output.

    Parameters
    ----------
    metrics : DoubletMetrics

    Returns
    -------
    MetricSummary
    """
    if not isinstance(metrics, DoubletMetrics):
        raise InputError(f"metrics must be a DoubletMetrics; got {type(metrics).__name__}")
    med, p95 = {}, {}
    for name in METRIC_NAMES:
        med[name], p95[name] = _median_p95(getattr(metrics, name))
    dep = metrics.departed
    steps = []
    for k, (tk, before, after) in enumerate(metrics.steps):
        times = metrics.step_settling_time[:, k]
        median, p95_k = _median_p95(times)
        steps.append(StepSettling(
            time=tk, level_from=before, level_to=after,
            n_settled=int(np.isfinite(times).sum()), n_samples=int((~dep).sum()),
            median=median, p95=p95_k,
            ideal=_finite_or_none(metrics.ideal_step_settling_time[k]),
        ))
    return MetricSummary(
        median=med, p95=p95, n_samples=int(dep.size), n_departed=int(dep.sum()),
        n_unsettled=int((~metrics.settled & ~dep).sum()), steps=tuple(steps),
        ideal_overshoot=metrics.ideal_overshoot,
        ideal_settling_time=_finite_or_none(metrics.ideal_settling_time), band=metrics.band,
    )


def _median_p95(v: np.ndarray) -> tuple[float | None, float | None]:
    """Median and 95th percentile over the finite entries; (None, None) if there are none."""
    v = v[np.isfinite(v)]
    if not v.size:
        return None, None
    return float(np.median(v)), float(np.percentile(v, 95))
