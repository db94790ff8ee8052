"""Nonlinear longitudinal F-16 model and the paper reproduction (section IV).

Public names: the batched dynamics (:func:`state_derivative`), trim (:func:`trim`),
linearisation (:func:`linearize`), the uncertain LPV model (:func:`lpv_model`), the weighted
model-following generalized plant (:func:`generalized_plant`) and Figure 1
(:func:`plot_frequency_responses`).
"""

from .aero import COEFFICIENTS, MODELS, coefficients
from .dynamics import INPUT_NAMES, STATE_NAMES, state_derivative
from .trim import TrimError, TrimResult, trim

__all__ = [
    "COEFFICIENTS",
    "INPUT_NAMES",
    "MODELS",
    "STATE_NAMES",
    "TrimError",
    "TrimResult",
    "coefficients",
    "state_derivative",
    "trim",
]
