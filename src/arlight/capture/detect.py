"""Open a capture in any supported format, detecting the format from the folder's contents."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from arlight.capture.arlight_format import INDEX, read_arlight
from arlight.capture.frame import Capture, CaptureError
from arlight.capture.nerfstudio import read_nerfstudio
from arlight.capture.record3d import looks_like_record3d, read_record3d
from arlight.capture.scannet import looks_like_scannet, read_scannet
from arlight.capture.sevenscenes import looks_like_7scenes, read_7scenes
from arlight.capture.stray_scanner import looks_like_stray_scanner, read_stray_scanner
from arlight.capture.tum import looks_like_tum, read_tum

FORMATS: dict[str, Callable[[Path], Capture]] = {
    "arlight": read_arlight,
    "tum": read_tum,
    "7scenes": read_7scenes,
    "nerfstudio": read_nerfstudio,
    "scannet": read_scannet,
    "stray": read_stray_scanner,
    "record3d": read_record3d,
}


def detect_format(path: Path) -> str:
    """Name of the format at ``path`` (a folder, or a ``transforms.json``); CaptureError if none fits."""
    if path.is_file():
        if path.name == "transforms.json":
            return "nerfstudio"
        if path.name == INDEX:
            return "arlight"
        raise CaptureError(f"{path}: not a capture (give its folder, a capture.json or a transforms.json)")
    if not path.is_dir():
        raise CaptureError(f"{path}: no such file or folder")
    if (path / INDEX).is_file():
        return "arlight"
    if (path / "transforms.json").is_file():
        return "nerfstudio"
    if looks_like_tum(path):
        return "tum"
    if looks_like_7scenes(path):
        return "7scenes"
    if looks_like_stray_scanner(path):
        return "stray"
    if looks_like_record3d(path):
        return "record3d"
    if looks_like_scannet(path):
        return "scannet"
    raise CaptureError(f"{path}: no capture format recognised (expected {INDEX}, transforms.json, "
                       "TUM's rgb.txt/depth.txt, 7-Scenes frame-*.pose.txt (or a folder of them), Stray "
                       "Scanner's odometry.csv and rgb.mp4, Record3D's metadata.json and rgb/, or ScanNet's "
                       "color/, pose/ and intrinsic/)")


def open_capture(path: str | Path, format: str = "auto") -> Capture:
    """Index the capture at ``path``; ``format`` is ``auto`` or one of :data:`FORMATS`."""
    path = Path(path)
    if format == "auto":
        format = detect_format(path)
    if format not in FORMATS:
        raise CaptureError(f"unknown capture format {format!r}: use auto or one of {', '.join(FORMATS)}")
    if format == "arlight" and path.is_file():
        path = path.parent
    return FORMATS[format](path)
