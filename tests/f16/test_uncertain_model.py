"""The uncertain F-16 model: every factor in the dynamics, A(δ) against an independent Jacobian,
exact affine and non-affine parts, the weighted plant's certain B2, and the docs table."""

import pickle
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import f16
from f16.aircraft.dynamics import MASS, G
from f16.aircraft.linearize import jacobians
from f16.aircraft.lpv_model import DESIGN_POINTS
from f16.aircraft.sensitivity import nonaffine_markdown, sensitivity_markdown, sensitivity_table
from f16.aircraft.uncertainty import BOUNDS, INDEX, LEGACY_ORDER, NONAFFINE, factors
from f16.control.interconnection import (
    weighted_affine_plant,
    weighted_lpv_plant,
    weighted_nonaffine_terms,
)
from robustlmi.errors import InputError, NotAffineError

NAMES = f16.UNCERTAIN_COEFFICIENTS
AFFINE = tuple(n for n in NAMES if n not in NONAFFINE)
P = len(NAMES)
DOCS = Path(__file__).resolve().parents[2] / "docs" / "uncertain_model.md"

# a state away from trim: q != 0 (damping acts), elevator != 0 (its increment acts)
X = np.array([185.0, 0.55, 0.12, 0.40, 35.0, 6000.0])
U = np.array([0.55, -6.0])


@pytest.fixture(scope="module")
def full():
    """Every uncertain name, at its default bound, on the 10 design points."""
    return f16.lpv_model(uncertain=NAMES)


@pytest.fixture(scope="module")
def affine_model():
    return f16.lpv_model(points=DESIGN_POINTS[3:6], uncertain=AFFINE)


def _close(a, b, rtol):
    """|a − b| within rtol of |b| plus rtol of the largest entry of b's column (per matrix)."""
    scale = np.max(np.abs(b), axis=-2, keepdims=True)
    return np.all(np.abs(a - b) <= rtol * (np.abs(b) + scale))


# Round-off of the model's own central difference (linearize.jacobians, step 1e-7 of V 100 ft/s,
# angles 1 rad, pow 10 %, throttle 1, elevator 10°): the terms of f are below 100 in its units,
# so each Jacobian entry carries up to ~100 ε / h_j of round-off in column j.
_H_A = 1e-7 * np.array([100.0, 1.0, 1.0, 1.0, 10.0])
_H_B = 1e-7 * np.array([1.0, 10.0])


def _same_to_roundoff(a, b, h):
    """Equal up to the round-off of two central differences with steps h (per column)."""
    return np.all(np.abs(a - b) <= 2 * 100 * np.finfo(float).eps / h + 1e-12 * np.abs(b))


def _independent_jacobian(op, delta):
    """∂f/∂x and ∂f/∂u by a plain loop of central differences with steps 30x and 15x the
    model's, combined as 2 D(h/2) − D(h).

    The grid trims sit on table breakpoints (α = 25°, 30°, ...), where a central difference
    of a product of a piecewise-linear look-up and a smooth function is off the mean of the
    one-sided slopes (the model's convention) by O(h); the combination cancels that term.
    """
    hx = np.array([3e-4, 3e-6, 3e-6, 3e-6, 3e-5])
    hu = np.array([3e-6, 3e-5])
    x0, u0 = op.x, op.u

    def central(k, h, on_state):
        if on_state:
            dx = np.zeros(6)
            dx[k] = h
            fp = f16.state_derivative(x0 + dx, u0, delta=delta, xcg=op.xcg)[:5]
            fm = f16.state_derivative(x0 - dx, u0, delta=delta, xcg=op.xcg)[:5]
        else:
            du = np.zeros(2)
            du[k] = h
            fp = f16.state_derivative(x0, u0 + du, delta=delta, xcg=op.xcg)[:5]
            fm = f16.state_derivative(x0, u0 - du, delta=delta, xcg=op.xcg)[:5]
        return (fp - fm) / (2 * h)

    A = np.empty((5, 5))
    B = np.empty((5, 2))
    for k in range(5):
        A[:, k] = 2 * central(k, hx[k] / 2, True) - central(k, hx[k], True)
    for k in range(2):
        B[:, k] = 2 * central(k, hu[k] / 2, False) - central(k, hu[k], False)
    return A, B


