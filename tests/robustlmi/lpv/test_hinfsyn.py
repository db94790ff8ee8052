"""rl.lpv.hinfsyn for any plant, against references built independently of its LMIs.

References: python-control's hinfsyn (SLICOT SB10AD) where its controller is
self-consistent, a two-Riccati γ-iteration on ε-regularised plants (references.py),
and closed forms. Every returned controller is checked here again with an independent
closed-loop H∞ norm (our Hamiltonian-certified norm on a loop built by python-control's
``lft``, not by the library's own closed-loop code).
"""


import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st
from lpv_helpers import dual, gridded_family, independent_norms, quiet, random_plant, scalar_plant
from references import regularised, riccati_gamma, slicot_achieved

import robustlmi as rl
from robustlmi.lpv import GriddedPlant, example_plants, hinf_norm, hinfsyn

control = pytest.importorskip("control")


# Shrinking a failing synthesis example takes minutes; the failing input is reported as is.
NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)


def assert_verified(res, plants, rtol=1e-3):
    assert res.success, res.message
    assert res.gamma == pytest.approx(res.backoff * res.gamma_min, rel=1e-12)
    norms = independent_norms(plants, res.controller)
    assert np.all(np.isfinite(norms))  # every loop stable
    assert np.all(norms <= res.gamma * (1 + rtol))
    assert np.allclose(norms, res.closed_loop_norms, rtol=1e-6)
    assert res.controller_pole_max == pytest.approx(res.controller.pole_magnitude_max())


DIMS = [(3, 2, 1, 2, 1), (4, 3, 2, 3, 2), (2, 2, 1, 2, 1)]


@given(seed=st.integers(0, 10_000), dims=st.sampled_from(DIMS), unstable=st.booleans())
@settings(max_examples=5, deadline=None, derandomize=True, phases=NO_SHRINK,
          suppress_health_check=[HealthCheck.filter_too_much])
def test_regular_plants_agree_with_python_control(seed, dims, unstable):
    plant = random_plant(seed, *dims, unstable=unstable)
    claimed, achieved = slicot_achieved(plant)
    assume(np.isfinite(achieved))
    res = quiet(hinfsyn, plant)
    assert_verified(res, plant)
    assert res.gamma_min <= achieved * (1 + 1e-3)  # no controller beats the optimum
    if achieved <= claimed * (1 + 1e-4):  # SB10AD self-consistent: near-optimal
        assert res.gamma_min == pytest.approx(achieved, rel=1e-3)


@given(
    seed=st.integers(0, 10_000),
    singular=st.sampled_from(["", "12", "21", "1221"]),
    d11=st.sampled_from([0.0, 0.4]),
    d22=st.sampled_from([0.0, 0.5]),
    unstable=st.booleans(),
)
@settings(max_examples=12, deadline=None, derandomize=True, phases=NO_SHRINK)
def test_every_controller_is_verified_independently(seed, singular, d11, d22, unstable):
    plant = random_plant(seed, 3, 3, 2, 3, 2, unstable=unstable, d11=d11, d22=d22,
                         singular=singular)
    res = quiet(hinfsyn, plant, backoff=1.05)
    if res.status == rl.status.NOT_RUN:  # infimum 0: design for a level of our choosing
        assert res.gamma_min == 0.0 and res.infimum_attained is False
        res = quiet(hinfsyn, plant, gamma=0.05)
        assert res.success, res.message
        assert np.all(independent_norms(plant, res.controller) <= 0.05 * (1 + 1e-3))
        return
    assert_verified(res, plant)


@pytest.mark.parametrize("seed", [1, 2, 7])
def test_singular_plants_match_the_regularised_riccati_limit(seed):
    # D21 = 0 (noise-free measurements): γ(ε) of the ε-regularised plant, computed by a
    # two-Riccati γ-iteration (no LMI), decreases to the singular plant's infimum. For small ε
    # the Riccati test itself becomes unreliable in floating point, and where depends on the
    # machine: seed 2 at ε = 1e-4 gave 2.4036 > γ(1e-3) = 2.3583 on an AMD EPYC (impossible:
    # γ(ε) is non-increasing), while ε = 3e-4 gave 2.35719, consistent on every seed.
    plant = random_plant(seed, 3, 2, 1, 2, 2, unstable=True, singular="21")
    gammas = [riccati_gamma(regularised(plant, eps)) for eps in (1e-2, 1e-3, 3e-4)]
    assert gammas[0] >= gammas[1] * (1 - 1e-9) >= gammas[2] * (1 - 1e-9)
    res = quiet(hinfsyn, plant, backoff=1.05)
    assert_verified(res, plant)
    # gamma_min is a certified level within the solver's tolerance of the LMI optimum, and
    # γ(3e-4) is within O(ε) above the infimum: both are upper bounds of it.
    assert res.gamma_min == pytest.approx(gammas[-1], rel=1e-3)
    assert res.gamma_min <= gammas[-1] * (1 + 1e-4)
    # python-control's controller for the regularised plant achieves an upper bound too.
    _, achieved = slicot_achieved(plant, 1e-4)
    assert res.gamma_min <= achieved * (1 + 1e-4)


