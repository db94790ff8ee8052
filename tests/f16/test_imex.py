"""The generic IMEX Runge–Kutta solver (f16/sim/imex.py) on linear problems with exact solutions."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from f16.sim.imex import ARK436L2SA, ARKTableau, IMEXRungeKutta
from robustlmi.errors import InputError


class Linear:
    """x' = P x + Q z (explicit), z' = J z + G x (implicit), batched over rows."""

    def __init__(self, P, Q, J, G):
        self.P, self.Q, self.J, self.G = (np.asarray(M, dtype=float) for M in (P, Q, J, G))

    def explicit_stage(self, t, x, z):
        return x @ self.P.T + z @ self.Q.T, z @ self.J.T + x @ self.G.T

    def implicit_stage(self, t, x, r, hg):
        n = self.J.shape[0]
        rhs = r + hg * (x @ self.G.T)
        z = np.linalg.solve(np.eye(n) - hg * self.J, rhs.T).T
        return z, x @ self.P.T + z @ self.Q.T

    def exact(self, x0, z0, T):
        M = np.block([[self.P, self.Q], [self.G, self.J]])
        s = sla.expm(M * T) @ np.concatenate([x0, z0])
        return s[: x0.size], s[x0.size :]


def _run(problem, x0, z0, h, T):
    solver = IMEXRungeKutta(problem)
    x, z = x0[None].copy(), z0[None].copy()
    for n in range(round(T / h)):
        x, z = solver.step(n * h, x, z, h)
    return x[0], z[0]


def test_fourth_order_on_a_non_stiff_coupled_system():
    p = Linear([[0.0, 1.0], [-4.0, -0.4]], [[0.0], [1.0]], [[-3.0]], [[1.0, 0.0]])
    x0, z0 = np.array([1.0, 0.0]), np.array([0.5])
    xe, ze = p.exact(x0, z0, 2.0)
    errs = []
    for h in (0.1, 0.05, 0.025):
        x, z = _run(p, x0, z0, h, 2.0)
        errs.append(np.max(np.abs(np.concatenate([x - xe, z - ze]))))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(ratios > 12), ratios  # 2^4 = 16


def test_stiff_implicit_part_is_damped_and_tracks_its_static_limit():
    """z' = −λ (z − x₁) with λ h = 1e6: z follows x₁ (its quasi-static limit) stably."""
    lam = 1e8
    p = Linear([[0.0, 1.0], [-1.0, 0.0]], [[0.0], [0.0]], [[-lam]], [[lam, 0.0]])
    x0, z0 = np.array([1.0, 0.0]), np.array([5.0])  # z starts far from its limit
    x, z = _run(p, x0, z0, 0.01, 1.0)
    assert np.isfinite(z).all()
    assert abs(z[0] - x[0]) < 1e-6
    np.testing.assert_allclose(x, [np.cos(1.0), -np.sin(1.0)], atol=1e-9)


class Scalar:
    """x' = p x + q z, z' = j z + g x with scalars, by elementwise operations only."""

    p, q, j, g = -1.0, 0.3, -50.0, 2.0

    def explicit_stage(self, t, x, z):
        return self.p * x + self.q * z, self.j * z + self.g * x

    def implicit_stage(self, t, x, r, hg):
        z = (r + hg * self.g * x) / (1.0 - hg * self.j)
        return z, self.p * x + self.q * z


def test_rows_are_independent():
    """A row's numbers do not depend on the batch (the stage sums are fixed-order loops)."""
    solver = IMEXRungeKutta(Scalar())
    rng = np.random.default_rng(0)
    x, z = rng.normal(size=(37, 1)), rng.normal(size=(37, 1))
    xb, zb = solver.step(0.0, x, z, 0.1)
    for q in range(37):
        x1, z1 = solver.step(0.0, x[q : q + 1], z[q : q + 1], 0.1)
        np.testing.assert_array_equal(x1[0], xb[q])
        np.testing.assert_array_equal(z1[0], zb[q])


def test_tableau_is_checked():
    t = ARK436L2SA
    assert t.stiffly_accurate and t.gamma == 0.25
    with pytest.raises(InputError, match="ESDIRK"):
        ARKTableau(t.explicit, t.implicit + np.eye(6) * 0.1 * (np.arange(6) == 0), t.b, t.c)
    with pytest.raises(InputError, match="explicit"):
        ARKTableau(t.explicit + np.eye(6), t.implicit, t.b, t.c)
    not_sa = ARKTableau(t.explicit, t.implicit, t.b * 1.0 + np.eye(6)[0] * 1e-3, t.c)
    with pytest.raises(InputError, match="stiffly accurate"):
        IMEXRungeKutta(Linear([[0.0]], [[0.0]], [[0.0]], [[0.0]]), not_sa)
