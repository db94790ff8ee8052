"""What the benchmarks ran on: core count, CPU model and library versions."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def machine() -> dict:
    """nproc, CPU model and the versions of the numerical libraries."""
    import clarabel
    import cvxpy as cp
    import numpy as np
    import scipy

    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "cpu": cpu, "python": platform.python_version(),
            "numpy": np.__version__, "scipy": scipy.__version__, "cvxpy": cp.__version__,
            "clarabel": clarabel.__version__,
            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "unset")}
