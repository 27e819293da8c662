"""Tiled light culling for differential shading (thesis section 5.3 and chapter 6).

The screen is cut into square tiles; each tile's frustum spans its pixels between the nearest
and farthest depth in it. A VAL matters to a tile only if it can change a pixel there:

- ``hemisphere`` (section 5.3, the baseline): the tile frustum is not entirely behind the VAL;
- ``npc`` (section 6.2): also, the tile frustum meets the VAL's light frustum (the shadow
  frustum fitted to the virtual objects, outside which it casts no virtual shadow and lights no
  virtual surface). The tile's centre ray, from its nearest to its farthest depth, goes into the
  light's normalised projection coordinates and meets the unit box grown by the conservative
  offset: the largest distance of a projected tile corner from that segment, so that the whole
  tile frustum is covered;
- ``occupancy`` (beyond the thesis): NPC, and on tiles without a virtual surface a light only
  where the tile's footprint in its virtual shadow map (the bounding square of its projected
  corners) meets a block of the map that holds a virtual occluder: a real surface changes only
  where a virtual object shadows it, and from 32 VALs the object's shadows reach most tiles
  through only some of the lights. A light without a frustum casts no virtual shadow and leaves
  those tiles;
- ``tll`` (section 6.3): tiled light lists, per tile the lights with the depth range [z_start,
  z_end] in which the light frustum crosses the tile: the exact range of the intersection of the
  two convex volumes, entered through the light frustum's front faces and left through its back
  faces (a camera inside a light frustum starts the range at 0, as the thesis's face counting
  does). Pixels outside their light's range skip it, so forward shading needs no G-buffer;
  with a depth pre-pass (the opaque frame's G-buffer) a light whose range misses the depth
  bounds of the tile's surfaces is dropped as well.

All tests are conservative: they only drop lights whose contribution is zero. The lists are
compacted per tile: ``offsets`` (tiles + 1) into ``lights``, ``z_start``, ``z_end``.
"""

from __future__ import annotations

import functools
from typing import Literal

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.cameras import PinholeCamera
from arlight.core.frozen import freeze
from arlight.dnfi.client.shadow_maps import LightFrustum, frusta_table
from arlight.dnfi.client.tiles import LightLists, TileGrid, tile_corners_world

Strategy = Literal["none", "hemisphere", "npc", "occupancy", "tll"]
STRATEGIES = ("none", "hemisphere", "npc", "occupancy", "tll")


def pair_tests(corners: np.ndarray, positions: np.ndarray, normals: np.ndarray, frusta: list[LightFrustum],
               with_npc: bool = True, occupancy: tuple | None = None) -> tuple[np.ndarray, ...]:
    """The hemisphere, (``with_npc``) the NPC and (``occupancy``) the occupancy test of every
    (tile, light) pair in one Dr.Jit kernel, one lane per pair: (tiles, M) bool each, None for a
    test skipped (see the module docstring). occupancy: the virtual maps' summed-area tables and
    their blocks per side (:meth:`arlight.dnfi.client.shadow_maps.ShadowMaps.occupancy`).

    Hemisphere: some corner of the tile frustum lies in front of the VAL's plane. NPC: the tile's
    centre segment, in the light's normalised projection coordinates, meets the unit box grown by
    the largest distance of a projected corner from that segment (a corner behind the light keeps
    the pair: the projection breaks down there). Occupancy: the light has a frustum, and the
    bounding square of the projected corners (the footprint of every point of the tile frustum,
    a convex set in front of the light) meets a block holding an occluder, or a corner is behind
    the light."""
    tiles, count = len(corners), len(positions)
    table = frusta_table(frusta)
    corner_data = device_arrays.floats(np.asarray(corners, np.float64).ravel())
    light_data = device_arrays.floats(np.concatenate([positions, normals, table], axis=1).ravel())
    sums, blocks = (None, 0) if occupancy is None else occupancy
    tests = _frozen_pair_tests(with_npc, occupancy is not None)(corner_data, light_data, sums, tiles, count, blocks)
    return tuple(None if t is None else np.asarray(t).reshape(tiles, count) for t in tests)


