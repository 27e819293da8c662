"""``arlight demo``: the main job on the built-in default scene (the office), end to end.

1. simulate a handheld capture with the mobile RGB-D device (auto exposure and white
   balance): a scan of the room, then an orbit around the table (renders cached on disk);
2. capture: colour compensation, normals and the HDR point cloud (``arlight capture``);
3. augment the orbit frames with the scene's Bunny (a built-in lumpy sphere when the shared
   meshes are absent), as ``arlight augment`` does;
4. compare one frame with the path-traced ground truth of the same frame with a real Bunny;
5. write the frames, a video, the pictures and ``report.md`` with the timing table.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer
from rich.console import Console

from arlight.cli.options import resolution as parse_resolution
from arlight.cli.options import writable_folder
from arlight.cli.progress import progress_bars
from arlight.core import backend
from arlight.core.image_io import write_image
from arlight.core.timing import StepTimer
from arlight.eval.augmentation_metrics import augmentation_errors
from arlight.eval.office import simulate_office
from arlight.nei.acquisition.pipeline import AcquisitionSettings
from arlight.nei.augment.augmenter import METHODS, AugmentSettings
from arlight.nei.augment.outputs import difference_picture, read_reconstruction
from arlight.nei.augment.quality import PRESETS, preset
from arlight.nei.augment.run import augment_capture
from arlight.nei.lights.surface_gloss import GlossSettings, spaced_sources
from arlight.world.groundtruth import augmentation_truth
from arlight.world.mobile_device import MobileDevice
from arlight.world.renderer import RenderSettings


def demo(
    out: Path = typer.Option(Path("out/demo"), help="Folder for the capture, reconstruction, frames and report."),
    scan_frames: int = typer.Option(32, min=4, help="Frames scanning the room."),
    orbit_frames: int = typer.Option(8, min=2, help="Frames orbiting the table; these are augmented."),
    method: str = typer.Option("dit", help=f"Environment representation: {', '.join(METHODS)}."),
    quality: str = typer.Option("med", help=f"Preset: {', '.join(PRESETS)}."),
    spp: int = typer.Option(128, help="Samples per pixel of the ground-truth frame."),
    resolution: str = typer.Option("320x180", help="Camera and G-buffer WIDTHxHEIGHT."),
) -> None:
    """Simulate, capture and augment the built-in office; write frames, a video and a report."""
    console = Console()
    writable_folder(out)
    try:
        console.print(f"[bold]arlight demo[/bold] on the built-in office, backend {backend.variant()}")
    except backend.BackendError as error:
        console.print(f"[red]backend unavailable:[/red] {error}")
        raise typer.Exit(1) from error
    if method not in METHODS:
        raise typer.BadParameter(f"{method!r}: use {', '.join(METHODS)}", param_hint="--method")
    chosen = preset(quality)
    size = parse_resolution(resolution)
    timer, start = StepTimer(), time.perf_counter()
    with progress_bars(console) as bar:
        rendered = bar("simulating the office", scan_frames + orbit_frames)
        captured = bar("capturing the environment", scan_frames + orbit_frames)
        with timer.step("simulate and capture"):
            office = simulate_office(out, scan_frames, orbit_frames, size, on_rendered=rendered,
                                     on_reconstructed=captured)
    scene, base_dir, camera, capture, reconstruction = (office.scene, office.base_dir, office.camera, office.capture,
                                                        office.reconstruction)
    obj = office.bunny(chosen.object_volume)
    orbit = office.orbit
    settings = AugmentSettings(method=method, quality=chosen, acquisition=AcquisitionSettings(gbuffer=size))
    shown = orbit[len(orbit) // 2]
    kept = {}
    with timer.step("augment"), progress_bars(console) as bar:
        gloss_frame = bar("fitting the surfaces' gloss", len(spaced_sources(capture, GlossSettings().frames)))
        advance = bar(f"augmenting ({method}, {quality})", len(orbit))

        def keep(result) -> None:
            if result.index == shown:
                kept["result"] = result
            advance()

        stored = read_reconstruction(out / "reconstruction")
        figures, augmenter = augment_capture(stored, obj, settings, out / "augmented", orbit,
                                             capture, on_frame=keep, on_gloss_frame=gloss_frame)
    truth = office.truth
    with timer.step("ground truth frame"):
        frame_truth = augmentation_truth(scene, base_dir, camera, truth.poses[shown], RenderSettings(spp=spp, seed=1),
                                         MobileDevice(camera, truth.settings), truth.states[shown])
    result = kept["result"]
    errors = augmentation_errors(result.delta, result.augmented_reference, frame_truth, truth.states[0].gains())
    captured = capture[[source.index for source in capture.sources].index(shown)].colour_ldr
    write_image(out / "side_by_side.png", np.concatenate([captured, result.augmented, frame_truth.augmented_ldr], 1))
    write_image(out / "difference.png", difference_picture(result))
    write_image(out / "reflectance.png", np.nan_to_num(result.reflectance))
    elapsed = time.perf_counter() - start
    console.print(augmenter.timer.table(f"augmentation per frame, {method} {quality} (thesis table 7.2)"))
    steps = "\n".join(f"| {k} | {v:.1f} |" for k, v in figures["steps_ms"].items())
    stages = "\n".join(f"| {k} | {v / 1e3:.1f} |" for k, v in timer.medians_ms().items())
    recovered = ", ".join(f"{light.gain:.2f} at {', '.join(f'{v:.1f}' for v in light.centre)} m"
                          for light in augmenter.recovery.lights) or "none was found"
    fitted = augmenter.gloss.to_json() if augmenter.gloss is not None else None
    gloss = ("none fitted" if fitted is None else f"{fitted['glossy_cells']} of {fitted['cells']} surface cells "
             f"glossy, median k_s {fitted['median_specular']:.3f}")
    (out / "report.md").write_text(
        f"# arlight demo\n\nBackend `{backend.variant()}`. The built-in office, simulated with a mobile RGB-D "
        f"camera (auto exposure and white balance): {scan_frames} frames scanning the room, {orbit_frames} "
        f"orbiting the table, {size[0]}x{size[1]}. The capture gave {len(reconstruction.pipeline.grid)} "
        f"environment samples; the Bunny was inserted with `{method}` at quality `{quality}` into the orbit frames "
        f"(`augmented/frames`, `augmented/augmented.mp4`). Total {elapsed:.0f} s.\n\n"
        f"Frame {shown}, left to right: as captured, augmented, and as the camera would have seen a real Bunny "
        f"(path traced, {spp} spp).\n\n![side by side](side_by_side.png)\n\n"
        f"Errors against that truth: difference image {errors['delta_rel_rmse']:.0%} relative RMSE where the "
        f"Bunny changes the room ({errors['changed_pixels']} pixels), the Bunny itself "
        f"{errors['object_rel_rmse']:.0%}. The room's lights saturate the camera: "
        f"{stored.cloud.clipped_share():.0%} of the captured light is only a lower bound (`clipped` in "
        "`points.ply`): the point cloud underestimates the lights, which would leave the Bunny too dark and the "
        "reflectance of the surfaces they light too high (thesis section 7.6.5). The augmentation scaled each "
        f"clipped light by the gain the room's shading asks for ({recovered}), and fitted the surfaces' gloss to "
        f"how their colour changes with the view ({gloss}), so that the Bunny shows in the glossy table top.\n\n"
        "Difference image |L_r+v - L_r| (white = four times the frame's mean) and estimated reflectance:\n\n"
        "![difference](difference.png) ![reflectance](reflectance.png)\n\n"
        f"## Per frame ({figures['frame_ms']:.0f} ms, {figures['hz']:.1f} Hz)\n\n| step | ms |\n|---|---|\n{steps}\n\n"
        f"## Stages of this run\n\n| stage | s |\n|---|---|\n{stages}\n")
    console.print(f"frame {shown}: difference image {errors['delta_rel_rmse']:.0%}, Bunny {errors['object_rel_rmse']:.0%} "
                  f"relative RMSE against the truth; wrote {out / 'report.md'} in {elapsed:.0f} s")