def _mapping(model, d):
    return {name: b * x for name, b, x in zip(model.uncertain, model.bounds, d, strict=True)}


# ---------------------------------------------------------------- the names and the dynamics


def test_names():
    assert NAMES[0] == "Cmq" and len(NAMES) >= 8 and len(set(NAMES)) == len(NAMES)
    assert set(LEGACY_ORDER) <= set(NAMES)
    assert {"elevator", "Iyy"} <= set(NAMES)
    assert NONAFFINE == ("Iyy", "mass")
    assert NAMES[-len(NONAFFINE):] == NONAFFINE  # p <= 8: exactly affine
    assert BOUNDS["Cmq"] == 1.0  # the paper's ±100 %
    for c in f16.COEFFICIENT_TABLE:
        assert c.bound > 0 and c.reason and c.multiplies
        assert c.affine == (c.name not in NONAFFINE)
        if not c.affine:
            assert c.bound < 1


@pytest.mark.parametrize("name", NAMES)
def test_state_derivative_accepts_every_name(name):
    nominal = f16.state_derivative(X, U, xcg=0.30)
    moved = f16.state_derivative(X, U, delta={name: 0.1}, xcg=0.30)
    assert np.max(np.abs(moved - nominal)[:3]) > 1e-6  # the factor acts
    np.testing.assert_array_equal(moved[3:], nominal[3:])  # θ', pow', h' never depend on it
    # the array form in the order of UNCERTAIN_COEFFICIENTS is the same thing
    d = np.zeros(P)
    d[INDEX[name]] = 0.1
    np.testing.assert_array_equal(f16.state_derivative(X, U, delta=d, xcg=0.30), moved)
    # samples broadcast with the batch
    many = f16.state_derivative(X, U, delta={name: np.linspace(-0.1, 0.1, 5)}, xcg=0.30)
    assert many.shape == (5, 6)
    np.testing.assert_allclose(many[-1], moved, rtol=1e-15, atol=1e-15)


def test_legacy_array_is_the_six_table_factors():
    d6 = np.array([0.1, -0.2, 0.3, -0.4, 0.5, -0.6])
    by_name = dict(zip(LEGACY_ORDER, d6, strict=True))
    np.testing.assert_array_equal(
        f16.state_derivative(X, U, delta=d6), f16.state_derivative(X, U, delta=by_name)
    )


def test_elevator_effectiveness_scales_the_increments():
    a, de, qhat = X[1], U[1], 0.01
    s = f16.aircraft.aero.static_coefficients(a, de)
    s0 = f16.aircraft.aero.static_coefficients(a, 0.0)
    base = f16.aircraft.aero.coefficients(a, de, qhat, xcg=0.30)
    got = f16.aircraft.aero.coefficients(a, de, qhat, xcg=0.30, delta={"elevator": 0.3})
    dcx, dcz = 0.3 * (s.Cx0 - s0.Cx0), 0.3 * (s.Cz0 - s0.Cz0)
    assert got[0] - base[0] == pytest.approx(dcx, rel=1e-12)
    assert got[1] - base[1] == pytest.approx(dcz, rel=1e-12)
    # Cm: its own increment plus the moment of the changed Cz about the c.g.
    assert got[2] - base[2] == pytest.approx(0.3 * (s.Cm0 - s0.Cm0) + dcz * 0.05, rel=1e-12)
    # nothing to scale at zero elevator
    zero = f16.aircraft.aero.coefficients(a, 0.0, qhat, delta={"elevator": 0.3})
    np.testing.assert_array_equal(zero, f16.aircraft.aero.coefficients(a, 0.0, qhat))


