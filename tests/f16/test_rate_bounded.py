"""The optional stage ``rate_bounded`` (``f16-robust reproduce --rate-bounded``) and its pieces.

The pieces are checked on closed forms (a trajectory with known constant rates, a controller
whose rate term is a known multiple of its A_k); the stage end to end on the ``--quick``
settings, resumed from a plain quick run so that only the new stage is computed.
"""

import contextlib
import io
import itertools
import json
import warnings
from types import SimpleNamespace

import numpy as np
import pytest

import robustlmi as rl
from f16.cli import main
from f16.paper.rate_bounded import (
    RATE_MARGIN,
    DesignChoice,
    between_grid_points,
    continuum_summary,
    doublet_rates,
    dropped_rate_term,
    lift_pair,
    lyapunov_basis_functions,
    rate_bounds,
    rho_dependence,
)
from robustlmi.errors import InputError

POINTS = np.array([[160.0, 35.0], [160.0, 45.0], [200.0, 25.0], [200.0, 35.0]])


def test_basis_is_one_and_the_normalised_v_and_alpha():
    lyap = rl.lpv.lyapunov_basis(lyapunov_basis_functions(), [(-1, 1), (-1, 1)], POINTS)
    # the gradients passed lyapunov_basis's finite-difference check; the values by hand
    assert np.allclose(lyap.values, [[1, -1, 0], [1, -1, 1], [1, 1, -1], [1, 1, 0]])
    assert np.allclose(lyap.gradients[0], [[0, 0], [1 / 20, 0], [0, 1 / 10]])


def flight(V0=170.0, vdot=2.0, a0=30.0, adot=4.0, n_t=51, dt=0.02, departed=()):
    """Samples flying V = V0 + vdot t, α = a0 + adot t [deg]; departed ones wildly."""
    t = dt * np.arange(n_t)
    states = np.zeros((n_t, 3, 6))
    for q in range(3):
        states[:, q, 0] = V0 + vdot * t
        states[:, q, 1] = np.radians(a0 + adot * t)
    for q in departed:
        states[:, q, 0] = V0 + 1e3 * t
        states[:, q, 1] = np.radians(a0 + 1e3 * t)
    dep = np.zeros(3, dtype=bool)
    dep[list(departed)] = True
    return SimpleNamespace(t=t, states=states, departed=dep)


def test_rates_of_the_completed_samples_and_the_bounds():
    seen = doublet_rates(flight(departed=(1,)))
    assert seen["V_dot_max"] == pytest.approx(2.0, rel=1e-9)
    assert seen["alpha_dot_max"] == pytest.approx(4.0, rel=1e-9)
    assert (seen["n_completed"], seen["n_samples"]) == (2, 3)
    assert rate_bounds(seen) == [pytest.approx((-2 * RATE_MARGIN, 2 * RATE_MARGIN)),
                                 pytest.approx((-4 * RATE_MARGIN, 4 * RATE_MARGIN))]


def test_no_completed_sample_or_no_rate_is_refused():
    with pytest.raises(InputError, match="departed"):
        doublet_rates(flight(departed=(0, 1, 2)))
    with pytest.raises(InputError, match="V_dot_max"):
        rate_bounds({"V_dot_max": float("nan"), "alpha_dot_max": 1.0})


def test_dropped_rate_term_against_its_closed_form():
    """A_k = −2I, rate_A = (c_V I, c_α I): the dropped term is |V̇ c_V + α̇ c_α| · I."""
    m, nk = len(POINTS), 3
    A = np.repeat(-2.0 * np.eye(nk)[None], m, axis=0)
    B, C = np.ones((m, nk, 4)), np.ones((m, 2, nk))
    rate_A = np.stack([np.stack([0.1 * np.eye(nk), -0.3 * np.eye(nk)])] * m)
    ctrl = rl.lpv.LPVController(POINTS, A, B, C, ("V", "alpha"), rate_A=rate_A)
    out = dropped_rate_term(ctrl, flight(departed=(2,)))
    expect = abs(2.0 * 0.1 + 4.0 * -0.3)
    assert out["term_max"] == pytest.approx(expect, rel=1e-9)
    assert out["ratio_max"] == pytest.approx(expect / 2.0, rel=1e-9)
    assert out["ratio_median"] == pytest.approx(expect / 2.0, rel=1e-9)
    assert out["n_points"] == 50 * 2
    plain = rl.lpv.LPVController(POINTS, A, B, C, ("V", "alpha"))
    with pytest.raises(InputError, match="rate terms"):
        dropped_rate_term(plain, flight())


def _spd(rng, n):
    m = rng.standard_normal((n, n))
    return m @ m.T + n * np.eye(n)


