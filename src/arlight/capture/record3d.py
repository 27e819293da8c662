"""Record3D's exported frames (as nerfstudio's ``process_data/record3d_utils.py`` reads them):
``metadata.json`` with ``K`` (the 3x3 intrinsics, column-major, flat), ``w``, ``h``, ``fps`` and
``poses``, one ``[qx, qy, qz, qw, tx, ty, tz]`` per frame, camera-to-world with OpenGL camera
axes (x right, y up, z back; converted here), optionally ``perFrameIntrinsicCoeffs`` (``[fx, fy,
cx, cy]`` per frame); ``rgb/N.jpg`` (e.g. 1440 x 1920) and ``depth/N.exr`` (one channel, metres,
e.g. 192 x 256), and where the export has them ``conf/N.png`` (0 low, 1 medium, 2 high).

Depth is registered to the colour camera at a fraction of its size and resampled into it; depth
below :data:`MIN_CONFIDENCE` is dropped. A frame's timestamp is its number / ``fps``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arlight.capture.frame import Capture, CaptureError, FrameSource, camera_at_image_size
from arlight.capture.json_index import fields, load_json
from arlight.core.cameras import PinholeCamera
from arlight.core.pose import opencv_from_opengl, quaternion_to_matrix

MIN_CONFIDENCE = 2
"""The lowest confidence whose depth is kept (Record3D's "high")."""
GRAVITY_UP = (0.0, 1.0, 0.0)
"""ARKit's world is gravity-aligned with +y up."""


def looks_like_record3d(root: Path) -> bool:
    return (root / "metadata.json").is_file() and (root / "rgb").is_dir()


def read_record3d(root: str | Path) -> Capture:
    """Index a Record3D export folder."""
    root = Path(root)
    index = root / "metadata.json"
    data = load_json(index)
    with fields(str(index), "metadata"):
        k = np.asarray(data["K"], np.float64).reshape(3, 3).T  # stored column-major
        width, height, fps = int(data["w"]), int(data["h"]), float(data.get("fps", 30.0))
        poses = np.asarray(data["poses"], np.float64)
        per_frame = np.asarray(data["perFrameIntrinsicCoeffs"], np.float64) if "perFrameIntrinsicCoeffs" in data \
            else None
    if poses.ndim != 2 or poses.shape[1] != 7:
        raise CaptureError(f"{index}: poses must be [qx, qy, qz, qw, tx, ty, tz] per frame, got shape {poses.shape}")
    notes: list[str] = []
    sources = []
    for number, values in enumerate(poses):
        colour = root / "rgb" / f"{number}.jpg"
        if not colour.is_file():
            notes.append(f"rgb/{colour.name}: missing, frame left out")
            continue
        fx, fy, cx, cy = per_frame[number] if per_frame is not None and number < len(per_frame) else \
            (k[0, 0], k[1, 1], k[0, 2], k[1, 2])
        camera = camera_at_image_size(PinholeCamera(width, height, fx, fy, cx, cy), colour, notes if not sources
                                      else [])
        pose_gl = np.eye(4)
        pose_gl[:3, :3] = quaternion_to_matrix(values[:4])
        pose_gl[:3, 3] = values[4:]
        depth = root / "depth" / f"{number}.exr"
        confidence = root / "conf" / f"{number}.png"
        sources.append(FrameSource(number, number / fps, colour, camera, opencv_from_opengl(pose_gl),
                                   depth_path=depth if depth.is_file() else None, depth_scale=1.0,
                                   confidence_path=confidence if depth.is_file() and confidence.is_file() else None,
                                   min_confidence=MIN_CONFIDENCE))
    return Capture("record3d", root, sources, notes, up=GRAVITY_UP)
