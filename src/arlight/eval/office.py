"""The built-in office as a simulated handheld capture, reconstructed: what ``arlight demo`` runs
and ``arlight bench nei-render`` measures on. A scan of the room, then an orbit around the table,
taken with the simulated mobile RGB-D camera (auto exposure and white balance; renders cached on
disk), then the acquisition pipeline over every frame."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arlight.capture import open_capture
from arlight.capture.frame import Capture
from arlight.core.cameras import PinholeCamera
from arlight.core.materials import ObjectMaterial
from arlight.core.mesh import TriangleMesh
from arlight.nei.acquisition.pipeline import AcquisitionSettings
from arlight.nei.acquisition.reconstruction import Reconstruction, reconstruct, write_reconstruction
from arlight.nei.object.virtual_object import VirtualObject
from arlight.world.builtin_scenes import builtin_scene
from arlight.world.mitsuba_scene import load_scene_mesh
from arlight.world.mobile_capture import SimulationTruth, pinhole_for, simulate_mobile_capture
from arlight.world.mobile_device import DeviceSettings
from arlight.world.renderer import RenderSettings
from arlight.world.scene import Scene
from arlight.world.trajectory import default_orbit, default_scan


@dataclass
class OfficeCapture:
    """The simulated office capture and its reconstruction.

    Attributes:
        scene, base_dir: the office's description and the folder its files are relative to.
        camera: the capture's pinhole camera.
        capture: the simulated capture (``out/capture``).
        truth: what the simulator knows of it (poses, exposure and white balance per frame).
        reconstruction: the acquisition pipeline's result, written to ``out/reconstruction``.
        orbit: indices of the orbit frames (the ones to augment).
    """

    scene: Scene
    base_dir: Path
    camera: PinholeCamera
    capture: Capture
    truth: SimulationTruth
    reconstruction: Reconstruction
    orbit: list[int]

    def bunny_mesh(self) -> TriangleMesh:
        """The mesh of the scene's virtual object (the Stanford Bunny, or a built-in stand-in
        where the shared meshes are absent)."""
        return load_scene_mesh(self.scene.virtual_objects[0].mesh, self.base_dir)

    def bunny(self, volume: tuple[int, int, int], mesh: TriangleMesh | None = None) -> VirtualObject:
        """The scene's virtual object, placed as the scene places it, Lambertian with its albedo,
        voxelised at ``volume`` (X, Y, Z) voxels."""
        placed = self.scene.virtual_objects[0]
        material = ObjectMaterial("lambert", tuple(self.scene.materials[placed.material].albedo))
        return VirtualObject(mesh or self.bunny_mesh(), placed.position, placed.scale, placed.rotate_y_deg, material,
                             volume)


def simulate_office(out: Path, scan_frames: int, orbit_frames: int, resolution: tuple[int, int], spp: int = 16,
                    on_rendered: Callable[[], None] | None = None,
                    on_reconstructed: Callable[[], None] | None = None) -> OfficeCapture:
    """Simulate and reconstruct the office capture under ``out``.

    Args:
        out: folder for ``capture/`` and ``reconstruction/``.
        scan_frames: frames scanning the room.
        orbit_frames: frames orbiting the table, after the scan.
        resolution: (width, height) of the camera and of the G-buffer.
        spp: samples per pixel of the simulated frames.
        on_rendered: called after each simulated frame (a progress bar's advance).
        on_reconstructed: called after each frame of the acquisition.
    """
    scene, base_dir = builtin_scene("office")
    camera = pinhole_for(*resolution, scene.view.fov_y_deg)
    poses = np.concatenate([default_scan(scene).poses(scan_frames), default_orbit(scene).poses(orbit_frames)])
    simulate_mobile_capture(scene, base_dir, out / "capture", poses, camera, RenderSettings(spp=spp),
                            DeviceSettings(), on_frame=on_rendered)
    capture = open_capture(out / "capture")
    reconstruction = reconstruct(capture, AcquisitionSettings(gbuffer=resolution), on_frame=on_reconstructed)
    write_reconstruction(reconstruction, out / "reconstruction", capture)
    return OfficeCapture(scene, base_dir, camera, capture, SimulationTruth.read(out / "capture"), reconstruction,
                         list(range(scan_frames, len(poses))))
