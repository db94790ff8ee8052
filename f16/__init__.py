"""Nonlinear longitudinal F-16 model and the paper reproduction (section IV).

Public names: the batched dynamics (`state_derivative`), trim (`trim`),
linearisation (`linearize`), the uncertain quantities (`UNCERTAIN_COEFFICIENTS`,
`COEFFICIENT_TABLE`), the uncertain LPV model (`lpv_model`, `LPVModel`,
`NonAffineTerm`, `trim_table`), the weighted model-following generalized plant
(`generalized_plant`, `weighted_lpv_plant`, `weighted_affine_plant`,
`weighted_nonaffine_terms`, `uncertain_matrix`,
`Weights`, `ideal_model`) and Figure 1 (`plot_frequency_responses`).
"""

from .aero import COEFFICIENTS, MODELS, coefficients
from .dynamics import INPUT_NAMES, STATE_NAMES, state_derivative
from .interconnection import (
    Weights,
    generalized_plant,
    ideal_model,
    uncertain_matrix,
    weighted_affine_plant,
    weighted_lpv_plant,
    weighted_nonaffine_terms,
)
from .linearize import Linearization, linearize
from .lpv_model import (
    DESIGN_POINT,
    DESIGN_POINTS,
    XCG_STUDY,
    InverseFactor,
    LPVModel,
    NonAffineTerm,
    TrimRow,
    lpv_model,
    trim_table,
)
from .metrics import DoubletMetrics, MetricSummary, doublet_metrics, summarize
from .plots import frequency_response_samples, plot_doublet_responses, plot_frequency_responses
from .reproduce import ReproduceConfig, reproduce
from .simulate import Doublet, SimulationResult, simulate
from .trim import TrimError, TrimResult, trim
from .uncertainty import COEFFICIENT_TABLE, UNCERTAIN_COEFFICIENTS, UncertainCoefficient

__all__ = [
    "COEFFICIENTS",
    "COEFFICIENT_TABLE",
    "DESIGN_POINT",
    "DESIGN_POINTS",
    "INPUT_NAMES",
    "MODELS",
    "STATE_NAMES",
    "UNCERTAIN_COEFFICIENTS",
    "XCG_STUDY",
    "Doublet",
    "DoubletMetrics",
    "InverseFactor",
    "LPVModel",
    "Linearization",
    "MetricSummary",
    "NonAffineTerm",
    "ReproduceConfig",
    "SimulationResult",
    "TrimError",
    "TrimResult",
    "TrimRow",
    "UncertainCoefficient",
    "Weights",
    "coefficients",
    "doublet_metrics",
    "frequency_response_samples",
    "generalized_plant",
    "ideal_model",
    "linearize",
    "lpv_model",
    "plot_doublet_responses",
    "plot_frequency_responses",
    "reproduce",
    "simulate",
    "state_derivative",
    "summarize",
    "trim",
    "trim_table",
    "uncertain_matrix",
    "weighted_affine_plant",
    "weighted_lpv_plant",
    "weighted_nonaffine_terms",
]
