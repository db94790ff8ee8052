"""Parameter-dependent Lyapunov functions with rate bounds in rl.lpv.hinfsyn and lpvnorm.

The test plant turns a fixed 2-state plant by a rotation T(ρ) of its state: every frozen
plant is the same up to a state transformation, so the frozen (LTI) optimum is one number,
and ``X(ρ) = T(ρ) X₀ T(ρ)ᵀ`` lies in the span of the basis {1, cos 2ρ, sin 2ρ}. As the
rate bounds shrink, the rate-bounded optimum must fall to the LTI optimum; as they grow,
it must rise to the constant-Lyapunov optimum. Every controller is checked by an
independent closed-loop H∞ norm at the grid points and by the closed-loop bounded-real
LMI with its own P(ρ) and Ṗ from finite differences of the basis.
"""


import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from lpv_helpers import quiet

import robustlmi as rl
from robustlmi.lpv import (
    GeneralizedPlant,
    GriddedPlant,
    closed_loop_matrices,
    coupling_factors,
    gridded_closed_loops,
    hinf_norm,
    hinfsyn,
    lmi_max_eigenvalues,
    lpvnorm,
    lyapunov_basis,
    nominal_hinf,
    synthesize_controller,
)

A0 = np.array([[0.5, 2.0], [0.0, -1.0]])
B10, B20 = np.array([[1.0], [0.0]]), np.array([[0.0], [1.0]])
C10, C20 = np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[1.0, 1.0]])
POINTS = np.linspace(0.0, 0.6, 4)


def rotation(r):
    c, s = np.cos(r), np.sin(r)
    return np.array([[c, -s], [s, c]])


def turned_plant(r: float) -> GeneralizedPlant:
    T = rotation(r)
    return GeneralizedPlant(
        A=T @ A0 @ T.T,
        B1=T @ B10,
        B2=T @ B20,
        C1=C10 @ T.T,
        C2=C20 @ T.T,
        D11=np.zeros((2, 1)),
        D12=np.array([[0.0], [1.0]]),
        D21=np.array([[1.0]]),
        D22=np.zeros((1, 1)),
    )


GP = GriddedPlant(POINTS.reshape(-1, 1), [turned_plant(r) for r in POINTS], names=("rho",))


def harmonic(k: int, phase: str):
    """cos(kρ) or sin(kρ) with its gradient."""
    if k == 0:
        return (lambda r: 1.0, lambda r: np.zeros(1))
    if phase == "cos":
        return (lambda r: np.cos(k * r[0]), lambda r: np.array([-k * np.sin(k * r[0])]))
    return (lambda r: np.sin(k * r[0]), lambda r: np.array([k * np.cos(k * r[0])]))


BASIS = [harmonic(0, "cos"), harmonic(2, "cos"), harmonic(2, "sin")]
RATES = [(-0.5, 2.0)]  # not symmetric: a sign error in ±ρ̇ terms would not cancel


@pytest.fixture(scope="module")
def constant():
    return quiet(hinfsyn, GP)


@pytest.fixture(scope="module")
def lti():
    return quiet(hinfsyn, turned_plant(0.0)).gamma_min


@pytest.fixture(scope="module")
def rate_one():
    return quiet(hinfsyn, GP, basis=BASIS, rate_bounds=RATES)


def min_gamma(basis, nu):
    lyap = lyapunov_basis(basis, [(-nu, nu)], GP.points)
    return quiet(nominal_hinf, GP, radius=None, basis=lyap)


def test_basis_one_without_rates_is_the_constant_design(constant):
    one = quiet(hinfsyn, GP, basis=[harmonic(0, "cos")])
    assert constant.success and one.success
    assert one.gamma_min == pytest.approx(constant.gamma_min, rel=1e-8)
    assert one.R.shape == (1, 2, 2)
    assert not one.controller.has_rate_terms


def test_rates_to_zero_reach_the_frozen_optimum(lti):
    res = min_gamma(BASIS, 1e-4)
    assert res.success and res.verified, res.message
    assert lti * (1 - 1e-6) <= res.gamma <= lti * (1 + 1e-3)


