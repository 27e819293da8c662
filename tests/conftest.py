"""Shared fixtures: the real data folder (skipped with a reason when absent) and seeded RNGs."""

from __future__ import annotations

import numpy as np
import pytest

from arlight.core.shared_data import shared_data


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def require_shared(relative: str):
    """Path of a shared data item, or skip the test saying what is missing."""
    path = shared_data(relative)
    if path is None:
        pytest.skip(f"shared data '{relative}' is not available (expected under ../shared/data)")
    return path
