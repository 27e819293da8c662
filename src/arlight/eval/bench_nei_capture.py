"""``arlight bench nei-capture``: the acquisition pipeline on the simulated office (sparse,
Tango-like depth; errors against the simulator's truth) and on the real 7-Scenes frames."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from rich.table import Table

from arlight.capture import open_capture
from arlight.core.colour import gamma_to_linear
from arlight.core.image_io import read_image
from arlight.core.shared_data import shared_data
from arlight.eval.compensation_metrics import relative_transform_error, reprojected_log_ratio
from arlight.eval.machine import machine_info
from arlight.nei.acquisition.normals import estimate_normals
from arlight.nei.acquisition.pipeline import AcquisitionSettings
from arlight.nei.acquisition.reconstruction import reconstruct
from arlight.world.builtin_scenes import builtin_scene
from arlight.world.mobile_capture import SimulationTruth, pinhole_for, simulate_mobile_capture
from arlight.world.mobile_device import DeviceSettings
from arlight.world.renderer import RenderSettings
from arlight.world.trajectory import default_orbit

STEPS = ("update_ct", "apply_ct", "gbuffer_splat", "push_pull", "nearest_neighbours", "normal_estimation",
         "add_samples", "remove_samples", "apply_ct_inverse")


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cosine = np.abs(np.sum(a * b, axis=1)) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-12)
    return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))


def _open3d_normals(points: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Open3D's estimate_normals (KNN 30) and its time in ms; None when Open3D is not installed
    (it is the ``bench`` extra: ``pip install -e .[bench]``, and Debian's libusb-1.0-0)."""
    try:
        import open3d as o3d
    except ImportError:
        return None

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    start = time.perf_counter()
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(30))
    return np.asarray(cloud.normals), (time.perf_counter() - start) * 1e3


def normal_figures(capture_dir: Path, settings: AcquisitionSettings, repeats: int = 3) -> dict:
    """Normals on every sparse depth frame of a simulated capture against the true normals, ours
    and Open3D's (KNN 30) on the same points; times are medians over frames of the best of
    ``repeats`` runs."""
    capture, truth = open_capture(capture_dir), SimulationTruth.read(capture_dir)
    ours_deg, theirs_deg, ours_ms, theirs_ms = [], [], [], []
    for frame in capture.frames():
        if frame.sparse_depth is None or len(frame.sparse_depth) < 30:
            continue
        samples = frame.sparse_depth
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            result = estimate_normals(frame.camera, samples, settings.sparse_normals)
            times.append((time.perf_counter() - start) * 1e3)
        ours_ms.append(min(times))
        true_world = read_image(truth.root / f"{frame.index:06d}.normal.exr")
        at = np.clip(np.round(samples[:, :2]).astype(int), 0, [frame.camera.width - 1, frame.camera.height - 1])
        true_camera = true_world[at[:, 1], at[:, 0]] @ frame.world_from_camera[:3, :3]
        good = result.valid
        ours_deg.append(_angles_deg(result.normals[good], true_camera[good]))
        rays = frame.camera.unproject(samples[:, :2])
        points = rays / rays[:, 2:3] * samples[:, 2:3]
        runs = [_open3d_normals(points) for _ in range(repeats)]
        if runs[0] is not None:
            theirs_ms.append(min(ms for _, ms in runs))
            theirs_deg.append(_angles_deg(runs[0][0][good], true_camera[good]))
    figures = {"median_deg": float(np.median(np.concatenate(ours_deg))), "ms_per_frame": float(np.median(ours_ms)),
               "frames": len(ours_ms)}
    if theirs_deg:
        figures.update(open3d_median_deg=float(np.median(np.concatenate(theirs_deg))),
                       open3d_ms_per_frame=float(np.median(theirs_ms)))
        figures["speedup_vs_open3d"] = figures["open3d_ms_per_frame"] / figures["ms_per_frame"]
    return figures


def compensation_figures(capture_dir: Path, reconstruction) -> dict:
    """C_t u against the true reference colour diag(g_0 / g_t) u over each frame's unsaturated pixels."""
    capture, truth = open_capture(capture_dir), SimulationTruth.read(capture_dir)
    reference = truth.states[0].gains()
    errors = []
    for frame, result in zip(capture.frames(), reconstruction.results):
        colours = gamma_to_linear(frame.colour_ldr[::2, ::2].reshape(-1, 3), truth.settings.gamma)
        colours = colours[(colours.min(1) > 0.002) & (colours.max(1) < 0.9)]
        errors.append(relative_transform_error(result.compensation.C,
                                               np.diag(reference / truth.states[frame.index].gains()), colours))
    return {"median_rel_error": float(np.median(errors[1:])), "max_rel_error": float(np.max(errors)),
            "drift_rel_error": float(errors[-1]), "per_frame": [float(e) for e in errors]}