def test_a_lifted_constant_pair_meets_the_rate_bounded_lmis_as_the_constant_pair_does():
    """R(ρ) = R, Ṙ = 0: every rate vertex's (13), (14) equals the constant pair's at that
    point and (15) holds the same at every point (NumPy eigenvalues, the F-16's plant);
    a pair with ρ-dependent coefficients does not repeat across the vertices."""
    from f16.aircraft.lpv_model import lpv_model
    from f16.control.interconnection import weighted_lpv_plant

    pts = POINTS[[0, 2]]
    gp = weighted_lpv_plant(lpv_model(points=pts))
    nx = gp.plants[0].nominal.n_x
    rng = np.random.default_rng(3)
    R, S = _spd(rng, nx), _spd(rng, nx)
    lyap = rl.lpv.lyapunov_basis(lyapunov_basis_functions(), [(-5, 5), (-8, 8)], pts, gp.names)
    Rl, Sl = lift_pair(R, S, lyap.K)
    assert Rl.shape == (3, nx, nx) and np.array_equal(Rl[0], R) and not Rl[1:].any()
    for rho in ([150.0, 20.0], [210.0, 47.0]):  # R(ρ) = R off the grid as well
        f = [fn(np.array(rho)) for fn, _ in lyapunov_basis_functions()]
        np.testing.assert_array_equal(np.tensordot(f, Sl, axes=1), S)
    n_v = 4  # rate vertices
    for d in (-1.0, 0.5):
        const = rl.lpv.lmi_max_eigenvalues(gp, R, S, 30.0, delta=[d])
        lifted = rl.lpv.lmi_max_eigenvalues(gp, Rl, Sl, 30.0, delta=[d], basis=lyap)
        m = len(pts)
        np.testing.assert_allclose(lifted[:2 * m * n_v], np.repeat(const[:2 * m], n_v),
                                   rtol=1e-12)
        np.testing.assert_allclose(lifted[2 * m * n_v:], np.full(m, const[-1]), rtol=1e-12)
    Rv = Rl.copy()
    Rv[1] = 0.1 * _spd(rng, nx)
    varying = rl.lpv.lmi_max_eigenvalues(gp, Rv, Sl, 30.0, delta=[0.0], basis=lyap)
    assert np.ptp(varying[:n_v]) > 0  # the rate term now differs between the vertices


def test_rho_dependence_against_its_closed_form():
    """R_2 = c R_1, R_3 = 0: ‖R(ρ) − R_1‖ / ‖R_1‖ = |c| max_j |V̂_j|; a lifted pair gives 0."""
    rng = np.random.default_rng(5)
    R1, S1 = _spd(rng, 4), _spd(rng, 4)
    R, S = lift_pair(R1, S1, 3)
    dep = rho_dependence(R, S, POINTS)
    assert dep["R_relative_max"] == 0.0 and dep["S_relative_max"] == 0.0
    R[1] = -0.3 * R1
    S[2] = 0.2 * S1
    dep = rho_dependence(R, S, POINTS)
    v_hat = np.abs((POINTS[:, 0] - 180.0) / 20.0).max()
    a_hat = np.abs((POINTS[:, 1] - 35.0) / 10.0).max()
    assert dep["R_relative_max"] == pytest.approx(0.3 * v_hat, rel=1e-12)
    assert dep["S_relative_max"] == pytest.approx(0.2 * a_hat, rel=1e-12)
    assert dep["R_coefficient_norms"][1] == pytest.approx(0.3 * np.linalg.norm(R1, 2))
    with pytest.raises(InputError, match="points"):
        rho_dependence(R, S, POINTS[:, 0])
    with pytest.raises(InputError, match="R must be"):
        rho_dependence(R[:2], S, POINTS)


def _bump(rho):
    """Unstable pole 20 ρ (1 − ρ) on [0, 1] (a cheap plant for verify_continuum)."""
    a = 20.0 * rho[0] * (1.0 - rho[0])
    return rl.lpv.GeneralizedPlant(
        A=[[a, 1.0], [0.0, -1.0]], B1=[[1.0], [0.0]], B2=[[0.0], [1.0]],
        C1=[[1.0, 0.0], [0.0, 0.0]], C2=[[1.0, 1.0]], D11=[[0.0], [0.0]], D12=[[0.0], [1.0]],
        D21=[[1.0]], D22=[[0.0]])


