"""Tests of the batched gain-scheduled closed-loop simulation and its metrics."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from f16 import UNCERTAIN_COEFFICIENTS, XCG_STUDY, SimulationSettings, trim
from f16.control.command import ideal_response
from f16.control.interconnection import Weights
from f16.sim.imex import ARK436L2SA
from f16.sim.metrics import doublet_metrics, summarize
from f16.sim.simulate import (
    Doublet,
    FastUnstablePoleWarning,
    SimulationResult,
    simulate,
    simulate_controllers,
    simulate_solve_ivp,
)
from robustlmi.errors import InputError
from robustlmi.lpv import LPVController


@pytest.fixture(scope="module")
def ctrl(hand_controller) -> LPVController:
    return hand_controller()


@pytest.fixture(scope="module")
def op():
    return trim(180.0, np.radians(30.0), xcg=XCG_STUDY)


SMALL = Doublet(amplitude_deg=2.0, start=1.0, width=3.0, duration=8.0)


# --- the integrator ---------------------------------------------------------------------------


def test_ark_tableau_order_conditions():
    """ARK4(3)6L[2]SA: every coupled order condition to order 4, stiffly accurate ESDIRK."""
    ARK_AE, ARK_AI, b, c = (ARK436L2SA.explicit, ARK436L2SA.implicit, ARK436L2SA.b,
                            ARK436L2SA.c)
    assert np.allclose(ARK_AE.sum(axis=1), c, atol=1e-15)
    assert np.allclose(ARK_AI.sum(axis=1), c, atol=1e-15)
    assert np.allclose(ARK_AI[-1], b, atol=1e-16)  # stiffly accurate
    assert np.allclose(np.diag(ARK_AI)[1:], 0.25)
    mats = (ARK_AE, ARK_AI)
    assert b.sum() == pytest.approx(1, abs=1e-15)
    assert b @ c == pytest.approx(1 / 2, abs=1e-15)
    assert b @ c**2 == pytest.approx(1 / 3, abs=1e-15)
    assert b @ c**3 == pytest.approx(1 / 4, abs=1e-15)
    for X in mats:
        assert b @ X @ c == pytest.approx(1 / 6, abs=1e-14)
        assert b @ (c * (X @ c)) == pytest.approx(1 / 8, abs=1e-14)
        assert b @ X @ c**2 == pytest.approx(1 / 12, abs=1e-14)
        for Y in mats:
            assert b @ X @ Y @ c == pytest.approx(1 / 24, abs=1e-14)
    # L-stability of the implicit part: R(z) = 1 + z bᵀ(I − z A)⁻¹ 1 → 0 as z → −∞
    z = -1e9
    R = 1 + z * b @ np.linalg.solve(np.eye(6) - z * ARK_AI, np.ones(6))
    assert abs(R) < 1e-6


# A smooth configuration for the accuracy checks. The model's right-hand side is only piecewise
# smooth: the aero tables are piecewise linear in α (5° nodes, the design point α = 30° is one)
# and δe (12° nodes), tgear has a kink at throttle 0.77 and the engine lag PDOT *jumps* when the
# power crosses 50 %. Fixed-step methods drop to order 1–2 at such points, so the order and the
# solve_ivp agreement are measured on a small doublet about (175 ft/s, 32.5°), where α stays in
# (30°, 35°), δe in (−12°, 0°), throttle < 0.77 and power < 50 % (asserted below).
SMOOTH = Doublet(amplitude_deg=0.25, start=1.0, width=3.0, duration=8.0)


@pytest.fixture(scope="module")
def op_smooth():
    return trim(175.0, np.radians(32.5), xcg=XCG_STUDY)


def _assert_smooth_region(r):
    alpha = np.degrees(r.states[..., 1])
    assert 30 < alpha.min() and alpha.max() < 35
    assert -12 < r.inputs[..., 1].min() and r.inputs[..., 1].max() < 0
    assert r.inputs[..., 0].max() < 0.77 and r.states[..., 4].max() < 50


def test_matches_solve_ivp_nonstiff(ctrl, op_smooth):
    """Single run vs solve_ivp (DOP853, rtol 1e-10) to 1e-6 relative in every state.

    Non-stiff scheduled controller (poles ≤ 22 rad/s) on a smooth part of the model (see
    SMOOTH). The measured deviation is ≈ 1e-8 or below.
    """
    r = simulate(ctrl, settings=SimulationSettings(doublet=SMOOTH, dt=0.01, trim_point=op_smooth),
                 cmq=[0.6])
    _assert_smooth_region(r)
    ref = simulate_solve_ivp(ctrl, 0.6,
                             settings=SimulationSettings(doublet=SMOOTH, trim_point=op_smooth),
                             t_eval=r.t, method="DOP853", rtol=1e-10, atol=1e-12)
    x, xr = r.states[:, 0], ref.states[:, 0]
    scale = np.max(np.abs(xr), axis=0)
    # q is zero at trim: measure it against its own range over the run
    scale[2] = np.ptp(xr[:, 2])
    dev = np.max(np.abs(x - xr), axis=0) / scale
    assert np.all(dev < 1e-6), dev
    # the response is not trivial: the doublet moves γ and q
    assert np.ptp(np.degrees(r.gamma)) > 0.2
    assert np.ptp(xr[:, 2]) > 1e-3


@pytest.mark.slow
def test_fourth_order_convergence(ctrl, op_smooth):
    """Halving the step divides the error by ≈ 16 (order 4) on the smooth, non-stiff loop."""
    flight = SimulationSettings(doublet=SMOOTH, trim_point=op_smooth)

    def run(dt):
        return simulate(ctrl, cmq=[0.0], settings=flight.replace(dt=dt)).states[:, 0]

    ref = run(0.0025)[::4]
    e1 = np.max(np.abs(run(0.02) - ref[::2]), axis=0)
    e2 = np.max(np.abs(run(0.01) - ref), axis=0)
    ratio = e1 / e2
    assert np.all(ratio > 10), ratio


def test_trim_held(ctrl, op):
    """Zero command, Δ = 0: the trim is held to 1e-6 over 20 s (controller starts at rest)."""
    r = simulate(ctrl,
                 settings=SimulationSettings(doublet=Doublet(amplitude_deg=0.0), trim_point=op),
                 cmq=[0.0])
    drift = np.max(np.abs(r.states[:, 0] - op.x), axis=0)
    assert r.t[-1] == pytest.approx(20.0)
    assert np.all(drift <= 1e-6), drift
    assert np.max(np.abs(r.inputs[:, 0] - op.u)) <= 1e-6


def test_stiff_controller_is_integrated_stably(ctrl, hand_controller):
    """A 1e8 rad/s controller mode (|λ| dt = 1e6) stays bounded and acts like its static limit."""
    slow = simulate(hand_controller(fast=1e3), settings=SimulationSettings(doublet=SMALL),
                    cmq=[0.3, -0.3])
    stiff = simulate(hand_controller(fast=1e8), settings=SimulationSettings(doublet=SMALL),
                     cmq=[0.3, -0.3])
    base = simulate(ctrl, settings=SimulationSettings(doublet=SMALL), cmq=[0.3, -0.3])
    assert np.all(np.isfinite(stiff.states)) and not stiff.departed.any()
    # 1e3 and 1e8 differ by O(1/1e3) of the response; both differ from the base controller
    d_stiff_slow = np.max(np.abs(stiff.gamma - slow.gamma))
    d_stiff_base = np.max(np.abs(stiff.gamma - base.gamma))
    assert d_stiff_slow < 1e-2 * d_stiff_base
    assert stiff.controller_pole_max == pytest.approx(1e8, rel=1e-9)


def test_fast_unstable_pole_warns(ctrl):
    bad = LPVController(ctrl.points, ctrl.A.copy(), ctrl.B, ctrl.C, ctrl.names)
    bad.A[:, 2, 2] = 1e6
    with pytest.warns(FastUnstablePoleWarning):
        r = simulate(bad, settings=SimulationSettings(doublet=Doublet(duration=0.5)), cmq=[0.0])
    assert r.fast_unstable_poles


# --- batching and departure -------------------------------------------------------------------


def test_departing_sample_is_frozen_and_harmless(ctrl):
    """A sample with pitch damping reversed departs; the others equal a run without it."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the departing sample's overflow must not leak
        r = simulate(ctrl, settings=SimulationSettings(doublet=SMALL), cmq=[0.4, -60.0, -0.7])
    alone = simulate(ctrl, settings=SimulationSettings(doublet=SMALL), cmq=[0.4, -0.7])
    assert r.departed.tolist() == [False, True, False]
    assert r.status == "departed" and not r.success
    assert np.isfinite(r.departure_time[1]) and r.departure_reason[1] in {"alpha", "non-finite"}
    k = round(float(r.departure_time[1]) / r.dt)
    # frozen: the record after departure repeats the last valid state, which is valid
    assert np.all(r.states[k:, 1] == r.states[k - 1, 1])
    assert np.all(np.isfinite(r.states))
    lo, hi = np.radians((-10.0, 45.0))
    assert lo <= r.states[-1, 1, 1] <= hi
    np.testing.assert_allclose(r.states[:, [0, 2]], alone.states, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.inputs[:, [0, 2]], alone.inputs, rtol=1e-12, atol=1e-12)
    m = doublet_metrics(r)
    assert np.isnan(m.rms_error[1]) and np.all(np.isfinite(m.rms_error[[0, 2]]))
    assert summarize(m).n_departed == 1