def timing_figures(reconstruction) -> dict:
    medians = reconstruction.timer.medians_ms()
    times, depth = np.asarray(reconstruction.frame_ms), np.asarray(reconstruction.depth_frames)
    return {"steps_ms": {k: medians[k] for k in STEPS if k in medians},
            "frame_ms_avg": float(np.mean(times)), "frame_ms_depth": float(np.mean(times[depth])) if depth.any() else None}


def real_7scenes_figures(settings: AcquisitionSettings) -> dict | None:
    folder = shared_data("7scenes-redkitchen-every10")
    if folder is None:
        return None
    capture = open_capture(folder)
    reconstruction = reconstruct(capture, settings)
    frames = list(capture.frames())
    raw, compensated = [], []
    for (a, ra), (b, rb) in zip(zip(frames, reconstruction.results), zip(frames[1:], reconstruction.results[1:])):
        raw.append(reprojected_log_ratio(a, b, np.eye(3), np.eye(3)))
        compensated.append(reprojected_log_ratio(a, b, ra.compensation.C, rb.compensation.C))
    statuses = [r.compensation.status for r in reconstruction.results]
    return {"raw_log_ratio": float(np.nanmean(raw)), "compensated_log_ratio": float(np.nanmean(compensated)),
            "frames": len(frames), "ok_frames": statuses.count("ok"), **timing_figures(reconstruction),
            "points": len(reconstruction.pipeline.grid)}


def run(out: Path, frames: int = 60, resolution: tuple[int, int] = (320, 240), spp: int = 16,
        gbuffer: tuple[int, int] = (320, 180)) -> dict:
    """Run the benchmark; returns the figures (also written to ``out/nei-capture.json``)."""
    scene, base_dir = builtin_scene("office")
    capture_dir = out / "office-sparse"
    camera = pinhole_for(*resolution, scene.view.fov_y_deg)
    simulate_mobile_capture(scene, base_dir, capture_dir, default_orbit(scene).poses(frames), camera,
                            RenderSettings(spp=spp), DeviceSettings(depth="sparse"))
    settings = AcquisitionSettings(gbuffer=gbuffer)
    reconstruction = reconstruct(open_capture(capture_dir), settings)
    figures = {"machine": machine_info(), "backend": machine_info()["backend"], "gbuffer": list(gbuffer),
               "simulated_office": {"frames": frames, "resolution": list(resolution), "spp": spp,
                                    "depth": "sparse (Tango-like, every 5th frame)"},
               **timing_figures(reconstruction),
               "compensation": compensation_figures(capture_dir, reconstruction),
               "normals": normal_figures(capture_dir, settings),
               "points": len(reconstruction.pipeline.grid)}
    real = real_7scenes_figures(settings)
    if real is not None:
        figures["real_7scenes"] = real
    return figures


def table(figures: dict) -> Table:
    """The headline figures as a rich table."""
    t = Table(title="nei-capture")
    t.add_column("figure")
    t.add_column("value", justify="right")
    t.add_column("target", justify="right")
    c, n = figures["compensation"], figures["normals"]
    rows = [("frame_ms_avg (office, sparse)", f"{figures['frame_ms_avg']:.1f}", "<= 73 (aim 35)"),
            ("frame_ms_depth", f"{figures['frame_ms_depth']:.1f}", ""),
            ("compensation median rel. error", f"{c['median_rel_error']:.2%}", "<= 1 %"),
            ("compensation max rel. error", f"{c['max_rel_error']:.2%}", ""),
            ("compensation drift (last frame)", f"{c['drift_rel_error']:.2%}", "<= 3 %"),
            ("normals median deg (ours)", f"{n['median_deg']:.2f}", "<= 3"),
            ("normals ms/frame (ours)", f"{n['ms_per_frame']:.2f}", "")]
    if "open3d_median_deg" in n:
        rows += [("normals median deg (Open3D KNN30)", f"{n['open3d_median_deg']:.2f}", ""),
                 ("normals ms/frame (Open3D)", f"{n['open3d_ms_per_frame']:.2f}", ""),
                 ("speed-up vs Open3D", f"{n['speedup_vs_open3d']:.1f}x", ">= 10x")]
    if "real_7scenes" in figures:
        r = figures["real_7scenes"]
        rows += [("7-Scenes raw log ratio", f"{r['raw_log_ratio']:.4f}", ""),
                 ("7-Scenes compensated log ratio", f"{r['compensated_log_ratio']:.4f}", "< raw"),
                 ("7-Scenes frame_ms_avg (dense)", f"{r['frame_ms_avg']:.1f}", "")]
    for row in rows:
        t.add_row(*row)
    return t
