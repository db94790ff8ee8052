"""The aircraft: the nonlinear longitudinal F-16 and its uncertain LPV model.

Atmosphere (`atmosphere`), engine (`engine`), aero
data (`aero`, the packaged tables in ``f16/aircraft/data``), equations of
motion (`dynamics`), the compiled plant for the campaigns
(`plant_kernel`), trim (`trim`), linearisation
(`linearize`), the uncertain quantities (`uncertainty`),
the gridded LPV model (`lpv_model`) and the sensitivity tables
(`sensitivity`). Imports nothing of ``f16`` outside this room.
"""

from .aero import COEFFICIENTS, MODELS, coefficients
from .dynamics import INPUT_NAMES, STATE_NAMES, state_derivative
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
from .trim import TrimError, TrimResult, trim
from .uncertainty import COEFFICIENT_TABLE, UNCERTAIN_COEFFICIENTS, UncertainCoefficient

__all__ = [
    "COEFFICIENTS", "COEFFICIENT_TABLE", "DESIGN_POINT", "DESIGN_POINTS", "INPUT_NAMES",
    "MODELS", "STATE_NAMES", "UNCERTAIN_COEFFICIENTS", "XCG_STUDY", "InverseFactor",
    "LPVModel", "Linearization", "NonAffineTerm", "TrimError", "TrimResult", "TrimRow",
    "UncertainCoefficient", "coefficients", "linearize", "lpv_model", "state_derivative",
    "trim", "trim_table",
]
