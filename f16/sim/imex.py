r"""Fixed-step additive (implicit–explicit) Runge–Kutta integration of partitioned stiff systems.

Problem class
-------------
Two groups of states, batched over a leading axis of N independent systems::

    x' = f(t, x, z)                 non-stiff: integrated explicitly
    z' = J(t, x) z + g(t, x)        stiff, linear in z, no component in x: implicitly

(a stiff linear subsystem driven by, and feeding back into, a non-stiff nonlinear one — e.g. a
fast controller around a slow plant). The method is an ESDIRK-type additive Runge–Kutta pair
(explicit tableau ``A_E``, implicit tableau ``A_I`` with ``a_I,11 = 0`` and the constant
diagonal γ, shared ``b`` and ``c``). At stage i the x stage value is explicit,
``x_i = x_n + h Σ_{j<i} a_E,ij f_j``, so ``J(t_i, x_i)`` and ``g(t_i, x_i)`` are known before
the implicit part is solved, and the stage equation of z is *linear*::

    z_i = r_i + h γ (J(t_i, x_i) z_i + g(t_i, x_i)),    r_i = z_n + h Σ_{j<i} a_I,ij k_j

— no Newton iteration. The problem solves it (`IMEXProblem.implicit_stage`); the stage
derivative of z is then recovered from the solve, ``k_i = (z_i − r_i) / (h γ)``, instead of being
re-evaluated as ``J z_i + g`` (which would multiply the round-off by ‖J‖). For a stiffly
accurate tableau (``b = A_I[-1]``) the new z is the last stage value, not a weighted sum of
stiff derivatives.

Every system of the batch is advanced by its own arithmetic: nothing couples the rows, so a
row's result does not depend on the other rows (the stage sums are compiled loops with a fixed
order of operations, not BLAS calls whose blocking depends on the batch size).

The default tableau is Kennedy & Carpenter's ARK4(3)6L[2]SA (order 4, 6 stages, L-stable and
stiffly accurate implicit part; the pair SUNDIALS ships as ``ARK436L2SA``). An L-stable method
damps every mode with |λ| h ≫ 1 — also an *unstable* one (R(z) → 0 for z → +∞), so a
user must check that the stiff part has no unstable fast mode.

References
----------
C. A. Kennedy and M. H. Carpenter, "Additive Runge–Kutta schemes for convection–diffusion–
reaction equations", Applied Numerical Mathematics 44 (2003) 139–181.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Protocol

import numba
import numpy as np

from robustlmi.errors import InputError

__all__ = ["ARK436L2SA", "ARKTableau", "IMEXProblem", "IMEXRungeKutta"]


@dataclass(frozen=True)
class ARKTableau:
    """Coefficients of an additive Runge–Kutta pair of the kind `IMEXRungeKutta` needs.

    Attributes
    ----------
    explicit : ndarray (s, s)
        Strictly lower triangular ``A_E``.
    implicit : ndarray (s, s)
        Lower triangular ``A_I`` with ``a_11 = 0`` and one constant diagonal γ after it.
    b : ndarray (s,)
        Weights, shared by both parts.
    c : ndarray (s,)
        Nodes (row sums of either matrix).
    name : str
        A label.
    """

    explicit: np.ndarray
    implicit: np.ndarray
    b: np.ndarray
    c: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        AE, AI, b, c = self.explicit, self.implicit, self.b, self.c
        s = b.size
        if AE.shape != (s, s) or AI.shape != (s, s) or c.shape != (s,):
            raise InputError(f"tableau shapes must be (s, s), (s, s), (s,), (s,); got "
                             f"{AE.shape}, {AI.shape}, {b.shape}, {c.shape}")
        if np.any(np.triu(AE)) or np.any(np.triu(AI, 1)) or AI[0, 0] != 0:
            raise InputError("tableau must be explicit (A_E strictly lower) and ESDIRK "
                             "(A_I lower triangular with a_11 = 0)")
        if s > 1 and np.any(np.diag(AI)[1:] != AI[1, 1]):
            raise InputError("the implicit tableau must have one constant diagonal after a_11")

    @property
    def gamma(self) -> float:
        """The diagonal γ of the implicit stages."""
        return float(self.implicit[1, 1]) if self.b.size > 1 else 0.0

    @property
    def stiffly_accurate(self) -> bool:
        """True when ``b`` is the last row of ``A_I`` (the step ends on the last stage)."""
        return bool(np.array_equal(self.implicit[-1], self.b))


def _ark436l2sa() -> ARKTableau:
    """ARK4(3)6L[2]SA (Kennedy & Carpenter 2003), from the published rational coefficients."""
    F = Fraction
    ae = [
        [],
        [F(1, 2)],
        [F(13861, 62500), F(6889, 62500)],
        [F(-116923316275, 2393684061468), F(-2731218467317, 15368042101831),
         F(9408046702089, 11113171139209)],
        [F(-451086348788, 2902428689909), F(-2682348792572, 7519795681897),
         F(12662868775082, 11960479115383), F(3355817975965, 11060851509271)],
        [F(647845179188, 3216320057751), F(73281519250, 8382639484533),
         F(552539513391, 3454668386233), F(3354512671639, 8306763924573), F(4040, 17871)],
    ]
    b = [F(82889, 524892), F(0), F(15625, 83664), F(69875, 102672), F(-2260, 8211), F(1, 4)]
    ai = [
        [],
        [F(1, 4)],
        [F(8611, 62500), F(-1743, 31250)],
        [F(5012029, 34652500), F(-654441, 2922500), F(174375, 388108)],
        [F(15267082809, 155376265600), F(-71443401, 120774400), F(730878875, 902184768),
         F(2285395, 8070912)],
        b[:5],
    ]
    s = 6
    AE = np.zeros((s, s))
    AI = np.zeros((s, s))
    for i in range(s):
        AE[i, :i] = [float(v) for v in ae[i]]
        AI[i, :i] = [float(v) for v in ai[i]]
        if i > 0:
            AI[i, i] = 0.25
    c = np.array([float(sum(ae[i], F(0))) for i in range(s)])
    return ARKTableau(AE, AI, np.array([float(v) for v in b]), c, "ARK4(3)6L[2]SA")


ARK436L2SA: ARKTableau = _ark436l2sa()
"""Kennedy & Carpenter's ARK4(3)6L[2]SA: order 4, 6 stages, L-stable stiffly accurate ESDIRK."""


