"""LPV designs between grid points: ParametricPlant, controllers in closed form at any ρ,
verify_continuum and adaptive refinement (issue 21).

Every number is checked independently: plants against their own function, interpolation
errors against the true error, controllers at grid points against the stored gridded ones,
continuum checks against closed loops and LMIs assembled here (Ṗ by finite differences),
probabilities against a dense deterministic sweep.
"""

import itertools
import pickle
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from lpv_helpers import quiet

import robustlmi as rl
from robustlmi.lpv import (
    GeneralizedPlant,
    ParametricPlant,
    UncertainPlant,
    closed_loop_matrices,
    hinf_norm,
    hinfsyn,
    lmi_max_eigenvalues,
    lyapunov_basis,
    verify_continuum,
)
from robustlmi.lpv import example_plants as ex
from robustlmi.lpv.continuum import attach_formula
from robustlmi.lpv.controller import ControllerFormula

A0 = np.array([[0.5, 2.0], [0.0, -1.0]])


def rotation(r):
    c, s = np.cos(r), np.sin(r)
    return np.array([[c, -s], [s, c]])


def turned(rho) -> GeneralizedPlant:
    """A fixed 2-state plant turned by T(ρ) (as in test_rate_bounded)."""
    T = rotation(float(np.reshape(rho, -1)[0]))
    return GeneralizedPlant(
        A=T @ A0 @ T.T, B1=T @ [[1.0], [0.0]], B2=T @ [[0.0], [1.0]],
        C1=np.array([[1.0, 0.0], [0.0, 0.0]]) @ T.T, C2=np.array([[1.0, 1.0]]) @ T.T,
        D11=np.zeros((2, 1)), D12=[[0.0], [1.0]], D21=[[1.0]], D22=[[0.0]],
    )


def bump(rho) -> GeneralizedPlant:
    """Unstable pole 20 ρ (1 - ρ): zero at the ends of [0, 1], 5 in the middle."""
    a = 20.0 * rho[0] * (1.0 - rho[0])
    return GeneralizedPlant(
        A=[[a, 1.0], [0.0, -1.0]], B1=[[1.0], [0.0]], B2=[[0.0], [1.0]],
        C1=[[1.0, 0.0], [0.0, 0.0]], C2=[[1.0, 1.0]], D11=[[0.0], [0.0]], D12=[[0.0], [1.0]],
        D21=[[1.0]], D22=[[0.0]],
    )


def uncertain_bump(rho) -> UncertainPlant:
    return UncertainPlant(bump(rho), [{"A": np.array([[0.3, 0.0], [0.0, 0.0]])}])


def affine(rho) -> GeneralizedPlant:
    """Every matrix affine in ρ = (ρ1, ρ2): linear interpolation is exact."""
    a, b = rho
    return GeneralizedPlant(
        A=[[-1.0 + a, b], [0.0, -2.0 - a]], B1=[[1.0], [b]], B2=[[0.0], [1.0]],
        C1=[[1.0, a], [0.0, 0.0]], C2=[[1.0, 1.0]], D11=[[0.0], [0.0]], D12=[[0.0], [1.0]],
        D21=[[1.0]], D22=[[0.0]],
    )


def triangle(rho) -> bool:
    return bool(rho[0] + rho[1] <= 1.0)


class Harmonic:
    """cos(kρ) or sin(kρ) and its gradient, picklable (for executor=)."""

    def __init__(self, k: int, phase: str) -> None:
        self.k, self.phase = k, phase

    def value(self, r) -> float:
        if self.k == 0:
            return 1.0
        return float(np.cos(self.k * r[0]) if self.phase == "cos" else np.sin(self.k * r[0]))

    def gradient(self, r) -> np.ndarray:
        k = self.k
        if k == 0:
            return np.zeros(1)
        return np.array([-k * np.sin(k * r[0]) if self.phase == "cos" else k * np.cos(k * r[0])])


def harmonic(k, phase):
    h = Harmonic(k, phase)
    return (h.value, h.gradient)


BASIS = [harmonic(0, "cos"), harmonic(2, "cos"), harmonic(2, "sin")]
RATES = [(-0.5, 2.0)]
TURNED = ParametricPlant(turned, [(0.0, 0.6)], names=("rho",))
BUMP = ParametricPlant(bump, [(0.0, 1.0)])


