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
from robustlmi.affine import AffineLMI
from robustlmi.errors import InputError
from robustlmi.lpv import GriddedPlant
from robustlmi.lpv.plant import NonAffineTerm, UncertainPlant

from .interconnection import weighted_affine_plant, weighted_nonaffine_terms
from .lpv_model import LPVModel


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
