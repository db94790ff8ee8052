"""Solver settings of the H∞ synthesis SDPs that both pipelines share.

The paper's pipeline (`f16.paper`) and the many-coefficient study (`f16.study`)
solve the nominal and vertex SDPs with these margins and Clarabel tolerances; they live
here, below both, so that neither pipeline imports the other.
"""

NOMINAL_MARGIN = 1e-6
"""Strictness margin of the nominal and vertex SDPs: with 10⁻⁹ the coupling LMI (15) of the
optimum is violated by ~10⁻⁸ after undoing the state scaling, so the nominal (R, S) would fail
every sample for a numerical reason; 10⁻⁶ keeps it strictly feasible at a cost of 10⁻⁵ in γ*."""


NOMINAL_SOLVER_OPTIONS = {"tol_gap_abs": 3e-8, "tol_gap_rel": 3e-8, "tol_feas": 3e-8}
"""Clarabel tolerances of the nominal SDP. Clarabel's progress on this plant stalls with the
gaps between 1e-8 and 3e-8: at robustlmi.lpv's 1e-9, and with Clarabel 0.11.1 also at 1e-8, it
then reports ``optimal_inaccurate``; at 3e-8 it certifies the same iterate (R, S and γ* equal
bit for bit to the 1e-8 run's)."""


VERTEX_SOLVER_OPTIONS = {**NOMINAL_SOLVER_OPTIONS, "tol_gap_rel": 1e-5}
"""Clarabel tolerances of the vertex SDP's minimum γ. Its optimum lies on the radius bound
(‖x‖ = 10⁴) and at the coupling margin, and the interior-point iteration stalls there at a
relative duality gap of 9.3·10⁻⁶ (primal and dual residuals ≤ 10⁻¹⁰, whatever the feasibility
or absolute-gap tolerances, margins 10⁻⁷–10⁻⁵ or chordal settings tried) and reports
``optimal_inaccurate`` with every 10⁻⁸ or 10⁻⁹ gap tolerance. With a relative gap of 10⁻⁵
it stops one iteration earlier, ``optimal``, at the same point (γ identical to the last bit):
the minimum γ is certified to within 10⁻⁵ relative, beyond its four printed digits."""


__all__ = ["NOMINAL_MARGIN", "NOMINAL_SOLVER_OPTIONS", "VERTEX_SOLVER_OPTIONS"]
