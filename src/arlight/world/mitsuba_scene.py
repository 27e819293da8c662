"""Turning a :class:`~arlight.world.scene.Scene` into a Mitsuba scene.

Rectangles map to Mitsuba's ``rectangle`` ([-1, 1]^2 in xy, front +z), boxes to ``cube``
([-1, 1]^3), meshes through :class:`arlight.core.mesh.TriangleMesh`. A window cuts its wall into
up to four rectangles around the opening, which an emitting rectangle fills: uniform, or
showing an HDR panorama as seen from the room's centre through the window (sampling the window's
area keeps the noise low, unlike an environment map behind a hole). Which parts go in is chosen by ``content``: the real
scene, real plus virtual objects, or the virtual objects alone (for object masks).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh

from arlight.core.backend import mi
from arlight.core.colour import luminance
from arlight.core.image_io import read_image
from arlight.core.mesh import TriangleMesh, load_mesh
from arlight.core.shared_data import shared_data
from arlight.world.scene import Emitter, Material, Scene, SceneError, Shape
from arlight.world.textures import make_texture

Content = Literal["real", "real+virtual", "virtual"]


@dataclass(frozen=True)
class LightOverride:
    """Per-frame change of one emitter: radiance multiplied by ``scale``, moved by ``offset`` metres."""

    scale: float = 1.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


def plane_frame(normal, up=None) -> np.ndarray:
    """Columns x, y, z of a right-handed frame with z = ``normal``; y follows the ``up`` hint
    (default +y, or -z for horizontal planes). ``(3, 3)`` float64."""
    n = np.asarray(normal, np.float64)
    n = n / np.linalg.norm(n)
    hint = np.asarray(up if up is not None else ((0, 0, -1) if abs(n[1]) > 0.99 else (0, 1, 0)), np.float64)
    x = np.cross(hint, n)
    if np.linalg.norm(x) < 1e-9:
        raise SceneError(f"the up hint {tuple(hint)} is parallel to the normal {tuple(n)}")
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(n, x), n], axis=1)


def rectangle_matrix(center, size, normal, up=None) -> np.ndarray:
    """4x4 to_world of Mitsuba's rectangle for a ``size`` (width, height) rectangle at ``center``."""
    frame = plane_frame(normal, up)
    matrix = np.eye(4)
    matrix[:3, 0] = frame[:, 0] * size[0] / 2
    matrix[:3, 1] = frame[:, 1] * size[1] / 2
    matrix[:3, 2] = frame[:, 2]
    matrix[:3, 3] = center
    return matrix


def box_matrix(center, size, rotate_y_deg) -> np.ndarray:
    """4x4 to_world of Mitsuba's cube for an axis-aligned box turned about +y."""
    angle = np.radians(rotate_y_deg)
    rotation = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    matrix = np.eye(4)
    matrix[:3, :3] = rotation @ np.diag(np.asarray(size, np.float64) / 2)
    matrix[:3, 3] = center
    return matrix


def wall_piece_matrices(wall: Shape, windows: list[Emitter]) -> list[np.ndarray]:
    """to_world matrices of the rectangles that remain of ``wall`` once its ``windows`` are cut
    out (each opening leaves up to four pieces around it)."""
    frame = plane_frame(wall.normal, wall.up)
    half = np.asarray(wall.size) / 2
    pieces = [(-half[0], half[0], -half[1], half[1])]  # (x0, x1, y0, y1) in the wall's frame
    for window in windows:
        offset = frame.T @ (np.asarray(window.center) - np.asarray(wall.center))
        wx0, wx1 = offset[0] - window.size[0] / 2, offset[0] + window.size[0] / 2
        wy0, wy1 = offset[1] - window.size[1] / 2, offset[1] + window.size[1] / 2
        cut = []
        for x0, x1, y0, y1 in pieces:
            if wx1 <= x0 or wx0 >= x1 or wy1 <= y0 or wy0 >= y1:
                cut.append((x0, x1, y0, y1))
                continue
            cut += [(x0, x1, y0, max(y0, wy0)), (x0, x1, min(y1, wy1), y1),
                    (x0, max(x0, wx0), max(y0, wy0), min(y1, wy1)), (min(x1, wx1), x1, max(y0, wy0), min(y1, wy1))]
        pieces = [p for p in cut if p[1] - p[0] > 1e-6 and p[3] - p[2] > 1e-6]
    return [rectangle_matrix(np.asarray(wall.center) + frame @ [(x0 + x1) / 2, (y0 + y1) / 2, 0.0],
                             (x1 - x0, y1 - y0), wall.normal, wall.up) for x0, x1, y0, y1 in pieces]


