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
from f16.study.lmi import StudyProblem, nominal_plant, study_plant
from robustlmi import status as st

POINTS = DESIGN_POINTS[4:6]
"""Two grid points (180 ft/s at 30° and 40°): the study's pipeline at a small size."""

TINY = dict(points=POINTS, p_values=(1,),
            methods=("vertex", "matrix_cube", "ellipsoid", "scenario", "gradient"),
            eps_levels=(0.9,), n_mc=400, max_steps=2, max_iter=20_000, scenario_small_n=3,
            n_sim=3, sim_duration=6.0)
"""A study of one p with the exact designs, the scenario program, one randomized design and
the subgradient method's not-run row."""

ROW_KEYS = {"p", "coefficients", "method", "status", "gamma", "probability", "seconds",
            "eps", "coverage", "n_blocks"}
VOLATILE = {"seconds", "compile_seconds", "message", "predicted"}
"""Row entries that depend on the machine (times, memory, time predictions from times)."""


def _stable(rows):
    return [{k: v for k, v in r.items() if k not in VOLATILE} for r in rows]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    cfg = StudyConfig.make(coefficients=("Cmq", "Cm"), **TINY)
    return cfg, out, study(cfg, out=out, progress=False, verbose=False)


def test_fixed_gamma_problem_equals_a_direct_compile():
    """The γ-variable problem's compiled data with γ fixed equals compiling (13)-(15) at that
    γ (non-affine Iyy included); the norm block is ‖(x, γ)‖ ≤ r exactly."""
    model = lpv_model(POINTS, uncertain=("Cmq", "Iyy"))
    gp = study_plant(model, ("Cmq", "Iyy"))
    t = rl.lpv.state_scaling(nominal_plant(gp))
    sp = StudyProblem.build(gp, t, 1e4, 1e-6)
    lmis = rl.lpv.hinf_lmis(gp, 31.5, uncertain=True, scaling=t)
    direct = rl.RobustLMI(lmis.blocks, {lmis.delta: rl.Uniform(-np.ones(2), np.ones(2)),
                                        **lmis.derived}).compile()
    got = sp.at(31.5)
    assert got.uncertainty.n_phi == direct.uncertainty.n_phi > 3
    for a, b in zip(got.coeffs[:-1], direct.coeffs, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max())
    rho = np.sqrt(1e4**2 - 31.5**2)
    rng = np.random.default_rng(0)
    for norm in (0.99 * rho, 1.01 * rho):
        x = rng.standard_normal(got.n)
        x *= norm / np.linalg.norm(x)
        ball = got.block_max_eigenvalues(x, np.zeros((1, 2)))[0, -1]
        assert ball == pytest.approx(norm - rho, abs=1e-9 * rho)  # λ̄ = ‖x‖ − ρ


def test_report_rows_keys_and_strict_json(tiny):
    _, out, report = tiny
    text = (out / "report.json").read_text()

    def refuse(name):
        raise AssertionError(f"{name} in report.json")

    loaded = json.loads(text, parse_constant=refuse)
    assert loaded["rows"] == report["rows"]
    methods = [(r["method"], r["eps"]) for r in report["rows"]]
    assert methods == [("nominal", None), ("vertex", None), ("matrix_cube", None),
                       ("ellipsoid", 0.9), ("scenario", 0.9), ("gradient", 0.9)]
    assert loaded["feasible_set"] == {"radius": 1e4, "coordinates": "balanced", "margin": 1e-6}
    assert loaded["gamma_nominal_no_radius"] <= loaded["gamma_nominal"] * (1 + 1e-4)
    for row in report["rows"]:
        assert ROW_KEYS <= set(row)
        assert row["p"] == 1 and row["coefficients"] == ["Cmq"]
        assert row["status"] in st.ALL
    assert "p*" in (out / "report.md").read_text() or "no randomized" in (
        out / "report.md").read_text()
    for fig in report["figures"].values():
        assert (out / fig).stat().st_size > 0


