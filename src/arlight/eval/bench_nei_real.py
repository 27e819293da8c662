"""``arlight bench nei-real``: every real capture in the shared data through ``arlight capture``
and ``arlight augment --place auto`` at its native resolution, with ``dit/med``.

Per capture it reports:

- the acquisition's and the augmentation's milliseconds per frame (median and 90th percentile of
  the wall time, frame decoding and output writing included), and the augmentation's frame time
  as thesis table 7.2 sums it (the medians of its steps);
- the compensation's photometric inconsistency between consecutive overlapping frames, raw and
  compensated (:func:`arlight.eval.compensation_metrics.reprojected_log_ratio`), their ratio, and
  the floor any global exposure gain could reach on the same pairs
  (:func:`~arlight.eval.compensation_metrics.best_gain_log_ratio`);
- temporal stability, the flicker a viewer sees first: the frame-to-frame relative change of the
  object's mean colour and of the shadow's mean darkening (the mean of the difference image's
  darkening over the pixels it darkens by more than :data:`SHADOW_LEVEL` of the frame's mean),
  both in reference space, so that the camera's own exposure changes do not count; medians over
  consecutive augmented frames that both show the object (or its shadow);
- where the object was placed, and the height of its lowest point above the support it stands
  on (it must land on the surface).

It writes ``nei-real.json`` and ``nei-real-contact.png``: per capture, a row of captured |
augmented pairs of a few frames.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
from rich.table import Table

from arlight.capture import open_capture
from arlight.capture.frame import Capture
from arlight.core.image_io import write_image
from arlight.core.materials import ObjectMaterial
from arlight.core.shared_data import shared_data
from arlight.eval.compensation_metrics import best_gain_log_ratio, reprojected_log_ratio
from arlight.eval.machine import machine_info
from arlight.nei.acquisition.pipeline import AcquisitionSettings
from arlight.nei.acquisition.reconstruction import reconstruct, write_reconstruction
from arlight.nei.augment.augmenter import AugmentSettings
from arlight.nei.augment.outputs import read_reconstruction
from arlight.nei.augment.placement import choose_placement
from arlight.nei.augment.quality import PRESETS
from arlight.nei.augment.run import augment_capture
from arlight.nei.object.virtual_object import VirtualObject
from arlight.world.mitsuba_scene import load_scene_mesh

REAL_CAPTURES = {"7scenes-redkitchen": "7scenes-redkitchen-every10"}
"""The real captures of the shared data folder: name -> folder."""
OBJECT = "shared:meshes/bun_zipper_res2.ply"
OBJECT_SCALE = 1.5
SHEET_FRAMES = 3
MIN_PIXELS = 50
"""Pixels of the object (or of its shadow) a frame must show to count in the flicker figures."""
SHADOW_LEVEL = 0.05
"""A pixel is in the shadow where the difference image darkens it by more than this share of the
frame's mean radiance."""
log = logging.getLogger(__name__)


def _percentiles(values: list[float]) -> dict:
    return {"median": float(np.median(values)), "p90": float(np.percentile(values, 90))}


def relative_changes(values: list[float | None]) -> list[float]:
    """|v_k+1 - v_k| / |v_k| over consecutive frames that both have a value (None: the frame does
    not show it), pairs with a zero first value left out."""
    return [abs(b - a) / abs(a) for a, b in zip(values, values[1:]) if a is not None and b is not None and abs(a) > 1e-12]


