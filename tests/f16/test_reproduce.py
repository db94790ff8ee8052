"""The main job end to end (`f16-robust reproduce --quick`), checked by its mathematics."""

import json
import math

import pytest

import robustlmi as rl
from f16.cli import main
from f16.reproduce import ReproduceConfig, reproduce


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    assert main(["reproduce", "--quick", "--out", str(out), "--no-progress"]) == 0
    return out, json.loads((out / "report.json").read_text())


def test_report_structure(quick_run):
    out, report = quick_run
    for key in ("gamma_nominal", "gamma_design", "ellipsoid", "probability", "simulation",
                "timings", "seed"):
        assert key in report
    for key in ("status", "iterations", "updates", "max_updates", "log10_volume_initial",
                "log10_volume_final"):
        assert key in report["ellipsoid"]
    for case in ("nominal", "robust", "robust_normal", "closed_loop"):
        assert set(report["probability"][case]) >= {"p", "low", "high", "n"}
    assert set(report["simulation"]) >= {"nominal", "robust"}
    assert "total" in report["timings"]
    text = (out / "report.md").read_text()
    assert "48.47" in text and "58,785" in text
    for fig in report["figures"].values():
        assert (out / fig).stat().st_size > 10_000


def test_robust_solution_beats_nominal_and_reaches_eps(quick_run):
    _, report = quick_run
    cfg, prob = report["config"], report["probability"]
    assert report["ellipsoid"]["status"] == "feasible"
    assert prob["robust"]["p"] >= cfg["eps"]
    assert prob["robust"]["p"] > prob["nominal"]["p"]
    assert report["gamma_design"] == pytest.approx(cfg["gamma_factor"] * report["gamma_nominal"])


def test_ellipsoid_counts_follow_eqs_5_and_10(quick_run):
    _, report = quick_run
    cfg, ell, n = report["config"], report["ellipsoid"], report["n"]
    assert n == 110
    log_vol0 = rl.log_unit_ball_volume(n) + n * math.log(cfg["radius"])
    assert ell["log10_volume_initial"] == pytest.approx(log_vol0 / math.log(10))
    assert ell["max_updates"] == rl.max_updates(n, log_vol0, cfg["mu"]) == 58_785
    closed = ell["log10_volume_initial"] + ell["updates"] * rl.log_volume_ratio(n) / math.log(10)
    assert ell["log10_volume_final"] == pytest.approx(closed)
    assert ell["kappa"] == rl.kappa(ell["updates"], cfg["eps"], cfg["delta"])
    assert ell["iterations"] >= ell["updates"] + ell["kappa"]


def test_resume_reuses_every_stage(quick_run, tmp_path):
    out, report = quick_run
    again = reproduce(ReproduceConfig.make(quick=True), out=out, resume=True, progress=False)
    assert again["ellipsoid"] == report["ellipsoid"]
    assert again["probability"] == report["probability"]
    stages = ("nominal", "ellipsoid", "ellipsoid_normal", "probability", "closed_loop",
              "simulation")
    assert set(again["reused_stages"]) >= set(stages)
    assert all(again["timings"][s] == report["timings"][s] for s in stages)
