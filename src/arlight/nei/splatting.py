"""Splatting environment samples into a camera: the G-buffer (depth, normal, radiance) of the
point cloud, the reference image of the next frame's colour compensation (thesis section 7.1).

Each sample lands on one pixel; a scatter-min keeps the nearest depth per pixel and the samples
within ``depth_tolerance`` of it are averaged (a soft z-buffer); push-pull then fills the holes.
Runs as Dr.Jit kernels over the hash grid's device arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from arlight.core.backend import mitsuba
from arlight.core.cameras import PinholeCamera
from arlight.nei.device_projection import project_to_pixels
from arlight.nei.hash_grid import HashGrid
from arlight.nei.push_pull import push_pull


@dataclass
class SplatBuffer:
    """depth: (H, W) metres (0 = empty); normal (world space), radiance: (H, W, 3); coverage:
    (H, W) bool (pixels a sample really landed on). After :meth:`filled`, holes are interpolated."""

    depth: np.ndarray
    normal: np.ndarray
    radiance: np.ndarray
    coverage: np.ndarray

    def filled(self, footprint: int = 1) -> "SplatBuffer":
        """Push-pull filled copy. Its coverage marks the pixels within ``footprint`` pixels of a
        measured one: a sparse cloud's samples stand for a small disk, not for a single pixel."""
        stacked = np.concatenate([self.depth[..., None], self.normal, self.radiance], axis=2)
        values, _ = push_pull(stacked, self.coverage.astype(np.float32))
        normal = values[..., 1:4]
        normal /= np.maximum(np.linalg.norm(normal, axis=2, keepdims=True), 1e-6)
        size = 2 * footprint + 1
        near = cv2.dilate(self.coverage.astype(np.uint8), np.ones((size, size), np.uint8)) > 0
        return SplatBuffer(values[..., 0], normal, values[..., 4:7], near)


def splat(camera: PinholeCamera, world_from_camera: np.ndarray, grid: HashGrid,
          depth_tolerance: float = 0.02) -> SplatBuffer:
    """Splat the grid's samples into ``camera`` at ``world_from_camera``.

    depth_tolerance: relative depth band behind the nearest sample whose samples are averaged.
    """
    mi = mitsuba()
    import drjit as dr

    h, w = camera.height, camera.width
    index = grid.occupied_indices()
    if dr.width(index) == 0:
        return SplatBuffer(np.zeros((h, w), np.float32), np.zeros((h, w, 3), np.float32),
                           np.zeros((h, w, 3), np.float32), np.zeros((h, w), bool))
    positions, normals, radiance = grid.gather(index)
    pixel, z, inside = project_to_pixels(camera, world_from_camera, positions)
    nearest = dr.full(mi.Float, np.inf, h * w)
    dr.scatter_reduce(dr.ReduceOp.Min, nearest, z, pixel, inside)
    front = inside & (z <= dr.gather(mi.Float, nearest, pixel, inside) * (1.0 + depth_tolerance))
    sums = dr.zeros(mi.Float, h * w * 7)
    base = pixel * 7
    for channel, value in enumerate((mi.Float(1.0), normals.x, normals.y, normals.z,
                                     radiance.x, radiance.y, radiance.z)):
        dr.scatter_reduce(dr.ReduceOp.Add, sums, value, base + channel, front)
    dr.eval(nearest, sums)
    sums = np.asarray(sums).reshape(h, w, 7)
    nearest = np.asarray(nearest).reshape(h, w)
    count = sums[..., 0]
    coverage = count > 0
    safe = np.maximum(count, 1.0)[..., None]
    normal = sums[..., 1:4] / safe
    normal /= np.maximum(np.linalg.norm(normal, axis=2, keepdims=True), 1e-6)
    return SplatBuffer(np.where(coverage, nearest, 0.0).astype(np.float32), normal.astype(np.float32),
                       (sums[..., 4:7] / safe).astype(np.float32), coverage)
