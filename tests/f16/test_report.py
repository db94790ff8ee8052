"""The reproduction report's pieces: per-step settling, strict JSON, Figure 2, stage lines."""

import json

import numpy as np
import pytest
from matplotlib.figure import Figure

import f16
from f16.driver import Context, to_json
from f16.driver.store import StageStore
from f16.paper.config import ReproduceConfig
from f16.paper.rate_bounded import DesignChoice
from f16.paper.report import _rb_continuum_words, render_markdown
from f16.sim.metrics import doublet_metrics, summarize
from f16.sim.plots import plot_doublet_responses
from f16.sim.simulate import Doublet, SimulationResult


@pytest.fixture(scope="module")
def op():
    return f16.trim(180.0, np.radians(30.0), xcg=0.30)


def _prescribed(op, gamma_deg: np.ndarray, t: np.ndarray, departed=None) -> SimulationResult:
    """A result whose γ (deg, relative to the trim) is prescribed; the ideal is the command."""
    d = Doublet()
    n_t, n = gamma_deg.shape
    states = np.tile(op.x, (n_t, n, 1))
    states[..., 3] = states[..., 1] + np.radians(gamma_deg)
    inputs = np.tile(op.u, (n_t, n, 1))
    g0 = op.theta - op.alpha
    dep = np.zeros(n, dtype=bool) if departed is None else np.asarray(departed)
    return SimulationResult(
        t=t, states=states, inputs=inputs, elevator_command=inputs[..., 1].copy(),
        controller_output=np.zeros((n_t, n, 2)), command=d(t) + g0, ideal=d(t) + g0,
        cmq=np.zeros(n), departed=dep, departure_time=np.where(dep, 3.0, np.nan),
        departure_reason=np.full(n, "", dtype=object), clipped=np.zeros((n_t, n), dtype=bool),
        trim=op, dt=float(t[1] - t[0]), doublet=d, distribution="given", seed=None,
        controller_pole_max=0.0, fast_unstable_poles=False,
    )


