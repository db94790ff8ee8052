"""The closed-form controller fed by a plant table (`FormulaTable`, issue 21 item 2).

Simulations need the controller at every integration stage; evaluating the plant at ρ
there can be too slow (the F-16 trims the aircraft). The table holds the plant and the pair
on a grid and computes (16)-(18) from their interpolation. Checked here: the batched closed
form equals the per-point one; the table equals the exact formula at its points, and
everywhere for a plant affine in ρ (linear interpolation is then exact); for a plant that
is not, its reported error is the true one and shrinks as h² with the spacing.
"""

import pickle

import numpy as np
import pytest
from lpv_helpers import quiet

import robustlmi as rl
from robustlmi.lpv import (
    FormulaTable,
    GeneralizedPlant,
    LPVController,
    ParametricPlant,
    formula_table_accuracy,
    hinfsyn,
)
from robustlmi.lpv.reconstruction import FORMULA_MATRICES, controller_matrices_batch

A0 = np.array([[0.5, 2.0], [0.0, -1.0]])


def turned(rho) -> GeneralizedPlant:
    """A fixed 2-state plant turned by T(ρ): every matrix nonlinear in ρ."""
    r = float(np.reshape(rho, -1)[0])
    T = np.array([[np.cos(r), -np.sin(r)], [np.sin(r), np.cos(r)]])
    return GeneralizedPlant(
        A=T @ A0 @ T.T, B1=T @ [[1.0], [0.0]], B2=T @ [[0.0], [1.0]],
        C1=np.array([[1.0, 0.0], [0.0, 0.0]]) @ T.T, C2=np.array([[1.0, 1.0]]) @ T.T,
        D11=np.zeros((2, 1)), D12=[[0.0], [1.0]], D21=[[1.0]], D22=[[0.0]],
    )


def affine(rho) -> GeneralizedPlant:
    """Every matrix affine in ρ = (ρ1, ρ2)."""
    a, b = rho
    return GeneralizedPlant(
        A=[[-1.0 + a, 1.0 + b], [0.0, -2.0 - a]], B1=[[1.0], [b]], B2=[[0.0], [1.0]],
        C1=[[1.0, a], [0.0, 0.0]], C2=[[1.0, 1.0]], D11=[[0.0], [0.0]], D12=[[0.0], [1.0]],
        D21=[[1.0]], D22=[[0.0]],
    )


def _one(r):
    return 1.0


def _zero(r):
    return np.zeros(1)


def _lin(r):
    return float(r[0])


def _dlin(r):
    return np.ones(1)


TURNED = ParametricPlant(turned, [(0.0, 0.6)], names=("rho",))
AFFINE = ParametricPlant(affine, [(0.0, 1.0), (0.0, 1.0)], names=("a", "b"))
BASIS = [(_one, _zero), (_lin, _dlin)]


@pytest.fixture(scope="module")
def rated():
    """Rate-bounded formulas design of the turned plant on 5 points, basis {1, ρ}."""
    res = quiet(hinfsyn, TURNED, grid=np.linspace(0.0, 0.6, 5), basis=BASIS,
                rate_bounds=[(-0.5, 1.0)], method="formulas")
    assert res.success and res.controller.formula is not None, res.message
    return res.controller.formula


@pytest.fixture(scope="module")
def flat():
    """Constant-pair formulas design of the affine plant on its box's corners."""
    grid = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])
    res = quiet(hinfsyn, AFFINE, grid=grid, method="formulas")
    assert res.success and res.controller.formula is not None, res.message
    return res.controller.formula


def test_batched_closed_form_equals_the_per_point_one(rated):
    rho = np.random.default_rng(1).uniform(0.0, 0.6, 7)
    plants = [rated.conditioning.plant(turned([r])) for r in rho]
    stacked = {k: np.stack([getattr(p, k) for p in plants]) for k in FORMULA_MATRICES}
    R, S, dR = (np.stack(m) for m in zip(*(rated.pair([r])[:3] for r in rho), strict=True))
    Ak, Bk, Ck, rate_A = controller_matrices_batch(stacked, R, S, rated.gamma, rated.M, dR)
    for q, r in enumerate(rho):
        ref = rated.design_matrices([r])
        for got, want in zip((Ak[q], Bk[q], Ck[q], rate_A[q]), (ref[0], ref[1], ref[2], ref[4]),
                             strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())


