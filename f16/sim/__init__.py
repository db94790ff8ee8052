"""Simulation: the gain-scheduled nonlinear closed loop and its doublet metrics.

`closedloop` (the compiled closed-loop right-hand side),
`imex` (the IMEX Runge-Kutta integrator), `simulate`
(`simulate` and ``simulate_controllers``: batched doublet campaigns),
`metrics` (per-sample metrics and their summaries, the scheduling rates flown)
and `plots` (the doublet responses, the paper's Figure 2). Imports
``f16.control`` and ``f16.aircraft``.
"""

from .metrics import DoubletMetrics, MetricSummary, doublet_metrics, doublet_rates, summarize
from .plots import plot_doublet_responses
from .simulate import Doublet, SimulationResult, simulate, simulate_controllers

__all__ = [
    "Doublet", "DoubletMetrics", "MetricSummary", "SimulationResult", "doublet_metrics",
    "doublet_rates", "plot_doublet_responses", "simulate", "simulate_controllers", "summarize",
]