@pytest.fixture(scope="module")
def rated():
    """Rate-bounded formulas design of the turned plant, refined from 4 points until
    (13)-(15) and the loops hold between its points (uniform grids of 13 points do not)."""
    return quiet(hinfsyn, TURNED, grid=np.linspace(0.0, 0.6, 4), basis=BASIS,
                 rate_bounds=RATES, refine=True, rng=0)


@pytest.fixture(scope="module")
def rated_coarse():
    """The same on 4 points: between them (13)-(15) fail on part of the interval."""
    return quiet(hinfsyn, TURNED, grid=np.linspace(0.0, 0.6, 4), basis=BASIS,
                 rate_bounds=RATES)


@pytest.fixture(scope="module")
def coarse():
    """Constant-pair design of the bump plant on its two ends: wrong in the middle."""
    return quiet(hinfsyn, BUMP, grid=[0.0, 1.0])


# ------------------------------------------------------------------------ ParametricPlant
def test_grid_is_the_function_at_the_points():
    pts = np.linspace(0.0, 0.6, 5)
    gp = TURNED.grid(pts)
    assert np.array_equal(gp.points.ravel(), pts)
    for j, r in enumerate(pts):
        assert np.array_equal(gp.plants[j].nominal.A, turned([r]).A)
    assert gp.names == ("rho",)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: TURNED.grid([0.0, 0.7]), "outside the scheduling set"),
        (lambda: TURNED.grid([0.1, 0.1]), "must not repeat"),
        (lambda: ParametricPlant(turned, [(1.0, 0.0)]), "low <= high"),
        (lambda: ParametricPlant(turned, [(0.0, np.inf)]), "finite"),
        (lambda: ParametricPlant(turned, [[0.0, 1.0, 2.0]]), r"shape \(s, 2\)"),
        (lambda: ParametricPlant(turned, [(0.0, 1.0)], names=("a", "b")), "names must have 1"),
        (lambda: ParametricPlant("f", [(0.0, 1.0)]), "fn must be callable"),
        (lambda: ParametricPlant(lambda r: 3.0, [(0.0, 1.0)]).at([0.5]), "must return a"),
        (lambda: TURNED.at([0.1, 0.2]), "one point"),
        (lambda: TURNED.sample(0), "n must be"),
    ],
)
def test_bad_input_is_named(call, match):
    with pytest.raises(rl.InputError, match=match):
        call()


def test_samples_are_uniform_over_a_domain():
    plant = ParametricPlant(affine, [(0.0, 1.0), (0.0, 1.0)], domain=triangle)
    pts = plant.sample(6000, rng=1)
    assert pts.shape == (6000, 2) and plant.contains(pts).all()
    assert np.allclose(pts.mean(axis=0), [1 / 3, 1 / 3], atol=0.015)  # triangle centroid
    assert np.array_equal(plant.sample(50, rng=3), plant.sample(50, rng=3))
    thin = ParametricPlant(affine, [(0.0, 1.0), (0.0, 1.0)], domain=lambda r: False)
    with pytest.raises(rl.InputError, match="domain accepted 0"):
        thin.sample(5, rng=0)


def test_a_given_distribution_is_used_and_checked():
    def half(n, rng):
        return rng.uniform(0.0, 0.3, (n, 1))

    plant = ParametricPlant(turned, [(0.0, 0.6)], distribution=half)
    assert plant.sample(200, rng=0).max() <= 0.3
    bad = ParametricPlant(turned, [(0.0, 0.6)], distribution=lambda n, rng: np.ones((n, 1)))
    with pytest.raises(rl.InputError, match="outside"):
        bad.sample(3, rng=0)


def test_plants_pickle():
    for plant in (ex.rotation_parametric(), TURNED,
                  ParametricPlant.from_gridded(ex.rotation_gridded(), "spline")):
        back = pickle.loads(pickle.dumps(plant))
        assert np.array_equal(back.at([0.3]).nominal.A, plant.at([0.3]).nominal.A)


