"""``arlight dnfi ...``: the distributed near-field illumination server and client."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer
from rich.console import Console

from arlight.cli.options import resolution as parse_resolution
from arlight.cli.options import writable_folder
from arlight.cli.progress import progress_bar
from arlight.cli.rig_source import Dynamic, rig_from_source
from arlight.cli.settings_options import settings_options
from arlight.core.colour import linear_to_srgb, luminance
from arlight.core.image_io import write_image
from arlight.core.materials import MATERIAL_KINDS, ObjectMaterial
from arlight.dnfi.client.culling import STRATEGIES
from arlight.dnfi.client.renderer import CLIENT_STEPS, ClientRenderer, ClientSettings
from arlight.dnfi.server.calibration import CalibrationError, calibrate, checker_centres, stack_entries
from arlight.dnfi.server.extraction import STREAM, extract, read_stream
from arlight.dnfi.server.pipeline import ServerSettings
from arlight.dnfi.server.recording import RecordingError
from arlight.dnfi.server.vals import ValSettings
from arlight.eval.simulated_client import simulated_client
from arlight.world.builtin_scenes import open_scene
from arlight.world.mobile_capture import pinhole_for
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
    writable_folder(out)
    try:
        recording = rig_from_source(console, source, out, frames, resolution, spp, dynamic)
        settings = ServerSettings(atlas=atlas, tau=tau, vals=ValSettings(clusters=vals))
        with progress_bar(console, "extracting light models", len(recording.frames)) as advance:
            models, server = extract(recording, out, settings, on_frame=advance)
    except (SceneError, RecordingError, KeyError, ValueError) as error:
        console.print(f"[red]error:[/red] {error}")
        raise typer.Exit(1) from error
    console.print(server.timer.table("server (thesis table 5.1)"))
    if recording.skipped:
        console.print(f"[yellow]note:[/yellow] {len(recording.skipped)} frames skipped; first: {recording.skipped[0][2]} "
                      f"(all listed in {out / 'timing.json'})")
    console.print(f"{len(models)} light models, {models[-1].count} VALs, {len(models[-1].sh)} SH sets; "
                  f"wrote {out / STREAM}")


def _point(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError as error:
        raise typer.BadParameter(f"{text!r} is not X,Y") from error
    return x, y


@app.command("calibrate")
def calibrate_command(
    stack: Path = typer.Argument(..., help="An HDRShop-style exposure list, or a folder of JPEGs with EXIF exposure times."),
    first: str = typer.Option(..., "--first", help="Pixel X,Y of the ColorChecker's first patch (dark skin)."),
    last: str = typer.Option(..., "--last", help="Pixel X,Y of its 24th patch (black)."),
    out: Path = typer.Option(..., "--out", help="Calibration file to write (JSON)."),
    hdr: Path | None = typer.Option(None, "--hdr", help="Also write the merged HDR image (EXR)."),
) -> None:
    """Photometric calibration of a server camera (thesis 5.1.1): response curve from an exposure
    stack, 3x3 colour matrix from a ColorChecker in view. Name the file as a camera's
    ``calibration`` in rig.json and its frames are colour corrected (docs/light-model.md)."""
    console = Console()
    try:
        entries = stack_entries(stack)
        calibration, merged = calibrate(entries, checker_centres(_point(first), _point(last)))
    except (CalibrationError, OSError) as error:
        console.print(f"[red]error:[/red] {error}")
        raise typer.Exit(1) from error
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(calibration.to_json(), indent=1))
    if hdr is not None:
        write_image(hdr, merged)
    console.print(f"{len(entries)} exposures; colour matrix rows "
                  + "; ".join(" ".join(f"{v:.3f}" for v in row) for row in calibration.colour_matrix)
                  + f"; median patch error {calibration.error:.1%} of white; wrote {out}")


def camera_path(path: Path | None, renderer: ClientRenderer, frames: int) -> np.ndarray:
    """Poses (K, 4, 4) from a JSON file (a list of 4x4 world_from_camera matrices, OpenCV axes)
    or, without one, the approach of thesis figure 6.9 from the scene's viewpoint."""
    if path is not None:
        try:
            poses = np.asarray(json.loads(Path(path).read_text()), np.float64)
        except (OSError, ValueError) as error:
            raise ValueError(f"{path}: cannot read a camera path ({error})") from error
        if poses.ndim != 3 or poses.shape[1:] != (4, 4):
            raise ValueError(f"{path}: a camera path is a list of 4x4 matrices, got shape {poses.shape}")
        return poses
    return renderer.approach(frames)


