"""The paper's pipeline, ``f16-robust reproduce``: section IV end to end.

`f16.paper.pipeline` (`f16.paper.pipeline.reproduce`: the stages in order, the
report), `f16.paper.config` (`f16.paper.config.ReproduceConfig`, the paper's
numbers), `f16.paper.stages` (the stages), `f16.paper.p20` (why P(20) is low),
`f16.paper.rate_bounded` (the optional rate-bounded stage), `f16.paper.report`
(``report.md``) and `f16.paper.plots` (Figure 1). Imports ``f16.sim`` and below and the
run driver ``f16.driver``; never ``f16.study``.
"""

from .config import ReproduceConfig
from .pipeline import reproduce
from .plots import frequency_response_samples, plot_frequency_responses

__all__ = ["ReproduceConfig", "frequency_response_samples", "plot_frequency_responses",
           "reproduce"]