@functools.cache
def _frozen_pair_tests(with_npc: bool, with_occupancy: bool):
    """:func:`_pair_tests` with or without the NPC and the occupancy test, frozen (``dr.freeze``,
    made on first use): traced once per tile and light count, not per frame."""

    def pair_tests_of_kind(corner_data, light_data, sums, tiles: int, count: int, blocks: int):
        return _pair_tests(corner_data, light_data, sums if with_occupancy else None, tiles, count, blocks,
                           with_npc or with_occupancy)

    return freeze(pair_tests_of_kind)


def _pair_tests(corner_data, light_data, sums, tiles: int, count: int, blocks: int, with_npc: bool):
    """The kernel of :func:`pair_tests`: from the tiles' frustum corners ``corner_data`` (flat
    (tiles, 8, 3), world space) and the lights' positions, normals and frustum tables
    ``light_data`` (flat (count, 22)), the hemisphere, (``with_npc``, else None) the NPC and
    (``sums``, the occupancy's summed-area tables with ``blocks`` per side, else None) the
    occupancy test of each pair (mi.Bool each, tiles count lanes, tile-major)."""
    lane = dr.arange(mi.UInt32, tiles * count)
    tile, j = lane // count, lane % count
    light = [dr.gather(mi.Float, light_data, j * 22 + k) for k in range(22)]
    p, n, row = light[0:3], light[3:6], light[6:22]
    corner = [[dr.gather(mi.Float, corner_data, (tile * 8 + k) * 3 + a) for a in range(3)] for k in range(8)]
    front = mi.Bool(False)
    for c in corner:
        front |= sum((c[a] - p[a]) * n[a] for a in range(3)) > 0
    if not with_npc:
        dr.eval(front)
        return front, None, None
    behind = mi.Bool(False)
    projected = []
    for c in corner:
        local = [row[4 * r] * c[0] + row[4 * r + 1] * c[1] + row[4 * r + 2] * c[2] + row[4 * r + 3] for r in range(3)]
        behind |= local[2] <= 1e-6
        z = dr.select(dr.abs(local[2]) > 1e-9, local[2], 1e-9)
        projected.append([local[0] / (z * row[12]), local[1] / (z * row[12]), (local[2] - row[13]) / (row[14] - row[13])])
    start = [sum(projected[k][a] for k in range(4)) * 0.25 for a in range(3)]
    end = [sum(projected[k][a] for k in range(4, 8)) * 0.25 for a in range(3)]
    direction = [end[a] - start[a] for a in range(3)]
    length2 = dr.maximum(sum(d * d for d in direction), 1e-18)
    offset2 = mi.Float(0.0)
    for q in projected:
        along = dr.clip(sum((q[a] - start[a]) * direction[a] for a in range(3)) / length2, 0.0, 1.0)
        offset2 = dr.maximum(offset2, sum((q[a] - start[a] - along * direction[a]) ** 2 for a in range(3)))
    offset = dr.sqrt(offset2)
    enter, leave = mi.Float(-np.inf), mi.Float(np.inf)
    for a, (low, high) in enumerate(((-1.0, 1.0), (-1.0, 1.0), (0.0, 1.0))):
        inverse = dr.rcp(dr.select(dr.abs(direction[a]) > 1e-12, direction[a], 1e-12))
        t0, t1 = (low - offset - start[a]) * inverse, (high + offset - start[a]) * inverse
        enter, leave = dr.maximum(enter, dr.minimum(t0, t1)), dr.minimum(leave, dr.maximum(t0, t1))
    meets = (enter <= leave) & (leave >= 0) & (enter <= 1)
    npc = meets | behind | (row[15] > 0.5)
    if sums is None:
        dr.eval(front, npc)
        return front, npc, None
    # the footprint's blocks, grown by a hair so that a texel on its edge stays in
    square = [[projected[0][a], projected[0][a]] for a in range(2)]
    for q in projected[1:]:
        for a in range(2):
            square[a] = [dr.minimum(square[a][0], q[a]), dr.maximum(square[a][1], q[a])]
    first, last = [[dr.clip(mi.Int32(dr.floor((square[a][k] + (2 * k - 1) * 1e-4 + 1.0) * (0.5 * blocks))), 0, blocks - 1)
                    for a in range(2)] for k in range(2)]
    base = j * (blocks + 1) ** 2

    def summed(r, c):
        return dr.gather(mi.Float, sums, mi.UInt32(base + r * (blocks + 1) + c))

    held = (summed(last[1] + 1, last[0] + 1) - summed(first[1], last[0] + 1) - summed(last[1] + 1, first[0])
            + summed(first[1], first[0]))
    occupied = (row[15] < 0.5) & (behind | (held > 0.5))
    dr.eval(front, npc, occupied)
    return front, npc, occupied


