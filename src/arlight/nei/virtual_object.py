"""The virtual object to insert (thesis section 7.4.2): any triangle mesh, placed in the room,
with a material, its solid voxelisation, and primary visibility by ray casting the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from arlight.core import brdf, device_arrays
from arlight.core.backend import mitsuba
from arlight.core.cameras import PinholeCamera, camera_rays, pixel_grid
from arlight.core.mesh import TriangleMesh
from arlight.core.pose import invert
from arlight.nei.object_volume import ObjectVolume

MaterialKind = Literal["lambert", "phong", "metal"]


@dataclass(frozen=True)
class ObjectMaterial:
    """kind: ``lambert`` (albedo), ``phong`` (normalised Blinn-Phong: albedo is the diffuse part,
    ``specular`` the glossy one, ``exponent`` its sharpness) or ``metal`` (gold by default:
    complex index ``eta`` + i ``k`` per RGB channel, rescaled Schlick Fresnel)."""

    kind: MaterialKind = "lambert"
    albedo: tuple[float, float, float] = (0.7, 0.7, 0.7)
    specular: float = 0.2
    exponent: float = 64.0
    eta: tuple[float, float, float] = (0.17, 0.42, 1.37)
    k: tuple[float, float, float] = (3.2, 2.4, 1.8)

    def brdf(self):
        if self.kind == "lambert":
            return brdf.Lambert(self.albedo)
        if self.kind == "phong":
            return brdf.BlinnPhong(specular=self.specular, exponent=self.exponent, diffuse=self.albedo)
        if self.kind == "metal":
            return brdf.Metal(self.eta, self.k, self.exponent)
        raise ValueError(f"unknown material {self.kind!r}: use lambert, phong or metal")

    @property
    def bounce_albedo(self) -> np.ndarray:
        """The colour a diffuse stand-in reflects in secondary bounces (section 7.4.4: the object
        is taken as diffuse there): the albedo, or a metal's reflectance at normal incidence."""
        if self.kind == "metal":
            return brdf.rescaled_schlick_fresnel(np.ones(1), self.eta, self.k)[0]
        return np.asarray(self.albedo, np.float64) + (self.specular if self.kind == "phong" else 0.0)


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
    rotated about +y; volume_resolution: voxels (X, Y, Z) of its solid voxelisation."""

    def __init__(self, mesh: TriangleMesh, position, scale: float = 1.0, rotate_y_deg: float = 0.0,
                 material: ObjectMaterial = ObjectMaterial(), volume_resolution=(32, 32, 32)) -> None:
        mi = mitsuba()
        self.material = material
        self.world_from_object = mesh.placement(position, scale, rotate_y_deg)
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
        si = self._scene.ray_intersect(mi.Ray3f(device_arrays.points(origins), device_arrays.vectors(directions)))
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