def test_linear_interpolation_of_an_affine_plant_is_exact():
    axis = np.linspace(0.0, 1.0, 4)
    pts = np.array([[a, b] for a in axis for b in axis])
    plant = ParametricPlant(affine, [(0.0, 1.0), (0.0, 1.0)])
    wrapped = ParametricPlant.from_gridded(plant.grid(pts), "linear")
    assert wrapped.interpolation_error.max_relative < 1e-13
    assert wrapped.interpolation_error.points.shape == (16, 2)  # 2 axes x 2 slices x 4
    for r in plant.sample(20, rng=2):
        assert np.allclose(wrapped.at(r).nominal.A, affine(r).A, atol=1e-13)


def test_reported_interpolation_error_bounds_the_true_one():
    """The leave-out error (spacing 2h) is larger than the true error between the points
    (spacing h), for both methods; the spline is the more accurate."""
    pts = np.linspace(-np.pi, np.pi, 13)
    gp = ex.rotation_gridded(pts)
    mids = 0.5 * (pts[1:] + pts[:-1])
    errors = {}
    for method in ("linear", "spline"):
        wrapped = ParametricPlant.from_gridded(gp, method)
        rep = wrapped.interpolation_error
        true = max(
            np.linalg.norm(wrapped.at([r]).nominal.A - ex.rotation_plant(r).A)
            / np.linalg.norm(ex.rotation_plant(r).A)
            for r in mids
        )
        assert 0 < true <= rep.max_relative
        at_grid = wrapped.at(pts[3]).nominal.A
        assert np.allclose(at_grid, gp.plants[3].nominal.A, atol=1e-12)
        errors[method] = rep.max_relative
    assert errors["spline"] < errors["linear"]


def test_from_gridded_interpolates_uncertain_plants_and_scattered_points():
    rng = np.random.default_rng(4)
    pts = np.vstack([[0, 0], [1, 0], [0, 1], rng.uniform(0.05, 0.45, (6, 2))])
    plants = [UncertainPlant(affine(p), [{"A": np.diag(p)}]) for p in pts]
    gp = rl.lpv.GriddedPlant(pts, plants)
    wrapped = ParametricPlant.from_gridded(gp)
    assert wrapped.domain is not None and not wrapped.domain(np.array([0.9, 0.9]))
    assert wrapped.interpolation_error.max_relative < 1e-12  # affine data, interior points
    r = np.array([0.2, 0.3])
    assert np.allclose(wrapped.at(r).deltas[0]["A"], np.diag(r), atol=1e-13)
    with pytest.raises(rl.InputError, match="rectangular grid"):
        ParametricPlant.from_gridded(gp, "spline")


# ------------------------------------------------------- controllers in closed form at ρ
def test_closed_form_controller_equals_the_gridded_one_at_grid_points(rated):
    assert rated.success and rated.method == "formulas", rated.message
    ctrl = rated.controller
    assert isinstance(ctrl.formula, ControllerFormula)
    for r in ctrl.points:
        exact = ctrl.evaluate_batch(r[None], feedthrough=True, rate=[[0.7]])
        stored = ctrl.evaluate_batch(r[None], feedthrough=True, rate=[[0.7]], interpolate=True)
        for a, b in zip(exact, stored, strict=True):
            assert np.allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max())


def test_closed_form_controller_is_smooth_in_rho(rated):
    """‖K(ρ_{j+1}) − K(ρ_j)‖ / |ρ_{j+1} − ρ_j| stays bounded (converges to max ‖dK/dρ‖)
    as the grid is refined: M is constant and N(ρ) smooth, so no factor flips sign."""
    ctrl = rated.controller

    def ratio(m):
        rho = np.linspace(0.0, 0.6, m)
        mats = ctrl.evaluate_batch(rho, feedthrough=True)
        K = np.concatenate([np.reshape(M, (m, -1)) for M in mats], axis=1)
        return np.max(np.linalg.norm(np.diff(K, axis=0), axis=1) / np.diff(rho))

    ratios = [ratio(m) for m in (41, 161, 641, 2561)]
    assert np.isfinite(ratios).all()
    # a jump in the coordinates would grow the ratio 4x per refinement; it converges
    assert abs(ratios[-1] / ratios[-2] - 1) < 0.02
    assert max(ratios) <= 1.02 * ratios[-1]