def test_every_design_has_its_p20_and_the_nominal_one_holds_at_delta_zero(tiny):
    """P(20) per design (the paper's second check); at Δ = 0 the nominal design's (20) is
    the nominal LMIs' closed loop, so it holds there (to rounding: the minimum-γ design is on
    the boundary), checked by eigenvalues."""
    cfg, _, report = tiny
    for row in report["rows"]:
        if row["gamma"] is None:
            assert row["p20"] is None and row["controller_pole_max"] is None
            continue
        pr = row["p20"]
        assert pr["n"] == cfg.n_mc and 0 <= pr["low"] <= pr["p"] <= pr["high"] <= 1
        assert row["p20"]["p"] * cfg.n_mc == pytest.approx(round(pr["p"] * cfg.n_mc))
        assert row["controller_pole_max"] > 0
    model = lpv_model(POINTS, uncertain=("Cmq",))
    gp = study_plant(model, ("Cmq",))
    assert "p20_1" in report["stages"]
    nominal = next(r for r in report["rows"] if r["method"] == "nominal")
    sp = StudyProblem.build(nominal_plant(gp), rl.lpv.state_scaling(nominal_plant(gp)),
                            cfg.radius, 1e-6, uncertain=False)
    res = sp.problem.solve_nominal(sp.lmis.gamma, radius=cfg.radius, margin=1e-6)
    x, gamma = sp.split(res.x)
    pair = sp.pair(x)
    ctrl = rl.lpv.synthesize_controller(gp, pair["R"], pair["S"], gamma)
    at_zero = rl.lpv.check_closed_loop_lmi(gp, ctrl, pair["R"], pair["S"], gamma=gamma)
    assert np.max(at_zero.max_eigenvalues) < 1e-8  # on the boundary of (13)-(15): ≈ −1e-11
    assert gamma == pytest.approx(nominal["gamma"], rel=1e-3)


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


def test_every_design_lies_in_the_one_feasible_set(tiny):
    _, _, report = tiny
    r = report["feasible_set"]["radius"]
    for row in report["rows"]:
        if row.get("radius_norm") is not None:
            assert row["radius_norm"] <= r * (1 + 1e-6), row["method"]


def test_matrix_cube_matches_the_vertex_design(tiny):
    _, _, report = tiny
    rows = {r["method"]: r for r in report["rows"]}
    cube, vertex = rows["matrix_cube"], rows["vertex"]
    assert cube["success"] and cube["coverage"] == st.EXACT
    assert cube["probability"]["p"] == 1.0
    assert abs(cube["gamma"] / vertex["gamma"] - 1) < 5e-3


def test_scenario_row_at_campi_garattis_n_with_support_and_risk(tiny):
    cfg, _, report = tiny
    row = next(r for r in report["rows"] if r["method"] == "scenario")
    n = rl.scenario_sample_size(1 - 0.9, cfg.delta, report["n"] + 1)
    assert row["success"] and row["n_samples"] == n and row["strategy"] == "generation"
    assert 1 <= row["support"] < n
    assert row["risk_bound"] == rl.scenario_risk_bound(row["support"], n, cfg.delta)
    vertex = next(r for r in report["rows"] if r["method"] == "vertex")
    assert row["gamma"] <= vertex["gamma"] * (1 + 1e-4)  # fewer constraints: no higher γ


def test_gradient_row_states_its_convergence_bound(tiny):
    cfg, _, report = tiny
    row = next(r for r in report["rows"] if r["method"] == "gradient")
    bound = (row["start_radius"] / row["inner_radius"]) ** 2
    assert row["iteration_bound"] == pytest.approx(bound)
    if row["status"] == st.NOT_RUN:
        assert bound > 2.0**62 and f"{cfg.max_iter:,}" in row["message"]


def test_resume_reuses_every_stage_and_gives_identical_rows(tiny):
    cfg, out, report = tiny
    again = study(cfg, out=out, resume=True, progress=False, verbose=False)
    assert set(again["reused_stages"]) == {"nominal", "p1", "p20_1", "doublet"}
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
