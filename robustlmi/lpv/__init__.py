"""Generic gridded LPV induced-L2 synthesis for any plant.

LMIs (13)-(15) for nominal, gridded and uncertain plants (any D11, D12/D21 of any
rank, D22 by loop shifting), the controller from (R, S) (the paper's (16)-(18) or the
closed-loop LMI), the check (20), and `hinfsyn`, the one call from a plant
(also a ``control.StateSpace``) to a verified controller.

Modules, in import order (none imports a later one): ``plant`` → ``parametric`` (plants
as functions of ρ) → ``lyapunov`` (basis functions and rate bounds) → ``conditioning`` →
``synthesis`` → ``reconstruction`` → ``controller`` → ``closedloop`` → ``analysis``
(`lpvnorm`) → ``continuum`` (`verify_continuum`, refinement) → ``design``
(`hinfsyn`); ``oracle`` (the sampling oracle of (13)-(15) over (ρ, ρ̇, Δ)) after
``synthesis``; ``norms`` (the independent H∞ norm) depends on nothing here and
``example_plants`` (published test plants) on ``plant`` and ``parametric`` only.
"""

from . import example_plants
from .analysis import LPVNormResult, gridded_closed_loops, lpvnorm
from .closedloop import (
    ClosedLoop,
    ClosedLoopCheck,
    ControllerCheck,
    check_closed_loop_lmi,
    check_lmi20,
    closed_loop,
    closed_loop_lmi,
    closed_loop_lmi_probability,
    closed_loop_lmi_problem,
    closed_loop_matrices,
    lmi20,
    lmi20_problem,
    probability_lmi20,
    verify_controller,
)
from .conditioning import Conditioning, balancing_transform, state_scaling
from .continuum import ContinuumCheck, Refinement, verify_continuum
from .controller import (
    ControllerFormula,
    FormulaTable,
    LPVController,
    RateOutsideBoundsWarning,
    formula_table_accuracy,
    synthesize_controller,
)
from .design import HinfsynResult, hinfsyn
from .lyapunov import LyapunovBasis, lyapunov_basis
from .norms import hinf_norm
from .oracle import HinfSamplingOracle
from .parametric import InterpolationAccuracy, ParametricPlant
from .plant import (
    GeneralizedPlant,
    GriddedPlant,
    NonAffineTerm,
    UncertainPlant,
    as_gridded,
    as_plant,
    check_regular,
)
from .reconstruction import (
    CouplingFactors,
    controller_from_hats,
    controller_matrices,
    controller_matrices_explicit,
    controller_matrices_lmi,
    coupling_factors,
    is_regular,
    loop_shift,
    lyapunov_matrix,
)
from .synthesis import (
    DEFAULT_SOLVER_OPTIONS,
    HinfLMIs,
    NominalHinfResult,
    RobustHinfProblem,
    diagnose_infeasible,
    hinf_lmis,
    lmi_max_eigenvalues,
    nominal_hinf,
    null_space_bases,
    robust_hinf_problem,
)

__all__ = [
    "DEFAULT_SOLVER_OPTIONS",
    "ClosedLoop",
    "ClosedLoopCheck",
    "Conditioning",
    "ContinuumCheck",
    "ControllerCheck",
    "ControllerFormula",
    "CouplingFactors",
    "FormulaTable",
    "GeneralizedPlant",
    "GriddedPlant",
    "HinfLMIs",
    "HinfSamplingOracle",
    "HinfsynResult",
    "InterpolationAccuracy",
    "LPVController",
    "LPVNormResult",
    "LyapunovBasis",
    "NominalHinfResult",
    "NonAffineTerm",
    "ParametricPlant",
    "RateOutsideBoundsWarning",
    "Refinement",
    "RobustHinfProblem",
    "UncertainPlant",
    "as_gridded",
    "as_plant",
    "balancing_transform",
    "check_closed_loop_lmi",
    "check_lmi20",
    "check_regular",
    "closed_loop",
    "closed_loop_lmi",
    "closed_loop_lmi_probability",
    "closed_loop_lmi_problem",
    "closed_loop_matrices",
    "controller_from_hats",
    "controller_matrices",
    "controller_matrices_explicit",
    "controller_matrices_lmi",
    "coupling_factors",
    "diagnose_infeasible",
    "example_plants",
    "formula_table_accuracy",
    "gridded_closed_loops",
    "hinf_lmis",
    "hinf_norm",
    "hinfsyn",
    "is_regular",
    "lmi20",
    "lmi20_problem",
    "lmi_max_eigenvalues",
    "loop_shift",
    "lpvnorm",
    "lyapunov_basis",
    "lyapunov_matrix",
    "nominal_hinf",
    "null_space_bases",
    "probability_lmi20",
    "robust_hinf_problem",
    "state_scaling",
    "synthesize_controller",
    "verify_continuum",
    "verify_controller",
]
