"""Quality presets of NEI rendering, exactly as thesis section 7.6.4 defines them:

- ``low`` and ``med``: 16 samples for material estimation, for the differential background
  (cache size 8) and for the virtual object, whose volume is 32^3; ``low`` omits self-shadow
  tests, ``med`` tests visibility only;
- ``high``: 64 samples for material estimation and for the differential background (cache size
  32), 128 for the virtual object, a 128 x 96 x 96 volume and a secondary bounce.
"""

from __future__ import annotations

from dataclasses import dataclass

from arlight.nei.object.shading import SelfShadow


@dataclass(frozen=True)
class Quality:
    """Sample counts per pixel, the differential cache size |Ha|, the object volume's voxels
    (X, Y, Z) and the self-shadow mode of the object's shading."""

    name: str
    material_samples: int
    differential_samples: int
    cache: int
    object_samples: int
    object_volume: tuple[int, int, int]
    self_shadow: SelfShadow


PRESETS = {
    "low": Quality("low", 16, 16, 8, 16, (32, 32, 32), "none"),
    "med": Quality("med", 16, 16, 8, 16, (32, 32, 32), "visibility"),
    "high": Quality("high", 64, 64, 32, 128, (128, 96, 96), "bounce"),
}


def preset(name: str) -> Quality:
    """The preset called ``name``; ValueError naming the choices otherwise."""
    if name not in PRESETS:
        raise ValueError(f"unknown quality {name!r}: use {', '.join(PRESETS)}")
    return PRESETS[name]
