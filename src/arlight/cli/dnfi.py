"""``arlight dnfi ...``: the distributed near-field illumination server (and, later, client)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

from arlight.cli.progress import progress_bar
from arlight.cli.rig_source import Dynamic, rig_from_source
from arlight.dnfi.extraction import STREAM, extract
from arlight.dnfi.recording import RecordingError
from arlight.dnfi.server import ServerSettings
from arlight.dnfi.vals import ValSettings
from arlight.world.scene import SceneError

app = typer.Typer(no_args_is_help=True, help="Distributed near-field illumination.")


@app.command("extract")
def extract_command(
    source: str = typer.Argument(..., help="A scene (cornell, office, a TOML file) or a rig folder with rig.json."),
    out: Path = typer.Option(..., "--out", help="Output folder (models.arlm, timing.json)."),
    frames: int = typer.Option(4, min=1, help="Time steps to simulate (scenes only)."),
    resolution: int = typer.Option(512, help="Fisheye image size to simulate (scenes only)."),
    spp: int = typer.Option(32, help="Samples per pixel of the simulated frames."),
    dynamic: Dynamic = typer.Option(Dynamic.none, help="Simulate a light switching on or moving."),
    atlas: int = typer.Option(1024, help="Atlas texels per side."),
    vals: int = typer.Option(16, min=1, max=4096, help="Virtual area lights."),
    tau: float = typer.Option(0.9, min=0.01, max=1.0, help="Fraction of the light that is direct."),
) -> None:
    """Extract the light model (VALs and SH) of every time step and write the stream."""
    console = Console()
    try:
        recording = rig_from_source(console, source, out, frames, resolution, spp, dynamic)
        settings = ServerSettings(atlas=atlas, tau=tau, vals=ValSettings(clusters=vals))
        with progress_bar(console, "extracting light models", len(recording.frames)) as advance:
            models, server = extract(recording, out, settings, on_frame=advance)
    except (SceneError, RecordingError, KeyError) as error:
        console.print(f"[red]error:[/red] {error}")
        raise typer.Exit(1) from error
    console.print(server.timer.table("server (thesis table 5.1)"))
    console.print(f"{len(models)} light models, {models[-1].count} VALs, {len(models[-1].sh)} SH sets; "
                  f"wrote {out / STREAM}")
