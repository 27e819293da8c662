"""The distance impostor (thesis section 7.4.1): a cube map of radiance and distance around a
centre close to the virtual object, made by splatting the point cloud like the G-buffer, with
mip levels of radiance for cone lookups. Faces and texels follow :mod:`arlight.core.cubemap`.

Each face is splatted as a 90-degree pinhole camera whose pixels are the face's texels; holes
are filled by push-pull per face. Distance is Euclidean, metres from the centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core.backend import dr, mi
from arlight.core.cameras import PinholeCamera
from arlight.core.pose import world_from_camera
from arlight.nei.acquisition.hash_grid import HashGrid
from arlight.nei.acquisition.splatting import splat

# camera axes (right = +s, down = +t, forward = the face's axis) of each face, columns of the rotation
FACE_AXES = (
    ((0, 0, -1), (0, -1, 0), (1, 0, 0)),
    ((0, 0, 1), (0, -1, 0), (-1, 0, 0)),
    ((1, 0, 0), (0, 0, 1), (0, 1, 0)),
    ((1, 0, 0), (0, 0, -1), (0, -1, 0)),
    ((1, 0, 0), (0, -1, 0), (0, 0, 1)),
    ((-1, 0, 0), (0, -1, 0), (0, 0, -1)),
)


HIDDEN_TOLERANCE = 0.05  # relative: a point this much farther than the stored distance is hidden
HIDDEN_MARGIN = 0.02  # metres, on top: the depth of a grazing texel changes this much across it


def face_camera(resolution: int) -> PinholeCamera:
    """The 90-degree pinhole camera whose pixel centres are a face's texel centres."""
    half = resolution / 2
    return PinholeCamera(resolution, resolution, half, half, half - 0.5, half - 0.5)


def face_pose(face: int, centre: np.ndarray) -> np.ndarray:
    """``world_from_camera`` (4, 4) of face ``face``'s camera at ``centre`` (3,)."""
    return world_from_camera(np.asarray(FACE_AXES[face], np.float64).T, centre)


def radiance_mips(faces: np.ndarray) -> list[np.ndarray]:
    """Mip chain of cube-map faces (6, R, R, 3), R a power of two: 2x2 means per face down to 1x1."""
    levels = [faces.astype(np.float32)]
    while levels[-1].shape[1] > 1:
        f = levels[-1]
        r = f.shape[1] // 2
        levels.append(f.reshape(6, r, 2, r, 2, 3).mean(axis=(2, 4), dtype=np.float32))
    return levels


