"""DESIGN.md's trap, on the F-16: nominal_hinf at its defaults passes its own test at Δ = 0."""

import numpy as np
import pytest

import robustlmi as rl


@pytest.mark.slow
def test_f16_nominal_pair_at_defaults_satisfies_its_robust_lmis_at_zero_delta():
    from f16.control.interconnection import weighted_lpv_plant

    gp = weighted_lpv_plant()
    res = rl.lpv.nominal_hinf(gp)  # radius 1e4, margin 1e-9 requested: raised if needed
    assert res.verified, res.message
    rob = rl.lpv.robust_hinf_problem(gp, res.gamma, rl.Uniform(-1, 1))
    lam = rob.problem.compile().block_max_eigenvalues(rob.x0(res), np.zeros((1, 1)))
    assert np.all(lam < 0)
