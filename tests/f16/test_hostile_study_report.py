"""The study's report and figures as a reader meets them (issue 24): every method explained,
no line hidden under another, integer p ticks, not-run markers that say which method, doublet
units stated."""

from __future__ import annotations

import pytest

from f16.aircraft.lpv_model import DESIGN_POINTS
from f16.study import StudyConfig, study
from f16.study.plots import plot_cost_vs_p, plot_gamma_vs_p
from f16.study.report import render_markdown
from robustlmi import status as st


def _row(p, method, gamma, seconds=1.0, eps=None, status="optimal", predicted=None):
    return {"p": p, "method": method, "gamma": gamma, "seconds": seconds, "eps": eps,
            "status": status, "predicted": predicted}


ROWS = [
    *[_row(p, "vertex", 18.0 + p) for p in (1, 2, 4)],
    *[_row(p, "matrix_cube", 18.0 + p) for p in (1, 2, 4)],      # the same γ as vertex
    *[_row(p, "ellipsoid", 17.5 + p, eps=0.9) for p in (1, 2, 4)],
    _row(6, "vertex", None, seconds=None, status=st.NOT_RUN, predicted={"seconds": 50.0}),
    _row(6, "grid", None, seconds=None, status=st.NOT_RUN, predicted={"seconds": 900.0}),
]


def test_equal_gammas_stay_visible_side_by_side():
    fig = plot_gamma_vs_p(ROWS)
    lines = {ln.get_label(): ln for ln in fig.axes[0].get_lines()}
    vertex, cube = lines["vertex"], lines["matrix_cube"]
    assert list(vertex.get_ydata()) == list(cube.get_ydata())  # the same γ ...
    assert all(a != b for a, b in zip(vertex.get_xdata(), cube.get_xdata(), strict=True))
    assert vertex.get_marker() != cube.get_marker()             # ... drawn apart
    assert vertex.get_linestyle() != cube.get_linestyle()
    offsets = [abs(x - round(x)) for ln in lines.values() for x in ln.get_xdata()]
    assert max(offsets) <= 0.15 + 1e-9  # each point stays next to its integer p


@pytest.mark.parametrize("plot", [plot_gamma_vs_p, plot_cost_vs_p])
def test_p_ticks_are_the_integers_studied(plot):
    ax = plot(ROWS).axes[0]
    assert list(ax.get_xticks()) == [1, 2, 4, 6]


def test_not_run_markers_name_their_method():
    labels = [ln.get_label() for ln in plot_cost_vs_p(ROWS).axes[0].get_lines()]
    assert "vertex: not run (predicted)" in labels and "grid: not run (predicted)" in labels
    assert "not run (predicted)" not in labels


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    cfg = StudyConfig.make(coefficients=("Cmq",), points=DESIGN_POINTS[4:6], p_values=(1,),
                           methods=("vertex", "scenario_small"), eps_levels=(0.9,), n_mc=200,
                           scenario_small_n=3, n_sim=2, sim_duration=4.0)
    return study(cfg, out=tmp_path_factory.mktemp("study"), progress=False, verbose=False)


def test_the_report_explains_scenario_small_and_every_method_it_ran(report):
    text = render_markdown(report)
    assert "- `scenario_small`: only 3 random Δ" in text
    assert "no probabilistic guarantee" in text
    assert "- `vertex`: every vertex of the Δ box" in text


def test_the_doublet_units_are_stated(report):
    flown = {"status": "done", "n_samples": 2, "p": 1, "figure": "figures/doublets.png",
             "controllers": {"vertex": {"median": {"rms_error": 0.5, "max_error": 1.2,
                                                   "overshoot": 3.0},
                                        "n_departed": 0, "n_samples": 2}},
             "designs": {"vertex": {"gamma": 18.1}}}
    text = render_markdown(report | {"doublet": flown})
    assert "| vertex | 18.1 | 0 of 2 | 0.5 | 1.2 | 3 |" in text
    assert "units of f16.metrics" not in text
    assert "in degrees" in text and "in percent of the step" in text
