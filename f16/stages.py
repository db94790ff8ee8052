"""Atomic, resumable, checked storage of the reproduction's stages.

Each finished stage is written as one ``.npz`` file under ``<out>/stages/``: its
arrays, plus one JSON entry ``__meta__`` holding the scalars, the run's
configuration and a manifest (the store's format and a SHA-256 checksum of every
array).  The file is written to a temporary name, flushed to disk and renamed,
so an interrupted run never leaves a half-written stage under the real name.

``--resume`` reloads a stage only if its file reads back completely, its manifest
matches its arrays and its configuration is the current one.  A truncated,
corrupted or foreign file (another program's ``.npz``, an older store format) is
named in one line, set aside as ``<name>.npz.damaged`` and the stage is
recomputed; it never ends the run with a zipfile traceback.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

STORE_FORMAT = "f16.stages/2"
"""Format of the stage files; a file with another (or no) format is not reused."""


class DamagedStageError(Exception):
    """A stage file that cannot be reused: truncated, corrupted or of another format."""


def _split(data: Any, arrays: dict[str, np.ndarray], prefix: str = "") -> Any:
    """Move every array of a nested dict into ``arrays`` and leave a marker in its place."""
    if isinstance(data, np.ndarray):
        arrays[prefix] = data
        return {"__array__": prefix}
    if isinstance(data, dict):
        return {k: _split(v, arrays, f"{prefix}.{k}" if prefix else k) for k, v in data.items()}
    return data


def _join(meta: Any, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(meta, dict):
        if set(meta) == {"__array__"}:
            if meta["__array__"] not in arrays:
                raise DamagedStageError(f"array {meta['__array__']!r} is missing")
            return arrays[meta["__array__"]]
        return {k: _join(v, arrays) for k, v in meta.items()}
    return meta


def _digest(arr: np.ndarray) -> str:
    """SHA-256 of an array's dtype, shape and bytes."""
    h = hashlib.sha256(f"{arr.dtype.str}{arr.shape}".encode())
    h.update(np.ascontiguousarray(arr).tobytes())
    return h.hexdigest()


def _stderr(text: str) -> None:
    print(text, file=sys.stderr)


def read_stage(path: Path) -> tuple[dict[str, Any], str]:
    """Read one stage file; return ``(data, configuration key)``.

    Raises
    ------
    DamagedStageError
        If the file is not a complete stage file of `STORE_FORMAT`.
    """
    try:
        with open(path, "rb") as fh:
            magic = fh.read(4)
    except OSError as exc:
        raise DamagedStageError(_reason(exc)) from exc
    if magic != b"PK\x03\x04":
        raise DamagedStageError("not an .npz archive")
    try:
        archive = np.load(path, allow_pickle=False)
    except Exception as exc:  # a damaged file can fail in many ways; all mean "recompute"
        raise DamagedStageError(_reason(exc)) from exc
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise DamagedStageError("not an .npz archive")
    with archive:
        try:
            return _read_archive(archive)
        except DamagedStageError:
            raise
        except Exception as exc:
            raise DamagedStageError(_reason(exc)) from exc


def _reason(exc: Exception) -> str:
    text = " ".join(str(exc).split())
    return f"unreadable: {type(exc).__name__}: {text[:120]}"


def _read_archive(archive) -> tuple[dict[str, Any], str]:
    if "__meta__" not in archive.files:
        raise DamagedStageError("not a stage file (no __meta__ entry)")
    meta = json.loads(str(archive["__meta__"]))
    if not isinstance(meta, dict) or meta.get("__format__") != STORE_FORMAT:
        found = meta.get("__format__", "none") if isinstance(meta, dict) else "none"
        raise DamagedStageError(f"store format {found!r}, expected {STORE_FORMAT!r}")
    manifest = meta.pop("__manifest__", None)
    key = meta.pop("__config__", None)
    meta.pop("__format__")
    if not isinstance(manifest, dict) or not isinstance(key, str):
        raise DamagedStageError("incomplete manifest")
    if set(archive.files) != set(manifest) | {"__meta__"}:
        raise DamagedStageError("its arrays differ from its manifest")
    arrays = {}
    for name, digest in manifest.items():
        arr = archive[name]
        if _digest(arr) != digest:
            raise DamagedStageError(f"array {name!r} fails its checksum")
        arrays[name] = arr
    return _join(meta, arrays), key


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
    log : callable, optional
        Receives one line for every stored stage that is not reused and why
        (damaged, foreign, other configuration); default: print to stderr.
    """

    def __init__(self, root, config: dict, *, resume: bool,
                 log: Callable[[str], None] | None = None) -> None:
        self.dir = Path(root) / "stages"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.key = json.dumps(config, sort_keys=True, default=str)
        self.resume = resume
        self.log = log or _stderr
        for stale in self.dir.glob(".*.tmp.npz"):  # left by a run killed while saving
            stale.unlink(missing_ok=True)

    def path(self, name: str) -> Path:
        """File of stage ``name``."""
        return self.dir / f"{name}.npz"

    def load(self, name: str) -> dict[str, Any] | None:
        """The stored stage, or None if absent, unusable, made with another config, or not
        resuming (an unusable file is set aside as ``<name>.npz.damaged`` and logged)."""
        path = self.path(name)
        if not (self.resume and path.exists()):
            return None
        try:
            data, key = read_stage(path)
        except DamagedStageError as exc:
            aside = path.with_name(path.name + ".damaged")
            path.replace(aside)
            self.log(f"stage {name}: {path} is damaged or foreign ({exc}); moved to "
                     f"{aside.name}, recomputing the stage")
            return None
        if key != self.key:
            self.log(f"stage {name}: {path} was made with another configuration; "
                     "recomputing the stage")
            return None
        return data

    def save(self, name: str, data: dict[str, Any]) -> None:
        """Write stage ``name`` atomically (temporary file, fsync, rename)."""
        arrays: dict[str, np.ndarray] = {}
        meta = _split(data, arrays)
        meta["__config__"] = self.key
        meta["__format__"] = STORE_FORMAT
        meta["__manifest__"] = {k: _digest(np.asarray(v)) for k, v in arrays.items()}
        tmp = self.dir / f".{name}.tmp.npz"
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, __meta__=np.array(json.dumps(meta, default=float)),
                                **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        tmp.replace(self.path(name))


def write_text_atomic(path: Path, text: str) -> None:
    """Write a text file via a temporary name and a rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
