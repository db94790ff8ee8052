"""The typed records of the paper pipeline's stored stages (`f16.driver.StageRecord`).

Each stage of `f16.paper.stages` returns one; `to_json` is what the stage store keeps and
what the report is built from, with the same keys the stage files have always had (so a
store written before the records existed is reused, and the report is unchanged).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Self

import numpy as np

import robustlmi as rl

from ..driver import ABSENT, StageRecord


@dataclass
class NominalStage(StageRecord):
    """``nominal``: the minimum γ* of (13)-(15) at Δ = 0, its (R, S) and their check; the
    same SDP without the radius (``gamma_no_radius``, ``status_no_radius``,
    ``norm_no_radius``: ‖(svec R, svec S, γ)‖ of its optimum), for context."""

    gamma: float
    R: np.ndarray
    S: np.ndarray
    status: str
    success: bool
    verified: bool
    message: str
    controller_pole_max: float
    closed_loop_norms: Any
    norm: float | None
    gamma_no_radius: float | None
    status_no_radius: str
    norm_no_radius: float | None

    def summary(self) -> dict[str, Any]:
        """The report's ``nominal`` entry."""
        return {k: getattr(self, k) for k in (
            "status", "success", "verified", "message", "controller_pole_max", "norm",
            "gamma_no_radius", "status_no_radius", "norm_no_radius")}


@dataclass
class EllipsoidStage(StageRecord):
    """``ellipsoid`` and ``ellipsoid_normal``: the γ of the returned run, the upward search
    (empty when the design γ succeeded) and the run's `robustlmi.EllipsoidResult` fields."""

    gamma: float
    bisection: list
    result: dict

    @property
    def run(self) -> rl.EllipsoidResult:
        """The run, rebuilt."""
        return rl.EllipsoidResult(**self.result)


@dataclass
class VertexStage(StageRecord):
    """``vertex_baseline``: the vertex SDP's minimum γ, and its feasibility at the design γ
    (``x`` only when feasible)."""

    OPTIONAL = ("x",)
    gamma_min: float | None
    gamma_min_status: str
    gamma_min_verified: bool
    gamma_min_seconds: float
    gamma_min_norm: float | None
    gamma: float
    status: str
    success: bool
    seconds: float
    n_blocks: int
    x: np.ndarray = ABSENT

    def report_entry(self) -> dict[str, Any]:
        """The report's ``vertex_baseline`` entry (the decision vector left out)."""
        return {k: v for k, v in self.to_json().items() if k != "x"}


@dataclass
class ProbabilityStage(StageRecord):
    """``probability``: P(13-15) of each design on the common samples (uniform and normal);
    ``vertex`` only when the vertex SDP was feasible."""

    OPTIONAL = ("vertex",)
    vertex: dict = ABSENT
    nominal: dict = ABSENT
    robust: dict = ABSENT
    robust_normal: dict = ABSENT
    robust_uniform_design_normal_test: dict = ABSENT
    robust_normal_design_uniform_test: dict = ABSENT
    nominal_normal: dict = ABSENT

    def __post_init__(self) -> None:
        missing = [k for k in ("nominal", "robust", "robust_normal",
                               "robust_uniform_design_normal_test",
                               "robust_normal_design_uniform_test", "nominal_normal")
                   if not self.has(k)]
        if missing:
            raise rl.InputError(f"ProbabilityStage needs {missing}")


@dataclass
class ClosedLoopDesign(StageRecord):
    """One design of ``closed_loop``: its controller (16)-(18), P(20) and frozen-Δ norms."""

    gamma: float
    pole_max: float
    probability: dict
    delta_grid: np.ndarray
    hinf_norms: np.ndarray
    worst_hinf_norm: float
    fraction_below_gamma: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray


@dataclass
class ClosedLoopStage(StageRecord):
    """``closed_loop``: one `ClosedLoopDesign` per design name (stored as ``{name: design}``)."""

    designs: dict

    def to_json(self) -> dict[str, Any]:
        """``{name: design fields}``."""
        return {name: d.to_json() for name, d in self.designs.items()}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Self:
        """The stage of ``{name: design fields}``."""
        return cls({name: ClosedLoopDesign.from_json(d) for name, d in data.items()})


@dataclass
class P20Stage(StageRecord):
    """``p20``: `f16.paper.p20.closed_loop_lmi_investigation`'s result."""

    answers: dict
    segment: list
    margins: list
    lmi_gamma: list
    controller_gamma: list
    factorisation: dict
    start: list
    seeds: list
    vertex_margins: list
    settings: dict
    seconds: float
    seconds_by_part: dict


@dataclass
class SimulationStage(StageRecord):
    """``simulation``: the doublet campaign's summary per controller, and Figure 2."""

    controllers: dict
    frozen_controller: str
    design_point: list
    figure: str
    figure_panels: list
    doublet: dict
    n_samples: int

    def report_entry(self) -> dict[str, Any]:
        """The report's ``simulation`` entry (the figure's file and panels left out)."""
        return {k: v for k, v in self.to_json().items()
                if k not in ("figure", "figure_panels")}


@dataclass
class RateBoundedStage(StageRecord):
    """``rate_bounded`` (optional stage): the constant design's steps with the basis
    {1, V̂, α̂} and the rate bounds; the fields after ``nominal`` only as far as it got
    (``failed`` names the step where a solver did not deliver). ``gamma_constant`` and
    ``design_choice`` are required, so a stored stage from before the choice (issue 21,
    item 6) is recomputed, not reported with the new words."""

    OPTIONAL = ("failed", "gamma_design", "n", "n_blocks", "ellipsoid", "x", "p13_15",
                "controller_warnings", "p20_at_zero_max_eigenvalue", "p20", "p20_blocks",
                "pole_max", "frozen", "between", "simulation", "simulation_frozen",
                "dropped_rate_term", "n_sim", "controller", "table_accuracy",
                "simulation_seconds", "rate_iterations", "rate_tolerance",
                "refinement", "grid_points", "simulation_unscheduled",
                "simulation_split", "rho_dependence", "continuum")
    basis: list
    rate_bounds: list
    rate_margin: float
    rates_seen: dict
    rates_source: str
    gamma_nominal_constant: float
    gamma_factor: float
    success: bool
    nominal: dict
    gamma_constant: float
    design_choice: dict
    failed: str = ABSENT
    gamma_design: float = ABSENT
    n: int = ABSENT
    n_blocks: int = ABSENT
    ellipsoid: dict = ABSENT
    x: np.ndarray = ABSENT
    p13_15: dict = ABSENT
    controller_warnings: int = ABSENT
    p20_at_zero_max_eigenvalue: float = ABSENT
    p20: dict = ABSENT
    p20_blocks: int = ABSENT
    pole_max: float = ABSENT
    frozen: dict = ABSENT
    between: dict = ABSENT
    simulation: dict = ABSENT
    simulation_frozen: dict = ABSENT
    dropped_rate_term: dict | None = ABSENT
    n_sim: int = ABSENT
    controller: dict = ABSENT
    table_accuracy: dict = ABSENT
    simulation_seconds: float = ABSENT
    rate_iterations: list = ABSENT
    rate_tolerance: float = ABSENT
    refinement: list = ABSENT
    grid_points: np.ndarray = ABSENT
    simulation_unscheduled: dict = ABSENT
    simulation_split: dict = ABSENT
    rho_dependence: dict = ABSENT
    continuum: dict = ABSENT


__all__ = ["ClosedLoopDesign", "ClosedLoopStage", "EllipsoidStage", "NominalStage",
           "P20Stage", "ProbabilityStage", "RateBoundedStage", "SimulationStage",
           "VertexStage"]
