"""``arlight bench dnfi-server``: the server on the simulated Cornell rig (table 5.1 settings:
atlas 1024^2, 4 cameras, 4k samples, 16 clusters, 20 iterations), its irradiance against path
tracing, the VALs' jitter under static light, how closely they follow a moving light, and the
message size; each at the thesis's tau 0.9 and at 0.3, with and without the atlas's running
average.

The VALs' irradiance at a probe is shadowed by the reconstructed geometry, as a client's shadow
maps shade it. The issue's error figure is the median over the probes that see the lights: at
least SEES_LIGHT of their path-traced irradiance comes straight from the emitters (the others,
the object's sideways probes, see mostly walls); the median over all probes is reported too."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.table import Table

from arlight.core import sh
from arlight.core.backend import mi
from arlight.core.sampling import hammersley, sample_cosine_hemisphere, to_world
from arlight.dnfi.client.shadow_maps import RAY_START
from arlight.dnfi.codec import encode
from arlight.dnfi.light_model import LightModel
from arlight.dnfi.server.pipeline import LightServer, ServerSettings
from arlight.dnfi.server.recording import read_rig
from arlight.eval.machine import machine_info
from arlight.world.builtin_scenes import builtin_scene
from arlight.world.fisheye_rig import DynamicLight, simulate_fisheye_rig
from arlight.world.renderer import RealityRenderer, RenderSettings

STEPS = ("update_atlas_geometry", "render_depth", "camera_footprints", "sh_setup", "dilation", "acquire_color",
         "project_into_atlas", "combine_atlas",
         "find_threshold", "split_atlas", "sampling", "kmeans", "integrate_clusters", "sh_projection")


SEES_LIGHT = 0.25  # a probe sees the lights when at least this share of its irradiance comes from them directly


def path_traced_irradiance(renderer: RealityRenderer, points: np.ndarray, normals: np.ndarray,
                           samples: int = 4096, seed: int = 0, max_depth: int = 8) -> np.ndarray:
    """Irradiance (N, 3) at points with normals by cosine-weighted path tracing of the real scene;
    ``max_depth`` 1 gives the light that comes straight from the emitters."""
    scene = renderer.mitsuba_scene("real")
    integrator = mi.load_dict({"type": "path", "max_depth": max_depth})
    local = sample_cosine_hemisphere(hammersley(samples))
    out = []
    for point, normal in zip(points, normals):
        directions = to_world(local, np.tile(normal, (samples, 1)))
        origins = np.tile(point + 1e-3 * normal, (samples, 1))
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(seed, samples)
        value, _, _ = integrator.sample(scene, sampler, mi.Ray3f(mi.Point3f(*origins.T.astype(np.float32)),
                                                                 mi.Vector3f(*directions.T.astype(np.float32))))
        out.append(np.pi * np.asarray(value).T.mean(axis=0))  # E = pi * mean L under cosine sampling
    return np.asarray(out)


def probes(centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Probe points (9, 3) and normals: the object's centre facing up and sideways, and four floor
    points 0.6 m around it facing up."""
    normals = np.array([[0, 1.0, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, -1]])
    floor = np.array([[centre[0] + dx, 0.0, centre[2] + dz] for dx, dz in ((0.6, 0), (-0.6, 0), (0, 0.6), (0, -0.6))])
    return np.vstack([np.tile(centre, (len(normals), 1)), floor]), np.vstack([normals, np.tile([0, 1.0, 0], (4, 1))])


def val_visibility(server: LightServer, model: LightModel, points: np.ndarray, start: float = RAY_START) -> np.ndarray:
    """(N, M) 1 where VAL m is visible from point n through the reconstructed geometry, as the
    client's shadow maps see it (rays stop ``start`` short of the light, see ShadowMaps), else 0."""
    offset = model.positions[None, :, :] - points[:, None, :]
    distance = np.linalg.norm(offset, axis=2)
    directions = (offset / np.maximum(distance, 1e-9)[..., None]).reshape(-1, 3)
    origins = np.repeat(points, model.count, axis=0) + 1e-3 * directions
    hit_distance, _, hit = server.mesh.trace(origins, directions)
    blocked = hit & (hit_distance < distance.ravel() - start)
    return (~blocked).reshape(distance.shape).astype(np.float64)


