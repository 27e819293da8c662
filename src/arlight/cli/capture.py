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


def capture(
    input: Path = typer.Argument(..., help="Capture folder (or transforms.json / capture.json)."),
    out: Path = typer.Option(..., "--out", help="Reconstruction folder."),
    format: str = typer.Option("auto", help=f"auto, or one of {', '.join(FORMATS)}."),
    gbuffer: str = typer.Option("auto", help="G-buffer WIDTHxHEIGHT; auto: 320 wide, the camera's aspect."),
    corrected: bool = typer.Option(False, help="Also write the compensated HDR frames (EXR)."),
) -> None:
    """Run the acquisition pipeline over INPUT and write points.ply, compensation.json, timing.json."""
    console = Console()
    writable_folder(out)
    try:
        cap = open_capture(input, format)
        size = (320, round(320 * cap.camera.height / cap.camera.width)) if gbuffer == "auto" else \
            parse_resolution(gbuffer)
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
    console.print(f"{len(result.pipeline.grid)} environment samples; frames ok {statuses.count('ok')}, "
                  f"approximated {statuses.count('approximated')}, failed {statuses.count('failed')}; "
                  f"{cap.skipped_summary()}")
    note = cloud.clipping_note()
    if note:
        console.print(f"[yellow]note:[/yellow] {note} (`arlight augment` scales the lights among them by gains "
                      "fitted to the room's shading; --keep-clipped-lights keeps them as captured)")
    console.print(f"wrote {out / 'points.ply'}, {out / 'compensation.json'}, {out / 'timing.json'}")
