"""Projecting Dr.Jit point arrays into a pinhole camera (the device-side twin of
:meth:`arlight.core.cameras.PinholeCamera.project`, used by splatting and sample removal)."""

from __future__ import annotations

import numpy as np

from arlight.core.backend import dr, mi
from arlight.core.cameras import PinholeCamera
from arlight.core.pose import invert


def project_to_pixels(camera: PinholeCamera, world_from_camera: np.ndarray, points):
    """World points (mi.Point3f) -> (linear pixel index mi.UInt32, camera z mi.Float, inside mi.Bool).

    A point is inside when it is in front of the camera and rounds to a pixel of the image.
    Brown-Conrady distortion is applied as in OpenCV.
    """
    column, row, z, front = project_to_columns_rows(camera, world_from_camera, points)
    inside = front & (column >= 0) & (column < camera.width) & (row >= 0) & (row < camera.height)
    index = mi.UInt32(dr.select(inside, row * camera.width + column, 0))
    return index, z, inside


def project_to_columns_rows(camera: PinholeCamera, world_from_camera: np.ndarray, points):
    """World points (mi.Point3f) -> (column mi.Int32, row mi.Int32, camera z mi.Float, in front
    mi.Bool): the pixel each rounds to, inside the image or not."""
    # opaque scalars: literals would be compiled into the kernel, recompiling it for every new pose
    m = [[dr.opaque(mi.Float, v) for v in row] for row in invert(world_from_camera).tolist()]
    x = m[0][0] * points.x + m[0][1] * points.y + m[0][2] * points.z + m[0][3]
    y = m[1][0] * points.x + m[1][1] * points.y + m[1][2] * points.z + m[1][3]
    z = m[2][0] * points.x + m[2][1] * points.y + m[2][2] * points.z + m[2][3]
    front = z > 1e-6
    inv_z = dr.rcp(dr.select(front, z, 1.0))
    xn, yn = x * inv_z, y * inv_z
    if camera.is_distorted:
        k1, k2, p1, p2, k3 = (float(v) for v in camera.distortion)
        r2 = xn * xn + yn * yn
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xn, yn = (xn * radial + 2.0 * p1 * xn * yn + p2 * (r2 + 2.0 * xn * xn),
                  yn * radial + p1 * (r2 + 2.0 * yn * yn) + 2.0 * p2 * xn * yn)
    fx, fy, cx, cy = float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy)
    column = mi.Int32(dr.floor(fx * xn + cx + 0.5))
    row = mi.Int32(dr.floor(fy * yn + cy + 0.5))
    return column, row, z, front