def test_rates_to_infinity_reach_the_constant_optimum(constant, lti):
    res = min_gamma(BASIS, 1e4)
    assert res.success and res.verified, res.message
    assert constant.gamma_min > 1.5 * lti  # the constant pair is conservative here
    assert res.gamma <= constant.gamma_min * (1 + 1e-6)
    assert res.gamma == pytest.approx(constant.gamma_min, rel=1e-4)


@given(nu=st.floats(0.05, 20.0), shrink=st.floats(0.1, 0.9))
@settings(
    max_examples=2,
    deadline=None,
    derandomize=True,
    phases=(Phase.explicit, Phase.reuse, Phase.generate),
    suppress_health_check=[HealthCheck.too_slow],
)
def test_richer_basis_or_slower_rates_never_raise_gamma(nu, shrink):
    full = min_gamma(BASIS, nu)
    fewer = min_gamma(BASIS[:2], nu)
    slower = min_gamma(BASIS, shrink * nu)
    assert full.success and fewer.success and slower.success
    assert full.gamma <= fewer.gamma * (1 + 1e-6)
    assert slower.gamma <= full.gamma * (1 + 1e-6)


def test_frozen_loops_meet_gamma(rate_one, constant, lti):
    res = rate_one
    assert res.success and res.verified, res.message
    assert lti < res.gamma_min < constant.gamma_min
    assert res.controller.has_rate_terms
    for j, plant in enumerate(GP.nominal()):
        K = res.controller.statespace(POINTS[j], rate=[0.0])
        cl = closed_loop_matrices(plant, K.A, K.B, K.C, K.D)
        assert hinf_norm(cl.A, cl.B, cl.C, cl.D) <= res.gamma * (1 + 1e-3)
    # between grid points the frozen norm is reported, not asserted
    mid = 0.5 * (POINTS[0] + POINTS[1])
    K = res.controller.statespace(mid)
    cl = closed_loop_matrices(turned_plant(mid), K.A, K.B, K.C, K.D)
    print("frozen norm between grid points:", hinf_norm(cl.A, cl.B, cl.C, cl.D), res.gamma)


def test_rate_term_enters_a_k_only(rate_one):
    ctrl = rate_one.controller
    A0k, B0k, C0k, D0k = ctrl.evaluate(POINTS[1], feedthrough=True)
    A1k, B1k, C1k, D1k = ctrl.evaluate(POINTS[1], feedthrough=True, rate=[0.7])
    assert np.allclose(A1k, A0k + 0.7 * ctrl.rate_A[1, 0])
    assert np.array_equal(B1k, B0k) and np.array_equal(C1k, C0k) and np.array_equal(D1k, D0k)


def closed_loop_P(lyap, R, S, M, rho):
    """P(ρ) = [[S, N], [Nᵀ, -Nᵀ R M⁻ᵀ]] with N = (M⁻¹ (I - R S))ᵀ, from the basis functions."""
    f, _ = lyap.evaluate(rho)
    Rr, Sr = np.einsum("k,kab->ab", f, R), np.einsum("k,kab->ab", f, S)
    Nt = np.linalg.solve(M, np.eye(Rr.shape[0]) - Rr @ Sr)
    P22 = -Nt @ Rr @ np.linalg.inv(M).T
    return np.block([[Sr, Nt.T], [Nt, 0.5 * (P22 + P22.T)]])


def rate_certificate(gp, ctrl, R, S, gamma, lyap, rates, h=1e-6) -> float:
    """Largest eigenvalue of A_clᵀP + P A_cl + Ṗ (bounded-real form (20)) over the grid points
    and the rate vertices, P(ρ) from `closed_loop_P` with the controller's constant M,
    Ṗ by central differences of the basis functions, A_k(ρ, ρ̇) at each vertex."""
    M = coupling_factors(lyap.mean(R), lyap.mean(S)).M
    worst = -np.inf
    for j, plant in enumerate(gp.nominal()):
        rho = gp.points[j]
        P = closed_loop_P(lyap, R, S, M, rho)
        dP = (closed_loop_P(lyap, R, S, M, rho + h) - closed_loop_P(lyap, R, S, M, rho - h)) / (
            2 * h
        )
        for v in rates[0]:
            Ak, Bk, Ck, Dk = ctrl.evaluate(rho, feedthrough=True, rate=[v])
            L = rl.lpv.lmi20(closed_loop_matrices(plant, Ak, Bk, Ck, Dk), P, gamma)
            worst = max(worst, np.linalg.eigvalsh(L + np.pad(v * dP, (0, L.shape[0] - len(P))))[-1])
    return worst


