"""The client's G-buffer (thesis figure 5.10): depth, normal, reflectance, indirect radiance and
the real/virtual flag of the reconstructed and the virtual geometry seen by the client camera.

The reconstructed scene's part comes from the world's Mitsuba scene (known geometry and its
diffuse reflectance); virtual objects are ray cast (Mitsuba), and their indirect radiance is
PRT (eq. 5.6) interpolated from the vertices with the hit's barycentric coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import mitsuba
from arlight.core.cameras import PinholeCamera, camera_rays, pixel_grid
from arlight.core.mesh import TriangleMesh
from arlight.core.pose import invert
from arlight.dnfi.prt import indirect_radiance, transfer_coefficients
from arlight.world.renderer import GBuffer


@dataclass
class ClientObject:
    """A virtual object for the client: its placed mesh (world space, vertex normals), albedo
    (3,), and the PRT transfer of its vertices ``(V, 9)``."""

    mesh: TriangleMesh
    albedo: np.ndarray
    transfer: np.ndarray

    @classmethod
    def prepare(cls, mesh: TriangleMesh, albedo, prt_resolution: int = 16) -> "ClientObject":
        return cls(mesh, np.asarray(albedo, np.float64), transfer_coefficients(mesh, prt_resolution))

    def box_corners(self) -> np.ndarray:
        """The 8 corners of its world-space bounding box: (8, 3)."""
        low, high = self.mesh.bounds
        return np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])


@dataclass
class ClientGBuffer:
    """(H, W) images: depth (camera z, metres, inf where nothing), virtual (bool), position,
    normal (unit, facing the camera), reflectance, indirect (virtual pixels' PRT radiance)."""

    depth: np.ndarray
    virtual: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    reflectance: np.ndarray
    indirect: np.ndarray

    @property
    def coverage(self) -> float:
        """Fraction of the screen the virtual objects cover."""
        return float(self.virtual.mean())


def virtual_scene(objects: list[ClientObject]):
    """One Mitsuba scene of all virtual meshes (shape k is object k)."""
    mi = mitsuba()
    return mi.load_dict({"type": "scene", **{f"object_{k}": o.mesh.to_mitsuba(f"object_{k}")
                                             for k, o in enumerate(objects)}})


def client_gbuffer(camera: PinholeCamera, world_from_camera: np.ndarray, real: GBuffer, objects: list[ClientObject],
                   scenes: list, radiance_sh: np.ndarray) -> ClientGBuffer:
    """Combine the real G-buffer ``real`` (same camera and pose) with the virtual objects, each in
    its own Mitsuba scene ``scenes[k]`` with the light model's radiance SH ``radiance_sh[k]``."""
    mi = mitsuba()
    h, w = camera.height, camera.width
    origins, directions, valid = camera_rays(camera, world_from_camera, pixel_grid(w, h))
    forward = invert(world_from_camera)[2, :3]
    depth = np.where(real.hit, real.depth, np.inf).ravel().astype(np.float64)
    position = real.position.reshape(-1, 3).astype(np.float64)
    normal = real.normal.reshape(-1, 3).astype(np.float64)
    reflectance = real.albedo.reshape(-1, 3).astype(np.float64)
    indirect = np.zeros((h * w, 3))
    virtual = np.zeros(h * w, bool)
    rays = mi.Ray3f(device_arrays.points(origins), device_arrays.vectors(directions))
    for k, (obj, scene) in enumerate(zip(objects, scenes)):
        hit = scene.ray_intersect_preliminary(rays)
        si = hit.compute_surface_interaction(rays)
        found = np.asarray(hit.is_valid()) & valid
        p = device_arrays.host(si.p)
        z = (p - world_from_camera[:3, 3]) @ forward
        nearer = found & (z < depth)
        barycentric = np.stack([np.asarray(hit.prim_uv.x), np.asarray(hit.prim_uv.y)], axis=1)
        faces = obj.mesh.faces[np.asarray(hit.prim_index)[nearer]]
        weights = np.column_stack([1.0 - barycentric[nearer].sum(axis=1), barycentric[nearer]])
        vertex_light = indirect_radiance(obj.transfer, obj.albedo, radiance_sh[k])
        indirect[nearer] = np.einsum("nk,nkc->nc", weights, vertex_light[faces])
        depth[nearer], position[nearer] = z[nearer], p[nearer]
        normal[nearer] = device_arrays.host(si.sh_frame.n)[nearer]
        reflectance[nearer] = obj.albedo
        virtual[nearer] = True
    normal = np.where(np.sum(normal * directions, axis=1, keepdims=True) > 0, -normal, normal)
    shape = (h, w)
    return ClientGBuffer(depth.reshape(shape), virtual.reshape(shape), position.reshape(*shape, 3),
                         normal.reshape(*shape, 3), reflectance.reshape(*shape, 3), indirect.reshape(*shape, 3))
