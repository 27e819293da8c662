import colorsys

import numpy as np

from arlight.core import colour


def srgb_reference(linear):
    """IEC 61966-2-1, written out from the standard."""
    linear = np.asarray(linear, np.float64)
    return np.where(linear <= 0.0031308, 12.92 * linear, 1.055 * linear ** (1 / 2.4) - 0.055)


def test_srgb_matches_the_standard_and_round_trips(rng):
    linear = rng.uniform(0, 1, (1000, 3))
    encoded = colour.linear_to_srgb(linear)
    np.testing.assert_allclose(encoded, srgb_reference(linear), atol=1e-6)
    np.testing.assert_allclose(colour.srgb_to_linear(encoded), linear, atol=1e-5)
    np.testing.assert_allclose(colour.linear_to_srgb(np.array([0.5])), [0.735357], atol=1e-5)


def test_gamma_is_a_pure_power_law(rng):
    values = rng.uniform(0, 1, 100)
    np.testing.assert_allclose(colour.gamma_to_linear(values), values**2.2, rtol=1e-5)
    np.testing.assert_allclose(colour.linear_to_gamma(values**2.2), values, rtol=1e-4)
    assert colour.gamma_to_linear(np.array([-0.5]))[0] == 0.0


def test_hsv_agrees_with_colorsys(rng):
    rgb = rng.uniform(0, 1, (200, 3))
    expected = np.array([colorsys.rgb_to_hsv(*c) for c in rgb])
    np.testing.assert_allclose(colour.rgb_to_hsv(rgb), expected, atol=1e-5)
    np.testing.assert_allclose(colour.hsv_to_rgb(expected), rgb, atol=1e-5)


def test_luminance_uses_rec709_weights():
    np.testing.assert_allclose(colour.luminance(np.eye(3)), [0.2126, 0.7152, 0.0722], atol=1e-4)
    np.testing.assert_allclose(colour.luminance(np.ones((2, 2, 3))), np.ones((2, 2)), atol=1e-6)


def test_channel_extremes_are_numpys_min_and_max(rng):
    from arlight.core.colour import channel_extremes

    image = rng.random((7, 9, 3)).astype(np.float32)
    low, high = channel_extremes(image)
    np.testing.assert_array_equal(low, image.min(axis=-1))
    np.testing.assert_array_equal(high, image.max(axis=-1))
