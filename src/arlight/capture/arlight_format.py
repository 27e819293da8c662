"""arlight's own capture format (documented in docs/formats.md): a folder with ``capture.json``."""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from arlight.capture.frame import Capture, CaptureError, Frame, FrameSource
from arlight.capture.json_index import fields, load_json
from arlight.core.cameras import PinholeCamera
from arlight.core.image_io import write_image, write_raw

INDEX = "capture.json"
FORMAT_NAME = "arlight-capture"
VERSION = 1


def camera_to_json(camera: PinholeCamera) -> dict:
    return {"model": "pinhole", "width": camera.width, "height": camera.height, "fx": camera.fx,
            "fy": camera.fy, "cx": camera.cx, "cy": camera.cy, "distortion": list(camera.distortion)}


def camera_from_json(data: dict, where: Path) -> PinholeCamera:
    with fields(str(where), "camera"):
        if data.get("model", "pinhole") != "pinhole":
            raise CaptureError(f"{where}: camera.model {data['model']!r} is not supported (use 'pinhole')")
        distortion = tuple(float(v) for v in data.get("distortion", [0.0] * 5))
        if len(distortion) != 5:
            raise CaptureError(f"{where}: camera.distortion needs 5 values (k1, k2, p1, p2, k3)")
        return PinholeCamera(int(data["width"]), int(data["height"]), float(data["fx"]), float(data["fy"]),
                             float(data["cx"]), float(data["cy"]), distortion)  # type: ignore[arg-type]


def read_arlight(root: str | Path) -> Capture:
    """Index an arlight capture folder (nothing is decoded until a frame is asked for)."""
    root = Path(root)
    index_path = root / INDEX
    index = load_json(index_path)
    if index.get("format") != FORMAT_NAME:
        raise CaptureError(f"{index_path}: 'format' is {index.get('format')!r}, expected {FORMAT_NAME!r}")
    if index.get("version") != VERSION:
        raise CaptureError(f"{index_path}: version {index.get('version')!r} is not supported (expected {VERSION})")
    camera = camera_from_json(index.get("camera", {}), index_path)
    depth_scale = float(index.get("depth_scale", 1e-3))
    sources = []
    for position, entry in enumerate(index.get("frames", [])):
        with fields(str(index_path), f"frames[{position}]"):
            pose = np.asarray(entry["world_from_camera"], np.float64).reshape(4, 4)
            sources.append(FrameSource(
                index=int(entry.get("index", position)),
                timestamp=float(entry.get("timestamp", position)),
                colour_path=root / entry["colour"],
                camera=camera,
                pose=pose,
                depth_path=root / entry["depth"] if entry.get("depth") else None,
                depth_scale=depth_scale,
                sparse_depth_path=root / entry["sparse_depth"] if entry.get("sparse_depth") else None,
            ))
    return Capture("arlight", root, sources)


def write_arlight(root: str | Path, frames: Iterable[Frame], depth_scale: float = 1e-3,
                  metadata: dict | None = None) -> Path:
    """Write frames as an arlight capture under ``root``; returns the index path.

    Colour goes to ``colour/NNNNNN.png`` (8-bit), dense depth to ``depth/NNNNNN.png`` (uint16,
    ``depth_scale`` metres per unit), sparse depth to ``depth/NNNNNN.npy`` ((N, 3) float32).
    The index is rewritten after every frame, so an interrupted write keeps what was written.
    """
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    index = {"format": FORMAT_NAME, "version": VERSION, "camera": None, "depth_scale": depth_scale,
             "metadata": metadata or {}, "frames": []}
    for frame in frames:
        if index["camera"] is None:
            index["camera"] = camera_to_json(frame.camera)
        stem = f"{frame.index:06d}"
        entry = {"index": frame.index, "timestamp": frame.timestamp, "colour": f"colour/{stem}.png",
                 "depth": None, "sparse_depth": None,
                 "world_from_camera": np.asarray(frame.world_from_camera, np.float64).tolist()}
        write_image(root / entry["colour"], frame.colour_ldr)
        if frame.depth is not None:
            entry["depth"] = f"depth/{stem}.png"
            units = np.round(np.nan_to_num(frame.depth) / depth_scale)
            write_raw(root / entry["depth"], np.clip(units, 0, 65535).astype(np.uint16))
        if frame.sparse_depth is not None:
            entry["sparse_depth"] = f"depth/{stem}.npy"
            (root / "depth").mkdir(exist_ok=True)
            np.save(root / entry["sparse_depth"], np.asarray(frame.sparse_depth, np.float32))
        index["frames"].append(entry)
        _write_index(root, index)
    if not index["frames"]:
        raise CaptureError(f"{root}: no frames to write")
    return root / INDEX


def _write_index(root: Path, index: dict) -> None:
    temporary = root / (INDEX + ".tmp")
    temporary.write_text(json.dumps(index, indent=1))
    temporary.replace(root / INDEX)
