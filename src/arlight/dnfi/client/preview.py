"""A minimal client view: a diffuse virtual object lit by a LightModel (VALs by eq. 5.4, without
shadows, plus the object's indirect SH), seen by a pinhole camera. The full differential client
with shadow maps, PRT and tiled culling is thesis section 5.3 / chapter 6 (not built yet)."""

from __future__ import annotations

import numpy as np

from arlight.core import device_arrays, sh
from arlight.core.backend import mi
from arlight.core.cameras import PinholeCamera, camera_rays, pixel_grid
from arlight.core.mesh import TriangleMesh
from arlight.dnfi.light_model import LightModel


class ObjectPreview:
    """Renders one mesh (world space) under changing light models."""

    def __init__(self, mesh: TriangleMesh, albedo=(0.7, 0.7, 0.7)) -> None:
        self.albedo = np.asarray(albedo, np.float32)
        self.scene = mi.load_dict({"type": "scene", "object": mesh.to_mitsuba("object")})

    def render(self, model: LightModel, camera: PinholeCamera, world_from_camera: np.ndarray,
               object_index: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Linear radiance (H, W, 3) and coverage mask (H, W) of the object."""
        origins, directions, _ = camera_rays(camera, world_from_camera, pixel_grid(camera.width, camera.height))
        si = self.scene.ray_intersect(device_arrays.rays(origins, directions))
        hit = np.asarray(si.is_valid())
        points, normals = np.asarray(si.p).T[hit], np.asarray(si.sh_frame.n).T[hit]
        irradiance = model.irradiance(points, normals)
        if object_index < len(model.sh):
            irradiance = irradiance + sh.evaluate(sh.irradiance_from_radiance(model.sh[object_index]), normals)
        image = np.zeros((camera.height * camera.width, 3), np.float32)
        image[hit] = self.albedo / np.pi * np.maximum(irradiance, 0.0)
        return image.reshape(camera.height, camera.width, 3), hit.reshape(camera.height, camera.width)
