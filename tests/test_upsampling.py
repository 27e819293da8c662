"""Joint bilateral upsampling of lattice values: smooth fields come back, nothing crosses a depth
edge or a crease, and a stride of 1 changes nothing."""

from __future__ import annotations

import numpy as np

from arlight.nei.augment.upsampling import joint_upsample, lattice_mask


def test_a_smooth_field_on_one_surface_is_interpolated():
    h, w, stride = 30, 40, 2
    y, x = np.mgrid[0:h, 0:w]
    field = (0.01 * x + 0.02 * y).reshape(-1, 1)
    computed = lattice_mask(h, w, stride)
    normals = np.tile([0.0, 0.0, -1.0], (h * w, 1))
    out = joint_upsample(np.where(computed[:, None], field, np.nan), computed, np.full((h, w), 2.0), normals, stride)
    inner = ((y < h - stride) & (x < w - stride)).ravel()  # pixels with all four lattice neighbours
    np.testing.assert_allclose(out[inner], field[inner], atol=1e-5)  # bilinear is exact on a plane


def test_values_never_cross_a_depth_edge_or_a_crease():
    h, w, stride = 20, 21, 2
    y, x = np.mgrid[0:h, 0:w]
    near = x < 11
    depth = np.where(near, 1.0, 3.0)
    field = np.where(near, 5.0, -5.0).reshape(-1, 1)
    computed = lattice_mask(h, w, stride)
    normals = np.tile([0.0, 0.0, -1.0], (h * w, 1))
    out = joint_upsample(field, computed, depth, normals, stride)
    assert set(np.round(np.unique(out), 6)) <= {5.0, -5.0, 0.0}
    crease = np.where(near.ravel()[:, None], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0])  # a wall meeting a floor
    out = joint_upsample(field, computed, np.full((h, w), 2.0), crease, stride)
    assert set(np.round(np.unique(out), 6)) <= {5.0, -5.0, 0.0}


def test_stride_one_is_the_identity_on_the_computed_pixels(rng):
    values = rng.normal(size=(12, 3))
    computed = np.ones(12, bool)
    computed[5] = False
    out = joint_upsample(values, computed, np.ones((3, 4)), np.tile([0, 0, 1.0], (12, 1)), 1)
    np.testing.assert_array_equal(out[computed], values[computed])
    assert np.all(out[5] == 0)
