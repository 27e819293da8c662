"""Cube maps: faces ``(6, R, R, C)`` in the order +x, -x, +y, -y, +z, -z (OpenGL's).

A texel (face, row, column) covers face coordinates (s, t) in [-1, 1]^2, column -> s and row -> t
with row 0 at the top. Directions per face (as in the OpenGL specification, table 8.19):

    face  major   direction for (s, t)
    +x    +x      ( 1, -t, -s)
    -x    -x      (-1, -t,  s)
    +y    +y      ( s,  1,  t)
    -y    -y      ( s, -1, -t)
    +z    +z      ( s, -t,  1)
    -z    -z      (-s, -t, -1)
"""

from __future__ import annotations

import numpy as np


def face_coordinates_to_direction(face: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Unit directions ``(N, 3)`` for faces ``(N,)`` int and face coordinates s, t ``(N,)`` in [-1, 1]."""
    face = np.asarray(face)
    s, t = np.asarray(s, np.float64), np.asarray(t, np.float64)
    one = np.ones_like(s)
    candidates = np.stack(
        [
            np.stack([one, -t, -s], -1),
            np.stack([-one, -t, s], -1),
            np.stack([s, one, t], -1),
            np.stack([s, -one, -t], -1),
            np.stack([s, -t, one], -1),
            np.stack([-s, -t, -one], -1),
        ]
    )
    direction = np.take_along_axis(candidates, face[None, :, None].repeat(3, -1), 0)[0]
    return direction / np.linalg.norm(direction, axis=-1, keepdims=True)


def direction_to_face_coordinates(directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Directions ``(N, 3)`` (any length > 0) -> (face (N,) int, s (N,), t (N,)) with s, t in [-1, 1]."""
    d = np.asarray(directions, np.float64)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    axis = np.argmax(np.abs(d), axis=1)
    negative = d[np.arange(len(d)), axis] < 0
    face = 2 * axis + negative
    major = np.abs(d[np.arange(len(d)), axis])
    # (s, t) numerators per face, inverted from the table in the module docstring
    s_num = np.choose(face, [-z, z, x, x, x, -x])
    t_num = np.choose(face, [-y, -y, z, -z, -y, -y])
    return face, s_num / major, t_num / major


def direction_to_texel(directions: np.ndarray, resolution: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Directions ``(N, 3)`` -> (face, row, column), each ``(N,)`` int, for an R x R cube map."""
    face, s, t = direction_to_face_coordinates(directions)
    column = np.clip(((s + 1.0) * 0.5 * resolution).astype(np.int64), 0, resolution - 1)
    row = np.clip(((t + 1.0) * 0.5 * resolution).astype(np.int64), 0, resolution - 1)
    return face, row, column


def texel_directions(resolution: int) -> np.ndarray:
    """Unit direction through every texel centre: ``(6, R, R, 3)`` float64."""
    centres = (np.arange(resolution) + 0.5) / resolution * 2.0 - 1.0
    t, s = np.meshgrid(centres, centres, indexing="ij")
    faces = np.repeat(np.arange(6), resolution * resolution)
    s_all, t_all = np.tile(s.ravel(), 6), np.tile(t.ravel(), 6)
    return face_coordinates_to_direction(faces, s_all, t_all).reshape(6, resolution, resolution, 3)


def texel_solid_angles(resolution: int) -> np.ndarray:
    """Exact solid angle of every texel, steradians: ``(6, R, R)`` float64, summing to 4 pi.

    Uses the closed form of the solid angle of the face rectangle [0, s] x [0, t] at unit
    distance, atan2(s t, sqrt(s^2 + t^2 + 1)), and inclusion-exclusion over the texel's corners.
    """
    edges = np.linspace(-1.0, 1.0, resolution + 1)

    def corner_area(s: np.ndarray, t: np.ndarray) -> np.ndarray:
        return np.arctan2(s * t, np.sqrt(s * s + t * t + 1.0))

    t0, s0 = np.meshgrid(edges[:-1], edges[:-1], indexing="ij")
    t1, s1 = np.meshgrid(edges[1:], edges[1:], indexing="ij")
    face = corner_area(s1, t1) - corner_area(s0, t1) - corner_area(s1, t0) + corner_area(s0, t0)
    return np.broadcast_to(face, (6, resolution, resolution)).copy()


def lookup(faces: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Nearest-texel lookup of a cube map ``(6, R, R, C)`` at directions ``(N, 3)`` -> ``(N, C)``."""
    face, row, column = direction_to_texel(directions, faces.shape[1])
    return faces[face, row, column]
