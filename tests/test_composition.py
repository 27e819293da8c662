import numpy as np
import pytest

from arlight.core.composition import differential_compose


def test_difference_form_and_mask(rng):
    camera = rng.uniform(0.2, 1, (4, 5, 3)).astype(np.float32)
    without = rng.uniform(0.2, 1, (4, 5, 3)).astype(np.float32)
    with_object = without.copy()
    with_object[1, 1] *= 0.5  # a shadow
    mask = np.zeros((4, 5))
    mask[3, 4] = 1.0
    out = differential_compose(camera, with_object, without, mask)
    expected = camera.copy()
    expected[1, 1] = camera[1, 1] - 0.5 * without[1, 1]
    expected[3, 4] = with_object[3, 4]
    np.testing.assert_allclose(out, np.maximum(expected, 0), atol=1e-6)


def test_unchanged_simulation_returns_the_camera_image(rng):
    camera = rng.uniform(size=(3, 3, 3)).astype(np.float32)
    same = rng.uniform(size=(3, 3, 3)).astype(np.float32)
    np.testing.assert_allclose(differential_compose(camera, same, same, np.zeros((3, 3))), camera, atol=1e-6)
    np.testing.assert_allclose(differential_compose(camera, same, same, np.zeros((3, 3)), mode="ratio"), camera,
                               atol=1e-6)


def test_ratio_form_and_fractional_mask():
    camera = np.full((1, 2, 3), 0.5, np.float32)
    without = np.full((1, 2, 3), 0.4, np.float32)
    with_object = np.full((1, 2, 3), 0.2, np.float32)
    out = differential_compose(camera, with_object, without, np.array([[0.0, 0.5]]), mode="ratio")
    np.testing.assert_allclose(out[0, 0], 0.25)
    np.testing.assert_allclose(out[0, 1], 0.5 * 0.2 + 0.5 * 0.25)


def test_shape_errors_name_the_problem():
    with pytest.raises(ValueError, match="mask"):
        differential_compose(np.zeros((2, 2, 3)), np.zeros((2, 2, 3)), np.zeros((2, 2, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="mode"):
        differential_compose(np.zeros((2, 2, 3)), np.zeros((2, 2, 3)), np.zeros((2, 2, 3)), np.zeros((2, 2)),
                             mode="nope")
