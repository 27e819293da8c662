"""Augmenting the frames of a capture and writing the results (what ``arlight augment`` and
``arlight demo`` run): frames that cannot be decoded are skipped and counted by the capture."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from arlight.capture import open_capture
from arlight.capture.frame import Capture
from arlight.nei.augment_outputs import AugmentWriter, StoredReconstruction
from arlight.nei.augmentation import AugmentedFrame, Augmenter, AugmentSettings
from arlight.nei.virtual_object import VirtualObject


def augment_capture(reconstruction: StoredReconstruction, obj: VirtualObject, settings: AugmentSettings, out: Path,
                    frames: list[int] | None = None, capture: Capture | None = None,
                    on_frame: Callable[[AugmentedFrame], None] | None = None) -> tuple[dict, Augmenter]:
    """Augment ``frames`` (the capture's frame indices; all by default) of the reconstruction's capture
    (or ``capture``) and write them under ``out`` (see :mod:`arlight.nei.augment_outputs`).
    Returns the timing figures and the augmenter (its timer and representation)."""
    capture = capture or open_capture(reconstruction.capture, reconstruction.format)
    augmenter = Augmenter(reconstruction.cloud, capture.camera, obj, settings)
    writer = AugmentWriter(out)
    for frame in capture.frames():
        if frames is not None and frame.index not in frames:
            continue
        result = augmenter.render(frame)
        writer.write(result)
        if on_frame is not None:
            on_frame(result)
    if not writer.frames:
        known = [source.index for source in capture.sources]
        raise ValueError(f"{capture.root}: none of the frames asked for is in the capture "
                         f"(its frame indices run from {min(known)} to {max(known)})")
    description = {"method": settings.method, "quality": asdict(settings.quality), "progressive": settings.progressive,
                   "light_samples": settings.light_samples,
                   "gbuffer": list(settings.acquisition.gbuffer), "object_voxels": list(obj.volume.shape),
                   "clipped_radiance_share": reconstruction.cloud.clipped_share(),
                   "mesh_open_edges": obj.volume.boundary_edges, "inside_vote_disagreement": obj.volume.disagreement,
                   "skipped_frames": [{"index": i, "reason": r} for i, r in capture.skipped]}
    return writer.close(augmenter.timer, description), augmenter
