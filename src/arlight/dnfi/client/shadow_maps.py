"""Two shadow maps per virtual area light (thesis section 5.3, eq. 5.11, figure 5.11).

Each VAL's light frustum is fitted to the virtual objects' boxes: a square perspective frustum
from the VAL's position towards them, its near plane just in front of them and its far plane
bounding the room. One map holds the reconstructed (real) geometry, one the virtual geometry;
both are 128^2 depth maps (distance along the frustum's axis), in slices of 4 x 4 maps. Each
frame updates one slice of each kind among the slices with stale maps, the one whose light
moved most recently first (the thesis re-renders a slice every frame; maps of lights that did
not move stay valid while the objects stand still). Real geometry between the light and the
near plane is projected onto the near plane.

Lookups give V (the point is lit in the real scene) and V-hat (not shadowed by virtual objects);
outside a light's frustum V-hat is 1, as no virtual object is there to shadow it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi

SLICE = 16  # maps per slice (4 x 4)


@dataclass(frozen=True)  # frozen: its corners and light_from_world are cached
class LightFrustum:
    """world_from_light: (4, 4), camera axes (x right, y down, z forward) at the VAL; tan_half:
    tangent of the half field of view (square); near, far: metres along z. everywhere: the
    light is inside the objects' box, so no frustum bounds its influence."""

    world_from_light: np.ndarray
    tan_half: float
    near: float
    far: float
    everywhere: bool = False

    @cached_property
    def light_from_world(self) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3] = self.world_from_light[:3, :3].T
        m[:3, 3] = -m[:3, :3] @ self.world_from_light[:3, 3]
        return m

    def to_npc(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised projection coordinates (N, 3): x, y in [-1, 1] and z in [0, 1] inside the
        frustum (z linear in depth); and the depth (N,) along the axis."""
        local = np.asarray(points, np.float64) @ self.light_from_world[:3, :3].T + self.light_from_world[:3, 3]
        z = local[:, 2]
        safe = np.where(np.abs(z) > 1e-9, z, 1e-9)
        npc = np.stack([local[:, 0] / (safe * self.tan_half), local[:, 1] / (safe * self.tan_half),
                        (z - self.near) / (self.far - self.near)], axis=1)
        return npc, z

    @cached_property
    def corners(self) -> np.ndarray:
        """The frustum's 8 corners in world space (near face first): (8, 3)."""
        local = np.array([[sx * d * self.tan_half, sy * d * self.tan_half, d] for d in (self.near, self.far)
                          for sy in (-1, 1) for sx in (-1, 1)])
        return local @ self.world_from_light[:3, :3].T + self.world_from_light[:3, 3]


def fit_frustum(position: np.ndarray, boxes: np.ndarray, room_corners: np.ndarray, margin: float = 1.02) -> LightFrustum:
    """The frustum from ``position`` (3,) around the corners of all objects' boxes ``(K, 8, 3)``,
    far enough to contain ``room_corners`` (8, 3)."""
    corners = np.asarray(boxes, np.float64).reshape(-1, 3)
    position = np.asarray(position, np.float64)
    low, high = corners.min(axis=0), corners.max(axis=0)
    if np.all(position >= low) and np.all(position <= high):
        return LightFrustum(np.eye(4), 1.0, 1e-3, 1.0, everywhere=True)
    forward = corners.mean(axis=0) - position
    forward /= np.linalg.norm(forward)
    helper = np.array([0.0, 1.0, 0.0]) if abs(forward[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    right = np.cross(helper, forward)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([right, down, forward], axis=1)
    pose[:3, 3] = position
    local = (corners - position) @ pose[:3, :3]
    if np.any(local[:, 2] <= 1e-6):  # the boxes reach behind the light: no frustum bounds them
        return LightFrustum(np.eye(4), 1.0, 1e-3, 1.0, everywhere=True)
    tan_half = float(np.max(np.abs(local[:, :2]) / local[:, 2:3])) * margin
    near = float(local[:, 2].min()) / margin
    far = float(max(((np.asarray(room_corners) - position) @ forward).max(), local[:, 2].max())) * margin
    return LightFrustum(pose, tan_half, near, far)


def frusta_table(frusta: list[LightFrustum]) -> np.ndarray:
    """Per light: light_from_world's top three rows, tan_half, near, far, everywhere: (M, 16)
    float32, the layout the culling kernel reads."""
    table = np.zeros((len(frusta), 16), np.float32)
    for j, f in enumerate(frusta):
        table[j, :12] = f.light_from_world[:3, :].ravel()
        table[j, 12:] = (f.tan_half, f.near, f.far, float(f.everywhere))
    return table


def projection_table(frusta: list[LightFrustum]) -> np.ndarray:
    """Per light: light_from_world's top three rows with the first two divided by tan_half, so
    that a point is inside the frustum's square where |x|, |y| <= z, and its texel is at
    (x / z, y / z) in [-1, 1]^2: (M, 12) float32, the layout the shading kernel reads. A light
    without a frustum (``everywhere``) gets z = -1 everywhere: no point is inside, no map is read."""
    table = np.zeros((len(frusta), 3, 4), np.float32)
    for j, f in enumerate(frusta):
        if f.everywhere:
            table[j, 2, 3] = -1.0
        else:
            table[j] = f.light_from_world[:3, :] / np.array([[f.tan_half], [f.tan_half], [1.0]])
    return table.reshape(len(frusta), 12)


FRUSTUM_CONSTANTS = 14  # per frustum in render_depths: world_from_light's rotation (9), position (3), tan_half, near


def render_depths(frusta: list[LightFrustum], scene, resolution: int, clamp_near: bool,
                  start: float = 0.0) -> np.ndarray:
    """Depth along each frustum's axis of the nearest surface of ``scene`` (Mitsuba) through each
    texel centre, all frusta in one ray cast: (K, R, R) float32, inf where nothing is hit; with
    ``clamp_near`` surfaces before the near plane are put on it. Rays begin ``start`` metres from
    the light: a VAL sits on the surface that emits it, and that surface (or an emitter panel a
    millimetre in front of it) must not shadow the whole frustum.

    One Dr.Jit kernel makes the rays (lane -> frustum and texel, the frustum's pose and aperture
    gathered from a small table), casts them and turns the hits into depths; only the depths
    come back (making a slice's rays on the host and converting the hits there had cost most of
    its time)."""
    texels = resolution * resolution
    table = device_arrays.floats(np.array([[*f.world_from_light[:3, :3].ravel(), *f.world_from_light[:3, 3],
                                            f.tan_half, f.near] for f in frusta], np.float32).ravel())
    lane = dr.arange(mi.UInt32, len(frusta) * texels)
    frustum, texel = lane // texels, lane % texels
    c = [dr.gather(mi.Float, table, frustum * FRUSTUM_CONSTANTS + k) for k in range(FRUSTUM_CONSTANTS)]
    rotation, position, tan_half, near = c[0:9], c[9:12], c[12], c[13]
    to_npc = 2.0 / resolution
    local = [(mi.Float(texel % resolution) + 0.5) * to_npc - 1.0, (mi.Float(texel // resolution) + 0.5) * to_npc - 1.0]
    local = [local[0] * tan_half, local[1] * tan_half, mi.Float(1.0)]
    direction = mi.Vector3f(*[sum(rotation[3 * r + k] * local[k] for k in range(3)) for r in range(3)])
    length = dr.norm(direction)
    unit = direction / length
    rays = mi.Ray3f(mi.Point3f(*position) + unit * start, unit)
    hit = scene.ray_intersect_preliminary(rays, coherent=True)  # texel rays from a light: packet traversal
    depth = dr.select(hit.is_valid(), (hit.t + start) / length, np.inf)
    if clamp_near:
        depth = dr.maximum(depth, near)
    return device_arrays.host(depth, np.float32).reshape(len(frusta), resolution, resolution)


RAY_START = 0.02  # metres from a VAL where its real shadow rays begin (a VAL sits on its surface)
OCCUPANCY_BLOCKS = 32  # blocks per side of the virtual maps' occupancy (ShadowMaps.occupancy)


class ShadowMaps:
    """The 2 M maps of M VALs. resolution: texels per side; bias: relative depth tolerance;
    start: metres from the light where the real map's rays begin (see :func:`render_depths`)."""

    def __init__(self, real_scene, virtual_scene, boxes: np.ndarray, room_corners: np.ndarray,
                 resolution: int = 128, bias: float = 0.02, start: float = RAY_START) -> None:
        self.real_scene, self.virtual_scene = real_scene, virtual_scene
        self.boxes, self.room_corners = np.asarray(boxes), np.asarray(room_corners)
        self.resolution, self.bias, self.start = resolution, bias, start
        self.frusta: list[LightFrustum | None] = []
        self.real = np.zeros((0, resolution, resolution), np.float32)
        self.virtual = np.zeros((0, resolution, resolution), np.float32)
        self.made_at = np.zeros((0, 3))  # VAL positions the maps were made for
        self._previous = np.zeros((0, 3))  # positions of the last update
        self._moved_frame = np.zeros(0, np.int64)  # the update in which each light last moved
        self._frame = 0
        self._device = None  # device copies of the maps, made on demand after each change
        self._occupancy = None  # the virtual maps' occupancy sums, likewise

    def update(self, positions: np.ndarray, slices_per_frame: int | None = 1) -> list[int]:
        """Follow the model's VAL positions ``(M, 3)``: refit the frusta and re-render up to
        ``slices_per_frame`` slices (None: all) of each kind among those holding a light whose
        maps are stale, the slice of the most recently moved light first. Maps of lights that
        did not move are kept (the objects are static). Returns the lights updated."""
        positions = np.asarray(positions, np.float64)
        count = len(positions)
        self._frame += 1
        if count != len(self.made_at):
            self.real = np.full((count, self.resolution, self.resolution), np.inf, np.float32)
            self.virtual = np.full_like(self.real, np.inf)
            self.made_at = np.full((count, 3), np.nan)
            self._previous = np.full((count, 3), np.nan)
            self._moved_frame = np.zeros(count, np.int64)
        moving = ~np.all(np.isclose(self._previous, positions, atol=1e-4), axis=1)
        self._moved_frame[moving] = self._frame
        self._previous = positions.copy()
        if len(self.frusta) != count:
            self.frusta = [None] * count
        for j in np.flatnonzero(moving):  # the others' frusta stand: the objects do not move
            self.frusta[j] = fit_frustum(positions[j], self.boxes, self.room_corners)
        stale = ~np.all(np.isclose(self.made_at, positions, atol=1e-4), axis=1)
        slices = -(-count // SLICE)
        recency = [self._moved_frame[i * SLICE:(i + 1) * SLICE][stale[i * SLICE:(i + 1) * SLICE]].max(initial=-1)
                   for i in range(slices)]
        order = [i for i in np.argsort(recency, kind="stable")[::-1] if recency[i] >= 0]
        chosen: list[int] = []
        for slice_index in order[:len(order) if slices_per_frame is None else slices_per_frame]:
            lights = list(range(slice_index * SLICE, min((slice_index + 1) * SLICE, count)))
            bounded = [j for j in lights if not self.frusta[j].everywhere]
            if bounded:
                frusta = [self.frusta[j] for j in bounded]
                self.real[bounded] = render_depths(frusta, self.real_scene, self.resolution, clamp_near=True,
                                                   start=self.start)
                self.virtual[bounded] = render_depths(frusta, self.virtual_scene, self.resolution, clamp_near=False)
            self.made_at[lights] = positions[lights]
            chosen += lights
        if chosen or self._device is None or len(self.made_at) * self.resolution**2 != self._device[2]:
            self._device = self._occupancy = None
        return sorted(chosen)

    def clear(self) -> None:
        """Empty every map: nothing casts a shadow (until lights move and maps are re-rendered)."""
        self.real[:] = np.inf
        self.virtual[:] = np.inf
        self._device = self._occupancy = None

    def occupancy(self) -> tuple:
        """Where the virtual maps hold an occluder, for culling (``occupancy`` in
        :mod:`arlight.dnfi.client.culling`): each map cut into B^2 blocks (B = OCCUPANCY_BLOCKS, or
        the largest divisor of the resolution it shares), 1 where a texel of the block saw a
        virtual surface, as summed-area tables (M, B + 1, B + 1) with a zero first row and column,
        flat on the device (mi.Float), and B; made on demand after each change of the maps."""
        if self._occupancy is None:
            blocks = math.gcd(self.resolution, OCCUPANCY_BLOCKS)
            side = self.resolution // blocks
            held = np.isfinite(self.virtual).reshape(len(self.virtual), blocks, side, blocks, side).any(axis=(2, 4))
            sums = np.zeros((len(self.virtual), blocks + 1, blocks + 1), np.float32)
            sums[:, 1:, 1:] = held.cumsum(axis=1).cumsum(axis=2)
            self._occupancy = (device_arrays.floats(sums.ravel()), blocks)
        return self._occupancy

    def device_maps(self):
        """The real and the virtual maps as flat device arrays, 'nothing hit' as 3e38."""
        if self._device is None:
            def flat(maps: np.ndarray):
                return device_arrays.floats(np.where(np.isfinite(maps), maps, 3.0e38).ravel())

            self._device = (flat(self.real), flat(self.virtual), self.real.size)
        return self._device[0], self._device[1]

    def projection_table(self) -> np.ndarray:
        """:func:`projection_table` of the current frusta."""
        return projection_table(self.frusta)
