"""Simulating a whole capture with the mobile RGB-D device: frames in arlight's format plus truth.

Layout of the output folder::

    capture.json, colour/, depth/     the capture, as any reader sees it (docs/formats.md)
    truth/truth.json                  per frame: exposure, white-balance gains, true pose; settings; scene
    truth/NNNNNN.radiance.exr         linear HDR radiance, W/(sr m^2)
    truth/NNNNNN.normal.exr           world-space normals; .albedo.exr; .depth.exr (true z-depth, metres)
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arlight.capture.arlight_format import write_arlight
from arlight.capture.frame import Frame
from arlight.core.cameras import PinholeCamera
from arlight.core.image_io import read_image, write_image
from arlight.world.mobile_device import DeviceSettings, FrameState, MobileDevice
from arlight.world.renderer import RealityRenderer, RenderSettings
from arlight.world.scene import Scene

TRUTH = "truth"


def pinhole_for(width: int, height: int, fov_y_deg: float) -> PinholeCamera:
    """A centred, undistorted pinhole camera of the given vertical field of view."""
    fy = (height / 2) / np.tan(np.radians(fov_y_deg) / 2)
    return PinholeCamera(width, height, fy, fy, (width - 1) / 2, (height - 1) / 2)


@dataclass
class SimulationTruth:
    """What really happened during a simulated capture (read back from ``truth/truth.json``)."""

    root: Path
    states: list[FrameState]
    poses: np.ndarray
    settings: DeviceSettings
    scene: dict
    scene_base_dir: Path

    @classmethod
    def read(cls, capture_root: str | Path) -> "SimulationTruth":
        root = Path(capture_root) / TRUTH
        data = json.loads((root / "truth.json").read_text())
        states = [FrameState(f["exposure"], np.asarray(f["white_balance"])) for f in data["frames"]]
        settings = DeviceSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in data["device"].items()})
        return cls(root, states, np.asarray([f["world_from_camera"] for f in data["frames"]]), settings,
                   data["scene"], Path(data["scene_base_dir"]))

    def radiance(self, index: int) -> np.ndarray:
        return read_image(self.root / f"{index:06d}.radiance.exr")


def simulate_mobile_capture(scene: Scene, base_dir: Path, out: Path, poses: np.ndarray, camera: PinholeCamera,
                            render: RenderSettings = RenderSettings(spp=16),
                            device: DeviceSettings = DeviceSettings(),
                            on_frame: Callable[[], None] | None = None) -> Path:
    """Render, capture and write ``len(poses)`` frames; returns the capture's index path.

    Every frame is written as soon as it is made (the index is rewritten each time), so an
    interrupted simulation keeps the frames it produced; renders are cached, so re-runs are fast.
    """
    renderer = RealityRenderer(scene, base_dir)
    phone = MobileDevice(camera, device)
    truth_dir = out / TRUTH
    truth_dir.mkdir(parents=True, exist_ok=True)
    truth = {"device": device.to_json(), "scene": scene.model_dump(mode="json"),
             "scene_base_dir": str(base_dir), "render": {"spp": render.spp, "max_depth": render.max_depth},
             "frames": []}

    def frames() -> Iterator[Frame]:
        for index, pose in enumerate(poses):
            frame_render = renderer.render(camera, pose, RenderSettings(render.spp, render.max_depth,
                                                                        render.seed + index))
            g = frame_render.gbuffer
            ldr, state = phone.capture_colour(frame_render.radiance)
            depth = sparse = None
            if phone.is_depth_frame(index):
                if device.depth == "dense":
                    depth = phone.dense_depth(g.depth)
                else:
                    sparse = phone.sparse_depth(g.depth, g.albedo, g.glossy)
            stem = truth_dir / f"{index:06d}"
            write_image(f"{stem}.radiance.exr", frame_render.radiance)
            write_image(f"{stem}.normal.exr", g.normal)
            write_image(f"{stem}.albedo.exr", g.albedo)
            write_image(f"{stem}.depth.exr", g.depth)
            truth["frames"].append({"index": index, "exposure": state.exposure,
                                    "white_balance": state.white_balance.tolist(),
                                    "world_from_camera": np.asarray(pose).tolist(),
                                    "relative_noise": frame_render.relative_noise()})
            (truth_dir / "truth.json").write_text(json.dumps(truth, indent=1))
            if on_frame is not None:
                on_frame()
            yield Frame(index, index / 30.0, ldr, phone.noisy_pose(pose), camera, depth=depth, sparse_depth=sparse)

    return write_arlight(out, frames(), metadata={"simulated": {"scene": scene.name, "device": "mobile"}})