_FIELDS = ("states", "inputs", "elevator_command", "controller_output", "clipped", "departed",
           "departure_time", "departure_reason")


def _assert_same(a: SimulationResult, b: SimulationResult) -> None:
    for name in _FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_batch_equals_single_runs(ctrl):
    """Every sample's numbers are those of a run alone, bit for bit (one departs)."""
    cm = [0.9, -0.9, 0.1, -60.0, 0.5]
    short = Doublet(amplitude_deg=2.0, start=0.5, width=1.0, duration=3.0)
    batch = simulate(ctrl, settings=SimulationSettings(doublet=short), cmq=cm)
    assert batch.departed.tolist() == [False, False, False, True, False]
    for i, c in enumerate(cm):
        one = simulate(ctrl, settings=SimulationSettings(doublet=short), cmq=[c])
        for name in _FIELDS:
            got = getattr(batch, name)
            got = got[:, i : i + 1] if got.ndim > 1 else got[i : i + 1]
            np.testing.assert_array_equal(got, getattr(one, name), err_msg=name)


def test_several_controllers_in_one_batch_equal_separate_runs(ctrl, hand_controller, to_dense):
    """Controllers of different orders on the same samples: each result is its own run's."""
    short = Doublet(amplitude_deg=2.0, start=0.5, width=1.0, duration=3.0)
    ks = [ctrl, to_dense(hand_controller(fast=1e6)), hand_controller(fast=1e3)]
    cm = [0.9, -0.9, 0.1]
    together = simulate_controllers(ks, settings=SimulationSettings(doublet=short), cmq=cm)
    assert len(together) == 3
    for k, r in zip(ks, together, strict=True):
        _assert_same(r, simulate(k, settings=SimulationSettings(doublet=short), cmq=cm))
        assert r.controller_pole_max == pytest.approx(k.pole_magnitude_max())