def test_table_equals_the_formula_at_its_points(rated):
    pts = np.linspace(0.0, 0.6, 9)[:, None]
    table = rated.tabulate(pts, ("rho",))
    for rate in (None, 0.8):
        rates = None if rate is None else np.full((9, 1), rate)
        got = table.matrices_batch(pts, rates)
        for q, r in enumerate(pts):
            want = rated.matrices(r, None if rate is None else [rate])
            for a, b in zip(got, want, strict=True):
                np.testing.assert_allclose(a[q], b, rtol=1e-9, atol=1e-9 * max(np.abs(b).max(), 1))


def test_table_of_an_affine_plant_is_exact_between_its_points(flat):
    axis = np.linspace(0.0, 1.0, 3)
    table = flat.tabulate(np.stack(np.meshgrid(axis, axis), -1).reshape(-1, 2), ("a", "b"))
    rho = np.random.default_rng(2).uniform(0.0, 1.0, (6, 2))
    acc = formula_table_accuracy(table, rho)
    assert acc["plant_rel_max"] < 1e-13
    assert acc["controller_rel_max"] < 1e-9
    got = table.matrices_batch(rho)
    for q, r in enumerate(rho):
        for a, b in zip(got, flat.matrices(r), strict=True):
            np.testing.assert_allclose(a[q], b, rtol=1e-9, atol=1e-9 * max(np.abs(b).max(), 1))


def test_reported_error_is_the_true_one_and_shrinks_as_h_squared(rated):
    errs = []
    for m in (5, 9, 17):
        pts = np.linspace(0.0, 0.6, m)
        table = rated.tabulate(pts[:, None], ("rho",))
        mid = 0.5 * (pts[1:] + pts[:-1])[:, None]
        acc = formula_table_accuracy(table, mid)
        # independently: the interpolated A at a midpoint is the mean of its neighbours'
        A_tab = 0.5 * (table.plant["A"][1:] + table.plant["A"][:-1])
        A_ex = np.stack([rated.conditioning.plant(turned(r)).A for r in mid])
        true = np.linalg.norm(A_tab - A_ex, 2, axis=(1, 2)) / np.linalg.norm(A_ex, 2, axis=(1, 2))
        assert np.all(acc["plant_rel"] >= true * (1 - 1e-9))  # the max over the matrices
        assert acc["pair_rel_max"] < 1e-12  # the basis {1, ρ} is affine: R, S exact
        errs.append(acc["plant_rel_max"])
    assert errs[0] > 0
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 3.5) & (ratios < 4.5)), ratios  # second order


def test_controller_holds_the_table_and_pickles(rated):
    table = rated.tabulate(np.linspace(0.0, 0.6, 4)[:, None], ("rho",))
    pts = table.points
    A, B, C, D = table.matrices_batch(pts)
    k = LPVController(pts, A, B, C, ("rho",), D=D, table=table)
    back = pickle.loads(pickle.dumps(k))
    for a, b in zip(back.table.matrices_batch([[0.25]]), table.matrices_batch([[0.25]]),
                    strict=True):
        np.testing.assert_array_equal(a, b)


def test_bad_input_is_named(rated):
    with pytest.raises(rl.InputError, match="table must be a FormulaTable"):
        LPVController([[0.0], [1.0]], np.zeros((2, 1, 1)), np.zeros((2, 1, 1)),
                      np.zeros((2, 1, 1)), table="nope")
    with pytest.raises(rl.InputError, match="points must be an"):
        rated.tabulate([0.0, 0.3])
    with pytest.raises(rl.InputError, match="formula must be a ControllerFormula"):
        FormulaTable.build("nope", [[0.0], [0.3]])
