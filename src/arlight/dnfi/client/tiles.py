"""The screen's tiles for tiled light culling (thesis section 5.3): each tile's depth bounds and
corner rays, the tile frusta's corners in the world, and the per-tile light lists that culling
produces and the shading kernel reads."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from arlight.core.cameras import PinholeCamera


@dataclass
class TileGrid:
    """tile: pixels per side; columns, rows: tiles; z_min, z_max: (rows, columns) depth bounds of
    the tile's surfaces (camera z, metres; inf / -inf where a tile shows nothing); virtual:
    (rows, columns) bool, the tiles showing a virtual surface (None: not known, every tile may)."""

    tile: int
    columns: int
    rows: int
    z_min: np.ndarray
    z_max: np.ndarray
    virtual: np.ndarray | None = None

    @classmethod
    def from_depth(cls, depth: np.ndarray, tile: int, virtual: np.ndarray | None = None) -> "TileGrid":
        """Tiles over a depth image (H, W) (camera z, inf where nothing was hit) and, if given,
        the mask (H, W) bool of its virtual pixels."""
        h, w = depth.shape
        rows, columns = -(-h // tile), -(-w // tile)
        padded = _padded(depth, tile, rows, columns, np.inf, np.float32)
        z_min = _tile_reduce(padded, rows, columns, np.min)
        # the surfaces' depths are positive: with the empty pixels at 0 (OpenCV's threshold, one
        # pass, half the time of np.where's), a tile's max is its surfaces', or 0 for none
        _, surfaces = cv2.threshold(padded, float(np.finfo(np.float32).max), 0.0, cv2.THRESH_TOZERO_INV)
        z_max = _tile_reduce(surfaces, rows, columns, np.max)
        z_max = np.where(z_max > 0, z_max, -np.inf)
        # np.max of bools: a quarter of the time of counting them
        shows_virtual = None if virtual is None else _tile_reduce(_padded(virtual, tile, rows, columns, False, bool),
                                                                  rows, columns, np.max)
        return cls(tile, columns, rows, z_min.astype(np.float64), z_max.astype(np.float64), shows_virtual)

    def spread(self, per_tile: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """A value per tile (rows, columns) given to each of its pixels: (H, W) for an image of
        ``shape`` (H, W)."""
        h, w = shape
        return np.repeat(np.repeat(per_tile, self.tile, axis=0), self.tile, axis=1)[:h, :w]

    def corner_rays(self, camera: PinholeCamera) -> np.ndarray:
        """Camera-space directions with z = 1 through each tile's 4 corners: (tiles, 4, 3)."""
        r, c = np.meshgrid(np.arange(self.rows), np.arange(self.columns), indexing="ij")
        x0, y0 = c.ravel() * self.tile - 0.5, r.ravel() * self.tile - 0.5
        x1, y1 = x0 + self.tile, y0 + self.tile
        xs = np.stack([x0, x1, x1, x0], axis=1)
        ys = np.stack([y0, y0, y1, y1], axis=1)
        return np.stack([(xs - camera.cx) / camera.fx, (ys - camera.cy) / camera.fy, np.ones_like(xs)], axis=2)


def _padded(image: np.ndarray, tile: int, rows: int, columns: int, fill, dtype) -> np.ndarray:
    """An image (H, W) in the top-left corner of one of whole tiles of side ``tile``, (rows tile,
    columns tile) of ``dtype``, the rest ``fill``."""
    h, w = image.shape
    padded = np.full((rows * tile, columns * tile), fill, dtype)
    padded[:h, :w] = image
    return padded


def _tile_reduce(image: np.ndarray, rows: int, columns: int, reduce) -> np.ndarray:
    """``reduce`` (np.min, np.max, np.sum, ...) over each tile of an image padded to whole tiles
    (rows T, columns T): (rows, columns). First over each tile column's T lines, then over its T
    pixels, each a fast axis for NumPy (faster than gathering the tiles' pixels contiguous)."""
    tile = image.shape[0] // rows
    lines = reduce(image.reshape(rows, tile, columns * tile), axis=1)
    return reduce(lines.reshape(rows, columns, tile), axis=2)


@dataclass
class LightLists:
    """Compacted per-tile lists: offsets (tiles + 1,), lights (E,) int32, z_start, z_end (E,)
    float32 camera depths (0 and inf for strategies without depth ranges)."""

    offsets: np.ndarray
    lights: np.ndarray
    z_start: np.ndarray
    z_end: np.ndarray

    @classmethod
    def from_mask(cls, keep: np.ndarray, z_start: np.ndarray | None = None,
                  z_end: np.ndarray | None = None) -> "LightLists":
        """From a (tiles, M) bool mask (and optional (tiles, M) depth ranges)."""
        tiles, lights = np.nonzero(keep)
        offsets = np.concatenate([[0], np.cumsum(keep.sum(axis=1))]).astype(np.int64)
        start = np.zeros(len(tiles)) if z_start is None else z_start[tiles, lights]
        end = np.full(len(tiles), np.inf) if z_end is None else z_end[tiles, lights]
        return cls(offsets, lights.astype(np.int32), start.astype(np.float32), end.astype(np.float32))

    @property
    def entries(self) -> int:
        return len(self.lights)


def tile_corners_world(grid: TileGrid, camera: PinholeCamera, world_from_camera: np.ndarray) -> np.ndarray:
    """The 8 corners of every tile frustum between its depth bounds, world space: (tiles, 8, 3)
    (near corners first; tiles showing nothing get zero-size frusta at the camera)."""
    rays = grid.corner_rays(camera)
    near = np.where(np.isfinite(grid.z_min), grid.z_min, 0.0).ravel()
    far = np.where(np.isfinite(grid.z_max), grid.z_max, 0.0).ravel()
    local = np.concatenate([rays * near[:, None, None], rays * far[:, None, None]], axis=1)
    # one (8 T, 3) product: faster than NumPy's stacked (T, 8, 3) matmul
    world = local.reshape(-1, 3) @ world_from_camera[:3, :3].T + world_from_camera[:3, 3]
    return world.reshape(local.shape)
