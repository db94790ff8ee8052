"""The robust LMIs (13)-(15) of the study at p uncertain coefficients, at any γ.

`study_plant` builds the weighted gridded plant with the first p names (affine parts and
the non-affine terms of ``Iyy`` and ``mass``, each φ with its exact range).  `GammaFamily`
holds the compiled affine data of (13)-(15) at one reference γ and gives it at any other γ
without compiling again: γ enters the blocks only through the constant −γI parts of the
Δ-free term, so the compiled data is affine in γ, ``F(γ) = F(γ_ref) + (γ − γ_ref) G`` with G the
difference of two compiled nominal problems (`GammaFamily.build` checks the identity at a
third γ).  Compiling the p = 10 problem (24 uncertain scalars) takes about two minutes on this
machine; the bisections over γ then cost no compile at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import robustlmi as rl
from robustlmi.affine import AffineLMI, variable_slots
from robustlmi.errors import InputError
from robustlmi.lpv import GriddedPlant
from robustlmi.lpv.plant import NonAffineTerm, UncertainPlant

from ..aircraft.lpv_model import LPVModel
from ..control.interconnection import weighted_affine_plant, weighted_nonaffine_terms


def study_plant(model: LPVModel, names) -> GriddedPlant:
    """The weighted gridded plant whose uncertain scalars are ``names`` (order of δ).

    Parameters
    ----------
    model : LPVModel
        An uncertain model holding every name (`f16.lpv_model`).
    names : sequence of str
        The coefficients of this plant, a subset of ``model.uncertain``.

    Returns
    -------
    robustlmi.lpv.GriddedPlant
        ``A(δ) = A_0 + Σ_k δ_k A_k + Σ_t φ_t(δ) N_t`` at every grid point, φ_t exact functions
        of δ with their ranges (so vertex and grid SDPs may treat them as over-bounds).
    """
    sub = model.select(tuple(names))
    gp = weighted_affine_plant(sub)
    if not sub.nonaffine:
        return gp
    terms = weighted_nonaffine_terms(sub)
    plants = [UncertainPlant(pl.nominal, pl.deltas,
                             tuple(NonAffineTerm(fn, mats, b) for fn, mats, b in terms[j]))
              for j, pl in enumerate(gp.plants)]
    return GriddedPlant(gp.points, plants, gp.names)


def nominal_plant(gp: GriddedPlant) -> GriddedPlant:
    """The same grid with every plant at Δ = 0 (no uncertain scalars)."""
    return GriddedPlant(gp.points, [p.at(np.zeros(p.n_delta)) for p in gp.plants], gp.names)


@dataclass
class GammaFamily:
    """Compiled (13)-(15) of one uncertain plant, available at every γ > 0.

    Attributes
    ----------
    reference : AffineLMI
        The compiled problem at ``gamma_ref`` (uniform δ on [−1, 1]^p).
    gamma_ref : float
        Its γ.
    slope : list of ndarray
        Per block, d F_0 / dγ (the coefficient of the Δ-free, x-free term), shape (m, m).
    """

    reference: AffineLMI
    gamma_ref: float
    slope: list[np.ndarray]

    @classmethod
    def build(cls, gp: GriddedPlant, gamma_ref: float) -> GammaFamily:
        """Compile ``gp``'s robust problem at ``gamma_ref`` and the γ-slope of its data.

        Raises
        ------
        robustlmi.errors.InputError
            If the compiled data were not affine in γ (checked at a third γ on the nominal
            problem, where a compile is cheap).
        """
        aff = rl.lpv.robust_hinf_problem(gp, gamma_ref, rl.Uniform(-1.0, 1.0)).problem.compile()
        nom = nominal_plant(gp)
        c1, c2, c3 = (rl.lpv.robust_hinf_problem(nom, g).problem.compile().coeffs
                      for g in (gamma_ref, gamma_ref + 1.0, 2.0 * gamma_ref + 1.0))
        slope = [b - a for a, b in zip(c1, c2, strict=True)]
        for a, s, c in zip(c1, slope, c3, strict=True):
            tol = 1e-9 * max(1.0, float(np.abs(c).max()))
            if not np.allclose(a + (gamma_ref + 1.0) * s, c, rtol=0, atol=tol):
                raise InputError("the compiled (13)-(15) are not affine in γ")
        slope = [s[0, 0] for s in slope]
        for b, (s, full) in enumerate(zip(slope, aff.coeffs, strict=True)):
            if s.shape != full.shape[-2:]:
                raise InputError(f"block {b}: nominal and uncertain problems differ in shape")
        return cls(aff, float(gamma_ref), slope)

    def at(self, gamma: float) -> AffineLMI:
        """The compiled problem at ``gamma`` (exact: the data is affine in γ)."""
        gamma = float(gamma)
        if not np.isfinite(gamma) or gamma <= 0:
            raise InputError(f"gamma must be a positive finite number; got {gamma!r}")
        ref = self.reference
        if gamma == self.gamma_ref:
            return ref
        coeffs = []
        for c, s in zip(ref.coeffs, self.slope, strict=True):
            c = c.copy()
            c[0, 0] += (gamma - self.gamma_ref) * s
            coeffs.append(c)
        return AffineLMI(coeffs, ref.slots, ref.uncertainty, ref.names)


FEASIBLE_SET_COORDINATES = "balanced"
"""The coordinates of every method's feasible set: the states scaled by
`robustlmi.lpv.state_scaling` of the nominal plant (Osborne balancing, one diagonal
scaling for every p), x = (svec R̃, svec S̃, γ) of the scaled pair."""


@dataclass
class StudyProblem:
    """(13)-(15) of one uncertain plant with γ a variable: the one problem of every method.

    The SDP methods (vertex, grid, matrix cube, scenario) minimise γ over
    `problem` with ``margin`` and ``radius`` (‖(svec R̃, svec S̃, γ)‖₂ ≤ r, an SOC);
    the randomized methods solve `at` (the same compiled LMIs with γ fixed, plus the
    norm bound as a Δ-free LMI block), and the Monte Carlo test checks `at` with the
    margin: one feasible set for every method.

    Attributes
    ----------
    problem : robustlmi.RobustLMI
        The γ-variable problem (δ uniform on [−1, 1]^p, non-affine terms as Derived
        parameters with their bounds).
    lmis : robustlmi.lpv.synthesis.HinfLMIs
        Its blocks and variables (γ, R̃, S̃, the scaling).
    compiled : AffineLMI
        ``problem.compile()``.
    radius, margin : float
        r and τ of the feasible set.
    """

    problem: rl.RobustLMI
    lmis: object
    compiled: AffineLMI
    radius: float
    margin: float

    @classmethod
    def build(cls, gp: GriddedPlant, scaling: np.ndarray, radius: float, margin: float,
              *, uncertain: bool = True) -> StudyProblem:
        """State and compile (13)-(15) of ``gp`` in the scaled coordinates."""
        lmis = rl.lpv.hinf_lmis(gp, None, uncertain=uncertain, scaling=scaling)
        unc = {}
        if lmis.delta is not None:
            p = lmis.delta.size
            unc = {lmis.delta: rl.Uniform(-np.ones(p), np.ones(p)), **lmis.derived}
        problem = rl.RobustLMI(lmis.blocks, unc, names=lmis.names)
        return cls(problem, lmis, problem.compile(), float(radius), float(margin))

    @property
    def _gamma_slot(self):
        return next(s for s in self.compiled.slots if s.variable is self.lmis.gamma)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        """The γ-variable problem's x as (x without γ, γ)."""
        g = self._gamma_slot.start
        return np.delete(np.asarray(x, dtype=float), g), float(x[g])

    def at(self, gamma: float) -> AffineLMI:
        """The compiled LMIs at a fixed γ, with ‖(x, γ)‖ ≤ r as the Δ-free block
        ``[[ρ, xᵀ], [x, ρI]] ⪰ 0``, ρ = √(r² − γ²) (exact: the data is affine in γ)."""
        gamma = float(gamma)
        if not np.isfinite(gamma) or gamma <= 0:
            raise InputError(f"gamma must be a positive finite number; got {gamma!r}")
        aff, g = self.compiled, 1 + self._gamma_slot.start
        coeffs = []
        for c in aff.coeffs:
            fixed = np.delete(c, g, axis=1)
            fixed[:, 0] += gamma * c[:, g]
            coeffs.append(fixed)
        slots = variable_slots([v for v in aff.variables if v is not self.lmis.gamma])
        n = slots[-1].stop
        rho = np.sqrt(max(self.radius**2 - gamma**2, 0.0))
        ball = np.zeros((aff.uncertainty.n_phi, n + 1, n + 1, n + 1))
        ball[0, 0] = -rho * np.eye(n + 1)
        for i in range(n):
            ball[0, 1 + i, 0, 1 + i] = ball[0, 1 + i, 1 + i, 0] = -1.0
        return AffineLMI([*coeffs, ball], slots, aff.uncertainty,
                         [*aff.names, "‖(x, γ)‖ ≤ r"])

    def pair(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """x (without γ) as the scaled pair and (R, S) in the plant's coordinates."""
        x = np.asarray(x, dtype=float)
        slots = variable_slots([v for v in self.compiled.variables if v is not self.lmis.gamma])
        values = {s.variable.name(): rl.smat(x[s.start:s.stop]) for s in slots}
        R, S = self.lmis.unscale(values["R"], values["S"])
        return {"x": x, "R": R, "S": S}
