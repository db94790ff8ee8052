"""f16.parametric_model: the weighted plant at any (V, α), equal to the grid at its points."""

import pickle

import numpy as np
import pytest

import f16
import robustlmi as rl


@pytest.fixture(scope="module")
def model():
    return f16.parametric_model()


def test_equals_the_gridded_plant_at_the_design_points(model):
    grid = f16.weighted_lpv_plant()
    for j in (0, 4, 9):
        at = model.at(grid.points[j])
        ref = grid.plants[j]
        for name in ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22"):
            assert np.array_equal(getattr(at.nominal, name), getattr(ref.nominal, name)), name
        assert np.array_equal(at.deltas[0]["A"], ref.deltas[0]["A"])


def test_between_points_it_is_the_trimmed_plant_there(model):
    rho = np.array([185.0, 32.5])  # inside the band, not a grid point
    at = model.at(rho)
    ref = f16.weighted_lpv_plant(f16.lpv_model([rho])).plants[0]
    assert np.array_equal(at.nominal.A, ref.nominal.A)
    assert model.at(rho) is at  # cached
    assert at.nominal.n_x == 10 and at.n_delta == 1


def test_domain_is_the_sheared_band(model):
    assert model.names == ("V_ft_s", "alpha_deg")
    assert np.array_equal(model.bounds, [[160.0, 200.0], [25.0, 45.0]])
    assert model.contains(np.array(f16.DESIGN_POINTS)).all()
    assert not model.contains([[160.0, 25.0], [200.0, 45.0]]).any()  # box corners outside
    samples = model.sample(200, rng=0)
    assert model.contains(samples).all()


def test_pickles_without_its_cache(model):
    model.at([180.0, 30.0])
    back = pickle.loads(pickle.dumps(model))
    assert back.fn._cache == {}
    assert np.array_equal(back.at([180.0, 30.0]).nominal.A, model.at([180.0, 30.0]).nominal.A)


def test_bad_arguments_are_named():
    with pytest.raises(rl.InputError, match="points must be"):
        f16.parametric_model(points=[[180.0, 30.0]])
    with pytest.raises(rl.InputError, match="weights must be"):
        f16.parametric_model(weights="heavy")
    with pytest.raises(rl.InputError, match="outside the scheduling set"):
        f16.parametric_model().grid([[160.0, 25.0]])


@pytest.mark.slow
def test_f16_design_is_checked_between_its_points():
    """The nominal design from the parametric model: a controller in closed form at any
    (V, α) of the band, checked there against an independently trimmed closed loop."""
    plant = f16.parametric_model(uncertain=())
    res = rl.lpv.hinfsyn(plant, grid=np.array(f16.DESIGN_POINTS))
    assert res.success and res.method == "formulas", res.message
    assert res.controller.formula is not None
    chk = rl.lpv.verify_continuum(res, plant, 6, rng=0)
    for q in (0, 3):
        rho = chk.samples["rho"][q]
        K = res.controller.statespace(rho)
        ref = f16.weighted_lpv_plant(f16.lpv_model([rho])).plants[0].nominal
        cl = rl.lpv.closed_loop_matrices(ref, K.A, K.B, K.C, K.D)
        norm = rl.lpv.hinf_norm(cl.A, cl.B, cl.C, cl.D)
        assert chk.values["frozen"][q] == pytest.approx(norm / res.gamma - 1.001, abs=1e-9)
    assert chk.points["rho"].shape[0] > 0 and plant.contains(chk.points["rho"]).all()
