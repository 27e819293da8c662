"""``arlight demo``: the main job on the built-in default scene (the office).

The natural-environment pipeline (colour compensation, reconstruction, augmentation by Monte
Carlo sampling) is not built yet, so the demo runs what exists, end to end on synthetic truth:

1. simulate a short handheld capture of the office with the mobile RGB-D device (cached);
2. path-trace the ground truth of the scene's virtual Bunny in one frame: L_r and L_{r+v} with
   the same seeds, the object mask and the difference;
3. compose: the captured frame, mapped to radiance with the device's true exposure and white
   balance, plus the difference (thesis eq. 4.4), mapped back into the camera's colours;
4. compare with the frame the camera would have captured had the Bunny been real.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer
from rich.console import Console

from arlight.capture import open_capture
from arlight.cli.progress import progress_bar
from arlight.core import backend
from arlight.core.colour import linear_to_srgb
from arlight.core.composition import differential_compose
from arlight.core.image_io import write_image
from arlight.core.timing import StepTimer
from arlight.world.builtin_scenes import builtin_scene
from arlight.world.groundtruth import augmentation_truth
from arlight.world.mobile_capture import SimulationTruth, pinhole_for, simulate_mobile_capture
from arlight.world.mobile_device import DeviceSettings, MobileDevice
from arlight.world.renderer import RenderSettings
from arlight.world.trajectory import default_orbit


def demo(
    out: Path = typer.Option(Path("out/demo"), help="Folder for the capture, pictures and report."),
    frames: int = typer.Option(8, min=2, help="Frames of the simulated capture."),
    resolution: int = typer.Option(320, help="Image width (height is 3/4 of it)."),
    spp: int = typer.Option(64, help="Samples per pixel of the ground-truth renders."),
) -> None:
    """Run the main job on the built-in office scene and write pictures and a report."""
    console = Console()
    console.print("[bold]arlight demo[/bold] on the built-in office. The NEI capture and augmentation pipeline "
                  "is not built yet: this runs the synthetic world and differential composition against truth.")
    try:
        console.print(f"backend: {backend.variant()}")
    except backend.BackendError as error:
        console.print(f"[red]backend unavailable:[/red] {error}")
        raise typer.Exit(1) from error
    timer = StepTimer()
    start = time.perf_counter()
    scene, base_dir = builtin_scene("office")
    width, height = resolution, resolution * 3 // 4
    camera = pinhole_for(width, height, scene.view.fov_y_deg)
    capture_dir = out / "capture"
    with timer.step("simulate capture"), progress_bar(console, "simulating the office", frames) as advance:
        simulate_mobile_capture(scene, base_dir, capture_dir, default_orbit(scene).poses(frames), camera,
                                RenderSettings(spp=16), DeviceSettings(), on_frame=advance)
    truth = SimulationTruth.read(capture_dir)
    index = frames // 2
    frame = open_capture(capture_dir)[index]
    device = MobileDevice(camera, truth.settings)
    state = truth.states[index]
    with timer.step("ground truth L_r, L_r+v"):
        result = augmentation_truth(scene, base_dir, camera, truth.poses[index], RenderSettings(spp=spp, seed=1),
                                    device, state)
    with timer.step("differential composition"):
        camera_radiance = device.to_radiance(frame.colour_ldr, state)
        augmented = differential_compose(camera_radiance, result.with_object.radiance, result.without.radiance,
                                         result.mask)
        augmented_ldr, _ = device.capture_colour(augmented, state, noise=False)
    error = float(np.sqrt(np.mean((augmented_ldr - result.augmented_ldr) ** 2)))
    with timer.step("write"):
        pictures = {
            "captured": frame.colour_ldr, "augmented": augmented_ldr, "truth_augmented": result.augmented_ldr,
            "mask": result.mask,
            "difference_x4": linear_to_srgb(np.clip(np.abs(result.delta) * state.exposure * 4, 0, 1)),
        }
        for key, image in pictures.items():
            write_image(out / f"{key}.png", image)
        write_image(out / "side_by_side.png", np.concatenate([frame.colour_ldr, augmented_ldr,
                                                              result.augmented_ldr], axis=1))
    elapsed = time.perf_counter() - start
    console.print(timer.table(f"demo steps ({width}x{height}, frame {index} of {frames})"))
    report = out / "report.md"
    rows = "\n".join(f"| {k} | {v:.0f} |" for k, v in timer.medians_ms().items())
    report.write_text(
        f"# arlight demo\n\nBackend `{backend.variant()}`; office scene, {frames} simulated frames at "
        f"{width}x{height}; ground truth at {spp} spp. Total {elapsed:.1f} s.\n\n"
        "Left to right: the captured frame, our augmentation (captured frame in radiance + L_r+v - L_r, "
        "thesis eq. 4.4, mapped back through the device), and the frame the camera would have captured "
        f"with a real Bunny. RMSE of our 8-bit frame against it: {error:.4f}.\n\n"
        "![side by side](side_by_side.png)\n\n| step | ms |\n|---|---|\n" + rows + "\n"
    )
    console.print(f"RMSE against the truth-augmented frame: {error:.4f}")
    console.print(f"wrote {len(pictures) + 1} pictures, the capture and {report} in {elapsed:.1f} s")
