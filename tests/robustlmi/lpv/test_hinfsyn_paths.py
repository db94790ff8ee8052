"""hinfsyn's two paths (exact Riccati, LMI) and the cases a new user trips on (issue 24).

Every controller is checked by an independent closed-loop H∞ norm (python-control's
``lft``, lpv_helpers.independent_norms); optimal levels against the two-Riccati
γ-iteration of references.py (SciPy's ordered Schur form, no SLICOT, no LMI).
"""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from lpv_helpers import gridded_family, independent_norms, quiet, random_plant
from references import riccati_gamma

import robustlmi as rl
from robustlmi.lpv import GriddedPlant, design, hinfsyn, riccati

control = pytest.importorskip("control")
pytest.importorskip("slycot")


def assert_verified(res, plants, rtol=1e-3):
    assert res.success, res.message
    norms = independent_norms(plants, res.controller)
    assert np.all(np.isfinite(norms))
    assert np.all(norms <= res.gamma * (1 + rtol))
    assert np.allclose(norms, res.closed_loop_norms, rtol=1e-6)


# ------------------------------------------------------------------ the Riccati path
@given(seed=st.integers(0, 10_000), n=st.sampled_from([3, 6, 12]), unstable=st.booleans())
@settings(max_examples=6, deadline=None, derandomize=True)
def test_riccati_path_is_the_exact_optimum(seed, n, unstable):
    plant = random_plant(seed, n, 3, 2, 3, 2, unstable=unstable)  # nd > ny, ne > nu: γ* > 0
    res = hinfsyn(plant)
    assert res.path == "riccati" and res.method == "riccati", res.message
    assert_verified(res, plant)
    assert res.gamma == pytest.approx(res.backoff * res.gamma_min, rel=1e-12)
    assert res.gamma_min == pytest.approx(riccati_gamma(plant), rel=1e-4)


def test_riccati_path_at_40_states():
    plant = random_plant(1, 40, 3, 2, 3, 2, unstable=True)
    res = hinfsyn(plant)
    assert res.path == "riccati", res.message
    assert_verified(res, plant)
    assert res.gamma_min == pytest.approx(riccati_gamma(plant), rel=1e-4)


@pytest.mark.slow
def test_riccati_path_at_100_states():
    plant = random_plant(0, 100, 3, 2, 3, 2, unstable=True)
    res = hinfsyn(plant)
    assert res.path == "riccati", res.message
    assert_verified(res, plant)
    assert res.gamma_min == pytest.approx(riccati_gamma(plant), rel=1e-4)


def test_both_paths_agree_on_a_regular_plant():
    plant = random_plant(3, 4, 3, 2, 3, 2, unstable=True)
    exact = hinfsyn(plant)
    lmi = quiet(hinfsyn, plant, path="lmi")
    assert exact.path == "riccati" and lmi.path == "lmi"
    assert_verified(exact, plant)
    assert_verified(lmi, plant)
    assert lmi.gamma_min == pytest.approx(exact.gamma_min, rel=1e-3)
    assert lmi.gamma_min >= exact.gamma_min * (1 - 1e-5)  # nothing beats the optimum


def test_feedthroughs_on_the_riccati_path():
    plant = random_plant(5, 4, 3, 2, 3, 2, unstable=True, d11=0.3, d22=0.5)
    res = hinfsyn(plant)
    assert res.path == "riccati", res.message
    assert_verified(res, plant)
    lmi = quiet(hinfsyn, plant, path="lmi")
    assert lmi.gamma_min == pytest.approx(res.gamma_min, rel=1e-3)


def test_a_wrong_sb10ad_answer_falls_back_to_the_lmi_path(monkeypatch):
    # SB10AD is sometimes wrong; simulate a controller that does not achieve its level.
    real = riccati.sb10ad

    def wrong(plant, gamma):
        ctrl = real(plant, gamma)
        if ctrl is None:
            return None
        return riccati.RiccatiController(ctrl.gamma, ctrl.A, ctrl.B, 3.0 * ctrl.C, ctrl.D)

    monkeypatch.setattr(riccati, "sb10ad", wrong)
    plant = random_plant(2, 3, 2, 1, 2, 1, unstable=True)
    res = quiet(hinfsyn, plant)
    assert res.path == "lmi" and "failed its cross-check" in res.message
    assert "the LMI path follows" in res.message
    assert_verified(res, plant)


