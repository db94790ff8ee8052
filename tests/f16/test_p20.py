"""The P(20) investigation (f16/paper/p20.py) on the reproduction's F-16 problem, checked by its
mathematics: the closed-form Δ intervals of (20) against independent eigenvalues and against the
Monte Carlo sample, the invariance under the factorisation M Nᵀ = I − RS, the bit-for-bit τ = 0
rerun, strict JSON, and the documented findings."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

import f16
import robustlmi as rl
from f16 import ReproduceConfig, lpv_model, weighted_lpv_plant
from f16.control.settings import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS
from f16.driver.store import StageStore
from f16.paper import p20
from f16.paper.p20 import (
    ClosedLoopLMISettings,
    closed_loop_lmi_interval,
    closed_loop_lmi_investigation,
    render_markdown,
)

MARGIN, OPTIONS = NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS  # the reproduction's nominal SDP


@pytest.fixture(scope="module")
def design():
    """As f16-robust reproduce builds it: nominal optimum, Algorithm 1, vertex SDP."""
    cfg = ReproduceConfig()
    gp = weighted_lpv_plant(lpv_model())
    nominal = rl.lpv.nominal_hinf(gp, radius=cfg.nominal_radius, margin=MARGIN,
                                  solver_options=OPTIONS)
    gamma = cfg.gamma_factor * nominal.gamma
    rob = rl.lpv.robust_hinf_problem(gp, gamma, rl.Uniform(-1.0, 1.0))
    x0 = rob.x0((nominal.R, nominal.S))
    ell = rl.ellipsoid(rob.problem, x0, cfg.radius, eps=cfg.eps, delta=cfg.delta, mu=cfg.mu,
                       rng=cfg.rng(f"ellipsoid:{gamma:.12g}"), max_iter=cfg.max_iter)
    assert ell.success, ell.message
    vertex = rob.problem.solve_vertices(margin=MARGIN, radius=cfg.nominal_radius)
    assert vertex.success, vertex.message
    return SimpleNamespace(cfg=cfg, gp=gp, rob=rob, gamma=gamma, x0=x0, ell=ell, xv=vertex.x)


@pytest.fixture(scope="module")
def result(design):
    d = design
    settings = ClosedLoopLMISettings(n_samples=600, n_lambda=50, segment=(0.0, 0.5, 1.0),
                                     margins=(0.0,), lmi_gamma_factors=(),
                                     controller_gamma_factors=(1.5,))
    return closed_loop_lmi_investigation(
        d.gp, gamma=d.gamma, x_nominal=d.x0, x_ellipsoid=d.ell.x, x_vertex=d.xv, config=d.cfg,
        ellipsoid_summary=d.ell.summary(), settings=settings, problem=d.rob)


def test_interval_endpoints_are_where_the_eigenvalue_of_20_changes_sign(design):
    gp, rob, gamma = design.gp, design.rob, design.gamma
    for x in (design.ell.x, 0.5 * (design.ell.x + design.xv)):
        R, S = rob.unpack(x)
        ctrl = rl.lpv.synthesize_controller(gp, R, S, gamma)
        iv = closed_loop_lmi_interval(gp, ctrl, R, S, gamma)
        for j in range(gp.n_points):
            lo, hi = iv["low"][j], iv["high"][j]
            assert -1.0 <= lo < 0.0 < hi <= 1.0
            width = hi - lo
            inside = [lo + 1e-3 * width, 0.0, hi - 1e-3 * width]
            lam = rl.lpv.check_lmi20(gp, ctrl, R, S, gamma, np.array(inside)).max_eigenvalues
            assert np.all(lam[:, j] < 0), (j, lam[:, j])
            outside = [d for d in (lo - 1e-3 * width, hi + 1e-3 * width) if -1.0 <= d <= 1.0]
            if outside:
                lam = rl.lpv.check_lmi20(gp, ctrl, R, S, gamma, np.array(outside))
                assert np.all(lam.max_eigenvalues[:, j] > 0), (j, lam.max_eigenvalues[:, j])
        # P over Δ ~ U(-1, 1): the intersection's length over 2
        assert iv["p"] == pytest.approx(max(0.0, min(iv["high"]) - max(iv["low"])) / 2)


def test_monte_carlo_equals_the_closed_form_on_the_same_sample(design, result):
    aff = design.rob.problem.compile()
    deltas = aff.uncertainty.sample(600, design.cfg.rng("p20"))[:, 0]
    rows = [*result["answers"].values(), *result["segment"], *result["controller_gamma"],
            *result["factorisation"].values()]
    for row in rows:
        lo, hi = np.max(row["interval_low"]), np.min(row["interval_high"])
        inside = (deltas > lo) & (deltas < hi)
        near = (np.abs(deltas - lo) < 1e-6) | (np.abs(deltas - hi) < 1e-6)
        assert not np.any(near)
        assert row["p20"] == pytest.approx(inside.mean(), abs=1e-12)
        assert row["p20_low"] <= row["p20"] <= row["p20_high"]


def test_factorisation_of_i_minus_rs_does_not_change_p20(result):
    rows = list(result["factorisation"].values())
    assert len(rows) == 3
    assert len({r["p20"] for r in rows}) == 1
    for r in rows:
        # the realisations differ by rounding (σ_min(I − RS) ≈ 2e-3): 2e-9 measured
        assert r["p20_exact"] == pytest.approx(rows[0]["p20_exact"], abs=1e-8)
    assert rows[0]["p20"] == result["answers"]["ellipsoid"]["p20"]


def test_zero_margin_rerun_reproduces_the_answer(design, result):
    ell = design.ell
    given, rerun = result["margins"]
    assert given["source"] == "the given answer" and given["iterations"] == ell.iterations
    assert rerun["tau"] == 0.0 and rerun["same_as_given"]
    assert rerun["iterations"] == ell.iterations and rerun["p20"] == given["p20"]


def test_inside_measures_are_the_eigenvalues_of_13_15(design, result):
    rob = design.rob
    aff = rob.problem.compile()
    for name, x in (("ellipsoid", design.ell.x), ("vertex", design.xv)):
        a = result["answers"][name]
        vert = aff.block_max_eigenvalues(x, np.array([[-1.0], [1.0]]))
        np.testing.assert_allclose(a["block_worst_vertex"], vert.max(axis=0))
        assert a["margin_vertices"] == pytest.approx(-vert.max())
        R, S = rob.unpack(x)
        np.testing.assert_allclose(a["coupling"],
                                   np.sort(np.linalg.eigvals(R @ S).real)[:4] - 1.0)


def test_result_is_strict_json_a_stage_file_and_the_report_shows_its_numbers(result, tmp_path):
    assert json.loads(json.dumps(result, allow_nan=False)) == result
    store = StageStore(tmp_path, {"stage": "p20"}, resume=True)
    store.save("p20", result)
    assert store.load("p20") == result
    text = render_markdown(result)
    ell = result["answers"]["ellipsoid"]
    assert f"| ellipsoid | {100 * ell['p13_15']:.2f} % |" in text
    assert f"{100 * ell['p20']:.2f} % [" in text
    assert text.count("\n| 0.5 |") == 1  # one segment row per t


def test_documented_findings_still_hold(result):
    """docs/p20.md: interior points score far higher P(20) than Algorithm 1's answer."""
    ans, centre = result["answers"], result["start"][0]["centre"]
    assert ans["ellipsoid"]["p13_15"] >= 0.99
    assert ans["vertex"]["p20"] > ans["ellipsoid"]["p20"] + 0.5
    assert centre["p20"] > ans["ellipsoid"]["p20"] + 0.5
    gains = ans["ellipsoid"]["gains"]["lyapunov"], ans["vertex"]["gains"]["lyapunov"]
    assert np.max(gains[0]) > 5 * np.max(gains[1])


def test_the_equation_number_names_are_aliases_of_the_descriptive_ones():
    assert p20.P20Settings is p20.ClosedLoopLMISettings
    assert p20.lmi20_interval is p20.closed_loop_lmi_interval
    assert p20.p20_investigation is p20.closed_loop_lmi_investigation
    assert f16.NonAffineTerm is f16.ModelNonAffineTerm