FRUSTUM_FACES = np.array([(0, 1, 3), (4, 6, 7), (0, 2, 6), (1, 5, 7), (0, 4, 5), (2, 3, 7)])


def frustum_planes(corners: np.ndarray) -> np.ndarray:
    """Light frusta given by their corners (M, 8, 3) (near face first, see
    :attr:`LightFrustum.corners`) as 6 inward half-spaces n.x + d >= 0 each: (M, 6, 4), all at
    once (NumPy's cross product has a large fixed cost a call, too much for a loop over faces)."""
    a, b, d = (corners[:, FRUSTUM_FACES[:, k]] for k in range(3))  # (M, 6, 3)
    normal = np.cross(b - a, d - a)
    normal /= np.linalg.norm(normal, axis=2, keepdims=True)
    outward = np.sum(normal * (corners.mean(axis=1, keepdims=True) - a), axis=2) < 0
    normal = np.where(outward[..., None], -normal, normal)
    return np.concatenate([normal, -np.sum(normal * a, axis=2, keepdims=True)], axis=2)


FRUSTUM_EDGES = np.array([[0, 1], [1, 3], [3, 2], [2, 0], [4, 5], [5, 7], [7, 6], [6, 4],
                          [0, 4], [1, 5], [2, 6], [3, 7]])


def tll_ranges(grid: TileGrid, camera: PinholeCamera, world_from_camera: np.ndarray,
               frusta: list[LightFrustum], candidates: np.ndarray, near: float = 1e-3) -> tuple[np.ndarray, ...]:
    """Depth range (tiles, M) z_start, z_end of the light frustum inside each tile's pyramid
    (camera at its apex, z > ``near``), for the (tile, light) pairs in ``candidates`` (bool);
    (inf, -inf) where they do not meet. One Dr.Jit kernel, one lane per pair. The range is
    exact: the extreme depths of a convex intersection lie on its vertices, which are the light
    frustum's corners inside the pyramid, its edges crossing the pyramid's faces, the pyramid's
    edges crossing its faces, and the pyramid's near corners (when the camera is inside the
    light frustum)."""
    tiles, lights = candidates.shape
    z_start = np.full((tiles, lights), np.inf)
    z_end = np.full((tiles, lights), -np.inf)
    everywhere = np.array([f.everywhere for f in frusta], bool)
    z_start[:, everywhere], z_end[:, everywhere] = np.where(candidates[:, everywhere], 0.0, np.inf), np.where(
        candidates[:, everywhere], np.inf, -np.inf)
    pair_tile, pair_light = np.nonzero(candidates & ~everywhere[None, :])
    if len(pair_tile) == 0:
        return z_start, z_end
    camera_from_world = np.linalg.inv(world_from_camera)
    corners = np.stack([f.corners for f in frusta])  # (M, 8, 3) world
    planes = frustum_planes(corners)
    planes_camera = np.concatenate([planes[..., :3] @ world_from_camera[:3, :3],
                                    planes[..., :3] @ world_from_camera[:3, 3:] + planes[..., 3:]], axis=2)
    corners_camera = corners @ camera_from_world[:3, :3].T + camera_from_world[:3, 3]
    table = np.concatenate([corners_camera.reshape(lights, 24), planes_camera.reshape(lights, 24)], axis=1)
    rays = grid.corner_rays(camera)  # (T, 4, 3), camera space, z = 1
    low, high = _frozen_ranges()(device_arrays.uints(pair_tile), device_arrays.uints(pair_light),
                                 device_arrays.floats(rays.ravel()), device_arrays.floats(table.ravel()), near)
    z_start[pair_tile, pair_light] = np.asarray(low)
    z_end[pair_tile, pair_light] = np.asarray(high)
    return z_start, z_end


