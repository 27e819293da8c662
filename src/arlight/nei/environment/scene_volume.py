"""The scene's dense voxel volume for voxel cone tracing (thesis section 7.4.1): every environment
sample lands in a voxel of the finest level, which stores the mean radiance of its samples and
opacity 1; coarser levels follow :func:`arlight.nei.environment.voxel_pyramid.downsample_surfaces`. Colours
are stored premultiplied by opacity, so that blending levels never mixes in empty space's black.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core.pointcloud_io import PointCloud
from arlight.nei.environment.voxel_pyramid import VoxelPyramid, downsample_surfaces


@dataclass
class SceneVolume:
    """origin: (3,) metres, the corner of voxel (0, 0, 0); voxel: edge length, metres; shape:
    (X, Y, Z) voxels; pyramid: channels (R, G, B premultiplied by opacity, opacity)."""

    origin: np.ndarray
    voxel: float
    shape: tuple[int, int, int]
    pyramid: VoxelPyramid

    @classmethod
    def build(cls, cloud: PointCloud, resolution: int = 256) -> "SceneVolume":
        """Voxelise ``cloud`` in its bounding box (padded by a voxel), ``resolution`` voxels along
        the longest side, cubic voxels."""
        if len(cloud) == 0:
            raise ValueError("cannot build a voxel volume from an empty point cloud")
        low, high = cloud.positions.min(axis=0), cloud.positions.max(axis=0)
        voxel = float((high - low).max()) / (resolution - 2)
        origin = low - voxel
        shape = tuple(int(v) for v in np.ceil((high - origin) / voxel).astype(int) + 1)
        cells = np.clip(np.floor((cloud.positions - origin) / voxel).astype(np.int64), 0, np.array(shape) - 1)
        linear = np.ravel_multi_index(cells.T, shape)
        size = int(np.prod(shape))
        count = np.bincount(linear, minlength=size).astype(np.float32)
        grid = np.zeros((size, 4), np.float32)
        for channel in range(3):
            grid[:, channel] = np.bincount(linear, cloud.radiance[:, channel], minlength=size) / np.maximum(count, 1)
        grid[:, 3] = count > 0
        return cls(origin.astype(np.float64), voxel, shape, VoxelPyramid(grid.reshape(*shape, 4), downsample_surfaces))
