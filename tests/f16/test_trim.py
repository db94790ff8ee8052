"""Trim against the published Stevens & Lewis tables, and the trim's input checks."""

import json
from importlib import resources

import numpy as np
import pytest

import f16
from f16.aircraft.trim import TrimError
from robustlmi.errors import InputError

DATA = json.loads(
    resources.files("f16.aircraft").joinpath("data", "trim_validation_data.json").read_text()
)


def _ulp(printed: float) -> float:
    """One unit in the last printed digit of a published number."""
    text = repr(printed)
    if "e" in text:
        mantissa, exp = text.split("e")
        decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
        return 10.0 ** (int(exp) - decimals)
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 10.0**-decimals


TABLE_3_6_2 = [
    *DATA["table_3_6_2_level_flight_h0_xcg035_low_speed_rows"]["rows"],
    *DATA["table_3_6_2_level_flight_h0_xcg035_high_speed_rows"]["rows"],
]


def test_table_3_6_2_is_complete():
    """All 16 published rows, 130 to 800 ft/s, are checked."""
    speeds = [row[0] for row in TABLE_3_6_2]
    assert len(speeds) == 16 and sorted(speeds) == speeds
    assert speeds[0] == 130 and speeds[-1] == 800


@pytest.mark.parametrize("row", TABLE_3_6_2, ids=[f"{row[0]}fts" for row in TABLE_3_6_2])
def test_table_3_6_2_level_flight(row):
    V, thtl, alpha_deg, de = row
    op = f16.trim(V, h=0.0, xcg=0.35)
    assert op.residual <= 1e-8
    # published values are rounded: agreement to one unit in the last printed digit
    assert abs(op.throttle - thtl) <= _ulp(thtl)
    assert abs(np.degrees(op.alpha) - alpha_deg) <= _ulp(alpha_deg)
    assert abs(op.elevator - de) <= _ulp(de)
    assert op.theta == pytest.approx(op.alpha)
    assert op.q == 0.0
    # only the 130 ft/s row lies beyond the tables' 45 deg edge
    assert op.extrapolated == (alpha_deg > f16.aircraft.aero.ALPHA_RANGE_DEG[1])


def test_130fts_trims_on_the_extrapolated_tables():
    """The book's 130 ft/s trim (alpha 45.6 deg) uses the end cells' slopes beyond 45 deg."""
    op = f16.trim(130.0, h=0.0, xcg=0.35)
    assert op.extrapolated and op.alpha_deg > 45.0
    # the same equilibrium from the other trim definition (alpha given, altitude solved)
    again = f16.trim(130.0, op.alpha, xcg=0.35)
    assert again.h == pytest.approx(0.0, abs=1e-3)
    assert again.elevator == pytest.approx(op.elevator, abs=1e-6)
    # with the look-ups clamped at 45 deg instead, the equations do not balance at that point
    s = f16.aircraft.aero.static_coefficients(op.alpha, op.elevator)
    s45 = f16.aircraft.aero.static_coefficients(np.radians(45.0), op.elevator)
    assert abs(s.Cm0 - s45.Cm0) > 1e-3 and abs(s.Cz0 - s45.Cz0) > 1e-3


@pytest.mark.parametrize(
    ("key", "xcg"), [("nominal_xcg_0.35", 0.35), ("xcg_0.30", 0.30), ("xcg_0.38", 0.38)]
)
def test_table_3_6_3_502fts(key, xcg):
    ref = DATA["table_3_6_3_V502_h0"][key]
    op = f16.trim(502.0, h=0.0, xcg=xcg)
    assert op.residual <= 1e-8
    for got, want in [
        (op.alpha, ref["alpha_rad"]),
        (op.theta, ref["theta_rad"]),
        (op.throttle, ref["thtl"]),
        (op.elevator, ref["de_deg"]),
    ]:
        assert abs(got - want) <= _ulp(want), (got, want)


