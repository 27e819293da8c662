"""Building and filling the radiance atlas (thesis 5.2.1, figures 5.5 and 5.6).

The room's mesh is unwrapped by xatlas; every texel of the R x R atlas gets the world position,
face normal and world-space area of the surface it covers (rasterised in UV space). Each HDR
camera frame is then projected into the atlas: a texel takes the camera's radiance where the
camera sees it (visibility against a depth map ray-cast from the mesh, like a shadow-map test),
weighted by w = cos(alpha) cos(beta) (alpha: angle to the camera's axis, beta: angle between
the view direction and the normal), and the weighted average over cameras is the texel's
radiance. Cameras and geometry are static, so each camera's footprint (seen texels, bilinear
taps, weights) is computed once and every update is a weighted gather. A dilation over the 8 neighbours, 2 texels wide, pads the charts against seams.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
import xatlas

from arlight.core.backend import mitsuba
from arlight.core.cameras import Camera, camera_rays, pixel_grid
from arlight.core.mesh import TriangleMesh
from arlight.core.pose import invert, transform_points
from arlight.dnfi.atlas import RadianceAtlas


@dataclass
class AtlasMesh:
    """The unwrapped mesh: vertices (V, 3), faces (F, 3), uvs (V, 2) in [0, 1] (u to the right,
    v down the atlas's rows), and a Mitsuba mesh of it for ray queries (hit -> uv)."""

    vertices: np.ndarray
    faces: np.ndarray
    uvs: np.ndarray
    _scene: object = field(default=None, repr=False)

    def mitsuba_scene(self):
        if self._scene is None:
            mi = mitsuba()
            mesh = mi.Mesh("atlas", len(self.vertices), len(self.faces), has_vertex_texcoords=True)
            params = mi.traverse(mesh)
            params["vertex_positions"] = mi.Float(self.vertices.astype(np.float32).ravel())
            params["faces"] = mi.UInt32(self.faces.astype(np.uint32).ravel())
            params["vertex_texcoords"] = mi.Float(self.uvs.astype(np.float32).ravel())
            params.update()
            self._scene = mi.load_dict({"type": "scene", "atlas": mesh})
        return self._scene

    def trace(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest hits of rays (N, 3): (distance (N,), uv (N, 2), hit (N,) bool)."""
        mi = mitsuba()
        o, d = origins.astype(np.float32), directions.astype(np.float32)
        si = self.mitsuba_scene().ray_intersect(mi.Ray3f(mi.Point3f(*o.T), mi.Vector3f(*d.T)))
        return np.asarray(si.t), np.asarray(si.uv).T, np.asarray(si.is_valid())


def unwrap(mesh: TriangleMesh) -> AtlasMesh:
    """UV-unwrap a mesh with xatlas (charts packed into [0, 1]^2)."""
    vmapping, faces, uvs = xatlas.parametrize(mesh.vertices, mesh.faces)
    return AtlasMesh(mesh.vertices[vmapping].astype(np.float32), faces.astype(np.int32), uvs.astype(np.float32))


def rasterise(unwrapped: AtlasMesh, resolution: int) -> RadianceAtlas:
    """Per-texel position, normal and area of the unwrapped mesh (radiance zero)."""
    position = np.zeros((resolution, resolution, 3), np.float32)
    normal = np.zeros((resolution, resolution, 3), np.float32)
    area = np.zeros((resolution, resolution), np.float32)
    for face in unwrapped.faces:
        p = unwrapped.vertices[face].astype(np.float64)
        t = unwrapped.uvs[face].astype(np.float64) * resolution  # texel units, x = u, y = v (row)
        world_area = 0.5 * np.linalg.norm(np.cross(p[1] - p[0], p[2] - p[0]))
        uv_area = 0.5 * abs((t[1, 0] - t[0, 0]) * (t[2, 1] - t[0, 1]) - (t[2, 0] - t[0, 0]) * (t[1, 1] - t[0, 1]))
        if world_area <= 0 or uv_area <= 1e-12:
            continue
        x0, y0 = np.floor(t.min(axis=0)).astype(int)
        x1, y1 = np.ceil(t.max(axis=0)).astype(int)
        xs, ys = np.meshgrid(np.arange(max(x0, 0), min(x1, resolution)) + 0.5,
                             np.arange(max(y0, 0), min(y1, resolution)) + 0.5)
        centres = np.stack([xs.ravel(), ys.ravel()], axis=1)
        matrix = np.array([t[1] - t[0], t[2] - t[0]]).T
        b = np.linalg.solve(matrix, (centres - t[0]).T).T  # barycentric (b1, b2)
        inside = (b[:, 0] >= -1e-9) & (b[:, 1] >= -1e-9) & (b.sum(axis=1) <= 1 + 1e-9)
        if not inside.any():
            continue
        b = b[inside]
        columns, rows = (centres[inside] - 0.5).astype(int).T
        position[rows, columns] = p[0] + b[:, :1] * (p[1] - p[0]) + b[:, 1:] * (p[2] - p[0])
        n = np.cross(p[1] - p[0], p[2] - p[0])
        normal[rows, columns] = n / np.linalg.norm(n)
        area[rows, columns] = world_area / uv_area
    return RadianceAtlas(position, normal, area, np.zeros_like(position))


def depth_map(unwrapped: AtlasMesh, camera: Camera, world_from_camera: np.ndarray) -> np.ndarray:
    """Distance (H, W) metres from the camera centre to the mesh along each pixel's ray (inf: none)."""
    origins, directions, valid = camera_rays(camera, world_from_camera, pixel_grid(camera.width, camera.height))
    t, _, hit = unwrapped.trace(origins, directions)
    return np.where(hit & valid, t, np.inf).reshape(camera.height, camera.width).astype(np.float32)


@dataclass
class CameraFootprint:
    """Where one static camera sees the atlas: the seen texels (K,) (flat indices), the four
    bilinear taps (K, 4) into the camera's flattened image, their weights (K, 4), and the
    texel's weight w = cos(alpha) cos(beta) (K,)."""

    texels: np.ndarray
    taps: np.ndarray
    tap_weights: np.ndarray
    weight: np.ndarray
    _device: tuple | None = field(default=None, repr=False)

    def device(self) -> tuple:
        """The footprint as Dr.Jit arrays (converted once): texels, taps (4), tap weights (4), weight."""
        if self._device is None:
            mi = mitsuba()
            self._device = (mi.UInt32(self.texels), [mi.UInt32(self.taps[:, t]) for t in range(4)],
                            [mi.Float(self.tap_weights[:, t]) for t in range(4)], mi.Float(self.weight))
        return self._device


def footprint(atlas: RadianceAtlas, camera: Camera, world_from_camera: np.ndarray, distance: np.ndarray,
              tolerance: float = 0.02) -> CameraFootprint:
    """The texels ``camera`` sees (distance to the camera within ``tolerance`` of its depth map,
    like a shadow-map test) with their bilinear taps and weights w = cos(alpha) cos(beta)."""
    flat = np.flatnonzero(atlas.valid.ravel())
    points = atlas.position.reshape(-1, 3)[flat].astype(np.float64)
    normals = atlas.normal.reshape(-1, 3)[flat].astype(np.float64)
    local = transform_points(invert(world_from_camera), points)
    pixels, front = camera.project(local)
    length = np.linalg.norm(local, axis=1)
    cos_alpha = np.clip(local[:, 2] / np.maximum(length, 1e-9), 0.0, 1.0)
    cos_beta = np.clip(np.sum((world_from_camera[:3, 3] - points) * normals, axis=1) / np.maximum(length, 1e-9),
                       0.0, 1.0)
    column, row = np.round(pixels[:, 0]).astype(int), np.round(pixels[:, 1]).astype(int)
    inside = front & (column >= 0) & (column < camera.width) & (row >= 0) & (row < camera.height)
    seen = np.zeros(len(points), bool)
    seen[inside] = length[inside] <= distance[row[inside], column[inside]] * (1 + tolerance) + 1e-3
    seen &= cos_alpha * cos_beta > 0
    w, h = camera.width, camera.height
    x = np.clip(pixels[seen, 0], 0, w - 1)
    y = np.clip(pixels[seen, 1], 0, h - 1)
    x0, y0 = np.minimum(x.astype(int), w - 2), np.minimum(y.astype(int), h - 2)
    fx, fy = x - x0, y - y0
    taps = np.stack([y0 * w + x0, y0 * w + x0 + 1, (y0 + 1) * w + x0, (y0 + 1) * w + x0 + 1], axis=1)
    tap_weights = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], axis=1)
    return CameraFootprint(flat[seen].astype(np.uint32), taps.astype(np.uint32), tap_weights.astype(np.float32),
                           (cos_alpha * cos_beta)[seen].astype(np.float32))


