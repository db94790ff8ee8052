"""hinfsyn on published benchmark plants against independently computed optimal levels.

The plants (COMPleib aircraft, helicopter, reactor, decentralised and distillation models,
textbook plants with D11 ≠ 0 and D22 ≠ 0, the badly scaled Wu et al. LPV example) and
their reference levels are in `robustlmi.lpv.example_plants`. The references are
recomputed here from scratch (Riccati γ-iteration, SLICOT), then ``hinfsyn(plant,
backoff=1.05)`` must give a controller whose every closed loop verifies independently,
with ``gamma_min`` within 1e-3 of the reference.

The held-out plants — AC7, AC8, AC12, HE4, REA3, SCHERER, ROT — were run for the first
time after the synthesis pipeline was written (AC7 then missed the 1e-3 match by 1 %,
which led to the balanced passes and the certification step now in ``hinfsyn``).
"""

import warnings

import numpy as np
import pytest
from lpv_helpers import independent_norms
from references import regularised, riccati_gamma, slicot_achieved

import robustlmi as rl
from robustlmi.lpv import example_plants as ex

pytest.importorskip("control")

FAST = ["AC2", "AC4", "AC7", "AC12", "HE1", "DIS4", "BDT1", "MIXSENS", "SCHERER", "ROT"]
SLOW = [n for n in ex.BENCHMARKS if n not in FAST]


def _check(name: str) -> None:
    plant = ex.benchmark_plant(name)
    ref, _ = ex.REFERENCE_GAMMA[name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        res = rl.lpv.hinfsyn(plant, backoff=1.05)
        if ref == 0.0:  # infimum 0, not attained: said so, and a level of our choosing works
            assert res.status == rl.status.NOT_RUN and res.gamma_min == 0.0
            assert res.infimum_attained is False
            res = rl.lpv.hinfsyn(plant, gamma=1e-2)
            assert res.success, res.message
            assert np.all(independent_norms(plant, res.controller) <= 1e-2 * (1 + 1e-3))
            return
    assert res.success, res.message
    norms = independent_norms(plant, res.controller)
    assert np.all(np.isfinite(norms)) and np.all(norms <= res.gamma * (1 + 1e-3))
    assert res.gamma == pytest.approx(1.05 * res.gamma_min, rel=1e-12)
    assert res.gamma_min == pytest.approx(ref, rel=1e-3)


@pytest.mark.parametrize("name", FAST)
def test_benchmark_plant(name):
    _check(name)


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW)
def test_benchmark_plant_slow(name):
    _check(name)


RECOMPUTE = [
    pytest.param(n, marks=pytest.mark.slow) if "SB10AD" in ex.REFERENCE_GAMMA[n][1] else n
    for n in ex.BENCHMARKS
    if ex.REFERENCE_GAMMA[n][0] > 0
]


@pytest.mark.parametrize("name", RECOMPUTE)
def test_reference_levels_recomputed(name):
    # The stored references are what their stated method gives (no LMI involved).
    plant = ex.benchmark_plant(name)
    ref, how = ex.REFERENCE_GAMMA[name]
    if "SB10AD" in how:
        claimed, achieved = slicot_achieved(plant)
        assert achieved == pytest.approx(claimed, rel=1e-6)  # self-consistent
        value = achieved
    elif "ε = " in how:
        value = riccati_gamma(regularised(plant, float(how.rsplit("ε = ", 1)[1])),
                              lo=1e-3 * ref, hi=1e3 * ref)
    else:
        value = riccati_gamma(plant, lo=1e-3 * ref, hi=1e3 * ref)
    # Near the optimum, with ε ≤ 1e-5, the Riccati test is decided by rounding: the stored
    # values (an Intel Xeon) and a recomputation on an AMD EPYC differ by up to 4.8e-6 (AC6).
    assert value == pytest.approx(ref, rel=1e-5)
