"""The radiance atlas (thesis 5.2.1): a UV atlas of the room's mesh whose texels hold world
position, normal, world-space area and the radiance the HDR cameras see there.

This module holds the data; projecting camera frames into it is the server's acquisition step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class RadianceAtlas:
    """position, normal: (R, R, 3) float32 (metres, unit); area: (R, R) float32 m^2 (0 where no
    surface); radiance: (R, R, 3) float32 W/(sr m^2)."""

    position: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    radiance: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """Texels on a surface: (R, R) bool."""
        return self.area > 0

    def intensity(self, radiance: np.ndarray | None = None) -> np.ndarray:
        """Radiant intensity of each texel (L * dA, W/sr per channel): (R, R, 3) float32."""
        radiance = self.radiance if radiance is None else radiance
        return (np.asarray(radiance, np.float32) * self.area[..., None]).astype(np.float32)
