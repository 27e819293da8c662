"""Placing the object without coordinates, on a synthetic room whose truth is known: a floor and
a table top, the whole world turned by a random rotation, cameras pitched down at the table."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from arlight.capture.frame import Capture, FrameSource
from arlight.core.cameras import PinholeCamera
from arlight.core.pointcloud_io import PointCloud
from arlight.core.pose import look_at
from arlight.nei.augment.placement import (
    PlacementError,
    choose_placement,
    estimate_up,
    largest_support,
    surface_at_pixel,
)

CAMERA = PinholeCamera(160, 120, 120.0, 120.0, 79.5, 59.5)
TABLE_HEIGHT = 0.75


def grid(xs, zs, y):
    x, z = np.meshgrid(xs, zs)
    return np.stack([x.ravel(), np.full(x.size, y), z.ravel()], axis=1)


def room(rotation: Rotation, seed: int = 0):
    """The cloud (floor 4 x 4 m, table top 1 x 0.6 m at TABLE_HEIGHT, a wall) and camera poses
    pitched 35 to 50 degrees down at the table, all turned by ``rotation``."""
    rng = np.random.default_rng(seed)
    floor = grid(np.arange(-2, 2, 0.02), np.arange(-2, 2, 0.02), 0.0)
    table = grid(np.arange(-0.5, 0.5, 0.01), np.arange(-0.3, 0.3, 0.01), TABLE_HEIGHT)
    wall = grid(np.arange(-2, 2, 0.02), np.zeros(1), 0.0)[:, [0, 2, 1]].copy()
    wall = np.concatenate([wall + [0, y, -2.0] for y in np.arange(0, 2.5, 0.02)])
    positions = np.concatenate([floor, table, wall])
    normals = np.concatenate([np.tile([0, 1.0, 0], (len(floor) + len(table), 1)), np.tile([0, 0, 1.0], (len(wall), 1))])
    normals = normals + rng.normal(0, 0.02, normals.shape)  # estimated normals are noisy
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    eyes = [[0.1 * k - 0.2, 1.25, 0.45 + 0.05 * k] for k in range(5)]
    poses = np.stack([look_at(np.array(e), np.array([0.0, TABLE_HEIGHT, 0.0])) for e in eyes])
    turn = np.eye(4)
    turn[:3, :3] = rotation.as_matrix()
    cloud = PointCloud(rotation.apply(positions).astype(np.float32), rotation.apply(normals).astype(np.float32),
                       np.full((len(positions), 3), 0.5, np.float32), np.ones(len(positions), np.float32))
    return cloud, turn @ poses


def capture_of(poses) -> Capture:
    return Capture("test", ".", [FrameSource(i, i / 30, None, CAMERA, pose) for i, pose in enumerate(poses)])


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_up_is_found_from_the_horizontal_surfaces_though_the_cameras_look_down(seed):
    rotation = Rotation.random(random_state=seed)
    cloud, poses = room(rotation, seed)
    truth = rotation.apply([0.0, 1.0, 0.0])
    guess = -poses[:, :3, 1].mean(axis=0)
    assert np.degrees(np.arccos(guess @ truth / np.linalg.norm(guess))) > 25  # the cameras' own up is far off
    up = estimate_up(cloud, poses)
    assert np.degrees(np.arccos(np.clip(up @ truth, -1, 1))) < 1.0


def test_a_pixel_places_the_object_on_the_surface_it_sees_along_its_normal():
    rotation = Rotation.random(random_state=7)
    cloud, poses = room(rotation)
    target = rotation.apply([0.2, TABLE_HEIGHT, -0.1])
    local = np.linalg.inv(poses[0]) @ np.append(target, 1.0)
    pixels, _ = CAMERA.project(local[None, :3])
    u, v = pixels[0]
    point, normal = surface_at_pixel(cloud, CAMERA, poses[0], (u, v))
    assert np.linalg.norm(point - target) < 0.015
    assert np.degrees(np.arccos(normal @ rotation.apply([0.0, 1.0, 0.0]))) < 2.0
    placement = choose_placement(cloud, capture_of(poses), place=f"0:{u:.2f},{v:.2f}")
    assert np.linalg.norm(placement.position - target) < 0.015 and placement.how.startswith("0:")


def test_auto_stands_on_the_largest_support_the_frame_sees_not_the_floor_hidden_under_it():
    rotation = Rotation.random(random_state=11)
    cloud, poses = room(rotation)
    up = rotation.apply([0.0, 1.0, 0.0])
    point = largest_support(cloud, CAMERA, poses[0], up)
    height = point @ up
    assert abs(height - TABLE_HEIGHT) < 0.02  # on the table, whose top fills most of the view
    placement = choose_placement(cloud, capture_of(poses), place="auto")
    assert np.allclose(placement.position, point) and np.degrees(np.arccos(placement.up @ up)) < 1.0
    assert placement.to_json(1.5)["how"] == "auto" and placement.to_json(1.5)["scale"] == 1.5


def test_bad_placements_are_clear_errors():
    cloud, poses = room(Rotation.identity())
    capture = capture_of(poses)
    with pytest.raises(PlacementError, match="exactly one"):
        choose_placement(cloud, capture, at=(0, 0, 0), place="auto")
    with pytest.raises(PlacementError, match="exactly one"):
        choose_placement(cloud, capture)
    with pytest.raises(PlacementError, match="outside"):
        choose_placement(cloud, capture, place="0:500,20")
    with pytest.raises(PlacementError, match="no frame 9"):
        choose_placement(cloud, capture, place="9:10,10")
    with pytest.raises(PlacementError, match="FRAME:U,V"):
        choose_placement(cloud, capture, place="centre")
    given = choose_placement(cloud, capture, at=(1, 2, 3), up=(0, 0, 2))
    assert np.allclose(given.position, [1, 2, 3]) and np.allclose(given.up, [0, 0, 1])
