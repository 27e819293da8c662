"""Readers of the captures people have: Stray Scanner, Record3D and ScanNet exports written here
to each format's documented specification (no licensed real sample exists to share), the
7-Scenes frames in a subfolder (the real shared frames), nerfstudio depth at another size; and
the depth resampling they share against a brute force."""

from __future__ import annotations

import json

import numpy as np
import OpenEXR
import pytest
from scipy.spatial.transform import Rotation

from arlight.capture import open_capture
from arlight.capture.depth import read_depth, resample_depth
from arlight.core.cameras import PinholeCamera
from arlight.core.image_io import write_image, write_raw
from arlight.core.video import write_mp4
from conftest import require_shared

COLOURS = np.array([[0.8, 0.2, 0.2], [0.2, 0.7, 0.3], [0.3, 0.3, 0.8]])


def brute_force_resample(depth, depth_camera, colour_camera):
    """Per colour pixel, in plain loops: among the depth pixels whose centres are within one pixel
    along each axis of its ray, the nearest that holds a value."""
    out = np.zeros((colour_camera.height, colour_camera.width), np.float32)
    for row in range(colour_camera.height):
        for column in range(colour_camera.width):
            u = (column - colour_camera.cx) / colour_camera.fx * depth_camera.fx + depth_camera.cx
            v = (row - colour_camera.cy) / colour_camera.fy * depth_camera.fy + depth_camera.cy
            best, best_distance = 0.0, np.inf
            for y in range(depth.shape[0]):
                for x in range(depth.shape[1]):
                    if abs(x - u) < 1 and abs(y - v) < 1 and depth[y, x] > 0:
                        distance = (x - u) ** 2 + (y - v) ** 2
                        if distance < best_distance:
                            best, best_distance = depth[y, x], distance
            out[row, column] = best
    return out


def test_resampled_depth_is_the_nearest_valid_value_and_never_interpolated(rng):
    depth = np.where(np.arange(12)[None, :] < 6, 1.0, 3.0).repeat(9, axis=0).astype(np.float32)  # an edge
    depth[rng.uniform(size=depth.shape) < 0.2] = 0.0  # holes
    depth_camera = PinholeCamera(12, 9, 10.0, 10.0, 5.7, 4.1)
    colour_camera = PinholeCamera(40, 30, 31.0, 32.0, 19.2, 14.8)  # another size and centre
    resampled = resample_depth(depth, depth_camera, colour_camera)
    np.testing.assert_array_equal(resampled, brute_force_resample(depth, depth_camera, colour_camera))
    assert set(np.unique(resampled)) <= {0.0, 1.0, 3.0}  # no value between the two surfaces
    assert (resampled > 0).mean() > 0.9  # holes filled from their neighbours


def test_depth_files_of_every_kind_read_as_metres(tmp_path):
    values = np.array([[0, 1500], [65535, 250]], np.uint16)
    write_raw(tmp_path / "d.png", values)
    np.testing.assert_allclose(read_depth(tmp_path / "d.png", 1e-3, (0, 65535)), [[0, 1.5], [0, 0.25]])
    np.save(tmp_path / "d.npy", np.array([[0.0, 1.5], [np.nan, -1.0]], np.float32))
    np.testing.assert_allclose(read_depth(tmp_path / "d.npy"), [[0, 1.5], [0, 0]])
    half = np.array([[0.0, 2.25], [1.0, np.inf]], np.float16)
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"Z": half}) as exr:
        exr.write(str(tmp_path / "d.exr"))
    np.testing.assert_allclose(read_depth(tmp_path / "d.exr"), [[0, 2.25], [1.0, 0]])


def quaternion_rows(count, seed):
    rng = np.random.default_rng(seed)
    rotations = Rotation.random(count, random_state=seed)
    return rotations, rng.uniform(-1, 1, (count, 3))


