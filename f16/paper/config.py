"""Settings of the paper's pipeline: `ReproduceConfig`, the paper's numbers, the
store's stage format and the quick run's P(20) settings."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .p20 import ClosedLoopLMISettings

PAPER = {
    "gamma_nominal": 48.47,
    "gamma_design": 60.0,
    "n": 110,
    "volume_initial": 5.2832e116,
    "mu": 52.832,
    "max_updates": 58_785,
    "iterations": 8074,
    "updates": 7605,
    "volume_final": 7.79e101,
    "p_nominal": 0.1527,
    "p_robust": 0.9997,
    "p_robust_normal": 0.9905,
    "p_closed_loop": 0.8531,
}
"""The numbers of the paper's section IV."""


P20_QUICK = ClosedLoopLMISettings(n_samples=500, segment=(0.0, 0.1, 0.5, 1.0), margins=(1e-6,),
                        lmi_gamma_factors=())
"""The P(20) investigation's settings in a ``--quick`` run (the defaults otherwise)."""


STAGE_FORMAT = 8
"""Bumped whenever a stage's stored content changes, so --resume never mixes formats."""


@dataclass(frozen=True)
class ReproduceConfig:
    """Settings of one reproduction run (all saved with every stage).

    Attributes
    ----------
    gamma_factor : float
        Design γ as a multiple of the nominal γ* (paper: 60 / 48.47).
    radius : float
        Radius of the initial ball E(0) (paper: 30).
    eps, delta, mu : float
        Algorithm 1's parameters (paper: 0.9, 0.1, 52.832).
    nominal_radius : float
        Feasibility radius of the nominal SDP (paper: 10⁴).
    normal_std : float
        Standard deviation of the truncated-normal Cmq factor on [-1, 1].
    n_mc : int
        Monte Carlo samples for each probability (paper: 10,000).
    n_sim : int
        Cmq samples per controller in the doublet campaign (paper: 100).
    sim_duration : float
        Simulated time [s].
    max_iter : int
        Cap on ellipsoid iterations per run.
    seed : int
        Master seed; every stage derives its own stream from it.
    quick : bool
        Smaller samples for a fast check.
    rate_bounded : bool
        Also run the optional stage ``rate_bounded`` (constant vs rate-bounded Lyapunov
        functions). It selects a stage, not a setting of the others: it is left out of the
        stages' store key (`stage_key`), so the other stages are reused either way.
    """

    gamma_factor: float = 60.0 / 48.47
    radius: float = 30.0
    eps: float = 0.9
    delta: float = 0.1
    mu: float = 52.832
    nominal_radius: float = 1e4
    normal_std: float = 1.0 / 3.0
    n_mc: int = 10_000
    n_sim: int = 100
    sim_duration: float = 20.0
    max_iter: int = 200_000
    seed: int = 2011
    quick: bool = False
    rate_bounded: bool = False

    @classmethod
    def make(cls, *, quick: bool = False, seed: int = 2011,
             gamma_factor: float | None = None, rate_bounded: bool = False) -> ReproduceConfig:
        """The default (paper) settings, or the ``--quick`` ones."""
        kwargs: dict[str, Any] = {"seed": seed, "quick": quick, "rate_bounded": rate_bounded}
        if gamma_factor is not None:
            kwargs["gamma_factor"] = float(gamma_factor)
        if quick:
            kwargs.update(n_mc=2000, n_sim=20)
        return cls(**kwargs)

    def stage_key(self) -> dict:
        """The settings a stored stage must match to be reused (all but ``rate_bounded``)."""
        return {k: v for k, v in asdict(self).items() if k != "rate_bounded"}

    def rng(self, stage: str) -> np.random.Generator:
        """Independent random stream of a stage (same seed → same numbers)."""
        key = sum(ord(c) * 31**i for i, c in enumerate(stage)) % 2**32
        return np.random.default_rng([self.seed, key])
