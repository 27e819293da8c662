"""Triangle meshes: loading through trimesh (OBJ, PLY, STL, GLB/glTF), transforms, Mitsuba meshes."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from arlight.core.backend import mi


class MeshError(ValueError):
    """A mesh file could not be read or holds no usable triangles; the message names the file."""


def box_corners(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of the axis-aligned box from ``low`` to ``high`` (3,) each."""
    return np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) turning direction ``a`` (3,) into ``b`` (3,) (Rodrigues)."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis, cos = np.cross(a, b), float(np.dot(a, b))
    if np.linalg.norm(axis) < 1e-12:
        if cos > 0:
            return np.eye(3)
        helper = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
        axis = np.cross(a, helper)
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)  # a half turn about an axis normal to a
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + cos)


@dataclass(frozen=True)
class TriangleMesh:
    """An indexed triangle mesh.

    vertices: (V, 3) float32, metres. faces: (F, 3) int32 vertex indices, counter-clockwise
    seen from outside. normals: (V, 3) float32 unit vertex normals, or None for flat shading.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None

    @classmethod
    def from_trimesh(cls, mesh: trimesh.Trimesh, smooth: bool = True) -> "TriangleMesh":
        """Wrap a trimesh mesh (vertex normals are trimesh's area-weighted ones when ``smooth``)."""
        normals = np.asarray(mesh.vertex_normals, np.float32) if smooth else None
        return cls(np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int32), normals)

    def to_trimesh(self) -> trimesh.Trimesh:
        return trimesh.Trimesh(self.vertices, self.faces, vertex_normals=self.normals, process=False)

    @property
    def bounds(self) -> np.ndarray:
        """Axis-aligned bounding box ``(2, 3)``: minimum corner, maximum corner, metres."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def centre(self) -> np.ndarray:
        """Centre of the bounding box ``(3,)``."""
        return self.bounds.mean(axis=0)

    def transformed(self, matrix: np.ndarray) -> "TriangleMesh":
        """The mesh under a 4x4 affine transform (normals by the inverse transpose, renormalised)."""
        matrix = np.asarray(matrix, np.float64)
        vertices = self.vertices @ matrix[:3, :3].T + matrix[:3, 3]
        normals = None
        if self.normals is not None:
            normals = self.normals @ np.linalg.inv(matrix[:3, :3])
            normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        faces = self.faces if np.linalg.det(matrix[:3, :3]) > 0 else self.faces[:, ::-1].copy()
        return TriangleMesh(vertices.astype(np.float32), faces, None if normals is None else normals.astype(np.float32))

    def placement(self, position: np.ndarray, scale: float = 1.0, rotate_y_deg: float = 0.0,
                  up: np.ndarray = (0.0, 1.0, 0.0)) -> np.ndarray:
        """The 4x4 transform that moves the bottom centre of the mesh's box to ``position`` (3,),
        scales it uniformly by ``scale``, rotates it by ``rotate_y_deg`` about its +y and then
        turns its +y to the world's ``up`` (3,) about ``position`` (captures whose world is not
        y-up, such as 7-Scenes with y down)."""
        box = self.bounds
        bottom = np.array([(box[0, 0] + box[1, 0]) / 2, box[0, 1], (box[0, 2] + box[1, 2]) / 2])
        angle = np.radians(rotate_y_deg)
        rotation = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
        rotation = rotation_between(np.array([0.0, 1.0, 0.0]), np.asarray(up, np.float64)) @ rotation
        matrix = np.eye(4)
        matrix[:3, :3] = scale * rotation
        matrix[:3, 3] = np.asarray(position, np.float64) - matrix[:3, :3] @ bottom
        return matrix

    def placed(self, position: np.ndarray, scale: float = 1.0, rotate_y_deg: float = 0.0,
               up: np.ndarray = (0.0, 1.0, 0.0)) -> "TriangleMesh":
        """Place the mesh by :meth:`placement`."""
        return self.transformed(self.placement(position, scale, rotate_y_deg, up))

    def is_watertight(self) -> bool:
        """Whether every edge is shared by exactly two faces with consistent winding (trimesh)."""
        return bool(self.to_trimesh().is_watertight)

    def to_mitsuba(self, name: str = "mesh", bsdf=None):
        """A ``mitsuba.Mesh`` of the active variant (see :mod:`arlight.core.backend`)."""
        props = mi.Properties()
        if bsdf is not None:
            props["bsdf"] = bsdf
        mesh = mi.Mesh(name, len(self.vertices), len(self.faces), props, has_vertex_normals=self.normals is not None)
        params = mi.traverse(mesh)
        params["vertex_positions"] = mi.Float(self.vertices.ravel())
        params["faces"] = mi.UInt32(self.faces.astype(np.uint32).ravel())
        if self.normals is not None:
            params["vertex_normals"] = mi.Float(self.normals.ravel())
        params.update()
        return mesh


def load_mesh(path: str | Path, smooth: bool = True) -> TriangleMesh:
    """Read a triangle mesh (OBJ, PLY, STL, GLB/glTF, OFF) through trimesh.

    Scenes (glTF) are flattened with their node transforms into one mesh. Raises
    :class:`MeshError` naming the file when it is missing, unreadable or has no triangles.
    """
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"{path}: no such mesh file")
    try:
        loaded = trimesh.load(path, force="mesh", process=True)
    except Exception as error:  # trimesh raises many types for malformed files
        raise MeshError(f"{path}: cannot read mesh ({type(error).__name__}: {error})") from error
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshError(f"{path}: holds no triangles")
    if not np.all(np.isfinite(loaded.vertices)):
        raise MeshError(f"{path}: has non-finite vertex positions")
    return TriangleMesh.from_trimesh(loaded, smooth=smooth)