def test_closed_loop_certificate_with_finite_difference_rates(rate_one):
    """A_clᵀP + P A_cl + Ṗ with Ṗ from finite differences of the basis: (20) at every vertex."""
    lyap = lyapunov_basis(BASIS, RATES, GP.points)
    R, S, gamma = rate_one.R, rate_one.S, rate_one.gamma
    assert np.all(lmi_max_eigenvalues(GP, R, S, gamma, basis=lyap) < 0)
    ctrl = quiet(synthesize_controller, GP, R, S, gamma, basis=lyap)  # plant coordinates
    M = coupling_factors(lyap.mean(R), lyap.mean(S)).M  # the M the docstring names
    h = 1e-6
    worst, worst_frozen_ctrl = -np.inf, -np.inf
    for j, plant in enumerate(GP.nominal()):
        rho = POINTS[j : j + 1]
        P = closed_loop_P(lyap, R, S, M, rho)
        assert np.linalg.eigvalsh(P)[0] > 0
        dP = (closed_loop_P(lyap, R, S, M, rho + h) - closed_loop_P(lyap, R, S, M, rho - h)) / (
            2 * h
        )
        for v in RATES[0]:
            for with_rate, record in ((True, "rate"), (False, "frozen")):
                Ak, Bk, Ck, Dk = ctrl.evaluate(
                    rho, feedthrough=True, rate=[v] if with_rate else None
                )
                cl = closed_loop_matrices(plant, Ak, Bk, Ck, Dk)
                L = rl.lpv.lmi20(cl, P, gamma)
                lam = np.linalg.eigvalsh(L + np.pad(v * dP, (0, L.shape[0] - 4)))[-1]
                if record == "rate":
                    worst = max(worst, lam)
                else:
                    worst_frozen_ctrl = max(worst_frozen_ctrl, lam)
    assert worst < 0
    assert worst_frozen_ctrl > 0  # without the ρ̇ term of A_k the certificate breaks


def test_lpvnorm_brackets_the_designed_loop(rate_one):
    loops = gridded_closed_loops(GP, rate_one.controller)
    # the design's closed-loop P(ρ) is cubic in the basis: harmonics up to 6ρ span it
    rich = [harmonic(0, "cos")] + [harmonic(k, ph) for k in (2, 4, 6) for ph in ("cos", "sin")]
    res = quiet(lpvnorm, loops, GP.points, basis=rich, rate_bounds=RATES)
    assert res.success, res.message
    assert np.all(res.lmi_max_eigenvalues < 0)
    assert res.frozen_norms.max() <= res.gamma * (1 + 1e-6)
    assert res.gamma <= rate_one.gamma * (1 + 1e-4)
    assert np.allclose(res.frozen_norms, rate_one.closed_loop_norms, rtol=1e-6)


def test_lpvnorm_constant_p_of_a_constant_design(constant):
    loops = [
        closed_loop_matrices(p, *constant.controller.evaluate(POINTS[j], feedthrough=True))
        for j, p in enumerate(GP.nominal())
    ]
    res = quiet(lpvnorm, loops)
    assert res.success, res.message
    assert constant.closed_loop_norms.max() <= res.gamma * (1 + 1e-6)
    assert res.gamma <= constant.gamma * (1 + 1e-4)


