"""End to end: the simulated mobile capture, the fisheye rig, augmentation ground truth."""

import numpy as np
import pytest

from arlight.capture import open_capture
from arlight.core.cameras import PinholeCamera
from arlight.core.pose import look_at
from arlight.world.fisheye_rig import DynamicLight, coverage, fisheye_camera, rig_poses, simulate_fisheye_rig
from arlight.world.groundtruth import augmentation_truth
from arlight.world.mitsuba_scene import plane_frame
from arlight.world.mobile_capture import SimulationTruth, simulate_mobile_capture
from arlight.world.mobile_device import DeviceSettings, MobileDevice
from arlight.world.renderer import RealityRenderer, RenderSettings
from arlight.world.trajectory import default_orbit
from world_fixtures import BASE, box_room

LIGHT = {"name": "light", "kind": "area", "center": (1.5, 2.49, 1.5), "size": (0.6, 0.6), "normal": (0, -1, 0),
         "radiance": 12.0}
BUNNY_LIKE = {"name": "blob", "mesh": "builtin:object", "material": "white", "position": (1.4, 0.0, 1.3),
              "scale": 0.35}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ARLIGHT_CACHE", str(tmp_path / "cache"))


def test_mobile_capture_writes_a_readable_capture_with_consistent_truth(tmp_path, cache):
    scene = box_room(emitters=[LIGHT], virtual=[BUNNY_LIKE])
    poses = default_orbit(scene).poses(3)
    camera = PinholeCamera(32, 24, 28.0, 28.0, 15.5, 11.5)
    settings = DeviceSettings(depth="dense", vignetting=0.0)
    simulate_mobile_capture(scene, BASE, tmp_path / "cap", poses, camera, RenderSettings(spp=4), settings)
    capture = open_capture(tmp_path / "cap")
    truth = SimulationTruth.read(tmp_path / "cap")
    assert len(capture) == 3 and truth.settings == settings
    device = MobileDevice(camera, settings)
    for frame, state, pose in zip(capture.frames(), truth.states, truth.poses):
        np.testing.assert_allclose(frame.world_from_camera, pose)
        recovered = device.to_radiance(frame.colour_ldr, state)
        radiance = truth.radiance(frame.index)
        ok = (frame.colour_ldr > 0.1) & (frame.colour_ldr < 0.9)
        assert np.median(np.abs(recovered - radiance)[ok] / radiance[ok]) < 0.05  # noise and quantisation only
        assert np.all(frame.depth > 0)  # a closed room: every pixel has depth


def test_fisheye_rig_sees_every_wall_and_a_light_switching_on(tmp_path, cache):
    scene = box_room(emitters=[LIGHT], extra_shapes=[{"name": "block", "kind": "box", "material": "white",
                                                       "center": (2.2, 0.3, 0.8), "size": (0.6, 0.6, 0.6)}])
    rng = np.random.default_rng(0)
    points, normals = [], []
    for shape in scene.shapes[:6]:
        frame = plane_frame(shape.normal, shape.up)
        uv = rng.uniform(-0.49, 0.49, (500, 2)) * np.array(shape.size)
        points.append(np.asarray(shape.center) + uv[:, :1] * frame[:, 0] + uv[:, 1:] * frame[:, 1])
        normals.append(np.tile(frame[:, 2], (500, 1)))
    points, normals = np.concatenate(points), np.concatenate(normals)
    inside_block = np.all(np.abs(points - [2.2, 0.3, 0.8]) <= 0.3 + 1e-6, axis=1)
    renderer = RealityRenderer(scene, BASE)
    seen = coverage(renderer, [fisheye_camera(64)] * 4, rig_poses(scene), points, normals)
    assert seen[~inside_block].mean() > 0.995
    simulate_fisheye_rig(scene, BASE, tmp_path / "rig", frames=2, resolution=32, render=RenderSettings(spp=4),
                         dynamic=DynamicLight("light", "switch", frame=1))
    from arlight.core.image_io import read_image

    off, on = read_image(tmp_path / "rig/cam0/000000.exr"), read_image(tmp_path / "rig/cam0/000001.exr")
    assert off.max() == 0.0 and on.mean() > 0.01


def test_augmentation_truth_puts_a_shadow_under_the_object(cache):
    scene = box_room(emitters=[LIGHT], virtual=[{**BUNNY_LIKE, "position": (1.5, 0.0, 1.5), "scale": 0.5}])
    camera = PinholeCamera(48, 36, 40.0, 40.0, 23.5, 17.5)
    pose = look_at([1.5, 1.6, 2.9], [1.5, 0.2, 1.5])
    device = MobileDevice(camera, DeviceSettings())
    state = device.advance(np.full((36, 48, 3), 0.3, np.float32))
    truth = augmentation_truth(scene, BASE, camera, pose, RenderSettings(spp=64), device, state)
    object_pixels = truth.mask > 0.5
    assert 0.02 < object_pixels.mean() < 0.5
    floor = RealityRenderer(scene, BASE).gbuffer(camera, pose).position[..., 1] < 1e-3
    near = floor & ~object_pixels & (np.linalg.norm(
        RealityRenderer(scene, BASE).gbuffer(camera, pose).position[..., [0, 2]] - [1.5, 1.5], axis=-1) < 0.45)
    assert truth.delta[near].mean() < -3 * truth.delta_noise[near].mean() / np.sqrt(near.sum())  # darker: a shadow
    np.testing.assert_allclose(truth.delta, truth.with_object.radiance - truth.without.radiance, atol=1e-5)
    report = truth.report()
    assert report["object_pixels"] == int(object_pixels.sum()) and report["changed_pixels"] > 0