def test_closed_form_attained_singular():
    # y = x (D21 = 0), e = (c x, ρ u), a < 0: γ* = b1 c ρ / √(a²ρ² + b2²c²), attained by a
    # static gain; and the dual plant (D12 = 0) has the same γ*.
    a, b1, b2, c, rho = -2.0, 1.5, 0.8, 1.0, 0.3
    expected = b1 * c * rho / np.sqrt(a**2 * rho**2 + b2**2 * c**2)
    for plant in (scalar_plant(a, b1, b2, c, rho), dual(scalar_plant(a, b1, b2, c, rho))):
        res = quiet(hinfsyn, plant, backoff=1.05)
        assert_verified(res, plant)
        assert res.infimum_attained
        assert res.gamma_min == pytest.approx(expected, rel=1e-6)


def test_closed_form_positive_infimum_not_attained():
    # Unstable a > 0: γ(k) = b1 √(c² + ρ²k²)/(b2 k - a) decreases to b1 ρ / b2 as k → ∞:
    # a positive infimum that no finite gain attains. hinfsyn approaches it and builds a
    # controller for backoff · gamma_min.
    a, b1, b2, c, rho = 1.0, 1.0, 1.0, 1.0, 0.5
    plant = scalar_plant(a, b1, b2, c, rho)
    res = quiet(hinfsyn, plant, backoff=1.05)
    assert_verified(res, plant)
    assert res.gamma_min == pytest.approx(b1 * rho / b2, rel=1e-4)
    assert res.gamma_min >= b1 * rho / b2 * (1 - 1e-9)


def test_closed_form_d11_infimum_not_attained():
    # e = x + δ d, x' = -x + d + u, y = x: the loop gives δ + 1/(s + 1 + k), whose norm
    # δ + 1/(1 + k) tends to δ (D11 ≠ 0, D12 = 0, D21 = 0).
    delta = 0.3
    plant = rl.lpv.GeneralizedPlant(
        A=[[-1.0]], B1=[[1.0]], B2=[[1.0]], C1=[[1.0]], C2=[[1.0]], D11=[[delta]], D12=[[0.0]],
        D21=[[0.0]], D22=[[0.0]],
    )
    res = quiet(hinfsyn, plant, backoff=1.05)
    assert_verified(res, plant)
    assert res.gamma_min == pytest.approx(delta, rel=1e-4)


def test_closed_form_infimum_zero():
    # e = x, y = x, u unpenalised, D21 = 0: high gain makes ‖T‖ = b1/(k - a) arbitrarily
    # small. The infimum 0 is not attained: hinfsyn says so and builds nothing unless a
    # level is given; with gamma= it builds a verified controller for that level.
    plant = rl.lpv.GeneralizedPlant(
        A=[[0.5]], B1=[[1.0]], B2=[[1.0]], C1=[[1.0]], C2=[[1.0]], D11=[[0.0]], D12=[[0.0]],
        D21=[[0.0]], D22=[[0.0]],
    )
    res = quiet(hinfsyn, plant)
    assert res.status == rl.status.NOT_RUN and not res.success
    assert res.gamma_min == 0.0 and res.infimum_attained is False
    assert res.controller is None and "gamma=" in res.message
    for level in (0.1, 0.01):
        res = quiet(hinfsyn, plant, gamma=level)
        assert res.success, res.message
        assert np.all(independent_norms(plant, res.controller) <= level * (1 + 1e-3))
    bad = quiet(hinfsyn, random_plant(3, 3, 2, 1, 2, 1), gamma=1e-6)
    assert bad.status == rl.status.INFEASIBLE and bad.controller is None


def test_gridded_plant_every_point_verified():
    gp = gridded_family()
    res = quiet(hinfsyn, gp)
    assert_verified(res, gp)
    assert res.closed_loop_norms.shape == (3,)
    single = quiet(hinfsyn, gp.plants[1].nominal)
    assert res.gamma_min >= single.gamma_min * (1 - 1e-6)


def test_badly_scaled_textbook_lpv_plant_solves():
    # Wu et al. (1996) LPV example with LPVTools' weights: poles from 0.2 to 1000 rad/s, a
    # noise filter output entry of -9,900. At one frozen ρ the plant is regular, so a
    # two-Riccati γ-iteration gives an independent reference.
    plant = example_plants.rotation_plant(0.3)
    poles = np.abs(np.linalg.eigvals(plant.A))
    assert poles.min() <= 0.2 + 1e-12 and poles.max() >= 1000 and np.abs(plant.C2).max() == 9900
    ref = riccati_gamma(plant)
    res = quiet(hinfsyn, plant, backoff=1.05)
    assert_verified(res, plant)
    assert res.gamma_min == pytest.approx(ref, rel=1e-3)
    # The same LMIs with only the states balanced stop well short of the optimum.
    plain = quiet(rl.lpv.nominal_hinf, plant, radius=None)
    assert plain.gamma is None or plain.gamma > ref * (1 + 1e-3)
    # Gridded over ρ ∈ [-π/8, π/8]: every frozen loop verified.
    rhos = np.linspace(-np.pi / 8, np.pi / 8, 3)
    gp = GriddedPlant(rhos, [example_plants.rotation_plant(r) for r in rhos], names=("rho",))
    grid = quiet(hinfsyn, gp, backoff=1.05)
    assert_verified(grid, gp)