def test_where_the_riccati_path_does_not_apply():
    singular = random_plant(1, 3, 2, 1, 2, 1, singular="21")
    res = quiet(hinfsyn, singular, backoff=1.05)
    assert res.path == "lmi"
    with pytest.raises(rl.InputError, match="singular plant"):
        hinfsyn(singular, path="riccati")
    with pytest.raises(rl.InputError, match="grid of 3 points"):
        hinfsyn(gridded_family(), path="riccati")
    with pytest.raises(rl.InputError, match="path must be one of"):
        hinfsyn(singular, path="exact")


# ------------------------------------------------------------------ issue 24's cases
def test_a_list_of_plants_is_an_index_grid_and_says_so():
    gp = gridded_family((0.0, 0.5, 1.0))
    plants = [p.nominal for p in gp.plants]
    with pytest.warns(design.IndexGridWarning, match="index grid 0..2"):
        res = quiet_except_index(hinfsyn, plants, backoff=1.05)
    assert res.index_grid and res.controller.index_grid
    assert np.array_equal(res.controller.points[:, 0], [0.0, 1.0, 2.0])
    # grid= supplies the scheduling values: the controller is scheduled on them.
    real = quiet(hinfsyn, plants, grid=[0.0, 0.5, 1.0], backoff=1.05)
    assert not real.index_grid and not real.controller.index_grid
    assert np.array_equal(real.controller.points[:, 0], [0.0, 0.5, 1.0])
    assert_verified(real, gp)
    with pytest.raises(rl.InputError, match="grid must be 3 finite"):
        hinfsyn(plants, grid=[0.0, 1.0])
    with pytest.raises(rl.InputError, match="grid must not be given with a GriddedPlant"):
        hinfsyn(gp, grid=[0.0, 0.5, 1.0])


