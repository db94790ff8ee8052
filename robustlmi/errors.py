"""Exception types of robustlmi.

Every error raised at the API boundary is one of these, so a caller can catch
the library's own complaints without catching unrelated NumPy or CVXPY errors.
"""

from __future__ import annotations


class RobustLMIError(Exception):
    """Base class of every exception raised by robustlmi."""


class InputError(RobustLMIError, ValueError):
    """An argument has the wrong type, shape or value; the message names it."""


class NotAffineError(InputError):
    """A block is not affine in the variables, or the uncertainty enters it non-affinely."""


class TooLargeError(InputError):
    """The work asked for would exceed the memory or time limits of `robustlmi.limits`.

    Raised before the work starts; the message gives the predicted size and the
    limit, which can be raised by assigning to ``robustlmi.limits.MAX_MEMORY_BYTES``
    or ``robustlmi.limits.MAX_SECONDS``.
    """


class SolverError(RobustLMIError, RuntimeError):
    """A solver failed in a way that is not a mathematical status (infeasible, unbounded)."""


class FileFormatError(InputError):
    """A file given to the toolkit is not what it should be: missing, truncated, not written by
    robustlmi, or of another kind (e.g. a checkpoint where a saved result was expected)."""


class NotYetSupportedError(RobustLMIError, NotImplementedError):
    """An option that this version does not support yet (the message says which)."""


class ParallelError(RobustLMIError, RuntimeError):
    """A parallel task failed or its worker died; the run produced no partial result."""
