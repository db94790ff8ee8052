"""Doublet-response metrics of a batched simulation against the ideal model.

Definitions (all on the flight-path angle γ = θ − α, in degrees, relative to the trim):

overshoot [percent]
    For each step k of the doublet (0 → +A at t₁, +A → −A at t₂, −A → 0 at t₃), from the
    new level L_k and the step size ΔL_k = L_k − L_{k−1}:
    ``max(0, max_{t in [t_k, t_{k+1})} sign(ΔL_k)(γ − L_k)) / |ΔL_k| · 100``;
    the reported value is the largest over the three steps.
settling_time [s]
    For each step, the time from t_k after which γ stays within ``band`` (default 5 %) of
    |ΔL_k| around L_k until the next step (or the end); the largest over the steps. NaN when
    some step never settles before the next one (``settled`` is then False).
rms_error [deg]
    Root mean square of γ − γ_ideal over the run (trapezoidal time average).
max_error [deg]
    Largest |γ − γ_ideal|.
elevator_peak [deg], throttle_peak [-]
    Largest deviation of the applied elevator deflection / throttle from the trim.
elevator_saturation [fraction]
    Fraction of the recorded times the elevator command sits on its ±25° limit.

Departed samples get NaN metrics and are excluded from the summaries, which count them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustlmi.errors import InputError

from .dynamics import ELEVATOR_LIMITS_DEG

__all__ = ["METRIC_NAMES", "DoubletMetrics", "MetricSummary", "doublet_metrics", "summarize"]

METRIC_NAMES: tuple[str, ...] = (
    "overshoot", "settling_time", "rms_error", "max_error", "elevator_peak", "throttle_peak",
    "elevator_saturation",
)
"""Per-sample metrics of :class:`DoubletMetrics`, in the order of the summaries."""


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
        The same two measures for the ideal response [percent, s], for reference.
    band : float
        Settling band [fraction of the step].
    """

    overshoot: np.ndarray
    settling_time: np.ndarray
    settled: np.ndarray
    rms_error: np.ndarray
    max_error: np.ndarray
    elevator_peak: np.ndarray
    throttle_peak: np.ndarray
    elevator_saturation: np.ndarray
    departed: np.ndarray
    ideal_overshoot: float
    ideal_settling_time: float
    band: float


@dataclass(frozen=True)
class MetricSummary:
    """Summary of :class:`DoubletMetrics` over the samples that did not depart.

    Attributes
    ----------
    median, p95 : dict
        Median and 95th percentile of each metric in :data:`METRIC_NAMES` (NaN-aware;
        settling time over the settled samples).
    n_samples, n_departed, n_unsettled : int
        Sample count, departed samples, samples with a step that did not settle.
    ideal_overshoot, ideal_settling_time : float
        The ideal response's values [percent, s].
    """

    median: dict
    p95: dict
    n_samples: int
    n_departed: int
    n_unsettled: int
    ideal_overshoot: float
    ideal_settling_time: float

    def table(self) -> str:
        """A small Markdown table of the summary."""
        rows = ["| metric | median | 95th percentile |", "|---|---|---|"]
        rows += [f"| {k} | {self.median[k]:.4g} | {self.p95[k]:.4g} |" for k in METRIC_NAMES]
        rows.append(
            f"\n{self.n_samples} samples, {self.n_departed} departed, "
            f"{self.n_unsettled} not settled; ideal: overshoot {self.ideal_overshoot:.3g} %, "
            f"settling {self.ideal_settling_time:.3g} s"
        )
        return "\n".join(rows)


def _step_measures(t, g, switch, levels, duration, band):
    """Overshoot [%] and settling time [s] of response(s) g (n_t, M) to the doublet steps."""
    over = np.zeros(g.shape[1])
    settle = np.zeros(g.shape[1])
    settled = np.ones(g.shape[1], dtype=bool)
    prev = 0.0
    ends = [*switch[1:], duration]
    for tk, end, level in zip(switch, ends, levels, strict=True):
        step = level - prev
        prev = level
        if tk >= t[-1] or step == 0:
            continue
        seg = (t >= tk - 1e-12) & (t < end - 1e-12) if end < t[-1] else (t >= tk - 1e-12)
        ts, gs = t[seg], g[seg]
        over = np.maximum(over, np.max(np.sign(step) * (gs - level), axis=0) / abs(step) * 100)
        outside = np.abs(gs - level) > band * abs(step)
        # last index outside the band; settled from the following sample on
        any_out = outside.any(axis=0)
        last = outside.shape[0] - 1 - np.argmax(outside[::-1], axis=0)
        never = any_out & (last == outside.shape[0] - 1)
        tset = np.where(any_out, ts[np.minimum(last + 1, ts.size - 1)] - tk, 0.0)
        settle = np.maximum(settle, tset)
        settled &= ~never
    return np.maximum(over, 0.0), np.where(settled, settle, np.nan), settled


def doublet_metrics(result, *, band: float = 0.05) -> DoubletMetrics:
    """Per-sample metrics of a :class:`f16.simulate.SimulationResult` (see the module notes).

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
    over, settle, settled = _step_measures(t, g, switch, levels, d.duration, band)
    io, isettle, _ = _step_measures(t, gi[:, None], switch, levels, d.duration, band)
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

    return DoubletMetrics(
        overshoot=nan_dep(over), settling_time=nan_dep(settle), settled=settled & ~dep,
        rms_error=nan_dep(rms), max_error=nan_dep(np.max(np.abs(err), axis=0)),
        elevator_peak=nan_dep(elev), throttle_peak=nan_dep(thr),
        elevator_saturation=nan_dep(sat), departed=dep, ideal_overshoot=float(io[0]),
        ideal_settling_time=float(isettle[0]), band=band,
    )


def summarize(metrics: DoubletMetrics) -> MetricSummary:
    """Median, 95th percentile and counts of :func:`doublet_metrics` output.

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
        v = getattr(metrics, name)
        v = v[np.isfinite(v)]
        med[name] = float(np.median(v)) if v.size else float("nan")
        p95[name] = float(np.percentile(v, 95)) if v.size else float("nan")
    dep = metrics.departed
    return MetricSummary(
        median=med, p95=p95, n_samples=int(dep.size), n_departed=int(dep.sum()),
        n_unsettled=int((~metrics.settled & ~dep).sum()),
        ideal_overshoot=metrics.ideal_overshoot,
        ideal_settling_time=metrics.ideal_settling_time,
    )
