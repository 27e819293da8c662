"""``arlight bench dnfi-client``: the client over the camera animation of thesis figure 6.9 on the
Cornell room (the camera approaches the Bunny from 11 % of the screen to all of it), with each
culling strategy, at 960x540 with 32 VALs from the server on the simulated rig.

Per frame and strategy: ``coverage``, ``active_light_fraction`` (pixel-light pairs the lists
hand to the pixels, over pixels x lights), ``visibility_tests`` (shadow-map lookups: one of
the virtual map for each pair inside the light's frustum, one of the real map for each pair
that goes on), ``frame_ms`` (G-buffer + shadow maps + culling + shading) and
``light_ms`` (culling + shading, the part the strategies change). Times are medians of
``repeats`` runs, the configurations taking turns; the G-buffer and shadow maps are shared by
the strategies of a frame. The light model is static, so after the first frames no shadow map
is stale; ``shadow_slice_update_ms`` is what one slice of each kind costs when lights move.

The strategies run with the client's shading kernel (``frames``, with its early-outs) and with
the thesis's shader (``thesis_kernel``: both shadow maps read at every pair facing the light,
the baseline of the thesis's 2.2x); each block has its own ``speedup_at_start`` and
``overhead_at_full`` of the best culling against the hemisphere test.
"""

from __future__ import annotations

import itertools
import logging
import time
from pathlib import Path

import numpy as np
from rich.table import Table

from arlight.core.pose import look_at
from arlight.core.timing import StepTimer
from arlight.dnfi.client.renderer import ClientRenderer, ClientSettings
from arlight.dnfi.server.pipeline import LightServer, ServerSettings
from arlight.dnfi.server.recording import read_rig
from arlight.dnfi.server.vals import ValSettings, extract_vals
from arlight.eval.augmentation_metrics import relative_rmse
from arlight.eval.light_comparison import method_models
from arlight.eval.machine import machine_info
from arlight.eval.simulated_client import SimulatedCamera, client_room, simulated_client
from arlight.world.builtin_scenes import builtin_scene
from arlight.world.fisheye_rig import simulate_fisheye_rig
from arlight.world.groundtruth import AugmentationTruth
from arlight.world.mobile_capture import pinhole_for
from arlight.world.renderer import RealityRenderer, RenderSettings

STRATEGIES = ("hemisphere", "npc", "occupancy", "tll")
KERNELS = {"early_out": True, "thesis": False}  # shade()'s early_out
log = logging.getLogger(__name__)


def light_model(out: Path, lights: int, resolution: int = 512, spp: int = 32):
    """The server's model of the simulated Cornell rig (one time step, cached renders), with the
    server and its intermediate atlases."""
    scene, base_dir = builtin_scene("cornell")
    rig = out / "cornell-rig"
    log.info("the Cornell rig and the server's light model (renders cached after the first run)")
    simulate_fisheye_rig(scene, base_dir, rig, 1, resolution, render=RenderSettings(spp=spp))
    recording = read_rig(rig)
    server = LightServer.for_recording(recording, ServerSettings(vals=ValSettings(clusters=lights)))
    model, frame = server.update(recording.images(0))
    return scene, base_dir, model, server, frame


VPL_SHIFTS = (0.0, 0.25, 0.5, 0.75)


def method_rmse(scene, base_dir, server, frame, lights: int, resolution: tuple[int, int], truth_spp: int,
                vpl_count: int = 512) -> dict:
    """Thesis figure 5.12: each light representation rendered by the client over the path-traced
    view without the object, against the path-traced view with it (same seeds), relative RMSE
    over the object and the pixels it changes. The VALs (``lights`` of them) and the VPLs come
    from the same server update. Where a VPL falls next to the object its 1 / r^2 peak decides
    the error, so the VPL methods are rendered with each of ``VPL_SHIFTS``' rotated sample sets
    and report the mean (``rel_rmse``) and the spread (``rel_rmse_each``)."""
    camera = pinhole_for(*resolution, scene.view.fov_y_deg)
    pose = look_at(np.asarray(scene.view.position), np.asarray(scene.view.look_at))
    world = RealityRenderer(scene, base_dir)
    renderer = ClientRenderer(client_room(world), SimulatedCamera(world), camera, ClientSettings(slices_per_frame=None))
    log.info("figure 5.12: the path-traced truth at %d spp (cached after the first run)",
             truth_spp)
    without, with_object, delta, delta_noise = world.render_difference(
        camera, pose, RenderSettings(spp=truth_spp, seed=5))
    model, _ = extract_vals(frame.atlas, frame.direct, ValSettings(clusters=lights))
    model.sh = server.project_sh(frame.indirect)
    errors: dict[str, list[float]] = {}
    counts: dict[str, int] = {}
    for shift in VPL_SHIFTS:
        for name, candidate in method_models(model, frame, server.project_sh, vpl_count, shift).items():
            if name in errors and not name.startswith("vpl"):
                continue  # VALs and PRT do not depend on the VPL sets
            gbuffer, _ = renderer.prepare(candidate, pose)
            truth = AugmentationTruth(without, with_object, gbuffer.virtual.astype(np.float32), delta, delta_noise,
                                      None)
            region = truth.changed_region() | gbuffer.virtual
            shaded = renderer.light(gbuffer, without.radiance, candidate, pose, "npc")
            errors.setdefault(name, []).append(relative_rmse(shaded.radiance, with_object.radiance, region))
            counts[name] = candidate.count
    return {name: {"rel_rmse": float(np.mean(values)), "rel_rmse_each": values, "lights": counts[name]}
            for name, values in errors.items()}


