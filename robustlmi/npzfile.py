"""Files of robustlmi's own (saved results, checkpoints): NumPy ``.npz`` with a JSON header.

Every file carries ``kind`` (what it is) and ``version`` in its header, is written atomically
(a temporary name, then a rename, so an interrupted write leaves the previous file intact) and
is read back with a `FileFormatError` naming the file and the reason
when it is missing, truncated, not an ``.npz`` written here, or of another kind.
"""

from __future__ import annotations

import json
import os
import stat
import zipfile
from pathlib import Path

import numpy as np

from .errors import FileFormatError, InputError

VERSION = 1


def writable_path(path, name: str = "path") -> Path:
    """Return ``path`` as a Path that a file can be written to, or raise naming ``name``.

    Refused: a value that is not a path, a path whose folder does not exist, and a path where
    something other than a regular file already is (a folder, a FIFO, a device).

    Raises
    ------
    InputError
        Saying what ``path`` is and what was expected.
    """
    if not isinstance(path, str | os.PathLike) or str(path) == "":
        raise InputError(f"{name} must be a file path (str or os.PathLike); got {path!r}")
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"{name}: the folder of {str(path)!r} does not exist")
    if path.exists() and not path.is_file():
        raise InputError(f"{name}: {str(path)!r} is {_what(path)}, not a file; give the path "
                         "of a file to write (e.g. a name inside that folder)")
    return path


def _what(path: Path) -> str:
    """``"a folder"``, ``"a FIFO"``... for a path that exists but is not a regular file."""
    mode = path.stat().st_mode
    for test, word in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device")):
        if test(mode):
            return word
    return "not a regular file"


def write(path, kind: str, meta: dict, arrays: dict[str, np.ndarray]) -> Path:
    """Write ``meta`` (JSON-friendly) and ``arrays`` to ``path`` atomically; return the path.

    Raises
    ------
    InputError
        ``path`` cannot take a file (`writable_path`), or the write failed (no
        permission, disk full); the previous file, if any, is left as it was.
    """
    path = writable_path(path)
    header = {"kind": kind, "version": VERSION, **meta}
    tmp = path.with_name(f".{path.name}.tmp.npz")
    try:
        np.savez(tmp, __header__=np.array(json.dumps(header)), **arrays)
        tmp.replace(path)
    except OSError as exc:
        raise InputError(f"could not write {str(path)!r}: {exc.strerror or exc}") from exc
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
    if not isinstance(path, str | os.PathLike) or str(path) == "":
        raise InputError(f"path must be a file path (str or os.PathLike); got {path!r}")
    path = Path(path)
    if not path.exists():
        raise FileFormatError(f"{str(path)!r} does not exist")
    if not path.is_file():  # a folder, or a FIFO that would block the read
        raise FileFormatError(f"{str(path)!r} is {_what(path)}, not a robustlmi {kind} file")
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
