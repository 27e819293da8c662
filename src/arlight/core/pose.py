"""Rigid poses as 4x4 float64 matrices (``world_from_camera``, OpenCV camera axes).

World: right-handed, metres, +y up. Camera: x right, y down, z forward (OpenCV).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

#: Camera-axis flip between OpenGL (x right, y up, z backward) and OpenCV (x right, y down, z forward).
OPENGL_FROM_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])


def world_from_camera(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Pose from a 3x3 rotation (camera axes as columns, in world) and the camera centre (3,) in metres."""
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(rotation, np.float64)
    pose[:3, 3] = np.asarray(translation, np.float64)
    return pose


def invert(pose: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform (``camera_from_world`` from ``world_from_camera``)."""
    pose = np.asarray(pose, np.float64)
    inverse = np.eye(4)
    inverse[:3, :3] = pose[:3, :3].T
    inverse[:3, 3] = -pose[:3, :3].T @ pose[:3, 3]
    return inverse


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to points ``(N, 3)`` -> ``(N, 3)`` (same dtype as ``points``)."""
    pose = np.asarray(pose, np.float64)
    out = np.asarray(points, np.float64) @ pose[:3, :3].T + pose[:3, 3]
    return out.astype(np.asarray(points).dtype, copy=False)


def transform_directions(pose: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Rotate directions ``(N, 3)`` by the pose's rotation (no translation)."""
    pose = np.asarray(pose, np.float64)
    out = np.asarray(directions, np.float64) @ pose[:3, :3].T
    return out.astype(np.asarray(directions).dtype, copy=False)


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 1.0, 0.0)) -> np.ndarray:
    """``world_from_camera`` of a camera at ``eye`` (3,) looking at ``target`` (3,), OpenCV axes.

    The camera's y axis (image down) points away from ``up`` as far as the view allows.
    Raises ValueError when the view direction is parallel to ``up``.
    """
    eye, target, up = (np.asarray(v, np.float64) for v in (eye, target, up))
    forward = target - eye
    norm = np.linalg.norm(forward)
    if norm == 0:
        raise ValueError("look_at: eye and target coincide")
    forward /= norm
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("look_at: view direction is parallel to the up vector")
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return world_from_camera(np.stack([right, down, forward], axis=1), eye)


def opencv_from_opengl(world_from_camera_gl: np.ndarray) -> np.ndarray:
    """Convert a camera-to-world pose with OpenGL camera axes to OpenCV camera axes."""
    return np.asarray(world_from_camera_gl, np.float64) @ OPENGL_FROM_OPENCV


def quaternion_to_matrix(q_xyzw: np.ndarray) -> np.ndarray:
    """Quaternion ``(x, y, z, w)`` (normalised by SciPy) -> 3x3 rotation matrix."""
    return Rotation.from_quat(np.asarray(q_xyzw, np.float64)).as_matrix()


def is_rigid(pose: np.ndarray, tolerance: float = 1e-3) -> bool:
    """True when ``pose`` is a finite 4x4 with an orthonormal, right-handed rotation and last row (0,0,0,1)."""
    pose = np.asarray(pose, np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        return False
    rotation = pose[:3, :3]
    return (
        np.allclose(rotation.T @ rotation, np.eye(3), atol=tolerance)
        and abs(np.linalg.det(rotation) - 1.0) < tolerance
        and np.allclose(pose[3], [0, 0, 0, 1], atol=tolerance)
    )
