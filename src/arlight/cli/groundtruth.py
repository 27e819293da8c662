"""``arlight groundtruth CAPTURE``: path-traced augmentation truth for frames of a simulated capture."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer
from rich.console import Console

from arlight.capture import CaptureError, open_capture
from arlight.cli.options import indices, vector3, writable_folder
from arlight.cli.progress import progress_bar
from arlight.core.colour import linear_to_srgb
from arlight.core.image_io import write_image
from arlight.world.groundtruth import VIRTUAL_MATERIAL, augmentation_truth, with_virtual_objects
from arlight.world.mobile_capture import SimulationTruth
from arlight.world.mobile_device import MobileDevice
from arlight.world.renderer import RenderSettings
from arlight.world.scene import SceneError, VirtualObject, parse_scene


def groundtruth(
    capture: Path = typer.Argument(..., help="A capture written by `arlight simulate --device mobile`."),
    object: str = typer.Option(..., "--object", help="Mesh file (OBJ, PLY, glTF), shared:REL, or builtin:object."),
    at: str = typer.Option(..., "--at", help="X,Y,Z of the mesh's bottom centre, metres."),
    scale: float = typer.Option(1.0, "--scale", help="Scale of the mesh."),
    rotate_y: float = typer.Option(0.0, "--rotate-y", help="Rotation about +y, degrees."),
    frames: str = typer.Option("0", "--frames", help="Frame numbers, e.g. 0,10,20-22."),
    out: Path = typer.Option(..., "--out", help="Output folder."),
    spp: int = typer.Option(256, min=2, help="Samples per pixel of each of the two renders."),
) -> None:
    """Render L_r, L_r+v, the object mask, the difference and the augmented frame for each frame."""
    console = Console()
    writable_folder(out)
    try:
        cap = open_capture(capture)
        truth = SimulationTruth.read(capture)
        scene = parse_scene(truth.scene, f"{capture}/truth/truth.json")
        scene = with_virtual_objects(scene, [VirtualObject(name="virtual", mesh=object, material=VIRTUAL_MATERIAL,
                                                           position=vector3(at), scale=scale, rotate_y_deg=rotate_y)])
        wanted = indices(frames)
        if max(wanted) >= len(truth.states):
            raise CaptureError(f"{capture}: has {len(truth.states)} frames, asked for frame {max(wanted)}")
    except (CaptureError, SceneError, FileNotFoundError) as error:
        console.print(f"[red]error:[/red] {error}")
        raise typer.Exit(1) from error
    device = MobileDevice(cap.camera, truth.settings)
    reports = {}
    with progress_bar(console, "path tracing ground truth", len(wanted)) as advance:
        for index in wanted:
            result = augmentation_truth(scene, truth.scene_base_dir, cap.camera, truth.poses[index],
                                        RenderSettings(spp=spp, seed=index), device, truth.states[index])
            folder = out / f"{index:06d}"
            write_image(folder / "without.exr", result.without.radiance)
            write_image(folder / "with.exr", result.with_object.radiance)
            write_image(folder / "delta.exr", result.delta)
            write_image(folder / "delta_noise.exr", result.delta_noise)
            write_image(folder / "mask.png", result.mask)
            write_image(folder / "augmented.png", result.augmented_ldr)
            exposure = truth.states[index].exposure
            write_image(folder / "delta_abs_x4.png", linear_to_srgb(np.clip(np.abs(result.delta) * exposure * 4, 0, 1)))
            reports[index] = result.report()
            (folder / "report.json").write_text(json.dumps(reports[index], indent=1))
            advance()
    for index, report in reports.items():
        console.print(f"frame {index}: object {report['object_pixels']} px, changed {report['changed_pixels']} px, "
                      f"relative noise L_r {report['relative_noise_without']:.1%}, "
                      f"delta {report['relative_noise_delta']:.1%}")
