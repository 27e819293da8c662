"""The virtual object to insert (thesis section 7.4.2): any triangle mesh, placed in the room,
with a material, its solid voxelisation, and primary visibility by ray casting the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import mitsuba
from arlight.core.cameras import PinholeCamera, camera_rays, pixel_grid
from arlight.core.materials import ObjectMaterial
from arlight.core.mesh import TriangleMesh
from arlight.core.pose import invert
from arlight.nei.object_volume import ObjectVolume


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
    """mesh: in its own frame; placed at ``position`` (bottom centre of its box, metres), scaled,
    rotated about its +y, which then points along the world's ``up``; volume_resolution: voxels
    (X, Y, Z) of its solid voxelisation."""

    def __init__(self, mesh: TriangleMesh, position, scale: float = 1.0, rotate_y_deg: float = 0.0,
                 material: ObjectMaterial = ObjectMaterial(), volume_resolution=(32, 32, 32),
                 up=(0.0, 1.0, 0.0)) -> None:
        mi = mitsuba()
        self.material = material
        self.world_from_object = mesh.placement(position, scale, rotate_y_deg, up)
        self.world_mesh = mesh.transformed(self.world_from_object)
        self.volume = ObjectVolume.build(mesh, self.world_from_object, volume_resolution, material.bounce_albedo)
        self._scene = mi.load_dict({"type": "scene", "object": self.world_mesh.to_mitsuba("object")})

    @property
    def centre(self) -> np.ndarray:
        """Centre of the placed object's bounding box, (3,) metres."""
        return self.world_mesh.centre

    def primary(self, camera: PinholeCamera, world_from_camera: np.ndarray, real_depth: np.ndarray,
                jitter: tuple[float, float] = (0.0, 0.0)) -> PrimaryHits:
        """Cast a ray through every pixel (offset by ``jitter`` pixels) at the object; it shows where
        it is nearer than the real surface's z-depth ``real_depth`` (H, W) metres (0 = nothing known)."""
        mi = mitsuba()
        import drjit as dr

        pixels = pixel_grid(camera.width, camera.height) + np.asarray(jitter, np.float64)
        origins, directions, valid = camera_rays(camera, world_from_camera, pixels)
        rays = mi.Ray3f(device_arrays.points(origins), device_arrays.vectors(directions))
        si = self._scene.ray_intersect(rays, mi.RayFlags.All, coherent=True)  # camera rays: packet traversal
        found = si.is_valid()
        dr.eval(found, si.p, si.sh_frame.n)  # together: read one by one, each would trace the rays again
        hit = np.asarray(found) & valid
        position = device_arrays.host(si.p)
        forward = invert(world_from_camera)[2, :3]
        z = (position - world_from_camera[:3, 3]) @ forward
        real = np.asarray(real_depth, np.float64).ravel()
        mask = hit & ((real <= 0) | (z < real))
        normal = device_arrays.host(si.sh_frame.n)[mask]
        to_camera = -directions[mask]
        normal = np.where(np.sum(normal * to_camera, axis=1, keepdims=True) < 0, -normal, normal)
        return PrimaryHits(mask.reshape(camera.height, camera.width), position[mask], normal, to_camera)
