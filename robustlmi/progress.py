"""Progress bars of the toolkit (tqdm), sparse where nobody watches them live.

On a terminal a bar redraws itself in place (tqdm's ``\\r`` updates, at most ten a second).
Where stderr is not a terminal (a log file, a pipe, a CI job) those redraws pile up as
hundreds of ``\\r``-separated copies of the bar; there `bar` writes one plain line at
most every `LOG_INTERVAL` seconds (and the final state), each ending in a newline. In a
Jupyter notebook (stderr is ipykernel's stream) tqdm's widget is kept.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from typing import Any, TextIO

LOG_INTERVAL: float = 30.0
"""Seconds between two progress lines where stderr is not a terminal."""


class _Lines:
    """A stream for tqdm that turns each redraw (``\\r`` + text) into one line of its own."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def write(self, text: str) -> None:
        for piece in text.replace("\r", "\n").split("\n"):
            piece = piece.replace("\x1b[A", "").rstrip()  # cursor-up of stacked bars
            if piece:
                self.stream.write(piece + "\n")

    def flush(self) -> None:
        self.stream.flush()


@functools.cache
def _sparse(base: type) -> type:
    """``base`` (a tqdm class) redrawing at most once every `LOG_INTERVAL` seconds,
    whoever asks (tqdm's own updates or an explicit ``refresh()``); ``close()`` still writes
    the final state."""

    class SparseBar(base):
        _last_line = -math.inf

        def refresh(self, *args, **kwargs):
            now = time.monotonic()
            if now - self._last_line < LOG_INTERVAL:
                return False
            self._last_line = now
            return super().refresh(*args, **kwargs)

    return SparseBar


def is_terminal(stream: Any = None) -> bool:
    """Whether ``stream`` (default: ``sys.stderr`` now) is an interactive terminal."""
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty()) if callable(isatty) else False
    except (OSError, ValueError):  # a closed stream
        return False


def bar(total: float | None, desc: str, unit: str, **options: Any):
    """A tqdm bar on stderr: live on a terminal, a line every `LOG_INTERVAL` s elsewhere.

    Parameters
    ----------
    total : float or None
        The bar's total (None: unknown).
    desc, unit : str
        tqdm's label and unit.
    **options
        Further tqdm arguments (``leave``, ``position``...).
    """
    from tqdm.auto import tqdm  # imported when a bar is asked for

    stream = sys.stderr
    if is_terminal(stream) or type(stream).__module__.startswith("ipykernel"):
        return tqdm(total=total, desc=desc, unit=unit, **options)  # live (or a widget)
    options.pop("position", None)  # stacked bars move the cursor up: no use in a log
    options = {"file": _Lines(stream), "mininterval": LOG_INTERVAL, "ascii": True,
               "ncols": 100, **options}
    return _sparse(tqdm)(total=total, desc=desc, unit=unit, **options)