def test_statespace_user_script():
    # A python-control user's path: StateSpace plant -> hinfsyn(nmeas, ncon) -> controller
    # as StateSpace -> interconnect by names -> simulate.
    G = control.ss([[-1.0, 2.0], [0.0, -3.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    P = control.ss(
        G.A,
        np.hstack([np.array([[1.0], [0.0]]), np.zeros((2, 1)), G.B]),
        np.vstack([G.C, np.zeros((1, 2)), G.C]),
        [[0, 0, 0], [0, 0, 0.1], [0, 0.05, 0]],
        inputs=["w", "n", "u"], outputs=["z", "zu", "y"], name="P",
    )
    res = quiet(hinfsyn, P, nmeas=1, ncon=1)
    assert res.success, res.message
    K = res.controller.statespace()
    assert list(K.input_labels) == ["y"] and list(K.output_labels) == ["u"]
    loop = control.interconnect([P, K], inplist=["w", "n"], outlist=["z", "zu"])
    assert hinf_norm(loop) <= res.gamma * (1 + 1e-3)
    t = np.linspace(0, 10, 201)
    resp = control.input_output_response(loop, t, np.vstack([np.ones_like(t), 0 * t]))
    assert np.all(np.isfinite(resp.outputs))
    cl = rl.lpv.closed_loop(P, K, nmeas=1, ncon=1)
    assert hinf_norm(cl) == pytest.approx(hinf_norm(loop), rel=1e-8)


def test_scheduled_controller_in_input_output_response():
    # The gridded family is A(ρ) = A0 + ρ A1: as a python-control nonlinear system with ρ as
    # an input, in a loop with the scheduled controller. At frozen ρ on a grid point the
    # loop's response equals the LTI closed loop's; with ρ(t) moving it runs through the
    # interpolated controller.
    gp = gridded_family()
    res = quiet(hinfsyn, gp)
    K = res.controller.iosystem(name="K")
    assert list(K.input_labels) == ["y[0]", "rho"] and list(K.output_labels) == ["u[0]"]
    p0, p1 = gp.plants[0].nominal, gp.plants[2].nominal
    A1 = p1.A - p0.A

    def plant_update(t, x, u, params):
        d, uc, rho = u[:2], u[2:3], u[3]
        return (p0.A + rho * A1) @ x + p0.B1 @ d + p0.B2 @ uc

    def plant_output(t, x, u, params):
        d, uc = u[:2], u[2:3]
        return np.concatenate([p0.C1 @ x + p0.D11 @ d + p0.D12 @ uc, p0.C2 @ x + p0.D21 @ d])

    P = control.nlsys(plant_update, plant_output, inputs=["d[0]", "d[1]", "u[0]", "rho"],
                      outputs=["e[0]", "e[1]", "y[0]"], states=3, name="P")
    loop = control.interconnect([P, K], inplist=["d[0]", "d[1]", "rho"],
                                outlist=["e[0]", "e[1]"])
    t = np.linspace(0, 4, 201)
    d = np.vstack([np.sin(3 * t), np.cos(t)])
    frozen = control.input_output_response(loop, t, np.vstack([d, 0.5 * np.ones_like(t)]),
                                           solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-12})
    lti = control.forced_response(rl.lpv.closed_loop(gp.plants[1].nominal, res.controller, 0.5),
                                  t, d)
    assert np.allclose(frozen.outputs, lti.outputs, atol=1e-6)
    moving = control.input_output_response(loop, t, np.vstack([d, 0.5 + 0.5 * np.sin(t)]))
    assert np.all(np.isfinite(moving.outputs))


def test_refusals_name_the_argument():
    plant = random_plant(1, 3, 2, 1, 2, 1)
    with pytest.raises(rl.InputError, match="rate_bounds must be one"):
        hinfsyn(plant, rate_bounds=[(-1, 1, 2)])
    with pytest.raises(rl.InputError, match="backoff must be >= 1"):
        hinfsyn(plant, backoff=0.9)
    with pytest.raises(rl.InputError, match="give nmeas= and ncon="):
        hinfsyn(plant.to_statespace())
    with pytest.raises(rl.InputError, match="method must be one of"):
        hinfsyn(plant, method="riccati")


def test_unstabilizable_plant_reports_why():
    res = quiet(hinfsyn, example_plants.compleib("REA4"))
    assert not res.success and res.controller is None
    assert "not stabilizable from u" in res.message
