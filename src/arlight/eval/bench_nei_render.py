"""``arlight bench nei-render``: NEI rendering on the simulated office (thesis tables 7.2 to 7.4).

A handheld capture (a scan of the room, then an orbit around the table) is simulated and
reconstructed; the scene's Bunny is inserted into orbit frames with every method (em, dit,
vct) and preset (low, med, high). Each entry reports table 7.2's step times (medians over the
measured frames, after a warm-up pass that compiles the kernels), the frame time, and its
errors against the path-traced ground truth of the same frames; Mitsuba's differential
rendering at the same wall time (L_r and L_{r+v} with the same seeds; at least one sample,
however long that takes) gives the baseline, and ``mitsuba_time_to_equal_error_ms`` the time it
needs to reach each entry's error; the ``med`` entries rendered from the simulator's true
radiance (``with_true_radiance``) show what the LDR capture's clipped lights cost, and
``thesis_estimator`` renders them without the lights sampled apart (``light_samples`` 0,
:mod:`arlight.nei.lights.sampled_lights`). Every entry renders the cloud with its clipped lights'
gains recovered once (:mod:`arlight.nei.lights.clipped_lights`; ``light_recovery`` lists them beside
the true ones), ``lights_as_captured`` the ``med`` entries without. Every entry is also
measured against the truth of the office with all its surfaces Lambertian
(``lambertian_world``, the glossy table top made matte): the capture stays the glossy one, so
the gap shows what the thesis's Lambertian model of the real surfaces (eq. 7.8) cannot render,
the Bunny's reflection in the table. Every entry but the thesis estimator's renders the table's
gloss, fitted once to the capture (:mod:`arlight.nei.lights.surface_gloss`; ``surface_gloss`` says what
was found); ``matte_surfaces`` renders the ``med`` entries with every real surface Lambertian.
Difference images are compared as :mod:`arlight.eval.augmentation_metrics` describes (blurred
alike, and with the truth's remaining variance taken out: ``*_noise_corrected``). Progressive
dit/high (``progressive_dit_high``) is measured against the truth and, in ``to_limit``, against
its own limit (64 passes with other seeds): what of its error is noise that more passes remove.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
from rich.table import Table

from arlight.core.colour import luminance
from arlight.core.image_io import read_image
from arlight.core.materials import ObjectMaterial
from arlight.core.pointcloud_io import PointCloud
from arlight.core.pose import invert, transform_points
from arlight.core.timing import StepTimer
from arlight.eval.augmentation_metrics import BLUR_PX, augmentation_errors, convergence_errors, difference_errors
from arlight.eval.machine import machine_info
from arlight.eval.office import simulate_office
from arlight.nei.acquisition.pipeline import AcquisitionSettings
from arlight.nei.augment.augmenter import METHODS, Augmenter, AugmentSettings
from arlight.nei.augment.outputs import timing_figures
from arlight.nei.augment.quality import PRESETS
from arlight.nei.lights.clipped_lights import LightRecovery, recover_clipped_lights
from arlight.nei.lights.surface_gloss import surface_gloss
from arlight.nei.object.virtual_object import VirtualObject
from arlight.world.groundtruth import augmentation_truth
from arlight.world.mobile_capture import SimulationTruth
from arlight.world.mobile_device import MobileDevice
from arlight.world.renderer import RealityRenderer, RenderSettings

MITSUBA_SPP = (1, 2, 4, 8, 16, 32, 64)
MITSUBA_SEED_SAMPLES = 32  # samples per pixel summed over the seeds of one point of Mitsuba's curve, at least
log = logging.getLogger(__name__)


def true_radiance_cloud(cloud: PointCloud, truth: SimulationTruth, camera, frames: range,
                        gains: np.ndarray) -> PointCloud:
    """The reconstructed cloud with each sample's radiance replaced by the simulator's true HDR
    radiance (times frame 0's gains, the reference space) from the first of ``frames`` that sees
    it (within 2 cm of its true depth); samples no frame sees keep theirs. Rendering from it
    separates what the LDR capture loses (clipped lights) from what the rendering gets wrong."""
    radiance, found = cloud.radiance.copy(), np.zeros(len(cloud), bool)
    for index in frames:
        true_radiance, depth = truth.radiance(index), read_image(truth.root / f"{index:06d}.depth.exr")
        depth = depth[..., 0] if depth.ndim == 3 else depth
        local = transform_points(invert(truth.poses[index]), cloud.positions.astype(np.float64))
        pixels, front = camera.project(local)
        column, row = np.round(pixels[:, 0]).astype(int), np.round(pixels[:, 1]).astype(int)
        inside = np.flatnonzero(front & (column >= 0) & (column < depth.shape[1]) & (row >= 0)
                                & (row < depth.shape[0]) & ~found)
        seen = inside[np.abs(local[inside, 2] - depth[row[inside], column[inside]]) < 0.02]
        radiance[seen] = true_radiance[row[seen], column[seen]] * gains
        found[seen] = True
    return PointCloud(cloud.positions, cloud.normals, radiance.astype(np.float32), cloud.confidence,
                      cloud.clipped & ~found)


def recovery_figures(recovery: LightRecovery, ms: float, cloud: PointCloud, true_light: PointCloud) -> dict:
    """The clipped lights' recovered gains beside their true ones (the true radiance's luminance
    summed over the light's samples, over the captured one's) and the recovery's time."""
    lights = [{**light.to_json(), "true_gain": float(luminance(true_light.radiance[light.indices]).sum()
                                                     / max(luminance(cloud.radiance[light.indices]).sum(), 1e-12))}
              for light in recovery.lights]
    return {"ms": ms, "fit_points": recovery.fit_points, "patches": recovery.patches, "lights": lights}