def test_mass_inertia_and_thrust_enter_as_their_formulas():
    V, alpha, theta = X[0], X[1], X[3]
    f0 = f16.state_derivative(X, U, xcg=0.30)
    # Iyy: q' = qbar S cbar Cm / Iyy
    fi = f16.state_derivative(X, U, delta={"Iyy": 0.25}, xcg=0.30)
    assert fi[2] == pytest.approx(f0[2] / 1.25, rel=1e-13)
    np.testing.assert_array_equal(fi[[0, 1]], f0[[0, 1]])
    # mass: V' = -g sin(θ - α) + forces/m, α' = q + g cos(θ - α)/V + forces/(m V)
    fm = f16.state_derivative(X, U, delta={"mass": -0.2}, xcg=0.30)
    gv = -G * np.sin(theta - alpha)
    ga = X[2] + G * np.cos(theta - alpha) / V
    assert fm[0] - gv == pytest.approx((f0[0] - gv) / 0.8, rel=1e-12)
    assert fm[1] - ga == pytest.approx((f0[1] - ga) / 0.8, rel=1e-12)
    assert fm[2] == f0[2]
    # thrust along the body x axis
    T = f16.aircraft.dynamics.forces(X, U).thrust
    ft = f16.state_derivative(X, U, delta={"thrust": 0.1}, xcg=0.30)
    assert ft[0] - f0[0] == pytest.approx(0.1 * T * np.cos(alpha) / MASS, rel=1e-9)
    assert ft[1] - f0[1] == pytest.approx(-0.1 * T * np.sin(alpha) / (MASS * V), rel=1e-9)


@pytest.mark.parametrize(
    ("delta", "match"),
    [
        ({"Cmqq": 0.1}, "delta keys must be among"),
        ({"Cmq": np.nan}, "must be finite"),
        ({"mass": -1.0}, "must be > -1"),
        ({"Iyy": np.array([0.0, -1.5])}, "must be > -1"),
        (np.zeros(7), "last axis of length 6"),
        ({"Cm": "big"}, "real numbers"),
    ],
)
def test_bad_delta(delta, match):
    with pytest.raises(InputError, match=match):
        f16.state_derivative(X, U, delta=delta)


def test_factors_defaults():
    assert factors(None).shape == (P,)
    assert factors(None, (3,)).shape == (3, P)
    assert factors({"Cmq": np.ones(4)}).shape == (4, P)


# ---------------------------------------------------------------- A(δ) is the Jacobian


@given(d=arrays(np.float64, (P,), elements=st.floats(-1.0, 1.0)))
def test_A_is_the_jacobian_at_the_nominal_trim(full, d):
    A = full.A(d)
    B = full.B_at(d)
    for j in (0, 4, 9):  # corners and the design point of the grid (every point: below)
        A_ref, B_ref = _independent_jacobian(full.trims[j], _mapping(full, d))
        assert _close(A[j], A_ref, 1e-6)
        assert _close(B[j], B_ref, 1e-6)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_A_is_the_jacobian_for_every_coefficient(full, name, sign):
    k = full.uncertain.index(name)
    d = np.zeros(P)
    d[k] = sign
    A = full.A(d)
    for j, op in enumerate(full.trims):
        A_ref, B_ref = _independent_jacobian(op, {name: sign * full.bounds[k]})
        assert _close(A[j], A_ref, 1e-6), (name, j)
        assert _close(full.B_at(d)[j], B_ref, 1e-6), (name, j)


def test_bounds_override():
    m = f16.lpv_model(points=DESIGN_POINTS[4:5], uncertain=("Cm", "Iyy"),
                      bounds={"Cm": 0.5, "Iyy": 0.3})
    assert m.bounds == (0.5, 0.3)
    A_ref, _ = _independent_jacobian(m.trims[0], {"Cm": -0.5, "Iyy": 0.3})
    assert _close(m.A([-1.0, 1.0])[0], A_ref, 1e-6)


# ---------------------------------------------------------------- exact decomposition


