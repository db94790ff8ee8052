"""The main job end to end (`f16-robust reproduce --quick`), checked by its mathematics."""

import contextlib
import io
import json
import math
import re

import pytest

import robustlmi as rl
from f16.cli import main
from f16.paper.config import ReproduceConfig
from f16.paper.pipeline import reproduce

STORED = ("nominal", "ellipsoid", "ellipsoid_normal", "vertex_baseline", "probability",
          "closed_loop", "p20", "simulation")
STAGES = ("model", *STORED, "figures")


def _reject(token):
    raise ValueError(f"report.json holds {token}, which is not JSON")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["reproduce", "--quick", "--out", str(out), "--no-progress"]) == 0
    text = (out / "report.json").read_text()
    return out, json.loads(text, parse_constant=_reject), err.getvalue()


def test_report_structure(quick_run):
    out, report, _ = quick_run
    for key in ("gamma_nominal", "gamma_design", "ellipsoid", "probability", "simulation",
                "timings", "seed", "stages"):
        assert key in report
    for key in ("status", "iterations", "updates", "max_updates", "log10_volume_initial",
                "log10_volume_final"):
        assert key in report["ellipsoid"]
    for case in ("nominal", "robust", "robust_normal", "closed_loop"):
        assert set(report["probability"][case]) >= {"p", "low", "high", "n"}
    assert set(report["simulation"]["controllers"]) >= {"nominal", "robust"}
    assert list(report["stages"]) == list(STAGES)
    assert "total" in report["timings"]
    text = (out / "report.md").read_text()
    # this run's numbers are in the report, as computed
    assert f"| {report['gamma_nominal']:.4f} |" in text
    assert f"| {report['ellipsoid']['iterations']:,} |" in text
    for fig in report["figures"].values():
        assert (out / fig).stat().st_size > 10_000


def test_feasible_set_and_gamma_without_the_radius(quick_run):
    out, report, _ = quick_run
    fs = report["feasible_set"]
    assert fs["radius"] == report["config"]["nominal_radius"] and fs["coordinates"] == "plant"
    assert fs["margin"] == report["conditioning"]["nominal_margin"]
    free, nom = report["gamma_nominal_no_radius"], report["nominal"]
    # dropping the bound enlarges the feasible set: γ* can only fall, and here the bound binds
    assert free < report["gamma_nominal"] and nom["norm_no_radius"] > fs["radius"]
    assert nom["norm"] == pytest.approx(fs["radius"], rel=1e-6)
    assert f"{free:.4f}" in (out / "report.md").read_text()


def test_report_is_strict_json_and_has_no_nan(quick_run):
    out, report, _ = quick_run
    json.dumps(report, allow_nan=False)  # raises on NaN or infinity anywhere
    text = (out / "report.md").read_text()
    assert not re.search(r"\b(nan|inf|infinity)\b", text, flags=re.IGNORECASE)
    # the settling row says "not settled" in words instead of a number that does not exist
    for summary in report["simulation"]["controllers"].values():
        for step in summary["steps"]:
            assert (step["median"] is None) == (step["n_settled"] == 0)


def test_default_conditioning_is_clean(quick_run):
    """Every stage solves cleanly, with one measured exception: the vertex baseline's min-γ
    SDP (radius 1e4 in plant coordinates, active there) sits at Clarabel's accuracy edge, so
    whether Clarabel calls it optimal or optimal_inaccurate depends on the data's last bit
    (the canonicalisation compile, equal to the evaluation compile to 2.2e-16 relative, gives
    optimal_inaccurate at the same γ to 2e-6). It must then say so in one warning, and its
    pair must pass the self-check."""
    _, report, err = quick_run
    vertex = report["vertex_baseline"]
    for name, stage in report["stages"].items():
        if name == "vertex_baseline" and vertex["gamma_min_status"] == "optimal_inaccurate":
            assert [w["category"] for w in stage["warnings"]] == ["InaccurateSolutionWarning"]
        else:
            assert stage["warnings"] == [], name
    assert "Warning" not in err
    assert report["nominal"]["status"] == "optimal"
    assert vertex["gamma_min_status"] in ("optimal", "optimal_inaccurate")
    assert vertex["gamma_min_verified"] is True


def test_stage_lines_without_bars(quick_run):
    err = quick_run[2]
    for name in STAGES:
        assert f"stage {name} ...\n" in err
        assert re.search(rf"^stage {name}: done in \d+\.\d s( \([^)]*\))?$", err,
                         flags=re.MULTILINE), name
    assert "%|" not in err and "it/s" not in err  # no tqdm bar was drawn