def accuracy(recording, settings: ServerSettings, truth: np.ndarray, points: np.ndarray, normals: np.ndarray,
             frames: int) -> tuple[np.ndarray, float | None, LightServer, LightModel]:
    """Relative irradiance error (N,) of VALs (shadowed by the reconstructed geometry, as a client
    shades) plus SH at the probes, and the mean VAL movement (mm) between consecutive frames of a
    static light."""
    server = LightServer.for_recording(recording, settings)
    models = [server.update(recording.images(t), float(t))[0] for t in range(frames)]
    jitter = [np.linalg.norm(b.positions - a.positions, axis=1).mean() * 1e3 for a, b in zip(models, models[1:])
              if a.count == b.count]
    model = models[-1]
    predicted = model.irradiance(points, normals, val_visibility(server, model, points)) + \
        sh.evaluate(sh.irradiance_from_radiance(model.sh[0]), normals)
    relative = np.linalg.norm(predicted - truth, axis=1) / np.linalg.norm(truth, axis=1)
    return relative, (float(np.mean(jitter)) if jitter else None), server, model


def follow(out: Path, settings: ServerSettings, frames: int = 4, resolution: int = 256, spp: int = 16) -> list[float]:
    """How far (mm) the VALs' centre is from the ceiling light's true centre while the light
    slides 0.72 m over ``frames`` time steps: per frame, the intensity-weighted centre of the VALs
    within 0.5 m of the light (inf when there is none)."""
    scene, base_dir = builtin_scene("cornell")
    moving = DynamicLight("ceiling_light", "move")
    rig = out / "cornell-rig-moving"
    simulate_fisheye_rig(scene, base_dir, rig, frames, resolution, render=RenderSettings(spp=spp), dynamic=moving)
    recording = read_rig(rig)
    start = np.asarray(next(e.center for e in scene.emitters if e.name == moving.emitter), np.float64)
    server = LightServer.for_recording(recording, settings)
    errors = []
    for t in range(frames):
        model, _ = server.update(recording.images(t), float(t))
        truth = start + np.asarray(moving.override(t, frames)[moving.emitter].offset)
        near = np.linalg.norm(model.positions - truth, axis=1) < 0.5
        if not near.any():
            errors.append(float("inf"))
            continue
        centre = np.average(model.positions[near], axis=0, weights=model.intensity[near].sum(1))
        errors.append(float(np.linalg.norm(centre - truth) * 1e3))
    return errors


SETUP = ("update_atlas_geometry", "render_depth", "camera_footprints", "sh_setup")


def per_update_ms(medians: dict[str, float]) -> float:
    """The sum of the per-update steps' medians (ms)."""
    return float(sum(ms for step, ms in medians.items() if step in STEPS and step not in SETUP))


VARIANTS = {"tau 0.3": {"tau": 0.3}, "tau 0.9, no running average": {"smoothing": 1.0},
            "tau 0.3, no running average": {"tau": 0.3, "smoothing": 1.0}}