@given(
    a=arrays(np.float64, (len(AFFINE),), elements=st.floats(-1.0, 1.0)),
    b=arrays(np.float64, (len(AFFINE),), elements=st.floats(-1.0, 1.0)),
)
def test_affine_coefficients_are_exact(affine_model, a, b):
    m = affine_model
    assert m.is_affine and m.nonaffine == ()
    # the API: A(δ) = A0 + Σ δ_k A_k to round-off
    lin = m.A0 + np.einsum("k,kmij->mij", a, m.A_delta)
    np.testing.assert_allclose(m.A(a), lin, rtol=1e-13, atol=1e-13)
    for j, op in enumerate(m.trims):
        # the model itself: its Jacobian at δ, evaluated directly, is that affine function ...
        Ja, Jb = (jacobians(op, delta=_mapping(m, v))[0] for v in (a, b))
        assert _same_to_roundoff(Ja, lin[j], _H_A)
        # ... and the Jacobian at the midpoint is the mean of the Jacobians at the ends
        Jmid = jacobians(op, delta=_mapping(m, (a + b) / 2))[0]
        assert _same_to_roundoff(Jmid, (Ja + Jb) / 2, _H_A)
        # ... because f itself is affine in δ (no finite differences here: 1e-13)
        x = op.x + np.array([3.0, 0.02, 0.05, -0.01, 2.0, 0.0])
        fa, fb, fm = (f16.state_derivative(x, op.u, delta=_mapping(m, v), xcg=op.xcg)
                      for v in (a, b, (a + b) / 2))
        np.testing.assert_allclose(fm, (fa + fb) / 2, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("name", NONAFFINE)
def test_mass_and_inertia_are_not_affine(full, name):
    """The midpoint test fails by far more than round-off for 1/(1 + Δ)."""
    op = full.trims[4]
    b = full.bounds[full.uncertain.index(name)]
    Jp, Jm, J0 = (jacobians(op, delta={name: s * b})[0] for s in (1.0, -1.0, 0.0))
    assert not _same_to_roundoff((Jp + Jm) / 2, J0, _H_A / 1e3)  # 1000x the round-off


@given(d=arrays(np.float64, (P,), elements=st.floats(-1.0, 1.0)))
def test_nonaffine_terms_reproduce_the_jacobian(full, d):
    # A(δ) = A0 + Σ δ_k A_k + Σ φ_t(δ) N_t, assembled by hand from the exposed parts ...
    A = full.A0 + np.einsum("k,kmij->mij", d, full.A_delta)
    B = full.B + np.einsum("k,kmij->mij", d, full.B_delta)
    for term in full.nonaffine:
        phi = term.fn(d)
        low, high = term.bounds
        assert low - 1e-15 <= phi <= high + 1e-15
        A = A + phi * term.A
        B = B + phi * term.B
    np.testing.assert_allclose(full.A(d), A, rtol=1e-13, atol=1e-13)
    # ... equals the Jacobian of state_derivative at δ on the model's own stencil
    for j in (1, 5, 8):
        Jx, Ju = jacobians(full.trims[j], delta=_mapping(full, d))
        assert _same_to_roundoff(A[j], Jx, _H_A)
        assert _same_to_roundoff(B[j], Ju, _H_B)


def test_nonaffine_terms_ranges_and_pickling(full):
    names = [t.name for t in full.nonaffine]
    assert "1/(1+Δ_Iyy) - 1" in names and "1/(1+Δ_mass) - 1" in names
    vertices = np.array(np.meshgrid(*[[-1.0, 1.0]] * P)).reshape(P, -1).T  # 2^P corners
    for term in full.nonaffine:
        values = term.fn(vertices)
        assert values.shape == (2**P,)
        # the range is exact: reached at the corners of the box
        assert values.min() == pytest.approx(term.bounds[0], rel=1e-12)
        assert values.max() == pytest.approx(term.bounds[1], rel=1e-12)
        again = pickle.loads(pickle.dumps(term.fn))
        np.testing.assert_array_equal(again(vertices), values)
    # the φ of Iyy touches only q' (row 3); of mass only V' and α' (rows 1-2)
    for term in full.nonaffine:
        rows = np.nonzero(np.any(term.A != 0, axis=(0, 2)) | np.any(term.B != 0, axis=(0, 2)))[0]
        assert set(rows) <= ({2} if "Iyy" in term.name else {0, 1})


def test_batched_A_equals_one_at_a_time(full):
    rng = np.random.default_rng(5)
    D = rng.uniform(-1, 1, (7, P))
    batch = full.A(D)
    assert batch.shape == (7, full.n_points, 5, 5)
    for s in range(7):
        np.testing.assert_allclose(batch[s], full.A(D[s]), rtol=1e-14, atol=1e-15)
    assert full.B_at(D).shape == (7, full.n_points, 5, 2)


# ---------------------------------------------------------------- the paper's model unchanged


def test_default_is_the_papers_model():
    m = f16.lpv_model(points=DESIGN_POINTS[3:5])
    assert m.uncertain == ("Cmq",) and m.bounds == (1.0,) and m.nonaffine == ()
    np.testing.assert_array_equal(m.A_delta[0], m.A1)
    np.testing.assert_array_equal(m.B_delta, 0.0)
    np.testing.assert_array_equal(m.A([0.7]), m.A0 + 0.7 * m.A1)
    gp = weighted_lpv_plant(m)
    assert gp.n_delta == 1
    for j, plant in enumerate(gp.plants):
        want = np.zeros((10, 10))
        want[:5, :5] = m.A1[j]
        np.testing.assert_array_equal(plant.deltas[0]["A"], want)


# ---------------------------------------------------------------- the weighted plant


def test_all_uncertainty_is_in_the_weighted_A(full):
    # no factor moves B_f's throttle column (B2's aircraft entries): exactly zero parts
    np.testing.assert_array_equal(full.B_delta[..., 0], 0.0)
    for term in full.nonaffine:
        np.testing.assert_array_equal(term.B[..., 0], 0.0)
    # and, independently, the Jacobian with respect to the throttle at random δ
    rng = np.random.default_rng(11)
    for d in rng.uniform(-1, 1, (3, P)):
        for j in (0, 7):
            _, B = jacobians(full.trims[j], delta=_mapping(full, d))
            np.testing.assert_allclose(B[:, 0], full.B[j, :, 0], rtol=1e-12, atol=1e-12)
    # the elevator column does move, and it sits in the weighted A (actuator column)
    assert np.max(np.abs(full.B_delta[..., 1])) > 1e-3
    gp = weighted_lpv_plant(full, uncertain=AFFINE)
    assert gp.n_delta == len(AFFINE)
    d = rng.uniform(-1, 1, len(AFFINE))
    dfull = np.zeros(P)
    dfull[[full.uncertain.index(n) for n in AFFINE]] = d
    A_f, B_f = full.A(dfull), full.B_at(dfull)
    for j, plant in enumerate(gp.plants):
        assert plant.uncertain_matrices == frozenset({"A"})
        at = plant.at(d)
        np.testing.assert_allclose(at.A[:5, :5], A_f[j], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(at.A[:5, 5], B_f[j, :, 1], rtol=1e-12, atol=1e-12)
        for name in ("B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22"):
            np.testing.assert_array_equal(getattr(at, name), getattr(plant.nominal, name))


def test_weighted_plant_refuses_nonaffine_and_unknown(full):
    with pytest.raises(NotAffineError, match="Iyy"):
        weighted_lpv_plant(full)
    with pytest.raises(InputError, match=r"not among model\.uncertain"):
        weighted_lpv_plant(f16.lpv_model(points=DESIGN_POINTS[4:5]), uncertain=("Cm",))
    gp = weighted_lpv_plant(full, uncertain=("Cm", "Cmq"))
    assert gp.n_delta == 2
    np.testing.assert_array_equal(gp.plants[0].deltas[1]["A"][:5, :5], full.A_delta[0, 0])


def test_weighted_nonaffine_plant_reassembles_the_weighted_A(full):
    """Affine plant (zero coefficients for mass and Iyy) plus the φ N terms = the model."""
    gp = weighted_affine_plant(full)
    terms = weighted_nonaffine_terms(full)
    assert gp.n_delta == P and len(terms) == full.n_points
    rng = np.random.default_rng(3)
    for d in rng.uniform(-1, 1, (3, P)):
        A_f, B_f = full.A(d), full.B_at(d)
        for j, plant in enumerate(gp.plants):
            A = plant.at(d).A
            for fn, mats, (low, high) in terms[j]:
                phi = fn(d)
                assert low <= phi <= high
                A = A + phi * mats["A"]
            np.testing.assert_allclose(A[:5, :5], A_f[j], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(A[:5, 5], B_f[j, :, 1], rtol=1e-12, atol=1e-12)
            np.testing.assert_array_equal(A[5:], plant.nominal.A[5:])


def test_select_is_the_model_of_the_subset():
    names = ("mass", "Cm", "Iyy")
    fresh = f16.lpv_model(points=DESIGN_POINTS[:2], uncertain=names)
    sub = f16.lpv_model(points=DESIGN_POINTS[:2], uncertain=NAMES).select(names)
    assert sub.uncertain == names and sub.bounds == fresh.bounds
    assert [t.name for t in sub.nonaffine] == [t.name for t in fresh.nonaffine]
    d = np.random.default_rng(8).uniform(-1, 1, (4, 3))
    np.testing.assert_allclose(sub.A(d), fresh.A(d), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sub.B_at(d), fresh.B_at(d), rtol=1e-9, atol=1e-12)
    with pytest.raises(InputError, match="not among"):
        fresh.select(("Cz",))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"uncertain": ("Cmq", "Cn")}, "unknown"),
        ({"uncertain": ("Cmq", "Cmq")}, "must not repeat"),
        ({"uncertain": ("Cm",), "bounds": {"Cm": -0.1}}, "finite and > 0"),
        ({"uncertain": ("mass",), "bounds": {"mass": 1.0}}, r"in \(0, 1\)"),
        ({"uncertain": ("Cm",), "bounds": {"Cz": 0.1}}, "not among uncertain"),
        ({"uncertain": ("Cm",), "bounds": [0.1]}, "must be a mapping"),
    ],
)
def test_lpv_model_bad_input(kwargs, match):
    with pytest.raises(InputError, match=match):
        f16.lpv_model(points=DESIGN_POINTS[:1], **kwargs)


