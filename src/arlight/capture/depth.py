"""Depth maps as the capture formats store them, and depth from another camera brought into the
colour camera.

Stored depth is a 16-bit PNG of integer units (``scale`` metres each), an OpenEXR image of
metres (its first channel; half or full float), or a NumPy ``.npy`` array (integers times
``scale``, or floats in metres). Phone LiDAR apps store it at a fraction of the colour
resolution (Stray Scanner and Record3D: 256 x 192 beside 1920 x 1440), and ScanNet from a
separate depth camera with its own intrinsics; both are registered to the colour camera (the
same centre and axes), so a colour pixel's depth is the depth camera's value along the same
ray. :func:`resample_depth` takes, for each colour pixel, the nearest of the four depth pixels
around its ray that holds a value: never an interpolation, so no depth is invented across an
edge between a near and a far surface.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arlight.core.cameras import PinholeCamera
from arlight.core.image_io import ImageError, read_image, read_raw


class DepthError(ValueError):
    """A depth or confidence file cannot be read as one; names the file and the fault."""


def read_depth(path: Path, scale: float = 1e-3, invalid: tuple[int, ...] = (0,)) -> np.ndarray:
    """The depth map stored at ``path``: (h, w) float32 metres along the optical axis, 0 where unknown.

    Args:
        path: a ``.png`` (integer units), ``.exr`` (metres) or ``.npy`` file.
        scale: metres per stored integer unit (PNG, integer ``.npy``).
        invalid: stored integers that mean "no depth".
    """
    path = Path(path)
    suffix = path.suffix.lower()
    try:
        if suffix == ".exr":
            raw = read_image(path)[..., 0]
            depth = raw.astype(np.float32)
        elif suffix == ".npy":
            raw = np.load(path, allow_pickle=False)
            depth = raw.astype(np.float32) * (np.float32(scale) if np.issubdtype(raw.dtype, np.integer) else 1.0)
        else:
            raw = read_raw(path)
            depth = raw.astype(np.float32) * np.float32(scale)
    except (ImageError, OSError, ValueError) as error:
        raise DepthError(f"{path}: cannot read depth ({error})") from error
    if raw.ndim != 2:
        raise DepthError(f"{path}: depth must have one channel, got shape {raw.shape}")
    bad = ~np.isfinite(depth) | (depth < 0)
    if np.issubdtype(raw.dtype, np.integer):
        bad |= np.isin(raw, invalid)
    depth[bad] = 0.0
    return depth


def read_confidence(path: Path) -> np.ndarray:
    """A per-pixel depth confidence map (the phone apps' 0 low, 1 medium, 2 high): (h, w) int."""
    try:
        raw = read_raw(path)
    except ImageError as error:
        raise DepthError(str(error)) from error
    if raw.ndim == 3:
        raw = raw[..., 0]
    return raw.astype(np.int64)


def resample_depth(depth: np.ndarray, depth_camera: PinholeCamera, colour_camera: PinholeCamera) -> np.ndarray:
    """Depth of a registered depth camera seen by the colour camera, without interpolation.

    Args:
        depth: (h, w) float32 metres, 0 where unknown, of ``depth_camera``.
        depth_camera: its intrinsics (the same optical centre and axes as the colour camera).
        colour_camera: the camera to resample into.

    Returns:
        (H, W) float32 metres at ``colour_camera``'s size: at each pixel the value of the nearest
        of the four depth pixels around its ray that has one, 0 where none of them does.
    """
    h, w = depth.shape
    if (h, w) != (depth_camera.height, depth_camera.width):
        raise ValueError(f"depth is {w}x{h}, its camera {depth_camera.width}x{depth_camera.height}")
    u = (np.arange(colour_camera.width) - colour_camera.cx) / colour_camera.fx * depth_camera.fx + depth_camera.cx
    v = (np.arange(colour_camera.height) - colour_camera.cy) / colour_camera.fy * depth_camera.fy + depth_camera.cy
    uu, vv = np.meshgrid(u, v)
    best = np.zeros(uu.shape, np.float32)
    best_distance = np.full(uu.shape, np.inf)
    for du in (0, 1):
        for dv in (0, 1):
            x, y = np.floor(uu).astype(np.int64) + du, np.floor(vv).astype(np.int64) + dv
            inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
            value = np.where(inside, depth[np.clip(y, 0, h - 1), np.clip(x, 0, w - 1)], 0.0)
            distance = (x - uu) ** 2 + (y - vv) ** 2
            better = (value > 0) & (distance < best_distance)
            best = np.where(better, value, best)
            best_distance = np.where(better, distance, best_distance)
    return best.astype(np.float32)
