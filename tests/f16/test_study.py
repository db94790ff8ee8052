"""``f16-robust study``: report keys, strict JSON, Clopper-Pearson, resume, executors, CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import robustlmi as rl
from f16 import lpv_model
from f16.aircraft.lpv_model import DESIGN_POINTS
from f16.cli import main
from f16.study import StudyConfig, study
from f16.study.lmi import GammaFamily, study_plant
from robustlmi import status as st

POINTS = DESIGN_POINTS[4:6]
"""Two grid points (180 ft/s at 30° and 40°): the study's pipeline at a small size."""

TINY = dict(points=POINTS, p_values=(1,), methods=("vertex", "ellipsoid", "scenario"),
            eps_levels=(0.9,), n_mc=400, max_steps=2, max_iter=20_000, scenario_small_n=3,
            n_sim=3, sim_duration=6.0)
"""A study of one p with the exact design, one randomized design and a not-run row."""

ROW_KEYS = {"p", "coefficients", "method", "status", "gamma", "probability", "seconds",
            "eps", "coverage", "peak_rss_mb", "n_blocks"}
VOLATILE = {"seconds", "peak_rss_mb", "compile_seconds", "message", "predicted"}
"""Row entries that depend on the machine (times, memory, time predictions from times)."""


def _stable(rows):
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    cfg = StudyConfig.make(coefficients=("Cmq", "Cm"), **TINY)
    return cfg, out, study(cfg, out=out, progress=False, verbose=False)


def test_gamma_family_equals_a_direct_compile():
    """The compiled data at any γ from the reference and the γ-slope equals compiling at γ
    (non-affine Iyy included)."""
    model = lpv_model(POINTS, uncertain=("Cmq", "Iyy"))
    gp = study_plant(model, ("Cmq", "Iyy"))
    fam = GammaFamily.build(gp, 20.0)
    direct = rl.lpv.robust_hinf_problem(gp, 31.5, rl.Uniform(-1.0, 1.0)).problem.compile()
    got = fam.at(31.5)
    assert fam.reference.uncertainty.n_phi == direct.uncertainty.n_phi > 2
    for a, b in zip(got.coeffs, direct.coeffs, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max())


def test_report_rows_keys_and_strict_json(tiny):
    _, out, report = tiny
    text = (out / "report.json").read_text()

    def refuse(name):
        raise AssertionError(f"{name} in report.json")

    loaded = json.loads(text, parse_constant=refuse)
    assert loaded["rows"] == report["rows"]
    methods = [(r["method"], r["eps"]) for r in report["rows"]]
    assert methods == [("nominal", None), ("vertex", None), ("ellipsoid", 0.9), ("scenario", 0.9)]
    for row in report["rows"]:
        assert ROW_KEYS <= set(row)
        assert row["p"] == 1 and row["coefficients"] == ["Cmq"]
        assert row["status"] in st.ALL
    assert "p*" in (out / "report.md").read_text() or "no randomized" in (
        out / "report.md").read_text()
    for fig in report["figures"].values():
        assert (out / fig).stat().st_size > 0


def test_probabilities_are_clopper_pearson_on_one_sample(tiny):
    cfg, _, report = tiny
    done = [r for r in report["rows"] if r["probability"] is not None]
    assert len(done) >= 2
    for r in done:
        pr = r["probability"]
        assert pr["n"] == cfg.n_mc
        k = round(pr["p"] * pr["n"])
        assert math.isclose(k / pr["n"], pr["p"])
        assert (pr["low"], pr["high"]) == pytest.approx(rl.clopper_pearson(k, pr["n"]))


def test_exact_vertex_design_holds_on_every_sample(tiny):
    """One affine coefficient: the vertex SDP certifies the box, so every Monte Carlo Δ passes;
    the nominal design (Δ = 0 only) fails on them."""
    _, _, report = tiny
    rows = {r["method"]: r for r in report["rows"]}
    vertex = rows["vertex"]
    assert vertex["success"] and vertex["coverage"] == st.EXACT
    assert vertex["probability"]["p"] == 1.0
    assert vertex["gamma"] >= report["gamma_nominal"]
    assert vertex["radius_norm"] <= 1e4 * (1 + 1e-6)
    assert rows["nominal"]["probability"]["p"] < 0.5


def test_not_run_row_carries_the_predicted_size(tiny):
    cfg, _, report = tiny
    row = next(r for r in report["rows"] if r["method"] == "scenario")
    n = rl.scenario_sample_size(1 - 0.9, cfg.delta, report["n"] + 1)
    assert row["status"] == st.NOT_RUN and not row["success"]
    assert row["predicted"]["blocks"] == 2 * len(POINTS) * n + 1 == row["n_blocks"]
    assert row["predicted"]["memory_bytes"] > 0 and row["predicted"]["seconds"] > 0
    assert f"{n:,}" in row["message"]


def test_resume_reuses_every_stage_and_gives_identical_rows(tiny):
    cfg, out, report = tiny
    again = study(cfg, out=out, resume=True, progress=False, verbose=False)
    assert set(again["reused_stages"]) == {"nominal", "p1", "doublet"}
    assert again["rows"] == report["rows"]


def test_doublet_campaign_flies_the_worst_case_and_the_randomized_design(tiny):
    _, out, report = tiny
    d = report["doublet"]
    assert d["status"] == "done" and d["p"] == 1 and d["n_samples"] == 3
    methods = {v["method"] for v in d["designs"].values()}
    assert methods == {"nominal", "vertex", "ellipsoid"}
    for label, summary in d["controllers"].items():
        assert summary["n_samples"] == 3, label
    assert (out / d["figure"]).stat().st_size > 0


def test_two_processes_give_the_serial_rows(tiny, tmp_path):
    cfg, _, report = tiny
    parallel = study(cfg, out=tmp_path, progress=False, verbose=False, workers=2)
    assert "2" in parallel["executor"]
    assert _stable(parallel["rows"]) == _stable(report["rows"])


@pytest.mark.slow
def test_a_dask_local_cluster_gives_the_serial_rows(tiny, tmp_path):
    import distributed

    cfg, _, report = tiny
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        dasked = study(cfg, out=tmp_path, progress=False, verbose=False,
                       scheduler=cluster.scheduler_address)
    assert dasked["executor"] == f"Dask scheduler {cluster.scheduler_address}"
    assert _stable(dasked["rows"]) == _stable(report["rows"])


def test_bad_coefficients_fail_fast_with_one_line(tmp_path, capsys):
    code = main(["study", "--coefficients", "Cmq,Bogus", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Bogus" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_quick_study_through_the_cli(tmp_path, capsys):
    assert main(["study", "--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert {r["p"] for r in report["rows"]} == {1, 2}
    assert any(r["method"] == "vertex" and r["success"] for r in report["rows"])
    assert "report written" in capsys.readouterr().out