class IMEXProblem(Protocol):
    """What `IMEXRungeKutta` asks of a problem (arrays batched over N rows).

    ``args`` are passed through from `IMEXRungeKutta.step` unchanged.
    """

    def explicit_stage(self, t: float, x: np.ndarray, z: np.ndarray, *args):
        """``(f(t, x, z), J(t, x) z + g(t, x))`` at known x (N, n_x) and z (N, n_z)."""

    def implicit_stage(self, t: float, x: np.ndarray, r: np.ndarray, hg: float, *args):
        """``(z, f(t, x, z))`` where z solves ``z = r + hg (J(t, x) z + g(t, x))``."""


class IMEXRungeKutta:
    """Fixed-step IMEX additive Runge–Kutta solver for `IMEXProblem` s.

    Parameters
    ----------
    problem : IMEXProblem
        The right-hand side (see the module notes).
    tableau : ARKTableau
        Must be stiffly accurate (default ARK4(3)6L[2]SA).
    """

    def __init__(self, problem: IMEXProblem, tableau: ARKTableau = ARK436L2SA) -> None:
        if not isinstance(tableau, ARKTableau):
            raise InputError(f"tableau must be an ARKTableau; got {type(tableau).__name__}")
        if not tableau.stiffly_accurate:
            raise InputError("tableau must be stiffly accurate (b equal to the last row of A_I)")
        self.problem = problem
        self.tableau = tableau

    def step(self, t: float, x: np.ndarray, z: np.ndarray, h: float, *args):
        """Advance every row of the batch by one step of length ``h``.

        Parameters
        ----------
        t : float
            Time at the start of the step.
        x : ndarray (N, n_x)
            Explicit states at ``t``.
        z : ndarray (N, n_z)
            Implicit (stiff) states at ``t``.
        h : float
            Step > 0.
        *args
            Passed to the problem's stage functions.

        Returns
        -------
        x1, z1 : ndarray
            The states at ``t + h`` (new arrays).
        """
        tab = self.tableau
        AE, AI, c = tab.explicit, tab.implicit, tab.c
        s = tab.b.size
        hg = h * tab.gamma
        x = np.ascontiguousarray(x, dtype=float)
        z = np.ascontiguousarray(z, dtype=float)
        fx = np.empty((s, *x.shape))
        fz = np.empty((s, *z.shape))
        fx[0], fz[0] = self.problem.explicit_stage(t, x, z, *args)
        for i in range(1, s):
            xi, r = np.empty_like(x), np.empty_like(z)
            _stage_value(x, h, AE[i, :i], fx, xi)
            _stage_value(z, h, AI[i, :i], fz, r)
            zi, fx[i] = self.problem.implicit_stage(t + c[i] * h, xi, r, hg, *args)
            np.subtract(zi, r, out=fz[i])
            np.divide(fz[i], hg, out=fz[i])
        x1 = np.empty_like(x)
        _stage_value(x, h, tab.b, fx, x1)
        return x1, zi  # stiffly accurate: the last stage is the new z


def _stage_value(base, h, a, f, out) -> None:
    """``out = base + h Σ_j a_j f_j`` (j < len(a)) elementwise, the sum accumulated in the
    order of j with separate IEEE multiplications and additions (no fused multiply-add), so
    that a row's result does not depend on the batch it is computed in."""
    _stage_sum(base.reshape(-1), h, a, f.reshape(f.shape[0], -1), out.reshape(-1))


@numba.njit(cache=True)
def _stage_sum(base, h, a, f, out):  # pragma: no cover - compiled
    """out[k] = base[k] + h (a_0 f[0, k] + a_1 f[1, k] + …), summed in the order of j; the
    loops run over k innermost (vectorised), each element's operations are the same."""
    n = base.size
    a0 = a[0]
    f0 = f[0]
    for k in range(n):
        out[k] = a0 * f0[k]
    for j in range(1, a.size):
        aj = a[j]
        fj = f[j]
        for k in range(n):
            out[k] = out[k] + aj * fj[k]
    for k in range(n):
        out[k] = base[k] + h * out[k]



ENTRY_KERNELS = (_stage_sum,)
"""The compiled function (numba dispatcher) the integrator calls from Python."""
