"""Control: the weights, the weighted model-following interconnection, the pilot command.

`interconnection` builds the weighted generalized plant of the paper's
Figure 3 from the aircraft's LPV model; `command` is the flight-path
doublet and its ideal response; `parametric` the weighted plant at any
(V, α) of the envelope (`parametric_model`); `settings` holds the
margins and solver tolerances of the synthesis SDPs that both pipelines share. Imports only
``f16.aircraft`` (and ``robustlmi``).
"""

from .command import Doublet, ideal_response
from .interconnection import (
    Weights,
    generalized_plant,
    ideal_model,
    uncertain_matrix,
    weighted_affine_plant,
    weighted_lpv_plant,
    weighted_nonaffine_terms,
)
from .parametric import parametric_model
from .settings import NOMINAL_MARGIN, NOMINAL_SOLVER_OPTIONS, VERTEX_SOLVER_OPTIONS

__all__ = [
    "NOMINAL_MARGIN",
    "NOMINAL_SOLVER_OPTIONS",
    "VERTEX_SOLVER_OPTIONS",
    "Doublet",
    "Weights",
    "generalized_plant",
    "ideal_model",
    "ideal_response",
    "parametric_model",
    "uncertain_matrix",
    "weighted_affine_plant",
    "weighted_lpv_plant",
    "weighted_nonaffine_terms",
]
