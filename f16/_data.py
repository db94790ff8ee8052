"""Loading of the packaged F-16 data files (internal).

The JSON files live in ``f16/data`` (copied from the project's reference set, see
``f16/data/SOURCES.md``) and are read through `importlib.resources`, never from
outside the package.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any


@cache
def load(name: str) -> dict[str, Any]:
    """Return the parsed JSON file ``f16/data/<name>.json`` (cached)."""
    text = resources.files("f16").joinpath("data", f"{name}.json").read_text(encoding="utf-8")
    return json.loads(text)
