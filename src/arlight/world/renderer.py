"""The reality renderer: Mitsuba path tracing of linear HDR radiance, plus a G-buffer (depth,
normal, albedo, glossiness) for any arlight camera model (pinhole, fisheye, Scaramuzza).

Rays come from arlight's own camera models (so projection conventions are exactly those of
:mod:`arlight.core.cameras`) and go through the Mitsuba integrator directly. Results are
deterministic by seed within a process and cached on disk by content
(:mod:`arlight.core.disk_cache`). Across processes the same seed gives another noise
realisation: Mitsuba lists a loaded scene's emitters in a different order each time (even
loading on one thread), so the same random numbers pick other lights.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arlight.core import device_arrays, disk_cache
from arlight.core.backend import dr, mi
from arlight.core.cameras import Camera, camera_rays, pixel_grid
from arlight.core.pose import invert, transform_points
from arlight.world.mitsuba_scene import Content, LightOverride, MitsubaSceneBuilder, resolve_path
from arlight.world.scene import Scene

RENDERER_VERSION = 2  # 2: L_r and L_{r+v} from one scene (the same emitter order)
MAX_RAYS_PER_LAUNCH = 1 << 22


@dataclass(frozen=True)
class RenderSettings:
    """spp: samples per pixel; max_depth: path length (Mitsuba's, 2 = direct light only); seed."""

    spp: int = 64
    max_depth: int = 8
    seed: int = 0


@dataclass
class GBuffer:
    """Primary-hit data at pixel centres. position, normal (world, shading), albedo: (H, W, 3)
    float32; depth: (H, W) float32 metres along the camera's z axis (0 = no hit); glossy: (H, W)
    bool, the surface has a glossy lobe; hit: (H, W) bool."""

    position: np.ndarray
    normal: np.ndarray
    albedo: np.ndarray
    depth: np.ndarray
    glossy: np.ndarray
    hit: np.ndarray


@dataclass
class Render:
    """radiance: (H, W, 3) float32 W/(sr m^2); noise: (H, W, 3) float32, the Monte Carlo standard
    error of each pixel's mean; gbuffer: primary-hit data."""

    radiance: np.ndarray
    noise: np.ndarray
    gbuffer: GBuffer

    def relative_noise(self) -> float:
        """Mean standard error relative to the mean radiance (a single figure of remaining noise)."""
        return float(self.noise.mean() / max(self.radiance.mean(), 1e-12))


def _to_numpy(vector) -> np.ndarray:
    return np.asarray(vector).T.astype(np.float32)


class VirtualSwitch:
    """Hides and shows the virtual objects of one loaded scene: their vertices collapse to a
    point (no area, never hit) or come back. ``names``: the virtual shapes' ids."""

    def __init__(self, scene, names: list[str]) -> None:
        self.params = mi.traverse(scene)
        self.keys = [f"{name}.vertex_positions" for name in names]
        self.positions = {key: type(self.params[key])(self.params[key]) for key in self.keys}  # copies
        self.visible = True

    def show(self, visible: bool) -> None:

        if visible == self.visible or not self.keys:
            return
        for key in self.keys:
            shown = self.positions[key]
            self.params[key] = shown if visible else dr.zeros(type(shown), dr.width(shown))
        self.params.update()
        self.visible = visible


class RealityRenderer:
    """Renders one scene from any camera; caches Mitsuba scenes in memory and results on disk."""

    def __init__(self, scene: Scene, base_dir: Path, use_cache: bool = True) -> None:
        self.scene, self.base_dir, self.use_cache = scene, base_dir, use_cache
        self.builder = MitsubaSceneBuilder(scene, base_dir)
        self._loaded: dict[tuple, object] = {}
        self._integrators: dict[int, object] = {}

    def mitsuba_scene(self, content: Content = "real", overrides: dict[str, LightOverride] | None = None):
        key = (content, tuple(sorted((overrides or {}).items())))
        if key not in self._loaded:
            self._loaded[key] = self.builder.build(content, overrides)
        return self._loaded[key]

    def _referenced_files(self) -> list[Path]:
        specs = [s.file for s in self.scene.shapes if s.file] + [o.mesh for o in self.scene.virtual_objects]
        specs += [e.envmap for e in self.scene.emitters if e.envmap]
        specs += [m.texture.file for m in self.scene.materials.values() if m.texture and m.texture.file]
        paths = [resolve_path(s, self.base_dir) for s in specs if not s.startswith("builtin:")]
        return [p for p in paths if p is not None and p.is_file()]

    def _key(self, kind: str, camera: Camera, pose: np.ndarray, content: Content,
             overrides: dict[str, LightOverride] | None, settings: RenderSettings | None) -> str:
        description = {
            "kind": kind, "version": RENDERER_VERSION, "scene": self.scene.model_dump(mode="json"),
            "camera": [type(camera).__name__, dataclasses.asdict(camera)], "pose": np.asarray(pose, np.float64),
            "content": content, "overrides": {k: dataclasses.asdict(v) for k, v in sorted((overrides or {}).items())},
            "settings": dataclasses.asdict(settings) if settings else None,
        }
        description["camera"][1].pop("_lookup", None)
        return disk_cache.content_key(description, self._referenced_files())

    def render(self, camera: Camera, world_from_camera: np.ndarray, settings: RenderSettings = RenderSettings(),
               content: Content = "real", overrides: dict[str, LightOverride] | None = None) -> Render:
        """Path-traced radiance and the G-buffer of ``content`` seen by ``camera`` at ``world_from_camera``."""
        key = self._key("render", camera, world_from_camera, content, overrides, settings)
        cached = disk_cache.load(key) if self.use_cache else None
        if cached is not None:
            return Render(cached["radiance"], cached["noise"],
                          GBuffer(**{f.name: cached[f.name] for f in dataclasses.fields(GBuffer)}))
        [(radiance, noise)] = self._radiance(self.mitsuba_scene(content, overrides), [lambda: None], camera,
                                             world_from_camera, settings)
        gbuffer = self.gbuffer(camera, world_from_camera, content, overrides)
        if self.use_cache:
            disk_cache.store(key, {"radiance": radiance, "noise": noise, **dataclasses.asdict(gbuffer)})
        return Render(radiance, noise, gbuffer)

    def _integrator(self, max_depth: int):
        if max_depth not in self._integrators:
            self._integrators[max_depth] = mi.load_dict({"type": "path", "max_depth": max_depth})
        return self._integrators[max_depth]

    def _radiance(self, scene, states: list, camera: Camera, pose: np.ndarray, settings: RenderSettings) -> list[
            tuple[np.ndarray, np.ndarray]]:
        """Mean radiance and its standard error, (H, W, 3) each, of ``scene`` in each of its
        ``states`` (callables that set it up, for example hiding the virtual objects).

        All states see the same camera rays and the same sampler seeds (correlated sampling).
        Entry ``len(states)`` onwards hold, for each later state k, the mean and standard error
        of the per-sample difference state k - state 0.
        """
        integrator = self._integrator(settings.max_depth)
        pixels = pixel_grid(camera.width, camera.height)
        count = len(pixels)
        per_launch = max(1, min(settings.spp, MAX_RAYS_PER_LAUNCH // count))
        series = len(states) + len(states) - 1
        total = np.zeros((series, count, 3))
        squares = np.zeros((series, count, 3))
        rng = np.random.default_rng(settings.seed)
        sampler = mi.load_dict({"type": "independent"})
        done, launch = 0, 0
        while done < settings.spp:
            batch = min(per_launch, settings.spp - done)
            jitter = rng.uniform(-0.5, 0.5, (batch * count, 2))
            origins, directions, valid = camera_rays(camera, pose, np.tile(pixels, (batch, 1)) + jitter)
            rays = device_arrays.rays(origins, directions)
            values = []
            for state in states:
                state()
                # an opaque seed: a literal one is compiled into the path tracer's kernel, which
                # was then compiled again for every seed (about a second a render on 2 cores)
                sampler.seed(dr.opaque(mi.UInt32, (settings.seed * 1_000_003 + launch) % (1 << 32)), batch * count)
                value, _, _ = integrator.sample(scene, sampler, rays)
                samples = np.where(valid[:, None], _to_numpy(value), 0.0).reshape(batch, count, 3)
                values.append(np.nan_to_num(samples.astype(np.float64), nan=0.0, posinf=0.0))
            values += [v - values[0] for v in values[1:]]
            for k, samples in enumerate(values):
                total[k] += samples.sum(0)
                squares[k] += (samples**2).sum(0)
            done += batch
            launch += 1
        mean = total / settings.spp
        error = np.sqrt(np.maximum(squares / settings.spp - mean**2, 0.0) / max(settings.spp - 1, 1))
        shape = (camera.height, camera.width, 3)
        return [(m.reshape(shape).astype(np.float32), e.reshape(shape).astype(np.float32)) for m, e in zip(mean, error)]

    def render_difference(self, camera: Camera, world_from_camera: np.ndarray, settings: RenderSettings,
                          overrides: dict[str, LightOverride] | None = None) -> tuple[Render, Render, np.ndarray,
                                                                                         np.ndarray]:
        """L_r (real), L_{r+v} (real + virtual) and their difference with its standard error,
        rendered with the same rays and seeds. Returns (without, with, delta, delta_noise)."""
        cached = self._difference_renders(camera, world_from_camera, settings, overrides)
        without = Render(cached["r"], cached["r_noise"], self.gbuffer(camera, world_from_camera, "real", overrides))
        with_object = Render(cached["rv"], cached["rv_noise"],
                             self.gbuffer(camera, world_from_camera, "real+virtual", overrides))
        return without, with_object, cached["delta"], cached["delta_noise"]

    def difference(self, camera: Camera, world_from_camera: np.ndarray,
                   settings: RenderSettings) -> tuple[np.ndarray, np.ndarray]:
        """Path-traced differential rendering alone, (delta, delta_noise) (H, W, 3) each, as
        :meth:`render_difference` makes them but without the G-buffers: what a path tracer
        inserting the objects has to compute."""
        cached = self._difference_renders(camera, world_from_camera, settings, None)
        return cached["delta"], cached["delta_noise"]

    def _difference_renders(self, camera: Camera, world_from_camera: np.ndarray, settings: RenderSettings,
                            overrides: dict[str, LightOverride] | None) -> dict:
        """The images of :meth:`render_difference` by name (cached on disk where the renderer
        uses the cache)."""
        key = self._key("difference", camera, world_from_camera, "real+virtual", overrides, settings)
        cached = disk_cache.load(key) if self.use_cache else None
        if cached is None:
            # one scene with the virtual objects hidden, then shown: two loaded scenes list their
            # emitters in different orders, and the same random numbers then pick other lights
            scene = self.mitsuba_scene("real+virtual", overrides)
            switch = VirtualSwitch(scene, [o.name for o in self.scene.virtual_objects])
            try:
                (r, r_noise), (rv, rv_noise), (delta, delta_noise) = self._radiance(
                    scene, [lambda: switch.show(False), lambda: switch.show(True)], camera, world_from_camera, settings)
            finally:
                switch.show(True)
            cached = {"r": r, "r_noise": r_noise, "rv": rv, "rv_noise": rv_noise, "delta": delta,
                      "delta_noise": delta_noise}
            if self.use_cache:
                disk_cache.store(key, cached)
        return cached

    def gbuffer(self, camera: Camera, world_from_camera: np.ndarray, content: Content = "real",
                overrides: dict[str, LightOverride] | None = None) -> GBuffer:
        """Primary hits at pixel centres: position, shading normal, albedo, z-depth, glossiness."""
        scene = self.mitsuba_scene(content, overrides)
        origins, directions, valid = camera_rays(camera, world_from_camera, pixel_grid(camera.width, camera.height))
        si = scene.ray_intersect(device_arrays.rays(origins, directions), mi.RayFlags.All, coherent=True)
        bsdf = si.bsdf()
        found, reflectance = si.is_valid(), bsdf.eval_diffuse_reflectance(si)
        has_gloss = mi.has_flag(bsdf.flags(), mi.BSDFFlags.Glossy)
        dr.eval(found, reflectance, has_gloss, si.p, si.sh_frame.n)  # together: else each traces the rays again
        hit = np.asarray(found) & valid
        albedo = _to_numpy(reflectance)
        glossy = np.asarray(has_gloss) & hit
        position = _to_numpy(si.p)
        normal = _to_numpy(si.sh_frame.n)
        in_camera = transform_points(invert(world_from_camera), position.astype(np.float64))
        depth = np.where(hit, in_camera[:, 2], 0.0)
        shape = (camera.height, camera.width)
        zero = ~hit[:, None]
        return GBuffer(
            position=np.where(zero, 0.0, position).reshape(*shape, 3).astype(np.float32),
            normal=np.where(zero, 0.0, normal).reshape(*shape, 3).astype(np.float32),
            albedo=np.where(zero, 0.0, albedo).reshape(*shape, 3).astype(np.float32),
            depth=depth.reshape(shape).astype(np.float32),
            glossy=glossy.reshape(shape),
            hit=hit.reshape(shape),
        )

