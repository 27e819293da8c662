import numpy as np
import pytest

from arlight.core.image_io import ImageError, read_image, read_raw, write_image, write_raw


def test_exr_keeps_float_values_exactly(tmp_path, rng):
    image = (rng.uniform(0, 1, (7, 5, 3)) * 1e3).astype(np.float32)
    image[0, 0] = [1e-6, 65504.0 * 4, 0.0]
    np.testing.assert_array_equal(read_image(write_image(tmp_path / "a.exr", image)), image)
    grey = rng.uniform(size=(4, 6)).astype(np.float32)
    np.testing.assert_array_equal(read_image(write_image(tmp_path / "g.exr", grey))[..., 0], grey)


def test_radiance_hdr_keeps_floats_within_rgbe_precision(tmp_path, rng):
    image = np.exp(rng.uniform(-6, 6, (8, 9, 3))).astype(np.float32)
    back = read_image(write_image(tmp_path / "a.hdr", image))
    assert back.dtype == np.float32 and back.max() > 100  # not squashed to 8 bits
    # RGBE shares one exponent: each channel is exact to 1/256 of the brightest channel of its pixel
    assert np.all(np.abs(back - image) <= image.max(axis=2, keepdims=True) / 128)


def test_png_is_quantised_to_8_bits(tmp_path, rng):
    image = rng.uniform(size=(5, 4, 3)).astype(np.float32)
    back = read_image(write_image(tmp_path / "a.png", image))
    np.testing.assert_allclose(back, np.round(image * 255) / 255, atol=1e-7)


def test_16_bit_depth_png_round_trips_raw(tmp_path, rng):
    depth = rng.integers(0, 65535, (6, 7), dtype=np.uint16)
    back = read_raw(write_raw(tmp_path / "d.png", depth))
    assert back.dtype == np.uint16
    np.testing.assert_array_equal(back, depth)
    np.testing.assert_allclose(read_image(tmp_path / "d.png")[..., 0], depth / 65535.0, rtol=1e-6)


def test_bad_images_name_the_file(tmp_path):
    with pytest.raises(ImageError, match="nothing.png"):
        read_image(tmp_path / "nothing.png")
    good = write_image(tmp_path / "good.jpg", np.full((64, 64, 3), 0.5, np.float32))
    truncated = tmp_path / "truncated.jpg"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(ImageError, match="truncated.jpg"):
        read_image(truncated)
    with pytest.raises(ImageError, match="unknown image type"):
        write_image(tmp_path / "a.bmpx", np.zeros((2, 2, 3)))