@dataclass
class DistanceImpostor:
    """centre: (3,) metres; radiance: mip chain, level l ``(6, R / 2^l, R / 2^l, 3)`` linear RGB;
    distance: ``(6, R, R)`` metres from the centre; coverage: ``(6, R, R)`` bool, texels a
    sample really landed on (the rest is push-pull filled)."""

    centre: np.ndarray
    radiance: list[np.ndarray]
    distance: np.ndarray
    coverage: np.ndarray

    @classmethod
    def build(cls, grid: HashGrid, centre: np.ndarray, resolution: int = 256) -> "DistanceImpostor":
        """Splat ``grid``'s samples into the six faces around ``centre`` (3,); ``resolution`` a
        power of two. Faces nothing landed on take the median distance and zero radiance."""
        if resolution < 1 or resolution & (resolution - 1):
            raise ValueError(f"distance impostor resolution must be a power of two, got {resolution}")
        centre = np.asarray(centre, np.float64)
        camera = face_camera(resolution)
        centres = (np.arange(resolution) + 0.5) / resolution * 2.0 - 1.0
        t, s = np.meshgrid(centres, centres, indexing="ij")
        stretch = np.sqrt(1.0 + s * s + t * t).astype(np.float32)  # z-depth to distance
        radiance = np.zeros((6, resolution, resolution, 3), np.float32)
        distance = np.zeros((6, resolution, resolution), np.float32)
        coverage = np.zeros((6, resolution, resolution), bool)
        samples = grid.samples(spatially_ordered=True)
        for face in range(6):
            raw = splat(camera, face_pose(face, centre), samples, footprints=True)
            coverage[face] = raw.coverage
            if raw.coverage.any():
                filled = raw.filled()
                radiance[face], distance[face] = filled.radiance, filled.depth * stretch
        known = distance[coverage]
        fallback = float(np.median(known)) if known.size else 1.0
        distance = np.where(distance > 0, distance, fallback).astype(np.float32)
        return cls(centre, radiance_mips(radiance), distance, coverage)

    @property
    def resolution(self) -> int:
        return self.distance.shape[1]

    def _device(self):
        """The radiance mips one after the other (level l's texels start at 8 (R^2 - (R >> l)^2),
        the texels of the finer levels) and the distances, as device arrays."""
        if getattr(self, "_arrays", None) is None:
            self._arrays = (mi.Float(np.concatenate([level.ravel() for level in self.radiance])),
                            mi.Float(self.distance.ravel()))
        return self._arrays

    def _texel(self, directions, resolution):
        """Linear texel index ``face R^2 + row R + column`` of directions (mi.Vector3f) on an R x R
        level; ``resolution`` an int or a mi.UInt32 per lane."""
        d = directions
        ax, ay, az = dr.abs(d.x), dr.abs(d.y), dr.abs(d.z)
        is_x = (ax >= ay) & (ax >= az)
        is_y = ~is_x & (ay >= az)
        face = dr.select(is_x, dr.select(d.x < 0, 1, 0), dr.select(is_y, dr.select(d.y < 0, 3, 2),
                                                                      dr.select(d.z < 0, 5, 4)))
        face = mi.UInt32(face)
        major = dr.maximum(dr.select(is_x, ax, dr.select(is_y, ay, az)), 1e-12)
        s_num = dr.select(is_x, dr.select(d.x < 0, d.z, -d.z), dr.select(is_y, d.x, dr.select(d.z < 0, -d.x, d.x)))
        t_num = dr.select(is_y, dr.select(d.y < 0, -d.z, d.z), -d.y)
        size, last = mi.Float(resolution), mi.Int32(resolution) - 1
        column = dr.clip(mi.Int32(dr.floor((s_num / major + 1.0) * 0.5 * size)), 0, last)
        row = dr.clip(mi.Int32(dr.floor((t_num / major + 1.0) * 0.5 * size)), 0, last)
        resolution = mi.UInt32(resolution)
        return face * (resolution * resolution) + mi.UInt32(row) * resolution + mi.UInt32(column)

    def distance_towards(self, directions):
        """Stored distance (mi.Float, metres) in directions (mi.Vector3f, any length) from the centre."""
        _, distance = self._device()
        return dr.gather(mi.Float, distance, self._texel(directions, self.resolution))

    def hides(self, points):
        """Points (mi.Point3f) the centre does not see (mi.Bool): farther from it than the stored
        distance towards them, by HIDDEN_TOLERANCE and HIDDEN_MARGIN. Such a point cannot see
        an object at the centre either: the table top between the object on it and the floor."""
        toward = points - mi.Point3f(*[float(v) for v in self.centre])
        return dr.norm(toward) > self.distance_towards(toward) * (1.0 + HIDDEN_TOLERANCE) + HIDDEN_MARGIN

    def level_for(self, solid_angle):
        """Continuous mip level (mi.Float) whose texels cover ``solid_angle`` steradians."""
        texel = 4.0 * np.pi / (6.0 * self.resolution**2)
        return dr.clip(0.5 * dr.log2(dr.maximum(solid_angle / texel, 1.0)), 0.0, float(len(self.radiance) - 1))

    def radiance_towards(self, directions, level):
        """Radiance (mi.Color3f) in directions (mi.Vector3f) at continuous mip ``level`` (mi.Float):
        nearest texel within a level, linear between levels. Two texels a lane: masking the
        gathers of the levels a lane does not read saved nothing on a CPU."""
        levels, _ = self._device()
        finest = self.resolution
        low = mi.UInt32(dr.floor(level))
        high = dr.minimum(low + 1, len(self.radiance) - 1)
        weight = level - mi.Float(low)

        def texel(at):
            resolution = mi.UInt32(finest) >> at
            return 8 * (finest * finest - resolution * resolution) + self._texel(directions, resolution)

        return dr.lerp(dr.gather(mi.Color3f, levels, texel(low)), dr.gather(mi.Color3f, levels, texel(high)), weight)
