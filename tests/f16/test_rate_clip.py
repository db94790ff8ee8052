"""Rates outside a controller's rate box in simulation: clipped onto it and counted.

A rate-dependent controller is designed for ``low <= ρ̇ <= high`` (``rate_bounds``); the
flights leave that box. `f16.simulate` then gives the controller the clipped ρ̇ and
flags the sample in ``rate_clipped`` (issue 24 item 2). Checked against the two limits
that need no reference: a zero box is the frozen controller (``scheduling_rate="zero"``),
a box wider than any flight changes nothing.
"""

from __future__ import annotations

import numpy as np
import pytest

from f16 import trim
from f16.sim.simulate import Doublet, simulate
from robustlmi.lpv import LPVController

SMALL = Doublet(amplitude_deg=2.0, start=1.0, width=3.0, duration=8.0)
KEYS = ("states", "inputs", "elevator_command", "controller_output")


@pytest.fixture(scope="module")
def op():
    return trim(180.0, np.radians(30.0), xcg=0.30)


def with_rates(k: LPVController, bounds) -> LPVController:
    g = np.random.default_rng(3)
    m, nk = k.A.shape[0], k.n_k
    rate_A = np.empty((m, 2, nk, nk))
    rate_A[:, 0] = 0.05 * g.normal(size=(m, nk, nk))  # per ft/s²
    rate_A[:, 1] = 0.1 * g.normal(size=(m, nk, nk))  # per deg/s
    return LPVController(k.points, k.A, k.B, k.C, k.names, rate_A=rate_A, rate_bounds=bounds)


def test_a_zero_rate_box_flies_the_frozen_controller(hand_controller, op):
    cmq = [0.4, -0.7]
    boxed = simulate(with_rates(hand_controller(), [(0.0, 0.0), (0.0, 0.0)]), cmq=cmq,
                     doublet=SMALL, trim_point=op)
    frozen = simulate(with_rates(hand_controller(), None), cmq=cmq, doublet=SMALL,
                      trim_point=op, scheduling_rate="zero")
    for key in KEYS:
        np.testing.assert_allclose(getattr(boxed, key), getattr(frozen, key), rtol=1e-12,
                                   atol=1e-12)
    assert boxed.rate_clipped.all() and not frozen.rate_clipped.any()
    assert "2 left the rate box" in boxed.message


def test_a_wide_rate_box_changes_nothing(hand_controller, op):
    cmq = [0.4, -0.7]
    wide = simulate(with_rates(hand_controller(), [(-1e9, 1e9), (-1e9, 1e9)]), cmq=cmq,
                    doublet=SMALL, trim_point=op)
    free = simulate(with_rates(hand_controller(), None), cmq=cmq, doublet=SMALL, trim_point=op)
    for key in KEYS:
        np.testing.assert_array_equal(getattr(wide, key), getattr(free, key))
    assert not wide.rate_clipped.any()
    assert "0 left the rate box" in wide.message
    # and the rate terms matter here: the frozen controller flies differently
    frozen = simulate(with_rates(hand_controller(), None), cmq=cmq, doublet=SMALL,
                      trim_point=op, scheduling_rate="zero")
    assert np.abs(frozen.states - free.states).max() > 1e-6
