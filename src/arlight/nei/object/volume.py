"""The virtual object's solid voxelisation (thesis section 7.4.2): a small volume tightly around
the object, in the object's own frame, with mips, storing per voxel the occupancy tau (the
probability of a surface, 1 inside), the albedo and the outward normal. Rays and cones from
real surfaces and from the object itself march it for self-shadows, the object's influence on
the background and secondary bounces (section 7.4.5).

Inside tests vote: a voxel centre casts rays in seven directions and counts surface crossings
with Mitsuba; it is inside when most counts are odd. A watertight mesh makes every vote agree;
holes (the Stanford Bunny has five) only flip the few directions that pass through them, and
the fraction of voxels whose votes disagree is reported as :attr:`ObjectVolume.disagreement`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy import ndimage

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.mesh import TriangleMesh
from arlight.nei.environment.query import cone_diameter
from arlight.nei.environment.voxel_pyramid import VoxelPyramid

SKIP_BLOCK = 4  # level-0 voxels: the blocks a ray's march steps over where nothing is

VOTE_DIRECTIONS = np.array([[0.31, 0.87, 0.38], [-0.74, 0.21, 0.64], [0.12, -0.58, 0.81], [0.93, -0.27, -0.24],
                            [-0.41, -0.66, -0.63], [-0.17, 0.79, -0.59], [0.56, 0.18, -0.81]])
MAX_CROSSINGS = 64


def crossing_counts(mesh: TriangleMesh, points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """How often rays from ``points`` (N, 3) along each of ``directions`` (D, 3) cross the mesh:
    (N, D) int; the mesh's Mitsuba scene and the points are set up once for all directions."""
    scene = mi.load_dict({"type": "scene", "mesh": mesh.to_mitsuba("object")})
    epsilon = 1e-4 * float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    start = device_arrays.points(points)
    columns = []
    for direction in np.asarray(directions, np.float64):
        d = mi.Vector3f(*[float(v) for v in direction / np.linalg.norm(direction)])
        origins = start
        counts = dr.zeros(mi.UInt32, len(points))
        active = dr.full(mi.Bool, True, len(points))
        for _ in range(MAX_CROSSINGS):
            hit = scene.ray_intersect_preliminary(mi.Ray3f(origins, d), active)
            active &= hit.is_valid()
            counts += mi.UInt32(active)
            origins = dr.select(active, origins + d * (hit.t + epsilon), origins)
            dr.eval(origins, counts, active)
            if not dr.any(active):
                break
        columns.append(np.asarray(counts).astype(np.int64))
    return np.stack(columns, axis=1)


@dataclass
class ObjectHit:
    """What a ray or cone met in the object: transmittance (mi.Float, 1 = missed it), distance
    (mi.Float metres, where the accumulated opacity passed 1/2, inf otherwise), and the surface
    it first touched: position (mi.Point3f), normal (mi.Vector3f, world, outward; minus the
    direction where it touched nothing), albedo (mi.Color3f, 0 where it touched nothing)."""

    transmittance: object
    distance: object
    position: object
    normal: object
    albedo: object

    def take(self, index) -> "ObjectHit":
        """The lanes ``index`` (mi.UInt32) of these hits."""
        return ObjectHit(*(device_arrays.take(value, index) for value in
                           (self.transmittance, self.distance, self.position, self.normal, self.albedo)))


