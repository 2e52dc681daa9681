"""Helpers the tests share (imported as ``from helpers import ...``)."""

from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def shared_data(name: str) -> Path:
    """Path of a set in ../shared/data, or skip the test where the data is absent."""
    path = SHARED / name
    if not path.exists():
        pytest.skip(f"{path} not available")
    return path
