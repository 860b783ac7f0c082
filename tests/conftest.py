"""Shared test helpers: the read-only ``../shared`` folder (skipped when absent)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import settings

# Property tests check results, never speed: no per-example deadline (a busy machine makes
# examples many times slower; hypothesis would call that a failure).
settings.register_profile("motionref", deadline=None)
settings.load_profile("motionref")



def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The browser tests first (one xdist worker runs them as a group, `--dist loadgroup`): they are
    the longest file, so the other workers share the rest meanwhile instead of waiting at the end."""
    items.sort(key=lambda item: 0 if item.get_closest_marker("xdist_group") else 1)


SHARED = Path(__file__).resolve().parents[1].parent / "shared"


def shared_path(*parts: str) -> Path:
    """A path inside ``../shared``; skips the test when it is not there (a user's clone)."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"{path} not available")
    return path