def test_executor_chunks_are_bit_identical_to_serial(ctrl, hand_controller):
    """A real 2-process pool running chunks of 2 samples gives the serial numbers exactly."""
    from concurrent.futures import ProcessPoolExecutor

    short = Doublet(amplitude_deg=2.0, start=0.5, width=1.0, duration=2.0)
    ks = [ctrl, hand_controller(fast=1e6)]
    serial = simulate_controllers(ks, 5, settings=SimulationSettings(doublet=short, record_every=5),
                                  rng=11)
    with ProcessPoolExecutor(2) as pool:
        pooled = simulate_controllers(ks, 5,
                                      settings=SimulationSettings(doublet=short, record_every=5),
                                      rng=11, executor=pool, chunk_size=2, progress=True)
    for a, b in zip(serial, pooled, strict=True):
        _assert_same(a, b)
        np.testing.assert_array_equal(a.cmq, b.cmq)
        assert a.message == b.message and a.seed == b.seed == 11


def test_cmq_changes_the_response(ctrl):
    r = simulate(ctrl, settings=SimulationSettings(doublet=SMALL), cmq=[-1.0, 1.0])
    assert np.max(np.abs(r.states[:, 0, 2] - r.states[:, 1, 2])) > 1e-3


def test_samples_reproducible_and_recorded(ctrl):
    short = Doublet(duration=0.2)
    a = simulate(ctrl, 5, settings=SimulationSettings(doublet=short), rng=7)
    b = simulate(ctrl, 5, settings=SimulationSettings(doublet=short), rng=7)
    c = simulate(ctrl, 5, settings=SimulationSettings(doublet=short), rng=8)
    np.testing.assert_array_equal(a.cmq, b.cmq)
    assert not np.array_equal(a.cmq, c.cmq)
    assert a.seed == 7 and a.distribution == "uniform"
    assert np.all(np.abs(a.cmq) <= 1)
    n = simulate(ctrl, 200, settings=SimulationSettings(doublet=Doublet(duration=0.01)), rng=1,
                 distribution="normal", std=0.3)
    assert np.all(np.abs(n.cmq) <= 1)
    assert np.std(n.cmq) == pytest.approx(0.3, rel=0.2)


