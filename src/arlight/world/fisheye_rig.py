"""Static HDR fisheye cameras for the distributed framework (thesis section 5.1): N calibrated
cameras with 180-degree lenses watching the room, and lights that switch on or move over time
(figure 5.20).

Cameras sit near alternate upper and lower corners of the room's box, looking at its centre,
so that every surface, undersides included, is seen by at least one of them.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from arlight.core.backend import mi
from arlight.core.cameras import EquidistantFisheyeCamera, ScaramuzzaCamera
from arlight.core.image_io import write_image
from arlight.core.pose import invert, look_at, transform_points
from arlight.world.mitsuba_scene import LightOverride
from arlight.world.renderer import RealityRenderer, RenderSettings
from arlight.world.scene import Scene
from arlight.world.scene_mesh import real_scene_mesh

Lens = Literal["equidistant", "scaramuzza"]


def fisheye_camera(resolution: int, lens: Lens = "equidistant") -> EquidistantFisheyeCamera | ScaramuzzaCamera:
    """A square 180-degree fisheye whose image circle touches the image border."""
    centre = (resolution - 1) / 2
    if lens == "equidistant":
        return EquidistantFisheyeCamera(resolution, resolution, (resolution / 2) / (np.pi / 2), centre, centre)
    # an OCamCalib-like polynomial with the same 90-degree radius: poly(rho) = a0 + a2 rho^2
    r = resolution / 2
    a0 = -r * 0.55
    a2 = -a0 / r**2  # poly(r) = 0: the ray at the image-circle radius is perpendicular to the axis
    return ScaramuzzaCamera(resolution, resolution, poly=(a0, 0.0, a2), cx=centre, cy=centre)


def rig_poses(scene: Scene, count: int = 4, inset: float = 0.12) -> np.ndarray:
    """``count`` world_from_camera poses near the room's corners, alternating high and low."""
    low, high = np.asarray(scene.room_min, np.float64), np.asarray(scene.room_max, np.float64)
    centre = (low + high) / 2
    corners = [(0, 1, 0), (1, 1, 1), (1, 0, 0), (0, 0, 1), (1, 1, 0), (0, 1, 1), (0, 0, 0), (1, 0, 1)]
    poses = []
    for cx, cy, cz in corners[:count]:
        eye = np.where([cx, cy, cz], high - inset, low + inset)
        poses.append(look_at(eye, centre))
    return np.stack(poses)


def coverage(renderer: RealityRenderer, cameras: list, poses: np.ndarray, points: np.ndarray,
             normals: np.ndarray) -> np.ndarray:
    """Which surface points (N, 3) with normals (N, 3) at least one camera sees: (N,) bool."""
    scene = renderer.mitsuba_scene("real")
    seen = np.zeros(len(points), bool)
    for camera, pose in zip(cameras, poses):
        in_camera = transform_points(invert(pose), points)
        pixels, valid = camera.project(in_camera)
        inside = valid & (pixels[:, 0] >= -0.5) & (pixels[:, 0] < camera.width - 0.5) \
            & (pixels[:, 1] >= -0.5) & (pixels[:, 1] < camera.height - 0.5)
        to_camera = pose[:3, 3] - points
        distance = np.linalg.norm(to_camera, axis=1)
        facing = np.sum(to_camera * normals, axis=1) > 0
        origins = points + 1e-3 * normals
        d = to_camera / distance[:, None]
        rays = mi.Ray3f(mi.Ray3f(mi.Point3f(*origins.T.astype(np.float32)), mi.Vector3f(*d.T.astype(np.float32))),
                        mi.Float((distance - 2e-3).astype(np.float32)))  # the copy-with-maxt constructor
        occluded = np.asarray(scene.ray_test(rays))
        seen |= inside & facing & ~occluded
    return seen


@dataclass(frozen=True)
class DynamicLight:
    """A light that changes over a sequence: ``switch`` turns ``emitter`` on at ``frame``;
    ``move`` slides it linearly by ``offset`` metres over the sequence."""

    emitter: str
    mode: Literal["switch", "move"]
    frame: int = 0
    offset: tuple[float, float, float] = (0.6, 0.0, 0.4)

    def override(self, index: int, count: int) -> dict[str, LightOverride]:
        if self.mode == "switch":
            return {self.emitter: LightOverride(scale=1.0 if index >= self.frame else 0.0)}
        t = index / max(count - 1, 1)
        return {self.emitter: LightOverride(offset=tuple(t * np.asarray(self.offset)))}


def virtual_objects(scene: Scene, renderer: RealityRenderer, out: Path) -> list[dict]:
    """The rig's virtual objects: centre, placed mesh (written to ``out/objects/NAME.ply``) and albedo."""
    (out / "objects").mkdir(parents=True, exist_ok=True)
    entries = []
    for obj, mesh in zip(scene.virtual_objects, renderer.builder.virtual_meshes().values()):
        path = out / "objects" / f"{obj.name}.ply"
        mesh.to_trimesh().export(path)
        entries.append({"name": obj.name, "centre": mesh.centre.tolist(), "mesh": str(path.relative_to(out)),
                        "albedo": list(scene.materials[obj.material].albedo)})
    return entries


def simulate_fisheye_rig(scene: Scene, base_dir: Path, out: Path, frames: int = 1, resolution: int = 512,
                         cameras: int = 4, lens: Lens = "equidistant", render: RenderSettings = RenderSettings(spp=64),
                         dynamic: DynamicLight | None = None, on_frame: Callable[[], None] | None = None) -> Path:
    """Render HDR frames of ``cameras`` static fisheyes for ``frames`` time steps; returns ``rig.json``.

    Writes ``cam{k}/NNNNNN.exr`` (linear radiance), ``mesh.ply`` (the room's real geometry) and
    ``rig.json`` with every camera's model, intrinsics and world_from_camera, the mesh, the
    virtual objects' positions, the frame list and the light state per frame (docs/scenes.md).
    """
    renderer = RealityRenderer(scene, base_dir)
    camera = fisheye_camera(resolution, lens)
    poses = rig_poses(scene, cameras)
    out.mkdir(parents=True, exist_ok=True)
    real_scene_mesh(scene, base_dir).to_trimesh().export(out / "mesh.ply")
    index = {"format": "arlight-fisheye-rig", "version": 1, "scene": scene.name, "mesh": "mesh.ply",
             "objects": virtual_objects(scene, renderer, out),
             "cameras": [{"name": f"cam{k}", "model": type(camera).__name__,
                          "intrinsics": {k2: v for k2, v in asdict(camera).items() if not k2.startswith("_")},
                          "world_from_camera": pose.tolist()} for k, pose in enumerate(poses)],
             "dynamic": asdict(dynamic) if dynamic else None, "frames": []}
    for t in range(frames):
        overrides = dynamic.override(t, frames) if dynamic else None
        entry = {"index": t, "images": [], "lights": {k: asdict(v) for k, v in (overrides or {}).items()}}
        for k, pose in enumerate(poses):
            result = renderer.render(camera, pose, RenderSettings(render.spp, render.max_depth, render.seed + t),
                                     overrides=overrides)
            path = out / f"cam{k}" / f"{t:06d}.exr"
            write_image(path, result.radiance)
            entry["images"].append(str(path.relative_to(out)))
        index["frames"].append(entry)
        (out / "rig.json").write_text(json.dumps(index, indent=1))
        if on_frame is not None:
            on_frame()
    return out / "rig.json"