def test_continuum_summary_is_the_checks_numbers_as_json():
    """The stage's record of verify_continuum: its probabilities, worst sample and the
    weak points' violations, counted from the check's own flags, strict JSON."""
    from f16.driver import to_json

    plant = rl.lpv.ParametricPlant(_bump, [[0.0, 1.0]], names=("r",))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        design = rl.lpv.hinfsyn(plant, grid=np.linspace(0.0, 1.0, 3)[:, None])
    chk = rl.lpv.verify_continuum(design, plant, 40, rng=1)
    out = continuum_summary(chk)
    assert json.loads(json.dumps(to_json(out), allow_nan=False))["n"] == 40
    for k, v in chk.probability.items():
        assert out["probability"][k]["p"] == v.p
        assert out["probability"][k]["low"] <= v.p <= out["probability"][k]["high"]
        assert v.p == pytest.approx(np.mean(chk.holds[k]))
    assert out["worst"]["rho"] == list(chk.samples["rho"][chk.worst["index"]])
    assert out["weak_points"]["n"] == chk.points["rho"].shape[0]
    assert out["weak_points"]["violating"]["all"] == int(np.sum(~chk.points["holds"]["all"]))
    assert out["status"] == chk.status and out["success"] == chk.success


def test_a_stored_stage_from_before_the_design_choice_is_recomputed():
    """Without ``design_choice`` and ``gamma_constant`` the stored stage is an older
    version's (`OlderStageError`: the driver recomputes it); with them it loads."""
    from f16.driver.store import OlderStageError
    from f16.paper.records import RateBoundedStage

    new = {"basis": ["1"], "rate_bounds": [[-1.0, 1.0]], "rate_margin": 2.0, "rates_seen": {},
           "rates_source": "s", "gamma_nominal_constant": 1.0, "gamma_factor": 1.2,
           "success": False, "nominal": {"status": "solver_error"}, "gamma_constant": 1.2,
           "design_choice": DesignChoice().as_dict(), "failed": "nominal"}
    assert RateBoundedStage.from_json(new).design_choice["start"] == DesignChoice().start
    old = {k: v for k, v in new.items() if k not in ("design_choice", "gamma_constant")}
    with pytest.raises(OlderStageError, match="design_choice"):
        RateBoundedStage.from_json(old)


def test_lift_and_choice_refuse_bad_input():
    with pytest.raises(InputError, match="square"):
        lift_pair(np.eye(3), np.eye(2), 3)
    with pytest.raises(InputError, match="K must be"):
        lift_pair(np.eye(2), np.eye(2), 0)
    with pytest.raises(InputError, match="gamma_level"):
        DesignChoice(gamma_level="lower")
    with pytest.raises(InputError, match="start"):
        DesignChoice(start="anywhere")
    assert not DesignChoice("constant", "constant_nominal").needs_nominal
    assert DesignChoice("own", "constant_nominal").needs_nominal
    assert DesignChoice("constant", "nominal").needs_nominal
    words = DesignChoice("own", "nominal").as_dict()
    assert words["gamma_level"] == "own" and "rate-bounded nominal" in words["start_words"]


# ------------------------------------------------------------------------ end to end
def test_between_grid_points_against_the_public_closed_loop(hand_controller):
    """Cell centres of the controller's grid; the norms and poles of each frozen loop equal
    those of `robustlmi.lpv.closed_loop` of the plant trimmed there (an independent
    path: the controller interpolated by LPVController itself)."""
    from f16.aircraft.lpv_model import lpv_model
    from f16.control.interconnection import weighted_lpv_plant

    k = hand_controller()
    out = between_grid_points({"hand": k}, deltas=(-1.0, 1.0))
    np.testing.assert_array_equal(out["points"], k.cell_centres())
    assert out["hand"]["norms"].shape == (len(out["points"]), 2)
    gp = weighted_lpv_plant(lpv_model(points=out["points"][:2]))
    worst_pole = -np.inf
    for i, plant in enumerate(gp.plants):
        for j, d in enumerate((-1.0, 1.0)):
            cl = rl.lpv.closed_loop(plant.at([d]), k, out["points"][i])
            worst_pole = max(worst_pole, float(np.max(np.linalg.eigvals(cl.A).real)))
            norm = rl.lpv.hinf_norm(cl.A, cl.B, cl.C, cl.D)
            assert out["hand"]["norms"][i, j] == pytest.approx(norm, rel=1e-9)
    assert out["hand"]["pole_real_max"] >= worst_pole - 1e-12
    assert out["hand"]["worst"] == out["hand"]["norms"].max()


def _reject(token):
    raise ValueError(f"report.json holds {token}, which is not JSON")


def _run(out, *flags):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["reproduce", "--quick", "--out", str(out), "--no-progress", *flags]) == 0
    report = json.loads((out / "report.json").read_text(), parse_constant=_reject)
    return report, (out / "report.md").read_text(), err.getvalue()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("rate_bounded")
    plain = _run(out)
    rated = _run(out, "--rate-bounded", "--resume")
    return plain, rated


