"""Resolving a DNFI source given on the command line: a rig recording folder, or a scene whose
fisheye rig is simulated first (renders are cached)."""

from __future__ import annotations

from enum import Enum
from pathlib import Path

from rich.console import Console

from arlight.cli.progress import progress_bar
from arlight.dnfi.server.recording import RigRecording, read_rig
from arlight.world.builtin_scenes import open_scene
from arlight.world.fisheye_rig import DynamicLight, simulate_fisheye_rig
from arlight.world.renderer import RenderSettings
from arlight.world.scene import Scene


class Dynamic(str, Enum):
    """A light that switches on halfway through, or moves, in a simulated rig."""

    none = "none"
    switch = "switch"
    move = "move"


def dynamic_light(scene: Scene, dynamic: Dynamic, frames: int, light: str = "") -> DynamicLight | None:
    """The light change a simulated rig shows (None for ``none``): ``light``, or the scene's first
    emitter, switched on or moving from frame ``frames // 2``. KeyError for an unknown light."""
    if dynamic is Dynamic.none:
        return None
    name = light or scene.emitters[0].name
    scene.emitter(name)
    return DynamicLight(name, dynamic.value, frame=frames // 2)


def rig_from_source(console: Console, source: str, work: Path, frames: int, resolution: int, spp: int,
                    dynamic: Dynamic = Dynamic.none, light: str = "") -> RigRecording:
    """The recording at ``source`` (a folder with rig.json), or one simulated into ``work/rig``
    from the scene ``source``. Raises SceneError / RecordingError / KeyError on bad input."""
    folder = Path(source)
    if not (folder / "rig.json").is_file():
        scene, base_dir = open_scene(source)
        folder = work / "rig"
        change = dynamic_light(scene, dynamic, frames, light)
        with progress_bar(console, f"simulating the {scene.name} rig", frames) as advance:
            simulate_fisheye_rig(scene, base_dir, folder, frames, resolution, render=RenderSettings(spp=spp),
                                 dynamic=change, on_frame=advance)
    return read_rig(folder)
