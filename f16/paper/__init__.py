"""The paper's pipeline, ``f16-robust reproduce``: section IV end to end.

`pipeline` (`reproduce`: the stages in order, the
report), `config` (`ReproduceConfig`, the paper's
numbers), `stages` (the stages), `p20` (why P(20) is low),
`rate_bounded` (the optional rate-bounded stage), `report`
(``report.md``) and `plots` (Figure 1). Imports ``f16.sim`` and below and the
run driver ``f16.driver``; never ``f16.study``.
"""

from .config import ReproduceConfig
from .pipeline import reproduce
from .plots import frequency_response_samples, plot_frequency_responses

__all__ = ["ReproduceConfig", "frequency_response_samples", "plot_frequency_responses",
           "reproduce"]