def test_clipping_is_recorded(ctrl):
    """Start near the hull's lower edge (190 ft/s, 25°): a nose-down command pushes α below."""
    op = trim(190.0, np.radians(25.0), xcg=XCG_STUDY)
    r = simulate(ctrl,
                 settings=SimulationSettings(trim_point=op, doublet=Doublet(amplitude_deg=-3.0,
                                                                  width=3.0, duration=8.0)),
                 cmq=[0.0])
    assert r.clipped_any[0]
    alpha = np.degrees(r.states[:, 0, 1])
    # every recorded time with α well below the hull (lowest α 25°) is flagged
    assert np.all(r.clipped[alpha < 24.9, 0])


def test_ideal_response_is_the_second_order_model(ctrl):
    """Ideal γ equals the analytic step responses of ω²/(s² + 2ζωs + ω²) superposed."""
    w = Weights()
    r = simulate(ctrl, settings=SimulationSettings(doublet=Doublet(duration=3.0)), cmq=[0.0])
    wn, z = w.model_frequency, w.model_damping
    wd = wn * np.sqrt(1 - z**2)

    def step(t):
        t = np.maximum(t, 0)
        return 1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / np.sqrt(1 - z**2) * np.sin(wd * t))

    a = np.radians(10.0)
    expected = a * step(r.t - 1.0) * (r.t >= 1.0)
    np.testing.assert_allclose(r.ideal - (r.trim.theta - r.trim.alpha), expected, atol=1e-12)
    np.testing.assert_allclose(r.command, np.where(r.t >= 1, a, 0.0) + r.trim.theta - r.trim.alpha)


def test_record_every_and_progress(ctrl):
    full = simulate(ctrl, settings=SimulationSettings(doublet=Doublet(duration=1.0)), cmq=[0.2])
    thin = simulate(ctrl,
                    settings=SimulationSettings(doublet=Doublet(duration=1.0), record_every=10),
                    cmq=[0.2], progress=True)
    np.testing.assert_array_equal(thin.t, full.t[::10])
    np.testing.assert_allclose(thin.states, full.states[::10], rtol=0, atol=0)
    assert isinstance(thin, SimulationResult)


# --- argument errors --------------------------------------------------------------------------


@pytest.mark.parametrize("n", [0, -3, 2.5, True, "10"])
def test_bad_sample_count(ctrl, n):
    with pytest.raises(InputError, match="n_samples"):
        simulate(ctrl, n)


def test_bad_distribution(ctrl):
    with pytest.raises(InputError, match="distribution"):
        simulate(ctrl, 3, distribution="cauchy")
    with pytest.raises(InputError, match="std"):
        simulate(ctrl, 3, distribution="normal", std=-1.0)


def test_bad_controller(ctrl):
    with pytest.raises(InputError, match="controller"):
        simulate("not a controller", 3)
    wrong_y = LPVController(ctrl.points, ctrl.A, ctrl.B[:, :, :3], ctrl.C, ctrl.names)
    with pytest.raises(InputError, match="controller must take 4 measurements"):
        simulate(wrong_y, 3)
    one_axis = LPVController(ctrl.points[:, :1] + np.arange(10)[:, None], ctrl.A, ctrl.B, ctrl.C)
    with pytest.raises(InputError, match="controller must be scheduled on 2"):
        simulate(one_axis, 3)


