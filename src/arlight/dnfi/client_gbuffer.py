"""The client's G-buffer (thesis figure 5.10): depth, normal, reflectance, indirect radiance and
the real/virtual flag of the reconstructed and the virtual geometry seen by the client camera.

One Mitsuba ray cast per pixel into the world's scene with the virtual objects in it (known
geometry and its diffuse reflectance stand for the reconstruction); the virtual objects'
indirect radiance is PRT (eq. 5.6) interpolated from the vertices with the hit's barycentric
coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import mitsuba
from arlight.core.mesh import TriangleMesh
from arlight.dnfi.prt import indirect_radiance, transfer_coefficients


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


def client_gbuffer(world_from_camera: np.ndarray, camera_directions: np.ndarray, shape: tuple[int, int], scene,
                   virtual_shapes: list, objects: list[ClientObject], radiance_sh: np.ndarray) -> ClientGBuffer:
    """One ray cast per pixel into ``scene`` (the world's real and virtual shapes, Mitsuba), the
    virtual ones being ``virtual_shapes[k]`` for ``objects[k]`` with the light model's radiance
    SH ``radiance_sh[k]``. camera_directions: (H W, 3) unit rays in camera space (row-major);
    shape: (H, W)."""
    mi = mitsuba()
    import drjit as dr

    directions = camera_directions @ world_from_camera[:3, :3].T
    origin = world_from_camera[:3, 3]
    rays = mi.Ray3f(mi.Point3f(*[float(v) for v in origin]), device_arrays.vectors(directions))
    hit = scene.ray_intersect_preliminary(rays)
    si = hit.compute_surface_interaction(rays)
    albedo = si.bsdf().eval_diffuse_reflectance(si)
    mine_k = [hit.shape == mi.ShapePtr(mesh_shape) for mesh_shape in virtual_shapes]
    valid = si.is_valid()
    # evaluated together: read one by one, each would trace all rays again
    dr.eval(hit.t, hit.prim_index, hit.prim_uv, si.p, si.sh_frame.n, albedo, valid, *mine_k)
    found = np.asarray(valid)
    depth = np.where(found, device_arrays.host(hit.t) * camera_directions[:, 2], np.inf)
    position, normal = device_arrays.host(si.p), device_arrays.host(si.sh_frame.n)
    reflectance = device_arrays.host(albedo)
    indirect = np.zeros_like(position)
    virtual = np.zeros(len(depth), bool)
    prim_index = np.asarray(hit.prim_index)
    barycentric = np.stack([np.asarray(hit.prim_uv.x), np.asarray(hit.prim_uv.y)], axis=1)
    for k, obj in enumerate(objects):
        mine = found & np.asarray(mine_k[k])
        faces = obj.mesh.faces[prim_index[mine]]
        weights = np.column_stack([1.0 - barycentric[mine].sum(axis=1), barycentric[mine]])
        vertex_light = indirect_radiance(obj.transfer, obj.albedo, radiance_sh[k])
        indirect[mine] = np.einsum("nk,nkc->nc", weights, vertex_light[faces])
        reflectance[mine] = obj.albedo
        virtual |= mine
    normal = np.where(np.sum(normal * directions, axis=1, keepdims=True) > 0, -normal, normal)
    h, w = shape
    return ClientGBuffer(depth.reshape(h, w), virtual.reshape(h, w), position.reshape(h, w, 3),
                         normal.reshape(h, w, 3), reflectance.reshape(h, w, 3), indirect.reshape(h, w, 3))
