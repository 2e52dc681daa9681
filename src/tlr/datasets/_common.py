"""Helpers the format readers share: number parsing and box checks with located errors."""

from __future__ import annotations

from pathlib import Path

from tlr.errors import TlrError


def number(value, where: str, name: str) -> float:
    """Parse a finite number or raise an error naming the file/record and the field."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise TlrError(f"{where}: field {name!r} should be a number, found {value!r}") from None
    if x != x or x in (float("inf"), float("-inf")):
        raise TlrError(f"{where}: field {name!r} should be finite, found {value!r}")
    return x


def checked_box(x1: float, y1: float, x2: float, y2: float, where: str) -> list[float]:
    if x2 < x1 or y2 < y1:
        raise TlrError(f"{where}: box ({x1}, {y1}, {x2}, {y2}) has xmax < xmin or ymax < ymin")
    return [x1, y1, x2, y2]


def require_file(path: Path, what: str) -> Path:
    if not path.exists():
        raise TlrError(f"{what} not found: {path}")
    if not path.is_file():
        raise TlrError(f"{what} is not a file: {path}")
    return path
