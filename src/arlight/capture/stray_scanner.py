"""Stray Scanner's exports (the iOS LiDAR app; its ``docs/format.md``): ``rgb.mp4`` (the colour
video, e.g. 1920 x 1440), ``depth/NNNNNN.png`` (uint16 millimetres at 256 x 192, 0 = no depth),
``confidence/NNNNNN.png`` (0 low, 1 medium, 2 high), ``camera_matrix.csv`` (the 3x3 intrinsics
of the full-size video frames) and ``odometry.csv`` with the header
``timestamp, frame, x, y, z, qx, qy, qz, qw`` (newer versions append ``fx, fy, cx, cy, ...``):
camera-to-world with OpenCV camera axes in ARKit's gravity-aligned, y-up world (the app rotates
ARKit's camera by 180 degrees about x before writing it).

Depth is registered to the colour camera at a quarter of its size and resampled into it; depth
below :data:`MIN_CONFIDENCE` is dropped. A row's ``frame`` is the video frame it belongs to.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from arlight.capture.frame import Capture, CaptureError, FrameSource
from arlight.core.cameras import PinholeCamera
from arlight.core.pose import quaternion_to_matrix
from arlight.core.video import VideoFrames

MIN_CONFIDENCE = 2
"""The lowest confidence whose depth is kept (the app's "high"; medium depth smears edges)."""
GRAVITY_UP = (0.0, 1.0, 0.0)
"""ARKit's world is gravity-aligned with +y up."""


def looks_like_stray_scanner(root: Path) -> bool:
    return (root / "odometry.csv").is_file() and (root / "rgb.mp4").is_file()


def _camera_matrix(path: Path, video: Path) -> PinholeCamera:
    try:
        k = np.loadtxt(path, delimiter=",", dtype=np.float64)
    except (OSError, ValueError) as error:
        raise CaptureError(f"{path}: cannot read a 3x3 camera matrix ({error})") from error
    if k.shape != (3, 3) or not np.all(np.isfinite(k)):
        raise CaptureError(f"{path}: expected a finite 3x3 matrix, got shape {k.shape}")
    frames = VideoFrames(video)
    try:
        first = frames.frame(0)
    except ValueError as error:
        raise CaptureError(str(error)) from error
    finally:
        frames.close()
    return PinholeCamera(first.shape[1], first.shape[0], k[0, 0], k[1, 1], k[0, 2], k[1, 2])


def _odometry(path: Path) -> list[dict]:
    with path.open(newline="") as handle:
        reader = csv.DictReader(handle, skipinitialspace=True)
        needed = {"timestamp", "frame", "x", "y", "z", "qx", "qy", "qz", "qw"}
        if reader.fieldnames is None or not needed <= {name.strip() for name in reader.fieldnames}:
            raise CaptureError(f"{path}: expected the header timestamp, frame, x, y, z, qx, qy, qz, qw")
        return [{key.strip(): value for key, value in row.items() if key} for row in reader]


def read_stray_scanner(root: str | Path) -> Capture:
    """Index a Stray Scanner export folder."""
    root = Path(root)
    video = root / "rgb.mp4"
    camera = _camera_matrix(root / "camera_matrix.csv", video)
    sources, notes = [], []
    for line, row in enumerate(_odometry(root / "odometry.csv"), start=2):
        try:
            number = int(row["frame"])
            timestamp = float(row["timestamp"])
            values = [float(row[k]) for k in ("x", "y", "z", "qx", "qy", "qz", "qw")]
        except (TypeError, ValueError):
            notes.append(f"odometry.csv line {line}: not numbers, frame left out")
            continue
        pose = np.eye(4)
        pose[:3, :3] = quaternion_to_matrix(np.asarray(values[3:]))
        pose[:3, 3] = values[:3]
        depth = root / "depth" / f"{number:06d}.png"
        confidence = root / "confidence" / f"{number:06d}.png"
        sources.append(FrameSource(number, timestamp, video, camera, pose,
                                   depth_path=depth if depth.is_file() else None, depth_scale=1e-3,
                                   confidence_path=confidence if depth.is_file() and confidence.is_file() else None,
                                   min_confidence=MIN_CONFIDENCE, colour_frame=number))
    return Capture("stray", root, sources, notes, up=GRAVITY_UP)
