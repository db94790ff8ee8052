"""The weighted model-following plant: structure, ranks, and its transfer functions."""

import control
import matplotlib
import numpy as np
import pytest

import f16
import robustlmi as rl
from f16.control.interconnection import Weights, generalized_plant, ideal_model, weighted_lpv_plant
from f16.paper.plots import frequency_response_samples, plot_frequency_responses
from robustlmi.errors import InputError
from robustlmi.lpv import GriddedPlant, UncertainPlant


@pytest.fixture(scope="module")
def model():
    return f16.lpv_model()


@pytest.fixture(scope="module")
def gridded(model):
    return weighted_lpv_plant(model)


def test_structure_and_ranks(gridded):
    assert isinstance(gridded, GriddedPlant)
    assert gridded.n_points == 10 and gridded.n_delta == 1
    assert gridded.names == ("V_ft_s", "alpha_deg")
    for plant in gridded.plants:
        assert isinstance(plant, UncertainPlant)
        p = plant.nominal
        assert (p.n_x, p.n_d, p.n_u, p.n_e, p.n_y) == (10, 4, 2, 4, 4)
        assert np.all(p.D11 == 0) and np.all(p.D22 == 0)
        assert np.linalg.matrix_rank(p.D12) == 2
        assert np.linalg.matrix_rank(p.D21) == 4
        assert plant.uncertain_matrices == frozenset({"A"})
        nonzero = np.argwhere(plant.deltas[0]["A"] != 0)
        assert nonzero.tolist() == [[2, 2]]
    # the paper's LMI variable size n(n+1) = 110
    n = gridded.plants[0].nominal.n_x
    assert n * (n + 1) == 110


def test_transfer_functions_match_block_diagram(model):
    """Hand-built matrices equal the interconnection of the separate blocks."""
    w = Weights()
    j = 4
    lin = model.linearizations[j]
    plant = generalized_plant(lin, w).at([0.3])
    sys = plant.to_statespace()
    s = control.tf("s")
    act = w.actuator_bandwidth / (s + w.actuator_bandwidth)
    t_id = w.model_frequency**2 / (s**2 + 2 * w.model_damping * w.model_frequency * s
                                   + w.model_frequency**2)
    W_e = w.tracking_gain * (s + w.tracking_zero) / (s + w.tracking_pole)
    W_V = w.airspeed_gain * w.airspeed_bandwidth / (s + w.airspeed_bandwidth)
    G = lin.statespace(0.3)
    for omega in (0.05, 0.7, 5.0):
        jw = 1j * omega
        H = sys(jw)
        Gj = G(jw)  # outputs (V, q, gamma) x inputs (throttle, elevator)
        # e1 from the command (u = 0): -W_e T_id w_cmd
        assert H[0, 0] == pytest.approx(-W_e(jw) * t_id(jw) * w.command_scale, rel=1e-8)
        # e1 from the elevator command: W_e G_gamma,de act
        assert H[0, 5] == pytest.approx(W_e(jw) * Gj[2, 1] * act(jw), rel=1e-8)
        # e2 from the throttle: W_V G_V,th
        assert H[1, 4] == pytest.approx(W_V(jw) * Gj[0, 0], rel=1e-8)
        # measured q from the elevator command, and the noise/command feedthroughs
        assert H[5, 5] == pytest.approx(Gj[1, 1] * act(jw), rel=1e-8)
        assert H[7, 0] == pytest.approx(w.command_scale)
        assert H[4, 1] == pytest.approx(w.noise_V)


def test_ideal_model():
    w = Weights(model_frequency=1.3, model_damping=0.7)
    sys = ideal_model(w)
    assert control.dcgain(sys)[0] == pytest.approx(1.0)
    poles = np.sort_complex(sys.poles())
    assert np.abs(poles[0]) == pytest.approx(1.3)
    assert -poles[0].real / np.abs(poles[0]) == pytest.approx(0.7)


def test_weights_validation():
    with pytest.raises(InputError, match=r"Weights\.elevator_weight must be a positive"):
        Weights(elevator_weight=0.0)
    with pytest.raises(InputError, match="lin must be"):
        generalized_plant("not a model")


def test_nominal_hinf_finite(gridded):
    res = rl.lpv.nominal_hinf(gridded, radius=1e4)
    assert res.gamma is not None and np.isfinite(res.gamma) and res.gamma > 0
    # the LMI level bounds every point's optimal H-infinity level from above
    best = control.hinfsyn(gridded.plants[4].nominal.to_statespace(), 4, 2)[2]
    assert res.gamma >= best * (1 - 1e-3)


def test_figure1():
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = frequency_response_samples(20, rng=3, omega=np.logspace(-2, 1, 50))
    assert data.response.shape == (20, 3, 50) and data.seed == 3
    assert np.all(np.abs(data.cmq) <= 1.0)
    again = frequency_response_samples(20, rng=3, omega=np.logspace(-2, 1, 50))
    np.testing.assert_array_equal(data.cmq, again.cmq)
    # nominal curve = C (jwI - A)^-1 B of the linear model, elevator column
    lin = f16.linearize(f16.trim(180.0, np.radians(30.0), xcg=0.30))
    w0 = data.omega[10]
    H = lin.C @ np.linalg.solve(1j * w0 * np.eye(5) - lin.A, lin.B)
    np.testing.assert_allclose(data.nominal[:, 10], H[:, 1], rtol=1e-10)
    # the uncertainty moves the short-period peak of q/elevator
    peak = np.max(np.abs(data.response[:, 1, :]), axis=1)
    assert peak.max() / peak.min() > 1.2
    fig, axes = plt.subplots(2, 3)
    out = plot_frequency_responses(axes, data=data)
    assert out is fig
    assert len(axes[0, 0].lines) == 21
    plt.close(fig)
    with pytest.raises(InputError, match="axes must be"):
        plot_frequency_responses(np.array([1, 2]), data=data)


def test_default_weights_rationale():
    """The reasons the module docstring gives for the default weights hold."""
    w = Weights()
    # the ideal model settles (5 %) within each 5-s half of the paper's doublet
    t = np.linspace(0.0, 5.0, 501)
    y = control.step_response(ideal_model(w)[0, 0], t).outputs
    assert np.all(np.abs(np.asarray(y)[t >= 4.8] - 1.0) < 0.05)
    # the gamma-sensor noise alone, through W_e's low-frequency gain, stays below unit cost
    assert w.tracking_gain * w.tracking_zero / w.tracking_pole * w.noise_gamma < 1.0
    # the tracking weight is a lag-lead that rises towards low frequency
    assert w.tracking_pole < w.model_frequency < w.tracking_zero