@pytest.mark.parametrize(
    ("delta", "match"),
    [(np.zeros(3), "shape"), (np.full(P, 1.5), r"box \[-1, 1\]"), (np.full(P, np.nan), "finite")],
)
def test_A_bad_delta(full, delta, match):
    with pytest.raises(InputError, match=match):
        full.A(delta)


# ---------------------------------------------------------------- the docs' table


@pytest.mark.parametrize("table", ["coefficient", "nonaffine"])
def test_docs_tables_are_the_computed_ones(full, table):
    text = DOCS.read_text()
    found = re.search(rf"<!-- {table}-table:start -->\n(.*?)<!-- {table}-table:end -->", text,
                      re.S)
    assert found, f"docs/uncertain_model.md lost its {table}-table markers"
    want = (sensitivity_markdown(sensitivity_table(full)) if table == "coefficient"
            else nonaffine_markdown(full))
    assert found.group(1) == want, (
        f"the {table} table in docs/uncertain_model.md is stale; regenerate it with "
        "f16.aircraft.sensitivity (sensitivity_markdown / nonaffine_markdown) of "
        "f16.lpv_model(uncertain=f16.UNCERTAIN_COEFFICIENTS)"
    )


def test_cmq_row_is_the_papers_80_percent(full):
    row = sensitivity_table(full)[0]
    assert row.name == "Cmq" and [e.label for e in row.entries] == ["A(3,3)"]
    pct = 100 * full.A1[:, 2, 2] / full.A0[:, 2, 2]
    assert row.entries[0].low == pytest.approx(pct.min() / 100)
    assert row.entries[0].high == pytest.approx(pct.max() / 100)
    assert 0.70 < row.entries[0].low < row.entries[0].high < 0.90