def test_closed_form_at_any_rho_meets_the_closed_loop_certificate(rated):
    """Independently: P(ρ) from the basis functions, Ṗ by central differences, the closed
    loop of the formula controller at (ρ, ρ̇), at random ρ between the grid points."""
    fm = rated.controller.formula
    cond = fm.conditioning

    def P_of(r):
        R, S, _, _ = fm.pair(r)
        N = np.linalg.solve(fm.M, np.eye(2) - R @ S).T
        X = -N.T @ R @ np.linalg.inv(fm.M).T
        return np.block([[S, N], [N.T, 0.5 * (X + X.T)]])

    h = 1e-6
    for r in np.random.default_rng(0).uniform(0.0, 0.6, 8):
        for v in RATES[0]:
            Ak, Bk, Ck, Dk, rate_A = fm.design_matrices([r])
            cl = closed_loop_matrices(cond.plant(turned([r])), Ak + v * rate_A[0], Bk, Ck, Dk)
            P = P_of([r])
            dP = v * (P_of([r + h]) - P_of([r - h])) / (2 * h)
            L = rl.lpv.lmi20(cl, P, fm.gamma)
            L[:4, :4] += dP
            assert np.linalg.eigvalsh(P)[0] > 0
            assert np.linalg.eigvalsh(L)[-1] < 0


def test_formula_refuses_the_lmi_reconstruction(rated):
    fm = rated.controller.formula
    with pytest.raises(rl.InputError, match="'lmi' controller is interpolated"):
        ControllerFormula(fm.plant, fm.R, fm.S, fm.gamma, fm.M, fm.conditioning, fm.functions,
                          "lmi")
    lmi = quiet(hinfsyn, TURNED, grid=np.linspace(0.0, 0.6, 4), basis=BASIS,
                rate_bounds=RATES, method="lmi")
    assert lmi.controller.formula is None  # interpolated between its points
    assert np.array_equal(lmi.controller.rate_bounds, np.array(RATES))


def test_rho_outside_the_bounds_raises_unless_clipped(rated):
    ctrl = rated.controller
    with pytest.raises(rl.InputError, match="outside the plant's bounds"):
        ctrl.statespace([0.7])
    clipped = ctrl.evaluate([0.7], clip=True)
    assert np.array_equal(clipped[0], ctrl.evaluate([0.6])[0])


