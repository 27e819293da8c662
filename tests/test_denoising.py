"""Denoising the object's pixels (Open Image Denoise): the noise of a shaded sphere falls, and
nothing off the object changes."""

from __future__ import annotations

import numpy as np

from arlight.nei.augment.denoising import denoise_object


def test_object_noise_falls_and_the_background_is_untouched(rng):
    h, w = 96, 128
    y, x = np.mgrid[0:h, 0:w]
    r = np.hypot(x - 64, y - 48) / 30.0
    on = r < 1
    nz = np.sqrt(np.clip(1 - r**2, 0, 1))
    normals = np.stack([(x - 64) / 30.0, (y - 48) / 30.0, nz], axis=-1) * on[..., None]
    clean = np.where(on[..., None], 0.7 * np.clip(normals @ np.array([0.3, -0.4, 0.866]), 0, None)[..., None]
                     * np.array([1.0, 0.9, 0.8]), 0.0).astype(np.float32)
    noisy = np.where(on[..., None], clean * rng.gamma(4.0, 0.25, clean.shape), 0.0).astype(np.float32)
    background = rng.uniform(0.2, 0.4, (h, w, 3)).astype(np.float32)
    albedo = np.full((h, w, 3), 0.7, np.float32)
    out = denoise_object(noisy, on.astype(np.float32), background, albedo, normals.astype(np.float32))

    def rmse(a):
        return np.sqrt(np.mean((a[on] - clean[on]) ** 2))

    assert rmse(out) < 0.5 * rmse(noisy)
    np.testing.assert_array_equal(out[~on], noisy[~on])
    assert abs(out[on].mean() - clean[on].mean()) < 0.05 * clean[on].mean()  # no bias in the brightness


def test_a_frame_without_the_object_is_returned_as_it_is():
    radiance = np.ones((8, 8, 3), np.float32)
    out = denoise_object(radiance, np.zeros((8, 8)), radiance, radiance, radiance)
    np.testing.assert_array_equal(out, radiance)