def test_settling_is_measured_per_step_and_summarised_without_nan(op):
    t = np.arange(201) * 0.1
    cmd = np.degrees(Doublet()(t))
    bump = cmd.copy()
    bump[(t >= 6) & (t < 8)] = -13.0  # step 2 (+10° → −10°) settles 2 s after it
    lag = cmd.copy()
    lag[(t >= 1) & (t < 6)] = 5.0  # step 1 never reaches +10° ± 0.5° before t = 6 s
    m = doublet_metrics(_prescribed(op, np.column_stack([cmd, bump, lag]), t))
    assert [s[0] for s in m.steps] == [1.0, 6.0, 11.0]
    assert [s[1:] for s in m.steps] == [(0.0, 10.0), (10.0, -10.0), (-10.0, 0.0)]
    np.testing.assert_allclose(m.step_settling_time[0], [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(m.step_settling_time[1], [0.0, 2.0, 0.0], atol=1e-12)
    assert np.isnan(m.step_settling_time[2, 0])
    np.testing.assert_allclose(m.step_settling_time[2, 1:], [0.0, 0.0], atol=1e-12)
    # the largest over the steps, NaN when one step did not settle (as before)
    np.testing.assert_allclose(m.settling_time[:2], [0.0, 2.0], atol=1e-12)
    assert np.isnan(m.settling_time[2]) and list(m.settled) == [True, True, False]
    s = summarize(m)
    first, second, _ = s.steps
    assert (first.n_settled, first.n_samples, second.n_settled) == (2, 3, 3)
    assert first.median == pytest.approx(0.0) and second.median == pytest.approx(0.0)
    assert second.p95 == pytest.approx(np.percentile([0.0, 2.0, 0.0], 95))
    assert s.n_unsettled == 1
    json.dumps(to_json(s.__dict__ | {"steps": [x.__dict__ for x in s.steps]}), allow_nan=False)


def test_a_step_nobody_settles_is_none_and_departed_samples_are_left_out(op):
    t = np.arange(201) * 0.1
    cmd = np.degrees(Doublet()(t))
    lag = cmd.copy()
    lag[(t >= 1) & (t < 6)] = 5.0
    m = doublet_metrics(_prescribed(op, np.column_stack([lag, lag, cmd]), t,
                                    departed=[False, False, True]))
    assert np.all(np.isnan(m.step_settling_time[2]))  # departed: no settling at all
    s = summarize(m)
    assert s.steps[0].n_settled == 0 and s.steps[0].n_samples == 2
    assert s.steps[0].median is None and s.steps[0].p95 is None
    assert s.median["settling_time"] is None  # no sample settled every step
    assert s.steps[1].n_settled == 2
    assert "–" in s.table() and "nan" not in s.table().lower()


def test_to_json_gives_strict_json():
    data = {"a": float("nan"), "b": [np.float64(np.inf), np.int64(3)], "c": np.arange(2.0),
            "d": {"e": (1, None, True)}}
    out = to_json(data)
    assert out == {"a": None, "b": [None, 3], "c": [0.0, 1.0], "d": {"e": [1, None, True]}}
    json.dumps(out, allow_nan=False)
    with pytest.raises(TypeError, match="not JSON"):
        to_json({"x": object()})


def test_figure2_has_a_panel_and_a_legend_per_controller(op):
    t = np.arange(201) * 0.1
    cmd = np.degrees(Doublet()(t))
    r = _prescribed(op, np.column_stack([cmd, cmd + 1.0]), t, departed=[False, True])
    fig = Figure()
    axes = fig.subplots(2, 2).ravel()
    names = ["nominal", "robust", "vertex", "robust, frozen"]
    out = plot_doublet_responses([r] * 4, ax=axes, titles=names)
    assert out is fig
    for ax, name in zip(axes, names, strict=True):
        assert ax.get_title().startswith(name)
        labels = [text.get_text() for text in ax.get_legend().get_texts()]
        assert labels == ["Cmq samples (1)", "departed (1), up to departure", "command", "ideal"]
        assert ax.get_ylabel() == "flight-path angle γ [deg]"
        # γ in degrees: the ideal line is the command in degrees
        np.testing.assert_allclose(ax.lines[-1].get_ydata(), np.degrees(r.ideal))


def test_figure1_draws_gamma_in_degrees():
    from f16.paper.plots import frequency_response_samples, plot_frequency_responses

    data = frequency_response_samples(3, rng=1, omega=np.logspace(-2, 1, 20))
    fig = Figure()
    axes = fig.subplots(2, 3)
    plot_frequency_responses(axes, data=data)
    assert "γ (deg)" in axes[0, 2].get_title()
    nominal_db = axes[0, 2].lines[-1].get_ydata()
    np.testing.assert_allclose(nominal_db, 20 * np.log10(np.degrees(np.abs(data.nominal[2]))))
    labels = [text.get_text() for text in axes[0, 0].get_legend().get_texts()]
    assert labels == ["Δ samples (3)", "nominal (Δ = 0)"]


def test_stage_lines_are_printed_without_bars_and_resume_names_the_stage(tmp_path, capsys):
    cfg = ReproduceConfig.make(quick=True)
    ctx = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False)
    ctx.cached("done", lambda: {"v": 1})
    err = capsys.readouterr().err
    assert "stage done ...\n" in err and "stage done: done in " in err
    again = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False)
    assert again.cached("done", lambda: {"v": 2}) == {"v": 1}
    err = capsys.readouterr().err
    assert f"stage done: reused from {again.store.path('done')}" in err
    quiet = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False,
                    verbose=False)
    quiet.cached("done", lambda: {"v": 3})
    assert capsys.readouterr().err == ""