def resolve_path(spec: str, base_dir: Path) -> Path | None:
    """``shared:REL`` -> the shared data item (None if absent); a relative path -> under ``base_dir``."""
    if spec.startswith("shared:"):
        return shared_data(spec.removeprefix("shared:"))
    path = Path(spec)
    return path if path.is_absolute() else base_dir / path


def builtin_object() -> TriangleMesh:
    """The procedural stand-in for the Bunny: a lumpy sphere (deterministic), about 1 unit across."""
    sphere = trimesh.creation.icosphere(subdivisions=4)
    v = sphere.vertices
    bumps = 1.0 + 0.12 * np.sin(3 * v[:, 0]) * np.cos(4 * v[:, 1]) + 0.08 * np.sin(5 * v[:, 2] + 1)
    sphere.vertices = v * bumps[:, None] * [1.0, 0.85, 0.8]
    return TriangleMesh.from_trimesh(sphere)


def load_scene_mesh(spec: str, base_dir: Path) -> TriangleMesh:
    """A mesh given as a path, ``shared:REL`` (falling back to :func:`builtin_object` when the
    shared data is absent) or ``builtin:object``."""
    if spec == "builtin:object":
        return builtin_object()
    path = resolve_path(spec, base_dir)
    if path is None:
        return builtin_object()
    return load_mesh(path)


