"""Textures for scene materials, generated deterministically (or read from a file) as linear albedo.

Every kind gives an ``(R, R, 3)`` float32 image in [0, 1] that Mitsuba maps onto the surface's UV
square, tiled ``repeat`` times: ``checker`` alternates the two colours, ``noise`` blends them by
multi-octave value noise (wood, plaster, carpet), ``patches`` scatters saturated coloured
rectangles over the base colour (posters, book spines: texture for colour matching).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy import ndimage

from arlight.core.colour import hsv_to_rgb
from arlight.core.image_io import read_image
from arlight.world.scene import Texture

RESOLUTION = 256


def _noise(rng: np.random.Generator, resolution: int) -> np.ndarray:
    """Tileable multi-octave value noise in [0, 1], ``(R, R)``."""
    total = np.zeros((resolution, resolution))
    for octave, cells in enumerate((4, 8, 16, 32)):
        grid = rng.uniform(size=(cells, cells))
        layer = ndimage.zoom(np.tile(grid, (3, 3)), resolution / cells, order=3, mode="grid-wrap")
        total += layer[resolution:2 * resolution, resolution:2 * resolution] * 0.5**octave
    total -= total.min()
    return total / max(total.max(), 1e-9)


def make_texture(texture: Texture, albedo: tuple[float, float, float], base_dir: Path,
                 resolution: int = RESOLUTION) -> np.ndarray:
    """The texture's image, ``(R, R, 3)`` float32 linear albedo (a file keeps its own size)."""
    a, b = np.asarray(albedo, np.float32), np.asarray(texture.colour_b, np.float32)
    rng = np.random.default_rng(texture.seed)
    if texture.kind == "file":
        path = Path(texture.file) if Path(texture.file).is_absolute() else base_dir / texture.file
        return np.clip(read_image(path)[..., :3], 0.0, 1.0)
    if texture.kind == "checker":
        index = (np.arange(resolution) * 2 // resolution)
        mask = (index[:, None] + index[None, :]) % 2
        return np.where(mask[..., None] == 1, b, a).astype(np.float32)
    if texture.kind == "noise":
        t = _noise(rng, resolution)[..., None]
        return ((1.0 - t) * a + t * b).astype(np.float32)
    image = np.broadcast_to(a, (resolution, resolution, 3)).copy()
    for _ in range(24):
        x0, y0 = rng.integers(0, resolution - 16, 2)
        w, h = rng.integers(16, resolution // 3, 2)
        colour = hsv_to_rgb(np.array([rng.uniform(), rng.uniform(0.5, 0.9), rng.uniform(0.3, 0.85)]))
        image[y0:y0 + h, x0:x0 + w] = colour
    return image.astype(np.float32)
