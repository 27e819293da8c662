"""The client's G-buffer (thesis figure 5.10): depth, normal, reflectance, indirect radiance and
the real/virtual flag of the reconstructed and the virtual geometry seen by the client camera.

One Mitsuba ray cast per pixel into the world's scene with the virtual objects in it (known
geometry and its diffuse reflectance stand for the reconstruction); the virtual objects'
indirect radiance is PRT (eq. 5.6) interpolated from the vertices with the hit's barycentric
coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.materials import ObjectMaterial
from arlight.core.mesh import TriangleMesh, box_corners
from arlight.dnfi.client.prt import indirect_radiance, transfer_coefficients


@dataclass
class ClientObject:
    """A virtual object for the client: its placed mesh (world space, vertex normals), material,
    and the PRT transfer of its vertices ``(V, 9)``."""

    mesh: TriangleMesh
    material: ObjectMaterial
    transfer: np.ndarray

    @classmethod
    def prepare(cls, mesh: TriangleMesh, material: ObjectMaterial, prt_resolution: int = 16) -> "ClientObject":
        return cls(mesh, material, transfer_coefficients(mesh, prt_resolution))

    @property
    def diffuse(self) -> np.ndarray:
        """The diffuse albedo PRT lights (3,): none for metal and glass (thesis section 5.4.6)."""
        if self.material.kind in ("metal", "glass"):
            return np.zeros(3)
        return np.asarray(self.material.albedo, np.float64)

    def box_corners(self) -> np.ndarray:
        """The 8 corners of its world-space bounding box: (8, 3)."""
        return box_corners(*self.mesh.bounds)


@dataclass
class ClientGBuffer:
    """(H, W) images: depth (camera z, metres, inf where nothing) and virtual (bool) on the host;
    ``surfaces`` holds, on the device (one lane per pixel, row-major), position, normal (unit,
    facing the camera), reflectance (diffuse), indirect (virtual pixels' PRT radiance), object
    (int, the virtual object's index, -1 elsewhere) and virtual (bool, as ``virtual``), which
    the shading kernel reads without a round trip through the host; they are read back as
    images on first use."""

    depth: np.ndarray
    virtual: np.ndarray
    surfaces: dict = field(repr=False)

    def _image(self, name: str) -> np.ndarray:
        return device_arrays.host(self.surfaces[name], np.float32).reshape(*self.depth.shape, 3)

    @cached_property
    def position(self) -> np.ndarray:
        return self._image("position")

    @cached_property
    def normal(self) -> np.ndarray:
        return self._image("normal")

    @cached_property
    def reflectance(self) -> np.ndarray:
        return self._image("reflectance")

    @cached_property
    def indirect(self) -> np.ndarray:
        return self._image("indirect")

    @cached_property
    def object(self) -> np.ndarray:
        return np.asarray(self.surfaces["object"]).reshape(self.depth.shape)

    @property
    def coverage(self) -> float:
        """Fraction of the screen the virtual objects cover."""
        return float(self.virtual.mean())


def virtual_scene(objects: list[ClientObject]):
    """One Mitsuba scene of all virtual meshes (shape k is object k)."""
    return mi.load_dict({"type": "scene", **{f"object_{k}": o.mesh.to_mitsuba(f"object_{k}")
                                             for k, o in enumerate(objects)}})


def client_gbuffer(world_from_camera: np.ndarray, camera_directions, shape: tuple[int, int], scene,
                   virtual_shapes: list, objects: list[ClientObject], radiance_sh: np.ndarray,
                   start: np.ndarray | None = None) -> ClientGBuffer:
    """One ray cast per pixel into ``scene`` (Mitsuba), whose virtual shapes are
    ``virtual_shapes[k]`` for ``objects[k]`` with the light model's radiance SH
    ``radiance_sh[k]``. camera_directions: the H W unit rays in camera space (row-major), a
    device 3-vector (see :func:`device_arrays.vectors`); shape: (H, W); start: (H W,) metres
    along each ray where it starts (the next layer behind a surface), or None. Everything per
    pixel runs in one Dr.Jit kernel; the camera's rotation enters it as opaque scalars."""
    rotation = [[dr.opaque(mi.Float, float(v)) for v in row] for row in world_from_camera[:3, :3]]
    directions = mi.Vector3f(*[sum(rotation[r][c] * camera_directions[c] for c in range(3)) for r in range(3)])
    origin = mi.Point3f(*[dr.opaque(mi.Float, float(v)) for v in world_from_camera[:3, 3]])
    rays = mi.Ray3f(origin if start is None else origin + directions * device_arrays.floats(start), directions)
    hit = scene.ray_intersect_preliminary(rays, coherent=True)  # camera rays: Embree's packet traversal
    # what the G-buffer reads (position, shading normal, the textures' uv), not the derivatives
    # RayFlags.All adds: the same images, for more work
    si = hit.compute_surface_interaction(rays, mi.RayFlags.Minimal | mi.RayFlags.UV | mi.RayFlags.ShadingFrame)
    found = si.is_valid()
    depth = dr.select(found, dr.dot(si.p - origin, mi.Vector3f(*[row[2] for row in rotation])), np.inf)
    normal = dr.select(dr.dot(si.sh_frame.n, directions) > 0, -si.sh_frame.n, si.sh_frame.n)
    reflectance = mi.Vector3f(si.bsdf().eval_diffuse_reflectance(si))
    indirect = dr.zeros(mi.Vector3f, dr.width(directions))
    virtual = dr.full(mi.Bool, False, dr.width(directions))
    index = dr.full(mi.Int32, -1, dr.width(directions))
    for k, (obj, mesh_shape) in enumerate(zip(objects, virtual_shapes)):
        mine = found & (hit.shape == mi.ShapePtr(mesh_shape))
        light = device_arrays.floats(indirect_radiance(obj.transfer, obj.diffuse, radiance_sh[k]).ravel())
        faces = mi.UInt32(np.ascontiguousarray(obj.mesh.faces.ravel(), np.uint32))

        def interpolated(indirect, mine=mine, faces=faces, light=light):
            """The PRT radiance at the hit, from its triangle's vertices (in packets of lanes
            that see the object: its gathers cost the same per lane whether masked or not)."""
            b1, b2 = hit.prim_uv.x, hit.prim_uv.y
            value = dr.zeros(mi.Vector3f, dr.width(b1))
            for corner, weight in enumerate((1.0 - b1 - b2, b1, b2)):
                vertex = dr.gather(mi.UInt32, faces, hit.prim_index * 3 + corner, mine)
                value += weight * mi.Vector3f(*[dr.gather(mi.Float, light, vertex * 3 + c, mine) for c in range(3)])
            return (dr.select(mine, value, indirect),)

        (indirect,) = dr.if_stmt((indirect,), mine, interpolated, lambda indirect: (indirect,))
        reflectance = dr.select(mine, mi.Vector3f(*[float(v) for v in obj.diffuse]), reflectance)
        index = dr.select(mine, k, index)
        virtual |= mine
    dr.eval(depth, normal, si.p, reflectance, indirect, virtual, index)  # one kernel: read one by one, each re-traces
    h, w = shape
    return ClientGBuffer(device_arrays.host(depth, np.float32).reshape(h, w), np.asarray(virtual).reshape(h, w),
                         {"position": mi.Vector3f(si.p), "normal": normal, "reflectance": reflectance,
                          "indirect": indirect, "object": index, "virtual": virtual})
