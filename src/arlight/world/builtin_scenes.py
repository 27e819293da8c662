"""The scenes that ship with arlight (``cornell``, ``office``) and loading a scene by name or path."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from arlight.world.scene import Scene, SceneError, load_scene, parse_scene

BUILTIN = ("cornell", "office")


def builtin_scene(name: str) -> tuple[Scene, Path]:
    """A built-in scene and the folder its relative paths start from."""
    if name not in BUILTIN:
        raise SceneError(f"no built-in scene {name!r} (built-in: {', '.join(BUILTIN)})")
    resource = resources.files("arlight.world") / "builtin" / f"{name}.toml"
    return parse_scene(tomllib.loads(resource.read_text()), f"builtin:{name}"), Path(str(resource)).parent


def open_scene(name_or_path: str | Path) -> tuple[Scene, Path]:
    """A built-in scene by name, or a TOML scene file."""
    path = Path(name_or_path)
    if str(name_or_path) in BUILTIN or (not path.suffix and not path.exists()):
        return builtin_scene(str(name_or_path))
    return load_scene(path)
