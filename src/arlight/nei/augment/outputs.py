"""Reading a reconstruction for augmentation, and writing what ``arlight augment`` produces:

``OUT/frames/NNNNNN.png``       the augmented frames, in the camera's colours (8-bit sRGB-like)
``OUT/difference/NNNNNN.exr``   the signed differential background (reference space, linear)
``OUT/difference/NNNNNN.png``   its magnitude, four times the frame's mean brightness = white
``OUT/augmented.mp4``           the frames as a video (MPEG-4 part 2, OpenCV's FFmpeg)
``OUT/timing.json``             median ms per step (table 7.2's rows), frame_ms, hz, settings

and, in the reconstruction's folder, ``recovered_lights.json``: the clipped lights' gains
(:func:`arlight.nei.lights.clipped_lights.cached_recovery`), fitted once for its point cloud.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arlight.core.colour import linear_to_srgb, luminance
from arlight.core.image_io import read_image, write_image
from arlight.core.pointcloud_io import PointCloud, read_ply
from arlight.core.timing import StepTimer
from arlight.core.video import write_mp4
from arlight.nei.augment.augmenter import FRAME_STEPS, AugmentedFrame


class ReconstructionError(ValueError):
    """A reconstruction folder cannot be used; the message names the file and what is wrong."""


@dataclass
class StoredReconstruction:
    """points.ply and reconstruction.json of a reconstruction ``folder``."""

    cloud: PointCloud
    capture: Path
    format: str
    gbuffer: tuple[int, int]
    folder: Path | None = None


def read_reconstruction(folder: Path) -> StoredReconstruction:
    """Read ``folder`` as written by ``arlight capture``."""
    folder = Path(folder)
    index = folder / "reconstruction.json"
    if not index.is_file():
        raise ReconstructionError(f"{index}: missing (is {folder} the output of `arlight capture`?)")
    try:
        meta = json.loads(index.read_text())
        capture, gbuffer = Path(meta["capture"]), tuple(int(v) for v in meta["gbuffer"])
    except (ValueError, KeyError, TypeError) as error:
        raise ReconstructionError(f"{index}: not a reconstruction index ({error})") from error
    cloud = read_ply(folder / "points.ply")
    if len(cloud) == 0:
        raise ReconstructionError(f"{folder / 'points.ply'}: holds no environment samples (did the capture have "
                                  "depth? `arlight capture-info` shows its depth coverage)")
    return StoredReconstruction(cloud, capture, meta.get("format", "auto"), gbuffer, folder)


def difference_picture(frame: AugmentedFrame) -> np.ndarray:
    """|Delta L| as an sRGB picture (H, W, 3): four times the frame's mean brightness is white."""
    scale = 4.0 / max(float(luminance(frame.corrected).mean()), 1e-6)
    return linear_to_srgb(np.clip(np.abs(frame.delta) * scale, 0.0, 1.0))


def timing_figures(timer: StepTimer) -> dict:
    """Median ms of table 7.2's steps, their sum per frame (frame_ms) and the rate (hz)."""
    medians = timer.medians_ms()
    steps = {name: medians.get(name, 0.0) for name in FRAME_STEPS}
    frame_ms = sum(steps.values()) + medians.get("get_colour_image", 0.0)
    return {"steps_ms": steps, "frame_ms": frame_ms, "hz": 1000.0 / max(frame_ms, 1e-9),
            "build_representation_ms": medians.get("build_representation")}


class AugmentWriter:
    """Writes frames as they come; :meth:`close` writes the video and the timing."""

    def __init__(self, out: Path, fps: float = 10.0) -> None:
        self.out, self.fps = Path(out), fps
        self.frames: list[Path] = []

    def write(self, frame: AugmentedFrame) -> None:
        stem = f"{frame.index:06d}"
        path = self.out / "frames" / f"{stem}.png"
        write_image(path, frame.augmented)
        write_image(self.out / "difference" / f"{stem}.exr", frame.delta)
        write_image(self.out / "difference" / f"{stem}.png", difference_picture(frame))
        self.frames.append(path)

    def close(self, timer: StepTimer, settings: dict) -> dict:
        """Write ``augmented.mp4`` and ``timing.json``; returns the timing figures."""
        write_mp4(self.out / "augmented.mp4", (read_image(path) for path in self.frames), self.fps)
        figures = {**timing_figures(timer), "frames": len(self.frames), "settings": settings}
        (self.out / "timing.json").write_text(json.dumps(figures, indent=1))
        return figures