SECTION = "## Extra: constant vs parameter-dependent (rate-bounded) Lyapunov functions"


@pytest.mark.slow
def test_stage_runs_only_on_request_and_reuses_the_other_stages(runs):
    (plain, plain_md, _), (rated, rated_md, err) = runs
    assert "rate_bounded" not in plain and "rate_bounded" not in plain["stages"]
    assert SECTION not in plain_md and SECTION in rated_md
    assert rated["reused_stages"] == [s for s in plain["reused_stages"] + list(plain["stages"])
                                      if s in rated["reused_stages"]]
    assert "rate_bounded" in rated["stages"] and not rated["stages"]["rate_bounded"]["reused"]
    assert "stage rate_bounded: done in" in err
    for key in ("ellipsoid", "probability", "simulation", "controllers"):
        assert rated[key] == plain[key]  # the other stages are those of the plain run


@pytest.mark.slow
def test_stage_numbers_hang_together(runs):
    (_, _, _), (rated, md, _) = runs
    rb, cfg = rated["rate_bounded"], rated["config"]
    seen = rated["simulation"]["controllers"]["robust"]["rates"]
    its = rb["rate_iterations"]
    v, a = RATE_MARGIN * seen["V_dot_max"], RATE_MARGIN * seen["alpha_dot_max"]
    assert its[0]["rate_bounds"] == [[-v, v], [-a, a]]  # from the simulation stage
    for prev, nxt in itertools.pairwise(its):  # each next design: its predecessor's flights
        assert nxt["rate_bounds"] == prev["next_bounds"]
    own = rb["rates_seen"]
    v, a = RATE_MARGIN * own["V_dot_max"], RATE_MARGIN * own["alpha_dot_max"]
    assert rb["rate_bounds"] == [[-v, v], [-a, a]]
    nom, choice = rb["nominal"], rb["design_choice"]
    assert choice == DesignChoice(choice["gamma_level"], choice["start"]).as_dict()
    if DesignChoice(choice["gamma_level"], choice["start"]).needs_nominal:
        assert nom["status"] in ("optimal", "optimal_inaccurate") and nom["verified"]
    assert rb["gamma_constant"] == rated["controllers"]["robust"]["gamma"]
    if choice["gamma_level"] == "own":
        assert rb["gamma_design"] == pytest.approx(cfg["gamma_factor"] * nom["gamma"], rel=1e-12)
    else:  # like for like: the constant robust design's γ
        assert rb["gamma_design"] == rb["gamma_constant"]
    dep = rb["rho_dependence"]
    assert 0 <= dep["R_relative_max"] and 0 <= dep["S_relative_max"]
    assert rb["ellipsoid"]["moved"] > 0  # Algorithm 1 did not return its start
    assert rb["n"] == 3 * rated["n"]  # K (n_x² + n_x), K = 3
    assert rb["p13_15"]["n"] == rated["probability"]["robust"]["n"] == cfg["n_mc"]
    if rb["success"]:
        assert rb["p20"]["n"] == cfg["n_mc"]
        assert rb["p20_blocks"] == len(rb["grid_points"]) * 4  # every point and rate vertex
        assert rb["refinement"][-1]["n_points"] == len(rb["grid_points"])
        assert rb["p20_at_zero_max_eigenvalue"] < 0  # the controller meets (20) at Δ = 0
        fr = rb["frozen"]
        assert fr["worst"] == max(max(row) for row in fr["norms"])
        assert fr["all_below_gamma"] == (fr["worst"] <= rb["gamma_design"])
        assert rb["simulation"]["n_samples"] == rated["simulation"]["n_samples"]
        assert rb["dropped_rate_term"]["ratio_max"] >= rb["dropped_rate_term"]["ratio_median"]
        btw = rb["between"]
        assert len(btw["points"]) > 0 and set(btw) >= {"constant", "rate_bounded"}
        # evaluated at ρ (and from the plant table, as flown) the frozen loops hold between
        # the points where the interpolated grid matrices lose them
        assert btw["rate_bounded"]["pole_real_max"] < 0
        assert btw["rate_bounded_table"]["pole_real_max"] < 0
        acc = rb["table_accuracy"]["cell_centres"]
        assert acc["n"] >= len(btw["points"])  # the refined grid's cells: at least as many
        assert acc["controller_rel_max"] < 1e-3
        assert rb["simulation_frozen"]["n_samples"] == rb["simulation"]["n_samples"]
        assert "between the grid points" in md
        assert f"{rb['gamma_design']:.4f}" in md
    assert "ρ̇ = 0" in md