def test_warnings_in_a_stage_are_recorded_not_printed_and_survive_a_resume(tmp_path, capsys):
    import warnings

    def noisy():
        for _ in range(3):
            warnings.warn("solver says inaccurate", UserWarning, stacklevel=1)
        return {"v": 1}

    cfg = ReproduceConfig.make(quick=True)
    ctx = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False)
    ctx.cached("noisy", noisy)
    expected = [{"category": "UserWarning", "message": "solver says inaccurate", "count": 3}]
    assert ctx.warnings["noisy"] == expected
    err = capsys.readouterr().err
    assert "solver says inaccurate" not in err and "(3 warnings, listed in the report)" in err
    again = Context(cfg, StageStore(tmp_path, {"k": 0}, resume=True), tmp_path, progress=False)
    again.cached("noisy", noisy)
    assert again.warnings["noisy"] == expected and again.reused == ["noisy"]


def _minimal_report() -> dict:
    """A report.json as a quick run writes it, cut to what render_markdown reads."""
    step = {"time": 1.0, "level_from": 0.0, "level_to": 10.0, "n_settled": 0, "n_samples": 4,
            "median": None, "p95": None, "ideal": 4.5}
    summary = {"median": {"overshoot": 1.0, "rms_error": 1.0, "max_error": 1.0,
                          "elevator_peak": 1.0, "throttle_peak": 0.1},
               "p95": {"overshoot": 2.0, "rms_error": 2.0, "max_error": 2.0,
                       "elevator_peak": 2.0, "throttle_peak": 0.2},
               "steps": [step], "n_departed": 0, "n_unsettled": 4, "n_clipped": 0,
               "ideal_overshoot": 2.8, "band": 0.05}
    report = {
        "paper": {"gamma_nominal": 48.47, "gamma_design": 60.0, "n": 110,
                  "volume_initial": 5.2832e116, "mu": 52.832, "max_updates": 58785,
                  "iterations": 8074, "updates": 7605, "volume_final": 7.79e101,
                  "p_nominal": 0.1527, "p_robust": 0.9997, "p_robust_normal": 0.9905,
                  "p_closed_loop": 0.8531},
        "config": {"gamma_factor": 1.0, "mu": 52.832, "quick": True, "normal_std": 0.33,
                   "nominal_radius": 1e4},
        "seed": 0, "gamma_nominal": 1.0, "gamma_design": 1.0, "gamma_used": 1.0, "n": 6,
        "ellipsoid": {"log10_volume_initial": 1.0, "log10_volume_final": 0.5, "max_updates": 10,
                      "status": "feasible", "iterations": 5, "updates": 3, "kappa": 2},
        "probability": {k: {"p": 1.0, "low": 0.9, "high": 1.0, "n": 10}
                        for k in ("nominal", "robust", "robust_normal")},
        "simulation": {"controllers": {"nominal": summary}, "n_samples": 4,
                       "doublet": {"amplitude_deg": 10.0, "start": 1.0, "width": 5.0,
                                   "duration": 20.0}, "design_point": [180.0, 30.0]},
        "stages": {"nominal": {"seconds": 1.0, "stored": True, "reused": True,
                               "status": "optimal", "warnings": []},
                   "vertex_baseline": {"seconds": 2.0, "stored": True, "reused": False,
                                       "status": "min γ: optimal_inaccurate",
                                       "warnings": [{"category": "UserWarning",
                                                     "message": "inaccurate", "count": 2}]}},
        "timings": {"nominal": 1.0, "vertex_baseline": 2.0, "total": 3.0},
    }
    return report


def test_markdown_lists_stages_warnings_and_says_not_settled():
    text = render_markdown(_minimal_report())
    assert "| settling [s], step at 1 s (+0° → +10°) | not settled (0/4 settled) |" in text
    assert "nominal γ* (radius 10⁴)" in text
    assert "| vertex_baseline | 2.00 | yes | no | min γ: optimal_inaccurate | 2 |" in text
    assert "- vertex_baseline: UserWarning × 2: inaccurate" in text
    assert "Reused from an earlier run (their seconds are that run's): nominal." in text
    assert "nan" not in text.lower()


