"""robustlmi: probabilistic and deterministic robust LMIs on CVXPY."""

from . import lpv
from .errors import InputError, NotAffineError, RobustLMIError, SolverError

__all__ = ["InputError", "NotAffineError", "RobustLMIError", "SolverError", "lpv"]
