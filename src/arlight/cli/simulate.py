"""``arlight simulate SCENE``: simulated captures of a synthetic scene (mobile RGB-D or fisheye rig)."""

from __future__ import annotations

import time
from enum import Enum
from pathlib import Path

import typer
from rich.console import Console

from arlight.cli.options import resolution as parse_resolution
from arlight.cli.options import writable_folder
from arlight.cli.progress import progress_bar
from arlight.cli.rig_source import Dynamic, dynamic_light
from arlight.world.builtin_scenes import open_scene
from arlight.world.fisheye_rig import simulate_fisheye_rig
from arlight.world.mobile_capture import pinhole_for, simulate_mobile_capture
from arlight.world.mobile_device import DeviceSettings
from arlight.world.renderer import RenderSettings
from arlight.world.scene import SceneError
from arlight.world.trajectory import default_orbit


class Device(str, Enum):
    mobile = "mobile"
    fisheye = "fisheye"


class Depth(str, Enum):
    dense = "dense"
    sparse = "sparse"


def simulate(
    scene: str = typer.Argument(..., help="A built-in scene (cornell, office) or a TOML scene file."),
    out: Path = typer.Option(..., "--out", help="Output folder."),
    frames: int = typer.Option(60, min=1, help="Frames (mobile) or time steps (fisheye)."),
    resolution: str = typer.Option("320x240", help="WIDTHxHEIGHT (fisheye: WIDTH is the square size)."),
    spp: int = typer.Option(16, min=1, help="Path-tracing samples per pixel."),
    device: Device = typer.Option(Device.mobile, help="mobile: handheld RGB-D camera; fisheye: static HDR rig."),
    depth: Depth = typer.Option(Depth.dense, help="Mobile depth: dense, or sparse Tango-like samples."),
    cameras: int = typer.Option(4, min=1, max=8, help="Fisheye cameras in the rig."),
    dynamic: Dynamic = typer.Option(Dynamic.none, help="Fisheye: switch a light on, or move it, over time."),
    light: str = typer.Option("", help="Emitter for --dynamic (default: the scene's first)."),
    seed: int = typer.Option(0, help="Seed of the path, the device and the renders."),
) -> None:
    """Render a simulated capture of SCENE and write it with its ground truth."""
    console = Console()
    writable_folder(out)
    try:
        description, base_dir = open_scene(scene)
        width, height = parse_resolution(resolution)
        start = time.perf_counter()
        render = RenderSettings(spp=spp, seed=seed)
        if device is Device.mobile:
            poses = default_orbit(description, seed).poses(frames)
            camera = pinhole_for(width, height, description.view.fov_y_deg)
            with progress_bar(console, f"simulating {description.name} (mobile)", frames) as advance:
                index = simulate_mobile_capture(description, base_dir, out, poses, camera, render,
                                                DeviceSettings(depth=depth.value, seed=seed), on_frame=advance)
        else:
            change = dynamic_light(description, dynamic, frames, light)
            with progress_bar(console, f"simulating {description.name} (fisheye rig)", frames) as advance:
                index = simulate_fisheye_rig(description, base_dir, out, frames, width, cameras, render=render,
                                             dynamic=change, on_frame=advance)
    except (SceneError, KeyError) as error:
        console.print(f"[red]error:[/red] {error}")
        raise typer.Exit(1) from error
    console.print(f"wrote {index} in {time.perf_counter() - start:.1f} s")
