"""Augmenting the frames of a capture and writing the results (what ``arlight augment`` and
``arlight demo`` run): frames that cannot be decoded are skipped and counted by the capture."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

from arlight.capture import open_capture
from arlight.capture.frame import Capture
from arlight.nei.augment.augmenter import AugmentedFrame, Augmenter, AugmentSettings
from arlight.nei.augment.outputs import AugmentWriter, StoredReconstruction
from arlight.nei.object.virtual_object import VirtualObject


def requested_frames(capture: Capture, frames: list[int] | None) -> tuple[list[int], list[int]]:
    """``frames`` (the capture's frame indices; None: all) split into those the capture holds, in
    its order, and those it does not (sorted). A selection none of whose frames it holds is a
    ValueError naming the capture and its range of indices."""
    known = [source.index for source in capture.sources]
    if frames is None:
        return known, []
    wanted = set(frames)
    present = [index for index in known if index in wanted]
    if not present:
        raise ValueError(f"{capture.root}: none of the frames asked for is in the capture "
                         f"(its frame indices run from {min(known)} to {max(known)})")
    return present, sorted(wanted.difference(known))


def augment_capture(reconstruction: StoredReconstruction, obj: VirtualObject, settings: AugmentSettings, out: Path,
                    frames: list[int] | None = None, capture: Capture | None = None,
                    on_frame: Callable[[AugmentedFrame], None] | None = None,
                    on_gloss_frame: Callable[[], None] | None = None,
                    placement: dict | None = None) -> tuple[dict, Augmenter]:
    """Augment ``frames`` (the capture's frame indices; all by default) of the reconstruction's capture
    (or ``capture``) and write them under ``out`` (see :mod:`arlight.nei.augment.outputs`); the
    timing figures list the indices asked for that the capture does not hold
    (``frames_not_in_capture``). With ``settings.glossy_surfaces`` the real surfaces' gloss is
    first fitted to the capture (``on_gloss_frame`` is called for each frame it reads) and kept
    beside the reconstruction with the clipped lights' gains. Returns the timing figures and the
    augmenter (its timer and representation). ``placement`` (how the object was placed, as
    :meth:`arlight.nei.augment.placement.Placement.to_json` gives it) goes into the figures too."""
    capture = capture or open_capture(reconstruction.capture, reconstruction.format)
    present, missing = requested_frames(capture, frames)
    chosen = set(present)
    folder = reconstruction.folder
    augmenter = Augmenter(reconstruction.cloud, capture.camera, obj, settings,
                          recovery_cache=None if folder is None else folder / "recovered_lights.json")
    if settings.glossy_surfaces:
        augmenter.fit_gloss(capture, None if folder is None else folder / "surface_gloss.npz", on_frame=on_gloss_frame)
    writer = AugmentWriter(out)
    for frame in capture.frames():
        if frame.index not in chosen:
            continue
        result = augmenter.render(frame)
        writer.write(result)
        if on_frame is not None:
            on_frame(result)
    if not writer.frames:
        raise ValueError(f"{capture.root}: none of the frames asked for could be read "
                         f"({len(capture.skipped)} skipped: see the capture's messages)")
    description = {"method": settings.method, "quality": asdict(settings.quality), "progressive": settings.progressive,
                   "light_samples": settings.light_samples,
                   "gbuffer": list(settings.acquisition.gbuffer), "object_voxels": list(obj.volume.shape),
                   "clipped_radiance_share": reconstruction.cloud.clipped_share(),
                   "recovered_lights": augmenter.recovery.to_json(),
                   "surface_gloss": None if augmenter.gloss is None else augmenter.gloss.to_json(), "denoise": settings.denoise,
                   "coat_transmission": settings.coat_transmission and augmenter.gloss is not None,
                   "frame_depth": settings.frame_depth,
                   "mesh_open_edges": obj.volume.boundary_edges, "inside_vote_disagreement": obj.volume.disagreement,
                   "frames_not_in_capture": missing, "placement": placement,
                   "skipped_frames": [{"index": i, "reason": r} for i, r in capture.skipped]}
    return writer.close(augmenter.timer, description), augmenter
