"""RobustLMI.compile (CVXPY's canonicalisation) equals the evaluation at unit points."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as hs

import robustlmi as rl


def _problem(seed: int, m: int, k: int, matrix_param: bool, with_fixed: bool, derived: bool):
    """Blocks with symmetric and plain variables, vector/matrix/scalar uncertain parameters,
    a fixed parameter and a derived one; every block affine in x and in the parameters."""
    rng = np.random.default_rng(seed)
    P = cp.Variable((m, m), symmetric=True, name="P")
    G = cp.Variable((m, k), name="G")
    t = cp.Variable(name="t")
    d = cp.Parameter(2, name="d")
    D = cp.Parameter((m, 2), name="D") if matrix_param else None
    g = cp.Parameter(name="g", value=1.7)
    A0, A1, A2 = (rng.standard_normal((m, m)) for _ in range(3))
    B = rng.standard_normal((m, k))
    A = A0 + d[0] * A1 + d[1] * A2
    lyap = A.T @ P + P @ A + t * np.eye(m)
    if D is not None:
        E = D @ rng.standard_normal((2, m))
        lyap = lyap + E.T @ P + P @ E
    if with_fixed:
        lyap = lyap + g * np.eye(m)
    coupling = G @ B.T + B @ G.T + d[1] * (B @ B.T) - P
    blocks = [lyap << 0, coupling << 0, cp.bmat([[P, G], [G.T, np.eye(k)]]) >> 0]
    uncertainty = {d: rl.Uniform(-1, 1)}
    if D is not None:
        uncertainty[D] = rl.Uniform(-0.5, 0.5)
    if derived:
        phi = cp.Parameter(name="phi")
        blocks[1] = coupling + phi * np.eye(m) << 0
        uncertainty[phi] = rl.Derived(lambda v: v[:, 0] ** 2, of=(d,))
    return rl.RobustLMI(blocks, uncertainty)


@settings(max_examples=25, deadline=None)
@given(seed=hs.integers(0, 10_000), m=hs.integers(1, 4), k=hs.integers(1, 3),
       matrix_param=hs.booleans(), with_fixed=hs.booleans(), derived=hs.booleans())
def test_canonical_compile_equals_evaluation(seed, m, k, matrix_param, with_fixed, derived):
    problem = _problem(seed, m, k, matrix_param, with_fixed, derived)
    fast = problem.compile().coeffs
    reference = problem.compile_by_evaluation()
    for b, (c, r) in enumerate(zip(fast, reference, strict=True)):
        assert c.shape == r.shape, b
        assert np.linalg.norm(c - r) <= 1e-12 * max(np.linalg.norm(r), 1e-300), b


def test_canonical_compile_of_the_hinf_lmis_equals_evaluation():
    """The min-γ problem of (13)-(15) (γ a variable, a radius block) as nominal_hinf states it."""
    from robustlmi.lpv.synthesis import _radius_block, hinf_lmis

    from .lpv.lpv_helpers import gridded_family

    lmis = hinf_lmis(gridded_family(n_delta=0), None, uncertain=False)
    problem = rl.RobustLMI([*lmis.blocks, _radius_block(lmis, 1e4)])
    for c, r in zip(problem.compile().coeffs, problem.compile_by_evaluation(), strict=True):
        assert np.linalg.norm(c - r) <= 1e-12 * np.linalg.norm(r)
