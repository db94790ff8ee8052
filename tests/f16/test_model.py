"""Aerodynamics, engine, atmosphere and the batched dynamics against the published data."""

import json
from importlib import resources

import numpy as np
import pytest

import f16
from f16.aircraft import aero, engine
from f16.aircraft.atmosphere import air_data
from f16.aircraft.dynamics import CBAR, IYY, S
from robustlmi.errors import InputError

MORELLI = json.loads(
    resources.files("f16.aircraft").joinpath("data", "morelli_polynomials.json").read_text()
)["check_values_computed"]
TABLES = json.loads(
    resources.files("f16.aircraft")
    .joinpath("data", "stevens_lewis_longitudinal_aero_tables.json")
    .read_text()
)


@pytest.mark.parametrize("row", MORELLI["rows"])
def test_morelli_check_values(row):
    a = np.radians(row[0])
    s = aero.static_coefficients(a, 0.0, model="morelli")
    got = [s.Cx0, s.Cz0, s.Cm0, s.Cxq, s.Czq, s.Cmq]
    np.testing.assert_allclose(got, row[1:], atol=5e-6, rtol=1e-5)  # printed to ~6 digits


@pytest.mark.parametrize("row", MORELLI["with_elevator"]["rows"])
def test_morelli_check_values_with_elevator(row):
    s = aero.static_coefficients(np.radians(row[0]), row[1], model="morelli")
    np.testing.assert_allclose([s.Cx0, s.Cz0, s.Cm0], row[2:], atol=2e-6)


def test_tables_at_grid_nodes_and_extrapolation():
    alphas = np.array(TABLES["axes"]["alpha_deg"], dtype=float)
    s = aero.static_coefficients(np.radians(alphas), 12.0)
    np.testing.assert_allclose(s.Cm0, TABLES["CM"]["table"][3], atol=1e-12)
    np.testing.assert_allclose(s.Cx0, TABLES["CX"]["table"][3], atol=1e-12)
    np.testing.assert_allclose(s.Cz0, np.array(TABLES["CZ"]["table"]) - 0.19 * 12 / 25, atol=1e-12)
    np.testing.assert_allclose(s.Cmq, TABLES["damping"]["Cmq"], atol=1e-12)
    # linear extrapolation from the end cell beyond 45 deg
    cz = TABLES["CZ"]["table"]
    s2 = aero.static_coefficients(np.radians(47.5), 0.0)
    assert s2.Cz0 == pytest.approx(cz[-1] + 0.5 * (cz[-1] - cz[-2]))
    # and in elevator beyond 24 deg
    cm = np.array(TABLES["CM"]["table"])
    s3 = aero.static_coefficients(np.radians(30.0), 25.0)
    assert s3.Cm0 == pytest.approx(cm[4, 8] + (cm[4, 8] - cm[3, 8]) / 12.0)


def test_moment_transfer_uses_total_cz():
    a, de, qhat = np.radians(30.0), -5.0, 0.01
    s = aero.static_coefficients(a, de)
    cx, cz, cm = aero.coefficients(a, de, qhat, xcg=0.30)
    assert cz == pytest.approx(s.Cz0 + s.Czq * qhat)
    assert cm == pytest.approx(s.Cm0 + s.Cmq * qhat + cz * 0.05)
    assert cx == pytest.approx(s.Cx0 + s.Cxq * qhat)


def test_delta_scales_each_coefficient():
    a, de, qhat = np.radians(25.0), 3.0, 0.02
    s = aero.static_coefficients(a, de)
    base = aero.coefficients(a, de, qhat, xcg=0.35)
    _, _, cm = aero.coefficients(a, de, qhat, xcg=0.35, delta={"Cmq": 0.5})
    assert cm - base[2] == pytest.approx(0.5 * s.Cmq * qhat)
    d = np.zeros(6)
    d[1] = -0.2
    _, cz, _ = aero.coefficients(a, de, qhat, xcg=0.35, delta=d)
    assert cz - base[1] == pytest.approx(-0.2 * s.Cz0)


def test_atmosphere_and_engine():
    air = air_data(1116.72, 0.0)
    assert air.mach == pytest.approx(1.0, rel=1e-5)
    assert air.rho == pytest.approx(0.002377)
    assert air_data(100.0, 10000.0).rho < air.rho
    assert engine.tgear(0.77) == pytest.approx(50.0, abs=0.01)
    assert engine.tgear(1.0) == pytest.approx(100.0, abs=0.01)
    # table nodes: idle, military and max thrust at sea level, Mach 0
    assert engine.thrust(0.0, 0.0, 0.0) == pytest.approx(1060.0)
    assert engine.thrust(50.0, 0.0, 0.0) == pytest.approx(12680.0)
    assert engine.thrust(100.0, 10000.0, 0.2) == pytest.approx(15700.0)
    # first-order lag with 1/tau = 1 for small errors below 50 %
    assert engine.power_rate(20.0, 25.0) == pytest.approx(5.0)


def test_batched_derivative_matches_loop():
    rng = np.random.default_rng(1)
    n = 50
    x = np.column_stack([
        rng.uniform(150, 250, n), rng.uniform(0.2, 0.7, n), rng.uniform(-0.2, 0.2, n),
        rng.uniform(0.0, 0.8, n), rng.uniform(10, 60, n), rng.uniform(0, 20000, n),
    ])
    u = np.column_stack([rng.uniform(0, 1, n), rng.uniform(-20, 20, n)])
    d = rng.uniform(-1, 1, (n, 6))
    batch = f16.state_derivative(x, u, delta=d, xcg=0.30)
    assert batch.shape == (n, 6)
    for k in range(n):
        np.testing.assert_allclose(
            batch[k], f16.state_derivative(x[k], u[k], delta=d[k], xcg=0.30), rtol=1e-14
        )
    # one state, many Cmq samples (Monte Carlo use)
    many = f16.state_derivative(x[0], u[0], delta={"Cmq": np.linspace(-1, 1, 7)}, xcg=0.30)
    assert many.shape == (7, 6)


def test_pitch_acceleration_is_the_moment_equation():
    x = np.array([180.0, 0.5, 0.1, 0.4, 30.0, 5000.0])
    u = np.array([0.5, -5.0])
    xd = f16.state_derivative(x, u, xcg=0.30)
    air = air_data(x[0], x[5])
    _, _, cm = aero.coefficients(x[1], u[1], x[2] * CBAR / (2 * x[0]), xcg=0.30)
    assert xd[2] == pytest.approx(air.qbar * S * CBAR * cm / IYY)
    assert xd[3] == x[2]
    assert xd[5] == pytest.approx(x[0] * np.sin(x[3] - x[1]))


def test_bad_model_and_shapes():
    with pytest.raises(InputError, match="model must be one of"):
        f16.state_derivative(np.ones(6), np.ones(2), model="foo")
    with pytest.raises(InputError, match="x must have a last axis of length 6"):
        f16.state_derivative(np.ones(5), np.ones(2))
    with pytest.raises(InputError, match="delta must have a last axis"):
        f16.state_derivative(np.ones(6), np.ones(2), delta=np.ones(3))
