"""Augmenting a capture with a virtual object (thesis sections 7.4 to 7.6, table 7.2, figures 7.6,
7.9 and 7.11): per frame, compensate the camera's colours against the splatted point cloud,
render the object, estimate the real surfaces' materials where the object can change them,
render the differential background, compose in reference space and map back into the camera's
colours with C_t^-1.

The environment representation answers every query: ``em`` (environment map of a distance
impostor at the object's centre; material estimation uses impostor tracing, as EM cannot
serve it), ``dit`` (distance impostor tracing) or ``vct`` (voxel cone tracing of the scene's
volume). Beyond the thesis, the cloud's bright lights are sampled apart with shadow rays
(``light_samples``, :mod:`arlight.nei.lights.sampled_lights`): the cones then read the environment
without them; and the lights the camera saturated first get back the brightness the room's
shading says they have (``recover_lights``, :mod:`arlight.nei.lights.clipped_lights`).
``progressive`` passes re-render the object, materials and difference with new seeds and
sub-pixel jitter and average them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from arlight.capture.frame import Frame
from arlight.core import rows
from arlight.core.cameras import pixel_grid
from arlight.core.colour import linear_to_gamma
from arlight.core.composition import compose_difference
from arlight.core.pointcloud_io import PointCloud
from arlight.core.settings import setting
from arlight.core.timing import StepTimer
from arlight.nei.acquisition.compensation import FrameCompensation, apply_transform
from arlight.nei.acquisition.hash_grid import HashGrid
from arlight.nei.acquisition.pipeline import AcquisitionPipeline, AcquisitionSettings, nearest_resample
from arlight.nei.augment.denoising import denoise_object
from arlight.nei.augment.differential_background import DifferentialPlan
from arlight.nei.augment.glossy_reflection import glossy_difference
from arlight.nei.augment.material_estimation import estimate_reflectance
from arlight.nei.augment.quality import PRESETS, Quality
from arlight.nei.augment.upsampling import lattice_mask, upsampled_change
from arlight.nei.environment.cone_tracing import VoxelConeTracer
from arlight.nei.environment.distance_impostor import DistanceImpostor
from arlight.nei.environment.environment_map import EnvironmentMapQuery
from arlight.nei.environment.impostor_tracing import ImpostorTracer
from arlight.nei.environment.scene_volume import SceneVolume
from arlight.nei.lights.clipped_lights import LightRecovery, cached_recovery, recover_clipped_lights
from arlight.nei.lights.sampled_lights import (
    DeviceLights,
    ExtractedLights,
    LightShadowPlan,
    SampledLights,
    light_irradiance,
)
from arlight.nei.lights.surface_gloss import GlossSettings, SurfaceGloss, cached_gloss, mirror_radiance, surface_gloss
from arlight.nei.object.shading import shade_object
from arlight.nei.object.virtual_object import VirtualObject

Method = Literal["em", "dit", "vct"]
METHODS = ("em", "dit", "vct")
FRAME_STEPS = ("update_ct", "apply_ct", "gbuffer_splat", "push_pull", "render_object", "denoise", "material_estimation",
               "differential_background", "apply_ct_inverse", "compose")

SEED_OFFSETS = {"object": 0, "candidates": 3, "material": 4, "trace": 5, "light_rays": 7, "light_irradiance": 8,
                "gloss": 9}
"""Each pass's random streams, as offsets from its base seed. The callees draw from the seeds just
after theirs too (the object 0 to 2, the trace's bounce and its light 5 and 6, the glossy plan 9 to
11), so that no two estimators share a stream (with offsets 0 to 6 the object's light draws had
the material estimation's seed, its bounce in ``high`` the differential candidates', and the
shadow rays the seed of the trace's light)."""
SEEDS_PER_PASS = 16
BACKGROUND_FOCUS_SHARE = 0.5
"""The share of the real surfaces' light draws focused on the object (:class:`DeviceLights`); the
rest are drawn by power."""


@dataclass(frozen=True)
class AugmentSettings:
    """How frames are augmented; each field's help says what it is (``arlight augment`` derives its
    options from them)."""

    method: Method = setting("dit", "Environment representation: em, dit or vct.")
    quality: Quality = setting(PRESETS["med"], "A preset of thesis section 7.6.4 (arlight.nei.augment.quality).")
    impostor_resolution: int = setting(256, "Texels per cube face of the distance impostor.", minimum=8)
    volume_resolution: int = setting(256, "Scene voxels along the room's longest side (VCT).", minimum=8)
    progressive: int = setting(1, "Passes averaged per frame, each with new seeds and sub-pixel jitter.", minimum=1)
    offset: float = setting(0.01, "Metres rays start off real surfaces.")
    acquisition: AcquisitionSettings = setting(default_factory=AcquisitionSettings,
                                               help="The G-buffer size and the colour compensation.")
    light_samples: int = setting(16, "Shadow rays per pixel to the bright lights taken out of the point cloud, "
                                 "for the background and material estimation (0: all light through the cones, "
                                 "as in the thesis).", minimum=0)
    object_light_samples: int = setting(64, "Shadow rays per object pixel to the same lights (at least one per "
                                        "BRDF sample).", minimum=0)
    light_threshold: float | None = setting(None, "Luminance (reference space) above which a sample's excess is "
                                            "such a light (None: arlight.nei.lights.sampled_lights' default).")
    recover_lights: bool = setting(True, "Scale the lights the camera saturated by gains fitted to the room's "
                                   "shading (arlight.nei.lights.clipped_lights), or keep them as captured.",
                                   flag="--recover-lights/--keep-clipped-lights")
    glossy_surfaces: bool = setting(True, "Fit the real surfaces' gloss to the capture so that the object shows "
                                    "in glossy surfaces (arlight.nei.lights.surface_gloss), or take them all as "
                                    "Lambertian, as the thesis does.", flag="--glossy-surfaces/--matte-surfaces")
    gloss_samples: int = setting(4, "Rays per glossy pixel into its mirror cone for the object's reflection.", minimum=0)
    coat_transmission: bool = setting(True, "A glossy pixel's diffuse layer takes each direction's light as far "
                                      "as its coat lets it through (arlight.nei.lights.coat), not all of it.")
    frame_depth: bool = setting(True, "Place the real surfaces at each frame's own dense depth where it has one, "
                                "or at the point cloud's splatted depth only, as the thesis does.",
                                flag="--frame-depth/--cloud-depth")
    denoise: bool = setting(True, "Denoise the object's pixels with Intel Open Image Denoise, guided by its "
                            "albedo and normals.", flag="--denoise/--no-denoise")
    background_width: int | None = setting(320, "Pixels across at most that the differential background and the "
                                           "material estimation are computed on (a lattice, joint-bilaterally "
                                           "upsampled by depth and normal); None: every pixel.", minimum=16)


@dataclass
class AugmentedFrame:
    """One augmented frame at G-buffer resolution (H, W).

    Attributes:
        index: the capture's frame number.
        augmented: (H, W, 3) float32 in [0, 1], the result in the camera's encoded colours.
        augmented_reference: (H, W, 3) float32, the same in reference space (linear).
        corrected: (H, W, 3) float32, the camera frame in reference space (L_c).
        delta: (H, W, 3) float32, the differential background Delta L (reference space, signed).
        object_radiance: (H, W, 3) float32, the object's shaded radiance, 0 off the object.
        coverage: (H, W) float32 in [0, 1], the object's pixel coverage.
        reflectance: (H, W, 3) float32, the estimated reflectance where the object can change
            the background, NaN elsewhere.
        compensation: the frame's colour compensation C_t.
    """

    index: int
    augmented: np.ndarray
    augmented_reference: np.ndarray
    corrected: np.ndarray
    delta: np.ndarray
    object_radiance: np.ndarray
    coverage: np.ndarray
    reflectance: np.ndarray
    compensation: FrameCompensation


class Augmenter:
    """Renders a virtual object into the frames of a reconstructed capture (thesis table 7.2).

    Built once per capture and object: the clipped lights' gains, the environment
    representation, the lights sampled apart; then :meth:`render` per frame.

    Args:
        cloud: the reconstruction's point cloud (reference space).
        camera: the capture's camera (the G-buffer is ``settings.acquisition.gbuffer`` of it).
        obj: the virtual object, placed.
        settings: how to render.
        timer: where the steps are timed (a new one by default).
        recovery_cache: a JSON file keeping the clipped lights' gains for this cloud
            (:func:`arlight.nei.lights.clipped_lights.cached_recovery`); None: fitted each time.
        gloss: the real surfaces' k_s (:mod:`arlight.nei.lights.surface_gloss`); None: all
            Lambertian, as in the thesis, until :meth:`fit_gloss`.
    """

    def __init__(self, cloud: PointCloud, camera, obj: VirtualObject, settings: AugmentSettings = AugmentSettings(),
                 timer: StepTimer | None = None, recovery_cache: Path | None = None,
                 gloss: SurfaceGloss | None = None) -> None:
        if settings.method not in METHODS:
            raise ValueError(f"unknown method {settings.method!r}: use {', '.join(METHODS)}")
        self.settings, self.obj = settings, obj
        self.timer = timer or StepTimer()
        self.recovery = LightRecovery()
        if settings.recover_lights:
            with self.timer.step("recover_lights"):
                cloud, self.recovery = (recover_clipped_lights(cloud) if recovery_cache is None
                                        else cached_recovery(cloud, recovery_cache))
        self.cloud, self.gloss = cloud, gloss
        self.pipeline = AcquisitionPipeline.against(cloud, camera, settings.acquisition, self.timer)
        self.gcamera = self.pipeline.gcamera
        with self.timer.step("build_representation"):
            self.environment, self.material_environment = self._representation(self.pipeline.grid, cloud)
            self.lights, self.hidden_environment, self.visibility = None, self.environment, None
            self.object_lights = None
            if settings.light_samples > 0:
                lights, dimmed = ExtractedLights.split(cloud, settings.light_threshold)
                # the object's own draws favour the lights near it (see DeviceLights' focus); the
                # background's do so for half of theirs: its points near the object would draw a
                # bright spot beside them too rarely and then with its 1 / d^2, and far ones
                # still see the lights by power
                focus = (obj.centre, 0.5 * float(np.linalg.norm(np.ptp(obj.world_mesh.bounds, axis=0))))
                self.lights = DeviceLights(lights, focus, BACKGROUND_FOCUS_SHARE)
                self.hidden_environment, self.material_environment = self._representation(HashGrid.from_cloud(
                    dimmed, cell_size=settings.acquisition.cell_size), dimmed)
                # whether a real surface hides a light from a point: impostor tracing of the
                # shadow ray (EM's distances are the centre's; VCT's rays stop in their own surface)
                self.visibility = self.material_environment if settings.method != "vct" else ImpostorTracer(
                    DistanceImpostor.build(self.pipeline.grid, obj.centre, settings.impostor_resolution))
                self.object_lights = SampledLights(self.lights.drawn_otherwise(focus), self.hidden_environment,
                                                   self.visibility)
        self._rays = self.gcamera.unproject(pixel_grid(self.gcamera.width, self.gcamera.height))

    def fit_gloss(self, capture, cache: Path | None = None, settings: GlossSettings = GlossSettings(),
                  on_frame=None) -> SurfaceGloss:
        """Fit the real surfaces' gloss to ``capture``'s frames against :attr:`cloud` (its clipped
        lights recovered) and render with it from now on; ``cache``: a NumPy archive that keeps it
        (:func:`arlight.nei.lights.surface_gloss.cached_gloss`); on_frame: called for each frame."""
        with self.timer.step("fit_gloss"):
            acquisition = self.settings.acquisition
            self.gloss = (surface_gloss(self.cloud, capture, acquisition, settings, on_frame) if cache is None
                          else cached_gloss(self.cloud, capture, cache, acquisition, settings, on_frame))
        return self.gloss

    def _representation(self, grid: HashGrid, cloud: PointCloud):
        """The environment that answers the settings' method, and the one material estimation
        uses (EM cannot serve it: impostor tracing does)."""
        s = self.settings
        if s.method == "vct":
            tracer = VoxelConeTracer(SceneVolume.build(cloud, s.volume_resolution))
            return tracer, tracer
        impostor = DistanceImpostor.build(grid, self.obj.centre, s.impostor_resolution)
        tracer = ImpostorTracer(impostor)
        return (EnvironmentMapQuery(impostor) if s.method == "em" else tracer), tracer

    def render(self, frame: Frame, seed: int = 0) -> AugmentedFrame:
        """Augment one frame; its steps are timed into :attr:`timer`, once per frame each. Each
        frame draws its own random streams; ``seed`` picks another set of them. The colour
        compensation carries over: C_t is estimated against C_{t-1}, so the same frame and seed
        after other frames can give a slightly different picture."""
        frame_timer = self.pipeline.timer = StepTimer()
        try:
            return self._render(frame, seed, frame_timer)
        finally:
            self.timer.add_totals(frame_timer)

    def _render(self, frame: Frame, seed: int, t: StepTimer) -> AugmentedFrame:
        s, q = self.settings, self.settings.quality
        compensation, gbuffer, _, _, corrected = self.pipeline.compensate(frame)
        h, w = gbuffer.depth.shape
        stride = 1 if s.background_width is None else max(1, -(-w // s.background_width))
        lattice = lattice_mask(h, w, stride)
        pose = frame.world_from_camera
        depth = gbuffer.depth.ravel()
        measured = None if frame.depth is None or not s.frame_depth else nearest_resample(frame.depth, w, h)
        positions, normals, towards_eye = gbuffer.surface(pose, self._rays, measured)
        observed = corrected.reshape(-1, 3)
        rng = np.random.default_rng((frame.index, seed))
        object_sum, coverage_sum = np.zeros((h * w, 3)), np.zeros(h * w)
        delta_sum, background_passes = np.zeros((h * w, 3)), np.zeros(h * w)
        reflectance = np.full((h * w, 3), np.nan)
        streams = (seed * 7919 + frame.index) * 1009
        for sweep in range(s.progressive):
            seeds = {name: (streams + sweep) * SEEDS_PER_PASS + offset for name, offset in SEED_OFFSETS.items()}
            jitter = (0.0, 0.0) if s.progressive == 1 else tuple(rng.uniform(-0.5, 0.5, 2))
            with t.step("render_object"):
                hits = self.obj.primary(self.gcamera, pose, gbuffer.depth, jitter)
                mask = hits.mask.ravel()
                rows.add(object_sum, mask, shade_object(self.obj, hits, self.environment, q.object_samples,
                                                        q.self_shadow, seeds["object"], self.object_lights,
                                                        s.object_light_samples))
                coverage_sum += mask
            surfaces = ~mask & (depth > 0)
            background = np.flatnonzero(surfaces & lattice)
            points, point_normals, point_views = (rows.take(a, background) for a in (positions, normals, towards_eye))
            specular, coat = (np.zeros(len(background)), None) if self.gloss is None else self.gloss.at_and_coat(
                points, np.einsum("ij,ij->i", point_views, point_normals))
            coat = coat if s.coat_transmission else None  # a glossy surface's coat
            with t.step("differential_background"):
                plan = DifferentialPlan.draw(points, point_normals, self.obj.volume, q.differential_samples, q.cache,
                                             seeds["candidates"], s.offset, self.environment.horizon)
                shadow_rays = None if self.lights is None else LightShadowPlan.draw(
                    points, point_normals, self.lights, self.obj.volume, s.light_samples, seeds["light_rays"], s.offset)
            affected = plan.affected if shadow_rays is None else plan.affected | shadow_rays.affected
            with t.step("material_estimation"):
                rho = np.zeros((len(background), 3))
                changed = background[affected]
                at, facing = rows.take(points, affected), rows.take(point_normals, affected)
                coat_here = None if coat is None else coat[affected]
                direct = None if self.lights is None else light_irradiance(
                    at, facing, self.lights, self.visibility, s.light_samples, seeds["light_irradiance"], s.offset,
                    coat_here)
                seen = rows.take(observed, changed)
                shiny = np.flatnonzero(specular[affected] > 0)
                if len(shiny):  # the reflection is not albedo
                    seen[shiny] -= specular[affected][shiny, None] * mirror_radiance(
                        at[shiny], facing[shiny], rows.take(point_views, affected)[shiny], self.environment,
                        self.gloss.aperture, s.offset)
                rows.put(rho, affected, estimate_reflectance(at, facing, seen, self.material_environment,
                                                             q.material_samples, seeds["material"], s.offset, direct,
                                                             coat_here))
            with t.step("differential_background"):
                change = plan.trace(rho, self.obj.volume, self.environment, seeds["trace"], self.hidden_environment,
                                    self.object_lights, coat)
                if shadow_rays is not None:
                    change += shadow_rays.trace(rho, self.lights, self.obj.volume, self.visibility, coat)
                glossy = np.flatnonzero(specular > 0)
                if len(glossy) and s.gloss_samples > 0:
                    rows.add(change, glossy, glossy_difference(
                        points[glossy], point_normals[glossy], point_views[glossy], specular[glossy], self.obj.volume,
                        self.environment, s.gloss_samples, self.gloss.aperture, seeds["gloss"], s.offset,
                        self.object_lights))
                if stride == 1:
                    rows.add(delta_sum, background, change)
                else:
                    delta_sum += upsampled_change(change, background, surfaces, gbuffer.depth, normals, stride)
                background_passes[surfaces] += 1
            rows.put(reflectance, changed, rows.take(rho, affected))
        coverage = (coverage_sum / s.progressive).reshape(h, w)
        object_radiance = (object_sum / np.maximum(coverage_sum, 1)[:, None]).reshape(h, w, 3)
        if s.denoise:
            with t.step("denoise"):
                guide_normals = normals.copy()
                guide_normals[mask] = hits.normal
                object_radiance = denoise_object(object_radiance, coverage, corrected,
                                                 np.broadcast_to(self.obj.albedo, (h, w, 3)),
                                                 guide_normals.reshape(h, w, 3))
        with t.step("compose"):
            delta = (delta_sum / np.maximum(background_passes, 1)[:, None]).reshape(h, w, 3)
            augmented_reference = compose_difference(corrected, object_radiance, delta, coverage)
        with t.step("apply_ct_inverse"):
            camera_linear = apply_transform(augmented_reference, compensation.C_inverse)
            augmented = linear_to_gamma(np.clip(camera_linear, 0.0, 1.0), s.acquisition.gamma)
        return AugmentedFrame(frame.index, augmented, augmented_reference, corrected, delta.astype(np.float32),
                              object_radiance.astype(np.float32), coverage.astype(np.float32),
                              reflectance.reshape(h, w, 3).astype(np.float32), compensation)
