"""The virtual object to insert (thesis section 7.4.2): any triangle mesh, placed in the room,
with a material, its solid voxelisation, and primary visibility by ray casting the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.cameras import PinholeCamera, camera_rays, pixel_grid
from arlight.core.materials import ObjectMaterial
from arlight.core.mesh import TriangleMesh, box_corners
from arlight.core.pose import invert
from arlight.core.shading_model import bounce_albedo
from arlight.nei.object.volume import ObjectVolume


def seen_side_normals(geometric: np.ndarray, shading: np.ndarray, to_camera: np.ndarray) -> np.ndarray:
    """Unit normals (N, 3) of N hits on the side the camera sees: the shading normals (N, 3),
    turned with their triangle's ``geometric`` normal (N, 3) towards ``to_camera`` (N, 3). Near a
    silhouette an interpolated shading normal can face away from the camera while its triangle
    faces it; turned by its own sign it would point into the body, every self-shadow ray would
    start inside and the pixel would come out black (one of the 747 Bunny pixels of a 7-Scenes
    kitchen frame). There the geometric normal shades instead."""
    side = np.where(np.einsum("ij,ij->i", geometric, to_camera) < 0, -1.0, 1.0)[:, None]
    geometric, shading = geometric * side, shading * side
    return np.where((np.einsum("ij,ij->i", shading, to_camera) > 0)[:, None], shading, geometric)


@dataclass
class PrimaryHits:
    """The object's pixels in one view: mask (H, W) bool, where the object is the nearest surface;
    position, normal (world, unit, facing the camera), to_camera (unit): (M, 3) for the M masked
    pixels in row-major order."""

    mask: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    to_camera: np.ndarray


class VirtualObject:
    """The virtual object to insert, placed in the room, with its material and solid voxelisation
    (thesis section 7.4.2).

    Args:
        mesh: any triangle mesh, in its own frame (+y its up).
        position: (3,) metres, where the bottom centre of its bounding box goes.
        scale: uniform scale of the mesh.
        rotate_y_deg: rotation about its own +y, degrees.
        material: its BRDF (:class:`~arlight.core.materials.ObjectMaterial`).
        volume_resolution: (X, Y, Z) voxels of its solid voxelisation.
        up: (3,) the world's up direction, which the mesh's +y is turned to.
    """

    def __init__(self, mesh: TriangleMesh, position, scale: float = 1.0, rotate_y_deg: float = 0.0,
                 material: ObjectMaterial = ObjectMaterial(), volume_resolution=(32, 32, 32),
                 up=(0.0, 1.0, 0.0)) -> None:
        self.material = material
        self.albedo = bounce_albedo(material)  # (3,) its colour as a diffuse stand-in (secondary bounces, guides)
        self.world_from_object = mesh.placement(position, scale, rotate_y_deg, up)
        self.world_mesh = mesh.transformed(self.world_from_object)
        self.volume = ObjectVolume.build(mesh, self.world_from_object, volume_resolution, self.albedo)
        self._scene = mi.load_dict({"type": "scene", "object": self.world_mesh.to_mitsuba("object")})

    @property
    def centre(self) -> np.ndarray:
        """Centre of the placed object's bounding box, (3,) metres."""
        return self.world_mesh.centre

    def primary(self, camera: PinholeCamera, world_from_camera: np.ndarray, real_depth: np.ndarray,
                jitter: tuple[float, float] = (0.0, 0.0)) -> PrimaryHits:
        """Cast a ray through every pixel (offset by ``jitter`` pixels) at the object; it shows where
        it is nearer than the real surface's z-depth ``real_depth`` (H, W) metres (0 = nothing known)."""
        columns, rows = self._screen_box(camera, world_from_camera, jitter)
        width = columns.stop - columns.start
        if width == 0 or rows.stop == rows.start:
            empty = np.zeros((0, 3))
            return PrimaryHits(np.zeros((camera.height, camera.width), bool), empty, empty, empty)
        pixels = pixel_grid(width, rows.stop - rows.start) + [columns.start + jitter[0], rows.start + jitter[1]]
        origins, directions, valid = camera_rays(camera, world_from_camera, pixels)
        rays = mi.Ray3f(device_arrays.points(origins), device_arrays.vectors(directions))
        si = self._scene.ray_intersect(rays, mi.RayFlags.All, coherent=True)  # camera rays: packet traversal
        found = si.is_valid()
        dr.eval(found, si.p, si.sh_frame.n, si.n)  # together: read one by one, each would trace the rays again
        hit = np.asarray(found) & valid
        position = device_arrays.host(si.p)
        forward = invert(world_from_camera)[2, :3]
        z = (position - world_from_camera[:3, 3]) @ forward
        real = np.asarray(real_depth, np.float64)[rows, columns].ravel()
        inside = hit & ((real <= 0) | (z < real))
        to_camera = -directions[inside]
        normal = seen_side_normals(device_arrays.host(si.n)[inside], device_arrays.host(si.sh_frame.n)[inside],
                                   to_camera)
        mask = np.zeros((camera.height, camera.width), bool)
        mask[rows, columns] = inside.reshape(-1, width)
        return PrimaryHits(mask, position[inside], normal, to_camera)

    def _screen_box(self, camera: PinholeCamera, world_from_camera: np.ndarray,
                    jitter: tuple[float, float]) -> tuple[slice, slice]:
        """(columns, rows) of the pixels whose (jittered) centres can see the object: the box of
        its bounding box's projected corners, a pixel wider, where the camera is an undistorted
        pinhole with the whole box in front of it (a convex box then projects into the hull of
        its corners); the whole image otherwise. An object usually covers a few percent of the
        frame, and casting every pixel costs more on the host than the rays themselves."""
        everything = slice(0, camera.width), slice(0, camera.height)
        if not isinstance(camera, PinholeCamera) or camera.is_distorted:
            return everything
        corners = box_corners(*self.world_mesh.bounds)
        local = (corners - world_from_camera[:3, 3]) @ np.asarray(world_from_camera)[:3, :3]
        if np.any(local[:, 2] <= 1e-6):
            return everything
        pixels, _ = camera.project(local)
        first = np.floor(pixels.min(axis=0) - np.asarray(jitter) - 1.0).astype(int)
        last = np.ceil(pixels.max(axis=0) - np.asarray(jitter) + 1.0).astype(int)
        start = np.clip(first, 0, [camera.width, camera.height])
        stop = np.clip(last + 1, start, [camera.width, camera.height])
        return slice(int(start[0]), int(stop[0])), slice(int(start[1]), int(stop[1]))