def test_gradients_are_checked_against_finite_differences():
    lyap = lyapunov_basis(BASIS, [(-2.0, 1.0)], GP.points)
    h = 1e-6
    for j, rho in enumerate(GP.points):
        for k, (f, _) in enumerate(BASIS):
            fd = (f(rho + h) - f(rho - h)) / (2 * h)
            assert lyap.gradients[j, k, 0] == pytest.approx(fd, rel=1e-6, abs=1e-8)
    # the LMI's rate term is Σ ρ̇ ∂R/∂ρ: equal to the finite difference of R(ρ) along ρ̇
    Rk = np.random.default_rng(0).standard_normal((3, 2, 2))
    for j, rho in enumerate(GP.points):
        f_up, _ = lyap.evaluate(rho + h)
        f_dn, _ = lyap.evaluate(rho - h)
        fd = np.einsum("k,kab->ab", (f_up - f_dn) / (2 * h), Rk)
        assert np.allclose(lyap.derivative(Rk, j, [1.0]), fd, atol=1e-7)
    assert {tuple(v) for v in lyap.rate_vertices()} == {(-2.0,), (1.0,)}
    wrong = [BASIS[0], (BASIS[1][0], lambda r: np.array([2 * np.sin(2 * r[0])]))]
    with pytest.raises(rl.InputError, match=r"basis\[1\] gradient_fn disagrees"):
        lyapunov_basis(wrong, [(-1.0, 1.0)], GP.points)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"basis": BASIS}, "rate_bounds must be given"),
        ({"basis": BASIS, "rate_bounds": [(-1.0, 1.0), (0.0, 1.0)]}, r"shape \(1, 2\)"),
        ({"basis": BASIS, "rate_bounds": [(0.5, 1.0)]}, "low <= 0 <= high"),
        ({"basis": BASIS, "rate_bounds": [(-np.inf, 1.0)]}, "finite"),
        ({"basis": "1"}, "sequence of"),
        ({"basis": [lambda r: 1.0]}, r"basis\[0\] must be a pair"),
        ({"basis": [(lambda r: [1.0, 2.0], lambda r: np.zeros(1))]}, "one finite number"),
        ({"basis": [(lambda r: 1.0, lambda r: np.zeros(2))]}, "1 finite numbers"),
        ({"rate_bounds": "fast"}, "rate_bounds must be one"),
    ],
)
def test_bad_basis_and_rate_bounds_are_refused(kwargs, match):
    with pytest.raises(rl.InputError, match=match):
        hinfsyn(GP, **kwargs)


def test_controller_rate_argument_is_checked(rate_one):
    with pytest.raises(rl.InputError, match="rate must have 1 entries"):
        rate_one.controller.statespace(POINTS[0], rate=[0.0, 1.0])


def tutorial_interconnection(rho: float):
    """LPVTools' ``sysic`` of "Synthesis for gridded LPV systems", rebuilt with python-control.

    ``G`` with inputs (f, u), weights W_p = I, W_n = 10 (s + 10)/(s + 1000) I, W_f = 1,
    W_u = I/280, W_r = 20/(s + 0.2) I; inputs ``[df; dr(2); dn(2); u(2)]``, outputs
    ``[Wu; Wp; G - Wr + Wn]``; states in sysic's order: G, W_n, W_r.
    """
    ct = pytest.importorskip("control")
    c, s = np.cos(rho), np.sin(rho)

    def two(name):
        return [f"{name}[0]", f"{name}[1]"]

    A = [[0.75, 2, c, s], [0, 0.5, -s, c], [0, 0, -10, 0], [0, 0, 0, -10]]
    B = [[0, 0, 0], [3, 0, 0], [0, 10, 0], [0, 0, 10]]
    G = ct.ss(A, B, np.eye(4)[:2], 0, inputs=["f", "u[0]", "u[1]"], outputs=two("v"), name="G")

    def weight(tf, inputs, outputs, name):
        pair = ct.append(ct.ss(tf), ct.ss(tf))
        return ct.ss(pair, inputs=two(inputs), outputs=two(outputs), name=name)

    Wn = weight(10 * ct.tf([1, 10], [1, 1000]), "dn", "wn", "Wn")
    Wr = weight(ct.tf(20, [1, 0.2]), "dr", "wr", "Wr")
    Wf = ct.ss([], [], [], [[1.0]], inputs=["df"], outputs=["f"], name="Wf")
    Wu = ct.ss([], [], [], np.eye(2) / 280, inputs=two("u"), outputs=two("zu"), name="Wu")
    Wp = ct.ss([], [], [], np.eye(2), inputs=two("ep"), outputs=two("zp"), name="Wp")
    ep = ct.summing_junction(inputs=["v", "-wr"], outputs="ep", dimension=2, name="ep")
    y = ct.summing_junction(inputs=["v", "-wr", "wn"], outputs="y", dimension=2, name="y")
    return ct.interconnect(
        [G, Wn, Wr, Wf, Wu, Wp, ep, y],
        inplist=["df", "dr[0]", "dr[1]", "dn[0]", "dn[1]", "u[0]", "u[1]"],
        outlist=["zu[0]", "zu[1]", "zp[0]", "zp[1]", "y[0]", "y[1]"],
    )


