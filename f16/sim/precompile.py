"""The simulation's warmer for `robustlmi.precompile`: its compiled passes, in the background.

``f16-robust reproduce`` names ``"f16.sim.precompile:simulation"`` among the warmers it gives
`robustlmi.precompile.Precompile`, so that the first run after install compiles the closed
loop's kernels in a second process while the design stages run.
"""

from __future__ import annotations

import numpy as np

from robustlmi.lpv import LPVController
from robustlmi.precompile import warmer

from . import closedloop, imex
from .simulate import Doublet, SimulationSettings, simulate


@warmer(*closedloop.ENTRY_KERNELS, *imex.ENTRY_KERNELS)
def simulation() -> None:
    """The closed loop's passes (`f16.sim.closedloop`) and the integrator's stage sum: one
    sample of a 0.06-s doublet with a first-order controller on a triangle of (V, α)."""
    points = [[160.0, 20.0], [220.0, 25.0], [180.0, 40.0]]
    k = LPVController(points, -np.ones((3, 1, 1)), np.zeros((3, 1, 4)), np.zeros((3, 2, 1)),
                      D=np.zeros((3, 2, 4)))
    settings = SimulationSettings(doublet=Doublet(start=0.02, width=0.02, duration=0.06))
    simulate(k, 1, settings=settings, rng=0)
