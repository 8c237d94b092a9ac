"""Shared fixtures: the real data sets in ../shared/data (skipped with a reason when absent, never in CI)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = Path(os.environ.get("AEROMAP_SHARED_DATA", REPO_ROOT.parent / "shared" / "data"))


def shared_path(*parts: str) -> Path:
    """Path inside ../shared/data; skips the test when missing (fails under CI=true)."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        reason = f"real test data not found at {path} (set AEROMAP_SHARED_DATA)"
        if os.environ.get("CI"):
            pytest.fail(f"{reason}; CI must have ../shared/data")
        pytest.skip(reason)
    return path


@pytest.fixture
def shared_data() -> Path:
    return shared_path()