@pytest.mark.parametrize("rho", [-np.pi, -1.0, 0.3, 2.0])
def test_rotation_plant_is_the_tutorial_interconnection(rho):
    """Same matrices up to the order and scaling of the filter states; same transfer matrix."""
    from robustlmi.lpv import example_plants as ex

    H = tutorial_interconnection(rho)
    P = ex.rotation_plant(rho).to_statespace()
    assert (H.nstates, H.ninputs, H.noutputs) == (P.nstates, P.ninputs, P.noutputs) == (8, 7, 6)
    order = [0, 1, 2, 3, 6, 7, 4, 5]  # sysic's (G, W_n, W_r) -> (G, W_r, W_n)
    Ah, Bh, Ch = H.A[np.ix_(order, order)], H.B[order], H.C[:, order]
    assert np.array_equal(Ah[:4], P.A[:4]) and np.array_equal(Bh[:4], P.B[:4])  # G itself
    # each filter state is driven by one input: its B entry fixes the scaling x = t x_h
    t = np.ones(8)
    for i in range(4, 8):
        (j,) = np.flatnonzero(P.B[i])
        t[i] = P.B[i, j] / Bh[i, j]
    assert np.allclose(np.diag(t) @ Ah @ np.diag(1 / t), P.A, rtol=1e-12, atol=1e-12)
    assert np.allclose(np.diag(t) @ Bh, P.B, rtol=1e-12, atol=1e-12)
    assert np.allclose(Ch @ np.diag(1 / t), P.C, rtol=1e-12, atol=1e-9)
    assert np.array_equal(H.D, P.D)
    s = 1j * np.logspace(-3, 4, 15)
    assert np.allclose(H(s), P(s), rtol=1e-10, atol=1e-10)


@pytest.mark.slow
def test_lpvtools_rotation_example():
    """LPVTools' "Synthesis for gridded LPV systems" (Wu et al. 1996): 7 points, |ρ̇| <= 5.

    LPVTools prints the back-off level 0.9250 (``lpvsyn`` with BackOffFactor 1.02, LMI Lab
    at 1e-2 relative accuracy); ``hinfsyn`` at ``backoff=1.02`` must land within 3 % of it.
    ``lpvnorm`` then bounds the designed LPV loop for |ρ̇| <= 5 between its largest frozen
    norm and γ.
    """
    from robustlmi.lpv import example_plants as ex

    gp = ex.rotation_gridded()
    res = quiet(
        hinfsyn,
        gp,
        basis=list(ex.ROTATION_BASIS),
        rate_bounds=ex.ROTATION_RATE_BOUNDS,
        backoff=1.02,
        method="formulas",  # closed form: rebuilt on 37 points below
    )
    assert res.success and res.verified, res.message
    frozen_optimum = ex.REFERENCE_GAMMA["ROT"][0]  # the same at every ρ
    assert res.gamma_min >= frozen_optimum * (1 - 1e-6)
    assert res.closed_loop_norms.max() <= res.gamma * (1 + 1e-3)
    published = ex.ROTATION_PUBLISHED_GAMMA
    assert abs(res.gamma / published - 1) <= 0.03  # the criterion
    print(
        f"rotation example: γ_min {res.gamma_min:.6f} (LPVTools' ≈ {published / 1.02:.4f}), "
        f"γ {res.gamma:.6f} vs published {published} ({res.gamma / published - 1:+.2%})"
    )
    # The designed LPV loop for |ρ̇| <= 5: its own P(ρ) (M constant, N(ρ)) certifies γ at
    # every grid point and rate vertex — checked in the coordinates hinfsyn built the
    # controller in (the same loop, conditioned: poles 0.2 to 10⁵ rad/s in the plant's).
    assert res.method == "formulas"
    cond = res.conditioning
    gp_c = cond.gridded(gp)
    R_c, S_c = cond.pair_to_conditioned(res.R, res.S)
    g_c = cond.gamma_to_conditioned(res.gamma)
    lyap = lyapunov_basis(list(ex.ROTATION_BASIS), ex.ROTATION_RATE_BOUNDS, gp.points)
    ctrl_c = synthesize_controller(gp_c, R_c, S_c, g_c, basis=lyap, method="formulas")
    assert rate_certificate(gp_c, ctrl_c, R_c, S_c, g_c, lyap, ex.ROTATION_RATE_BOUNDS) < 0
    # lpvnorm's own search (a P(ρ) on the harmonics up to 3ρ, which contain the design's
    # P: a trigonometric polynomial of degree 3) is bracketed below by the frozen norms
    loops = gridded_closed_loops(gp, res.controller, state_transform=cond.T)
    rich = [harmonic(0, "cos")] + [harmonic(k, ph) for k in (1, 2, 3) for ph in ("cos", "sin")]
    bound = quiet(lpvnorm, loops, gp.points, basis=rich, rate_bounds=ex.ROTATION_RATE_BOUNDS)
    assert bound.success, bound.message
    assert np.all(bound.lmi_max_eigenvalues < 0)
    assert np.allclose(bound.frozen_norms, res.closed_loop_norms, rtol=1e-6)
    assert bound.frozen_norms.max() <= bound.gamma
    print(f"lpvnorm bound {bound.gamma:.6f} ({bound.status}); largest frozen norm "
          f"{bound.frozen_norms.max():.6f}")
    # the controller built from the same design on 37 points stays stable between them
    fine = np.linspace(-np.pi, np.pi, 37)
    gp_f = ex.rotation_gridded(fine)
    lyap_f = lyapunov_basis(list(ex.ROTATION_BASIS), ex.ROTATION_RATE_BOUNDS, gp_f.points)
    k_f = synthesize_controller(gp_f, res.R, res.S, res.gamma, basis=lyap_f, method="formulas")
    mids = 0.5 * (fine[1:] + fine[:-1])
    poles = [np.linalg.eigvals(rl.lpv.closed_loop(ex.rotation_plant(r), k_f, [r]).A).real.max()
             for r in mids]
    assert max(poles) < 0, max(poles)


