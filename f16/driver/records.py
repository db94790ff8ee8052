"""Typed stage records: one dataclass per stage, with `to_json` / `from_json`.

A stage returns its record; the run context stores ``record.to_json()`` (plain values and
NumPy arrays, the stage store splits the arrays out) and rebuilds a stored stage with
``Record.from_json(data)``. A stored stage whose fields are not the record's (written by an
older version) raises `OlderStageError`, and the stage is recomputed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Self

from .store import OlderStageError


class _Absent:
    """The value of an optional field that a stage left out (not None: None is a value)."""

    def __repr__(self) -> str:
        return "ABSENT"

    def __bool__(self) -> bool:
        return False


ABSENT: Any = _Absent()
"""Marks an optional field that the stage did not reach (absent from `StageRecord.to_json`)."""


@dataclass
class StageRecord:
    """Base of the typed stage records (a dataclass whose fields are the stage's data).

    ``OPTIONAL`` names the fields that a stage may leave out: `ABSENT` there (their default),
    and then absent from `to_json`.
    """

    OPTIONAL: ClassVar[tuple[str, ...]] = ()

    def to_json(self) -> dict[str, Any]:
        """The record as a dict of plain values and arrays, in field order (what is stored)."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if getattr(self, f.name) is not ABSENT}

    def has(self, name: str) -> bool:
        """Whether the stage reached the optional field ``name``."""
        return getattr(self, name) is not ABSENT

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Self:
        """The record of a stored stage (the inverse of `to_json`).

        Raises
        ------
        OlderStageError
            When ``data`` has other fields than the record (a stage of an older version).
        """
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(names))
        missing = sorted(n for n in names if n not in data and n not in cls.OPTIONAL)
        if unknown or missing:
            raise OlderStageError(
                f"{cls.__name__} fields differ: " + "; ".join(
                    part for part in (f"missing {missing}" if missing else "",
                                      f"unknown {unknown}" if unknown else "") if part))
        return cls(**{n: data[n] for n in names if n in data})


__all__ = ["ABSENT", "StageRecord"]
