import numpy as np

from arlight.core import cubemap
from arlight.core.sampling import sample_uniform_sphere


def test_texel_solid_angles_sum_to_four_pi():
    for resolution in (1, 7, 32):
        np.testing.assert_allclose(cubemap.texel_solid_angles(resolution).sum(), 4 * np.pi, rtol=1e-12)


def test_solid_angles_agree_with_monte_carlo_counts(rng):
    resolution = 3  # about 0.2 sr a texel: 1M samples give about 1 % noise per count
    directions = sample_uniform_sphere(rng.uniform(size=(1_000_000, 2)))
    face, row, column = cubemap.direction_to_texel(directions, resolution)
    counts = np.zeros((6, resolution, resolution))
    np.add.at(counts, (face, row, column), 1)
    estimate = counts / len(directions) * 4 * np.pi
    np.testing.assert_allclose(estimate, cubemap.texel_solid_angles(resolution), rtol=0.04)


def test_direction_texel_round_trip():
    resolution = 16
    directions = cubemap.texel_directions(resolution)
    face, row, column = cubemap.direction_to_texel(directions.reshape(-1, 3), resolution)
    expected = np.indices((6, resolution, resolution)).reshape(3, -1)
    np.testing.assert_array_equal(np.stack([face, row, column]), expected)


def test_face_order_and_major_axes():
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    face, s, t = cubemap.direction_to_face_coordinates(axes)
    np.testing.assert_array_equal(face, np.arange(6))
    np.testing.assert_allclose(s, 0, atol=1e-12)
    np.testing.assert_allclose(t, 0, atol=1e-12)
    # row 0 is the top of each side face: on +z, t = -1 looks up (+y)
    np.testing.assert_allclose(cubemap.face_coordinates_to_direction(np.array([4]), np.array([0.0]),
                                                                     np.array([-1.0]))[0], [0, 1 / np.sqrt(2),
                                                                                            1 / np.sqrt(2)])


def test_lookup_returns_the_texel_value():
    faces = np.arange(6 * 2 * 2, dtype=float).reshape(6, 2, 2, 1)
    directions = cubemap.texel_directions(2).reshape(-1, 3)
    np.testing.assert_array_equal(cubemap.lookup(faces, directions)[:, 0], np.arange(24))
