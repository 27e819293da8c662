"""The virtual objects' indirect light as SH (thesis 5.2.4, figure 5.9, eq. 5.7 and 5.9),
with the light the virtual objects pass to each other.

Each object has a 6 x R^2 cube map at its centre. Its texels see either a room surface, read
from the (dilated) atlas, or another virtual object. Everything they see is static, so the cube
maps are never rendered: at setup each becomes a matrix from the radiance of the few thousand
atlas texels it reads to 9 SH coefficients, and, per other object j, a 9 x 9 matrix from j's
irradiance SH to the SH of the light j reflects into the cube map.

Interreflections follow the thesis's 2n cube maps: object j appears in object i's maps as a
diffuse surface of its albedo lit by j's *total* light (direct and indirect SH, "illuminated by
PRT too") of the previous update, so b updates of a static scene carry b - 1 bounces between the
objects. Per object two SH sets come out: the indirect one (room's indirect light plus the
others' reflections) that the LightModel carries, and the total one the next update reflects.
"""

from __future__ import annotations

import numpy as np

from arlight.core import cubemap, device_arrays, sh
from arlight.core.backend import mi
from arlight.dnfi.server.atlas import RadianceAtlas
from arlight.dnfi.server.atlas_builder import AtlasMesh, dilation_weights
from arlight.dnfi.server.recording import VirtualObject


def _object_scene(obj: VirtualObject):
    """A Mitsuba scene of one object's mesh."""
    return mi.load_dict({"type": "scene", "object": obj.mesh.to_mitsuba("object")})


def _trace(scene, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance (N,) (inf: miss) and the surface normal facing the ray (N, 3) of rays against ``scene``."""
    si = scene.ray_intersect(device_arrays.rays(origins, directions))
    hit = np.asarray(si.is_valid())
    normal = np.asarray(si.n).T.astype(np.float64)
    normal *= -np.sign(np.sum(normal * directions, axis=1, keepdims=True) + 1e-12)
    return np.where(hit, np.asarray(si.t), np.inf), normal


class CubeMapLookups:
    """The static cube-map lookups of all objects. ``support`` (S,): the atlas texels (indices
    into the atlas's lists) any cube map reads; ``room`` (n, 9, S): their radiance -> SH of each
    object; ``bounce`` (n, n, 9, 9): object j's irradiance SH -> the SH of its reflected light in
    object i's map (zero on the diagonal and without object meshes); ``total`` (n, 9, 3): each
    object's total radiance SH from the last update."""

    def __init__(self, atlas: RadianceAtlas, mesh: AtlasMesh, centres: np.ndarray,
                 objects: list[VirtualObject] | None = None, cube: int = 32) -> None:
        centres = np.asarray(centres, np.float64).reshape(-1, 3)
        objects = objects or []
        if objects and len(objects) != len(centres):
            raise ValueError(f"{len(objects)} object meshes for {len(centres)} object centres")
        size = atlas.resolution
        directions = cubemap.texel_directions(cube).reshape(-1, 3)
        projection = sh.projection_weights(cube).astype(np.float64)  # (9, texels)
        known = atlas.image(np.ones(atlas.count, bool), fill=False)
        n = len(centres)
        self.albedo = np.array([o.albedo for o in objects], np.float64).reshape(-1, 3) if objects else np.zeros((n, 3))
        self.bounce = np.zeros((n, n, 9, 9))
        scenes = [_object_scene(obj) for obj in objects]
        supports, weights = [], []
        for i, centre in enumerate(centres):
            origins = np.broadcast_to(centre, directions.shape)
            distance, uv, hit = mesh.trace(origins, directions)
            distance = np.where(hit, distance, np.inf)
            others = [j for j in range(len(objects)) if j != i]  # the maps of object i hold the n - 1 others
            traced = [_trace(scenes[j], origins, directions) for j in others]
            if others:
                t = np.stack([d for d, _ in traced])  # (n - 1, texels)
                nearest, nearest_distance = np.argmin(t, axis=0), np.min(t, axis=0)
                for k, (j, (_, normal)) in enumerate(zip(others, traced)):
                    owned = (nearest == k) & (nearest_distance < distance)
                    self.bounce[i, j] = projection[:, owned] @ sh.basis(normal[owned]).astype(np.float64)
                room = hit & (distance <= nearest_distance)
            else:
                room = hit
            texel = np.clip((uv * size).astype(int), 0, size - 1)
            dilated = dilation_weights(known, texel[:, 1] * size + texel[:, 0])
            columns = np.unique(dilated.indices)
            supports.append(columns)
            weights.append((dilated[:, columns].T @ (projection * room[None, :]).T).T)  # (9, columns)
        support = np.unique(np.concatenate(supports)) if supports else np.zeros(0, np.int64)
        seen_index = np.full(size * size, -1, np.int64)
        seen_index[atlas.texels] = np.arange(atlas.count)
        self.support = seen_index[support]
        self.room = np.zeros((n, 9, len(support)))
        for i, (columns, weight) in enumerate(zip(supports, weights)):
            self.room[i][:, np.searchsorted(support, columns)] = weight
        self.total = np.zeros((n, 9, 3))

    def room_sh(self, values: np.ndarray) -> np.ndarray:
        """SH (n, 9, 3) of the room alone from the radiance (S, 3) of the ``support`` texels."""
        return (self.room @ np.asarray(values, np.float64)).astype(np.float32)

    def update(self, indirect: np.ndarray, total: np.ndarray) -> np.ndarray:
        """Indirect radiance SH (n, 9, 3) of each object from the indirect and the total
        (direct + indirect) radiance (S, 3) of the support texels, adding the light the other
        objects reflect as lit by the last update's total light; keeps this update's total."""
        irradiance = np.stack([sh.irradiance_from_radiance(t) for t in self.total]) if len(self.total) else self.total
        reflected = np.einsum("ijab,jbc,jc->iac", self.bounce, irradiance.astype(np.float64), self.albedo / np.pi)
        self.total = self.room @ np.asarray(total, np.float64) + reflected
        return (self.room @ np.asarray(indirect, np.float64) + reflected).astype(np.float32)
