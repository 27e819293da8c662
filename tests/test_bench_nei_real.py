"""The nei-real bench's own measures against hand-computed values."""

from __future__ import annotations

import numpy as np

from arlight.core.mesh import TriangleMesh
from arlight.eval.bench_nei_real import lowest_point_above_support, relative_changes
from arlight.nei.object.virtual_object import VirtualObject


def test_relative_changes_skip_frames_without_the_object():
    assert relative_changes([1.0, 1.1, None, 2.0, 1.0, 0.0, 5.0]) == [
        abs(1.1 - 1.0) / 1.0, 0.5, 1.0]  # 1.1 -> None and None -> 2.0 skipped, 0 -> 5 left out


def test_lowest_point_is_measured_from_the_reconstructed_support():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float64) * 0.1
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    mesh = TriangleMesh(vertices, faces)
    obj = VirtualObject(mesh, (0.0, 0.50, 0.0), 1.0, 0.0, volume_resolution=(8, 8, 8))
    x, z = np.meshgrid(np.linspace(-0.3, 0.3, 61), np.linspace(-0.3, 0.3, 61))
    support = np.stack([x.ravel(), np.full(x.size, 0.48), z.ravel()], axis=1)  # 2 cm below the object
    assert abs(lowest_point_above_support(obj, support, np.array([0.0, 1.0, 0.0])) - 0.02) < 1e-6
