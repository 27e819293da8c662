"""Building and filling the radiance atlas (thesis 5.2.1, figures 5.5 and 5.6).

The room's mesh is unwrapped by xatlas; every texel of the R x R atlas gets the world position,
face normal and world-space area of the surface it covers (rasterised in UV space). Each HDR
camera frame is then projected into the atlas: a texel takes the camera's radiance where the
camera sees it (visibility against a depth map ray-cast from the mesh, like a shadow-map test),
weighted by w = cos(alpha) cos(beta) (alpha: angle to the camera's axis, beta: angle between
the view direction and the normal), and the weighted average over cameras is the texel's
radiance. Cameras and geometry are static, so each camera's footprint (seen texels, bilinear
taps, weights) is computed once, the weights are normalised once, and every update is one gather
kernel over the seen texels (:class:`AtlasProjection`).

A dilation over the 8 neighbours, 2 texels wide, pads the charts against seams. The server reads
the padded atlas only where its cube maps look it up, so :func:`dilation_weights` gives the
dilation as an exact sparse linear operator at those texels instead of dilating every texel of
every update.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
import scipy.sparse
import xatlas

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.cameras import Camera, camera_rays, pixel_grid
from arlight.core.mesh import TriangleMesh
from arlight.core.pose import invert, transform_points
from arlight.dnfi.server.atlas import RadianceAtlas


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
        si = self.mitsuba_scene().ray_intersect(device_arrays.rays(origins, directions))
        return np.asarray(si.t), np.asarray(si.uv).T, np.asarray(si.is_valid())


def unwrap(mesh: TriangleMesh) -> AtlasMesh:
    """UV-unwrap a mesh with xatlas (charts packed into [0, 1]^2)."""
    vmapping, faces, uvs = xatlas.parametrize(mesh.vertices, mesh.faces)
    return AtlasMesh(mesh.vertices[vmapping].astype(np.float32), faces.astype(np.int32), uvs.astype(np.float32))


def rasterise(unwrapped: AtlasMesh, resolution: int) -> RadianceAtlas:
    """The surface texels of the unwrapped mesh at ``resolution``^2: position, normal, area (radiance zero)."""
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
    return RadianceAtlas.from_images(position, normal, area)


def depth_map(unwrapped: AtlasMesh, camera: Camera, world_from_camera: np.ndarray) -> np.ndarray:
    """Distance (H, W) metres from the camera centre to the mesh along each pixel's ray (inf: none)."""
    origins, directions, valid = camera_rays(camera, world_from_camera, pixel_grid(camera.width, camera.height))
    t, _, hit = unwrapped.trace(origins, directions)
    return np.where(hit & valid, t, np.inf).reshape(camera.height, camera.width).astype(np.float32)


@dataclass
class CameraFootprint:
    """Where one static camera sees the atlas: the seen texels (S,) (indices into the atlas's
    texel lists), the top-left bilinear tap (S,) into the camera's flattened image, the tap's
    fractions (S, 2) (x, y), and the texel's weight w = cos(alpha) cos(beta) (S,)."""

    texels: np.ndarray
    pixel: np.ndarray
    fraction: np.ndarray
    weight: np.ndarray


def footprint(atlas: RadianceAtlas, camera: Camera, world_from_camera: np.ndarray, distance: np.ndarray,
              tolerance: float = 0.02) -> CameraFootprint:
    """The texels ``camera`` sees (distance to the camera within ``tolerance`` of its depth map,
    like a shadow-map test) with their bilinear taps and weights w = cos(alpha) cos(beta)."""
    points = atlas.position.astype(np.float64)
    normals = atlas.normal.astype(np.float64)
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
    return CameraFootprint(np.flatnonzero(seen), (y0 * w + x0).astype(np.uint32),
                           np.stack([x - x0, y - y0], axis=1).astype(np.float32),
                           (cos_alpha * cos_beta)[seen].astype(np.float32))


