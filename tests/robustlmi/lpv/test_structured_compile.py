"""The structured compile of (13)-(15) equals CVXPY's generic compile of the same blocks."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hs

import robustlmi as rl
from robustlmi.lpv import GriddedPlant, UncertainPlant
from robustlmi.lpv.plant import NonAffineTerm
from robustlmi.lpv.synthesis import HinfRobustLMI

from .lpv_helpers import random_plant


def _inverse(d):
    return 1.0 / (1.0 + 0.3 * d[:, 0]) - 1.0


def _square(d):
    return d[:, -1] ** 2


def _uncertain_plants(seed: int, sizes: tuple, n_points: int, p: int, nonaffine: bool):
    """A random gridded plant with p affine Δ's in A, B1, C1, D11 (random subsets)."""
    nx, nd, nu, ne, ny = sizes
    rng = np.random.default_rng(seed)
    shapes = {"A": (nx, nx), "B1": (nx, nd), "C1": (ne, nx), "D11": (ne, nd)}
    plants = []
    for j in range(n_points):
        nom = random_plant(seed + 7 * j, nx, nd, nu, ne, ny, d11=0.3 * (j % 2))
        deltas = []
        for _ in range(p):
            names = [k for k in shapes if rng.random() < 0.6] or ["A"]
            deltas.append({k: rng.normal(size=shapes[k]) for k in names})
        terms = ()
        if nonaffine:  # two shared φ's, one of them in two matrices
            terms = (NonAffineTerm(_inverse, {"A": rng.normal(size=shapes["A"])}, (-0.23, 0.43)),
                     NonAffineTerm(_square, {"B1": rng.normal(size=shapes["B1"]),
                                             "C1": rng.normal(size=shapes["C1"])}, (0.0, 1.0)))
        plants.append(UncertainPlant(nom, deltas, terms))
    points = np.linspace(0.0, 1.0, n_points).reshape(-1, 1)
    return GriddedPlant(points, plants, names=("rho",))


def _assert_equal_per_block(rob) -> None:
    problem = rob.problem
    assert isinstance(problem, HinfRobustLMI)
    fast, generic = problem.compile(), problem.compile_generic()
    assert fast.names == generic.names and fast.n == generic.n
    assert [s.variable for s in fast.slots] == [s.variable for s in generic.slots]
    assert fast.uncertainty.n_phi == generic.uncertainty.n_phi
    for b, (c, g) in enumerate(zip(fast.coeffs, generic.coeffs, strict=True)):
        assert c.shape == g.shape, fast.names[b]
        assert np.linalg.norm(c - g) <= 1e-12 * np.linalg.norm(g), fast.names[b]


_SLOW = settings(max_examples=12, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow])


@_SLOW
@given(seed=hs.integers(0, 10_000), nx=hs.integers(1, 4), nd=hs.integers(1, 3),
       nu=hs.integers(1, 2), ne=hs.integers(1, 3), ny=hs.integers(1, 2),
       n_points=hs.integers(1, 3), p=hs.integers(0, 3), nonaffine=hs.booleans())
def test_structured_compile_equals_generic(seed, nx, nd, nu, ne, ny, n_points, p, nonaffine):
    ne, nd = max(ne, nu), max(nd, ny)  # full-rank D12, D21 (a regular plant)
    gp = _uncertain_plants(seed, (nx, nd, nu, ne, ny), n_points, p, nonaffine and p > 0)
    uncertainty = rl.Uniform(-1.0, 1.0) if gp.n_delta else None
    _assert_equal_per_block(rl.lpv.robust_hinf_problem(gp, 2.5, uncertainty))


@_SLOW
@given(seed=hs.integers(0, 10_000), nx=hs.integers(1, 3), p=hs.integers(0, 2),
       singular=hs.sampled_from(["", "12", "21"]))
def test_structured_compile_singular_plant(seed, nx, p, singular):
    """Singular D12/D21: the null-space bases keep whole state rows."""
    plants = []
    rng = np.random.default_rng(seed)
    for j in range(2):
        nom = random_plant(seed + j, nx, 2, 1, 2, 1, singular=singular)
        plants.append(UncertainPlant(nom, [{"A": rng.normal(size=(nx, nx))} for _ in range(p)]))
    gp = GriddedPlant(np.array([[0.0], [1.0]]), plants, names=("rho",))
    _assert_equal_per_block(rl.lpv.robust_hinf_problem(gp, 1.7, rl.Uniform(-1, 1) if p else None))


def _harmonic(k: int):
    return (lambda r: float(np.cos(k * r[0])), lambda r: np.array([-k * np.sin(k * r[0])]))


@_SLOW
@given(seed=hs.integers(0, 10_000), nx=hs.integers(1, 3), p=hs.integers(0, 2),
       K=hs.integers(1, 3), rates=hs.sampled_from([[(-0.5, 2.0)], [(0.0, 1.5)], [(0.0, 0.0)]]))
def test_structured_compile_basis_and_rate_vertices(seed, nx, p, K, rates):
    """A parameter-dependent pair: weighted coefficients, rate vertices, one (15) per point."""
    gp = _uncertain_plants(seed, (nx, 2, 1, 2, 1), 3, p, False)
    basis = [_harmonic(k) for k in range(K)]
    rob = rl.lpv.robust_hinf_problem(gp, 3.0, rl.Uniform(-1, 1) if p else None, basis=basis,
                                     rate_bounds=rates)
    _assert_equal_per_block(rob)


def test_structured_compile_follows_gamma():
    """A new γ (``gamma.value``) gives the new data, equal to the generic compile at that γ."""
    gp = _uncertain_plants(3, (2, 2, 1, 2, 1), 2, 2, True)
    rob = rl.lpv.robust_hinf_problem(gp, 2.0, rl.Uniform(-1, 1))
    first = rob.problem.compile()
    assert rob.problem.compile() is first  # cached
    rob.gamma.value = 5.0
    assert rob.problem.compile() is not first
    _assert_equal_per_block(rob)
