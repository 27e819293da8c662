import cv2
import numpy as np

from arlight.core.cameras import (
    EquidistantFisheyeCamera,
    PinholeCamera,
    ScaramuzzaCamera,
    backproject_depth,
    pixel_grid,
)

DISTORTION = (-0.28, 0.09, 0.0012, -0.0008, -0.012)


def random_points(rng, count=500, max_angle=0.6):
    directions = rng.normal(size=(count, 3))
    directions[:, 2] = np.abs(directions[:, 2]) + 1.0 / np.tan(max_angle)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return directions * rng.uniform(0.3, 5.0, (count, 1))


def test_pinhole_projection_matches_opencv(rng):
    camera = PinholeCamera(640, 480, 520.0, 515.0, 318.2, 241.7, DISTORTION)
    points = random_points(rng)
    ours, valid = camera.project(points)
    expected, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), camera.matrix, np.array(DISTORTION))
    assert valid.all()
    np.testing.assert_allclose(ours, expected[:, 0], atol=1e-6)


def test_pinhole_unprojection_matches_opencv_and_round_trips(rng):
    camera = PinholeCamera(640, 480, 520.0, 515.0, 318.2, 241.7, DISTORTION)
    pixels = rng.uniform([40, 40], [600, 440], (300, 2))
    rays = camera.unproject(pixels)
    normalised = cv2.undistortPoints(pixels[:, None], camera.matrix, np.array(DISTORTION),
                                     criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12))[:, 0]
    np.testing.assert_allclose(rays[:, :2] / rays[:, 2:], normalised, atol=1e-5)
    back, _ = camera.project(rays * 2.0)
    np.testing.assert_allclose(back, pixels, atol=1e-4)


def test_equidistant_fisheye_matches_opencv_fisheye(rng):
    camera = EquidistantFisheyeCamera(800, 800, 800 / np.pi, 399.5, 399.5)
    points = random_points(rng, max_angle=1.4)
    ours, valid = camera.project(points)
    expected, _ = cv2.fisheye.projectPoints(points[:, None], np.zeros(3), np.zeros(3),
                                            np.array([[camera.focal, 0, camera.cx], [0, camera.focal, camera.cy],
                                                      [0, 0, 1.0]]), np.zeros(4))
    assert valid.all()
    np.testing.assert_allclose(ours, expected[:, 0], atol=1e-6)
    rays = camera.unproject(ours)
    np.testing.assert_allclose(rays, points / np.linalg.norm(points, axis=1, keepdims=True), atol=1e-9)


def test_fisheye_sees_a_full_hemisphere():
    camera = EquidistantFisheyeCamera(512, 512, 256 / (np.pi / 2), 255.5, 255.5)
    sideways = np.array([[1.0, 0.0, 1e-9], [0.0, -1.0, 1e-9], [0.0, 0.0, -1.0]])
    pixels, valid = camera.project(sideways)
    assert valid[:2].all() and not valid[2]
    np.testing.assert_allclose(np.hypot(*(pixels[:2] - 255.5).T), 256.0, atol=1e-6)


def test_scaramuzza_with_constant_polynomial_is_a_pinhole(rng):
    focal = 300.0
    omni = ScaramuzzaCamera(640, 480, poly=(-focal,), cx=320.0, cy=240.0)
    pinhole = PinholeCamera(640, 480, focal, focal, 320.0, 240.0)
    points = random_points(rng)
    np.testing.assert_allclose(omni.project(points)[0], pinhole.project(points)[0], atol=1e-6)
    pixels = rng.uniform(0, 480, (100, 2))
    np.testing.assert_allclose(omni.unproject(pixels), pinhole.unproject(pixels), atol=1e-12)


def test_scaramuzza_fisheye_polynomial_round_trips(rng):
    # an OCamCalib-like 185-degree lens: a0 < 0, a2 > 0
    camera = ScaramuzzaCamera(1024, 1024, poly=(-280.0, 0.0, 6.5e-4, -1.0e-7, 2.0e-10), cx=511.0, cy=513.0,
                              c=1.0002, d=0.0004, e=-0.0003, max_theta=np.radians(92))
    pixels = rng.uniform(200, 800, (400, 2))
    rays = camera.unproject(pixels)
    back, valid = camera.project(rays * rng.uniform(0.5, 4.0, (400, 1)))
    assert valid.all()
    np.testing.assert_allclose(back, pixels, atol=1e-6)


def test_backprojected_depth_reprojects_to_its_pixels(rng):
    camera = PinholeCamera(16, 12, 20.0, 20.0, 7.5, 5.5)
    depth = rng.uniform(0.5, 3.0, (12, 16)).astype(np.float32)
    depth[0, 0] = 0.0
    points = backproject_depth(camera, depth).reshape(-1, 3)
    assert np.isnan(points[0]).all()
    np.testing.assert_allclose(points[1:, 2], depth.ravel()[1:], rtol=1e-6)
    pixels, _ = camera.project(points[1:])
    np.testing.assert_allclose(pixels, pixel_grid(16, 12)[1:], atol=1e-4)
