"""The typed records of the study's stored stages (`f16.driver.StageRecord`), with the keys
its stage files have always had."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..driver import ABSENT, StageRecord


@dataclass
class StudyNominalStage(StageRecord):
    """``nominal``: γ* on the feasible set and (R, S) at Δ = 0; ``x`` the design in the scaled
    coordinates, ``gamma_no_radius`` / ``status_no_radius`` the same SDP without the radius (for
    context), ``scaling`` the state scaling, ``n`` the decision variables of (R, S)."""

    gamma: float
    x: np.ndarray
    R: np.ndarray
    S: np.ndarray
    status: str
    gamma_no_radius: float | None
    status_no_radius: str
    scaling: np.ndarray
    n: int


@dataclass
class PStage(StageRecord):
    """``p<p>``: one row per (method, ε) at this p, and each design's x and (R, S)."""

    rows: list
    designs: dict


@dataclass
class ClosedLoopLMIStage(StageRecord):
    """``p20_<p>``: the paper's second check of every design of one p: per design label,
    ``gamma``, ``probability`` (P(20): ``p``, ``low``, ``high``, ``n``) and
    ``controller_pole_max`` (largest |pole| of the controller (16)-(18), 1/s)."""

    designs: dict


@dataclass
class DoubletStage(StageRecord):
    """``doublet``: the nonlinear campaign of the chosen designs (``status`` "done"), or
    why it did not fly (``status`` not_run and a ``message``)."""

    OPTIONAL = ("message", "p", "coefficients", "n_samples", "controllers", "figure",
                "designs")
    status: str
    message: str = ABSENT
    p: int = ABSENT
    coefficients: list = ABSENT
    n_samples: int = ABSENT
    controllers: dict = ABSENT
    figure: str = ABSENT
    designs: dict = ABSENT


__all__ = ["ClosedLoopLMIStage", "DoubletStage", "PStage", "StudyNominalStage"]
