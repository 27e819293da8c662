"""The real part of a scene as one triangle mesh (walls with their window openings, furniture,
light panels and windows), for the distributed framework's radiance atlas."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from arlight.core.mesh import TriangleMesh
from arlight.world.mitsuba_scene import box_matrix, load_scene_mesh, rectangle_matrix, wall_piece_matrices
from arlight.world.scene import Emitter, Scene, Shape

_QUAD = (np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float64), np.array([[0, 1, 2], [0, 2, 3]]))


def _transformed(vertices: np.ndarray, faces: np.ndarray, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return vertices @ matrix[:3, :3].T + matrix[:3, 3], faces


def _mounted(shape: Shape, emitter: Emitter, distance: float = 0.02) -> bool:
    """Whether an area light lies flat on a rectangle (parallel, within ``distance`` metres): the
    panel hides the surface behind it, so the atlas must not hold that surface as well."""
    normal, other = np.asarray(shape.normal, np.float64), np.asarray(emitter.normal, np.float64)
    normal, other = normal / np.linalg.norm(normal), other / np.linalg.norm(other)
    offset = np.asarray(emitter.center) - np.asarray(shape.center)
    return emitter.kind == "area" and np.dot(normal, other) > 0.99 and abs(np.dot(offset, normal)) < distance


def real_scene_mesh(scene: Scene, base_dir: Path) -> TriangleMesh:
    """All real surfaces (shapes and emitters) as one mesh, faces wound so that their normals
    point where the surfaces face (into the room for walls, outwards for furniture). Windows
    and light panels mounted on a rectangle are cut out of it."""
    parts: list[tuple[np.ndarray, np.ndarray]] = []
    cube = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    for shape in scene.shapes:
        if shape.kind == "rectangle":
            cut = [e for e in scene.emitters if e.wall == shape.name or (e.wall is None and _mounted(shape, e))]
            matrices = wall_piece_matrices(shape, cut) if cut else [
                rectangle_matrix(shape.center, shape.size, shape.normal, shape.up)]
            parts += [_transformed(*_QUAD, m) for m in matrices]
        elif shape.kind == "box":
            parts.append(_transformed(np.asarray(cube.vertices), np.asarray(cube.faces),
                                      box_matrix(shape.center, shape.size, shape.rotate_y_deg)))
        elif shape.kind == "sphere":
            sphere = trimesh.creation.icosphere(subdivisions=3, radius=shape.radius)
            parts.append((np.asarray(sphere.vertices) + shape.center, np.asarray(sphere.faces)))
        else:
            placed = load_scene_mesh(shape.file, base_dir).placed(shape.center, shape.scale, shape.rotate_y_deg)
            parts.append((placed.vertices.astype(np.float64), placed.faces))
    for emitter in scene.emitters:
        parts.append(_transformed(*_QUAD, rectangle_matrix(emitter.center, emitter.size, emitter.normal, emitter.up)))
    vertices, faces, offset = [], [], 0
    for v, f in parts:
        vertices.append(v)
        faces.append(np.asarray(f) + offset)
        offset += len(v)
    return TriangleMesh(np.concatenate(vertices).astype(np.float32), np.concatenate(faces).astype(np.int32))
