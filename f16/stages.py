"""Atomic, resumable storage of the reproduction's stages.

Each finished stage is written as one ``.npz`` file (arrays, plus its scalars as
JSON) under ``<out>/stages/``, first to a temporary name and then renamed, so an
interrupted run never leaves a half-written stage.  ``--resume`` reloads the
stages whose recorded configuration matches the current one.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np


def _split(data: Any, arrays: dict[str, np.ndarray], prefix: str = "") -> Any:
    """Move every array of a nested dict into ``arrays`` and leave a marker in its place."""
    if isinstance(data, np.ndarray):
        arrays[prefix] = data
        return {"__array__": prefix}
    if isinstance(data, dict):
        return {k: _split(v, arrays, f"{prefix}.{k}" if prefix else k) for k, v in data.items()}
    return data


def _join(meta: Any, arrays) -> Any:
    if isinstance(meta, dict):
        if set(meta) == {"__array__"}:
            return np.array(arrays[meta["__array__"]])
        return {k: _join(v, arrays) for k, v in meta.items()}
    return meta


class StageStore:
    """Stage results of one run directory.

    Parameters
    ----------
    root : path
        The run's output directory; stages go to ``root/stages``.
    config : dict
        JSON-friendly configuration; a stored stage is reused only if it was
        made with the same configuration.
    resume : bool
        Whether stored stages may be reused at all.
    """

    def __init__(self, root, config: dict, *, resume: bool) -> None:
        self.dir = Path(root) / "stages"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.key = json.dumps(config, sort_keys=True, default=str)
        self.resume = resume

    def path(self, name: str) -> Path:
        """File of stage ``name``."""
        return self.dir / f"{name}.npz"

    def load(self, name: str) -> dict[str, Any] | None:
        """The stored stage, or None if absent, made with another config, or not resuming."""
        path = self.path(name)
        if not (self.resume and path.exists()):
            return None
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["__meta__"]))
            if meta.pop("__config__", None) != self.key:
                return None
            return _join(meta, data)

    def save(self, name: str, data: dict[str, Any]) -> None:
        """Write stage ``name`` atomically."""
        arrays: dict[str, np.ndarray] = {}
        scalars = _split(data, arrays)
        scalars["__config__"] = self.key
        tmp = self.dir / f".{name}.tmp.npz"
        np.savez_compressed(tmp, __meta__=np.array(json.dumps(scalars, default=float)), **arrays)
        tmp.replace(self.path(name))


def write_text_atomic(path: Path, text: str) -> None:
    """Write a text file via a temporary name and a rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