def test_stray_scanner_export(tmp_path):
    root = tmp_path / "stray"
    (root / "depth").mkdir(parents=True)
    (root / "confidence").mkdir()
    frames = [np.broadcast_to(c, (48, 64, 3)) for c in COLOURS]
    write_mp4(root / "rgb.mp4", frames, fps=30)
    np.savetxt(root / "camera_matrix.csv", [[60.0, 0, 31.5], [0, 61.0, 23.5], [0, 0, 1]], delimiter=",")
    rotations, positions = quaternion_rows(3, 7)
    lines = ["timestamp, frame, x, y, z, qx, qy, qz, qw"]
    for k in range(3):
        q = rotations[k].as_quat()
        lines.append(", ".join(str(v) for v in [0.1 * k, k, *positions[k], *q]))
        depth = np.full((12, 16), 1500, np.uint16)
        depth[0, 0] = 0
        confidence = np.full((12, 16), 2, np.uint8)
        confidence[:, 8:] = 1  # medium: dropped
        write_raw(root / "depth" / f"{k:06d}.png", depth)
        write_raw(root / "confidence" / f"{k:06d}.png", confidence)
    (root / "odometry.csv").write_text("\n".join(lines) + "\n")
    capture = open_capture(root)
    assert capture.format == "stray" and len(capture) == 3
    assert (capture.camera.width, capture.camera.height, capture.camera.fx) == (64, 48, 60.0)
    for k, frame in enumerate(capture.frames()):
        np.testing.assert_allclose(frame.colour_ldr.reshape(-1, 3).mean(axis=0), COLOURS[k], atol=0.03)
        np.testing.assert_allclose(frame.world_from_camera[:3, :3], rotations[k].as_matrix(), atol=1e-6)
        np.testing.assert_allclose(frame.world_from_camera[:3, 3], positions[k], atol=1e-6)
        assert frame.depth.shape == (48, 64) and frame.timestamp == pytest.approx(0.1 * k)
        assert np.allclose(frame.depth[4:, :28], 1.5) and np.all(frame.depth[:, 36:] == 0)  # low confidence gone
        assert np.all(frame.depth[:2, :2] == 0)  # the depth hole in the corner stays a hole


def test_record3d_export(tmp_path):
    root = tmp_path / "r3d"
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    rotations, positions = quaternion_rows(2, 3)
    k = np.array([[50.0, 0, 23.5], [0, 51.0, 31.5], [0, 0, 1]])
    meta = {"K": k.T.ravel().tolist(), "w": 48, "h": 64, "fps": 60,
            "poses": [[*rotations[i].as_quat(), *positions[i]] for i in range(2)]}
    (root / "metadata.json").write_text(json.dumps(meta))
    for i in range(2):
        write_image(root / "rgb" / f"{i}.jpg", np.broadcast_to(COLOURS[i], (64, 48, 3)))
        with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                          {"Z": np.full((16, 12), 0.8 + i, np.float16)}) as exr:
            exr.write(str(root / "depth" / f"{i}.exr"))
    capture = open_capture(root)
    assert capture.format == "record3d" and len(capture) == 2
    camera = capture.camera
    assert (camera.fx, camera.fy, camera.cx, camera.cy) == (50.0, 51.0, 23.5, 31.5)
    for i, frame in enumerate(capture.frames()):
        gl = rotations[i].as_matrix()
        # OpenGL camera axes (y up, z back) to OpenCV's (y down, z forward): flip the camera's y and z
        np.testing.assert_allclose(frame.world_from_camera[:3, :3], gl @ np.diag([1.0, -1.0, -1.0]), atol=1e-6)
        np.testing.assert_allclose(frame.world_from_camera[:3, 3], positions[i], atol=1e-6)
        assert frame.depth.shape == (64, 48) and np.allclose(frame.depth, 0.8 + i, atol=1e-3)
        assert frame.timestamp == pytest.approx(i / 60)


def test_scannet_export_resamples_depth_through_both_intrinsics(tmp_path):
    root = tmp_path / "scannet"
    for name in ("color", "depth", "pose", "intrinsic"):
        (root / name).mkdir(parents=True)
    colour_k, depth_k = np.eye(4), np.eye(4)
    colour_k[:3, :3] = [[58.0, 0, 31.0], [0, 58.0, 24.0], [0, 0, 1]]
    depth_k[:3, :3] = [[28.0, 0, 16.5], [0, 28.0, 11.0], [0, 0, 1]]
    np.savetxt(root / "intrinsic" / "intrinsic_color.txt", colour_k)
    np.savetxt(root / "intrinsic" / "intrinsic_depth.txt", depth_k)
    depth = np.where(np.arange(32)[None, :] < 16, 1000, 2500).repeat(24, axis=0).astype(np.uint16)
    for i in range(3):
        write_image(root / "color" / f"{i}.jpg", np.broadcast_to(COLOURS[i], (48, 64, 3)))
        write_raw(root / "depth" / f"{i}.png", depth)
        pose = np.eye(4)
        pose[:3, 3] = [i, 0, 0]
        if i == 1:
            pose[:] = -np.inf  # tracking lost: skipped and counted
        np.savetxt(root / "pose" / f"{i}.txt", pose)
    capture = open_capture(root)
    assert capture.format == "scannet" and len(capture) == 3
    frames = list(capture.frames())
    assert [f.index for f in frames] == [0, 2] and len(capture.skipped) == 1 and "non-finite" in capture.skipped[0][1]
    u = (np.arange(64) - 31.0) / 58.0 * 28.0 + 16.5  # each colour column's depth column
    expected = np.where(np.round(u) < 16, 1.0, 2.5)  # nearest depth pixel (all hold a value)
    np.testing.assert_allclose(frames[0].depth[24], expected)
    np.testing.assert_allclose(frames[1].world_from_camera[:3, 3], [2, 0, 0])