def test_figure2_shows_every_controller_of_the_table(quick_run):
    _, report, _ = quick_run
    panels = report["figure_panels"]["figure2_doublet"]
    names = list(report["simulation"]["controllers"])
    assert len(panels) == len(names) >= 4
    for name, title in zip(names, panels, strict=True):
        assert name in title
    assert {"nominal", "robust", "vertex"} <= set(names) == set(report["controllers"]) | {
        report["simulation"]["frozen_controller"]}


def test_robust_solution_beats_nominal_and_reaches_eps(quick_run):
    _, report, _ = quick_run
    cfg, prob = report["config"], report["probability"]
    assert report["ellipsoid"]["status"] == "feasible"
    assert prob["robust"]["p"] >= cfg["eps"]
    assert prob["robust"]["p"] > prob["nominal"]["p"]
    assert report["gamma_design"] == pytest.approx(cfg["gamma_factor"] * report["gamma_nominal"])


def test_ellipsoid_counts_follow_eqs_5_and_10(quick_run):
    _, report, _ = quick_run
    cfg, ell, n = report["config"], report["ellipsoid"], report["n"]
    assert n == 110
    log_vol0 = rl.log_unit_ball_volume(n) + n * math.log(cfg["radius"])
    assert ell["log10_volume_initial"] == pytest.approx(log_vol0 / math.log(10))
    assert ell["max_updates"] == rl.max_updates(n, log_vol0, cfg["mu"]) == 58_785
    closed = ell["log10_volume_initial"] + ell["updates"] * rl.log_volume_ratio(n) / math.log(10)
    assert ell["log10_volume_final"] == pytest.approx(closed)
    assert ell["kappa"] == rl.kappa(ell["updates"], cfg["eps"], cfg["delta"])
    assert ell["iterations"] >= ell["updates"] + ell["kappa"]


def test_resume_reuses_every_stage_quietly(quick_run, capsys):
    out, report, _ = quick_run
    capsys.readouterr()
    again = reproduce(ReproduceConfig.make(quick=True), out=out, resume=True, progress=False,
                      verbose=False)
    assert capsys.readouterr().err == ""  # --quiet: no stage line and no bar
    assert again["ellipsoid"] == report["ellipsoid"]
    assert again["probability"] == report["probability"]
    assert again["simulation"] == report["simulation"]
    assert again["reused_stages"] == list(STORED)
    assert all(again["stages"][s]["reused"] for s in STORED)
    assert not any(again["stages"][s]["reused"] for s in ("model", "figures"))
    assert all(again["timings"][s] == report["timings"][s] for s in STORED)
    text = (out / "report.md").read_text()
    assert "Reused from an earlier run (their seconds are that run's): " + ", ".join(STORED) in text


_RUN_DEPENDENT = ("timings", "paths", "executor", "stages", "elapsed", "seconds", "seconds_by_part",
                  "solve_time", "compile_time", "gamma_min_seconds")


def _numbers(obj, path=""):
    """Every value of a report except what depends on the run (times, paths, executor)."""
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if k in _RUN_DEPENDENT or k.endswith(("_seconds", "_time")):
                continue
            out.update(_numbers(v, f"{path}/{k}"))
        return out
    if isinstance(obj, list):
        out = {}
        for i, v in enumerate(obj):
            out.update(_numbers(v, f"{path}[{i}]"))
        return out
    if isinstance(obj, str) and re.search(r"\d+\.\d+ s\b", obj):
        return {}  # a message that quotes a time
    return {path: obj}


def _run(out, *flags):
    with contextlib.redirect_stderr(io.StringIO()):
        assert main(["reproduce", "--quick", "--out", str(out), "--quiet", *flags]) == 0
    return json.loads((out / "report.json").read_text(), parse_constant=_reject)


def test_two_local_workers_give_the_serial_numbers(quick_run, tmp_path):
    _, serial, _ = quick_run
    parallel = _run(tmp_path, "--workers", "2")
    assert parallel["executor"] == "2 local processes"
    assert serial["executor"].startswith("serial")
    assert _numbers(parallel) == _numbers(serial)


@pytest.mark.slow
def test_a_dask_cluster_gives_the_serial_numbers(quick_run, tmp_path):
    import distributed

    _, serial, _ = quick_run
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        dasked = _run(tmp_path, "--scheduler", cluster.scheduler_address)
    assert dasked["executor"] == f"Dask scheduler {cluster.scheduler_address}"
    assert _numbers(dasked) == _numbers(serial)