def run(out: Path, frames: int = 5, resolution: int = 512, spp: int = 32, atlas: int = 1024) -> dict:
    """Run the benchmark; returns the figures (also written to ``out/dnfi-server.json``)."""
    scene, base_dir = builtin_scene("cornell")
    rig = out / "cornell-rig-static"
    # static light; each time step is rendered with its own seed, so frames differ only by noise
    simulate_fisheye_rig(scene, base_dir, rig, frames, resolution, render=RenderSettings(spp=spp))
    recording = read_rig(rig)
    points, probe_normals = probes(recording.object_centres[0])
    renderer = RealityRenderer(scene, base_dir)
    truth = path_traced_irradiance(renderer, points, probe_normals)
    direct_share = (path_traced_irradiance(renderer, points, probe_normals, max_depth=1).sum(1) / truth.sum(1))
    sees_light = direct_share >= SEES_LIGHT
    settings = ServerSettings(atlas=atlas)
    per_probe, jitter, server, model = accuracy(recording, settings, truth, points, probe_normals, frames)
    variants = {}
    for name, change in VARIANTS.items():
        variant = ServerSettings(atlas=atlas, **change)
        errors, j, variant_server, _ = accuracy(recording, variant, truth, points, probe_normals, frames)
        variants[name] = {"irradiance_rel_error": float(np.median(errors[sees_light])),
                          "irradiance_rel_error_all_probes": float(np.median(errors)), "val_jitter_mm": j,
                          "follow_error_mm": follow(out, variant),
                          "total_ms": per_update_ms(variant_server.timer.medians_ms())}
    medians = server.timer.medians_ms()
    return {
        "machine": machine_info(), "backend": machine_info()["backend"],
        "settings": {"atlas": atlas, "cameras": len(recording.cameras), "image": resolution, "samples": 4096,
                     "clusters": 16, "iterations": 20, "tau": settings.tau, "smoothing": settings.smoothing,
                     "frames": frames},
        "steps_ms": {k: medians[k] for k in STEPS if k in medians},
        "total_ms": per_update_ms(medians),
        "setup_ms": float(sum(medians[s] for s in SETUP)),
        "irradiance_rel_error": float(np.median(per_probe[sees_light])),
        "irradiance_rel_error_all_probes": float(np.median(per_probe)),
        "irradiance_rel_error_per_probe": [float(e) for e in per_probe],
        "probe_direct_share": [float(d) for d in direct_share],
        "val_jitter_mm": jitter,
        "follow_error_mm": follow(out, settings),
        "variants": variants,
        "bytes_per_model": len(encode(model)),
        "vals": model.count,
    }


def table(figures: dict) -> Table:
    t = Table(title="dnfi-server")
    for column in ("figure", "value", "target"):
        t.add_column(column, justify="left" if column == "figure" else "right")
    rows = [("total_ms per update (atlas 1024^2, 4 cameras)", f"{figures['total_ms']:.0f}", "<= 47 (aim 25)"),
            ("setup_ms (atlas geometry, depth maps, footprints; once)", f"{figures['setup_ms']:.0f}", ""),
            (f"irradiance_rel_error (median of the {sum(d >= SEES_LIGHT for d in figures['probe_direct_share'])} "
             "probes that see the lights)", f"{figures['irradiance_rel_error']:.1%}", "<= 10 %"),
            ("irradiance_rel_error_all_probes (median of 9)", f"{figures['irradiance_rel_error_all_probes']:.1%}", ""),
            ("val_jitter_mm (static light)", f"{figures['val_jitter_mm']:.2f}", "<= 1"),
            ("follow_error_mm (moving light, per frame)", " ".join(f"{e:.0f}" for e in figures["follow_error_mm"]), ""),
            *[(f"  {name}: ms / error (all) / jitter mm / follow mm",
               f"{v['total_ms']:.0f} / {v['irradiance_rel_error']:.1%} ({v['irradiance_rel_error_all_probes']:.1%}) / "
               f"{v['val_jitter_mm']:.2f} / "
               + " ".join(f"{e:.0f}" for e in v["follow_error_mm"]), "")
              for name, v in figures["variants"].items()],
            ("bytes_per_model", str(figures["bytes_per_model"]), "32 + 32 M + 108 K")]
    for name, ms in figures["steps_ms"].items():
        rows.append((f"  {name}", f"{ms:.1f}", ""))
    for row in rows:
        t.add_row(*row)
    return t