@pytest.mark.parametrize(("V", "h"), [(180.0, 0.0), (250.0, 0.0), (502.0, 0.0), (200.0, 5000.0)])
def test_morelli_close_to_tables(V, h):
    a = f16.trim(V, h=h, model="tables")
    b = f16.trim(V, h=h, model="morelli")
    assert b.residual <= 1e-8
    assert b.model == "morelli"
    # the polynomials fit the tables to a few hundredths in the coefficients
    assert abs(np.degrees(a.alpha - b.alpha)) < 1.0
    assert abs(a.throttle - b.throttle) < 0.04
    assert abs(a.elevator - b.elevator) < 2.0


def test_solve_altitude_matches_solve_alpha():
    """Both trim definitions describe the same equilibrium."""
    op = f16.trim(180.0, np.radians(30.0), xcg=0.30)
    assert op.residual <= 1e-8
    again = f16.trim(180.0, h=op.h, xcg=0.30)
    assert again.alpha == pytest.approx(op.alpha, abs=1e-7)
    assert again.throttle == pytest.approx(op.throttle, abs=1e-7)
    assert again.elevator == pytest.approx(op.elevator, abs=1e-6)


def test_trim_is_an_equilibrium_of_the_dynamics():
    op = f16.trim(190.0, np.radians(25.0), xcg=0.30)
    xdot = f16.state_derivative(op.x, op.u, xcg=0.30)
    assert np.max(np.abs(xdot[:5])) <= 1e-8
    assert abs(xdot[5]) <= 1e-8  # level flight: h' = V sin(gamma) = 0
    assert 0.0 <= op.throttle <= 1.0 and -25.0 <= op.elevator <= 25.0


def test_climbing_trim():
    op = f16.trim(300.0, h=1000.0, gamma=np.radians(5.0))
    assert op.residual <= 1e-8
    assert op.theta - op.alpha == pytest.approx(np.radians(5.0))
    level = f16.trim(300.0, h=1000.0)
    assert op.throttle > level.throttle  # climbing needs more thrust


def test_elevator_moves_with_cg():
    """A forward c.g. (smaller xcg) needs more trailing-edge-up elevator."""
    fwd = f16.trim(502.0, h=0.0, xcg=0.30).elevator
    mid = f16.trim(502.0, h=0.0, xcg=0.35).elevator
    aft = f16.trim(502.0, h=0.0, xcg=0.38).elevator
    assert fwd < mid < aft


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"V": 0.0, "h": 0.0}, "V must be a positive"),
        ({"V": -10.0, "alpha": 0.3}, "V must be a positive"),
        ({"V": 180.0, "alpha": np.radians(50.5)}, "alpha must be inside the model's range"),
        ({"V": 180.0, "alpha": np.radians(-15.5)}, "alpha must be inside the model's range"),
        ({"V": 180.0, "h": 0.0, "model": "nasa"}, "model must be one of"),
        ({"V": 180.0}, "exactly one of alpha"),
        ({"V": 180.0, "alpha": 0.5, "h": 0.0}, "exactly one of alpha"),
        ({"V": 180.0, "h": -100.0}, "h must be in"),
        ({"V": 180.0, "h": 0.0, "xcg": 1.5}, "xcg must be"),
    ],
)
def test_bad_input(kwargs, match):
    with pytest.raises(InputError, match=match):
        f16.trim(**kwargs)


@pytest.mark.parametrize(
    ("args", "kwargs"),
    [
        ((200.0, np.radians(40.0)), {"xcg": 0.30}),  # needs throttle > 1
        ((120.0,), {"h": 0.0}),  # needs elevator beyond 25 deg (below the book's 130 ft/s)
        ((200.0, np.radians(20.0)), {"xcg": 0.30}),  # needs h < 0
    ],
)
def test_no_trim(args, kwargs):
    with pytest.raises(TrimError, match="best residual") as info:
        f16.trim(*args, **kwargs)
    assert isinstance(info.value, ValueError)


def test_bools_and_strings_are_not_numbers():
    with pytest.raises(InputError, match="V must be a real number"):
        f16.trim(True, h=1000.0)
    with pytest.raises(InputError, match="xcg must be a real number"):
        f16.lpv_model(xcg="0.3")
