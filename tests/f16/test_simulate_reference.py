"""The optimised simulation against the unoptimised one, kept here only as a reference.

This is the time loop of ``f16.simulate.simulate`` before the integrator, the closed loop and
the compiled controller kernel were split out of it (commit e38e1f3): NumPy throughout —
matrices from `LPVController.evaluate_batch` (clip=True), one batched
`numpy.linalg.solve` per implicit stage, ``tensordot`` stage sums — with only the hull
projection taken from the public `LPVController.project` (the private copy it had is gone)
and ``u = C x_k + D y`` when the controller has a feedthrough ``D``. It returns the recorded
arrays of a run (states, inputs, elevator command, controller output, clipped, departed).

The optimised path changes the arithmetic only at round-off level (its own LU instead of
LAPACK's, a fixed summation order instead of BLAS), so the trajectories are compared to a
relative 1e-9 of each quantity's range over the run, and flags and departures must be equal.
Where the stage matrices are ill-conditioned (a dense, stiff controller) the round-off floor
itself is higher; it is measured, not assumed: the reference is rerun with every stage system
scaled row-wise by powers of two (exact, but LAPACK then pivots differently) and the optimised
path must stay within a small multiple of that difference.
"""

from __future__ import annotations

import numpy as np
import pytest

from f16 import XCG_STUDY, aero, trim
from f16.closedloop import ClosedLoop, delta_cmq
from f16.dynamics import ELEVATOR_LIMITS_DEG, THROTTLE_LIMITS, state_derivative
from f16.imex import ARK436L2SA
from f16.interconnection import Weights
from f16.simulate import Doublet, simulate, simulate_controllers
from robustlmi.errors import InputError
from robustlmi.lpv import LPVController