def test_gridded_closed_loops_state_transform_keeps_the_loop(rate_one):
    """x = T x̃ in the plant's states: the same loop in coordinates (x̃, x_k), at any ρ̇."""
    ctrl = rate_one.controller
    T = np.array([[2.0, 1.0], [0.0, -0.5]])
    plain = gridded_closed_loops(GP, ctrl)
    moved = gridded_closed_loops(GP, ctrl, state_transform=T)
    for a, b in zip(plain, moved, strict=True):
        la, lb = a([0.7]), b([0.7])
        Tb = np.block([[T, np.zeros((2, 2))], [np.zeros((2, 2)), np.eye(2)]])
        assert np.allclose(Tb @ lb.A, la.A @ Tb) and np.allclose(Tb @ lb.B, la.B)
        assert np.allclose(lb.C, la.C @ Tb) and np.array_equal(lb.D, la.D)
    with pytest.raises(rl.InputError, match=r"state_transform must be .* \(2, 2\)"):
        gridded_closed_loops(GP, ctrl, state_transform=np.zeros((2, 2)))
    with pytest.raises(rl.InputError, match="shape"):
        gridded_closed_loops(GP, ctrl, state_transform=np.eye(3))


def uncertain_gp():
    """The turned plant with a ±10 % uncertain A(1, 1) entry (in the rotated frame)."""
    plants = []
    for r in POINTS:
        T = rotation(r)
        dA = T @ np.array([[0.05, 0.0], [0.0, 0.0]]) @ T.T
        plants.append(rl.lpv.UncertainPlant(turned_plant(r), [{"A": dA}]))
    return GriddedPlant(POINTS.reshape(-1, 1), plants, names=("rho",))


def test_randomized_problem_with_a_basis():
    gp = uncertain_gp()
    lyap = lyapunov_basis(BASIS, RATES, gp.points)
    nom = quiet(nominal_hinf, gp, radius=None, basis=lyap)
    assert nom.success and nom.R.shape == (3, 2, 2)
    gamma = 1.3 * nom.gamma
    rob = rl.lpv.robust_hinf_problem(gp, gamma, rl.Uniform(-1, 1), basis=BASIS, rate_bounds=RATES)
    assert rob.n == 3 * (2 * 2 + 2)  # K (n_x² + n_x)
    const = rl.lpv.robust_hinf_problem(gp, gamma, rl.Uniform(-1, 1))
    assert const.n == 2 * 2 + 2
    aff = rob.problem.compile()
    x0 = rob.x0(nom)
    R, S = rob.unpack(x0)
    assert np.allclose(R, nom.R) and np.allclose(S, nom.S)
    compiled = aff.block_max_eigenvalues(x0, np.zeros((1, 1)))
    assert np.all(compiled < 0)
    # the compiled blocks are the NumPy check's numbers (the coupling's sign aside)
    own = lmi_max_eigenvalues(gp, nom.R, nom.S, gamma, basis=lyap)
    n_coupling = gp.n_points
    assert np.allclose(own[:-n_coupling], np.ravel(compiled)[:-n_coupling], rtol=1e-6, atol=1e-9)
    res = rl.ellipsoid(aff, x0, 1e3, eps=0.05, delta=1e-3, mu=1e-12, rng=0)
    assert res.status == "feasible", res.message
    assert rl.probability_of_feasibility(aff, res.x, 2_000, rng=1).p >= 0.95


