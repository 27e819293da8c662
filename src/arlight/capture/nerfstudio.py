"""nerfstudio ``transforms.json``: camera-to-world matrices in OpenGL camera axes (converted here).

Top-level (or per-frame) intrinsics ``fl_x fl_y cx cy w h`` and OpenCV distortion
``k1 k2 p1 p2 [k3]``; ``camera_model`` PINHOLE or OPENCV. Frames give ``file_path``,
``transform_matrix`` and optionally ``depth_file_path`` (a 16-bit PNG scaled by
``depth_unit_scale_factor`` metres per unit, default 1e-3, nerfstudio's convention).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arlight.capture.frame import Capture, CaptureError, FrameSource
from arlight.capture.json_index import fields, load_json
from arlight.core.cameras import PinholeCamera
from arlight.core.pose import opencv_from_opengl

SUPPORTED_MODELS = {"PINHOLE", "OPENCV", "SIMPLE_PINHOLE"}


def _camera(data: dict, fallback: dict, where: str) -> PinholeCamera:
    merged = {**fallback, **data}
    model = merged.get("camera_model", "OPENCV")
    if model not in SUPPORTED_MODELS:
        raise CaptureError(f"{where}: camera_model {model!r} is not supported (use one of {sorted(SUPPORTED_MODELS)})")
    with fields(where, "intrinsics"):
        fx = float(merged["fl_x"])
        fy = float(merged.get("fl_y", fx))
        distortion = tuple(float(merged.get(k, 0.0)) for k in ("k1", "k2", "p1", "p2", "k3"))
        return PinholeCamera(int(merged["w"]), int(merged["h"]), fx, fy, float(merged["cx"]), float(merged["cy"]),
                             distortion)  # type: ignore[arg-type]


def read_nerfstudio(path: str | Path) -> Capture:
    """Index a nerfstudio dataset given its folder or its ``transforms.json``."""
    path = Path(path)
    index_path = path / "transforms.json" if path.is_dir() else path
    data = load_json(index_path)
    root = index_path.parent
    scale = float(data.get("depth_unit_scale_factor", 1e-3))
    frames = data.get("frames")
    if not isinstance(frames, list):
        raise CaptureError(f"{index_path}: lacks a 'frames' list")
    top = {k: v for k, v in data.items() if k != "frames"}
    sources = []
    for position, frame in enumerate(frames):
        where = f"{index_path}: frames[{position}]"
        if not isinstance(frame, dict):
            raise CaptureError(f"{where} is {type(frame).__name__} {frame!r}, not an object with file_path and "
                               "transform_matrix")
        if "file_path" not in frame or "transform_matrix" not in frame:
            raise CaptureError(f"{where} lacks file_path or transform_matrix")
        camera = _camera(frame, top, where)
        try:
            pose_gl = np.asarray(frame["transform_matrix"], np.float64)
        except (TypeError, ValueError):
            pose_gl = np.full((4, 4), np.nan)
        pose = opencv_from_opengl(pose_gl) if pose_gl.shape == (4, 4) else pose_gl
        depth = frame.get("depth_file_path")
        sources.append(FrameSource(position, float(frame.get("timestamp", position)), root / frame["file_path"],
                                   camera, pose, depth_path=root / depth if depth else None, depth_scale=scale))
    return Capture("nerfstudio", root, sources)
