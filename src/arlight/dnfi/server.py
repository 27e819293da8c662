"""The DNFI server (thesis 5.1, 5.2, table 5.1): from the HDR frames of static calibrated
cameras and the room's mesh to a LightModel per update.

Once: unwrap and rasterise the atlas (``update_atlas_geometry``), ray-cast each camera's depth
map (``render_depth``) and find each camera's footprint in the atlas (``camera_footprints``). Per update: take the frames
(``acquire_color``), project them into the atlas (``project_into_atlas``) and average
(``combine_atlas``), find the split threshold (``find_threshold``) and split (``split_atlas``),
extract VALs (``sampling``, ``kmeans``, ``integrate_clusters``), and project a 6 x 32^2 cube
map of the indirect atlas at each virtual object's centre into SH (``sh_projection``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from arlight.core import cubemap, sh
from arlight.core.cameras import Camera
from arlight.core.mesh import TriangleMesh
from arlight.core.timing import StepTimer
from arlight.dnfi.atlas import RadianceAtlas
from arlight.dnfi.atlas_builder import depth_map, dilate, footprint, project_frames, rasterise, unwrap
from arlight.dnfi.light_model import LightModel
from arlight.dnfi.split import intensity_threshold
from arlight.dnfi.vals import TexelFeatures, ValSettings, extract_vals


@dataclass(frozen=True)
class ServerSettings:
    """atlas: texels per side; tau: fraction of the light that is direct; vals: VAL extraction;
    cube: cube-map resolution for the indirect SH."""

    atlas: int = 1024
    tau: float = 0.9
    vals: ValSettings = field(default_factory=ValSettings)
    cube: int = 32


class LightServer:
    """Turns camera frames into LightModels; keeps the k-means centres between updates."""

    def __init__(self, mesh: TriangleMesh, cameras: list[tuple[Camera, np.ndarray]], object_centres: np.ndarray,
                 settings: ServerSettings = ServerSettings(), timer: StepTimer | None = None) -> None:
        self.settings, self.cameras = settings, cameras
        self.object_centres = np.asarray(object_centres, np.float64).reshape(-1, 3)
        self.timer = timer or StepTimer()
        self.sequence = 0
        self._centres: np.ndarray | None = None
        with self.timer.step("update_atlas_geometry"):
            self.mesh = unwrap(mesh)
            self.atlas = rasterise(self.mesh, settings.atlas)
        with self.timer.step("render_depth"):
            depth_maps = [depth_map(self.mesh, camera, pose) for camera, pose in cameras]
        with self.timer.step("camera_footprints"):
            self.footprints = [footprint(self.atlas, camera, pose, depth)
                               for (camera, pose), depth in zip(cameras, depth_maps)]
        directions = cubemap.texel_directions(settings.cube).reshape(-1, 3)
        self._cube_texels = []
        for centre in self.object_centres:  # the cube maps' texel -> atlas texel lookups are static too
            _, uv, hit = self.mesh.trace(np.broadcast_to(centre, directions.shape), directions)
            texel = np.clip((uv * settings.atlas).astype(int), 0, settings.atlas - 1)
            self._cube_texels.append((texel, hit))
        self._projection = sh.projection_weights(settings.cube)
        self._features = TexelFeatures(self.atlas, settings.vals.normal_weight)

    def project_sh(self, radiance: np.ndarray) -> np.ndarray:
        """Radiance SH (K, 9, 3) around each object's centre of an atlas image (R, R, 3): the
        atlas seen through a cube map from the centre (eq. 5.7 and 5.9)."""
        coefficients = []
        for texel, hit in self._cube_texels:
            values = np.where(hit[:, None], radiance[texel[:, 1], texel[:, 0]], 0.0)
            coefficients.append(self._projection @ values)
        return np.asarray(coefficients, np.float32).reshape(-1, 9, 3)

    def update(self, images: list[np.ndarray], timestamp: float = 0.0) -> tuple[LightModel, dict]:
        """A LightModel from one HDR frame (H, W, 3) per camera, and the intermediate atlases:
        ``atlas`` (the RadianceAtlas of the texels some camera sees), ``radiance`` (dilated),
        ``direct``, ``indirect`` (R, R, 3) and ``weights`` (R, R)."""
        t, s = self.timer, self.settings
        with t.step("acquire_color"):
            frames = [np.ascontiguousarray(image, np.float32) for image in images]
        with t.step("project_into_atlas"):
            radiance, weights = project_frames(self.atlas, self.footprints, frames)
        with t.step("combine_atlas"):
            atlas = RadianceAtlas(self.atlas.position, self.atlas.normal, self.atlas.area * (weights > 0), radiance)
        with t.step("dilation"):
            padded = dilate(radiance, weights > 0)
        with t.step("find_threshold"):
            intensity = atlas.intensity()
            thresholds = np.array([intensity_threshold(intensity[..., c][atlas.valid], s.tau) for c in range(3)])
        with t.step("split_atlas"):
            direct = np.where(intensity >= thresholds, radiance, 0.0).astype(np.float32)
            indirect = padded - direct
        model, self._centres = extract_vals(atlas, direct, s.vals, self._centres, t, self._features)
        with t.step("sh_projection"):
            model.sh = self.project_sh(indirect)
        model.sequence, model.timestamp = self.sequence, timestamp
        self.sequence += 1
        return model, {"atlas": atlas, "radiance": padded, "direct": direct, "indirect": indirect, "weights": weights}