class MitsubaSceneBuilder:
    """Builds Mitsuba scenes of one :class:`Scene`, caching textures, meshes and panoramas."""

    def __init__(self, scene: Scene, base_dir: Path) -> None:
        self.scene, self.base_dir = scene, base_dir
        self._meshes: dict[str, TriangleMesh] = {}
        self._textures: dict[str, np.ndarray] = {}

    # -- materials ---------------------------------------------------------------------------
    def _reflectance(self, name: str, material: Material) -> dict:
        if material.texture is None:
            return {"type": "rgb", "value": list(material.albedo)}
        if name not in self._textures:
            self._textures[name] = make_texture(material.texture, material.albedo, self.base_dir)
        return {"type": "bitmap", "bitmap": mi.Bitmap(self._textures[name]), "raw": True,
                "to_uv": mi.ScalarTransform3f().scale(material.texture.repeat)}

    def bsdf(self, name: str) -> dict:
        material = self.scene.materials[name]
        reflectance = self._reflectance(name, material)
        if material.glossy:
            return {"type": "roughplastic", "distribution": "ggx", "alpha": material.roughness,
                    "diffuse_reflectance": reflectance, "specular_reflectance": {"type": "rgb",
                                                                               "value": material.specular}}
        return {"type": "diffuse", "reflectance": reflectance}

    # -- geometry ----------------------------------------------------------------------------
    def mesh(self, spec: str) -> TriangleMesh:
        if spec not in self._meshes:
            self._meshes[spec] = load_scene_mesh(spec, self.base_dir)
        return self._meshes[spec]

    def _shape(self, shape: Shape) -> dict | object:
        bsdf = self.bsdf(shape.material)
        if shape.kind == "rectangle":
            matrix = rectangle_matrix(shape.center, shape.size, shape.normal, shape.up)
            return {"type": "rectangle", "to_world": mi.ScalarTransform4f(matrix), "bsdf": bsdf}
        if shape.kind == "box":
            return {"type": "cube", "to_world": mi.ScalarTransform4f(box_matrix(shape.center, shape.size,
                                                                                  shape.rotate_y_deg)), "bsdf": bsdf}
        if shape.kind == "sphere":
            return {"type": "sphere", "center": list(shape.center), "radius": shape.radius, "bsdf": bsdf}
        placed = self.mesh(shape.file).placed(shape.center, shape.scale, shape.rotate_y_deg)
        return placed.to_mitsuba(shape.name, mi.load_dict(bsdf))

    def _wall_pieces(self, wall: Shape, windows: list[Emitter]) -> list[dict]:
        """The wall rectangle minus its window openings, as Mitsuba rectangles."""
        return [{"type": "rectangle", "to_world": mi.ScalarTransform4f(matrix), "bsdf": self.bsdf(wall.material)}
                for matrix in wall_piece_matrices(wall, windows)]

    # -- lights ------------------------------------------------------------------------------
    def _window_view(self, emitter: Emitter, resolution: int = 128) -> np.ndarray:
        """What the window shows: the panorama seen from the room's centre through each point of
        the opening, scaled so that its mean luminance is the window's ``radiance``. ``(R, R, 3)``,
        row 0 at the top of the window."""
        path = resolve_path(emitter.envmap, self.base_dir)
        if path is None or not path.exists():
            raise SceneError(f"emitter {emitter.name!r}: panorama {emitter.envmap!r} not found")
        panorama = read_image(path)[..., :3]
        frame = plane_frame(emitter.normal, emitter.up)
        centres = (np.arange(resolution) + 0.5) / resolution - 0.5
        across, down = np.meshgrid(centres * emitter.size[0], -centres * emitter.size[1])
        points = np.asarray(emitter.center) + across[..., None] * frame[:, 0] + down[..., None] * frame[:, 1]
        room_centre = (np.asarray(self.scene.room_min) + np.asarray(self.scene.room_max)) / 2
        d = points - room_centre
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        longitude = np.arctan2(d[..., 0], -d[..., 2]) + np.radians(emitter.envmap_rotate_y_deg)
        column = ((longitude / (2 * np.pi) + 0.5) % 1.0 * panorama.shape[1]).astype(int) % panorama.shape[1]
        row = np.clip((np.arccos(np.clip(d[..., 1], -1, 1)) / np.pi * panorama.shape[0]).astype(int), 0,
                      panorama.shape[0] - 1)
        view = panorama[row, column]
        scale = float(luminance(np.asarray(emitter.radiance))) / max(float(luminance(view).mean()), 1e-12)
        return (view * scale).astype(np.float32)

    def _emitter(self, emitter: Emitter, override: LightOverride) -> dict:
        """A one-sided emitting rectangle (a window's shows its panorama, if it has one)."""
        centre = np.asarray(emitter.center) + np.asarray(override.offset)
        matrix = rectangle_matrix(centre, emitter.size, emitter.normal, emitter.up)
        if emitter.envmap:
            view = self._window_view(emitter) * override.scale
            # Mitsuba's rectangle has v = 0 at local y = -1 (the bottom) and bitmaps put row 0 at v = 0
            radiance = {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(view[::-1])), "raw": True}
        else:
            radiance = {"type": "rgb", "value": [v * override.scale for v in emitter.radiance]}
        return {"type": "rectangle", "to_world": mi.ScalarTransform4f(matrix),
                "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.0}},
                "emitter": {"type": "area", "radiance": radiance}}

    # -- the whole scene ---------------------------------------------------------------------
    def build_dict(self, content: Content = "real", overrides: dict[str, LightOverride] | None = None) -> dict:
        """The ``mi.load_dict`` input for ``content`` with per-emitter ``overrides``."""
        overrides = overrides or {}
        unknown = set(overrides) - {e.name for e in self.scene.emitters}
        if unknown:
            raise SceneError(f"light overrides name unknown emitters {sorted(unknown)}")
        scene: dict = {"type": "scene"}
        if content != "virtual":
            windows = [e for e in self.scene.emitters if e.kind == "window"]
            for shape in self.scene.shapes:
                cut = [w for w in windows if w.wall == shape.name]
                if cut:
                    for i, piece in enumerate(self._wall_pieces(shape, cut)):
                        scene[f"{shape.name}_piece{i}"] = piece
                else:
                    scene[shape.name] = self._shape(shape)
            for emitter in self.scene.emitters:
                scene[emitter.name] = self._emitter(emitter, overrides.get(emitter.name, LightOverride()))
        if content != "real":
            for obj in self.scene.virtual_objects:
                placed = self.mesh(obj.mesh).placed(obj.position, obj.scale, obj.rotate_y_deg)
                scene[obj.name] = placed.to_mitsuba(obj.name, mi.load_dict(self.bsdf(obj.material)))
        return scene

    def build(self, content: Content = "real", overrides: dict[str, LightOverride] | None = None):
        """A loaded ``mitsuba.Scene``."""
        return mi.load_dict(self.build_dict(content, overrides))

    def virtual_meshes(self) -> dict[str, TriangleMesh]:
        """The virtual objects as placed world-space meshes, by name."""
        return {o.name: self.mesh(o.mesh).placed(o.position, o.scale, o.rotate_y_deg)
                for o in self.scene.virtual_objects}
