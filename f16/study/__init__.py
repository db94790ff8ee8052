"""The many-coefficient study, ``f16-robust study``.

`pipeline` (`study` and its stages),
`methods` (each method's minimum γ and its cost), `lmi`
(the compiled LMIs (13)-(15) as a family in γ), `doublet` (the nonlinear
doublet campaign of the chosen designs), `report` (``report.md``) and
`plots`. Imports ``f16.sim`` and below and the run driver ``f16.driver``;
never ``f16.paper``.
"""

from .pipeline import StudyConfig, study

__all__ = ["StudyConfig", "study"]
