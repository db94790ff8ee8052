"""The aircraft: the nonlinear longitudinal F-16 and its uncertain LPV model.

Atmosphere (`f16.aircraft.atmosphere`), engine (`f16.aircraft.engine`), aero
data (`f16.aircraft.aero`, the packaged tables in ``f16/aircraft/data``), equations of
motion (`f16.aircraft.dynamics`), the compiled plant for the campaigns
(`f16.aircraft.plant_kernel`), trim (`f16.aircraft.trim`), linearisation
(`f16.aircraft.linearize`), the uncertain quantities (`f16.aircraft.uncertainty`),
the gridded LPV model (`f16.aircraft.lpv_model`) and the sensitivity tables
(`f16.aircraft.sensitivity`). Imports nothing of ``f16`` outside this room.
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
    ModelNonAffineTerm,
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
    "LPVModel", "Linearization", "ModelNonAffineTerm", "NonAffineTerm", "TrimError",
    "TrimResult", "TrimRow", "UncertainCoefficient", "coefficients", "linearize", "lpv_model",
    "state_derivative", "trim", "trim_table",
]
