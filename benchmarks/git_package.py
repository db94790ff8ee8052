"""Import a package of this repository as it was at an older commit, beside today's.

``package_at("robustlmi", "fd855a7")`` unpacks ``git archive fd855a7 robustlmi`` into a
temporary folder and imports it as ``robustlmi_fd855a7``; a package whose modules import each
other relatively is then self-contained, so the old code runs in the same process as the new
one (a benchmark times both in one run). It needs a clone with its git history.
"""

from __future__ import annotations

import importlib
import io
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path
from types import ModuleType

REPO = Path(__file__).resolve().parent.parent


def package_at(package: str, commit: str) -> ModuleType:
    """Import ``package`` of ``commit`` as ``<package>_<commit>`` (unpacked once per commit)."""
    name = f"{package}_{commit}"
    root = Path(tempfile.gettempdir()) / f"{package}-bench-{commit}"
    if not (root / name / "__init__.py").exists():
        try:
            data = subprocess.run(["git", "-C", str(REPO), "archive", commit, package],
                                  capture_output=True, check=True).stdout
        except (OSError, subprocess.CalledProcessError) as exc:
            raise SystemExit(f"cannot read {package} at commit {commit} from git ({exc}); "
                             "run from a clone with its history") from exc
        tmp = Path(tempfile.mkdtemp(dir=tempfile.gettempdir()))
        with tarfile.open(fileobj=io.BytesIO(data)) as tar:
            tar.extractall(tmp, filter="data")
        root.mkdir(parents=True, exist_ok=True)
        (tmp / package).replace(root / name)
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    return importlib.import_module(name)
