"""Reading a fisheye-rig recording (``rig.json``: cameras, mesh, virtual objects, HDR frames),
as ``arlight simulate --device fisheye`` writes it or a real calibrated rig would."""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from arlight.core.cameras import Camera, EquidistantFisheyeCamera, PinholeCamera, ScaramuzzaCamera
from arlight.core.image_io import ImageError, read_image
from arlight.core.mesh import TriangleMesh, load_mesh
from arlight.dnfi.server.calibration import Calibration, CalibrationError

log = logging.getLogger(__name__)
MODELS = {"EquidistantFisheyeCamera": EquidistantFisheyeCamera, "ScaramuzzaCamera": ScaramuzzaCamera,
          "PinholeCamera": PinholeCamera}


class RecordingError(ValueError):
    """A rig recording is missing or malformed; the message names the file and the key."""


@dataclass
class VirtualObject:
    """A virtual object as the server sees it: its placed world-space mesh and diffuse albedo
    (3,) in [0, 1], for the light it passes to the other objects."""

    mesh: TriangleMesh
    albedo: np.ndarray


@dataclass
class RigRecording:
    """object_centres: (n, 3) metres; objects: their meshes and albedos, in the same order,
    where the recording has them (else empty)."""

    root: Path
    cameras: list[tuple[Camera, np.ndarray]]
    mesh: TriangleMesh
    object_centres: np.ndarray
    frames: list[list[Path]]
    objects: list[VirtualObject] = field(default_factory=list)
    colour_matrices: list[np.ndarray | None] = field(default_factory=list)
    skipped: list[tuple[int, int, str]] = field(default_factory=list)
    """(time step, camera, reason) of every frame that could not be used, each once (``serve``
    reads the recording over and over)."""

    def images(self, index: int) -> list[np.ndarray | None]:
        """The HDR frames (H, W, 3) of time step ``index``, one per camera, in linear sRGB: a
        camera with a calibration has its colour matrix applied. A frame that is missing, cannot
        be decoded or does not have its camera's size is None (skipped, counted in
        :attr:`skipped` with the file named, and logged)."""
        images: list[np.ndarray | None] = []
        for k, path in enumerate(self.frames[index]):
            camera = self.cameras[k][0]
            try:
                image = read_image(path)
                if image.ndim != 3 or image.shape[2] < 3:
                    raise ImageError(f"{path}: expected a colour image, got shape {image.shape}")
                if image.shape[:2] != (camera.height, camera.width):
                    raise ImageError(f"{path}: image is {image.shape[1]}x{image.shape[0]}, camera {k}'s intrinsics "
                                     f"are for {camera.width}x{camera.height}")
            except ImageError as error:
                if not any(step == index and camera_index == k for step, camera_index, _ in self.skipped):
                    self.skipped.append((index, k, str(error)))
                    log.warning("skipping a frame: %s", error)
                images.append(None)
                continue
            image = image[..., :3]
            matrix = self.colour_matrices[k] if k < len(self.colour_matrices) else None
            images.append(image if matrix is None else (image @ matrix.T.astype(np.float32)))
        return images


def _colour_matrix(root: Path, camera: dict) -> np.ndarray | None:
    """A camera's colour matrix from its ``calibration`` file (``arlight dnfi calibrate``), if it names one."""
    if "calibration" not in camera:
        return None
    try:
        return Calibration.read(root / camera["calibration"]).colour_matrix
    except CalibrationError as error:
        raise RecordingError(f"{root / 'rig.json'}: camera {camera.get('name', '?')}: {error}") from error


def read_rig(root: str | Path) -> RigRecording:
    root = Path(root)
    path = root / "rig.json"
    try:
        data = json.loads(path.read_text())
        cameras, matrices = [], []
        for entry in data["cameras"]:
            model = MODELS.get(entry["model"])
            if model is None:
                raise RecordingError(f"{path}: camera model {entry['model']!r} is not one of {sorted(MODELS)}")
            intrinsics = {k: tuple(v) if isinstance(v, list) else v for k, v in entry["intrinsics"].items()}
            cameras.append((model(**intrinsics), np.asarray(entry["world_from_camera"], np.float64)))
            matrices.append(_colour_matrix(root, entry))
        frames = [[root / image for image in frame["images"]] for frame in data["frames"]]
        mesh = load_mesh(root / data["mesh"], smooth=False)
        entries = data.get("objects", [])
        # an object is its centre [x, y, z], or {"centre", "mesh", "albedo"} with its placed mesh
        centres = np.asarray([e["centre"] if isinstance(e, dict) else e for e in entries], np.float64).reshape(-1, 3)
        objects = [VirtualObject(load_mesh(root / e["mesh"], smooth=False), np.asarray(e["albedo"], np.float64))
                   for e in entries if isinstance(e, dict) and "mesh" in e]
        if objects and len(objects) != len(centres):
            raise RecordingError(f"{path}: either every object or none has a mesh")
    except FileNotFoundError as error:
        raise RecordingError(f"{path}: no such file") from error
    except (KeyError, TypeError, ValueError) as error:
        if isinstance(error, RecordingError):
            raise
        raise RecordingError(f"{path}: malformed ({type(error).__name__}: {error})") from error
    if not frames or any(len(f) != len(cameras) for f in frames):
        raise RecordingError(f"{path}: every frame needs one image per camera")
    return RigRecording(root, cameras, mesh, centres, frames, objects, matrices)