def test_bad_step_and_options(ctrl):
    with pytest.raises(InputError, match="dt must divide"):
        simulate(ctrl, 1, settings=SimulationSettings(dt=0.3))
    with pytest.raises(InputError, match="dt must be"):
        simulate(ctrl, 1, settings=SimulationSettings(dt=-0.01))
    with pytest.raises(InputError, match="record_every"):
        simulate(ctrl, 1, settings=SimulationSettings(record_every=7))
    with pytest.raises(InputError, match="cmq"):
        simulate(ctrl, cmq=[np.nan])
    with pytest.raises(InputError, match="v_min"):
        simulate(ctrl, 1, settings=SimulationSettings(v_min=0.0))
    with pytest.raises(InputError, match="Doublet"):
        Doublet(width=0.0)
    with pytest.raises(InputError, match="chunk_size"):
        simulate(ctrl, 1, chunk_size=0)


def test_bad_controller_sets_and_sizes(ctrl, with_feedthrough):
    with pytest.raises(InputError, match="non-empty sequence"):
        simulate_controllers([], 3)
    with pytest.raises(InputError, match=r"controllers\[1\] must be"):
        simulate_controllers([ctrl, "nominal"], 3)
    with pytest.raises(InputError, match=r"controller.D must have shape \(10, 2, 4\)"):
        simulate(with_feedthrough(ctrl, np.zeros((10, 4, 2))), 1)
    # refused before any work, with the size it would have
    with pytest.raises(InputError, match=r"GiB .*record_every"):
        simulate(ctrl, cmq=np.zeros(10**7))


# --- metrics ----------------------------------------------------------------------------------


def _synthetic(op, gamma_deg: np.ndarray, t: np.ndarray) -> SimulationResult:
    """A result whose γ (deg, relative to trim) is prescribed, for metric checks."""
    d = Doublet()
    n_t, N = gamma_deg.shape
    states = np.tile(op.x, (n_t, N, 1))
    states[..., 3] = states[..., 1] + np.radians(gamma_deg)
    inputs = np.tile(op.u, (n_t, N, 1))
    g0 = op.theta - op.alpha
    return SimulationResult(
        t=t, states=states, inputs=inputs, elevator_command=inputs[..., 1].copy(),
        controller_output=np.zeros((n_t, N, 2)), command=d(t) + g0,
        ideal=ideal_response(Weights(), d, t, t[1] - t[0]) + g0, cmq=np.zeros(N),
        departed=np.zeros(N, dtype=bool), departure_time=np.full(N, np.nan),
        departure_reason=np.full(N, "", dtype=object), clipped=np.zeros((n_t, N), dtype=bool),
        trim=op, dt=float(t[1] - t[0]), doublet=d, distribution="given", seed=None,
        controller_pole_max=0.0, fast_unstable_poles=False,
    )


def test_metrics_on_prescribed_responses(op):
    t = np.arange(201) * 0.1
    d = Doublet()
    cmd = np.degrees(d(t))
    exact = cmd.copy()
    offset = cmd + 0.5
    # overshoot of 3° (15 % of the 20° step) at t = 7 s, settled after 8 s
    bump = cmd.copy()
    bump[(t >= 6) & (t < 8)] = -13.0
    r = _synthetic(op, np.column_stack([exact, offset, bump]), t)
    m = doublet_metrics(r)
    gi = np.degrees(r.ideal - (r.trim.theta - r.trim.alpha))
    assert m.overshoot[0] == pytest.approx(0.0, abs=1e-12)
    assert m.settling_time[0] == pytest.approx(0.0, abs=1e-12)
    assert m.overshoot[2] == pytest.approx(15.0)
    assert m.settling_time[2] == pytest.approx(2.0)
    assert m.rms_error[1] - m.rms_error[0] > 0
    expected_rms = np.sqrt(np.trapezoid((offset - gi) ** 2, t) / 20.0)
    assert m.rms_error[1] == pytest.approx(expected_rms, rel=1e-12)
    assert m.max_error[0] == pytest.approx(np.max(np.abs(exact - gi)))
    assert 0 < m.ideal_overshoot < 5 and 2 < m.ideal_settling_time < 5
    s = summarize(m)
    assert s.median["overshoot"] == pytest.approx(np.median(m.overshoot))
    assert s.n_departed == 0 and s.n_samples == 3
    median_rms = f"{np.median(m.rms_error):.4g}"
    assert f"| rms_error | {median_rms} |" in s.table()


