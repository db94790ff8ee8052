"""The many-coefficient study, ``f16-robust study``.

`f16.study.pipeline` (`f16.study.pipeline.study` and its stages),
`f16.study.methods` (each method's minimum γ and its cost), `f16.study.lmi`
(the compiled LMIs (13)-(15) as a family in γ), `f16.study.doublet` (the nonlinear
doublet campaign of the chosen designs), `f16.study.report` (``report.md``) and
`f16.study.plots`. Imports ``f16.sim`` and below and the run driver ``f16.driver``;
never ``f16.paper``.
"""

from .pipeline import StudyConfig, study

__all__ = ["StudyConfig", "study"]
