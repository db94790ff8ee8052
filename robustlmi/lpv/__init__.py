"""Generic gridded LPV induced-L2 synthesis: LMIs (13)-(15), controller (16)-(18), check (20)."""

from .closedloop import (
    ClosedLoop,
    ClosedLoopCheck,
    check_lmi20,
    closed_loop,
    lmi20,
    lmi20_problem,
    lyapunov_matrix,
    probability_lmi20,
)
from .controller import (
    CouplingFactors,
    LPVController,
    controller_matrices,
    coupling_factors,
    synthesize_controller,
)
from .norms import hinf_norm
from .plant import GeneralizedPlant, GriddedPlant, UncertainPlant, check_regular
from .synthesis import (
    DEFAULT_SOLVER_OPTIONS,
    HinfLMIs,
    NominalHinfResult,
    RobustHinfProblem,
    as_gridded,
    hinf_lmis,
    nominal_hinf,
    null_space_bases,
    robust_hinf_problem,
    state_scaling,
)

__all__ = [
    "DEFAULT_SOLVER_OPTIONS",
    "ClosedLoop",
    "ClosedLoopCheck",
    "CouplingFactors",
    "GeneralizedPlant",
    "GriddedPlant",
    "HinfLMIs",
    "LPVController",
    "NominalHinfResult",
    "RobustHinfProblem",
    "UncertainPlant",
    "as_gridded",
    "check_lmi20",
    "check_regular",
    "closed_loop",
    "controller_matrices",
    "coupling_factors",
    "hinf_lmis",
    "hinf_norm",
    "lmi20",
    "lmi20_problem",
    "lyapunov_matrix",
    "nominal_hinf",
    "null_space_bases",
    "probability_lmi20",
    "robust_hinf_problem",
    "state_scaling",
    "synthesize_controller",
]