def test_iosystem_takes_the_rates(rate_one):
    pytest.importorskip("control")
    ctrl = rate_one.controller
    ios = ctrl.iosystem()
    assert ios.input_labels == ["y[0]", "rho", "rho_dot"]
    x = np.array([0.3, -0.2])
    u = np.array([0.7, POINTS[2], 1.5])  # y, ρ, ρ̇
    Ak, Bk, _, _ = ctrl.evaluate(POINTS[2], feedthrough=True, rate=[1.5])
    assert np.allclose(ios.updfcn(0.0, x, u, {}), Ak @ x + Bk @ u[:1])
    loop = rl.lpv.closed_loop(GP.plants[2].nominal, ctrl, POINTS[2], rate=[1.5])
    assert np.allclose(
        loop.A,
        closed_loop_matrices(
            GP.nominal()[2], *ctrl.evaluate(POINTS[2], feedthrough=True, rate=[1.5])
        ).A,
    )


def test_singular_plant_with_feedthrough():
    """D12 = 0 (an unpenalised control) and D11 ≠ 0: the same LMI builders, verified loops."""

    def singular(r):
        p = turned_plant(r)
        C1 = np.array([[1.0, 0.0], [0.0, 0.3]]) @ rotation(r).T
        return p.replace(D12=np.zeros((2, 1)), D11=np.array([[0.2], [0.0]]), C1=C1)

    gp = GriddedPlant(POINTS.reshape(-1, 1), [singular(r) for r in POINTS])
    res = quiet(hinfsyn, gp, basis=BASIS, rate_bounds=RATES)
    assert res.success and res.verified, res.message
    lti = quiet(hinfsyn, singular(0.0)).gamma_min
    assert res.gamma_min >= max(0.2, lti) * (1 - 1e-6)  # ‖D11‖ and the frozen optimum
    assert res.gamma_min <= quiet(hinfsyn, gp).gamma_min * (1 + 1e-6)
    for j, plant in enumerate(gp.nominal()):
        K = res.controller.statespace(POINTS[j])
        cl = closed_loop_matrices(plant, K.A, K.B, K.C, K.D)
        assert hinf_norm(cl.A, cl.B, cl.C, cl.D) <= res.gamma * (1 + 1e-3)


# --------------------------------------------------- (20) with the design's own P(ρ) and Ṗ
def lmi20_flags(problem, deltas):
    """Per Δ: does every block of an lmi20_problem hold (its compiled test)."""
    return problem.compile().feasible(np.empty(0), np.asarray(deltas).reshape(-1, 1))


def test_lmi20_with_the_constant_basis_is_the_constant_p20():
    """basis = {1} without rates takes the parameter-dependent route (M from the grid
    average, N = (M⁻¹(I − RS))ᵀ, Ṗ = 0) and must give the constant (20)'s answer."""
    gp = uncertain_gp()
    nom = quiet(nominal_hinf, gp)
    gamma = 1.05 * nom.gamma
    ctrl = quiet(synthesize_controller, gp, nom.R, nom.S, gamma)
    lyap = lyapunov_basis(None, None, gp.points)
    deltas = np.linspace(-60.0, 60.0, 241)  # beyond the box too: some fail, some hold
    const = rl.lpv.lmi20_problem(gp, ctrl, nom.R, nom.S, rl.Uniform(-1, 1), gamma)
    based = rl.lpv.lmi20_problem(gp, ctrl, nom.R[None], nom.S[None], rl.Uniform(-1, 1), gamma,
                                 basis=lyap)
    flags = lmi20_flags(const, deltas)
    assert flags.any() and not flags.all()
    assert np.array_equal(lmi20_flags(based, deltas), flags)
    samples = rl.Uniform(-1, 1).sample(500, np.random.default_rng(3)).reshape(-1, 1)
    a = rl.lpv.probability_lmi20(gp, ctrl, nom.R, nom.S, rl.Uniform(-1, 1), 500,
                                 samples=samples, gamma=gamma)
    b = rl.lpv.probability_lmi20(gp, ctrl, nom.R[None], nom.S[None], rl.Uniform(-1, 1), 500,
                                 samples=samples, gamma=gamma, basis=lyap)
    assert (a.n_feasible, a.n) == (b.n_feasible, b.n)


