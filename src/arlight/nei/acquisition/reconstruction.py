"""Running the acquisition pipeline over a whole capture and writing the reconstruction.

``RECON/points.ply`` (xyz, normal, float radiance in reference space, confidence),
``RECON/reconstruction.json`` (the capture it came from, its format, the G-buffer size),
``RECON/compensation.json`` (per frame: index, status ok|approximated|failed, C, C_inverse, A,
pair counts by outcome, samples added and removed), ``RECON/timing.json`` (median ms per step,
table 7.1's rows) and, optionally, ``RECON/corrected/NNNNNN.exr`` (the compensated HDR frame at
G-buffer resolution).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arlight.capture.frame import Capture
from arlight.core.image_io import write_image
from arlight.core.pointcloud_io import PointCloud, write_ply
from arlight.core.timing import StepTimer
from arlight.nei.acquisition.pipeline import AcquisitionPipeline, AcquisitionSettings, FrameResult


@dataclass
class Reconstruction:
    """The pipeline after a capture (its grid and timer) and one result per decoded frame."""

    pipeline: AcquisitionPipeline
    results: list[FrameResult]
    frame_ms: list[float]
    depth_frames: list[bool]

    @property
    def timer(self) -> StepTimer:
        return self.pipeline.timer


def reconstruct(capture: Capture, settings: AcquisitionSettings = AcquisitionSettings(),
                on_frame: Callable[[], None] | None = None,
                on_result: Callable[[int, FrameResult, AcquisitionPipeline], None] | None = None) -> Reconstruction:
    """Run the acquisition pipeline (thesis table 7.1) over every readable frame of a capture.

    Args:
        capture: the frames in capture order; corrupt ones are skipped and counted in
            ``capture.skipped``.
        settings: G-buffer size, colour compensation, normals and the hash grid.
        on_frame: called after each frame (a progress bar's advance).
        on_result: called with (frame index, its result, the pipeline) after each frame.

    Returns:
        The reconstruction: the pipeline (its hash grid holds the HDR point cloud in frame 0's
        colour space, its timer the steps), one result per decoded frame (its compensation
        among them), each frame's milliseconds, and which frames had depth.
    """
    pipeline = AcquisitionPipeline(capture.camera, settings)
    results, frame_ms, depth_frames = [], [], []
    for frame in capture.frames(on_frame=on_frame):
        start = time.perf_counter()
        result = pipeline.process(frame)
        frame_ms.append((time.perf_counter() - start) * 1e3)
        results.append(result)
        depth_frames.append(frame.has_depth)
        if on_result is not None:
            on_result(frame.index, result, pipeline)
    return Reconstruction(pipeline, results, frame_ms, depth_frames)


def write_reconstruction(reconstruction: Reconstruction, out: Path, capture: Capture) -> PointCloud:
    """Write points.ply, reconstruction.json, compensation.json and timing.json under ``out``;
    returns the point cloud written."""
    out.mkdir(parents=True, exist_ok=True)
    cloud = reconstruction.pipeline.grid.cloud()
    write_ply(out / "points.ply", cloud)
    (out / "reconstruction.json").write_text(json.dumps({
        "capture": str(Path(capture.root).resolve()), "format": capture.format,
        "gbuffer": list(reconstruction.pipeline.settings.gbuffer), "points": len(cloud),
        "clipped_points": int(cloud.clipped.sum()), "clipped_radiance_share": cloud.clipped_share()}, indent=1))
    frames = []
    for result in reconstruction.results:
        entry = result.compensation.to_json()
        entry.update(added=result.added, removed=result.removed, normals=result.normals_found)
        frames.append(entry)
    statuses = [f["status"] for f in frames]
    (out / "compensation.json").write_text(json.dumps({
        "frames": frames, "summary": {s: statuses.count(s) for s in ("ok", "approximated", "failed")},
        "skipped": [{"index": i, "reason": r} for i, r in capture.skipped]}, indent=1))
    depth = np.asarray(reconstruction.depth_frames)
    times = np.asarray(reconstruction.frame_ms)
    (out / "timing.json").write_text(json.dumps({
        "steps_ms": reconstruction.timer.medians_ms(),
        "frame_ms_avg": float(times.mean()),
        "frame_ms_depth": float(times[depth].mean()) if depth.any() else None,
        "points": len(reconstruction.pipeline.grid)}, indent=1))
    return cloud


def corrected_frame_writer(out: Path) -> Callable[[int, FrameResult, AcquisitionPipeline], None]:
    """An ``on_result`` hook writing each frame's compensated HDR image to ``out/corrected``."""
    def write(index: int, result: FrameResult, pipeline: AcquisitionPipeline) -> None:
        write_image(out / "corrected" / f"{index:06d}.exr", pipeline.last_corrected)

    return write