@dataclass
class ObjectVolume:
    """low: (3,) object-frame corner of voxel (0, 0, 0); size: (3,) voxel edges, object units;
    shape: (X, Y, Z); world_from_object: (4, 4) placement with uniform scale; occupancy:
    (X, Y, Z) float32 level 0; pyramid: channels (tau, tau x albedo RGB, normal XYZ in the object frame);
    boundary_edges: the mesh's open edges; disagreement: fraction of voxels whose votes split;
    coarsest_levels_skipped: mip levels cones never read (see :meth:`march`)."""

    low: np.ndarray
    size: np.ndarray
    shape: tuple[int, int, int]
    world_from_object: np.ndarray
    occupancy: np.ndarray
    pyramid: VoxelPyramid
    boundary_edges: int
    disagreement: float
    coarsest_levels_skipped: int = 3

    @classmethod
    def build(cls, mesh: TriangleMesh, world_from_object: np.ndarray, resolution: tuple[int, int, int] = (32, 32, 32),
              albedo=(0.7, 0.7, 0.7)) -> "ObjectVolume":
        """Voxelise ``mesh`` (its own frame) into ``resolution`` voxels over its box, padded by one voxel."""
        shape = tuple(int(r) for r in resolution)
        box = mesh.bounds.astype(np.float64)
        size = (box[1] - box[0]) / (np.array(shape) - 2)
        low = box[0] - size
        axes = [low[a] + (np.arange(shape[a]) + 0.5) * size[a] for a in range(3)]
        centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        odd = crossing_counts(mesh, centres, VOTE_DIRECTIONS) % 2
        votes = odd.sum(axis=1)
        inside = votes * 2 > len(VOTE_DIRECTIONS)
        disagreement = float(np.mean((votes > 0) & (votes < len(VOTE_DIRECTIONS))))
        occupancy = inside.reshape(shape).astype(np.float32)
        smooth = ndimage.gaussian_filter(occupancy, 1.0)
        gradient = np.stack(np.gradient(smooth, *size), axis=-1)
        normal = -gradient / np.maximum(np.linalg.norm(gradient, axis=-1, keepdims=True), 1e-12)
        colour = occupancy[..., None] * np.asarray(albedo, np.float32)  # premultiplied: mips average surfaces only
        grid = np.concatenate([occupancy[..., None], colour, normal.astype(np.float32)], axis=-1)
        boundary = trimesh.grouping.group_rows(mesh.to_trimesh().edges_sorted, require_count=1)
        return cls(low, size, shape, np.asarray(world_from_object, np.float64), occupancy, VoxelPyramid(grid),
                   len(boundary), disagreement)

    def _occupied_blocks(self):
        """Per SKIP_BLOCK^3 block of level-0 voxels, whether a trilinear lookup anywhere in it can
        read occupancy (any voxel within one of the block, which the lookups' 2x2x2 footprint
        reaches): (mi.Float of 0 or 1, X-major, block grid shape (3,) int)."""
        if getattr(self, "_blocks", None) is None:
            reach = ndimage.maximum_filter(self.occupancy > 0, size=3, mode="constant")
            blocks = -(-np.array(self.shape) // SKIP_BLOCK)
            padded = np.zeros(blocks * SKIP_BLOCK, bool)
            padded[:self.shape[0], :self.shape[1], :self.shape[2]] = reach
            occupied = padded.reshape(blocks[0], SKIP_BLOCK, blocks[1], SKIP_BLOCK, blocks[2], SKIP_BLOCK).any(axis=(1, 3, 5))
            self._blocks = (mi.Float(occupied.astype(np.float32).ravel()), blocks)
        return self._blocks

    @property
    def scale(self) -> float:
        return float(np.cbrt(abs(np.linalg.det(self.world_from_object[:3, :3]))))

    @property
    def voxel(self) -> float:
        """The smallest voxel edge in world metres."""
        return float(self.size.min()) * self.scale

    def _to_voxels(self, origins, directions):
        """World rays -> origin and direction in level-0 voxel units (t keeps its world meaning)."""
        inverse = np.linalg.inv(self.world_from_object)
        scale = 1.0 / self.size
        m = inverse[:3, :3] * scale[:, None]
        offset = (inverse[:3, 3] - self.low) * scale
        m, offset = m.tolist(), offset.tolist()

        def apply(v, translate):
            return [m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2] + (offset[r] if translate else 0.0)
                    for r in range(3)]

        return mi.Point3f(*apply(origins, True)), mi.Vector3f(*apply(directions, False))

    def box_interval(self, origins, directions):
        """Slab test of world rays against the volume: (t_enter, t_exit, hit) as mi.Float, mi.Float, mi.Bool."""
        o, d = self._to_voxels(origins, directions)
        t_enter, t_exit = 0.0, np.inf
        for axis in range(3):
            inv = dr.rcp(dr.select(dr.abs(d[axis]) > 1e-12, d[axis], 1e-12))
            t0 = (0.0 - o[axis]) * inv
            t1 = (float(self.shape[axis]) - o[axis]) * inv
            t_enter = dr.maximum(t_enter, dr.minimum(t0, t1))
            t_exit = dr.minimum(t_exit, dr.maximum(t0, t1))
        return t_enter, t_exit, t_exit > dr.maximum(t_enter, 0.0)

    def march(self, origins, directions, solid_angle, t_limit=None, start: float = 0.0) -> ObjectHit:
        """March world rays or cones (solid angle mi.Float, 0 for rays) through the volume from
        ``start`` metres (or where they enter it) to where they leave it or ``t_limit`` (mi.Float,
        metres: the environment's hit, so that real occluders in front of the object count).

        A cone reads the occupancy (trilinear) on the mip level of its diameter, but never on the
        ``coarsest_levels_skipped`` coarsest levels, whose few voxels average the object with the
        empty corners of its box; it steps half a diameter. The fraction of its cross-section the
        object blocks is the largest occupancy of its footprint along the way: exact for a convex
        object, where compositing the occupancies step by step (as scene cone tracing does)
        over-occludes cones that graze the boundary for many steps (tests/test_nei_rendering.py
        checks the march against the view factor of a sphere's shadow)."""
        n = dr.width(directions)
        o, d = self._to_voxels(origins, directions)
        t_enter, t_exit, hit_box = self.box_interval(origins, directions)
        t_end = t_exit if t_limit is None else dr.minimum(t_exit, t_limit)
        voxel = self.voxel
        pyramid = self.pyramid
        max_level = float(max(pyramid.level_count - 1 - self.coarsest_levels_skipped, 0))

        def cond(t, transmittance, hit_t, touch_t, albedo, normal):
            return hit_box & (t < t_end) & (transmittance > 0.02)

        blocks, block_shape = self._occupied_blocks()

        def body(t, transmittance, hit_t, touch_t, albedo, normal):
            diameter = dr.maximum(cone_diameter(solid_angle, t), voxel)
            level = dr.minimum(dr.log2(diameter / voxel), max_level)
            p = o + d * t
            step = dr.maximum(0.5 * diameter, 0.75 * voxel)
            # on level 0 (rays, and cones while they are narrower than a voxel), a lookup in a
            # block no occupancy reaches reads zero and changes nothing: step over the rest of
            # the block (or of level 0) at once, on the same lattice of samples
            block = [dr.clip(mi.Int32(dr.floor(p[a] * (1.0 / SKIP_BLOCK))), 0, int(block_shape[a]) - 1)
                     for a in range(3)]
            linear = (block[0] * int(block_shape[1]) + block[1]) * int(block_shape[2]) + block[2]
            empty = (level <= 0.0) & (dr.gather(mi.Float, blocks, mi.UInt32(linear), level <= 0.0) == 0.0)
            leave = dr.select(solid_angle > 0, voxel / cone_diameter(solid_angle, 1.0), np.inf)
            for a in range(3):
                face = mi.Float(block[a] + dr.select(d[a] > 0, 1, 0)) * SKIP_BLOCK
                leave = dr.minimum(leave, dr.select(dr.abs(d[a]) > 1e-12, (face - o[a]) / d[a], np.inf))
            skipped = dr.maximum(dr.ceil((leave - t) / step), 1.0)
            [tau] = pyramid.sample(p, level, channels=(0,), active=~empty, trilinear=True)
            # the surface is the one at the first step with any occupancy, until it passes 1/2
            touching = (hit_t == np.inf) & (tau > 0)
            r, g, b, nx, ny, nz = pyramid.sample(p, level, channels=range(1, 7), active=touching, trilinear=True)
            touch_t = dr.select(touching, t, touch_t)
            albedo = dr.select(touching, mi.Color3f(r, g, b) / dr.maximum(tau, 1e-6), albedo)
            normal = dr.select(touching, mi.Vector3f(nx, ny, nz), normal)
            transmittance = dr.minimum(transmittance, 1.0 - tau)
            hit_t = dr.select((hit_t == np.inf) & (transmittance <= 0.5), t, hit_t)
            return dr.select(empty, t + skipped * step, t + step), transmittance, hit_t, touch_t, albedo, normal

        state = (dr.maximum(t_enter, start), dr.full(mi.Float, 1.0, n), dr.full(mi.Float, np.inf, n),
                 dr.zeros(mi.Float, n), dr.zeros(mi.Color3f, n), dr.zeros(mi.Vector3f, n))
        _, transmittance, hit_t, touch_t, albedo, local_normal = dr.while_loop(
            state, cond, body, labels=("t", "transmittance", "hit_t", "touch_t", "albedo", "normal"),
            label="object march")
        rotation = (self.world_from_object[:3, :3] / self.scale).tolist()
        normal = mi.Vector3f(*[rotation[r][0] * local_normal.x + rotation[r][1] * local_normal.y
                               + rotation[r][2] * local_normal.z for r in range(3)])
        length = dr.norm(normal)
        normal = dr.select(length > 1e-6, normal / dr.maximum(length, 1e-6), -directions)
        position = origins + directions * touch_t
        return ObjectHit(transmittance, hit_t, position, normal, albedo)