def test_rate_outside_the_box_warns_on_a_direct_call(rated):
    ctrl = rated.controller
    assert np.array_equal(ctrl.rate_bounds, np.array(RATES))
    with pytest.warns(rl.lpv.RateOutsideBoundsWarning, match="outside the design's rate box"):
        ctrl.statespace([0.3], rate=[100.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", rl.lpv.RateOutsideBoundsWarning)
        ctrl.statespace([0.3], rate=[2.0])  # on the box: no warning


def test_gridded_design_stores_and_warns_its_rate_bounds():
    """Issue 24 item 2, without a ParametricPlant: statespace(ρ, rate=[100]) warns."""
    gp = TURNED.grid(np.linspace(0.0, 0.6, 4))
    res = quiet(hinfsyn, gp, basis=BASIS, rate_bounds=[(-0.5, 0.5)])
    assert np.array_equal(res.controller.rate_bounds, [[-0.5, 0.5]])
    with pytest.warns(rl.lpv.RateOutsideBoundsWarning):
        res.controller.statespace(0.2, rate=[100.0])


def test_simulation_clips_and_counts_rates(rated):
    pytest.importorskip("control")
    back = pickle.loads(pickle.dumps(rated))  # a design holding a ParametricPlant pickles
    assert back.refinement.status == rated.refinement.status
    ctrl = back.controller
    ios = ctrl.iosystem()
    x = np.array([0.3, -0.2])
    before = ctrl.rate_clips
    out = ios.updfcn(0.0, x, np.array([0.7, 0.3, 50.0]), {})  # ρ̇ = 50 > 2
    Ak, Bk, _, _ = ctrl.evaluate([0.3], feedthrough=True, rate=[2.0])
    assert np.allclose(out, Ak @ x + Bk @ [0.7])
    assert ctrl.rate_clips == before + 1
    assert np.array_equal(ctrl.clip_rates([[-3.0], [1.0]]), [[-0.5], [1.0]])
    assert ctrl.rate_clips == before + 2


# ----------------------------------------------------------------------- verify_continuum
def test_continuum_values_equal_independent_checks(rated):
    chk = verify_continuum(rated, TURNED, 12, rng=5)
    assert chk.success and chk.status == "feasible", chk.message
    ctrl, gamma = rated.controller, rated.gamma
    for q in range(chk.n):
        r, v = chk.samples["rho"][q], chk.samples["rate"][q]
        assert RATES[0][0] <= v[0] <= RATES[0][1]
        K = ctrl.statespace(r)
        cl = closed_loop_matrices(turned(r), K.A, K.B, K.C, K.D)
        norm = hinf_norm(cl.A, cl.B, cl.C, cl.D)
        assert chk.values["frozen"][q] == pytest.approx(norm / gamma - 1.001, abs=1e-9)
        # (13)-(15) are affine in ρ̇: the sampled value lies below the vertices' worst
        lyap = lyapunov_basis(BASIS, RATES, r[None])
        one = TURNED.grid(r[None])
        worst = lmi_max_eigenvalues(one, rated.R, rated.S, gamma, basis=lyap).max()
        assert chk.values["synthesis_lmis"][q] <= worst / gamma + 1e-12
        frozen = lmi_max_eigenvalues(one, rated.R, rated.S, gamma,
                                     basis=lyapunov_basis(BASIS, [(0.0, 0.0)], r[None]))
        assert frozen.max() <= worst + 1e-12
    # the weak points: cell centres (= edge midpoints in 1-D) of the design grid
    grid = ctrl.points.ravel()
    assert np.allclose(chk.points["rho"].ravel(), 0.5 * (grid[1:] + grid[:-1]))
    assert chk.probability["all"].p == 1.0 and chk.probability["all"].high == 1.0
    assert chk.probability["all"].low == pytest.approx(rl.clopper_pearson(12, 12)[0])


def test_continuum_from_the_controller_alone_gives_the_same_values(rated):
    a = verify_continuum(rated, TURNED, 6, rng=2)
    b = verify_continuum(rated.controller, TURNED, 6, rng=2)
    for name in a.values:
        assert np.allclose(a.values[name], b.values[name], rtol=1e-7, atol=1e-12)


def test_continuum_probability_agrees_with_a_dense_check(rated_coarse):
    """The 4-point design fails on part of the interval: each sampled probability's
    Clopper-Pearson interval holds the fraction of a dense deterministic sweep (frozen
    loops over ρ; (13)-(15) over a (ρ, ρ̇) grid, the samples being uniform in both)."""
    res = rated_coarse
    assert res.success, res.message
    chk = verify_continuum(res, TURNED, 300, rng=11)
    assert chk.status == "verification_failed"
    dense = np.linspace(0.0, 0.6, 601)
    frozen = []
    for r in dense:
        K = res.controller.statespace([r])
        cl = closed_loop_matrices(turned([r]), K.A, K.B, K.C, K.D)
        frozen.append(hinf_norm(cl.A, cl.B, cl.C, cl.D) <= res.gamma * 1.001)
    lmis = []
    for r in dense[::6]:
        for v in np.linspace(*RATES[0], 26):
            lyap = lyapunov_basis(BASIS, [(min(v, 0.0), max(v, 0.0))], [[r]])
            lam = lmi_max_eigenvalues(TURNED.grid([[r]]), res.R, res.S, res.gamma, basis=lyap)
            lmis.append(lam.max() < 0)  # the vertex v (and ρ̇ = 0, which holds wherever v does)
    for name, dense_ok in (("frozen", frozen), ("synthesis_lmis", lmis)):
        fraction = float(np.mean(dense_ok))
        est = chk.probability[name]
        assert 0.05 < fraction < 0.95, name
        assert est.low <= fraction <= est.high, (name, fraction, est)
    assert chk.worst["score"] > 0


def test_uncertain_plants_are_sampled_in_delta(coarse):
    plant = ParametricPlant(uncertain_bump, [(0.0, 1.0)])
    res = quiet(hinfsyn, plant, grid=[0.0, 1.0])
    chk = verify_continuum(res, plant, 20, rng=0)
    d = chk.samples["delta"]
    assert d.shape == (20, 1) and np.all(np.abs(d) <= 1) and d.std() > 0.2
    q = 3
    r = chk.samples["rho"][q]
    K = res.controller.statespace(r)
    cl = closed_loop_matrices(uncertain_bump(r).at(d[q]), K.A, K.B, K.C, K.D)
    assert chk.values["frozen"][q] == pytest.approx(
        hinf_norm(cl.A, cl.B, cl.C, cl.D) / res.gamma - 1.001, abs=1e-9)


def test_refinement_of_a_rate_bounded_design(rated, rated_coarse):
    """γ can only rise as points are added; the coarse start is the 4-point design."""
    ref = rated.refinement
    assert ref.success, ref.message
    assert ref.rounds[0].n_points == 4 and ref.rounds[0].n_violations > 0
    assert ref.rounds[0].gamma == pytest.approx(rated_coarse.gamma, rel=1e-6)
    assert rated.gamma >= rated_coarse.gamma * (1 - 1e-6)
    print(ref.message)


def test_continuum_on_an_executor_is_the_serial_result(rated):
    serial = verify_continuum(rated, TURNED, 8, rng=7)
    with ProcessPoolExecutor(2) as pool:
        parallel = verify_continuum(rated, TURNED, 8, rng=7, executor=pool)
    for name in serial.values:
        assert np.array_equal(serial.values[name], parallel.values[name])


def test_continuum_bad_input(rated):
    with pytest.raises(rl.InputError, match="ParametricPlant"):
        verify_continuum(rated, TURNED.grid([0.1, 0.2]), 5)
    with pytest.raises(rl.InputError, match="rate_bounds must be"):
        verify_continuum(rated, TURNED, 5, rate_bounds=[(1.0, -1.0)])
    with pytest.raises(rl.InputError, match="n_samples"):
        verify_continuum(rated, TURNED, 0)
    bare = rl.lpv.LPVController(rated.controller.points, rated.controller.A,
                                rated.controller.B, rated.controller.C)
    with pytest.raises(rl.InputError, match="without one"):
        verify_continuum(bare, TURNED, 5)


# ------------------------------------------------------------------- adaptive refinement
def test_refinement_adds_points_until_no_sample_violates():
    res = quiet(hinfsyn, BUMP, grid=[0.0, 1.0], refine=True, rng=0, max_points=16)
    ref = res.refinement
    assert ref.status == "feasible" and ref.success, ref.message
    assert len(ref.rounds) >= 2
    sizes = [r.n_points for r in ref.rounds]
    gammas = [r.gamma_min for r in ref.rounds]
    assert sizes == sorted(sizes) and sizes[0] == 2
    assert all(b >= a * (1 - 1e-6) for a, b in itertools.pairwise(gammas))
    assert [r.n_samples for r in ref.rounds] == [
        rl.kappa(l, 0.99, 1e-3) for l in range(len(ref.rounds))
    ]
    assert ref.rounds[-1].n_violations == 0 and ref.certificate.success
    assert ref.points.shape[0] == sizes[-1] == res.controller.points.shape[0]
    for r in np.linspace(0.0, 1.0, 41):  # the final controller, independently
        K = res.controller.statespace([r])
        cl = closed_loop_matrices(bump([r]), K.A, K.B, K.C, K.D)
        assert hinf_norm(cl.A, cl.B, cl.C, cl.D) <= res.gamma * 1.001


def test_refinement_stops_at_max_points():
    res = quiet(hinfsyn, BUMP, grid=[0.0, 1.0], refine=True, rng=0, max_points=2)
    ref = res.refinement
    assert ref.status == "max_iter" and not ref.success
    assert ref.points.shape[0] == 2 and "max_points = 2" in ref.message
    assert len(ref.rounds) == 1 and ref.rounds[0].n_violations > 0


def test_parametric_hinfsyn_needs_a_grid_and_checks_eps():
    with pytest.raises(rl.InputError, match="grid must be given"):
        hinfsyn(BUMP)
    with pytest.raises(rl.InputError, match="eps"):
        hinfsyn(BUMP, grid=[0.0, 1.0], refine=True, eps=1.5)


def test_attach_formula_skips_the_lmi_design(coarse):
    res = quiet(hinfsyn, BUMP.grid([0.0, 1.0]), method="lmi")
    attach_formula(res, BUMP)
    assert res.controller.formula is None
    assert coarse.controller.formula is not None  # auto -> formulas for this regular plant


# ------------------------------------------------------------------ the rotation example
@pytest.mark.slow
def test_rotation_example_holds_between_grid_points():
    """Issue 21's done-when: LPVTools' rotation example designed from its ParametricPlant on
    the tutorial's 7 points with refinement; the controller evaluated at ρ is stable at 25
    evenly spaced points with frozen norms ≤ 1.05 γ, γ within 3 % of the published 0.9250,
    and verify_continuum's probability agrees with a dense deterministic check."""
    plant = ex.rotation_parametric()
    res = quiet(hinfsyn, plant, grid=np.linspace(-np.pi, np.pi, 7),
                basis=list(ex.ROTATION_BASIS), rate_bounds=ex.ROTATION_RATE_BOUNDS,
                backoff=1.02, refine=True, rng=0)
    assert res.success and res.method == "formulas", res.message
    ref = res.refinement
    assert ref.success, ref.message
    first, last = ref.rounds[0].gamma, ref.rounds[-1].gamma
    assert abs(last / ex.ROTATION_PUBLISHED_GAMMA - 1) <= 0.03
    print(f"rotation: {ref.message}; refinement raised γ by {last / first - 1:+.3%}")
    norms = []
    for r in np.linspace(-np.pi, np.pi, 25):
        K = res.controller.statespace([r])
        cl = closed_loop_matrices(ex.rotation_plant(r), K.A, K.B, K.C, K.D)
        assert np.linalg.eigvals(cl.A).real.max() < 0
        norms.append(hinf_norm(cl.A, cl.B, cl.C, cl.D))
    assert max(norms) <= 1.05 * res.gamma
    # dense deterministic check (201 points, every rate vertex) against the sampled one
    chk = verify_continuum(res, plant, 300, rng=1)
    dense = np.linspace(-np.pi, np.pi, 201)
    ctx_ok = []
    for r in dense:
        lyap = lyapunov_basis(list(ex.ROTATION_BASIS), ex.ROTATION_RATE_BOUNDS, [[r]])
        lam = lmi_max_eigenvalues(plant.grid([[r]]), res.R, res.S, res.gamma, basis=lyap)
        ctx_ok.append(lam.max() < 0)
    fraction = float(np.mean(ctx_ok))
    est = chk.probability["synthesis_lmis"]
    assert est.low <= fraction <= est.high
    assert chk.probability["all"].p == fraction == 1.0


@pytest.mark.slow
def test_grid_analysis_lpvnorm_stays():
    """LPVTools' Grid_Analysis: H = δG - Gδ with G = 1/(s + 1), δ on 10 points of [-1, 1].
    Frozen norms are 0; for arbitrarily fast δ LPVTools prints 1.0024 (LMI Lab), the
    toolkit certifies 1.0000; with |δ̇| ≤ β and P(δ) on {1, δ, δ², δ³} the bound grows
    with β and stays below the rate-unbounded one (about 1 % at β = 0.01)."""
    points = np.linspace(-1.0, 1.0, 10)
    loops = [(np.diag([-1.0, -1.0]), np.array([[1.0], [d]]), np.array([[d, -1.0]]),
              np.zeros((1, 1))) for d in points]
    fast = quiet(rl.lpv.lpvnorm, loops, points)
    assert fast.success, fast.message
    assert fast.gamma == pytest.approx(1.0, abs=5e-4)
    assert np.allclose(fast.frozen_norms, 0.0, atol=1e-9)
    basis = [(lambda r, k=k: r[0] ** k, lambda r, k=k: np.array([k * r[0] ** (k - 1)
                                                                 if k else 0.0]))
             for k in range(4)]
    bounds = []
    for beta in (0.01, 0.2, 4.0):
        res = quiet(rl.lpv.lpvnorm, loops, points, basis=basis, rate_bounds=[(-beta, beta)])
        assert res.success, res.message
        bounds.append(res.gamma)
    assert bounds == sorted(bounds) and bounds[-1] <= fast.gamma * (1 + 1e-4)
    assert 0.003 < bounds[0] < 0.03
    print("Grid_Analysis:", fast.gamma, bounds)


# --------------------------------------------------------------------- the sampling oracle
def one_vertex_basis(rho, rate):
    """The basis at one ρ with the single rate ρ̇ (what robust_hinf_problem takes)."""
    f = np.array([[v(rho) for v, _ in BASIS]])
    g = np.array([[d(rho) for _, d in BASIS]])
    return rl.lpv.LyapunovBasis(f, g, np.array([[rate[0], rate[0]]]), tuple(BASIS))


def uncertain_turned(rho) -> UncertainPlant:
    T = rotation(float(rho[0]))
    return UncertainPlant(turned(rho), [{"A": T @ np.diag([0.3, 0.0]) @ T.T}])


def test_oracle_equals_the_compiled_affine_lmi():
    """At one ρ and one ρ̇ both apply: the oracle's coefficients give the compiled
    AffineLMI's block maxima at every Δ and x (random symmetric pairs)."""
    plant = ParametricPlant(uncertain_turned, [(0.0, 0.6)])
    oracle = rl.lpv.HinfSamplingOracle(plant, 1.7, basis=BASIS, rate_bounds=RATES)
    assert oracle.n == 3 * 2 * 3
    rng = np.random.default_rng(8)
    for rho, rate in ((0.13, 1.4), (0.5, -0.3)):
        one = plant.grid([[rho]])
        rob = rl.lpv.robust_hinf_problem(one, 1.7, rl.Uniform(-1, 1),
                                         basis=one_vertex_basis([rho], [rate]))
        aff = rob.problem.compile()
        deltas = rng.uniform(-1, 1, (5, 1))
        samples = np.hstack([np.full((5, 1), rho), np.full((5, 1), rate), deltas])
        for _ in range(3):
            R = rng.standard_normal((3, 2, 2))
            S = rng.standard_normal((3, 2, 2))
            R, S = R + np.swapaxes(R, 1, 2), S + np.swapaxes(S, 1, 2)
            x = oracle.pack(R, S)
            assert np.allclose(np.stack(oracle.unpack(x)), np.stack([R, S]))
            want = aff.block_max_eigenvalues(rob.x0((R, S)), deltas)
            got = oracle.block_max_eigenvalues(x, samples)
            assert np.allclose(got, np.reshape(want, got.shape), rtol=1e-9, atol=1e-9)


def test_oracle_subgradient_is_the_derivative_of_the_largest_eigenvalue():
    oracle = rl.lpv.HinfSamplingOracle(TURNED, 1.5, basis=BASIS, rate_bounds=RATES)
    rng = np.random.default_rng(1)
    sample = oracle.sample(1, rng)[0]
    x = rng.standard_normal(oracle.n)
    lam, g = oracle.subgradient(x, sample)
    assert lam == pytest.approx(oracle.block_max_eigenvalues(x, sample[None]).max())
    d = rng.standard_normal(oracle.n)
    h = 1e-6
    up = oracle.block_max_eigenvalues(x + h * d, sample[None]).max()
    dn = oracle.block_max_eigenvalues(x - h * d, sample[None]).max()
    assert g @ d == pytest.approx((up - dn) / (2 * h), rel=1e-5, abs=1e-7)


def test_oracle_probability_agrees_with_verify_continuum(rated_coarse):
    """The 4-point rate-bounded design: the oracle's sample test of (13)-(15) is
    verify_continuum's synthesis_lmis check, sample by sample."""
    res = rated_coarse
    chk = verify_continuum(res, TURNED, 60, rng=4)
    samples = np.hstack([chk.samples["rho"], chk.samples["rate"]])
    oracle = rl.lpv.HinfSamplingOracle(TURNED, res.gamma, basis=BASIS, rate_bounds=RATES)
    x = oracle.pack(res.R, res.S)
    flags = oracle.feasible(x, samples)
    assert np.array_equal(flags, chk.holds["synthesis_lmis"])
    assert 0 < flags.sum() < flags.size
    prob = oracle.probability(x, 60, samples=samples)
    assert prob.p == chk.probability["synthesis_lmis"].p
    assert (prob.low, prob.high) == rl.clopper_pearson(int(flags.sum()), 60)
