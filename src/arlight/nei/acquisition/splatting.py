"""Splatting environment samples into a camera: the G-buffer (depth, normal, radiance) of the
point cloud, the reference image of the next frame's colour compensation (thesis section 7.1).

Each sample lands on one pixel; a scatter-min keeps the nearest depth per pixel and the samples
within ``depth_tolerance`` of it are averaged (a soft z-buffer); push-pull then fills the holes.
Runs as Dr.Jit kernels over the hash grid's device arrays.

With footprints, each sample also writes its depth into the square of pixels its grid cell
covers (visibility splatting), so that a near surface whose samples land pixels apart still
hides what lies behind it: from the centre of a distance impostor 15 cm above a table, a
table sampled every centimetre lands 8 pixels apart, and without footprints the floor showed
through between its samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.cameras import PinholeCamera
from arlight.core.pose import transform_directions
from arlight.nei.acquisition.device_projection import project_to_columns_rows, project_to_pixels
from arlight.nei.acquisition.hash_grid import GridSamples
from arlight.nei.acquisition.push_pull import push_pull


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
        normal = np.ascontiguousarray(values[..., 1:4])
        normal /= np.maximum(np.sqrt(np.einsum("...i,...i->...", normal, normal)), 1e-6)[..., None]  # faster than norm()
        size = 2 * footprint + 1
        near = cv2.dilate(self.coverage.astype(np.uint8), np.ones((size, size), np.uint8)) > 0
        return SplatBuffer(values[..., 0], normal, values[..., 4:7], near)

    def surface(self, world_from_camera: np.ndarray, camera_rays: np.ndarray,
                measured_depth: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """The surface each pixel sees, seen from the camera at ``world_from_camera`` whose pixels
        look along ``camera_rays`` (H W, 3) (camera space, as :meth:`PinholeCamera.unproject`
        gives them): world positions (metres), unit normals turned towards the camera and unit
        directions towards it, (H W, 3) float64 each. measured_depth: (H, W) z-depth in metres
        that the frame itself measured (0 where it has none); where it has a value, it places
        the surface instead of the splatted depth (the normals stay the cloud's)."""
        rays = transform_directions(world_from_camera, camera_rays)
        depth = self.depth.ravel().astype(np.float64)
        if measured_depth is not None:
            measured = measured_depth.ravel().astype(np.float64)
            depth = np.where(measured > 0, measured, depth)
        positions = world_from_camera[:3, 3] + rays * (depth / camera_rays[:, 2])[:, None]
        towards_eye = rays * (-1.0 / np.sqrt(np.einsum("ij,ij->i", rays, rays)))[:, None]  # faster than norm()
        normals = self.normal.reshape(-1, 3).astype(np.float64)
        normals *= np.where(np.einsum("ij,ij->i", normals, rays) > 0, -1.0, 1.0)[:, None]
        return positions, normals, towards_eye


MAX_FOOTPRINT = 8  # pixels: the largest half-width of a sample's square footprint
FOOTPRINT_DEPTH = 2.0  # cells: a footprint hides only samples this far behind its sample


def splat(camera: PinholeCamera, world_from_camera: np.ndarray, samples: GridSamples,
          depth_tolerance: float = 0.02, footprints: bool = False) -> SplatBuffer:
    """Splat a grid's ``samples`` into ``camera`` at ``world_from_camera`` (spatially ordered
    samples splat faster: see :meth:`~arlight.nei.acquisition.hash_grid.HashGrid.samples`).

    depth_tolerance: relative depth band behind the nearest sample whose samples are averaged;
    footprints: each sample's depth also covers the pixels of its grid cell (a square of
    half-width round(cell fx / (2 z)) pixels, at most MAX_FOOTPRINT), hiding the samples more than
    FOOTPRINT_DEPTH cells behind it (not its neighbours on a surface seen at a grazing angle).
    """
    h, w = camera.height, camera.width
    if len(samples) == 0:
        return SplatBuffer(np.zeros((h, w), np.float32), np.zeros((h, w, 3), np.float32),
                           np.zeros((h, w, 3), np.float32), np.zeros((h, w), bool))
    positions, normals, radiance = samples.positions, samples.normals, samples.radiance
    pixel, z, inside = project_to_pixels(camera, world_from_camera, positions)
    nearest = dr.full(mi.Float, np.inf, h * w)
    dr.scatter_reduce(dr.ReduceOp.Min, nearest, z, pixel, inside)
    if footprints:
        _splat_footprints(nearest, camera, world_from_camera, positions, samples.cell_size)
    front = inside & (z <= dr.gather(mi.Float, nearest, pixel, inside) * (1.0 + depth_tolerance))
    # summed in fixed point: the same sums in any order (device_arrays.exact_sums)
    sums = device_arrays.exact_sums((mi.Float(1.0), normals.x, normals.y, normals.z, radiance.x, radiance.y,
                                     radiance.z), pixel, front, h * w).reshape(h, w, 7)
    nearest = np.asarray(nearest).reshape(h, w)
    count = sums[..., 0]
    coverage = count > 0
    safe = np.maximum(count, 1.0)[..., None]
    normal = sums[..., 1:4]  # the mean's direction: the count cancels
    length = np.sqrt(np.einsum("...i,...i->...", normal, normal))  # faster than norm()
    return SplatBuffer(np.where(coverage, nearest, 0.0).astype(np.float32),
                       (normal / np.maximum(length, 1e-6 * safe[..., 0])[..., None]).astype(np.float32),
                       (sums[..., 4:7] / safe).astype(np.float32), coverage)


def _splat_footprints(nearest, camera: PinholeCamera, world_from_camera: np.ndarray, positions, cell: float) -> None:
    """Scatter-min the depth of each sample at ``positions`` (mi.Point3f) plus FOOTPRINT_DEPTH
    cells into the square of pixels its cell (``cell`` metres) covers, samples just outside the
    image included (a cube face's footprints reach across its border); ``nearest`` is updated."""
    width, height = camera.width, camera.height
    column, row, z, front = project_to_columns_rows(camera, world_from_camera, positions)
    spacing = cell * float(camera.fx) * dr.rcp(dr.maximum(z, 1e-6))
    radius = mi.Int32(dr.clip(dr.ceil(0.5 * spacing - 0.5), 0.0, float(MAX_FOOTPRINT)))
    behind = z + FOOTPRINT_DEPTH * cell
    side = 2 * radius + 1
    reaches = front & (column >= -radius) & (column < width + radius) & (row >= -radius) & (row < height + radius)

    def body(k):
        c, r = column + k % side - radius, row + k // side - radius
        valid = reaches & (c >= 0) & (c < width) & (r >= 0) & (r < height)
        dr.scatter_reduce(dr.ReduceOp.Min, nearest, behind, mi.UInt32(dr.select(valid, r * width + c, 0)), valid)
        return (k + 1,)

    dr.while_loop((mi.Int32(0),), lambda k: k < side * side, body, labels=("k",), label="splat footprints")