def test_metrics_argument_errors(ctrl):
    with pytest.raises(InputError, match="result"):
        doublet_metrics(object())
    r = simulate(ctrl, settings=SimulationSettings(doublet=Doublet(duration=1.0)), cmq=[0.0])
    with pytest.raises(InputError, match="band"):
        doublet_metrics(r, band=2.0)
    with pytest.raises(InputError, match="metrics"):
        summarize(r)


def test_figure2_panels(op):
    import matplotlib.pyplot as plt

    from f16.sim.plots import plot_doublet_responses

    t = np.arange(201) * 0.1
    g = np.column_stack([np.degrees(Doublet()(t))] * 3)
    r = _synthetic(op, g, t)
    r.departed[1], r.departure_time[1] = True, 5.0
    fig, axes = plt.subplots(1, 2)
    out = plot_doublet_responses([r, r], ax=axes, titles=["nominal", "robust"])
    assert out is fig
    # 3 samples + command + ideal per panel; the ideal is dashed
    assert len(axes[0].lines) == 5
    assert axes[0].lines[-1].get_linestyle() == "--"
    assert axes[0].lines[1].get_xdata().max() < 5.0  # departed sample drawn up to departure
    with pytest.raises(InputError, match="axes"):
        plot_doublet_responses([r, r], ax=axes[:1])
    plt.close("all")


# --- many uncertain coefficients (deltas=) ---------------------------------------------------

_SHORT = Doublet(amplitude_deg=2.0, start=0.5, width=1.0, duration=2.0)


def test_delta_cmq_equals_cmq(ctrl):
    """deltas={"Cmq": c} is the same campaign as cmq=c, bit for bit, and records its factors."""
    c = np.array([0.7, -0.4, 0.0])
    a = simulate(ctrl, settings=SimulationSettings(doublet=_SHORT), cmq=c)
    b = simulate(ctrl, settings=SimulationSettings(doublet=_SHORT), deltas={"Cmq": c})
    _assert_same(a, b)
    np.testing.assert_array_equal(a.cmq, b.cmq)
    np.testing.assert_array_equal(a.delta, b.delta)
    k = UNCERTAIN_COEFFICIENTS.index("Cmq")
    np.testing.assert_array_equal(b.delta[:, k], c)
    assert np.count_nonzero(np.delete(b.delta, k, axis=1)) == 0


def test_delta_other_coefficients_change_the_trajectory(ctrl, hand_controller):
    """A non-Cmq factor moves the loop; a zero one does not; a number applies to every sample;
    several controllers see the same factors."""
    nominal = simulate(ctrl, settings=SimulationSettings(doublet=_SHORT), cmq=[0.0, 0.0])
    zero = simulate(ctrl, settings=SimulationSettings(doublet=_SHORT),
                    deltas={"Cm": [0.0, 0.0], "mass": 0.0})
    _assert_same(nominal, zero)
    for name, value in (("Cm", 0.2), ("thrust", -0.1), ("mass", 0.15), ("elevator", 0.25)):
        r = simulate(ctrl, settings=SimulationSettings(doublet=_SHORT),
                     deltas={name: [value, 0.0], "Cmq": 0.3})
        ref = simulate(ctrl, settings=SimulationSettings(doublet=_SHORT), cmq=[0.3, 0.3])
        moved = np.max(np.abs(r.states[:, 0] - ref.states[:, 0]), axis=0)
        assert moved.max() > 1e-6, name
        np.testing.assert_array_equal(r.states[:, 1], ref.states[:, 1], err_msg=name)
        np.testing.assert_array_equal(r.cmq, [0.3, 0.3])
    two = simulate_controllers([ctrl, hand_controller(fast=1e3)],
                               settings=SimulationSettings(doublet=_SHORT),
                               deltas={"Cz": [0.1, -0.1]})
    np.testing.assert_array_equal(two[0].delta, two[1].delta)
    _assert_same(two[0], simulate(ctrl, settings=SimulationSettings(doublet=_SHORT),
                                  deltas={"Cz": [0.1, -0.1]}))