class AtlasProjection:
    """The cameras' footprints merged into one gather kernel over the texels some camera sees.

    For texel t and camera c the weight w_c(t) / sum_c w_c(t) is fixed (static cameras and
    geometry), so the weighted average of eq. (thesis 5.2.1) is sum_c w_c(t) / W(t) * bilinear_c(t)
    without scatters or a division per update. ``seen``: (K,) bool over the atlas's texels;
    :meth:`__call__` returns the radiance of the seen texels in their order."""

    def __init__(self, footprints: list[CameraFootprint], widths: list[int], count: int) -> None:
        total = np.zeros(count)
        for fp in footprints:
            np.add.at(total, fp.texels, fp.weight)
        self.seen = total > 0
        position = np.cumsum(self.seen) - 1  # atlas texel -> index among the seen ones
        seen_count = int(self.seen.sum())
        self._cameras = []
        self._frames: list = [None] * len(footprints)  # each camera's latest frame, on the device
        for fp, width in zip(footprints, widths):
            index = position[fp.texels]
            pixel = np.zeros(seen_count, np.uint32)
            fraction = np.zeros((seen_count, 2), np.float32)
            weight = np.zeros(seen_count, np.float32)
            pixel[index], fraction[index], weight[index] = fp.pixel, fp.fraction, fp.weight / total[fp.texels]
            self._cameras.append((device_arrays.uints(pixel), device_arrays.floats(fraction[:, 0]),
                                  device_arrays.floats(fraction[:, 1]), device_arrays.floats(weight), width))

    def missing(self, images: list[np.ndarray | None]) -> list[int]:
        """The cameras that have neither a new image in ``images`` nor an earlier one."""
        return [k for k, image in enumerate(images) if image is None and self._frames[k] is None]

    def __call__(self, images: list[np.ndarray | None]):
        """Radiance (mi.Color3f, one lane per seen texel) from one HDR image (H, W, 3) per camera;
        a camera whose image is None (no new frame) keeps its last one. Only new frames are
        uploaded; the one gather kernel reads every camera's current frame (cheaper on the
        device than keeping a partial sum per camera and re-projecting just the new ones)."""
        if len(images) != len(self._cameras):
            raise ValueError(f"{len(images)} images for {len(self._cameras)} cameras")
        for k, image in enumerate(images):
            if image is not None:
                self._frames[k] = device_arrays.floats(np.asarray(image, np.float32).ravel())
            elif self._frames[k] is None:
                raise ValueError(f"camera {k} has not delivered a frame yet")
        channels = [mi.Float(0.0)] * 3
        for (pixel, fx, fy, weight, width), flat in zip(self._cameras, self._frames):
            active = weight > 0
            for c in range(3):
                def tap(offset: int):
                    return dr.gather(mi.Float, flat, (pixel + offset) * 3 + c, active)
                top, bottom = dr.lerp(tap(0), tap(1), fx), dr.lerp(tap(width), tap(width + 1), fx)
                channels[c] = channels[c] + weight * dr.lerp(top, bottom, fy)
        radiance = mi.Color3f(*channels)
        dr.eval(radiance)
        return radiance


NEIGHBOURS = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx]


def dilation_weights(known: np.ndarray, texels: np.ndarray, steps: int = 2) -> scipy.sparse.csr_matrix:
    """The dilation of the atlas, read at ``texels``, as a sparse matrix (L, R * R).

    known: (R, R) bool, the texels that hold a value; texels: (L,) flat row-major indices. Each of
    ``steps`` rounds gives every unknown texel with known 8-neighbours the mean of those
    neighbours and then counts it as known (thesis 5.2.1: a range of two texels), so row l holds
    the weights of the known texels that make up texel l's padded value (all zero where even the
    dilation leaves it empty)."""
    size = known.shape[0]
    masks = [known.astype(bool)]
    for _ in range(steps):
        near = cv2.dilate(masks[-1].astype(np.uint8), np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT) > 0
        masks.append(masks[-1] | near)

    def rows(flat: np.ndarray, step: int) -> scipy.sparse.csr_matrix:
        if step == 0:
            hit = masks[0].ravel()[flat]
            return scipy.sparse.csr_matrix((np.ones(hit.sum()), (np.flatnonzero(hit), flat[hit])),
                                           shape=(len(flat), size * size))
        before = masks[step - 1].ravel()
        y, x = np.divmod(flat, size)
        keep = before[flat]
        ny = y[:, None] + np.array([d[0] for d in NEIGHBOURS])
        nx = x[:, None] + np.array([d[1] for d in NEIGHBOURS])
        inside = (ny >= 0) & (ny < size) & (nx >= 0) & (nx < size)
        neighbour = np.where(inside, ny * size + nx, 0)
        usable = inside & before[neighbour] & ~keep[:, None]
        count = usable.sum(axis=1)
        sources = np.concatenate([flat[keep], neighbour[usable]])
        unique, where = np.unique(sources, return_inverse=True)
        row_of = np.concatenate([np.flatnonzero(keep), np.nonzero(usable)[0]])
        value = np.concatenate([np.ones(keep.sum()), 1.0 / count[np.nonzero(usable)[0]]])
        select = scipy.sparse.csr_matrix((value, (row_of, where)), shape=(len(flat), len(unique)))
        return select @ rows(unique, step - 1)

    return rows(np.asarray(texels, np.int64), steps).tocsr()