RB_SECTION = "## Extra: constant vs parameter-dependent (rate-bounded) Lyapunov functions"


def _rate_bounded(nominal_status: str) -> dict:
    failed = nominal_status != "optimal"
    return {
        "basis": ["1", "(V − 180)/20", "(α − 35)/10"], "rate_bounds": [[-4.0, 4.0], [-8.0, 8.0]],
        "rate_margin": 2.0, "rates_seen": {"V_dot_max": 2.0, "alpha_dot_max": 4.0,
                                           "n_completed": 3, "n_samples": 4},
        "rates_source": "simulation stage, robust controller",
        "nominal": {"gamma": None if failed else 0.9, "status": nominal_status,
                    "success": not failed, "verified": not failed, "message": "m"},
        "success": False, "failed": "nominal" if failed else "ellipsoid",
        **({} if failed else {
            "gamma_design": 0.9123, "n": 18,
            "ellipsoid": {"status": "infeasible", "iterations": 7, "updates": 4,
                          "elapsed": 0.5},
            "p13_15": {"p": 0.5, "low": 0.4, "high": 0.6, "n": 10}}),
    }


def test_rate_bounded_section_only_with_the_stage_and_from_its_numbers():
    report = _minimal_report()
    assert RB_SECTION not in render_markdown(report)
    report["nominal"] = {"status": "optimal"}
    report["rate_bounded"] = _rate_bounded("solver_error")
    text = render_markdown(report)
    assert RB_SECTION in text
    assert "|V̇| ≤ 4 ft/s², |α̇| ≤ 8 deg/s: 2 × the largest |V̇| = 2 ft/s²" in text
    assert "ended **solver_error** (m); nothing further was computed." in text
    report["rate_bounded"] = _rate_bounded("optimal")
    text = render_markdown(report)
    assert "| design γ (same ratio to each design's γ*) | 1.0000 | 0.9123 |" in text
    assert "| ellipsoid iterations / updates | 5 / 3 | 7 / 4 |" in text
    assert "changes the nominal γ* by -10.0 % (1.0000 → 0.9000)" in text
    assert "stopped after its ellipsoid step" in text
    assert "nan" not in text.lower()
    # the γ level and the start are said, with how far the answer is from constant
    report["rate_bounded"] |= {
        "design_choice": DesignChoice("constant", "constant_nominal").as_dict(),
        "rho_dependence": {"R_relative_max": 0.002, "S_relative_max": 0.0005},
        "gamma_design": 1.0}
    report["rate_bounded"]["ellipsoid"]["moved"] = 12.5
    text = render_markdown(report)
    assert "| design γ (both the constant design's: like for like) | 1.0000 | 1.0000 |" in text
    assert "Algorithm 1 starts from the constant nominal pair lifted into the basis" in text
    assert "‖x − x₀‖ = 12.5 away" in text
    assert "at most 0.2 % of ‖R_1‖ and 0.05 % of ‖S_1‖" in text
    assert "close to constant, a rate-bounded design only in that" in text
    pr = {"p": 0.9, "low": 0.8, "high": 0.95, "n": 100, "confidence": 0.95}
    text = _rb_continuum_words({
        "n": 100, "seconds": 31.0, "probability": {"frozen": pr, "all": pr | {"p": 0.2}},
        "worst": {"rho": [180.0, 27.5], "rate": [-12.0, 11.0]},
        "weak_points": {"n": 49, "violating": {"all": 8, "closed_loop_lmi": 8,
                                               "synthesis_lmis": 3, "frozen": 0}}})
    assert ("P(holds) the frozen loop stable with ‖T‖∞ ≤ γ 90.0 % [80.0, 95.0]; all three "
            "20.0 % [80.0, 95.0] (95 % Clopper–Pearson)") in text
    assert "8 of 49 cell centres and edge midpoints violate a check (8 (20), 3" in text