def reference_simulate(controller, cmq, *, doublet, op, dt=0.01, xcg=0.30, model="tables",
                       v_min=80.0, solve=np.linalg.solve, delta=None,
                       measured_rate=False) -> dict:
    """``delta``: factors (N, len(UNCERTAIN_COEFFICIENTS)) instead of the Cmq factors;
    ``measured_rate``: give a rate-dependent controller ρ̇ = (V̇, α̇ [deg/s]) from
    `f16.state_derivative` at the stage's state (else ρ̇ = 0)."""
    AE, AI, b = ARK436L2SA.explicit, ARK436L2SA.implicit, ARK436L2SA.b
    g = 0.25
    D = getattr(controller, "D", None)
    cmq = np.asarray(cmq if delta is None else delta[:, 0], dtype=float)
    N, nk, h = cmq.size, controller.n_k, float(dt)
    a_act = Weights().actuator_bandwidth
    x0s, gamma0 = op.x, op.theta - op.alpha
    n_steps = round(doublet.duration / dt)

    def matrices(xp, xa=None, dl=None):
        rho = np.stack([xp[:, 0], np.degrees(xp[:, 1])], axis=1)
        _, out = controller.project(rho)
        rate = None
        if measured_rate and xa is not None:
            de = np.clip(xa, *ELEVATOR_LIMITS_DEG)
            u = np.stack([np.full(xp.shape[0], op.throttle), de], axis=1)
            dx = state_derivative(xp, u, delta=dl, xcg=xcg, model=model)
            rate = np.stack([dx[:, 0], np.degrees(dx[:, 1])], axis=1)
        A, B, C = controller.evaluate_batch(rho, clip=True, rate=rate)
        if D is None:
            Dq = np.zeros((rho.shape[0], 2, 4))
        else:
            idx, w = controller.interpolation_weights(rho, clip=True)
            Dq = np.einsum("qc,qcij->qij", w, D[idx])
        return A, B, C, Dq, out

    def measure(xp, t):
        y = np.empty((xp.shape[0], 4))
        y[:, 0] = xp[:, 0] - x0s[0]
        y[:, 1] = xp[:, 2] - x0s[2]
        y[:, 2] = (xp[:, 3] - xp[:, 1]) - gamma0
        y[:, 3] = doublet(t)
        return y

    def actuation(u):
        return (np.clip(op.throttle + u[:, 0], *THROTTLE_LIMITS),
                np.clip(op.elevator + u[:, 1], *ELEVATOR_LIMITS_DEG))

    def explicit(xp, xa, u, dl):
        thr, cmd = actuation(u)
        de = np.clip(xa, *ELEVATOR_LIMITS_DEG)
        dx = state_derivative(xp, np.stack([thr, de], axis=1), delta=dl, xcg=xcg, model=model)
        return dx, a_act * (cmd - xa)

    if delta is None:
        delta = np.zeros((N, len(aero.COEFFICIENTS)))
        delta[:, aero.COEFFICIENTS.index("Cmq")] = cmq
    xp = np.tile(op.x, (N, 1))
    xa = np.full(N, op.elevator)
    xk = np.zeros((N, nk))
    n_rec = n_steps + 1
    states = np.empty((n_rec, N, 6))
    inputs = np.empty((n_rec, N, 2))
    elev = np.empty((n_rec, N))
    u_rec = np.empty((n_rec, N, 2))
    clipped = np.zeros((n_rec, N), dtype=bool)
    departed = np.zeros(N, dtype=bool)
    lo_a, hi_a = np.radians(aero.ALPHA_RANGE_DEG)
    s = b.size
    fe_x = np.empty((s, N, 6))
    fe_a = np.empty((s, N))
    fi_k = np.empty((s, N, nk))
    eye = np.eye(nk)
    u_full = np.zeros((N, 2))

    def record(k):
        states[k] = xp
        thr, cmd = actuation(u_full)
        inputs[k, :, 0] = thr
        inputs[k, :, 1] = np.clip(xa, *ELEVATOR_LIMITS_DEG)
        elev[k] = cmd
        u_rec[k] = u_full

    with np.errstate(all="ignore"):
        for n in range(n_steps):
            t = n * h
            idx = np.flatnonzero(~departed)
            if idx.size == 0:
                record(n)
                continue
            x0, a0, k0, dl = xp[idx], xa[idx], xk[idx], delta[idx]
            m = idx.size
            fx, fa, fk = fe_x[:, :m], fe_a[:, :m], fi_k[:, :m]
            clip_step = np.zeros(m, dtype=bool)
            t_cmd = t + 0.5 * h
            for i in range(s):
                xs = x0 + h * np.tensordot(AE[i, :i], fx[:i], axes=1)
                as_ = a0 + h * (AE[i, :i] @ fa[:i])
                A, B, C, Dq, out = matrices(xs, as_, dl)
                clip_step |= out
                y = measure(xs, t_cmd)
                r = k0 + h * np.tensordot(AI[i, :i], fk[:i], axes=1)
                if i == 0:
                    ks = k0
                    fk[0] = np.einsum("qij,qj->qi", A, k0) + np.einsum("qij,qj->qi", B, y)
                else:
                    rhs = r + h * g * np.einsum("qij,qj->qi", B, y)
                    ks = solve(eye - h * g * A, rhs[..., None])[..., 0]
                    fk[i] = (ks - r) / (h * g)
                u = np.einsum("qij,qj->qi", C, ks) + np.einsum("qij,qj->qi", Dq, y)
                if i == 0:
                    u_full[idx] = u
                    record(n)
                fx[i], fa[i] = explicit(xs, as_, u, dl)
            x1 = x0 + h * np.tensordot(b, fx, axes=1)
            a1 = a0 + h * (b @ fa)
            k1 = ks
            clipped[n, idx] |= clip_step
            ok = (np.all(np.isfinite(x1), axis=1) & np.isfinite(a1)
                  & np.all(np.isfinite(k1), axis=1) & (x1[:, 1] >= lo_a) & (x1[:, 1] <= hi_a)
                  & (x1[:, 0] >= v_min))
            good = idx[ok]
            xp[good], xa[good], xk[good] = x1[ok], a1[ok], k1[ok]
            departed[idx[~ok]] = True
    idx = np.flatnonzero(~departed)
    if idx.size:
        A, B, C, Dq, out = matrices(xp[idx], xa[idx], delta[idx])
        y = measure(xp[idx], n_steps * h)
        u_full[idx] = np.einsum("qij,qj->qi", C, xk[idx]) + np.einsum("qij,qj->qi", Dq, y)
        clipped[-1, idx] |= out
    record(n_rec - 1)
    return {"states": states, "inputs": inputs, "elevator_command": elev,
            "controller_output": u_rec, "clipped": clipped, "departed": departed}


# --- the comparisons ----------------------------------------------------------------------------


_KEYS = ("states", "inputs", "elevator_command", "controller_output")


