"""The F-16 flying a controller computed at ρ from a plant table (issue 21 item 2).

A controller that holds a `robustlmi.lpv.FormulaTable` is not interpolated in flight:
`f16.sim.closedloop.ClosedLoop` computes (16)-(18) at every stage from the table at the
row's ρ (projected onto the grid's hull) and the measured ρ̇ (clipped onto the rate box).
Checked: the controller's stage derivative equals ``A_k(ρ, ρ̇) x_k + B_k y`` assembled here
from the table; the table equals the gridded formulas controller at the grid points and the
exact formula (`f16.parametric_model`, fresh trims) to its measured error elsewhere;
`table_points` covers the scheduling set.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import robustlmi as rl
from f16 import trim
from f16.aircraft import DESIGN_POINTS, XCG_STUDY
from f16.control.interconnection import Weights
from f16.control.parametric import parametric_model, table_points
from f16.paper.rate_bounded import REFINE_ADD, lyapunov_basis_functions, weak_point_check
from f16.paper.stages import model_stage
from f16.sim.closedloop import ClosedLoop, delta_cmq
from f16.sim.simulate import Doublet, SimulationSettings, simulate
from robustlmi.errors import InputError

BOUNDS = [(-20.0, 20.0), (-15.0, 15.0)]


@pytest.fixture(scope="module")
def op():
    return trim(180.0, np.radians(30.0), xcg=XCG_STUDY)


@pytest.fixture(scope="module")
def pair():
    """The nominal constant pair of the weighted F-16 given small slopes in V̂ and α̂
    (R_k, S_k = (1, 0.02, −0.01) × R, S) at 1.3 γ*: a rate-dependent formulas design (the
    formula needs no LMI to hold to be computed)."""
    gp, _ = model_stage()
    nom = rl.lpv.nominal_hinf(gp, radius=1e4)
    assert nom.gamma is not None, nom.message
    c = np.array([1.0, 0.02, -0.01])[:, None, None]
    return gp, c * nom.R, c * nom.S, 1.3 * float(nom.gamma)


@pytest.fixture(scope="module")
def tabled(pair):
    """The pair's formulas controller with a coarse plant table."""
    gp, R, S, gamma = pair
    lyap = rl.lpv.lyapunov_basis(lyapunov_basis_functions(), BOUNDS, gp.points, gp.names)
    grid = rl.lpv.synthesize_controller(gp, R, S, gamma, basis=lyap, method="formulas")
    ref = gp.nominal()[0]
    formula = rl.lpv.ControllerFormula.from_design(
        parametric_model(), R, S, gamma, rl.lpv.Conditioning.identity(ref.n_x, ref.n_u, ref.n_y),
        basis=lyap)
    table = formula.tabulate(table_points(step=(10.0, 5.0)), gp.names)
    return dataclasses.replace(grid, formula=formula, table=table)


def test_table_points_cover_the_scheduling_set():
    pts = table_points(step=(5.0, 2.5))
    hull = rl.lpv.LPVController(np.asarray(DESIGN_POINTS), np.zeros((10, 1, 1)),
                                np.zeros((10, 1, 4)), np.zeros((10, 2, 1)))
    assert not hull.project(pts)[1].any()  # inside the hull
    for p in np.asarray(DESIGN_POINTS):  # and its vertices among them: the same hull
        assert np.any(np.all(pts == p, axis=1))
    with pytest.raises(InputError, match="step must be"):
        table_points(step=(0.0, 1.0))


def test_table_equals_the_grid_controller_at_the_grid_points(tabled):
    got = tabled.table.matrices_batch(tabled.points, np.tile([3.0, -2.0], (10, 1)))
    want = tabled.evaluate_batch(tabled.points, feedthrough=True, rate=[3.0, -2.0],
                                 interpolate=True)
    for a, b in zip(got, want, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-8 * max(np.abs(b).max(), 1.0))