@functools.cache
def _frozen_ranges():
    """:func:`_ranges`, frozen (``dr.freeze``, made on first use): traced once, not per frame."""
    return freeze(_ranges)


def _ranges(tile_index, light_index, ray_data, light_data, near: float):
    """The kernel of :func:`tll_ranges`: for pairs of tiles ``tile_index`` and lights
    ``light_index`` (mi.UInt32, P), from the tiles' corner rays ``ray_data`` (flat (T, 4, 3),
    camera space) and the lights' camera-space corners and inward planes ``light_data`` (flat
    (M, 48)), the depth range (low, high) of their intersection (mi.Float each, P; inf and -inf
    where they do not meet)."""
    ray = [mi.Vector3f(*[dr.gather(mi.Float, ray_data, tile_index * 12 + r * 3 + c) for c in range(3)])
           for r in range(4)]
    centre = (ray[0] + ray[1] + ray[2] + ray[3]) * 0.25
    sides = []
    for r in range(4):
        normal = dr.cross(ray[r], ray[(r + 1) % 4])
        sides.append(dr.select(dr.dot(normal, centre) < 0, -normal, normal))
    corner = [mi.Vector3f(*[dr.gather(mi.Float, light_data, light_index * 48 + k * 3 + c) for c in range(3)])
              for k in range(8)]
    plane = [[dr.gather(mi.Float, light_data, light_index * 48 + 24 + f * 4 + c) for c in range(4)] for f in range(6)]
    # tile planes as (normal, offset): four sides through the camera, then z >= near
    tile_planes = [(side, 0.0) for side in sides] + [(mi.Vector3f(0.0, 0.0, 1.0), -near)]
    low, high = mi.Float(np.inf), mi.Float(-np.inf)  # broadcast: a frozen kernel must not hold a width

    def consider(point, low, high):
        scale = 1e-5 * (1.0 + dr.abs(point.z))
        inside = mi.Bool(True)
        for normal, offset in tile_planes:
            inside &= dr.dot(normal, point) + offset >= -scale
        for a, b, c, d in plane:
            inside &= a * point.x + b * point.y + c * point.z + d >= -scale
        return dr.select(inside, dr.minimum(low, point.z), low), dr.select(inside, dr.maximum(high, point.z), high)

    for point in corner:
        low, high = consider(point, low, high)
    for a, b in FRUSTUM_EDGES:
        for normal, offset in tile_planes:
            da, db = dr.dot(normal, corner[a]) + offset, dr.dot(normal, corner[b]) + offset
            t = dr.clip(da / dr.select(dr.abs(da - db) > 1e-12, da - db, 1e-12), 0.0, 1.0)
            low, high = consider(dr.lerp(corner[a], corner[b], t), low, high)
    for r in range(4):
        for a, b, c, d in plane:
            denominator = a * ray[r].x + b * ray[r].y + c * ray[r].z
            t = -d / dr.select(dr.abs(denominator) > 1e-12, denominator, 1e-12)
            low, high = consider(ray[r] * dr.maximum(t, 0.0), low, high)
        low, high = consider(ray[r] * near, low, high)
    dr.eval(low, high)
    return low, high


