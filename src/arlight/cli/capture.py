"""``arlight capture INPUT --out RECON``: colour compensation, normals and the HDR point cloud."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

from arlight.capture import FORMATS, CaptureError, open_capture
from arlight.cli.options import resolution as parse_resolution
from arlight.cli.options import writable_folder
from arlight.cli.progress import progress_bar
from arlight.nei.acquisition.pipeline import AcquisitionSettings
from arlight.nei.acquisition.reconstruction import corrected_frame_writer, reconstruct, write_reconstruction

FEW_SAMPLES = 10_000
"""Fewer environment samples than this light a virtual object too coarsely to trust (a warning)."""


def capture(
    input: Path = typer.Argument(..., help="Capture folder (or transforms.json / capture.json)."),
    out: Path = typer.Option(..., "--out", help="Reconstruction folder."),
    format: str = typer.Option("auto", help=f"auto, or one of {', '.join(FORMATS)}."),
    gbuffer: str = typer.Option("native", "--resolution", "--gbuffer",
                                help="G-buffer WIDTHxHEIGHT, which `arlight augment` renders at too; native: the "
                                "camera's own (lower it for speed, e.g. 320x240)."),
    corrected: bool = typer.Option(False, help="Also write the compensated HDR frames (EXR)."),
) -> None:
    """Run the acquisition pipeline over INPUT and write points.ply, compensation.json, timing.json."""
    console = Console()
    writable_folder(out)
    try:
        cap = open_capture(input, format)
        size = (cap.camera.width, cap.camera.height) if gbuffer in ("native", "auto") else parse_resolution(gbuffer)
        settings = AcquisitionSettings(gbuffer=size)
        with progress_bar(console, "capturing the environment", len(cap)) as advance:
            result = reconstruct(cap, settings, on_frame=advance,
                                 on_result=corrected_frame_writer(out) if corrected else None)
        cloud = write_reconstruction(result, out, cap)
    except (CaptureError, OSError) as error:
        console.print(f"[red]error:[/red] {error}")
        raise typer.Exit(1) from error
    console.print(result.timer.table("acquisition (thesis table 7.1)"))
    statuses = [r.compensation.status for r in result.results]
    samples = len(result.pipeline.grid)
    if samples < FEW_SAMPLES:
        depth = sum(result.depth_frames)
        console.print(f"[yellow]warning:[/yellow] only {samples} environment samples ({depth} of "
                      f"{len(result.depth_frames)} frames had depth): too few to light a virtual object"
                      + ("; `arlight augment` will refuse this reconstruction" if samples == 0 else ""))
    console.print(f"{samples} environment samples; frames ok {statuses.count('ok')}, "
                  f"approximated {statuses.count('approximated')}, failed {statuses.count('failed')}; "
                  f"{cap.skipped_summary()}")
    note = cloud.clipping_note()
    if note:
        console.print(f"[yellow]note:[/yellow] {note} (`arlight augment` scales the lights among them by gains "
                      "fitted to the room's shading; --keep-clipped-lights keeps them as captured)")
    console.print(f"wrote {out / 'points.ply'}, {out / 'compensation.json'}, {out / 'timing.json'}")