def project_frames(atlas: RadianceAtlas, footprints: list[CameraFootprint], images: list[np.ndarray]
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Weighted average radiance (R, R, 3) of the texels over the cameras' HDR images
    (H, W, 3) each, and the weight sum (R, R). Runs as Dr.Jit gathers and scatters."""
    mi = mitsuba()
    import drjit as dr

    size = atlas.area.size
    total = dr.zeros(mi.Color3f, size)
    weights = dr.zeros(mi.Float, size)
    for fp, image in zip(footprints, images):
        pixels = mi.Color3f(*np.asarray(image, np.float32).reshape(-1, 3).T)
        index, taps, tap_weights, weight = fp.device()
        sampled = dr.zeros(mi.Color3f, len(fp.texels))
        for tap, tap_weight in zip(taps, tap_weights):
            sampled += tap_weight * dr.gather(mi.Color3f, pixels, tap)
        dr.scatter_add(total, weight * sampled, index)
        dr.scatter_add(weights, weight, index)
    dr.eval(total, weights)
    weight_np = np.asarray(weights)
    radiance = np.asarray(total).T / np.maximum(weight_np, 1e-12)[:, None]
    return radiance.reshape(atlas.position.shape).astype(np.float32), weight_np.reshape(atlas.area.shape)


def dilate(radiance: np.ndarray, known: np.ndarray, texels: int = 2) -> np.ndarray:
    """Pad the charts: unknown texels next to known ones take the mean of their known 8-neighbours,
    ``texels`` times (thesis: a range of two texels)."""
    values, mask = radiance.copy(), known.astype(np.float32)
    kernel = np.ones((3, 3), np.float32)
    for _ in range(texels):
        sums = cv2.filter2D(values * mask[..., None], -1, kernel, borderType=cv2.BORDER_CONSTANT)
        counts = cv2.filter2D(mask, -1, kernel, borderType=cv2.BORDER_CONSTANT)
        grow = (mask == 0) & (counts > 0)
        values[grow] = sums[grow] / counts[grow, None]
        mask = np.maximum(mask, grow.astype(np.float32))
    return values
