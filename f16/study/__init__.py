"""The many-coefficient study, ``f16-robust study``.

:mod:`~f16.study.pipeline` (:func:`~f16.study.pipeline.study` and its stages),
:mod:`~f16.study.methods` (each method's minimum γ and its cost), :mod:`~f16.study.lmi`
(the compiled LMIs (13)-(15) as a family in γ), :mod:`~f16.study.doublet` (the nonlinear
doublet campaign of the chosen designs), :mod:`~f16.study.report` (``report.md``) and
:mod:`~f16.study.plots`. Imports ``f16.sim`` and below and the run driver ``f16.driver``;
never ``f16.paper``.
"""

from .pipeline import StudyConfig, study

__all__ = ["StudyConfig", "study"]