def _deviation(got: dict, ref: dict) -> dict:
    """Largest deviation per recorded quantity, relative to the quantity's range (or size)."""
    devs = {}
    for key in _KEYS:
        g, r = got[key], ref[key]
        scale = np.maximum(np.ptp(r, axis=0), np.abs(r).max(axis=0))
        scale = np.where(scale > 0, scale, 1.0)
        devs[key] = float(np.max(np.abs(g - r) / scale))
    return devs


def _scaled_solve(M, b):
    """``numpy.linalg.solve`` of the same systems with rows scaled by powers of two."""
    s = 2.0 ** np.random.default_rng(1).integers(-3, 4, M.shape[-1])
    return np.linalg.solve(M * s[:, None], b * s[:, None])


def _compare(got, ref, floor: dict | None = None) -> dict:
    """Assert flags equal and trajectories within 1e-9 (or 4 × the measured floor)."""
    np.testing.assert_array_equal(got.departed, ref["departed"])
    np.testing.assert_array_equal(got.clipped, ref["clipped"])
    devs = _deviation({k: getattr(got, k) for k in _KEYS}, ref)
    for key, dev in devs.items():
        tol = 1e-9 if floor is None else max(1e-12, 4 * floor[key])
        assert dev <= tol, (key, dev, tol, floor)
    return devs


SMALL = Doublet(amplitude_deg=2.0, start=1.0, width=3.0, duration=8.0)


@pytest.fixture(scope="module")
def op():
    return trim(180.0, np.radians(30.0), xcg=XCG_STUDY)


def _feedthrough_gain(m: int) -> np.ndarray:
    D = np.zeros((m, 2, 4))
    D[:, 1, 1] = 5.0  # elevator [deg] per pitch rate [rad/s]
    D[:, 0, 0] = -2e-3  # throttle per airspeed [ft/s]
    return D


@pytest.mark.parametrize("kind", ["diagonal", "dense stiff", "feedthrough"])
def test_same_trajectories_as_the_unoptimised_loop(hand_controller, to_dense, with_feedthrough,
                                                   op, kind):
    """Three samples, one of which departs (Cmq reversed 60-fold), on the 8-s doublet."""
    if kind == "diagonal":
        k = hand_controller()
    elif kind == "dense stiff":
        k = to_dense(hand_controller(fast=1e8))
    else:
        base = hand_controller()
        k = with_feedthrough(base, _feedthrough_gain(base.A.shape[0]))
    cmq = [0.4, -60.0, -0.7]
    got = simulate(k, cmq=cmq, doublet=SMALL, trim_point=op)
    ref = reference_simulate(k, cmq, doublet=SMALL, op=op)
    assert got.departed.tolist() == [False, True, False]
    assert got.clipped.any()
    floor = None
    if kind == "dense stiff":
        floor = _deviation(reference_simulate(k, cmq, doublet=SMALL, op=op, solve=_scaled_solve),
                           ref)
        assert max(floor.values()) > 1e-11  # the floor is real here: the check has teeth
    _compare(got, ref, floor)


def test_feedthrough_is_used_and_zero_feedthrough_changes_nothing(hand_controller,
                                                                  with_feedthrough, op):
    base = hand_controller()
    m = base.A.shape[0]
    plain = simulate(base, cmq=[0.2], doublet=SMALL, trim_point=op)
    zero = simulate(with_feedthrough(base, np.zeros((m, 2, 4))), cmq=[0.2], doublet=SMALL,
                    trim_point=op)
    np.testing.assert_array_equal(plain.states, zero.states)
    np.testing.assert_array_equal(plain.controller_output, zero.controller_output)
    fed = simulate(with_feedthrough(base, _feedthrough_gain(m)), cmq=[0.2], doublet=SMALL,
                   trim_point=op)
    assert np.max(np.abs(fed.states[..., 2] - plain.states[..., 2])) > 1e-4


