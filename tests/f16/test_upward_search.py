"""When Algorithm 1 finds no solution at the design γ, the job bisects upward (every step kept)."""

import numpy as np
import pytest

import robustlmi as rl
from f16.driver import Context
from f16.driver.store import StageStore
from f16.paper.config import ReproduceConfig
from f16.paper.report import render_markdown
from f16.paper.stages import RobustProblems, ellipsoid_stage
from robustlmi.lpv import GeneralizedPlant, GriddedPlant, UncertainPlant


@pytest.fixture
def small_robust_problem():
    """A 2-state plant whose robust LMIs are infeasible at the nominal γ* (Δ moves A(1,1))."""
    plant = GeneralizedPlant(
        A=[[-1.0, 1.0], [0.0, -2.0]], B1=[[1, 0], [0, 0]], B2=[[0], [1]], C1=[[1, 0], [0, 0]],
        C2=[[1, 0]], D11=np.zeros((2, 2)), D12=[[0], [1]], D21=[[0, 1]], D22=[[0]],
    )
    gp = GriddedPlant([[0.0]], [UncertainPlant(plant, ({"A": [[0.9, 0], [0, 0]]},))])
    nominal = rl.lpv.nominal_hinf(gp, radius=None, margin=1e-6)
    problems = RobustProblems(gp)
    return problems, problems.at(nominal.gamma).x0(nominal), nominal.gamma


def test_no_solution_at_design_gamma_triggers_an_upward_bisection(tmp_path, small_robust_problem):
    problems, x0, gamma_star = small_robust_problem
    cfg = ReproduceConfig(radius=1.0, mu=1e-4)
    ctx = Context(cfg, StageStore(tmp_path, {}, resume=False), tmp_path, progress=False)
    out = ellipsoid_stage(ctx, problems, x0, gamma_star)
    steps, result = out.bisection, out.run
    assert result.status == "feasible" and out.gamma > gamma_star
    assert steps and all(s["status"] in ("feasible", "no_solution") for s in steps)
    # the bracket: the returned γ succeeded, every tried γ below it failed
    assert all(not s["success"] for s in steps if s["value"] < out.gamma)
    assert any(s["value"] == out.gamma and s["success"] for s in steps)
    # the stored result is the run at the returned γ: a problem built from scratch at that γ
    # with the stage's stream gives the same centre
    fresh = rl.lpv.robust_hinf_problem(problems.plants, out.gamma, rl.Uniform(-1, 1))
    rerun = rl.ellipsoid(fresh.problem, x0, 1.0, eps=cfg.eps, delta=cfg.delta, mu=1e-4,
                         rng=cfg.rng(f"ellipsoid:{out.gamma:.12g}"))
    np.testing.assert_array_equal(rerun.x, result.x)
    assert rerun.iterations == result.iterations
    # and the design γ itself really has no probabilistic solution (case 2 of the rule)
    at_design = rl.lpv.robust_hinf_problem(problems.plants, gamma_star, rl.Uniform(-1, 1))
    again = rl.ellipsoid(at_design.problem, x0, 1.0, eps=cfg.eps, delta=cfg.delta, mu=1e-4,
                         rng=cfg.rng(f"ellipsoid:{gamma_star:.12g}"))
    assert again.status == "no_solution"


def test_problems_are_built_per_gamma_and_never_changed(small_robust_problem):
    problems, x0, gamma_star = small_robust_problem
    low, high = problems.at(gamma_star), problems.at(2 * gamma_star)
    assert low is problems.at(gamma_star) and low is not high
    assert low.gamma.value == gamma_star and high.gamma.value == 2 * gamma_star
    # the compiled data at each γ equal a problem built from scratch at that γ
    for gamma in (gamma_star, 2 * gamma_star):
        fresh = rl.lpv.robust_hinf_problem(problems.plants, gamma, rl.Uniform(-1, 1))
        deltas = np.linspace(-1, 1, 5).reshape(-1, 1)
        for a, b in zip(problems.affine(gamma).evaluate(x0, deltas),
                        fresh.problem.compile().evaluate(x0, deltas), strict=True):
            np.testing.assert_array_equal(a, b)
    # a distribution replaces the uniform one, on the same data
    normal = rl.TruncatedNormal(0.0, 0.3, -1.0, 1.0)
    samples = problems.affine(gamma_star, normal).uncertainty.sample(4000, np.random.default_rng(1))
    assert np.std(samples) < 0.35 and problems.affine(gamma_star).n == low.n


def test_report_lists_the_bisection_steps():
    steps = [{"value": 2.0, "success": True, "status": "feasible", "seconds": 0.1},
             {"value": 1.0, "success": False, "status": "no_solution", "seconds": 0.2}]
    text = "\n".join(_bisection_lines(steps))
    assert "no solution at the design γ" in text and "| 1 | no_solution |" in text


def _bisection_lines(steps):
    report = {
        "paper": {"gamma_nominal": 48.47, "gamma_design": 60.0, "n": 110,
                  "volume_initial": 5.2832e116, "mu": 52.832, "max_updates": 58785,
                  "iterations": 8074, "updates": 7605, "volume_final": 7.79e101,
                  "p_nominal": 0.1527, "p_robust": 0.9997, "p_robust_normal": 0.9905,
                  "p_closed_loop": 0.8531},
        "config": {"gamma_factor": 1.0, "mu": 52.832, "quick": True, "normal_std": 0.33},
        "seed": 0, "gamma_nominal": 1.0, "gamma_design": 1.0, "gamma_used": 2.0, "n": 6,
        "ellipsoid": {"log10_volume_initial": 1.0, "log10_volume_final": 0.5, "max_updates": 10,
                      "status": "feasible", "iterations": 5, "updates": 3, "kappa": 2},
        "probability": {k: {"p": 1.0, "low": 0.9, "high": 1.0, "n": 10}
                        for k in ("nominal", "robust", "robust_normal")},
        "bisection": steps, "timings": {"total": 1.0},
    }
    return render_markdown(report).splitlines()
