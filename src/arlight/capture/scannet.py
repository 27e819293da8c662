"""ScanNet's exported frames (the output of its ``SensReader``): ``color/N.jpg`` (1296 x 968),
``depth/N.png`` (uint16 millimetres, 640 x 480, 0 = no depth), ``pose/N.txt`` (camera-to-world
4x4, OpenCV camera axes; ``-inf`` where tracking failed, such frames are skipped and counted),
``intrinsic/intrinsic_color.txt`` and ``intrinsic/intrinsic_depth.txt`` (4x4 each).

The depth camera is registered to the colour camera with its own intrinsics, so each frame's
depth is resampled into the colour camera (:func:`arlight.capture.depth.resample_depth`).
ScanNet records at 30 Hz: a frame's timestamp is its number / 30 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arlight.capture.frame import Capture, CaptureError, FrameSource
from arlight.core.cameras import PinholeCamera
from arlight.core.image_io import ImageError, image_size

FRAME_RATE = 30.0


def looks_like_scannet(root: Path) -> bool:
    return all((root / name).is_dir() for name in ("color", "pose")) and (root / "intrinsic").is_dir()


def _intrinsics(path: Path, image: Path) -> PinholeCamera:
    """The camera of a 4x4 ScanNet intrinsic file, at the size of ``image`` (a frame it is for)."""
    try:
        k = np.loadtxt(path, dtype=np.float64)
    except (OSError, ValueError) as error:
        raise CaptureError(f"{path}: cannot read a 4x4 intrinsic matrix ({error})") from error
    if k.shape != (4, 4) or not np.all(np.isfinite(k)):
        raise CaptureError(f"{path}: expected a finite 4x4 intrinsic matrix, got shape {k.shape}")
    width, height = _size(image)
    return PinholeCamera(width, height, k[0, 0], k[1, 1], k[0, 2], k[1, 2])


def _size(image: Path) -> tuple[int, int]:
    try:
        return image_size(image)
    except ImageError as error:
        raise CaptureError(str(error)) from error


def read_scannet(root: str | Path) -> Capture:
    """Index an exported ScanNet scan folder."""
    root = Path(root)
    colours = sorted((p for p in (root / "color").glob("*.jpg") if p.stem.isdigit()), key=lambda p: int(p.stem))
    if not colours:
        raise CaptureError(f"{root / 'color'}: no N.jpg colour frames")
    notes: list[str] = []
    camera = _intrinsics(root / "intrinsic" / "intrinsic_color.txt", colours[0])
    depth_paths = {p.stem: p for p in (root / "depth").glob("*.png")} if (root / "depth").is_dir() else {}
    depth_camera = None
    if depth_paths:
        depth_camera = _intrinsics(root / "intrinsic" / "intrinsic_depth.txt", next(iter(depth_paths.values())))
    sources = []
    for path in colours:
        pose = root / "pose" / f"{path.stem}.txt"
        if not pose.is_file():
            notes.append(f"{path.name}: no pose/{pose.name}, frame left out")
            continue
        depth = depth_paths.get(path.stem)
        sources.append(FrameSource(int(path.stem), int(path.stem) / FRAME_RATE, path, camera, pose,
                                   depth_path=depth, depth_scale=1e-3, depth_camera=depth_camera if depth else None))
    if not depth_paths:
        notes.append("no depth/ folder: frames have no depth")
    return Capture("scannet", root, sources, notes)