def screen_bounds_mask(grid: TileGrid, camera: PinholeCamera, world_from_camera: np.ndarray,
                       frusta: list[LightFrustum]) -> np.ndarray:
    """(tiles, M): the tile lies within the screen bounding box (one tile of margin) of the light
    frustum's projected corners; every tile where a corner is behind the camera."""
    camera_from_world = np.linalg.inv(world_from_camera)
    local = np.stack([f.corners for f in frusta]) @ camera_from_world[:3, :3].T + camera_from_world[:3, 3]
    unbounded = np.array([f.everywhere for f in frusta], bool) | np.any(local[..., 2] <= 1e-6, axis=1)
    z = np.where(unbounded[:, None], 1.0, local[..., 2])
    x, y = camera.fx * local[..., 0] / z + camera.cx, camera.fy * local[..., 1] / z + camera.cy  # (M, 8)
    c0, c1 = np.floor((x.min(axis=1) + 0.5) / grid.tile) - 1, np.floor((x.max(axis=1) + 0.5) / grid.tile) + 1
    r0, r1 = np.floor((y.min(axis=1) + 0.5) / grid.tile) - 1, np.floor((y.max(axis=1) + 0.5) / grid.tile) + 1
    r, c = np.divmod(np.arange(grid.rows * grid.columns), grid.columns)
    keep = (c[:, None] >= c0) & (c[:, None] <= c1) & (r[:, None] >= r0) & (r[:, None] <= r1)
    return keep | unbounded[None, :]


def cull(strategy: Strategy, grid: TileGrid, camera: PinholeCamera, world_from_camera: np.ndarray,
         positions: np.ndarray, normals: np.ndarray, frusta: list[LightFrustum],
         depth_bounds: bool = True, occupancy: tuple | None = None) -> LightLists:
    """The per-tile light lists of ``strategy`` for VALs at ``positions`` with ``normals`` (M, 3).
    depth_bounds: ``tll`` also drops the lights whose depth range misses the tile's depth bounds
    (the grid's surfaces, as a depth pre-pass gives them to forward shading); False keeps every
    light that meets the tile's pyramid (for surfaces the grid's bounds do not hold).
    occupancy: for ``occupancy``, the virtual maps' summed-area tables and their blocks per side
    (:meth:`arlight.dnfi.client.shadow_maps.ShadowMaps.occupancy`); the grid must know its virtual
    tiles."""
    count = len(positions)
    shows = np.isfinite(grid.z_min).ravel()
    if count == 0:
        return LightLists.from_mask(np.zeros((len(shows), 0), bool))
    if strategy == "none":
        return LightLists.from_mask(np.repeat(shows[:, None], count, axis=1))
    if strategy == "tll":  # forward shading: the whole pyramid of each tile, depth from the lists
        keep = screen_bounds_mask(grid, camera, world_from_camera, frusta) & shows[:, None]
        if depth_bounds:  # only pairs the tile frustum's tests keep need their exact range
            front, npc, _ = pair_tests(tile_corners_world(grid, camera, world_from_camera), positions, normals, frusta)
            keep &= front & npc
        z_start, z_end = tll_ranges(grid, camera, world_from_camera, frusta, keep)
        keep = z_end >= z_start
        if depth_bounds:  # in float32, as the shading kernel compares them
            keep &= ((z_start.astype(np.float32) <= grid.z_max.ravel()[:, None])
                     & (z_end.astype(np.float32) >= grid.z_min.ravel()[:, None]))
        return LightLists.from_mask(keep & shows[:, None], np.maximum(z_start, 0.0), z_end)
    if strategy not in ("hemisphere", "npc", "occupancy"):
        raise ValueError(f"unknown culling {strategy!r}: use {', '.join(STRATEGIES)}")
    if strategy == "occupancy" and (occupancy is None or grid.virtual is None):
        raise ValueError("occupancy culling needs the virtual maps' occupancy and the grid's virtual tiles")
    corners = tile_corners_world(grid, camera, world_from_camera)
    front, npc, occupied = pair_tests(corners, positions, normals, frusta, strategy != "hemisphere",
                                      occupancy if strategy == "occupancy" else None)
    keep = front & shows[:, None]
    if strategy != "hemisphere":
        keep &= npc
    if occupied is not None:  # a tile with a virtual surface needs every light that lights it
        keep &= occupied | grid.virtual.ravel()[:, None]
    return LightLists.from_mask(keep)
