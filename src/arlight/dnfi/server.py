"""The DNFI server (thesis 5.1, 5.2, table 5.1): from the HDR frames of static calibrated
cameras and the room's mesh to a LightModel per update.

Once: unwrap and rasterise the atlas (``update_atlas_geometry``), ray-cast each camera's depth
map (``render_depth``), find each camera's footprint in the atlas and merge them into one
projection (``camera_footprints``), and, per virtual object, the atlas texels its 6 x 32^2 cube
map looks up with the dilation at those texels (``sh_setup``). Per update: take the frames
(``acquire_color``), project them into the atlas (``project_into_atlas``, the weighted average
included) and form the intensities (``combine_atlas``), find the split threshold
(``find_threshold``) and split (``split_atlas``), extract VALs (``sampling``, ``kmeans``,
``integrate_clusters``), and read the dilated indirect atlas through each cube map into SH
(``dilation``, ``sh_projection``).

Every per-update step runs on the device over the texels some camera sees; what comes back to
the host is the split histograms, the VAL samples, the per-cluster sums and the few thousand
texels the cube maps read.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from arlight.core import cubemap, device_arrays, sh
from arlight.core.backend import mitsuba
from arlight.core.cameras import Camera
from arlight.core.mesh import TriangleMesh
from arlight.core.timing import StepTimer
from arlight.dnfi.atlas import RadianceAtlas
from arlight.dnfi.atlas_builder import AtlasProjection, depth_map, dilation_weights, footprint, rasterise, unwrap
from arlight.dnfi.light_model import LightModel
from arlight.dnfi.split import device_thresholds
from arlight.dnfi.vals import ValExtractor, ValSettings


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
                 settings: ServerSettings = ServerSettings(), timer: StepTimer | None = None) -> None:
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
            self._sh_support, self._sh_matrices = self._sh_lookups()
            self._sh_support_device = device_arrays.uints(self._sh_support)
        self._vals = ValExtractor(self.atlas, settings.vals)

    def _sh_lookups(self) -> tuple[np.ndarray, np.ndarray]:
        """The seen texels the objects' cube maps read through the dilation (S,), and per object
        the matrix (9, S) from their radiance to SH (eq. 5.7 and 5.9 with the dilation folded in)."""
        s, size = self.settings, self.settings.atlas
        directions = cubemap.texel_directions(s.cube).reshape(-1, 3)
        projection = sh.projection_weights(s.cube).astype(np.float64)
        known = self.atlas.image(np.ones(self.atlas.count, bool), fill=False)
        seen_index = np.full(size * size, -1, np.int64)
        seen_index[self.atlas.texels] = np.arange(self.atlas.count)
        supports, weights = [], []
        for centre in self.object_centres:
            _, uv, hit = self.mesh.trace(np.broadcast_to(centre, directions.shape), directions)
            texel = np.clip((uv * size).astype(int), 0, size - 1)
            dilated = dilation_weights(known, texel[:, 1] * size + texel[:, 0])
            columns = np.unique(dilated.indices)
            supports.append(columns)
            weights.append((dilated[:, columns].T @ (projection * hit[None, :]).T).T)  # (9, columns)
        support = np.unique(np.concatenate(supports)) if supports else np.zeros(0, np.int64)
        matrices = np.zeros((len(supports), 9, len(support)))
        for k, (columns, weight) in enumerate(zip(supports, weights)):
            matrices[k][:, np.searchsorted(support, columns)] = weight
        return seen_index[support], matrices

    def project_sh(self, radiance: np.ndarray) -> np.ndarray:
        """Radiance SH (K, 9, 3) around each object's centre of per-texel radiance (texels, 3) of
        this server's atlas: the dilated atlas seen through a cube map from the centre."""
        return self._sh_of_support(np.asarray(radiance)[self._sh_support])

    def _sh_of_support(self, values: np.ndarray) -> np.ndarray:
        """SH (K, 9, 3) from the radiance (S, 3) of the texels the cube maps read."""
        return (self._sh_matrices @ np.asarray(values, np.float64)).astype(np.float32)

    def _average(self, radiance):
        """The running average of the atlas's radiance with this frame's, restarted at texels
        whose light changed by more than ``change`` (relative, in any channel)."""
        import drjit as dr

        mi = mitsuba()
        s = self.settings
        if self._history is None or s.smoothing >= 1.0:
            return radiance
        old = self._history
        changed = mi.Bool(False)
        for c in range(3):
            changed |= dr.abs(radiance[c] - old[c]) > s.change * dr.maximum(dr.maximum(radiance[c], old[c]), 1e-12)
        return mi.Color3f(*[dr.select(changed, radiance[c], old[c] + s.smoothing * (radiance[c] - old[c]))
                            for c in range(3)])

    def update(self, images: list[np.ndarray], timestamp: float = 0.0) -> tuple[LightModel, AtlasFrame]:
        """A LightModel from one HDR frame (H, W, 3) per camera, and the frame's atlases."""
        import drjit as dr

        mi = mitsuba()
        t, s = self.timer, self.settings
        with t.step("acquire_color"):
            frames = [np.ascontiguousarray(image, np.float32) for image in images]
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
        with t.step("dilation"):  # the dilated indirect atlas, where the cube maps read it
            read = [dr.gather(mi.Float, radiance[c] - direct[c], self._sh_support_device) for c in range(3)]
            indirect = device_arrays.host(mi.Color3f(*read))
        with t.step("sh_projection"):
            model.sh = self._sh_of_support(indirect)
        model.sequence, model.timestamp = self.sequence, timestamp
        self.sequence += 1
        return model, AtlasFrame(self.atlas, radiance, direct, thresholds)
