"""``arlight capture-info INPUT``: what a capture holds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from arlight.capture import FORMATS, CaptureError, open_capture
from arlight.capture.frame import path_length


def capture_info(
    input: Path = typer.Argument(..., help="Capture folder (or transforms.json / capture.json)."),
    format: str = typer.Option("auto", help=f"auto, or one of {', '.join(FORMATS)}."),
) -> None:
    """Report format, frame count, resolution, intrinsics, depth coverage and camera path length.

    Every frame is decoded once, so corrupt frames are found and counted.
    """
    console = Console()
    try:
        capture = open_capture(input, format)
        coverage, depth_frames = [], 0
        with Progress(console=console, transient=True) as progress:
            task = progress.add_task("reading frames", total=len(capture))
            for frame in capture.frames(on_frame=lambda: progress.advance(task)):
                coverage.append(frame.depth_coverage())
                depth_frames += frame.has_depth
    except CaptureError as error:
        console.print(f"[red]error:[/red] {error}")
        raise typer.Exit(1) from error
    poses, _ = capture.poses()
    camera = capture.camera
    table = Table(show_header=False, title=str(input))
    rows = [
        ("format", capture.format),
        ("frames", f"{len(capture)} listed, {len(capture) - len(capture.skipped)} readable"),
        ("resolution", f"{camera.width}x{camera.height}"),
        ("intrinsics", f"fx={camera.fx:g} fy={camera.fy:g} cx={camera.cx:g} cy={camera.cy:g}"
                       + (f" distortion={camera.distortion}" if camera.is_distorted else "")),
        ("depth", f"{depth_frames} frames with depth, mean coverage {np.mean(coverage):.1%}"),
        ("camera path", f"{path_length(poses):.2f} m"),
    ]
    for key, value in rows:
        table.add_row(key, value)
    console.print(table)
    for note in capture.notes[:5]:
        console.print(f"[yellow]note:[/yellow] {note}")
    if len(capture.notes) > 5:
        console.print(f"[yellow]note:[/yellow] {len(capture.notes) - 5} more left out while indexing")
    if capture.skipped:
        console.print(f"[yellow]{capture.skipped_summary()}[/yellow]")
