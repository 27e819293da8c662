"""Microsoft 7-Scenes layout: ``frame-NNNNNN.color.(jpg|png)``, ``.depth.png``, ``.pose.txt``.

Depth is uint16 millimetres (0 and 65535 mean no depth); poses are camera-to-world with OpenCV
axes; ``camera-intrinsics.txt`` (a 3x3 matrix) overrides the nominal fx = fy = 585, c = (320, 240).
The sequences were recorded at 30 Hz, so a frame's timestamp is its number / 30 s.

The frames may also sit in one subfolder with the intrinsics file beside it, as the widely used
copy of tsdf-fusion lays them out (``rgbd-frames/frame-*.color.png`` and
``camera-intrinsics.txt``); the folder given is then the one above the frames.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from arlight.capture.frame import Capture, CaptureError, FrameSource, camera_at_image_size
from arlight.core.cameras import PinholeCamera

FRAME_RATE = 30.0
_NAME = re.compile(r"frame-(\d+)\.color\.(jpg|png)$")


def _has_frames(folder: Path) -> bool:
    return folder.is_dir() and any(folder.glob("frame-*.pose.txt"))


def frame_folder(root: Path) -> Path | None:
    """The folder holding the frames: ``root`` itself, or its only subfolder that does; None if neither."""
    if _has_frames(root):
        return root
    holding = [child for child in sorted(root.iterdir()) if _has_frames(child)] if root.is_dir() else []
    return holding[0] if len(holding) == 1 else None


def looks_like_7scenes(root: Path) -> bool:
    return frame_folder(root) is not None


def read_intrinsics(root: Path, width: int = 640, height: int = 480) -> PinholeCamera:
    path = root / "camera-intrinsics.txt"
    if not path.is_file() and (root.parent / "camera-intrinsics.txt").is_file():
        path = root.parent / "camera-intrinsics.txt"
    if not path.is_file():
        return PinholeCamera(width, height, 585.0, 585.0, 320.0, 240.0)
    try:
        k = np.loadtxt(path, dtype=np.float64)
    except ValueError as error:
        raise CaptureError(f"{path}: not a 3x3 matrix of numbers ({error})") from error
    if k.shape != (3, 3) or not np.all(np.isfinite(k)):
        raise CaptureError(f"{path}: expected a finite 3x3 intrinsic matrix, got shape {k.shape}")
    return PinholeCamera(width, height, k[0, 0], k[1, 1], k[0, 2], k[1, 2])


def read_7scenes(root: str | Path, width: int = 640, height: int = 480) -> Capture:
    """Index a 7-Scenes sequence folder (640x480 Kinect frames by default)."""
    given = Path(root)
    if not given.is_dir():
        raise CaptureError(f"{given}: no such folder")
    root = frame_folder(given) or given
    sources, notes = [], []
    if root != given:
        notes.append(f"frames read from {root.name}/")
    colour_paths = sorted(p for p in root.iterdir() if _NAME.match(p.name))
    if not colour_paths:
        raise CaptureError(f"{root}: no frame-NNNNNN.color.jpg|png files")
    camera = camera_at_image_size(read_intrinsics(root, width, height), colour_paths[0], notes)
    for path in colour_paths:
        match = _NAME.match(path.name)
        number = int(match.group(1))
        stem = f"frame-{match.group(1)}"
        depth = root / f"{stem}.depth.png"
        pose = root / f"{stem}.pose.txt"
        if not pose.is_file():
            notes.append(f"{path.name}: no {pose.name}, frame left out")
            continue
        sources.append(FrameSource(number, number / FRAME_RATE, path, camera, pose,
                                   depth_path=depth if depth.is_file() else None,
                                   depth_scale=1e-3, invalid_depth=(0, 65535)))
    if not sources:
        raise CaptureError(f"{root}: no frame-NNNNNN.color.jpg|png has a pose file")
    return Capture("7scenes", given, sources, notes)
