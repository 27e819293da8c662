"""``arlight bench dnfi-server``: the server on the simulated Cornell rig (table 5.1 settings:
atlas 1024^2, 4 cameras, 4k samples, 16 clusters, 20 iterations), its irradiance against path
tracing, the VALs' jitter under static light, how closely they follow a moving light, and the
message size; each at the thesis's tau 0.9 and at 0.3, with and without the atlas's running
average."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.table import Table

from arlight.core import sh
from arlight.core.backend import mitsuba
from arlight.core.sampling import hammersley, sample_cosine_hemisphere, to_world
from arlight.dnfi.codec import encode
from arlight.dnfi.light_model import LightModel
from arlight.dnfi.recording import read_rig
from arlight.dnfi.server import LightServer, ServerSettings
from arlight.eval.machine import machine_info
from arlight.world.builtin_scenes import builtin_scene
from arlight.world.fisheye_rig import DynamicLight, simulate_fisheye_rig
from arlight.world.renderer import RealityRenderer, RenderSettings

STEPS = ("update_atlas_geometry", "render_depth", "camera_footprints", "sh_setup", "dilation", "acquire_color",
         "project_into_atlas", "combine_atlas",
         "find_threshold", "split_atlas", "sampling", "kmeans", "integrate_clusters", "sh_projection")


def path_traced_irradiance(renderer: RealityRenderer, points: np.ndarray, normals: np.ndarray,
                           samples: int = 4096, seed: int = 0) -> np.ndarray:
    """Irradiance (N, 3) at points with normals by cosine-weighted path tracing of the real scene."""
    mi = mitsuba()
    scene = renderer.mitsuba_scene("real")
    integrator = mi.load_dict({"type": "path", "max_depth": 8})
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


def accuracy(recording, settings: ServerSettings, truth: np.ndarray, points: np.ndarray, normals: np.ndarray,
             frames: int) -> tuple[float, list[float], float | None, LightServer, LightModel]:
    """Median relative irradiance error of VALs + SH at the probes, per-probe errors, and the mean
    VAL movement (mm) between consecutive frames of a static light."""
    server = LightServer.for_recording(recording, settings)
    models = [server.update(recording.images(t), float(t))[0] for t in range(frames)]
    jitter = [np.linalg.norm(b.positions - a.positions, axis=1).mean() * 1e3 for a, b in zip(models, models[1:])
              if a.count == b.count]
    model = models[-1]
    predicted = model.irradiance(points, normals) + sh.evaluate(sh.irradiance_from_radiance(model.sh[0]), normals)
    relative = np.linalg.norm(predicted - truth, axis=1) / np.linalg.norm(truth, axis=1)
    return float(np.median(relative)), [float(r) for r in relative], (float(np.mean(jitter)) if jitter else None), \
        server, model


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
    truth = path_traced_irradiance(RealityRenderer(scene, base_dir), points, probe_normals)
    settings = ServerSettings(atlas=atlas)
    error, per_probe, jitter, server, model = accuracy(recording, settings, truth, points, probe_normals, frames)
    variants = {}
    for name, change in VARIANTS.items():
        variant = ServerSettings(atlas=atlas, **change)
        e, _, j, variant_server, _ = accuracy(recording, variant, truth, points, probe_normals, frames)
        variants[name] = {"irradiance_rel_error": e, "val_jitter_mm": j, "follow_error_mm": follow(out, variant),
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
        "irradiance_rel_error": error,
        "irradiance_rel_error_per_probe": per_probe,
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
            ("irradiance_rel_error (median of 9 probes)", f"{figures['irradiance_rel_error']:.1%}", "<= 10 %"),
            ("val_jitter_mm (static light)", f"{figures['val_jitter_mm']:.2f}", "<= 1"),
            ("follow_error_mm (moving light, per frame)", " ".join(f"{e:.0f}" for e in figures["follow_error_mm"]), ""),
            *[(f"  {name}: ms / error / jitter mm / follow mm",
               f"{v['total_ms']:.0f} / {v['irradiance_rel_error']:.1%} / {v['val_jitter_mm']:.2f} / "
               + " ".join(f"{e:.0f}" for e in v["follow_error_mm"]), "")
              for name, v in figures["variants"].items()],
            ("bytes_per_model", str(figures["bytes_per_model"]), "32 + 32 M + 108 K")]
    for name, ms in figures["steps_ms"].items():
        rows.append((f"  {name}", f"{ms:.1f}", ""))
    for row in rows:
        t.add_row(*row)
    return t
