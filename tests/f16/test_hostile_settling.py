"""The doublet settling metric against hand-computed cases (issue 24: "not settled" for every
controller), and the band the reports use."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import brentq

from f16.control.command import Doublet
from f16.sim.metrics import REPORT_BAND, doublet_metrics, summarize
from f16.sim.simulate import SimulationResult

DT = 0.001
DOUBLET = Doublet(amplitude_deg=10.0, start=1.0, width=5.0, duration=20.0)


def _result(gamma_deg: np.ndarray, ideal_deg: np.ndarray) -> SimulationResult:
    """A SimulationResult holding the given flight-path angles (trim at θ = α = 0)."""
    t = np.arange(0.0, DOUBLET.duration + DT / 2, DT)
    n_t, n = gamma_deg.shape
    states = np.zeros((n_t, n, 5))
    states[..., 3] = np.radians(gamma_deg)  # γ = θ − α with α = 0
    trim = SimpleNamespace(theta=0.0, alpha=0.0, elevator=0.0, throttle=0.0)
    zeros = np.zeros((n_t, n))
    return SimulationResult(
        t=t, states=states, inputs=np.zeros((n_t, n, 2)), elevator_command=zeros,
        controller_output=zeros, command=zeros, ideal=np.radians(ideal_deg), cmq=np.zeros(n),
        departed=np.zeros(n, bool), departure_time=np.full(n, np.nan),
        departure_reason=np.array([""] * n, dtype=object), clipped=np.zeros((n_t, n), bool),
        trim=trim, dt=DT, doublet=DOUBLET, distribution="uniform", seed=0,
        controller_pole_max=-1.0, fast_unstable_poles=False)


def _response(step_fn) -> np.ndarray:
    """γ(t): in each step's window, ``L_k − ΔL_k · step_fn(t − t_k)`` (step_fn(0) = 1)."""
    t = np.arange(0.0, DOUBLET.duration + DT / 2, DT)
    g = np.zeros_like(t)
    prev = 0.0
    switches = DOUBLET.switch_times
    for k, (tk, level) in enumerate(zip(switches, DOUBLET.levels_deg, strict=True)):
        end = switches[k + 1] if k + 1 < len(switches) else np.inf
        seg = (t >= tk) & (t < end)
        g[seg] = level - (level - prev) * step_fn(t[seg] - tk)
        prev = level
    return g


def _second_order_error(s, zeta=0.75, w=0.7):
    """1 − y(s) of the unit step response of ω²/(s² + 2ζωs + ω²) (closed form)."""
    wd = w * math.sqrt(1 - zeta**2)
    return np.exp(-zeta * w * s) * (np.cos(wd * s) + zeta / math.sqrt(1 - zeta**2)
                                    * np.sin(wd * s))


@pytest.mark.parametrize(("tau", "band"), [(1.0, 0.05), (1.0, 0.20), (0.5, 0.02)])
def test_first_order_settling_is_tau_ln_one_over_band(tau, band):
    g = _response(lambda s: np.exp(-s / tau))
    m = doublet_metrics(_result(g[:, None], g), band=band)
    expected = tau * math.log(1 / band)  # e^{-T/τ} = band
    assert m.step_settling_time[0] == pytest.approx([expected] * 3, abs=2 * DT)
    assert m.settled[0] and m.overshoot[0] == 0.0


def test_a_step_still_outside_the_band_at_the_next_step_is_not_settled():
    tau = 2.0  # 5 %: 2 ln 20 = 5.99 s > the 5-s halves; the last step has 9 s
    g = _response(lambda s: np.exp(-s / tau))
    m = doublet_metrics(_result(g[:, None], g), band=0.05)
    assert np.isnan(m.step_settling_time[0, :2]).all()
    assert m.step_settling_time[0, 2] == pytest.approx(tau * math.log(20), abs=2 * DT)
    assert not m.settled[0] and summarize(m).n_unsettled == 1


def test_the_ideal_model_settles_at_its_closed_form_time():
    """ω = 0.7 rad/s, ζ = 0.75 (f16.control.Weights): the last time |1 − y| = 5 %."""
    g = _response(_second_order_error)
    exact = brentq(lambda s: abs(_second_order_error(s)) - 0.05, 3.0, 5.0)
    m = doublet_metrics(_result(g[:, None], g), band=0.05)
    assert m.ideal_step_settling_time == pytest.approx([exact] * 3, abs=2 * DT)
    assert 4.4 < exact < 4.6
    # the peak, exp(−ζπ/√(1 − ζ²)) = 2.84 %, comes at π/ω_d = 6.8 s: only the last step
    # (9 s long) reaches it
    peak = math.exp(-0.75 * math.pi / math.sqrt(1 - 0.75**2))
    assert m.ideal_overshoot == pytest.approx(100 * peak, abs=1e-3)


def test_a_response_that_leaves_the_band_again_settles_at_its_last_exit():
    def bump(s):  # inside 5 % from 1 s, out again (8 %) between 2.0 and 2.5 s, then 0
        out = np.where(s < 1.0, 1.0 - s, 0.0)
        return np.where((s >= 2.0) & (s < 2.5), 0.08, out)
    g = _response(bump)
    m = doublet_metrics(_result(g[:, None], g), band=0.05)
    assert m.step_settling_time[0] == pytest.approx([2.5] * 3, abs=2 * DT)


def test_the_report_band_separates_a_lagging_loop_from_a_tracking_one():
    """Two loops that both miss 5 % in the 5-s halves: one a little slower than the ideal
    model (τ = 1.5 s: 20 % after 2.4 s), one lagging (τ = 3.5 s: 20 % only after 5.6 s)."""
    tracking = _response(lambda s: np.exp(-s / 1.5))
    lagging = _response(lambda s: np.exp(-s / 3.5))
    ideal = _response(_second_order_error)
    both = np.column_stack([tracking, lagging])
    at5 = doublet_metrics(_result(both, ideal), band=0.05)
    assert not at5.settled.any() or at5.settled.tolist() == [True, False]
    wide = doublet_metrics(_result(both, ideal), band=REPORT_BAND)
    assert wide.settled.tolist() == [True, False]
    assert REPORT_BAND == 0.20
