import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from arlight.core import pose
from arlight.core.cameras import PinholeCamera


def test_invert_and_transform_round_trip(rng):
    rotation = Rotation.random(random_state=1).as_matrix()
    world_from_camera = pose.world_from_camera(rotation, [1.0, 2.0, 3.0])
    points = rng.normal(size=(50, 3))
    back = pose.transform_points(pose.invert(world_from_camera), pose.transform_points(world_from_camera, points))
    np.testing.assert_allclose(back, points, atol=1e-12)
    np.testing.assert_allclose(pose.invert(world_from_camera) @ world_from_camera, np.eye(4), atol=1e-12)


def test_look_at_puts_the_target_at_the_principal_point():
    eye, target = np.array([1.0, 1.5, 2.0]), np.array([0.0, 0.5, 0.0])
    world_from_camera = pose.look_at(eye, target)
    assert pose.is_rigid(world_from_camera)
    camera = PinholeCamera(64, 48, 50, 50, 31.5, 23.5)
    in_camera = pose.transform_points(pose.invert(world_from_camera), target[None])
    pixels, valid = camera.project(in_camera)
    assert valid[0]
    np.testing.assert_allclose(pixels[0], [31.5, 23.5], atol=1e-9)
    # image "down" (camera +y) points away from world up
    assert world_from_camera[1, 1] < 0
    with pytest.raises(ValueError):
        pose.look_at([0, 0, 0], [0, 5, 0])


def test_quaternion_matches_axis_angle():
    angle = 0.7
    q = [0.0, np.sin(angle / 2), 0.0, np.cos(angle / 2)]  # rotation about +y
    expected = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    np.testing.assert_allclose(pose.quaternion_to_matrix(q), expected, atol=1e-12)


def test_opengl_conversion_flips_camera_y_and_z():
    gl = pose.world_from_camera(np.eye(3), [0, 0, 0])
    cv = pose.opencv_from_opengl(gl)
    # an OpenGL camera looks down its -z axis: in OpenCV axes that is +z
    np.testing.assert_allclose(cv[:3, 2], [0, 0, -1])
    np.testing.assert_allclose(cv[:3, 1], [0, -1, 0])


def test_is_rigid_rejects_bad_matrices():
    assert not pose.is_rigid(np.full((4, 4), np.nan))
    assert not pose.is_rigid(np.diag([2.0, 1, 1, 1]))
    assert not pose.is_rigid(np.diag([-1.0, 1, 1, 1]))
    assert pose.is_rigid(np.eye(4))