def quiet_except_index(fn, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        warnings.simplefilter("always", design.IndexGridWarning)
        return fn(*args, **kwargs)


def test_no_feedback_is_refused():
    plant = random_plant(1, 3, 2, 1, 2, 1)
    P = plant.to_statespace()
    with pytest.raises(rl.InputError, match="no measurement: no feedback"):
        hinfsyn(P, nmeas=0, ncon=1)
    with pytest.raises(rl.InputError, match="no control input: no feedback"):
        hinfsyn(P, nmeas=1, ncon=0)
    m = plant.matrices()
    no_u = rl.lpv.GeneralizedPlant(
        **{**m, "B2": np.zeros((3, 0)), "D12": np.zeros((2, 0)), "D22": np.zeros((1, 0))}
    )
    with pytest.raises(rl.InputError, match="ncon \\(n_u\\) = 0"):
        hinfsyn(no_u)


def test_duplicate_grid_points_are_refused_before_the_sdp(monkeypatch):
    # A repeated point is a multi-model set for the LMIs (f16's vertex stage uses it), but a
    # scheduled controller cannot have two plants at one ρ: hinfsyn refuses it up front.
    p = random_plant(1, 3, 2, 1, 2, 1)
    q = p.replace(A=p.A - np.eye(3))
    gp = GriddedPlant([[0.0, 1.0], [1.0, 1.0], [0.0, 1.0]], [p, q, q])
    monkeypatch.setattr(design, "_min_gamma", lambda *a, **k: pytest.fail("SDP started"))
    with pytest.raises(rl.InputError, match=r"points must be distinct.*rows \[0, 2\]"):
        hinfsyn(gp, path="lmi")
    with pytest.raises(rl.InputError, match=r"points must be distinct"):
        hinfsyn([p, q], grid=[0.5, 0.5])


def test_wrong_nmeas_ncon_are_checked_up_front():
    plant = random_plant(1, 3, 2, 1, 2, 1)  # 3 inputs (2 d, 1 u), 3 outputs (2 e, 1 y)
    P = plant.to_statespace()
    with pytest.raises(rl.InputError, match=r"nmeas must be an integer in \[0, 2\]"):
        hinfsyn(P, nmeas=3, ncon=1)
    with pytest.raises(rl.InputError, match=r"ncon must be an integer in \[0, 2\]"):
        hinfsyn(P, nmeas=1, ncon=3)
    with pytest.raises(rl.InputError, match="nmeas must be an integer"):
        rl.lpv.as_plant(P, nmeas=3, ncon=3)
    with pytest.raises(rl.InputError, match="does not match"):
        hinfsyn(plant, nmeas=2, ncon=1)


def test_a_plant_without_states_is_named():
    static = rl.lpv.GeneralizedPlant(
        np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((0, 1)), np.zeros((1, 0)),
        np.zeros((1, 0)), [[1.0]], [[1.0]], [[1.0]], [[0.0]],
    )
    with pytest.raises(rl.InputError, match=r"plants has no states \(n_x = 0\)"):
        hinfsyn(static)
    with pytest.raises(rl.InputError, match=r"plants\[0\] has no states"):
        hinfsyn(GriddedPlant([0.0, 1.0], [static, static]))


def test_synthesize_controller_checks_the_pair_first():
    plant = random_plant(1, 3, 2, 1, 2, 1)
    with pytest.raises(rl.InputError, match="R must be positive definite"):
        rl.lpv.synthesize_controller(plant, 0 * np.eye(3), np.eye(3), 3.0)
    with pytest.raises(rl.InputError, match="S must be positive definite"):
        rl.lpv.synthesize_controller(plant, np.eye(3), -np.eye(3), 3.0)
    with pytest.raises(rl.InputError, match="coupling"):
        rl.lpv.synthesize_controller(plant, 0.5 * np.eye(3), 0.5 * np.eye(3), 3.0)
    with pytest.raises(rl.InputError, match="R must"):
        rl.lpv.synthesize_controller(plant, 0, 0, 3.0)


def test_size_guard_refuses_before_any_work(monkeypatch):
    def never(*args, **kwargs):
        raise AssertionError("the min-γ SDP was started")

    monkeypatch.setattr(design, "_min_gamma", never)
    monkeypatch.setattr(rl.limits, "MAX_SECONDS", 1e-3)
    gp = gridded_family(np.linspace(0.0, 1.0, 50))
    with pytest.raises(rl.errors.TooLargeError, match="hinfsyn: min γ over 50 grid points"):
        hinfsyn(gp)


def test_progress_bar_counts_the_steps(capsys):
    gp = gridded_family((0.0, 1.0))
    res = quiet(hinfsyn, gp, backoff=1.05, progress=True)
    assert res.success, res.message
    err = capsys.readouterr().err
    assert "hinfsyn (LMI, 2 points)" in err and "3/3" in err
    with pytest.raises(rl.InputError, match="progress must be True or False"):
        hinfsyn(gp, progress="yes")


def test_no_raw_cvxpy_warning_reaches_the_user():
    plant = rl.lpv.example_plants.compleib("HE1")  # its interior-pair SDPs end inaccurate
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = hinfsyn(plant)
    assert res.success, res.message
    assert not [w for w in caught if "Solution may be inaccurate" in str(w.message)]


def test_inaccurate_but_verified_gets_the_toolkits_warning():
    result = design.HinfsynResult(0.5, 0.51, rl.status.OPTIMAL_INACCURATE, True, "")
    with pytest.warns(rl.problem.InaccurateSolutionWarning, match="loosen the tolerances"):
        design._warn_inaccurate(result)


# ------------------------------------------------------------------ COMPleib HE1 (issue 24, 16)
HE1_OPTIMUM = 0.073621  # independent full-order optimum (held-out reference)


def test_he1_verifies_within_one_percent_of_the_optimum():
    plant = rl.lpv.example_plants.compleib("HE1")  # nx 4, nw 2, nu 2, nz 2, ny 1, D21 = 0
    res = hinfsyn(plant)
    assert res.path == "lmi"  # singular: no Riccati path
    assert_verified(res, plant)
    assert res.gamma_min == pytest.approx(HE1_OPTIMUM, rel=1e-2)
    assert np.max(independent_norms(plant, res.controller)) <= res.backoff * res.gamma_min * (
        1 + res.check.rtol
    )


def test_he1_when_every_pass_fails_its_check(monkeypatch):
    # What the held-out run saw: pass 1 stops at 0.0757 with a pair that fails the check in
    # the plant's coordinates; where the balanced passes fail it too (machine-dependent
    # solver accuracy) and the lowest cannot be certified, the next one is.
    real_map, real_certify = design._in_plant_coordinates, design._certify
    calls = []

    def unverified(*args, **kwargs):
        res = real_map(*args, **kwargs)
        res.verified, res.status, res.success = False, rl.status.VERIFICATION_FAILED, False
        return res

    def first_refused(gp, res, limit, opts, *rest):
        calls.append(res.gamma)
        return None if len(calls) == 1 else real_certify(gp, res, limit, opts, *rest)

    monkeypatch.setattr(design, "_in_plant_coordinates", unverified)
    monkeypatch.setattr(design, "_certify", first_refused)
    # ... and where no scaled pair passes it either (design._scaled_certificate)
    monkeypatch.setattr(design, "_scaled_certificate", lambda gp, res, *rest, **kw: res)
    plant = rl.lpv.example_plants.compleib("HE1")
    res = quiet(hinfsyn, plant)
    assert len(calls) == 2 and calls[0] < calls[1]
    assert_verified(res, plant)
    assert res.gamma_min == pytest.approx(HE1_OPTIMUM, rel=1e-2)


# ------------------------------------------------------------------ the LMI path's shortcuts
@pytest.mark.parametrize("c", [1.001, 1.02, 1.5])
def test_scaled_optimum_pair_is_strictly_feasible_at_the_scaled_level(c):
    # (c R, c S) satisfies (13)-(15) strictly at c γ when (R, S) does at γ (the congruence of
    # design._scaled_pair_controllers), on a singular gridded plant.
    gp = gridded_family((0.0, 0.5, 1.0))
    opt = quiet(rl.lpv.nominal_hinf, gp, radius=None)
    assert opt.verified
    lam = rl.lpv.lmi_max_eigenvalues(gp, c * opt.R, c * opt.S, c * opt.gamma)
    base = rl.lpv.lmi_max_eigenvalues(gp, opt.R, opt.S, opt.gamma)
    assert np.all(lam < 0)
    assert np.all(lam[:-1] <= base[:-1] / c * (1 - 1e-12))  # (13)/(14): at least the old margin
    RS = np.linalg.eigvals(c * opt.R @ (c * opt.S)).real
    assert RS.min() >= c**2 * (1 - 1e-9)  # coupling: c² R S ⪰ c² I


def test_scaled_pair_and_interior_pair_give_the_same_optimum(monkeypatch):
    gp = gridded_family((0.0, 1.0))
    fast = quiet(hinfsyn, gp, backoff=1.05)
    assert "scaled by γ/γ_min" in fast.message and "interior" not in fast.seconds
    monkeypatch.setattr(design, "_STIFF", 0.0)  # no controller passes: the interior pair runs
    slow = quiet(hinfsyn, gp, backoff=1.05)
    assert "interior" in slow.seconds
    assert fast.gamma_min == slow.gamma_min
    assert_verified(fast, gp)
    assert_verified(slow, gp)


def test_size_guard_after_a_failed_riccati_path(monkeypatch):
    # The Riccati path is not guarded (O(n³)); its LMI fallback is, before any LMI work.
    monkeypatch.setattr(riccati, "optimum", lambda plant: "SB10AD refused (simulated)")
    monkeypatch.setattr(rl.limits, "MAX_SECONDS", 1e-6)
    plant = random_plant(2, 3, 2, 1, 2, 1, unstable=True)
    res = hinfsyn(plant)
    assert not res.success and res.status == rl.status.NOT_RUN
    assert "the LMI path is not run" in res.message and "refused before starting" in res.message


def test_the_warnings_advice_works_on_he1():
    plant = rl.lpv.example_plants.compleib("HE1")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = hinfsyn(plant)
    advice = [w for w in caught if issubclass(w.category, rl.problem.InaccurateSolutionWarning)]
    if res.status == rl.status.OPTIMAL_INACCURATE:  # machine-dependent; then advised so
        assert advice and "tol_gap_rel': 1e-8" in str(advice[0].message)
    looser = {"tol_gap_abs": 1e-8, "tol_gap_rel": 1e-8, "tol_feas": 1e-8}
    followed = hinfsyn(plant, solver_options=looser)
    assert_verified(followed, plant)
    assert followed.gamma_min == pytest.approx(HE1_OPTIMUM, rel=1e-2)
