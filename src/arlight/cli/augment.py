"""``arlight augment RECON --object MESH --at X,Y,Z ...``: insert a virtual object into the frames
of a reconstructed capture (natural environment illumination, thesis chapter 7)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

from arlight.capture import CaptureError, open_capture
from arlight.cli.options import index_ranges, indices, vector3, writable_folder
from arlight.cli.progress import progress_bars
from arlight.cli.settings_options import settings_options
from arlight.core.materials import ObjectMaterial
from arlight.core.mesh import MeshError
from arlight.core.pointcloud_io import PointCloudError
from arlight.nei.acquisition.pipeline import AcquisitionSettings
from arlight.nei.augment.augmenter import METHODS, AugmentSettings
from arlight.nei.augment.outputs import ReconstructionError, read_reconstruction
from arlight.nei.augment.placement import choose_placement
from arlight.nei.augment.quality import PRESETS, preset
from arlight.nei.augment.run import augment_capture, requested_frames
from arlight.nei.lights.surface_gloss import GlossSettings, spaced_sources
from arlight.nei.object.virtual_object import VirtualObject
from arlight.world.mitsuba_scene import load_scene_mesh


@settings_options(AugmentSettings, ("method", "progressive", "light_samples", "object_light_samples",
                                    "recover_lights", "glossy_surfaces", "frame_depth", "denoise"))
def augment(
    recon: Path = typer.Argument(..., help="Reconstruction folder written by `arlight capture`."),
    object: str = typer.Option("shared:meshes/bun_zipper_res2.ply", "--object",
                               help="Mesh (OBJ, PLY, STL, glTF/GLB), shared:REL, or builtin:object."),
    at: str = typer.Option(None, "--at", help="X,Y,Z metres: where the bottom centre of the object goes."),
    place: str = typer.Option(None, "--place", help="auto: on the largest upward-facing surface the first frame "
                              "sees; FRAME:U,V: on the surface seen at pixel (U, V) of that frame, along its normal."),
    scale: float = typer.Option(1.0, min=1e-6, help="Uniform scale of the mesh."),
    rotate_y: float = typer.Option(0.0, "--rotate-y", help="Rotation about the object's up axis, degrees."),
    up: str = typer.Option(None, help="X,Y,Z: the capture's up direction (default: the format's gravity, or "
                           "found from the reconstruction's horizontal surfaces and the cameras)."),
    quality: str = typer.Option("med", help=f"Preset of thesis section 7.6.4: {', '.join(PRESETS)}."),
    material: str = typer.Option("lambert", help="Object material: lambert, phong or metal."),
    albedo: str = typer.Option("0.7,0.7,0.7", help="R,G,B diffuse albedo of the object."),
    frames: str = typer.Option("", help="Frame indices to augment, e.g. 0,5,10-20 (default: all)."),
    capture: Path = typer.Option(None, help="The capture's folder, if it moved since `arlight capture`."),
    out: Path = typer.Option(..., "--out", help="Output folder."),
    overrides: dict | None = None,
) -> None:
    """Write augmented PNG frames, an MP4, the difference images and the timing table."""
    console = Console()
    writable_folder(out)
    try:
        method = overrides["method"]
        if method not in METHODS:
            raise typer.BadParameter(f"{method!r}: use {', '.join(METHODS)}", param_hint="--method")
        try:
            chosen = preset(quality)
        except ValueError as error:
            raise typer.BadParameter(str(error), param_hint="--quality") from error
        stored = read_reconstruction(recon)
        if capture is not None:
            stored.capture = capture
        source = open_capture(stored.capture, stored.format)
        placement = choose_placement(stored.cloud, source, vector3(at) if at else None, place,
                                     vector3(up) if up else None)
        console.print(f"placed at {_xyz(placement.position)}, up {_xyz(placement.up)}, scale {scale:g} ({placement.how}; "
                      f"repeat with --at={_xyz(placement.position)} --up={_xyz(placement.up)})")
        mesh = load_scene_mesh(object, Path.cwd())
        obj = VirtualObject(mesh, placement.position, scale, rotate_y, ObjectMaterial(material, vector3(albedo)),
                            chosen.object_volume, placement.up)
        if obj.volume.boundary_edges:
            console.print(f"[yellow]note:[/yellow] {object} is not watertight ({obj.volume.boundary_edges} open "
                          f"edges); inside votes disagree for {obj.volume.disagreement:.1%} of its voxels")
        note = None if overrides["recover_lights"] else stored.cloud.clipping_note()
        if note:
            console.print(f"[yellow]note:[/yellow] {note}")
        settings = AugmentSettings(quality=chosen, acquisition=AcquisitionSettings(gbuffer=stored.gbuffer), **overrides)
        wanted = indices(frames) if frames else None
        present, missing = requested_frames(source, wanted)
        if missing:
            console.print(f"[yellow]note:[/yellow] {len(missing)} of the {len(wanted)} frames asked for are not in "
                          f"{stored.capture} ({index_ranges(missing)}); augmenting the other {len(present)}")
        with progress_bars(console) as bar:
            gloss_frame = bar("fitting the surfaces' gloss", len(spaced_sources(source, GlossSettings().frames)))
            advance = bar(f"augmenting ({method}, {quality})", len(present))
            figures, augmenter = augment_capture(stored, obj, settings, out, wanted, source,
                                                 on_frame=lambda _: advance(), on_gloss_frame=gloss_frame,
                                                 placement=placement.to_json(scale))
    except (CaptureError, ReconstructionError, PointCloudError, MeshError, ValueError) as error:
        console.print(f"[red]error:[/red] {error}")
        raise typer.Exit(1) from error
    for light in augmenter.recovery.lights:
        console.print(f"clipped light at {', '.join(f'{v:.2f}' for v in light.centre)} ({light.samples} points): "
                      f"radiance x {light.gain:.2f}, fitted to the room's shading")
    if augmenter.gloss is not None:
        fitted = augmenter.gloss.to_json()
        console.print(f"surface gloss from {fitted['frames']} frames: {fitted['glossy_cells']} of {fitted['cells']} "
                      f"surface cells glossy, median k_s {fitted['median_specular']:.3f}")
    console.print(augmenter.timer.table(f"augmentation, {method} {quality} (thesis table 7.2)"))
    console.print(f"{figures['frames']} frames, {figures['frame_ms']:.0f} ms a frame ({figures['hz']:.1f} Hz); "
                  f"wrote {out / 'frames'}, {out / 'difference'}, {out / 'augmented.mp4'}, {out / 'timing.json'}")


def _xyz(vector) -> str:
    return ",".join(f"{float(v):.4g}" for v in vector)
