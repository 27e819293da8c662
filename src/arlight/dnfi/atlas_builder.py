"""Building and filling the radiance atlas (thesis 5.2.1, figures 5.5 and 5.6).

The room's mesh is unwrapped by xatlas; every texel of the R x R atlas gets the world position,
face normal and world-space area of the surface it covers (rasterised in UV space). Each HDR
camera frame is then projected into the atlas: a texel takes the camera's radiance where the
camera sees it (visibility against a depth map ray-cast from the mesh, like a shadow-map test),
weighted by w = cos(alpha) cos(beta) (alpha: angle to the camera's axis, beta: angle between
the view direction and the normal), and the weighted average over cameras is the texel's
radiance. A dilation over the 8 neighbours, 2 texels wide, pads the charts against seams.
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


def bilinear(image: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Bilinear lookup of an (H, W, C) image at (N, 2) pixel coordinates (centres at integers), clamped."""
    h, w = image.shape[:2]
    x = np.clip(pixels[:, 0], 0, w - 1)
    y = np.clip(pixels[:, 1], 0, h - 1)
    x0, y0 = np.minimum(x.astype(int), w - 2), np.minimum(y.astype(int), h - 2)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    top = image[y0, x0] * (1 - fx) + image[y0, x0 + 1] * fx
    bottom = image[y0 + 1, x0] * (1 - fx) + image[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


def project_frames(atlas: RadianceAtlas, views: list[tuple[Camera, np.ndarray, np.ndarray, np.ndarray]],
                   tolerance: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """Weighted average radiance (R, R, 3) of the texels over camera views and the weight sum (R, R).

    views: (camera, world_from_camera, HDR image (H, W, 3), depth_map (H, W)). A texel is seen
    when its distance to the camera is within ``tolerance`` (relative) of the depth map there.
    """
    valid = atlas.valid
    points = atlas.position[valid].astype(np.float64)
    normals = atlas.normal[valid].astype(np.float64)
    total = np.zeros((len(points), 3))
    weights = np.zeros(len(points))
    for camera, pose, image, distance in views:
        local = transform_points(invert(pose), points)
        pixels, front = camera.project(local)
        length = np.linalg.norm(local, axis=1)
        cos_alpha = np.clip(local[:, 2] / np.maximum(length, 1e-9), 0.0, 1.0)
        to_camera = pose[:3, 3] - points
        cos_beta = np.clip(np.sum(to_camera * normals, axis=1) / np.maximum(length, 1e-9), 0.0, 1.0)
        column, row = np.round(pixels[:, 0]).astype(int), np.round(pixels[:, 1]).astype(int)
        inside = front & (column >= 0) & (column < camera.width) & (row >= 0) & (row < camera.height)
        seen = np.zeros(len(points), bool)
        seen[inside] = length[inside] <= distance[row[inside], column[inside]] * (1 + tolerance) + 1e-3
        w = np.where(seen, cos_alpha * cos_beta, 0.0)
        sampled = bilinear(image, pixels)
        total += w[:, None] * sampled
        weights += w
    radiance = np.zeros(atlas.position.shape, np.float32)
    weight_image = np.zeros(atlas.area.shape, np.float32)
    radiance[valid] = total / np.maximum(weights, 1e-12)[:, None]
    weight_image[valid] = weights
    return radiance, weight_image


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
