"""Files of robustlmi's own (saved results, checkpoints): NumPy ``.npz`` with a JSON header.

Every file carries ``kind`` (what it is) and ``version`` in its header, is written atomically
(a temporary name, then a rename, so an interrupted write leaves the previous file intact) and
is read back with a `FileFormatError` naming the file and the reason
when it is missing, truncated, not an ``.npz`` written here, or of another kind.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from .errors import FileFormatError, InputError

VERSION = 1


def write(path, kind: str, meta: dict, arrays: dict[str, np.ndarray]) -> Path:
    """Write ``meta`` (JSON-friendly) and ``arrays`` to ``path`` atomically; return the path."""
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"the folder of {str(path)!r} does not exist")
    header = {"kind": kind, "version": VERSION, **meta}
    tmp = path.with_name(f".{path.name}.tmp.npz")
    try:
        np.savez(tmp, __header__=np.array(json.dumps(header)), **arrays)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def read(path, kind: str, *, legacy_keys: tuple[str, ...] = ()) -> tuple[dict, dict]:
    """Read a file written by `write` with this ``kind``: ``(meta, arrays)``.

    ``legacy_keys``: a file from before headers existed is accepted if its ``meta`` entry is
    JSON and it has these arrays.

    Raises
    ------
    FileFormatError
        The file is missing, unreadable, not written by robustlmi or of another kind.
    """
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{str(path)!r} does not exist or is not a file")
    try:
        with np.load(path, allow_pickle=False) as data:
            names = set(data.files)
            if "__header__" in names:
                meta = json.loads(str(data["__header__"]))
            elif "meta" in names and legacy_keys and set(legacy_keys) <= names:
                meta = {"kind": kind, "version": 0, **json.loads(str(data["meta"]))}
            else:
                raise FileFormatError(
                    f"{str(path)!r} is not a robustlmi {kind} file (no header; arrays "
                    f"{sorted(names)[:6]})"
                )
            arrays = {k: np.array(data[k]) for k in names if k not in ("__header__", "meta")}
    except FileFormatError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise FileFormatError(
            f"{str(path)!r} is not a readable robustlmi {kind} file "
            f"({type(exc).__name__}: {exc})"
        ) from exc
    if not isinstance(meta, dict) or meta.get("kind") != kind:
        got = meta.get("kind") if isinstance(meta, dict) else type(meta).__name__
        raise FileFormatError(f"{str(path)!r} holds a {got!r}, not a robustlmi {kind}")
    return meta, arrays
