"""A dense voxel grid with its mip chain on the device, for ray and cone lookups (thesis sections
7.4.1 and 7.4.2: the scene's voxel volume and the object's solid voxelisation).

Level 0 is the grid itself; each coarser level reduces 2x2x2 blocks (odd sizes are padded
with zeros, that is with empty space): by averaging (:func:`downsample`, right for a solid
object's occupancy) or by :func:`downsample_surfaces` (right for thin surfaces). A lookup takes a position in level-0 voxel units and a
continuous level: nearest voxel within a level, linear between the two neighbouring levels,
zero outside the grid.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from arlight.core.backend import dr, mi


def downsample(grid: np.ndarray) -> np.ndarray:
    """Average 2x2x2 blocks of ``grid`` (X, Y, Z, C), zero-padding odd sizes: ``(ceil(X/2), ...)``."""
    pad = [(0, s % 2) for s in grid.shape[:3]] + [(0, 0)]
    padded = np.pad(grid, pad)
    x, y, z, c = padded.shape
    return padded.reshape(x // 2, 2, y // 2, 2, z // 2, 2, c).mean(axis=(1, 3, 5), dtype=np.float32)


def downsample_surfaces(grid: np.ndarray) -> np.ndarray:
    """Reduce a grid of opacity-premultiplied (R, G, B, opacity) surface voxels: opacity
    min(1, 2 mean) (a plane through a 2x2x2 block fills half of it and should stay opaque seen
    face-on, where averaging would let cones leak through walls), colour the opacity-weighted mean
    of the children's, premultiplied again."""
    mean = downsample(grid)
    opacity = mean[..., 3:4]
    boosted = np.minimum(2.0 * opacity, 1.0)
    colour = mean[..., :3] / np.maximum(opacity, 1e-12) * boosted
    return np.concatenate([colour, boosted], axis=3).astype(np.float32)


class VoxelPyramid:
    """grid: ``(X, Y, Z, C)`` float32 level 0 (voxel (i, j, k) covers [i, i+1) x [j, j+1) x [k, k+1)
    in voxel units); reduce: the 2x2x2 reduction. The chain goes down to a single voxel along the
    longest axis."""

    def __init__(self, grid: np.ndarray, reduce: Callable[[np.ndarray], np.ndarray] = downsample) -> None:
        grid = np.asarray(grid, np.float32)
        if grid.ndim != 4:
            raise ValueError(f"VoxelPyramid needs an (X, Y, Z, C) grid, got shape {grid.shape}")
        self.channels = grid.shape[3]
        levels = [grid]
        while max(levels[-1].shape[:3]) > 1:
            levels.append(reduce(levels[-1]))
        self.shapes = [lvl.shape[:3] for lvl in levels]
        self.host_levels = levels
        offsets = np.cumsum([0] + [lvl.size for lvl in levels[:-1]])
        self._data = mi.Float(np.concatenate([lvl.ravel() for lvl in levels]))
        self._offset = mi.UInt32(offsets.astype(np.uint32))
        self._size = [mi.Int32(np.array([s[axis] for s in self.shapes], np.int32)) for axis in range(3)]

    @property
    def level_count(self) -> int:
        return len(self.shapes)

    def _level_layout(self, level):
        """Shape (3 mi.Int32) and first element (mi.UInt32) of integer ``level`` (mi.UInt32)."""
        return [dr.gather(mi.Int32, self._size[axis], level) for axis in range(3)], \
            dr.gather(mi.UInt32, self._offset, level)

    def _voxel_values(self, index, layout, channels, active=True):
        """Channels at integer voxel ``index`` (3 mi.Int32) of a level laid out as ``layout``
        (:meth:`_level_layout`): a list of mi.Float, zero outside the grid."""
        size, first = layout
        inside = mi.Bool(active)
        for axis in range(3):
            inside &= (index[axis] >= 0) & (index[axis] < size[axis])
        base = first + mi.UInt32(((index[0] * size[1] + index[1]) * size[2] + index[2]) * self.channels)
        return [dr.gather(mi.Float, self._data, base + c, inside) for c in channels]

    def _fetch(self, voxel, level, channels, active, trilinear: bool):
        layout = self._level_layout(level)  # once: the eight corners share it
        scale = dr.rcp(mi.Float(dr.power(2.0, mi.Float(level))))
        if not trilinear:
            index = [mi.Int32(dr.floor(voxel[axis] * scale)) for axis in range(3)]
            return self._voxel_values(index, layout, channels, active)
        position = [voxel[axis] * scale - 0.5 for axis in range(3)]
        corner = [dr.floor(p) for p in position]
        fraction = [p - c for p, c in zip(position, corner)]
        result = [mi.Float(0.0) for _ in channels]
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    weight = mi.Float(1.0)
                    for axis, offset in enumerate((dx, dy, dz)):
                        weight *= fraction[axis] if offset else 1.0 - fraction[axis]
                    index = [mi.Int32(corner[axis]) + offset for axis, offset in enumerate((dx, dy, dz))]
                    values = self._voxel_values(index, layout, channels, active)
                    result = [r + weight * v for r, v in zip(result, values)]
        return result

    def sample(self, voxel, level, channels=None, active=True, trilinear: bool = False):
        """Channels (all, or the indices ``channels``) at level-0 voxel coordinates ``voxel``
        (mi.Point3f) and continuous ``level`` (mi.Float, clamped to the chain), linear between
        levels and, within a level, of the nearest voxel or ``trilinear``: a list of mi.Float.
        Lanes where ``active`` is False read zeros.

        Only packets of lanes that are active (and, for the coarser level, between two levels)
        read memory: a masked gather costs as much as a full one on a CPU, and rays, which stay
        on level 0, paid for a second level they weighted by zero. Each level's layout is read
        once per lookup."""
        channels = list(range(self.channels) if channels is None else channels)
        level = dr.clip(level, 0.0, float(self.level_count - 1))
        low = mi.UInt32(dr.floor(level))
        high = dr.minimum(low + 1, self.level_count - 1)
        weight = level - mi.Float(low)
        active = mi.Bool(active)

        def read(use, at):
            return tuple(self._fetch(voxel, at, channels, use, trilinear))

        def nothing(use, at):
            return tuple(dr.zeros(mi.Float, dr.width(at)) for _ in channels)

        a = dr.if_stmt((active, low), active, read, nothing, label="pyramid level")
        blend = active & (weight > 0.0)
        b = dr.if_stmt((blend, high), blend, read, nothing, label="pyramid next level")
        return [dr.select(blend, dr.lerp(x, y, weight), x) for x, y in zip(a, b)]
