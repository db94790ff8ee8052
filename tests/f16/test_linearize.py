"""Linearisation against finite differences, the exact Cmq part, and the LPV grid."""

import numpy as np
import pytest

import f16
from f16.aircraft.atmosphere import density
from f16.aircraft.dynamics import CBAR, IYY, S
from f16.aircraft.linearize import jacobians, linearize
from f16.aircraft.lpv_model import DESIGN_POINT, DESIGN_POINTS, THROTTLE_DRY, lpv_model
from f16.aircraft.trim import trim


@pytest.fixture(scope="module")
def op_design():
    return f16.trim(180.0, np.radians(30.0), xcg=0.30)


def _close(a, b, rtol):
    scale = np.max(np.abs(b), axis=0, keepdims=True) + 1e-300  # per column
    return np.all(np.abs(a - b) <= rtol * (np.abs(b) + scale))


@pytest.mark.parametrize(
    "where",
    [(180.0, 30.0, 0.30), (165.0, 37.3, 0.30), (200.0, 27.0, 0.35), (502.0, None, 0.35)],
)
def test_against_central_differences_other_step(where):
    V, a, xcg = where
    op = f16.trim(V, np.radians(a), xcg=xcg) if a is not None else f16.trim(V, h=0.0, xcg=xcg)
    lin = linearize(op)
    # independent central differences with a 30x larger step and a plain loop
    x0, u0 = op.x, op.u
    hx = np.array([3e-4, 3e-6, 3e-6, 3e-6, 3e-5])
    A = np.empty((5, 5))
    for k in range(5):
        dx = np.zeros(6)
        dx[k] = hx[k]
        fp = f16.state_derivative(x0 + dx, u0, xcg=xcg)[:5]
        fm = f16.state_derivative(x0 - dx, u0, xcg=xcg)[:5]
        A[:, k] = (fp - fm) / (2 * hx[k])
    assert _close(lin.A, A, 1e-6)
    B = np.empty((5, 2))
    for k, h in enumerate([3e-6, 3e-5]):
        du = np.zeros(2)
        du[k] = h
        B[:, k] = (
            f16.state_derivative(x0, u0 + du, xcg=xcg) - f16.state_derivative(x0, u0 - du, xcg=xcg)
        )[:5] / (2 * h)
    assert _close(lin.B, B, 1e-6)


def test_known_entries(op_design):
    lin = linearize(op_design)
    assert lin.A[3, 2] == 1.0  # theta' = q
    assert np.all(lin.A[3, [0, 1, 3, 4]] == 0.0)
    assert lin.A[4, 4] == pytest.approx(-1.0)  # power lag 1/tau = 1 below 50 %
    assert lin.B[4, 0] == pytest.approx(64.94)  # tgear slope below throttle 0.77
    assert np.allclose(lin.C, [[1, 0, 0, 0, 0], [0, 0, 1, 0, 0], [0, -1, 0, 1, 0]])
    # q' = qbar S cbar Cm / Iyy with Cm = ... + (Cmq + Czq (xcgr - xcg)) q cbar/(2V)
    s = f16.aircraft.aero.static_coefficients(op_design.alpha, op_design.elevator)
    k = density(op_design.h) * op_design.V * S * CBAR**2 / (4 * IYY)
    assert lin.A[2, 2] == pytest.approx(k * (s.Cmq + s.Czq * (0.35 - 0.30)), rel=1e-6)
    # elevator: positive (trailing edge down) gives a nose-down pitch acceleration
    assert lin.B[2, 1] < 0


@pytest.mark.parametrize("cmq", [-1.0, -0.37, 0.5, 1.0])
def test_cmq_part_is_exact_and_linear(op_design, cmq):
    lin = linearize(op_design)
    A_delta, B_delta = jacobians(op_design, delta={"Cmq": cmq})
    assert _close(A_delta, lin.A_at(cmq), 1e-7)
    np.testing.assert_allclose(B_delta, lin.B, rtol=1e-9, atol=1e-12)  # B does not depend on Cmq
    # only the (3,3) entry moves
    mask = np.ones((5, 5), bool)
    mask[2, 2] = False
    assert np.all(lin.A_cmq[mask] == 0.0)


def test_a33_percentages():
    lin30 = linearize(f16.trim(180.0, np.radians(30.0), xcg=0.30))
    lin35 = linearize(f16.trim(180.0, np.radians(30.0), xcg=0.35))
    assert 75.0 < lin30.a33_cmq_percent < 85.0  # the paper's "about 80 %"
    assert lin35.a33_cmq_percent == pytest.approx(100.0, abs=1e-6)


def test_statespace(op_design):
    lin = linearize(op_design)
    sys = lin.statespace(cmq=-0.5)
    assert sys.nstates == 5 and sys.ninputs == 2 and sys.noutputs == 3
    np.testing.assert_allclose(sys.A, lin.A + -0.5 * lin.A_cmq)


def test_lpv_grid():
    m = lpv_model()
    assert m.n_points == 10
    assert DESIGN_POINT in [tuple(p) for p in m.points.tolist()]
    assert np.all((m.points[:, 0] >= 160) & (m.points[:, 0] <= 200))
    assert np.all((m.points[:, 1] >= 20) & (m.points[:, 1] <= 45))
    for op, (V, a) in zip(m.trims, DESIGN_POINTS, strict=True):
        assert op.residual <= 1e-8
        assert op.V == V and op.alpha_deg == pytest.approx(a)
        assert op.h >= 0.0 and 0.0 <= op.throttle <= THROTTLE_DRY + 1e-9 and op.xcg == 0.30
        assert op.theta - op.alpha == pytest.approx(op.gamma, abs=1e-12)
        # level flight where the engine stays dry, else the descent that holds it at 0.70
        if op.gamma == 0.0:
            assert op.throttle <= THROTTLE_DRY
        else:
            assert op.gamma < 0 and op.throttle == pytest.approx(THROTTLE_DRY, abs=1e-9)
            assert trim(V, np.radians(a), xcg=0.30).throttle > THROTTLE_DRY
    # the uncertainty only moves A(3,3), by about 80 % at every point with xcg = 0.30
    pct = 100 * m.A1[:, 2, 2] / m.A0[:, 2, 2]
    assert np.all((pct > 70) & (pct < 90))
    j = m.index(*DESIGN_POINT)
    assert m.trims[j].V == 180.0 and m.trims[j].alpha_deg == pytest.approx(30.0)
    with pytest.raises(ValueError, match="grid points"):
        m.index(175.0, 30.0)


def test_design_trim_descends_only_as_much_as_the_dry_throttle_needs():
    from f16.aircraft.lpv_model import design_trim

    level = design_trim(180.0, 30.0)
    assert level.gamma == 0.0 and level.throttle < THROTTLE_DRY
    op = design_trim(180.0, 40.0)
    assert op.residual <= 1e-8 and op.throttle == pytest.approx(THROTTLE_DRY, abs=1e-9)
    assert np.radians(-30) < op.gamma < 0
    # a slightly shallower descent needs more than the dry throttle, a steeper one less
    assert trim(180.0, np.radians(40.0), gamma=op.gamma + 0.01, xcg=0.30).throttle > THROTTLE_DRY
    assert trim(180.0, np.radians(40.0), gamma=op.gamma - 0.01, xcg=0.30).throttle < THROTTLE_DRY