@app.command("render")
@settings_options(ClientSettings, ("culling", "tile", "alpha"))
def render_command(
    model: Path = typer.Argument(..., help="A LightModel stream (models.arlm from `arlight dnfi extract`)."),
    scene: str = typer.Option("cornell", help="The scene the model was extracted from (built-in name or TOML)."),
    camera_path_file: Path = typer.Option(None, "--camera-path", help="JSON list of 4x4 camera poses."),
    frames: int = typer.Option(8, min=1, help="Frames of the default approach animation."),
    resolution: str = typer.Option("960x540", help="Client image WIDTHxHEIGHT."),
    material: str = typer.Option("lambert", help="Virtual objects' material: lambert, phong, metal or glass (thesis 5.4.6)."),
    out: Path = typer.Option(..., "--out", help="Output folder (frames/, timing.json)."),
    overrides: dict | None = None,
) -> None:
    """Render a client's augmented frames from a LightModel stream."""
    console = Console()
    writable_folder(out)
    culling, tile, alpha = overrides["culling"], overrides["tile"], overrides["alpha"]
    try:
        if culling not in STRATEGIES:
            raise typer.BadParameter(f"{culling!r}: use {', '.join(STRATEGIES)}", param_hint="--culling")
        models = list(read_stream(model))
        if not models:
            raise ValueError(f"{model}: holds no light model")
        world, base_dir = open_scene(scene)
        width, height = parse_resolution(resolution)
        camera = pinhole_for(width, height, world.view.fov_y_deg)
        if material not in MATERIAL_KINDS:
            raise typer.BadParameter(f"{material!r}: use {', '.join(MATERIAL_KINDS)}", param_hint="--material")
        room, images = simulated_client(world, base_dir)
        renderer = ClientRenderer(room, images, camera, ClientSettings(material=ObjectMaterial(material), **overrides))
        poses = camera_path(camera_path_file, renderer, frames)
        report = []
        with progress_bar(console, f"rendering ({culling} culling)", len(poses)) as advance:
            for index, pose in enumerate(poses):
                light_model = models[min(index, len(models) - 1)]
                frame = renderer.render(light_model, pose)
                exposure = 0.18 / max(float(luminance(frame.background).mean()), 1e-6)
                write_image(out / "frames" / f"{index:06d}.exr", frame.shaded.radiance)
                write_image(out / "frames" / f"{index:06d}.png",
                            linear_to_srgb(np.clip(frame.shaded.radiance * exposure, 0.0, 1.0)))
                report.append({"frame": index, "coverage": frame.gbuffer.coverage,
                               "evaluated": frame.shaded.evaluated, "visibility_tests": frame.shaded.visibility_tests})
                advance()
    except (ValueError, OSError, SceneError) as error:
        console.print(f"[red]error:[/red] {error}")
        raise typer.Exit(1) from error
    medians = renderer.timer.medians_ms()
    steps = {k: medians[k] for k in (*CLIENT_STEPS, "transparent") if k in medians}
    (out / "timing.json").write_text(json.dumps({
        "steps_ms": steps, "frame_ms": sum(steps.values()), "alpha": alpha, "material": material,
        "culling": culling, "tile": tile, "resolution": [width, height], "lights": models[-1].count,
        "frames": report}, indent=1))
    console.print(renderer.timer.table(f"client, {culling} culling"))
    console.print(f"wrote {len(poses)} frames to {out / 'frames'} and {out / 'timing.json'}")
