"""``arlight demo``: the main job on the built-in default scene.

The natural-environment pipeline (capture, reconstruction, augmentation) is not built yet, so
the demo runs what exists: differential rendering of a virtual object into Mitsuba's Cornell
box. A noisy path-traced image stands in for the camera photo L_c; L_r and L_{r+v} are rendered
with the same seed (correlated sampling) and composed by thesis eq. 4.4.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import trimesh
import typer
from rich.console import Console

from arlight.core import backend
from arlight.core.colour import linear_to_srgb
from arlight.core.composition import differential_compose
from arlight.core.image_io import write_image
from arlight.core.mesh import TriangleMesh, load_mesh
from arlight.core.shared_data import shared_data
from arlight.core.timing import StepTimer


def _virtual_object() -> tuple[TriangleMesh, str]:
    bunny = shared_data("meshes/bun_zipper_res2.ply")
    if bunny is not None:
        return load_mesh(bunny), "Stanford Bunny"
    return TriangleMesh.from_trimesh(trimesh.creation.icosphere(subdivisions=3)), "built-in sphere"


def _render(mi, scene_dict: dict, spp: int, seed: int) -> np.ndarray:
    image = mi.render(mi.load_dict(scene_dict), spp=spp, seed=seed)
    return np.asarray(image, np.float32)


def demo(
    out: Path = typer.Option(Path("out/demo"), help="Folder for the pictures and the report."),
    resolution: int = typer.Option(256, help="Image width and height in pixels."),
    spp: int = typer.Option(64, help="Samples per pixel of each simulation."),
) -> None:
    """Run the main job on the built-in default scene and write pictures and a report."""
    console = Console()
    console.print("[bold]arlight demo[/bold]: differential rendering in the Cornell box "
                  "(the NEI capture/augment pipeline is not built yet; this runs what exists)")
    try:
        mi = backend.mitsuba()
    except backend.BackendError as error:
        console.print(f"[red]backend unavailable:[/red] {error}")
        raise typer.Exit(1) from error
    console.print(f"backend: {backend.variant()}")
    timer = StepTimer()
    mesh, name = _virtual_object()
    placed = mesh.placed(position=(-0.4, -1.0, 0.35), scale=0.7 / float(np.ptp(mesh.bounds[:, 1])), rotate_y_deg=20)

    base = mi.cornell_box()
    base["sensor"]["film"]["width"] = base["sensor"]["film"]["height"] = resolution
    virtual = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.75, 0.72, 0.65]}}
    with_object = dict(base, virtual=placed.to_mitsuba("virtual", mi.load_dict(virtual)))
    mask_scene = {"type": "scene", "sensor": base["sensor"], "virtual": placed.to_mitsuba("virtual"),
                  "integrator": {"type": "aov", "aovs": "d:depth"}}

    start = time.perf_counter()
    with timer.step("camera image (stand-in photo)"):
        camera = _render(mi, base, spp, seed=1)
    with timer.step("L_r (without object)"):
        without = _render(mi, base, spp, seed=0)
    with timer.step("L_r+v (with object)"):
        with_obj = _render(mi, with_object, spp, seed=0)
    with timer.step("object mask"):
        mask = (_render(mi, mask_scene, 1, seed=0)[..., 0] > 0).astype(np.float32)
    with timer.step("compose"):
        augmented = differential_compose(camera, with_obj, without, mask)
    with timer.step("write"):
        out.mkdir(parents=True, exist_ok=True)
        pictures = {"camera": camera, "without_object": without, "with_object": with_obj,
                    "difference_x4": np.abs(with_obj - without) * 4, "augmented": augmented}
        for key, image in pictures.items():
            write_image(out / f"{key}.png", linear_to_srgb(np.clip(image, 0, 1)))
        write_image(out / "mask.png", mask)
        write_image(out / "augmented.exr", augmented)
    elapsed = time.perf_counter() - start
    console.print(timer.table(f"demo steps ({resolution}x{resolution}, {spp} spp, {name})"))
    report = out / "report.md"
    rows = "\n".join(f"| {k} | {v:.1f} |" for k, v in timer.medians_ms().items())
    report.write_text(
        f"# arlight demo\n\nBackend `{backend.variant()}`, {resolution}x{resolution}, {spp} spp, "
        f"virtual object: {name}. Total {elapsed:.2f} s.\n\n"
        "Differential rendering (thesis eq. 4.4): augmented = camera + (L_r+v - L_r) outside the mask, "
        "L_r+v inside.\n\n| step | ms |\n|---|---|\n" + rows + "\n\n"
        + "".join(f"![{k}]({k}.png) " for k in pictures) + "\n"
    )
    console.print(f"wrote {len(pictures) + 2} pictures and {report} in {elapsed:.1f} s")
