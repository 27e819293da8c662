"""TUM RGB-D, 7-Scenes and nerfstudio readers on small captures written here (and the real 7-Scenes frames)."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from arlight.capture import open_capture
from arlight.capture.tum import associate
from arlight.core.image_io import write_image, write_raw
from arlight.core.pose import OPENGL_FROM_OPENCV
from capture_fixtures import synthetic_frames
from conftest import require_shared


def test_associate_matches_greedily_by_smallest_gap():
    first = np.array([0.00, 0.10, 0.20, 0.30])
    second = np.array([0.005, 0.095, 0.101, 0.50])
    assert associate(first, second, 0.02) == [(0, 0), (1, 2)]


def write_tum(root, frames, pose_offset=0.004):
    (root / "rgb").mkdir(parents=True)
    (root / "depth").mkdir()
    rgb, depth, truth = ["# colour images"], ["# depth"], ["# timestamp tx ty tz qx qy qz qw"]
    for frame in frames:
        t = 1305031102.0 + frame.timestamp
        write_image(root / f"rgb/{t:.6f}.png", frame.colour_ldr)
        write_raw(root / f"depth/{t + 0.01:.6f}.png", np.round(frame.depth * 5000).astype(np.uint16))
        rgb.append(f"{t:.6f} rgb/{t:.6f}.png")
        depth.append(f"{t + 0.01:.6f} depth/{t + 0.01:.6f}.png")
        q = Rotation.from_matrix(frame.world_from_camera[:3, :3]).as_quat()
        truth.append(f"{t + pose_offset:.4f} " + " ".join(f"{v:.9f}" for v in [*frame.world_from_camera[:3, 3], *q]))
    truth.append(f"{1305031102.0 + 99:.4f} 0 0 0 0 0 0 1")
    for name, lines in (("rgb.txt", rgb), ("depth.txt", depth), ("groundtruth.txt", truth)):
        (root / name).write_text("\n".join(lines) + "\n")


def test_tum_reader_associates_and_scales_depth(tmp_path):
    frames = synthetic_frames(4)
    root = tmp_path / "rgbd_dataset_freiburg1_xyz"
    write_tum(root, frames)
    capture = open_capture(root)
    assert capture.format == "tum" and len(capture) == 4
    # freiburg1 calibration from the folder name, rescaled from 640x480 to the 32x24 images
    assert capture.camera.fx == pytest.approx(517.3 * 32 / 640)
    assert any("rescaled" in note for note in capture.notes)
    for original, read in zip(frames, capture.frames()):
        np.testing.assert_allclose(read.depth, original.depth, atol=1e-4)
        np.testing.assert_allclose(read.world_from_camera, original.world_from_camera, atol=1e-6)


def test_tum_frames_without_pose_are_left_out_and_noted(tmp_path):
    root = tmp_path / "tum"
    write_tum(root, synthetic_frames(2), pose_offset=0.5)
    with pytest.raises(Exception, match="no colour frame has a ground-truth pose"):
        open_capture(root)


def test_nerfstudio_reader_converts_opengl_axes(tmp_path):
    frames = synthetic_frames(3)
    entries = []
    for frame in frames:
        write_image(tmp_path / f"images/{frame.index}.png", frame.colour_ldr)
        write_raw(tmp_path / f"depth/{frame.index}.png", np.round(frame.depth * 1000).astype(np.uint16))
        gl = frame.world_from_camera @ OPENGL_FROM_OPENCV  # OpenCV -> OpenGL camera axes
        entries.append({"file_path": f"images/{frame.index}.png", "depth_file_path": f"depth/{frame.index}.png",
                        "transform_matrix": gl.tolist()})
    camera = frames[0].camera
    (tmp_path / "transforms.json").write_text(json.dumps({
        "camera_model": "OPENCV", "fl_x": camera.fx, "fl_y": camera.fy, "cx": camera.cx, "cy": camera.cy,
        "w": camera.width, "h": camera.height, "k1": 0.01, "frames": entries}))
    capture = open_capture(tmp_path / "transforms.json")
    assert capture.format == "nerfstudio" and capture.camera.distortion[0] == 0.01
    for original, read in zip(frames, capture.frames()):
        np.testing.assert_allclose(read.world_from_camera, original.world_from_camera, atol=1e-12)
        np.testing.assert_allclose(read.depth, original.depth, atol=1e-6)


def test_7scenes_layout_written_here(tmp_path):
    frames = synthetic_frames(3)
    for frame in frames:
        stem = tmp_path / f"frame-{frame.index * 10:06d}"
        write_image(f"{stem}.color.png", frame.colour_ldr)
        depth = np.round(frame.depth * 1000).astype(np.uint16)
        depth[5, 5] = 65535
        write_raw(f"{stem}.depth.png", depth)
        np.savetxt(f"{stem}.pose.txt", frame.world_from_camera)
    capture = open_capture(tmp_path)
    assert capture.format == "7scenes" and [s.index for s in capture.sources] == [0, 10, 20]
    read = list(capture.frames())
    assert read[0].depth[5, 5] == 0.0  # 65535 means no depth
    assert read[2].timestamp == pytest.approx(20 / 30)


def test_real_7scenes_redkitchen():
    root = require_shared("7scenes-redkitchen-every10")
    capture = open_capture(root)
    assert capture.format == "7scenes" and len(capture) == 100
    assert (capture.camera.width, capture.camera.height, capture.camera.fx) == (640, 480, 585.0)
    frame = capture[0]
    assert frame.colour_ldr.shape == (480, 640, 3)
    valid = frame.depth[frame.depth > 0]
    assert 0.8 < frame.depth_coverage() <= 1.0 and 0.3 < np.median(valid) < 5.0  # a kitchen, in metres
    poses, bad = capture.poses()
    assert not bad and np.all(np.abs(np.linalg.det(poses[:, :3, :3]) - 1) < 1e-3)