def test_7scenes_frames_in_a_subfolder_with_the_intrinsics_beside_it(tmp_path):
    shared = require_shared("7scenes-redkitchen-every10")
    root = tmp_path / "kitchen"
    (root / "rgbd-frames").mkdir(parents=True)
    for name in ("frame-000000", "frame-000010"):
        for suffix in (".color.jpg", ".depth.png", ".pose.txt"):
            (root / "rgbd-frames" / f"{name}{suffix}").symlink_to(shared / f"{name}{suffix}")
    np.savetxt(root / "camera-intrinsics.txt", [[580.0, 0, 321.0], [0, 582.0, 239.0], [0, 0, 1]])
    capture = open_capture(root)
    assert capture.format == "7scenes" and len(capture) == 2 and any("rgbd-frames" in n for n in capture.notes)
    assert (capture.camera.fx, capture.camera.fy, capture.camera.cx) == (580.0, 582.0, 321.0)
    frame = next(iter(capture.frames()))
    assert frame.colour_ldr.shape == (480, 640, 3) and frame.depth_coverage() > 0.5
    np.testing.assert_allclose(frame.world_from_camera, np.loadtxt(shared / "frame-000000.pose.txt"))


def test_nerfstudio_depth_at_another_resolution_is_resampled(tmp_path):
    (tmp_path / "images").mkdir()
    frames = []
    for i in range(2):
        write_image(tmp_path / "images" / f"{i}.png", np.broadcast_to(COLOURS[i], (24, 32, 3)))
        np.save(tmp_path / "images" / f"{i}.depth.npy", np.full((12, 16), 1.25 + i, np.float32))
        frames.append({"file_path": f"images/{i}.png", "depth_file_path": f"images/{i}.depth.npy",
                       "transform_matrix": np.eye(4).tolist()})
    (tmp_path / "transforms.json").write_text(json.dumps({"fl_x": 30.0, "fl_y": 30.0, "cx": 15.5, "cy": 11.5,
                                                          "w": 32, "h": 24, "frames": frames}))
    for i, frame in enumerate(open_capture(tmp_path).frames()):
        assert frame.depth.shape == (24, 32) and np.allclose(frame.depth, 1.25 + i)


def test_broken_exports_are_clear_errors_naming_the_file(tmp_path):
    """Each reader's index faults end in a CaptureError naming the file; a frame whose confidence
    map does not match its depth map is skipped and counted."""
    from arlight.capture.frame import CaptureError

    stray = tmp_path / "stray"
    (stray / "depth").mkdir(parents=True)
    write_mp4(stray / "rgb.mp4", [np.full((48, 64, 3), 0.5)] * 2)
    (stray / "odometry.csv").write_text("t, f\n0, 0\n")
    with pytest.raises(CaptureError, match="camera_matrix.csv"):
        open_capture(stray)
    np.savetxt(stray / "camera_matrix.csv", np.eye(3), delimiter=",")
    with pytest.raises(CaptureError, match="odometry.csv: expected the header"):
        open_capture(stray)

    record3d = tmp_path / "r3d"
    (record3d / "rgb").mkdir(parents=True)
    (record3d / "metadata.json").write_text(json.dumps({"w": 4, "h": 4, "poses": []}))
    with pytest.raises(CaptureError, match=r"metadata.json.*'K'"):
        open_capture(record3d)

    scannet = tmp_path / "scannet"
    for name in ("color", "pose", "intrinsic"):
        (scannet / name).mkdir(parents=True)
    write_image(scannet / "color" / "0.jpg", np.zeros((8, 8, 3)))
    with pytest.raises(CaptureError, match="intrinsic_color.txt"):
        open_capture(scannet)


def test_a_confidence_map_of_another_size_skips_the_frame(tmp_path):
    root = tmp_path / "stray"
    (root / "depth").mkdir(parents=True)
    (root / "confidence").mkdir()
    write_mp4(root / "rgb.mp4", [np.full((48, 64, 3), c) for c in (0.3, 0.6)])
    np.savetxt(root / "camera_matrix.csv", [[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]], delimiter=",")
    rows = ["timestamp, frame, x, y, z, qx, qy, qz, qw"] + [f"{k * 0.1}, {k}, 0, 0, 0, 0, 0, 0, 1" for k in range(2)]
    (root / "odometry.csv").write_text("\n".join(rows) + "\n")
    for k in range(2):
        write_raw(root / "depth" / f"{k:06d}.png", np.full((12, 16), 1000, np.uint16))
        write_raw(root / "confidence" / f"{k:06d}.png", np.full((12, 16) if k == 0 else (6, 8), 2, np.uint8))
    capture = open_capture(root)
    frames = list(capture.frames())
    assert [f.index for f in frames] == [0] and len(capture.skipped) == 1
    assert "000001.png: confidence map is 8x6, its depth map 16x12" in capture.skipped[0][1]