def test_lmi20_with_a_basis_equals_an_eigenvalue_check():
    """Each Δ's flag equals λ_max < 0 of (20) assembled independently: the closed loop of
    plant.at(Δ) with A_k(ρ, ρ̇), P(ρ) from the basis functions and Ṗ by finite differences,
    at every grid point and rate vertex."""
    gp = uncertain_gp()
    lyap = lyapunov_basis(BASIS, RATES, gp.points)
    nom = quiet(nominal_hinf, gp, radius=None, basis=lyap)
    gamma = 1.05 * nom.gamma
    R, S = nom.R, nom.S
    ctrl = quiet(synthesize_controller, gp, R, S, gamma, basis=lyap)
    problem = rl.lpv.lmi20_problem(gp, ctrl, R, S, rl.Uniform(-1, 1), gamma, basis=lyap)
    assert len(problem.blocks) == gp.n_points * 2  # one rate variable: two vertices
    M = coupling_factors(lyap.mean(R), lyap.mean(S)).M
    h = 1e-6
    deltas = np.linspace(-60.0, 60.0, 121)
    expect = np.ones(deltas.size, dtype=bool)
    for j, plant in enumerate(gp.plants):
        rho = POINTS[j : j + 1]
        P = closed_loop_P(lyap, R, S, M, rho)
        dP = (closed_loop_P(lyap, R, S, M, rho + h) - closed_loop_P(lyap, R, S, M, rho - h)) / (
            2 * h
        )
        for v in RATES[0]:
            mats = ctrl.evaluate(rho, feedthrough=True, rate=[v])
            for q, d in enumerate(deltas):
                cl = closed_loop_matrices(plant.at([d]), *mats)
                L = rl.lpv.lmi20(cl, P, gamma)
                lam = np.linalg.eigvalsh(L + np.pad(v * dP, (0, L.shape[0] - 4)))[-1]
                expect[q] &= lam < 0
    flags = lmi20_flags(problem, deltas)
    assert expect.any() and not expect.all()
    assert expect[np.argmin(np.abs(deltas))]  # the design holds at Δ = 0
    assert np.array_equal(flags, expect)


def test_rate_formulas_meet_the_closed_loop_certificate(rate_one):
    """The formulas (16)-(18) at R(ρ_j), S(ρ_j) with M constant, N(ρ_j) and the rate term:
    the closed-loop LMI with P(ρ) and Ṗ (finite differences of the basis) holds at every
    point and rate vertex; without the rate term it does not."""
    lyap = lyapunov_basis(BASIS, RATES, GP.points)
    R, S, gamma = rate_one.R, rate_one.S, rate_one.gamma
    ctrl = synthesize_controller(GP, R, S, gamma, basis=lyap, method="formulas")
    assert ctrl.has_rate_terms and not ctrl.has_feedthrough
    assert rate_certificate(GP, ctrl, R, S, gamma, lyap, RATES) < 0
    frozen = rl.lpv.LPVController(ctrl.points, ctrl.A, ctrl.B, ctrl.C, ctrl.names)
    assert rate_certificate(GP, frozen, R, S, gamma, lyap, RATES) > 0


def test_hinfsyn_builds_the_formulas_on_request(rate_one):
    res = quiet(hinfsyn, GP, basis=BASIS, rate_bounds=RATES, method="formulas")
    assert rate_one.method == "lmi"  # the default with a basis
    assert res.method == "formulas" and res.verified, res.message
    assert res.gamma == pytest.approx(rate_one.gamma, rel=1e-12)
