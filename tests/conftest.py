from pathlib import Path

import pytest

FIXTURES = Path(__file__).parent / "fixtures"
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture
def fixtures() -> Path:
    return FIXTURES


def shared_data(name: str) -> Path:
    """Path of a set in ../shared/data, or skip the test where the data is absent."""
    path = SHARED / name
    if not path.exists():
        pytest.skip(f"{path} not available")
    return path
