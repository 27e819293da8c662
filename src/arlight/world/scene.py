"""Scene descriptions: a documented TOML format (docs/scenes.md), validated with pydantic.

Real geometry (rectangles, boxes, spheres, meshes) with materials, emitters (area lights and
windows, optionally showing an HDR panorama), and virtual objects kept apart from the real
scene. World: metres, +y up. Radiance in W/(sr m^2) per linear RGB channel.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import tomli_w
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, model_validator


class SceneError(ValueError):
    """A scene file is missing or invalid; the message names the file and the key."""


def _rgb(value):
    if isinstance(value, (int, float)):
        return (float(value),) * 3
    return value


Vec3 = tuple[float, float, float]
RGB = Annotated[tuple[Annotated[float, Field(ge=0)], Annotated[float, Field(ge=0)], Annotated[float, Field(ge=0)]],
                BeforeValidator(_rgb)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Texture(_Strict):
    """A texture on the surface's UV square: procedural (``checker``, ``noise``, ``patches``) or a ``file``.

    The material's albedo is the first colour, ``colour_b`` the second; ``repeat`` tiles per UV unit.
    """

    kind: Literal["checker", "noise", "patches", "file"]
    colour_b: RGB = (0.2, 0.2, 0.2)
    repeat: float = Field(4.0, gt=0)
    seed: int = 0
    file: str | None = None

    @model_validator(mode="after")
    def _file_given(self) -> "Texture":
        if self.kind == "file" and not self.file:
            raise ValueError("texture kind 'file' needs 'file'")
        return self


class Material(_Strict):
    """Diffuse albedo (RGB in [0, 1]) with an optional texture; ``specular`` > 0 adds a glossy
    dielectric coat (Mitsuba ``roughplastic``) of GGX ``roughness``; glossy surfaces are where
    depth sensors drop out."""

    albedo: RGB = (0.5, 0.5, 0.5)
    texture: Texture | None = None
    specular: float = Field(0.0, ge=0, le=1)
    roughness: float = Field(0.2, gt=0, le=1)

    @property
    def glossy(self) -> bool:
        return self.specular > 0


class Shape(_Strict):
    """Real geometry. ``rectangle``: ``size`` (width, height) in the plane with front ``normal``
    (one-sided: walls face into the room) and ``up`` hint. ``box``: ``size`` (x, y, z), turned
    by ``rotate_y_deg`` about its centre. ``sphere``: ``radius``. ``mesh``: ``file`` placed with
    its bounding box's bottom centre at ``center``, times ``scale``, turned by ``rotate_y_deg``."""

    name: str
    kind: Literal["rectangle", "box", "sphere", "mesh"]
    material: str
    center: Vec3 = (0.0, 0.0, 0.0)
    size: tuple[float, ...] = ()
    normal: Vec3 = (0.0, 1.0, 0.0)
    up: Vec3 | None = None
    rotate_y_deg: float = 0.0
    radius: float = Field(0.5, gt=0)
    file: str | None = None
    scale: float = Field(1.0, gt=0)

    @model_validator(mode="after")
    def _kind_fields(self) -> "Shape":
        expected = {"rectangle": 2, "box": 3}.get(self.kind)
        if expected is not None and (len(self.size) != expected or min(self.size) <= 0):
            raise ValueError(f"a {self.kind} needs 'size' of {expected} positive numbers")
        if self.kind == "mesh" and not self.file:
            raise ValueError("a mesh needs 'file'")
        return self


