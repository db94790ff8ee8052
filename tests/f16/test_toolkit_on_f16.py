"""The toolkit's checks that need the F-16 (moved here so that ``tests/robustlmi`` never
imports ``f16``): DESIGN.md's trap (nominal_hinf at its defaults passes its own test at Δ = 0)
and the ellipsoid's deep cuts on the reproduction's problem."""

import numpy as np
import pytest

import robustlmi as rl
from f16.aircraft.lpv_model import lpv_model
from f16.control.interconnection import weighted_lpv_plant
from f16.control.settings import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS
from f16.paper.config import ReproduceConfig


@pytest.mark.slow
def test_f16_nominal_pair_at_defaults_satisfies_its_robust_lmis_at_zero_delta():
    gp = weighted_lpv_plant()
    res = rl.lpv.nominal_hinf(gp)  # radius 1e4, margin 1e-9 requested: raised if needed
    assert res.verified, res.message
    rob = rl.lpv.robust_hinf_problem(gp, res.gamma, rl.Uniform(-1, 1))
    lam = rob.problem.compile().block_max_eigenvalues(rob.x0(res), np.zeros((1, 1)))
    assert np.all(lam < 0)


@pytest.mark.slow
def test_f16_deep_cuts_stop_sooner_and_their_answer_is_feasible():
    """The F-16 at the reproduction's design γ (as f16-robust reproduce builds it)."""
    cfg = ReproduceConfig()
    gp = weighted_lpv_plant(lpv_model())
    nominal = rl.lpv.nominal_hinf(gp, radius=cfg.nominal_radius, margin=NOMINAL_MARGIN,
                                  solver_options=NOMINAL_SOLVER_OPTIONS)
    rob = rl.lpv.robust_hinf_problem(gp, cfg.gamma_factor * nominal.gamma, rl.Uniform(-1, 1))
    aff = rob.problem.compile()
    x0 = rob.x0((nominal.R, nominal.S))
    runs = {cut: rl.ellipsoid(aff, x0, cfg.radius, eps=cfg.eps, delta=cfg.delta, mu=cfg.mu,
                              rng=0, cut=cut) for cut in ("central", "deep")}
    assert runs["deep"].iterations < 0.85 * runs["central"].iterations
    for res in runs.values():
        assert res.status == "feasible"
        assert rl.probability_of_feasibility(aff, res.x, 10_000, rng=1).p >= cfg.eps
