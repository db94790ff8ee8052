"""Shared test settings: a non-interactive matplotlib backend and hypothesis profiles."""

import os

import matplotlib
from hypothesis import HealthCheck, settings

matplotlib.use("Agg")
# the fixtures used with @given are pure factories, so sharing them across examples is safe
_quiet = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow]
settings.register_profile("default", deadline=None, max_examples=25, suppress_health_check=_quiet)
settings.register_profile(
    "ci", deadline=None, max_examples=25, derandomize=True, suppress_health_check=_quiet
)
settings.load_profile("ci" if os.environ.get("CI") else "default")