def median_or_none(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def lowest_point_above_support(obj: VirtualObject, positions: np.ndarray, up: np.ndarray,
                               radius: float = 0.05) -> float:
    """Metres from the reconstructed support under the object (the median height, along ``up``,
    of the cloud's samples within ``radius`` of its lowest vertex) up to that vertex."""
    vertices = np.asarray(obj.world_mesh.vertices, np.float64)
    lowest = vertices[np.argmin(vertices @ up)]
    near = np.linalg.norm(positions - lowest, axis=1) < radius
    if not near.any():
        return float("nan")
    return float(lowest @ up - np.median(positions[near] @ up))


def run_capture(name: str, folder: Path, out: Path, frames: int) -> tuple[dict, list[np.ndarray]]:
    """One real capture through capture and augment; (figures, contact-sheet tiles)."""
    full = open_capture(folder)
    capture = Capture(full.format, full.root, full.sources[:frames], full.notes, up=full.up)
    camera = capture.camera
    recon_dir, aug_dir = out / f"{name}-reconstruction", out / f"{name}-augmented"
    log.info("%s: capture of %d frames at %dx%d", name, len(capture), camera.width, camera.height)
    settings = AcquisitionSettings(gbuffer=(camera.width, camera.height))
    reconstruction = reconstruct(capture, settings)
    write_reconstruction(reconstruction, recon_dir, capture)
    decoded = list(capture.frames())
    raw, compensated, best_gain = [], [], []
    for k in range(1, len(decoded)):
        raw.append(reprojected_log_ratio(decoded[k - 1], decoded[k], np.eye(3), np.eye(3)))
        best_gain.append(best_gain_log_ratio(decoded[k - 1], decoded[k]))
        compensated.append(reprojected_log_ratio(decoded[k - 1], decoded[k], reconstruction.results[k - 1].compensation.C,
                                                 reconstruction.results[k].compensation.C))
    stored = read_reconstruction(recon_dir)
    placement = choose_placement(stored.cloud, capture, place="auto")
    mesh = load_scene_mesh(OBJECT, Path.cwd())
    obj = VirtualObject(mesh, placement.position, OBJECT_SCALE, 0.0, ObjectMaterial("lambert"),
                        PRESETS["med"].object_volume, placement.up)
    log.info("%s: augment with --place auto at %s", name, ", ".join(f"{v:.2f}" for v in placement.position))
    object_means: list[float | None] = []
    shadow_means: list[float | None] = []
    kept: dict[int, np.ndarray] = {}
    wanted = {decoded[int(i)].index for i in np.linspace(0, len(decoded) - 1, SHEET_FRAMES)}
    frame_ms: list[float] = []
    last = [time.perf_counter()]

    def measure(result) -> None:
        now = time.perf_counter()
        frame_ms.append((now - last[0]) * 1e3)
        last[0] = now
        mask = result.coverage > 0.5
        object_means.append(float(result.object_radiance[mask].mean()) if mask.sum() >= MIN_PIXELS else None)
        darkening = -np.minimum(result.delta.mean(axis=2), 0.0)
        shadow = darkening > SHADOW_LEVEL * float(result.corrected.mean())
        shadow_means.append(float(darkening[shadow].mean()) if shadow.sum() >= MIN_PIXELS else None)
        if result.index in wanted:
            kept[result.index] = result.augmented

    settings = AugmentSettings(method="dit", quality=PRESETS["med"],
                               acquisition=AcquisitionSettings(gbuffer=(camera.width, camera.height)))
    figures, augmenter = augment_capture(stored, obj, settings, aug_dir, capture=capture, on_frame=measure,
                                         placement=placement.to_json(OBJECT_SCALE))
    lowest = lowest_point_above_support(obj, stored.cloud.positions, placement.up)
    tiles = [np.concatenate([f.colour_ldr[::2, ::2], kept[f.index][::2, ::2]], axis=1)
             for f in decoded if f.index in kept]
    result = {
        "frames": len(decoded), "resolution": [camera.width, camera.height],
        "capture_ms": _percentiles(reconstruction.frame_ms),
        "augment_ms": _percentiles(frame_ms[1:] or frame_ms),  # the first frame compiles the kernels
        "augment_frame_ms": figures["frame_ms"], "augment_steps_ms": figures["steps_ms"],
        "raw_log_ratio": float(np.nanmean(raw)), "compensated_log_ratio": float(np.nanmean(compensated)),
        "best_gain_log_ratio": float(np.nanmean(best_gain)),
        "object_flicker": median_or_none(relative_changes(object_means)),
        "shadow_flicker": median_or_none(relative_changes(shadow_means)),
        "placement": placement.to_json(OBJECT_SCALE), "lowest_point_above_support_m": lowest,
        "object_frames": sum(v is not None for v in object_means),
    }
    result["compensation_ratio"] = result["compensated_log_ratio"] / result["raw_log_ratio"]
    result["best_gain_ratio"] = result["best_gain_log_ratio"] / result["raw_log_ratio"]
    return result, tiles


def run(out: Path, frames: int = 30) -> dict:
    """Run the benchmark over the first ``frames`` frames of each real capture; returns the figures."""
    out.mkdir(parents=True, exist_ok=True)
    captures, sheet = {}, []
    for name, relative in REAL_CAPTURES.items():
        folder = shared_data(relative)
        if folder is None:
            log.warning("%s: the shared data folder %s is not here, left out", name, relative)
            continue
        captures[name], tiles = run_capture(name, folder, out, frames)
        sheet.append(np.concatenate(tiles, axis=1))
    if sheet:
        width = max(row.shape[1] for row in sheet)
        write_image(out / "nei-real-contact.png", np.concatenate(
            [np.pad(row, ((0, 0), (0, width - row.shape[1]), (0, 0))) for row in sheet]))
    return {"machine": machine_info(), "backend": machine_info()["backend"], "method": "dit/med",
            "object": OBJECT, "scale": OBJECT_SCALE, "captures": captures}


def table(figures: dict) -> Table:
    """Per capture, the headline figures and their targets."""
    t = Table(title="nei-real")
    for column in ("capture", "frames", "size", "capture ms (p90)", "augment ms (p90)", "augment steps ms",
                   "compensation / raw", "best gain / raw",
                   "object flicker", "shadow flicker", "lowest point above support"):
        t.add_column(column, justify="left" if column == "capture" else "right")
    for name, c in figures["captures"].items():
        flicker = (lambda v: "n/a" if v is None else f"{v:.1%}")
        t.add_row(name, str(c["frames"]), "x".join(map(str, c["resolution"])),
                  f"{c['capture_ms']['median']:.0f} ({c['capture_ms']['p90']:.0f})",
                  f"{c['augment_ms']['median']:.0f} ({c['augment_ms']['p90']:.0f})", f"{c['augment_frame_ms']:.0f}",
                  f"{c['compensation_ratio']:.2f}", f"{c['best_gain_ratio']:.2f}", flicker(c["object_flicker"]), flicker(c["shadow_flicker"]),
                  f"{100 * c['lowest_point_above_support_m']:.1f} cm")
    t.add_row("target", "", "", "", "", "<= 250 at 640x480", "<= 0.70", "", "< 3 %", "", "within 2 cm")
    return t
