"""The radiance atlas (thesis 5.2.1): a UV atlas of the room's mesh whose texels hold world
position, normal, world-space area and the radiance the HDR cameras see there.

Only surface texels are kept, as flat lists: every per-texel step of the server (projection,
split, sampling, clustering) then touches texels that carry light and never the atlas's empty
gutters. :meth:`RadianceAtlas.image` lays any per-texel value back out as the R x R picture.
This module holds the data; projecting camera frames into it is the server's acquisition step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class RadianceAtlas:
    """resolution: R (texels per side); texels: (K,) int64 flat row-major indices of the surface
    texels in the R x R atlas; position, normal: (K, 3) float32 (metres, unit); area: (K,) float32
    m^2 (> 0); radiance: (K, 3) float32 W/(sr m^2)."""

    resolution: int
    texels: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    area: np.ndarray
    radiance: np.ndarray

    @classmethod
    def from_images(cls, position: np.ndarray, normal: np.ndarray, area: np.ndarray,
                    radiance: np.ndarray | None = None) -> RadianceAtlas:
        """The surface texels (area > 0) of R x R images: position, normal, radiance (R, R, 3), area (R, R)."""
        if area.ndim != 2 or area.shape[0] != area.shape[1] or position.shape != area.shape + (3,):
            raise ValueError(f"an atlas needs square (R, R) images, got area {area.shape}, position {position.shape}")
        texels = np.flatnonzero(area.ravel() > 0)
        radiance = np.zeros_like(position) if radiance is None else radiance
        flat = (np.asarray(image, np.float32).reshape(-1, *image.shape[2:])[texels]
                for image in (position, normal, area, radiance))
        return cls(area.shape[0], texels, *flat)

    @property
    def count(self) -> int:
        return len(self.texels)

    def subset(self, index: np.ndarray) -> RadianceAtlas:
        """The texels ``index`` (indices into this atlas's lists), same resolution."""
        return RadianceAtlas(self.resolution, self.texels[index], self.position[index], self.normal[index],
                             self.area[index], self.radiance[index])

    def with_radiance(self, radiance: np.ndarray) -> RadianceAtlas:
        return RadianceAtlas(self.resolution, self.texels, self.position, self.normal, self.area,
                             np.asarray(radiance, np.float32).reshape(-1, 3))

    def intensity(self, radiance: np.ndarray | None = None) -> np.ndarray:
        """Radiant intensity of each texel (L * dA, W/sr per channel): (K, 3) float32."""
        radiance = self.radiance if radiance is None else radiance
        return (np.asarray(radiance, np.float32) * self.area[:, None]).astype(np.float32)

    def image(self, values: np.ndarray, fill: float = 0.0) -> np.ndarray:
        """Per-texel values (K, ...) laid out as the (R, R, ...) atlas, ``fill`` off the surface."""
        values = np.asarray(values)
        out = np.full((self.resolution * self.resolution,) + values.shape[1:], fill, values.dtype)
        out[self.texels] = values
        return out.reshape((self.resolution, self.resolution) + values.shape[1:])
