"""The DNFI server (thesis 5.1, 5.2, table 5.1): from the HDR frames of static calibrated
cameras and the room's mesh to a LightModel per update.

Once: unwrap and rasterise the atlas (``update_atlas_geometry``), ray-cast each camera's depth
map (``render_depth``), find each camera's footprint in the atlas and merge them into one
projection (``camera_footprints``), and, per virtual object, the atlas texels its 6 x 32^2 cube
map looks up with the dilation at those texels, and the other objects it sees (``sh_setup``,
:mod:`arlight.dnfi.server.cube_lookups`). Per update: take the frames
(``acquire_color``), project them into the atlas (``project_into_atlas``, the weighted average
included) and form the intensities (``combine_atlas``), find the split threshold
(``find_threshold``) and split (``split_atlas``), extract VALs (``sampling``, ``kmeans``,
``integrate_clusters``), and read the dilated atlas through each cube map into SH, with the
light the other virtual objects reflect (``dilation``, ``sh_projection``).

Every per-update step runs on the device over the texels some camera sees; what comes back to
the host is the split histograms, the VAL samples, the per-cluster sums and the few thousand
texels the cube maps read.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.cameras import Camera
from arlight.core.mesh import TriangleMesh
from arlight.core.timing import StepTimer
from arlight.dnfi.light_model import LightModel
from arlight.dnfi.server.atlas import RadianceAtlas
from arlight.dnfi.server.atlas_builder import AtlasProjection, depth_map, footprint, rasterise, unwrap
from arlight.dnfi.server.cube_lookups import CubeMapLookups
from arlight.dnfi.server.recording import RigRecording, VirtualObject
from arlight.dnfi.server.split import device_thresholds
from arlight.dnfi.server.vals import ValExtractor, ValSettings


@dataclass(frozen=True)
class ServerSettings:
    """atlas: texels per side; tau: fraction of the light that is direct; vals: VAL extraction;
    cube: cube-map resolution for the indirect SH; smoothing: weight of the newest frame in the
    atlas's running average (1: no history); change: relative difference between a texel's new
    radiance and its average beyond which the texel restarts from the new value (the light there
    changed, it is not noise)."""

    atlas: int = 1024
    tau: float = 0.9
    vals: ValSettings = field(default_factory=ValSettings)
    cube: int = 32
    smoothing: float = 0.25
    change: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.smoothing <= 1.0:
            raise ValueError(f"smoothing must be in (0, 1], got {self.smoothing}")
        if self.change <= 0.0:
            raise ValueError(f"change must be positive, got {self.change}")


@dataclass
class AtlasFrame:
    """One update's atlases, kept on the device and read back on demand: ``atlas`` (the seen
    texels with their radiance), ``direct`` and ``indirect`` radiance (K, 3) and the thresholds (3,)."""

    geometry: RadianceAtlas
    radiance_device: object
    direct_device: object
    thresholds: np.ndarray

    @cached_property
    def atlas(self) -> RadianceAtlas:
        return self.geometry.with_radiance(device_arrays.host(self.radiance_device, np.float32))

    @cached_property
    def direct(self) -> np.ndarray:
        return device_arrays.host(self.direct_device, np.float32)

    @cached_property
    def indirect(self) -> np.ndarray:
        return self.atlas.radiance - self.direct


class LightServer:
    """Turns camera frames into LightModels; keeps the k-means centres between updates."""

    def __init__(self, mesh: TriangleMesh, cameras: list[tuple[Camera, np.ndarray]], object_centres: np.ndarray,
                 settings: ServerSettings = ServerSettings(), timer: StepTimer | None = None,
                 objects: list[VirtualObject] | None = None) -> None:
        """objects: the virtual objects' meshes and albedos (in the order of ``object_centres``),
        for the light they pass to each other; without them each object sees the room alone."""
        self.settings, self.cameras = settings, cameras
        self.object_centres = np.asarray(object_centres, np.float64).reshape(-1, 3)
        self.timer = timer or StepTimer()
        self.sequence = 0
        self._centres: np.ndarray | None = None
        self._history = None  # the atlas's running average (mi.Color3f over the seen texels)
        with self.timer.step("update_atlas_geometry"):
            self.mesh = unwrap(mesh)
            surface = rasterise(self.mesh, settings.atlas)
        with self.timer.step("render_depth"):
            depth_maps = [depth_map(self.mesh, camera, pose) for camera, pose in cameras]
        with self.timer.step("camera_footprints"):
            footprints = [footprint(surface, camera, pose, depth) for (camera, pose), depth in zip(cameras, depth_maps)]
            self.projection = AtlasProjection(footprints, [camera.width for camera, _ in cameras], surface.count)
            self.atlas = surface.subset(np.flatnonzero(self.projection.seen))
            self._area = device_arrays.floats(self.atlas.area)
        with self.timer.step("sh_setup"):
            self.lookups = CubeMapLookups(self.atlas, self.mesh, self.object_centres, objects, settings.cube)
            self._support = device_arrays.uints(self.lookups.support)
        self._vals = ValExtractor(self.atlas, settings.vals)

    @classmethod
    def for_recording(cls, recording: RigRecording, settings: ServerSettings = ServerSettings()) -> LightServer:
        """The server of a rig recording: its mesh, cameras, objects' centres and meshes."""
        return cls(recording.mesh, recording.cameras, recording.object_centres, settings, objects=recording.objects)

    def project_sh(self, radiance: np.ndarray) -> np.ndarray:
        """Radiance SH (objects, 9, 3) around each object's centre of per-texel radiance (K, 3)
        of this server's atlas: the dilated atlas seen through a cube map from the centre (the
        room alone, without the other objects' reflections)."""
        return self.lookups.room_sh(np.asarray(radiance)[self.lookups.support])

    def _average(self, radiance):
        """The running average of the atlas's radiance with this frame's, restarted at texels
        whose light changed by more than ``change`` (relative, in any channel)."""
        s = self.settings
        if self._history is None or s.smoothing >= 1.0:
            return radiance
        old = self._history
        changed = mi.Bool(False)
        for c in range(3):
            changed |= dr.abs(radiance[c] - old[c]) > s.change * dr.maximum(dr.maximum(radiance[c], old[c]), 1e-12)
        return mi.Color3f(*[dr.select(changed, radiance[c], old[c] + s.smoothing * (radiance[c] - old[c]))
                            for c in range(3)])

    def missing_cameras(self, images: list[np.ndarray | None]) -> list[int]:
        """The cameras :meth:`update` would have no frame of (no new one and none before): an
        update needs every camera to have delivered once."""
        return self.projection.missing(images)

    def update(self, images: list[np.ndarray], timestamp: float = 0.0) -> tuple[LightModel, AtlasFrame]:
        """One server update (thesis table 5.1): frames into the radiance atlas, the split at tau,
        VALs from the direct part, SH of the indirect part at each object.

        Args:
            images: per camera, one HDR frame (H, W, 3) float, linear radiance in W/(sr m^2)
                per channel, or None where the camera has no new frame (its last one stands).
            timestamp: seconds, written into the model's header.

        Returns:
            The LightModel (VALs and per-object SH9), and the update's atlases (the radiance,
            its direct part and the thresholds, kept on the device: :class:`AtlasFrame`).
        """
        t, s = self.timer, self.settings
        with t.step("acquire_color"):
            frames = [None if image is None else np.ascontiguousarray(image, np.float32) for image in images]
        with t.step("project_into_atlas"):
            radiance = self.projection(frames)
            dr.sync_thread()
        with t.step("combine_atlas"):
            radiance = self._history = self._average(radiance)
            intensity = radiance * self._area
            dr.eval(radiance, intensity)
            dr.sync_thread()
        with t.step("find_threshold"):
            thresholds = device_thresholds(intensity, s.tau)
        with t.step("split_atlas"):
            is_direct = [intensity[c] >= float(thresholds[c]) for c in range(3)]
            direct = mi.Color3f(*[dr.select(is_direct[c], radiance[c], 0.0) for c in range(3)])
            direct_intensity = mi.Color3f(*[dr.select(is_direct[c], intensity[c], 0.0) for c in range(3)])
            dr.eval(direct, direct_intensity)
            dr.sync_thread()
        model, self._centres = self._vals.extract(direct_intensity, self._centres, t)
        with t.step("dilation"):  # the dilated atlas, where the cube maps read it
            total = device_arrays.host(device_arrays.take(radiance, self._support))
            indirect = total - device_arrays.host(device_arrays.take(direct, self._support))
        with t.step("sh_projection"):
            model.sh = self.lookups.update(indirect, total)
        model.sequence, model.timestamp = self.sequence, timestamp
        self.sequence += 1
        return model, AtlasFrame(self.atlas, radiance, direct, thresholds)
