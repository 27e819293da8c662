import json

import numpy as np
import pytest

from arlight.capture import CaptureError, open_capture
from arlight.capture.arlight_format import write_arlight
from arlight.capture.frame import path_length
from capture_fixtures import CAMERA, synthetic_frames


def test_round_trip(tmp_path):
    frames = synthetic_frames()
    write_arlight(tmp_path / "cap", frames)
    capture = open_capture(tmp_path / "cap")
    assert capture.format == "arlight" and len(capture) == 4 and capture.camera == CAMERA
    for original, read in zip(frames, capture.frames()):
        np.testing.assert_allclose(read.colour_ldr, original.colour_ldr, atol=1e-6)
        np.testing.assert_allclose(read.depth, original.depth, atol=1e-6)
        np.testing.assert_allclose(read.world_from_camera, original.world_from_camera, atol=1e-12)
        assert read.timestamp == original.timestamp
    poses, bad = capture.poses()
    assert not bad and path_length(poses) == pytest.approx(0.3)


def test_sparse_depth_round_trips(tmp_path, rng):
    frame = synthetic_frames(1)[0]
    frame.depth = None
    frame.sparse_depth = np.column_stack([rng.uniform(0, 32, 50), rng.uniform(0, 24, 50),
                                          rng.uniform(0.5, 3, 50)]).astype(np.float32)
    write_arlight(tmp_path / "cap", [frame])
    read = open_capture(tmp_path / "cap")[0]
    np.testing.assert_array_equal(read.sparse_depth, frame.sparse_depth)
    assert read.depth is None and read.depth_coverage() == pytest.approx(50 / (32 * 24))


def test_corrupt_frames_are_skipped_and_counted(tmp_path):
    root = tmp_path / "cap"
    write_arlight(root, synthetic_frames(5))
    index = json.loads((root / "capture.json").read_text())
    (root / index["frames"][1]["colour"]).write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    index["frames"][2]["world_from_camera"][0][0] = float("nan")
    (root / index["frames"][3]["depth"]).write_bytes(b"nonsense")
    (root / "capture.json").write_text(json.dumps(index))
    capture = open_capture(root)
    good = [frame.index for frame in capture.frames()]
    assert good == [0, 4]
    reasons = dict(capture.skipped)
    assert "000001.png" in reasons[1] and "non-finite" in reasons[2] and "000003.png" in reasons[3]
    assert capture.skipped_summary().startswith("skipped 3 of 5 frames")


def test_a_capture_with_no_usable_frame_is_an_error(tmp_path):
    root = tmp_path / "cap"
    write_arlight(root, synthetic_frames(2))
    for png in (root / "colour").glob("*.png"):
        png.write_bytes(b"")
    with pytest.raises(CaptureError, match="none of the 2 frames"):
        list(open_capture(root).frames())


def test_malformed_index_names_the_file_and_key(tmp_path):
    root = tmp_path / "cap"
    write_arlight(root, synthetic_frames(1))
    index = json.loads((root / "capture.json").read_text())
    del index["camera"]["fx"]
    (root / "capture.json").write_text(json.dumps(index))
    with pytest.raises(CaptureError, match="capture.json.*'fx'"):
        open_capture(root)
    (root / "capture.json").write_text("{ not json")
    with pytest.raises(CaptureError, match="capture.json: not valid JSON"):
        open_capture(root)
    with pytest.raises(CaptureError, match="no capture format"):
        open_capture(tmp_path)
