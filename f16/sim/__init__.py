"""Simulation: the gain-scheduled nonlinear closed loop and its doublet metrics.

`f16.sim.closedloop` (the compiled closed-loop right-hand side),
`f16.sim.imex` (the IMEX Runge-Kutta integrator), `f16.sim.simulate`
(`f16.sim.simulate.simulate` and ``simulate_controllers``: batched doublet campaigns),
`f16.sim.metrics` (per-sample metrics and their summaries, the scheduling rates flown)
and `f16.sim.plots` (the doublet responses, the paper's Figure 2). Imports
``f16.control`` and ``f16.aircraft``.
"""

from .metrics import DoubletMetrics, MetricSummary, doublet_metrics, doublet_rates, summarize
from .plots import plot_doublet_responses
from .simulate import (
    Doublet,
    SimulationResult,
    SimulationSettings,
    simulate,
    simulate_controllers,
)

__all__ = [
    "Doublet", "DoubletMetrics", "MetricSummary", "SimulationResult", "SimulationSettings",
    "doublet_metrics",
    "doublet_rates", "plot_doublet_responses", "simulate", "simulate_controllers", "summarize",
]