def run(out: Path, frames: int = 8, resolution: tuple[int, int] = (960, 540), lights: int = 32, tile: int = 16,
        repeats: int = 5) -> dict:
    """Run the benchmark; returns the figures (also written to ``out/dnfi-client.json``)."""
    scene, base_dir, model, server, frame = light_model(out, lights)
    camera = pinhole_for(*resolution, scene.view.fov_y_deg)
    renderer = ClientRenderer(*simulated_client(scene, base_dir, spp=4), camera, ClientSettings(tile=tile))
    poses = renderer.approach(frames)
    per_kernel = {kernel: {s: [] for s in STRATEGIES} for kernel in KERNELS}
    pixels = resolution[0] * resolution[1]
    renderer.prepare(model, poses[0])  # compile the kernels
    # static lights: the client has built every shadow map by the time the animation starts (one
    # slice per frame would still be rendering them in the first frames, a cost both strategies
    # share and that ``shadow_slice_update_ms`` reports on its own)
    renderer.maps.update(model.positions, None)
    for number, pose in enumerate(poses, 1):
        log.info("frame %d of %d: %d culling configurations x %d repeats",
                 number, len(poses), len(KERNELS) * len(STRATEGIES), repeats)
        renderer.timer = StepTimer()
        for _ in range(repeats):
            gbuffer, background = renderer.prepare(model, pose)
        shared = renderer.timer.medians_ms()
        configurations = list(itertools.product(KERNELS.items(), STRATEGIES))
        times: dict = {c: [] for c in configurations}
        shaded_by: dict = {}
        for _ in range(repeats):  # round robin: a shared machine's changing load falls on all alike
            for configuration in configurations:
                (_, early_out), strategy = configuration
                start = time.perf_counter()
                shaded_by[configuration] = renderer.light(gbuffer, background, model, pose, strategy, early_out)
                times[configuration].append((time.perf_counter() - start) * 1e3)
        for configuration in configurations:
            (kernel, _), strategy = configuration
            shaded, light_ms = shaded_by[configuration], float(np.median(times[configuration]))
            per_kernel[kernel][strategy].append({
                "coverage": gbuffer.coverage, "active_light_fraction": shaded.evaluated / (pixels * model.count),
                "visibility_tests": shaded.visibility_tests, "light_ms": light_ms,
                "frame_ms": shared["gbuffer"] + shared["shadow_maps"] + light_ms,
                "gbuffer_ms": shared["gbuffer"], "shadow_maps_ms": shared["shadow_maps"]})
    slice_ms = []
    for _ in range(repeats):  # the cost of one slice of each kind, when lights move
        renderer.maps.made_at[:] = np.nan
        start = time.perf_counter()
        renderer.maps.update(model.positions, 1)
        slice_ms.append((time.perf_counter() - start) * 1e3)
    figures = {"machine": machine_info(), "backend": machine_info()["backend"], "resolution": list(resolution),
               "lights": model.count, "tile": tile, **culling_gains(per_kernel["early_out"]),
               "thesis_kernel": culling_gains(per_kernel["thesis"]),
               "shadow_slice_update_ms": float(np.median(slice_ms))}
    figures["method_rmse"] = method_rmse(scene, base_dir, server, frame, 16, (320, 180), 256)
    return figures


def culling_gains(per_strategy: dict) -> dict:
    """One kernel's ``frames`` (per strategy, per frame), the ``best`` culling (the faster at
    the start) and its ``speedup_at_start`` and ``overhead_at_full`` against the hemisphere
    test, of the whole frame and (``_light_pass``) of culling and shading alone."""
    base = per_strategy["hemisphere"]
    best = min(STRATEGIES[1:], key=lambda s: per_strategy[s][0]["frame_ms"])
    gains = {"frames": per_strategy, "best": best}
    for name in ("frame_ms", "light_ms"):
        suffix = "" if name == "frame_ms" else "_light_pass"
        gains[f"speedup_at_start{suffix}"] = base[0][name] / per_strategy[best][0][name]
        gains[f"overhead_at_full{suffix}"] = per_strategy[best][-1][name] / base[-1][name] - 1.0
    return gains


def table(figures: dict) -> Table:
    """One row per frame: coverage, then frame and light-pass ms and active lights per strategy,
    then the thesis's shader's frame and light-pass ms per strategy."""
    t = Table(title=f"dnfi-client ({figures['resolution'][0]}x{figures['resolution'][1]}, {figures['lights']} VALs, "
                    f"{figures['backend']})")
    t.add_column("frame")
    t.add_column("coverage", justify="right")
    for strategy in STRATEGIES:
        t.add_column(f"{strategy} ms (light)", justify="right")
        t.add_column(f"{strategy} lights", justify="right")
    for strategy in STRATEGIES:
        t.add_column(f"thesis kernel {strategy}", justify="right")
    thesis = figures["thesis_kernel"]
    for index in range(len(figures["frames"]["hemisphere"])):
        row = [str(index), f"{figures['frames']['hemisphere'][index]['coverage']:.0%}"]
        for strategy in STRATEGIES:
            e = figures["frames"][strategy][index]
            row += [f"{e['frame_ms']:.0f} ({e['light_ms']:.0f})", f"{e['active_light_fraction']:.0%}"]
        for strategy in STRATEGIES:
            e = thesis["frames"][strategy][index]
            row.append(f"{e['frame_ms']:.0f} ({e['light_ms']:.0f})")
        t.add_row(*row)
    t.caption = "\n".join(
        f"{name}: best {gains['best']}, speed-up at start {gains['speedup_at_start']:.2f}x "
        f"(light pass {gains['speedup_at_start_light_pass']:.2f}x), overhead at full coverage "
        f"{gains['overhead_at_full']:.1%} (light pass {gains['overhead_at_full_light_pass']:.1%})"
        for name, gains in (("client kernel", figures), ("thesis kernel", thesis)))
    return t
