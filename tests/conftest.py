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


def require_scene_data(name: str) -> None:
    """Skip unless every shared data item the built-in scene ``name`` refers to is here (its
    meshes' built-in stand-ins would change the figures the tests check)."""
    from arlight.world.builtin_scenes import builtin_scene

    scene, _ = builtin_scene(name)
    specs = [s.file for s in scene.shapes if s.file] + [o.mesh for o in scene.virtual_objects]
    specs += [e.envmap for e in scene.emitters if e.envmap]
    specs += [m.texture.file for m in scene.materials.values() if m.texture and m.texture.file]
    for spec in specs:
        if spec.startswith("shared:"):
            require_shared(spec.removeprefix("shared:"))