def test_table_error_against_fresh_trims_is_reported(tabled):
    centres = tabled.cell_centres()[:3]
    acc = rl.lpv.formula_table_accuracy(tabled.table, centres)
    exact = tabled.evaluate_batch(centres)  # the formula at ρ: fresh trims
    tab = tabled.table.matrices_batch(centres)
    for q in range(3):
        rel = max(np.linalg.norm(t[q] - e[q], 2) / np.linalg.norm(e[q], 2)
                  for t, e in zip(tab[:3], exact, strict=True))
        assert rel == pytest.approx(acc["controller_rel"][q], rel=1e-6, abs=1e-15)
    assert 0 < acc["plant_rel_max"] < 1


def test_stage_derivative_is_the_tabled_controller_at_rho_and_rho_dot(tabled, op):
    n = 12
    g = np.random.default_rng(4)
    delta = delta_cmq(g.uniform(-1, 1, n))
    loop = ClosedLoop([tabled], [n], delta, op, Weights(), XCG_STUDY, "tables", None)
    x, z = loop.initial_state()
    x[:, 0] += g.normal(0, 15, n)  # some rows leave the hull: projected
    x[:, 1] += np.radians(g.normal(0, 6, n))
    x[:, 2] += g.normal(0, 0.3, n)
    x[:, 6] += g.normal(0, 5, n)
    z = g.normal(0, 1e-3, z.shape)
    cmd = np.radians(5.0)
    _, fz = loop.explicit_stage(0.0, x, z, cmd)
    rho = np.stack([x[:, 0], np.degrees(x[:, 1])], axis=1)
    rho_h, outside = tabled.project(rho)
    rate = np.clip(loop.rho_dot(x), [b[0] for b in BOUNDS], [b[1] for b in BOUNDS])
    A, B, _, _ = tabled.table.matrices_batch(rho_h, rate)
    y = loop.measure(x, cmd)
    want = np.einsum("qab,qb->qa", A, z) + np.einsum("qab,qb->qa", B, y)
    np.testing.assert_allclose(fz, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())
    assert outside.any() and np.array_equal(loop.hull_exits, outside)


@pytest.mark.filterwarnings("ignore::f16.sim.simulate.FastUnstablePoleWarning")
def test_a_tabled_controller_flies(tabled, op):
    res = simulate(tabled, cmq=[0.5, -0.5], settings=SimulationSettings(
        doublet=Doublet(amplitude_deg=2.0, start=1.0, width=2.0, duration=5.0), trim_point=op))
    assert not res.departed.any()
    assert np.isfinite(res.states).all()


def test_weak_point_check_against_the_lmis_at_its_worst_point(pair):
    gp, R, S, gamma = pair
    plant = parametric_model()
    weak = weak_point_check(plant, gp.points, R, S, gamma, BOUNDS)
    assert weak["n_weak"] == 11 + 20  # the 11 cells' centres and their 20 edges' midpoints
    at = np.array([weak["worst_point"]])
    lyap = rl.lpv.lyapunov_basis(lyapunov_basis_functions(), BOUNDS, at, gp.names)
    one = plant.grid(at)
    independent = max(np.max(rl.lpv.lmi_max_eigenvalues(one, R, S, gamma, delta=[d],
                                                          basis=lyap)) for d in (-1, 0, 1))
    assert weak["worst"] == pytest.approx(independent, rel=1e-12)
    assert weak["add"].shape[0] == min(weak["n_violating"], REFINE_ADD)


def test_pinned_table_is_the_table_with_one_variable_held(tabled):
    import pickle

    from f16.paper.rate_bounded import _PinnedTable

    pinned = _PinnedTable(tabled.table, 1, 30.0)
    rho = np.array([[175.0, 33.0], [190.0, 28.0]])
    held = rho.copy()
    held[:, 1] = 30.0
    for a, b in zip(pinned.matrices_batch(rho, [[1.0, 2.0], [0.0, -1.0]]),
                    tabled.table.matrices_batch(held, [[1.0, 2.0], [0.0, -1.0]]), strict=True):
        np.testing.assert_array_equal(a, b)
    back = pickle.loads(pickle.dumps(pinned))
    np.testing.assert_array_equal(back.matrices_batch(rho)[0], pinned.matrices_batch(rho)[0])