class Emitter(_Strict):
    """A light. ``area``: a one-sided emitting rectangle. ``window``: an opening of ``size`` cut
    into the rectangle ``wall`` and filled by an emitting rectangle that shows ``envmap`` (an HDR
    panorama seen from the room's centre, scaled so that its mean luminance is ``radiance``) or,
    without one, emits ``radiance`` uniformly into the room."""

    name: str
    kind: Literal["area", "window"]
    center: Vec3
    size: tuple[float, float]
    normal: Vec3 = (0.0, -1.0, 0.0)
    up: Vec3 | None = None
    radiance: RGB = (1.0, 1.0, 1.0)
    wall: str | None = None
    envmap: str | None = None
    envmap_rotate_y_deg: float = 0.0

    @model_validator(mode="after")
    def _window_fields(self) -> "Emitter":
        if self.kind == "window" and not self.wall:
            raise ValueError("a window needs 'wall', the rectangle it is cut into")
        if self.kind == "area" and self.envmap:
            raise ValueError("only a window can show an 'envmap'")
        return self


class VirtualObject(_Strict):
    """A virtual object, never part of "reality": ``mesh`` placed like a mesh shape."""

    name: str
    mesh: str
    material: str
    position: Vec3
    scale: float = Field(1.0, gt=0)
    rotate_y_deg: float = 0.0


class View(_Strict):
    """A default viewpoint: camera position, the point it looks at, vertical field of view."""

    position: Vec3
    look_at: Vec3
    fov_y_deg: float = Field(60.0, gt=0, lt=180)


class Scene(_Strict):
    """A whole scene; see the module docstring and docs/scenes.md."""

    name: str
    description: str = ""
    view: View
    room_min: Vec3 = Field(description="lower corner of the room's box (for camera paths and rigs), metres")
    room_max: Vec3
    materials: dict[str, Material]
    shapes: list[Shape]
    emitters: list[Emitter] = []
    virtual_objects: list[VirtualObject] = []

    @model_validator(mode="after")
    def _references(self) -> "Scene":
        for group, items in (("shapes", self.shapes), ("virtual_objects", self.virtual_objects)):
            for i, item in enumerate(items):
                if item.material not in self.materials:
                    raise ValueError(f"{group}[{i}] ({item.name}): unknown material {item.material!r}")
        names = [s.name for s in self.shapes] + [e.name for e in self.emitters]
        duplicated = {n for n in names if names.count(n) > 1}
        if duplicated:
            raise ValueError(f"names used twice: {sorted(duplicated)}")
        rectangles = {s.name for s in self.shapes if s.kind == "rectangle"}
        for i, emitter in enumerate(self.emitters):
            if emitter.wall is not None and emitter.wall not in rectangles:
                raise ValueError(f"emitters[{i}] ({emitter.name}): wall {emitter.wall!r} is not a rectangle shape")
        if np.any(np.asarray(self.room_max) <= np.asarray(self.room_min)):
            raise ValueError("room_max must exceed room_min on every axis")
        return self

    def emitter(self, name: str) -> Emitter:
        for emitter in self.emitters:
            if emitter.name == name:
                return emitter
        raise KeyError(f"scene {self.name!r} has no emitter {name!r} (has {[e.name for e in self.emitters]})")


def parse_scene(data: dict, where: str = "<scene>") -> Scene:
    """Validate a parsed scene; SceneError naming ``where`` and the offending key."""
    try:
        return Scene.model_validate(data)
    except ValidationError as error:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc']) or '(top level)'}: {e['msg']}" for e in error.errors()[:5]
        )
        raise SceneError(f"{where}: {problems}") from error


def load_scene(path: str | Path) -> tuple[Scene, Path]:
    """Read and validate a TOML scene; returns it with the folder its relative paths start from."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError as error:
        raise SceneError(f"{path}: no such scene file") from error
    except (IsADirectoryError, UnicodeDecodeError) as error:
        raise SceneError(f"{path}: not a TOML scene file") from error
    except tomllib.TOMLDecodeError as error:
        raise SceneError(f"{path}: not valid TOML ({error})") from error
    return parse_scene(data, str(path)), path.parent


def scene_to_toml(scene: Scene) -> str:
    """The scene as TOML text; :func:`parse_scene` of its parse gives an equal scene."""
    return tomli_w.dumps(scene.model_dump(mode="json", exclude_none=True))