def test_feedthrough_equals_its_fast_state_realisation(hand_controller, with_feedthrough, op):
    """u = C x + D y against u = C x + D x_f with x_f' = a (y − x_f), a = 1e10 rad/s: the
    L-stable stages put x_f on y to O(1/(a h)), so the two loops agree to ≈ 1e-8."""
    base = hand_controller()
    m, nk = base.A.shape[0], base.n_k
    D = _feedthrough_gain(m)
    a = 1e10
    A = np.zeros((m, nk + 4, nk + 4))
    B = np.zeros((m, nk + 4, 4))
    C = np.zeros((m, 2, nk + 4))
    A[:, :nk, :nk], B[:, :nk], C[:, :, :nk] = base.A, base.B, base.C
    A[:, nk:, nk:] = -a * np.eye(4)
    B[:, nk:] = a * np.eye(4)
    C[:, :, nk:] = D
    lag = LPVController(base.points, A, B, C, base.names)
    fed = simulate(with_feedthrough(base, D), cmq=[0.2, -0.5], doublet=SMALL, trim_point=op)
    fast = simulate(lag, cmq=[0.2, -0.5], doublet=SMALL, trim_point=op)
    scale = np.ptp(fed.states, axis=0)
    dev = np.max(np.abs(fed.states - fast.states) / np.where(scale > 0, scale, 1.0))
    assert dev < 1e-6, dev


@pytest.fixture(scope="module")
def design_controllers():
    """The reproduction's nominal and robust (vertex) controllers at the design γ."""
    import warnings

    import robustlmi as rl
    from f16.interconnection import weighted_lpv_plant
    from f16.reproduce import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS
    from robustlmi import lpv

    gp = weighted_lpv_plant()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rl.InaccurateSolutionWarning)
        nom = lpv.nominal_hinf(gp, radius=1e4, margin=NOMINAL_MARGIN,
                               solver_options=NOMINAL_SOLVER_OPTIONS)
    gamma = 60 / 48.47 * nom.gamma
    prob = lpv.robust_hinf_problem(gp, gamma, rl.Uniform(-1, 1))
    vert = prob.problem.solve_vertices(margin=NOMINAL_MARGIN, radius=1e4)
    assert vert.success
    return {"nominal": lpv.synthesize_controller(gp, nom.R, nom.S, gamma),
            "robust": lpv.synthesize_controller(gp, *prob.unpack(vert.x), gamma)}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["nominal", "robust"])
def test_design_controllers_match_the_unoptimised_loop(design_controllers, op, name):
    """The 20-s, 10° doublet with the stiff synthesized controllers (poles to 3e10 rad/s)."""
    k = design_controllers[name]
    cmq = [-0.8, 0.1, 0.9]
    d = Doublet()
    got = simulate(k, cmq=cmq, doublet=d, trim_point=op)
    ref = reference_simulate(k, cmq, doublet=d, op=op)
    floor = _deviation(reference_simulate(k, cmq, doublet=d, op=op, solve=_scaled_solve), ref)
    devs = _compare(got, ref, floor)
    print(name, "deviation", devs, "floor", floor)


@pytest.mark.parametrize("model", ["tables", "morelli"])
def test_several_coefficients_same_as_the_unoptimised_loop(hand_controller, model):
    """A short campaign with five uncertain factors (one sample departs) through the compiled
    plant and stage kernels against the NumPy loop with f16.state_derivative: flags equal,
    trajectories to 1e-10 of each quantity's range."""
    op_m = trim(180.0, np.radians(30.0), xcg=XCG_STUDY, model=model)
    k = hand_controller()
    d = Doublet(amplitude_deg=3.0, start=0.5, width=1.0, duration=3.0)
    delta = {"Cmq": [0.5, -60.0, -0.8, 0.2], "Cm": [0.1, 0.0, -0.2, 0.2],
             "thrust": [0.05, 0.0, -0.1, 0.1], "mass": [0.1, 0.0, -0.1, 0.15],
             "elevator": [0.0, 0.0, 0.25, -0.25]}
    got = simulate(k, delta=delta, doublet=d, trim_point=op_m, model=model)
    ref = reference_simulate(k, None, doublet=d, op=op_m, model=model, delta=got.delta)
    assert got.departed.tolist() == [False, True, False, False]
    assert np.abs(got.delta).sum(axis=0).astype(bool).sum() == 5
    devs = _compare(got, ref, floor={key: 0.25e-10 for key in _KEYS})
    print(model, devs)


# --- rate-dependent controllers: ρ̇ measured or zero ---------------------------------------------


def _with_rate_terms(k: LPVController, seed: int = 3) -> LPVController:
    """``k`` with rate terms rate_A (m, 2, n_k, n_k): dense, random, small enough that
    ρ̇ · rate_A (V̇ of a few ft/s², α̇ of a few deg/s) moves the poles by about one rad/s."""
    g = np.random.default_rng(seed)
    m, nk = k.A.shape[0], k.n_k
    rate_A = np.empty((m, 2, nk, nk))
    rate_A[:, 0] = 0.05 * g.normal(size=(m, nk, nk))  # per ft/s²
    rate_A[:, 1] = 0.1 * g.normal(size=(m, nk, nk))  # per deg/s
    return LPVController(k.points, k.A, k.B, k.C, k.names, rate_A=rate_A)


