"""Small synthetic scenes with analytic answers, built as scene dictionaries."""

from __future__ import annotations

from pathlib import Path

from arlight.world.scene import Scene, parse_scene

ROOM = (3.0, 2.5, 3.0)


def box_room(extra_shapes: list | None = None, emitters: list | None = None, virtual: list | None = None) -> Scene:
    """An empty closed room [0, 3] x [0, 2.5] x [0, 3] with six inward-facing white walls."""
    x, y, z = ROOM
    walls = [
        ("floor", (x / 2, 0, z / 2), (x, z), (0, 1, 0)), ("ceiling", (x / 2, y, z / 2), (x, z), (0, -1, 0)),
        ("back", (x / 2, y / 2, 0), (x, y), (0, 0, 1)), ("front", (x / 2, y / 2, z), (x, y), (0, 0, -1)),
        ("left", (0, y / 2, z / 2), (z, y), (1, 0, 0)), ("right", (x, y / 2, z / 2), (z, y), (-1, 0, 0)),
    ]
    shapes = [{"name": n, "kind": "rectangle", "material": "white", "center": c, "size": s, "normal": nn}
              for n, c, s, nn in walls]
    return parse_scene({
        "name": "box_room", "view": {"position": (1.5, 1.2, 2.5), "look_at": (1.5, 1.0, 0.0)},
        "room_min": (0, 0, 0), "room_max": ROOM,
        "materials": {"white": {"albedo": 0.5}, "black": {"albedo": 0.02}, "shiny": {"albedo": 0.5, "specular": 0.5}},
        "shapes": shapes + (extra_shapes or []), "emitters": emitters or [], "virtual_objects": virtual or [],
    })


BASE = Path(".")
