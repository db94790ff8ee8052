"""robustlmi: probabilistic and deterministic robust LMIs on CVXPY.

State a robust LMI symbolically with CVXPY (uncertain ``cp.Parameter``s carry
distributions), then solve it deterministically with Clarabel (nominal,
vertices, grid, scenario) or randomly (the ellipsoid algorithm with Oishi's
stopping rule, central or deep cuts; the Calafiore-Polyak stochastic subgradient
method; a sequential scenario method), and measure the probability of feasibility
by Monte Carlo.

Subpackages and modules: `robustlmi.lpv` (gridded LPV synthesis),
`robustlmi.plotting` (figures; matplotlib is imported on first use),
`robustlmi.limits` (the memory and time limits checked before large work),
`robustlmi.status` (status words), `robustlmi.methods` (the methods
table), `robustlmi.parallel` (``executor=``: serial, processes or Dask) and
`robustlmi.testproblems` (synthetic problems, imported explicitly).
"""

from . import definiteness, limits, lpv, methods, parallel, plotting, status
from .affine import AffineLMI, EigenResult
from .bisection import BisectionResult, BisectionStep, bisect
from .compare import Comparison, ComparisonRow, compare
from .ellipsoid import (
    EllipsoidResult,
    ellipsoid,
    kappa,
    log_ellipsoid_volume,
    log_unit_ball_volume,
    log_volume_ratio,
    max_updates,
)
from .errors import (
    FileFormatError,
    InputError,
    NotAffineError,
    ParallelError,
    RobustLMIError,
    SolverError,
    TooLargeError,
)
from .gradient import GradientResult, gradient
from .methods import run_many, run_seeds
from .probability import (
    ProbabilityResult,
    clopper_pearson,
    probability_of_feasibility,
    scenario_sample_size,
)
from .problem import DEFAULT_MARGIN, InaccurateSolutionWarning, RobustLMI, SDPResult
from .randomized_loop import CheckpointWarning
from .sequential import SequentialResult, SequentialSchedule, sequential, sequential_schedule
from .svec import smat, svec
from .uncertainty import Derived, Distribution, TruncatedNormal, UncertaintySet, Uniform

__all__ = [
    "DEFAULT_MARGIN",
    "AffineLMI",
    "BisectionResult",
    "BisectionStep",
    "CheckpointWarning",
    "Comparison",
    "ComparisonRow",
    "Derived",
    "Distribution",
    "EigenResult",
    "EllipsoidResult",
    "FileFormatError",
    "GradientResult",
    "InaccurateSolutionWarning",
    "InputError",
    "NotAffineError",
    "ParallelError",
    "ProbabilityResult",
    "RobustLMI",
    "RobustLMIError",
    "SDPResult",
    "SequentialResult",
    "SequentialSchedule",
    "SolverError",
    "TooLargeError",
    "TruncatedNormal",
    "UncertaintySet",
    "Uniform",
    "bisect",
    "clopper_pearson",
    "compare",
    "definiteness",
    "ellipsoid",
    "gradient",
    "kappa",
    "limits",
    "log_ellipsoid_volume",
    "log_unit_ball_volume",
    "log_volume_ratio",
    "lpv",
    "max_updates",
    "methods",
    "parallel",
    "plotting",
    "probability_of_feasibility",
    "run_many",
    "run_seeds",
    "scenario_sample_size",
    "sequential",
    "sequential_schedule",
    "smat",
    "status",
    "svec",
]