def test_measured_rate_matches_the_unoptimised_loop(hand_controller, op):
    """ρ̇ from the airframe at every stage, against the NumPy loop that evaluates
    ``A_k(ρ, ρ̇)`` with `LPVController.evaluate_batch` and ρ̇ from
    `f16.state_derivative`; and the rate terms change the trajectories."""
    k = _with_rate_terms(hand_controller())
    cmq = [0.4, -0.7, 0.9]
    got = simulate(k, cmq=cmq, doublet=SMALL, trim_point=op)
    ref = reference_simulate(k, cmq, doublet=SMALL, op=op, measured_rate=True)
    _compare(got, ref)
    frozen = reference_simulate(k, cmq, doublet=SMALL, op=op)
    assert max(_deviation(ref, frozen).values()) > 1e-4  # the check has teeth


def test_zero_rate_is_the_frozen_controller(hand_controller, op):
    """``scheduling_rate="zero"`` equals the controller without rate terms bit for bit, and
    ``"measured"`` changes nothing for a controller without rate terms."""
    base = hand_controller()
    k = _with_rate_terms(base)
    cmq = [0.4, -0.7]
    zero = simulate(k, cmq=cmq, doublet=SMALL, trim_point=op, scheduling_rate="zero")
    plain = simulate(base, cmq=cmq, doublet=SMALL, trim_point=op)
    plain_zero = simulate(base, cmq=cmq, doublet=SMALL, trim_point=op, scheduling_rate="zero")
    for key in (*_KEYS, "clipped", "departed"):
        np.testing.assert_array_equal(getattr(zero, key), getattr(plain, key))
        np.testing.assert_array_equal(getattr(plain_zero, key), getattr(plain, key))


def test_measured_rate_is_batch_independent(hand_controller, op):
    """A rate-dependent controller beside a constant one, and on an executor-sized chunk:
    the same numbers as alone."""
    base = hand_controller()
    k = _with_rate_terms(base)
    cmq = [0.4, -0.7, 0.1]
    alone = simulate(k, cmq=cmq, doublet=SMALL, trim_point=op)
    both = simulate_controllers([base, k], cmq=cmq, doublet=SMALL, trim_point=op)
    part = simulate(k, cmq=cmq[1:], doublet=SMALL, trim_point=op)
    for key in _KEYS:
        np.testing.assert_array_equal(getattr(both[1], key), getattr(alone, key))
        np.testing.assert_array_equal(getattr(part, key), getattr(alone, key)[:, 1:])


def test_rho_dot_is_the_airframe_derivative(hand_controller, op):
    """`ClosedLoop.rho_dot` equals V̇ and α̇ of `f16.state_derivative`, whatever
    the throttle (it drives only the engine state)."""
    k = _with_rate_terms(hand_controller())
    g = np.random.default_rng(0)
    n = 16
    delta = delta_cmq(g.uniform(-1, 1, n))
    loop = ClosedLoop([k], [n], delta, op, Weights(), XCG_STUDY, "tables", None)
    x, _ = loop.initial_state()
    x[:, 0] += g.normal(0, 10, n)
    x[:, 1] += np.radians(g.normal(0, 3, n))
    x[:, 2] += g.normal(0, 0.1, n)
    x[:, 6] += g.normal(0, 3, n)
    got = loop.rho_dot(x)
    for thr in (0.0, 1.0):
        u = np.stack([np.full(n, thr), np.clip(x[:, 6], *ELEVATOR_LIMITS_DEG)], axis=1)
        dx = state_derivative(x[:, :6], u, delta=delta, xcg=XCG_STUDY)
        np.testing.assert_allclose(got[:, 0], dx[:, 0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got[:, 1], np.degrees(dx[:, 1]), rtol=1e-12, atol=1e-12)


def test_scheduling_rate_is_checked(hand_controller, op):
    with pytest.raises(InputError, match="scheduling_rate must be one of"):
        simulate(hand_controller(), cmq=[0.0], doublet=SMALL, trim_point=op,
                 scheduling_rate="estimated")