def mitsuba_equal_time(renderer: RealityRenderer, camera, poses: dict, truths: dict, repeats: int = 3,
                       samples: int = MITSUBA_SEED_SAMPLES) -> list[dict]:
    """Mitsuba's differential rendering (:meth:`RealityRenderer.difference`, no G-buffers) at
    increasing spp: wall time (median over the frames and seeds, after one untimed render at
    each spp: the first render of a new sample count compiles another kernel) and the
    difference image's errors, as for our entries: means over the frames and seeds, at least
    ``repeats`` and at least ``samples`` / spp of them. Few samples leave a heavy-tailed error,
    so few seeds would move the figure from run to run. The seeds alone do not fix the figure:
    Mitsuba's loader gives the scene's shapes in another order from run to run (see
    tests/test_nei_clipped_lights.py), even with ``parallel=False``."""
    first = next(iter(truths))
    curve = []
    for spp in MITSUBA_SPP:
        renderer.difference(camera, poses[first], RenderSettings(spp=spp, seed=999))
        times, raw, corrected = [], [], []
        seeds = max(repeats, -(-samples // spp))
        for repeat in range(seeds):
            for index, frame_truth in truths.items():
                start = time.perf_counter()
                delta, _ = renderer.difference(camera, poses[index], RenderSettings(spp=spp, seed=1000 + 97 * repeat + spp))
                times.append(time.perf_counter() - start)
                errors = difference_errors(delta, frame_truth)
                raw.append(errors["delta_rel_rmse"])
                corrected.append(errors["delta_rel_rmse_noise_corrected"])
        curve.append({"spp": spp, "ms": float(np.median(times) * 1e3), "delta_rel_rmse": float(np.mean(raw)),
                      "delta_rel_rmse_noise_corrected": float(np.mean(corrected)),
                      "delta_rel_rmse_per_seed": [float(np.mean(raw[k * len(truths):(k + 1) * len(truths)]))
                                                  for k in range(seeds)]})
    return curve


def at_time(curve: list[dict], ms: float) -> dict:
    """The Mitsuba point with the most samples that fits in ``ms`` (at least 1 spp)."""
    fitting = [point for point in curve if point["ms"] <= ms]
    return fitting[-1] if fitting else curve[0]


def time_to_error(curve: list[dict], error: float) -> float:
    """The wall time (ms) Mitsuba's ``curve`` needs to reach ``error`` (delta_rel_rmse),
    interpolated between its points linearly in log time and log error; its first point's time
    where one sample already does better, inf where its last does worse."""
    if error >= curve[0]["delta_rel_rmse"]:
        return float(curve[0]["ms"])
    for before, after in zip(curve, curve[1:]):
        if error >= after["delta_rel_rmse"]:
            share = np.log(error / before["delta_rel_rmse"]) / np.log(after["delta_rel_rmse"] / before["delta_rel_rmse"])
            return float(before["ms"] * (after["ms"] / before["ms"]) ** share)
    return float("inf")


def mean_errors(errors: list[dict]) -> dict:
    """The mean over frames of :func:`augmentation_errors`' three error figures."""
    return {key: float(np.mean([e[key] for e in errors]))
            for key in ("delta_rel_rmse", "delta_rel_rmse_noise_corrected", "object_rel_rmse")}


def lambertian_world(scene):
    """``scene`` with every material's glossy coat taken off (specular 0): the world eq. 7.8 models."""
    matte = {name: material.model_copy(update={"specular": 0.0}) for name, material in scene.materials.items()}
    return scene.model_copy(update={"materials": matte})


def render_entry(cloud, camera, obj, settings: AugmentSettings, frames: dict, truths: dict, gains0,
                 repeats: int, matte_truths: dict | None = None, gloss=None) -> dict:
    """Time one method and preset over ``frames`` (after a warm-up pass) and measure its errors:
    each repeat renders with another seed, and the errors are means over frames and seeds (the
    seeds' own means in ``delta_rel_rmse_per_seed``: one seed's figure moves by a few points).
    With ``matte_truths`` (the frames' truths of :func:`lambertian_world`), the same errors
    against them in ``lambertian_world``. gloss: the real surfaces' (None: Lambertian)."""
    augmenter = Augmenter(cloud, camera, obj, settings, gloss=gloss)
    build_ms = augmenter.timer.medians_ms()["build_representation"]
    first = time.perf_counter()
    for frame in frames.values():
        augmenter.render(frame)
    warm_up_ms = (time.perf_counter() - first) * 1e3 / len(frames)
    augmenter.timer = StepTimer()
    per_seed, matte = [], []
    for seed in range(repeats):
        errors = []
        for index, frame in frames.items():
            result = augmenter.render(frame, seed)
            errors.append(augmentation_errors(result.delta, result.augmented_reference, truths[index], gains0))
            if matte_truths is not None:
                matte.append(augmentation_errors(result.delta, result.augmented_reference, matte_truths[index], gains0))
        per_seed.append(errors)
    entry = timing_figures(augmenter.timer)
    entry.update(mean_errors([e for errors in per_seed for e in errors]))
    if matte:
        entry["lambertian_world"] = mean_errors(matte)
    entry["delta_rel_rmse_per_seed"] = [mean_errors(errors)["delta_rel_rmse"] for errors in per_seed]
    entry.update(build_representation_ms=build_ms, first_pass_ms=warm_up_ms)
    return entry


def run(out: Path, scan_frames: int = 48, orbit_frames: int = 12, resolution: tuple[int, int] = (320, 180),
        spp: int = 16, truth_spp: int = 512, eval_frames: tuple[int, ...] = (52, 56), repeats: int = 3,
        progressive: tuple[int, ...] = (1, 4, 16), limit_passes: int = 64) -> dict:
    """Run the benchmark; returns the figures (also written to ``out/nei-render.json``).
    progressive: the pass counts of progressive dit/high, each measured against the truth and
    against its own limit, ``limit_passes`` passes with other seeds."""
    log.info("the simulated office scan and its reconstruction (renders cached after the first run)")
    office = simulate_office(out, scan_frames, orbit_frames, resolution, spp)
    scene, base_dir, capture, truth = office.scene, office.base_dir, office.capture, office.truth
    cloud = office.reconstruction.pipeline.grid.cloud()
    placed = scene.virtual_objects[0]
    mesh = office.bunny_mesh()
    albedo = tuple(scene.materials[placed.material].albedo)
    device = MobileDevice(capture.camera, truth.settings)
    frames = {f.index: f for f in capture.frames() if f.index in eval_frames}
    poses = {i: truth.poses[i] for i in frames}
    log.info("the path-traced truth of frames %s at %d spp (cached after the first run)", list(frames), truth_spp)
    truths = {i: augmentation_truth(scene, base_dir, capture.camera, poses[i], RenderSettings(spp=truth_spp, seed=99),
                                    device, truth.states[i]) for i in frames}
    log.info("the truth of the same frames in the office with all surfaces Lambertian (cached after the first run)")
    matte_scene = lambertian_world(scene)
    matte_truths = {i: augmentation_truth(matte_scene, base_dir, capture.camera, poses[i],
                                          RenderSettings(spp=truth_spp, seed=99), device, truth.states[i])
                    for i in frames}
    gains0 = truth.states[0].gains()
    log.info("the clipped lights' gains, fitted to the room's shading")
    start = time.perf_counter()
    recovered, recovery = recover_clipped_lights(cloud)
    recovery_ms = (time.perf_counter() - start) * 1e3
    acquisition = AcquisitionSettings(gbuffer=resolution)
    log.info("the real surfaces' gloss, fitted to the capture")
    start = time.perf_counter()
    gloss = surface_gloss(recovered, capture, acquisition)
    gloss_figures = {"ms": (time.perf_counter() - start) * 1e3, **gloss.to_json()}
    objects: dict[tuple, VirtualObject] = {}
    entries: dict[str, dict] = {}
    for method in METHODS:
        for name, quality in PRESETS.items():
            key = tuple(quality.object_volume)
            if key not in objects:
                objects[key] = VirtualObject(mesh, placed.position, placed.scale, placed.rotate_y_deg,
                                             ObjectMaterial("lambert", albedo), quality.object_volume)
            settings = AugmentSettings(method=method, quality=quality, acquisition=acquisition, recover_lights=False)
            log.info("%s/%s", method, name)
            entries[f"{method}/{name}"] = render_entry(recovered, capture.camera, objects[key], settings, frames, truths,
                                                       gains0, repeats, matte_truths, gloss)
    renderer = RealityRenderer(scene, base_dir, use_cache=False)
    log.info("Mitsuba's differential rendering at increasing spp, for the equal-time comparison")
    curve = mitsuba_equal_time(renderer, capture.camera, poses, truths, repeats)
    for entry in entries.values():
        point = at_time(curve, entry["frame_ms"])
        entry["mitsuba_equal_time_spp"] = point["spp"]
        entry["mitsuba_equal_time_delta_rel_rmse"] = point["delta_rel_rmse"]
        entry["mitsuba_equal_time_delta_rel_rmse_noise_corrected"] = point["delta_rel_rmse_noise_corrected"]
        entry["mitsuba_time_to_equal_error_ms"] = time_to_error(curve, entry["delta_rel_rmse"])
    log.info("the thesis's estimator: no lights sampled apart")
    thesis_estimator = {}
    for method in METHODS:
        settings = AugmentSettings(method=method, quality=PRESETS["med"], acquisition=acquisition, light_samples=0,
                                   recover_lights=False)
        thesis_estimator[f"{method}/med"] = render_entry(recovered, capture.camera, objects[tuple(PRESETS["med"].object_volume)],
                                                         settings, frames, truths, gains0, repeats)
    log.info("the same methods from the true radiance, with the clipped lights as captured, and with matte surfaces")
    true_light = true_radiance_cloud(cloud, truth, capture.camera, range(scan_frames), gains0)
    with_true_radiance, lights_as_captured, matte_surfaces = {}, {}, {}
    for source, figures, surfaces in ((true_light, with_true_radiance, gloss), (cloud, lights_as_captured, gloss),
                                      (recovered, matte_surfaces, None)):
        for method in METHODS:  # the same renderers: what the capture costs, what the recovery and the gloss give
            settings = AugmentSettings(method=method, quality=PRESETS["med"], acquisition=acquisition,
                                       recover_lights=False)
            entry = render_entry(source, capture.camera, objects[tuple(PRESETS["med"].object_volume)], settings,
                                 frames, truths, gains0, repeats, matte_truths, surfaces)
            figures[f"{method}/med"] = {k: entry[k] for k in ("delta_rel_rmse", "delta_rel_rmse_noise_corrected",
                                                              "object_rel_rmse", "delta_rel_rmse_per_seed",
                                                              "lambertian_world")}
    high = PRESETS["high"]

    def progressive_renders(passes: int, seed: int) -> tuple[dict, list]:
        settings = AugmentSettings(method="dit", quality=high, progressive=passes, acquisition=acquisition,
                                   recover_lights=False)
        log.info("progressive dit/high, %d passes", passes)
        augmenter = Augmenter(recovered, capture.camera, objects[tuple(high.object_volume)], settings, gloss=gloss)
        renders, seconds = {}, []
        for index, frame in frames.items():
            start = time.perf_counter()
            renders[index] = augmenter.render(frame, seed)
            seconds.append(time.perf_counter() - start)
        return renders, seconds

    limit, _ = progressive_renders(limit_passes, seed=1)
    converging = []
    for passes in progressive:  # every evaluated frame: the errors' means, and each frame's
        renders, seconds = progressive_renders(passes, seed=0)
        per_frame = {index: augmentation_errors(r.delta, r.augmented_reference, truths[index], gains0)
                     for index, r in renders.items()}
        matte = [augmentation_errors(r.delta, r.augmented_reference, matte_truths[index], gains0)
                 for index, r in renders.items()]
        to_limit = [convergence_errors(r.delta, r.augmented_reference, limit[index].delta,
                                       limit[index].augmented_reference, truths[index]) for index, r in renders.items()]
        converging.append({"passes": passes, "seconds": float(np.median(seconds)), "per_frame": per_frame,
                           **mean_errors(list(per_frame.values())), "lambertian_world": mean_errors(matte),
                           "to_limit": {key: float(np.mean([e[key] for e in to_limit]))
                                        for key in ("delta_rel_rmse", "object_rel_rmse")}})
    return {"machine": machine_info(), "backend": machine_info()["backend"], "resolution": list(resolution),
            "capture": {"scan_frames": scan_frames, "orbit_frames": orbit_frames, "spp": spp,
                        "depth": "dense", "points": len(cloud)},
            "evaluated_frames": list(frames), "truth_spp": truth_spp, "difference_blur_px": BLUR_PX,
            "progressive_limit_passes": limit_passes,
            "truth_relative_noise_delta": float(np.mean([t.report()["relative_noise_delta"] for t in truths.values()])),
            "presets": {name: asdict(q) for name, q in PRESETS.items()},
            "entries": entries, "mitsuba_curve": curve, "progressive_dit_high": converging,
            "with_true_radiance": with_true_radiance, "lights_as_captured": lights_as_captured,
            "matte_surfaces": matte_surfaces, "surface_gloss": gloss_figures,
            "light_recovery": recovery_figures(recovery, recovery_ms, cloud, true_light),
            "thesis_estimator": thesis_estimator,
            "light_samples": AugmentSettings().light_samples}


def table(figures: dict) -> Table:
    """One row per method and preset."""
    t = Table(title=f"nei-render ({figures['resolution'][0]}x{figures['resolution'][1]}, {figures['backend']})")
    for column in ("entry", "frame ms", "Hz", "delta rel RMSE", "(seeds)", "(noise-corr.)", "object rel RMSE",
                   "Lambertian world", "Mitsuba same time", "(noise-corr.)", "Mitsuba to equal error"):
        t.add_column(column, justify="left" if column == "entry" else "right")

    def seeds(e: dict) -> str:
        return f"{min(e['delta_rel_rmse_per_seed']):.1%}-{max(e['delta_rel_rmse_per_seed']):.1%}"

    def matte(e: dict) -> str:
        return f"{e['lambertian_world']['delta_rel_rmse']:.1%}" if "lambertian_world" in e else ""

    for name, e in figures["entries"].items():
        t.add_row(name, f"{e['frame_ms']:.0f}", f"{e['hz']:.1f}", f"{e['delta_rel_rmse']:.1%}", seeds(e),
                  f"{e['delta_rel_rmse_noise_corrected']:.1%}", f"{e['object_rel_rmse']:.1%}", matte(e),
                  f"{e['mitsuba_equal_time_delta_rel_rmse']:.1%} @{e['mitsuba_equal_time_spp']}spp",
                  f"{e['mitsuba_equal_time_delta_rel_rmse_noise_corrected']:.1%}",
                  f"{e['mitsuba_time_to_equal_error_ms']:.0f} ms")
    for name, e in figures.get("thesis_estimator", {}).items():
        t.add_row(f"{name} (no lights apart)", f"{e['frame_ms']:.0f}", f"{e['hz']:.1f}", f"{e['delta_rel_rmse']:.1%}",
                  seeds(e), f"{e['delta_rel_rmse_noise_corrected']:.1%}", f"{e['object_rel_rmse']:.1%}", "", "", "", "")
    for group, label in (("with_true_radiance", "true radiance"), ("lights_as_captured", "lights as captured"),
                         ("matte_surfaces", "matte surfaces")):
        for name, e in figures.get(group, {}).items():
            t.add_row(f"{name} ({label})", "", "", f"{e['delta_rel_rmse']:.1%}", seeds(e),
                      f"{e['delta_rel_rmse_noise_corrected']:.1%}", f"{e['object_rel_rmse']:.1%}", matte(e), "", "", "")
    for point in figures["progressive_dit_high"]:
        t.add_row(f"dit/high x{point['passes']} passes", f"{point['seconds'] * 1e3:.0f}", "",
                  f"{point['delta_rel_rmse']:.1%}", "", f"{point['delta_rel_rmse_noise_corrected']:.1%}",
                  f"{point['object_rel_rmse']:.1%}", matte(point), "", "", "")
    recovery = figures.get("light_recovery")
    if recovery and recovery["lights"]:
        t.caption = "clipped lights' gains (true): " + ", ".join(
            f"{light['gain']:.2f} ({light['true_gain']:.2f})" for light in recovery["lights"]) + f", {recovery['ms']:.0f} ms"
    points = [p for p in figures["progressive_dit_high"] if "to_limit" in p]
    if points:
        t.caption = (t.caption + "; " if t.caption else "") + (
            f"progressive against its {figures['progressive_limit_passes']} passes (difference / object): " + ", ".join(
                f"x{p['passes']} {p['to_limit']['delta_rel_rmse']:.1%} / {p['to_limit']['object_rel_rmse']:.1%}"
                for p in points))
    fitted = figures.get("surface_gloss")
    if fitted:
        t.caption = (t.caption + "; " if t.caption else "") + (
            f"surface gloss: {fitted['glossy_cells']} of {fitted['cells']} cells, median k_s "
            f"{fitted['median_specular']:.3f}, {fitted['ms']:.0f} ms")
    return t