@pytest.mark.parametrize(
    ("delta", "match"),
    [
        ({"Cmqq": [0.1]}, "unknown"),
        ({}, "non-empty mapping"),
        ([0.1, 0.2], "mapping"),
        ({"Cmq": [0.1, np.nan]}, r"deltas\['Cmq'\] must be finite"),
        ({"Cm": [np.inf]}, r"deltas\['Cm'\] must be finite"),
        ({"Cmq": [[0.1, 0.2]]}, r"deltas\['Cmq'\] must be a number or a 1-D array"),
        ({"Cmq": [0.1, 0.2], "Cm": [0.1, 0.2, 0.3]}, "same length"),
        ({"Cmq": []}, "empty"),
        ({"Cmq": ["a"]}, r"deltas\['Cmq'\] must be real"),
        ({"mass": [-1.0]}, "must be > -1"),
    ],
)
def test_delta_refused(ctrl, delta, match):
    with pytest.raises(InputError, match=match):
        simulate(ctrl, settings=SimulationSettings(doublet=_SHORT), deltas=delta)


def test_delta_and_cmq_together_refused(ctrl):
    with pytest.raises(InputError, match="cmq or deltas"):
        simulate(ctrl, settings=SimulationSettings(doublet=_SHORT), cmq=[0.1], deltas={"Cm": [0.1]})


# --- SimulationSettings, and the deprecated keywords ------------------------------------------

def test_the_deprecated_keywords_warn_and_fly_the_same_campaign(ctrl, hand_controller, op):
    """Each settings keyword (and delta=) still works for one release, with a
    DeprecationWarning, and gives the campaign of settings= bit for bit."""
    flight = SimulationSettings(doublet=_SHORT, dt=0.005, trim_point=op, record_every=2,
                                elevator_rate_limit=60.0, v_min=90.0)
    new = simulate(ctrl, settings=flight, deltas={"Cmq": [0.3, -0.2], "Cm": 0.1})
    legacy = dict(doublet=_SHORT, dt=0.005, trim_point=op, record_every=2,
                  elevator_rate_limit=60.0, v_min=90.0)
    with pytest.warns(DeprecationWarning) as caught:
        old = simulate(ctrl, delta={"Cmq": [0.3, -0.2], "Cm": 0.1}, **legacy)
    _assert_same(new, old)
    text = " ".join(str(w.message) for w in caught)
    assert "settings=SimulationSettings(" in text and "deltas=" in text
    # a keyword overrides that field of settings=
    with pytest.warns(DeprecationWarning, match="dt="):
        mixed = simulate(ctrl, settings=flight.replace(dt=0.01), deltas={"Cmq": [0.3, -0.2],
                                                                          "Cm": 0.1},
                         **{"dt": 0.005})
    _assert_same(new, mixed)
    ks = [ctrl, hand_controller(fast=1e3)]
    with pytest.warns(DeprecationWarning, match="simulate_controllers"):
        both = simulate_controllers(ks, cmq=[0.1], **{"doublet": _SHORT})
    again = simulate_controllers(ks, cmq=[0.1], settings=SimulationSettings(doublet=_SHORT))
    for a, b in zip(both, again, strict=True):
        _assert_same(a, b)


def test_settings_are_frozen_and_checked(ctrl):
    flight = SimulationSettings(doublet=_SHORT)
    with pytest.raises(AttributeError):
        flight.dt = 0.02  # frozen
    assert flight.replace(dt=0.02).dt == 0.02 and flight.dt == 0.01
    with pytest.raises(InputError, match=r"settings must be an f16\.SimulationSettings"):
        simulate(ctrl, cmq=[0.0], settings={"dt": 0.01})
    with pytest.raises(InputError, match=r"unexpected keyword argument\(s\) \['dtt'\]"):
        simulate(ctrl, cmq=[0.0], dtt=0.01)
    with pytest.raises(InputError, match="not both"):
        simulate(ctrl, deltas={"Cm": [0.1]}, **{"delta": {"Cm": [0.1]}})
