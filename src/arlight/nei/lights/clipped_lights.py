"""Clipped light sources brightened to what the room's shading says they emit (beyond the thesis).

A camera saturates the lights it sees: the reconstruction keeps their samples as lower bounds of
the radiance (:mod:`arlight.nei.acquisition.hash_grid`), so their captured power is too low,
often several times. The walls and the floor measured them nonetheless: a surface at x shows
L(x) = rho(x) (E_rest(x) + sum_k g_k E_k(x)) / pi, E_rest the irradiance from the cloud's
unclipped samples and E_k from light k's clipped samples as captured; too small a gain g_k
leaves light k's falloff and its shadows in the reflectance the material estimation infers.
Thesis section 7.6.5 names the symptom (the reflectance overshoots where lights are unmeasured).

Here each light is a connected set of clipped samples; its gain (at least 1: a clipped sample is
a lower bound) is the one that makes the reflectance flattest: over patches of one surface about
a metre wide, log rho(x) = log L(x) - log E(x; g) should be constant, up to the albedo's texture.
The patches' deviations from their means enter a Cauchy loss (scale 0.15 in log reflectance), so
albedo edges and the few points a model error misreads count little. E_rest comes from voxel
cone tracing with the same 64 directions at every point (neighbours share their sampling
error, which then cancels within a patch) and E_k from shadow rays to the light merged into
about 96 patches (:func:`light_patches`), aimed two voxels off the light's surface (aimed at
the surface itself, the voxel march stops in the light's own voxels short of it).

Across patches, those of one colour should have one reflectance (colour Retinex): the patches'
means, grouped by their chromaticity, join the loss (:func:`fit_gains`). The bench reports
the recovered gains beside the true ones (docs/results.md).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse
from scipy import optimize
from scipy.cluster.vq import kmeans2
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.colour import luminance
from arlight.core.pointcloud_io import PointCloud
from arlight.nei.environment.cone_tracing import VoxelConeTracer
from arlight.nei.environment.scene_volume import SceneVolume
from arlight.nei.environment.surface_sampling import below_horizon
from arlight.nei.lights.sampled_lights import sample_areas

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RecoverySettings:
    """link: metres between clipped samples of one light; least_samples: smaller clusters keep
    their radiance; clearance: metres a fit point stays away from every clipped sample (near a
    light, its few samples and its directional emission are the coarsest part of the model);
    patch_radius, patch_spacing (metres) and patch_points: the patches of one surface whose
    reflectance is made flat, drawn from a random pool of ``pool`` samples; directions: cones
    per point for E_rest; light_points: shadow rays per point and light; loss_scale: the Cauchy
    loss's scale (log reflectance); colour_groups: the patches are grouped by the chromaticity of
    their mean colour into this many groups (k-means), within which their mean reflectances
    should agree (0: each patch's mean is free; :func:`fit_gains`); significance: the share of
    the loss a light's gain must explain to be kept (:func:`fit_gains`); max_gain: the largest
    gain tried; volume_resolution: voxels along the room's longest side, at most
    (:func:`closed_resolution`)."""

    link: float = 0.05
    least_samples: int = 100
    clearance: float = 0.5
    patch_radius: float = 0.6
    patch_spacing: float = 0.5
    patch_points: int = 24
    pool: int = 100_000
    directions: int = 64
    light_points: int = 96
    loss_scale: float = 0.15
    colour_groups: int = 32
    significance: float = 0.01
    max_gain: float = 50.0
    volume_resolution: int = 256


@dataclass
class RecoveredLight:
    """One clipped light: centre (3,) metres; indices (S,) of its samples in the cloud; gain
    (their radiance's factor)."""

    centre: np.ndarray
    indices: np.ndarray
    gain: float

    @property
    def samples(self) -> int:
        return len(self.indices)

    def to_json(self) -> dict:
        return {"centre": [round(float(v), 3) for v in self.centre], "samples": self.samples,
                "gain": round(self.gain, 3)}


@dataclass
class LightRecovery:
    """The lights found and their gains; fit_points and patches: what the gains were fitted to."""

    lights: list[RecoveredLight] = field(default_factory=list)
    fit_points: int = 0
    patches: int = 0

    def to_json(self) -> dict:
        return {"lights": [light.to_json() for light in self.lights], "fit_points": self.fit_points,
                "patches": self.patches}


def clipped_lights(cloud: PointCloud, link: float, least_samples: int) -> list[np.ndarray]:
    """The cloud's clipped samples grouped into lights: index arrays into ``cloud``, samples
    closer than ``link`` metres joined; groups of fewer than ``least_samples`` left out;
    largest first."""
    clipped = np.flatnonzero(cloud.clipped)
    if len(clipped) < least_samples:
        return []
    pairs = cKDTree(cloud.positions[clipped]).query_pairs(link, output_type="ndarray")
    graph = scipy.sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(clipped),) * 2)
    _, label = connected_components(graph, directed=False)
    sizes = np.bincount(label)
    return [clipped[label == k] for k in np.argsort(-sizes) if sizes[k] >= least_samples]


def fit_patches(cloud: PointCloud, avoid: np.ndarray, s: RecoverySettings,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Patches of unclipped samples at least ``s.clearance`` from the samples ``avoid`` (indices),
    drawn from a random pool of at most ``s.pool`` of them: one centre per ``s.patch_spacing``
    cube, ``s.patch_points`` samples within ``s.patch_radius`` of it whose normals are within
    25 degrees of its own (one surface). Returns (sample indices, patch of each), (F,) each."""
    unclipped = np.flatnonzero(~cloud.clipped)
    pool = rng.choice(unclipped, min(len(unclipped), s.pool), replace=False)
    if len(avoid) and len(pool):
        distance, _ = cKDTree(cloud.positions[avoid]).query(cloud.positions[pool], distance_upper_bound=s.clearance)
        pool = pool[~np.isfinite(distance)]
    if len(pool) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    _, first = np.unique(np.floor(cloud.positions[pool] / s.patch_spacing).astype(np.int64), axis=0,
                         return_index=True)
    tree = cKDTree(cloud.positions[pool])
    members, patch = [], []
    for centre in pool[first]:
        near = pool[tree.query_ball_point(cloud.positions[centre], s.patch_radius)]
        near = near[cloud.normals[near] @ cloud.normals[centre] > np.cos(np.radians(25.0))]
        if len(near) >= s.patch_points:
            members.append(rng.choice(near, s.patch_points, replace=False))
            patch.append(np.full(s.patch_points, len(patch)))
    if not members:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(members), np.concatenate(patch)


def hemisphere_lattice(count: int) -> np.ndarray:
    """``count`` cosine-distributed unit directions (count, 3) about +z, a Fibonacci lattice."""
    i = np.arange(count) + 0.5
    u, phi = i / count, 2.0 * np.pi * ((i * 0.6180339887498949) % 1.0)
    r = np.sqrt(u)
    return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1.0 - u)], axis=1)


def environment_irradiance(tracer: VoxelConeTracer, positions: np.ndarray, normals: np.ndarray,
                           directions: int) -> np.ndarray:
    """E / pi ``(P, 3)`` at P surface points (positions, unit normals ``(P, 3)``) from ``directions``
    cones each, the same lattice about every normal (:func:`hemisphere_lattice`)."""
    local = hemisphere_lattice(directions)
    count = len(positions)
    n = device_arrays.vectors(np.repeat(normals, directions, axis=0))
    w = mi.Frame3f(n).to_world(device_arrays.vectors(np.tile(local, (count, 1))))
    solid_angle = below_horizon(n, w, device_arrays.floats(np.tile(np.pi / (directions * local[:, 2]), count)),
                                tracer.horizon)
    origins = device_arrays.points(np.repeat(positions, directions, axis=0)) + n * (1.5 * tracer.volume.voxel)
    radiance = device_arrays.host(tracer.query(origins, w, solid_angle).radiance)
    return radiance.reshape(count, directions, 3).mean(axis=1)


def patch_irradiance(tracer: VoxelConeTracer, positions: np.ndarray, normals: np.ndarray, light_positions: np.ndarray,
                     light_normals: np.ndarray, light_power: np.ndarray, chunk: int = 4000) -> np.ndarray:
    """E / pi ``(P, 3)`` at P surface points (positions, unit normals ``(P, 3)``) from M light
    samples (positions, unit normals ``(M, 3)``, radiance x area ``(M, 3)``): cos x cos' / d^2
    where a voxel-marched ray to two voxels off the light's surface arrives."""
    voxel = float(tracer.volume.voxel)
    total = np.zeros((len(positions), 3))
    m = len(light_positions)
    for start in range(0, len(positions), chunk):
        p, n = positions[start:start + chunk], normals[start:start + chunk]
        origins = np.repeat(p + n * (1.5 * voxel), m, axis=0)
        facing = np.tile(light_normals, (len(p), 1))
        target = np.tile(light_positions, (len(p), 1))
        facing *= np.where(np.einsum("ij,ij->i", facing, target - origins) > 0, -1.0, 1.0)[:, None]
        to_light = target + facing * (2.0 * voxel) - origins
        distance = np.linalg.norm(to_light, axis=1)
        w = to_light / distance[:, None]
        cos_here = np.einsum("ij,ij->i", np.repeat(n, m, axis=0), w)
        cos_there = -np.einsum("ij,ij->i", facing, w)
        reached = device_arrays.host(tracer.query(device_arrays.points(origins), device_arrays.vectors(w),
                                                  dr.zeros(mi.Float, len(w))).distance)
        seen = (reached >= distance - 3.0 * voxel) & (cos_here > 0)
        geometry = np.where(seen, cos_here * cos_there / distance**2, 0.0).reshape(len(p), m)
        total[start:start + chunk] = geometry @ light_power / np.pi
    return total


def light_patches(cloud: PointCloud, samples: np.ndarray, area: np.ndarray,
                  count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A light's samples (indices into ``cloud``, their ``area`` in m^2) merged into about
    ``count`` patches on a grid of cubes as wide as sqrt(total area / count): each patch at its
    samples' mean position and normal, with their summed radiance x area, so the patches carry
    the light's power and its pattern. Returns positions, unit normals and radiance x area, (M,
    3) each (a random subset of the samples instead moves the gain from draw to draw)."""
    side = np.sqrt(max(float(area.sum()), 1e-12) / count)
    _, cell = np.unique(np.floor(cloud.positions[samples] / side).astype(np.int64), axis=0, return_inverse=True)
    cell = cell.ravel()
    weight = np.bincount(cell).astype(np.float64)[:, None]
    position = np.stack([np.bincount(cell, cloud.positions[samples, a]) for a in range(3)], axis=1) / weight
    normal = np.stack([np.bincount(cell, cloud.normals[samples, a]) for a in range(3)], axis=1)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    power = np.stack([np.bincount(cell, cloud.radiance[samples, c] * area) for c in range(3)], axis=1)
    return position, normal, power


def fit_gains(observed: np.ndarray, rest: np.ndarray, lights: np.ndarray, patch: np.ndarray,
              s: RecoverySettings, group: np.ndarray | None = None) -> np.ndarray:
    """The gains (K,) in [1, s.max_gain] that make log(observed / (rest + lights @ gains)) flattest
    within each patch (Cauchy loss of the deviations from the patch means): observed and rest
    (F,) luminances, lights (F, K), patch (F,) ints. group: (patches,) ints, patches whose colour
    says they are of one material (:func:`colour_groups`): the deviations of their means from
    their group's mean enter the same loss, each counted as many times as its patch has points.
    A light whose gain going back to 1 would cost less than ``s.significance`` of the loss at
    gains 1 keeps 1, and the others are fitted again: the shading barely depends on it, so its
    gain would be whatever the noise asks for (saturated white cabinets are clusters too, and
    their gains would run to the bound).

    The flatness within patches alone tells the gains apart only faintly. Across patches of one
    colour, as colour Retinex has it (a change of reflectance comes with a change of colour, a
    change of shading does not), the lights' falloff over metres is seen too."""
    count = np.bincount(patch).astype(np.float64)
    free = np.ones(lights.shape[1], bool)
    groups = 0 if group is None else int(group.max()) + 1
    group_size = np.bincount(group, minlength=groups).astype(np.float64) if groups else None

    def cauchy(x: np.ndarray) -> np.ndarray:
        return np.log1p((x / s.loss_scale) ** 2)

    def loss(log_gains: np.ndarray) -> float:
        residual = np.log(observed) - np.log(np.maximum(rest + lights @ np.exp(log_gains), 1e-9))
        means = np.bincount(patch, residual) / count
        total = float(np.sum(cauchy(residual - means[patch])))
        if groups:
            group_means = np.bincount(group, means, minlength=groups) / np.maximum(group_size, 1.0)
            total += float(np.sum(count * cauchy(means - group_means[group])))
        return total

    at_one = loss(np.zeros(lights.shape[1]))
    log_gains = np.zeros(lights.shape[1])
    while free.any():
        def partial(x: np.ndarray) -> float:
            full = np.zeros(lights.shape[1])
            full[free] = x
            return loss(full)

        bounds = [(0.0, np.log(s.max_gain))] * int(free.sum())
        starts = [np.full(int(free.sum()), np.log(g)) for g in (1.0, 2.0, 4.0, 8.0)]
        best = min((optimize.minimize(partial, x, method="L-BFGS-B", bounds=bounds) for x in starts),
                   key=lambda r: r.fun)
        log_gains = np.zeros(lights.shape[1])
        log_gains[free] = best.x
        weak = []
        for k in np.flatnonzero(free):
            back = log_gains.copy()
            back[k] = 0.0
            if loss(back) - best.fun < s.significance * at_one:
                weak.append(k)
        if not weak:
            break
        free[weak] = False
    log_gains[~free] = 0.0
    return np.exp(log_gains)


def colour_groups(colours: np.ndarray, groups: int, rng: np.random.Generator) -> np.ndarray | None:
    """The patches' mean colours (P, 3) grouped by chromaticity, log(c / mean(c)), into
    ``groups`` k-means groups: (P,) ints (None for 0 groups or fewer patches than twice that)."""
    if groups <= 0 or len(colours) < 2 * groups:
        return None
    positive = np.maximum(np.asarray(colours, np.float64), 1e-6)
    chromaticity = np.log(positive / positive.mean(axis=1, keepdims=True))
    _, label = kmeans2(chromaticity, groups, minit="++", seed=rng)
    return np.unique(label, return_inverse=True)[1].ravel()  # empty groups left out


def closed_resolution(cloud: PointCloud, s: RecoverySettings, rng: np.random.Generator) -> int:
    """Voxels along the cloud's longest side: ``s.volume_resolution``, fewer where the samples lie
    so far apart that a surface's voxels would not close (voxels at least 1.5 times the median
    distance between neighbouring samples), and rays would pass through walls."""
    some = rng.choice(len(cloud), min(len(cloud), 5000), replace=False)
    spacing = float(np.median(cKDTree(cloud.positions).query(cloud.positions[some], k=2)[0][:, 1]))
    extent = float((cloud.positions.max(axis=0) - cloud.positions.min(axis=0)).max())
    return int(np.clip(extent / max(1.5 * spacing, 1e-9) + 2, 8, s.volume_resolution))


def recover_clipped_lights(cloud: PointCloud, settings: RecoverySettings = RecoverySettings(),
                           seed: int = 0) -> tuple[PointCloud, LightRecovery]:
    """The cloud with each clipped light's samples scaled by its fitted gain (still marked
    clipped), and what was found. A cloud without such a light, or without surfaces far enough
    from it to fit to, comes back as it is."""
    s = settings
    lights = clipped_lights(cloud, s.link, s.least_samples)
    if not lights:
        return cloud, LightRecovery()
    rng = np.random.default_rng(seed)
    members, patch = fit_patches(cloud, np.flatnonzero(cloud.clipped), s, rng)
    observed = luminance(cloud.radiance[members]).astype(np.float64)
    lit = observed > 1e-6
    members, observed = members[lit], observed[lit]
    patch = np.unique(patch[lit], return_inverse=True)[1].ravel()
    if len(np.unique(patch)) < 2 * len(lights):
        log.warning("clipped lights kept as captured: only %d surface patches to fit their gains to", patch.max(initial=-1) + 1)
        return apply_gains(cloud, lights, np.ones(len(lights)))
    unlit = cloud.radiance.copy()
    unlit[cloud.clipped] = 0.0  # still there to block light, their light comes by the shadow rays
    tracer = VoxelConeTracer(SceneVolume.build(PointCloud(cloud.positions, cloud.normals, unlit, cloud.confidence,
                                                          cloud.clipped), closed_resolution(cloud, s, rng)))
    at, facing = cloud.positions[members].astype(np.float64), cloud.normals[members].astype(np.float64)
    rest = luminance(environment_irradiance(tracer, at, facing, s.directions))
    area = sample_areas(cloud.positions, np.concatenate(lights))
    per_light, start = [], 0
    for samples in lights:
        share = area[start:start + len(samples)]
        start += len(samples)
        per_light.append(luminance(patch_irradiance(tracer, at, facing,
                                                    *light_patches(cloud, samples, share, s.light_points))))
    count = np.bincount(patch).astype(np.float64)[:, None]
    colours = np.stack([np.bincount(patch, cloud.radiance[members, c]) for c in range(3)], axis=1) / count
    gains = fit_gains(observed, rest, np.stack(per_light, axis=1), patch, s, colour_groups(colours, s.colour_groups, rng))
    return apply_gains(cloud, lights, gains, len(members), int(patch.max()) + 1)


def apply_gains(cloud: PointCloud, lights: list[np.ndarray], gains, fit_points: int = 0,
                patches: int = 0) -> tuple[PointCloud, LightRecovery]:
    """The cloud with the samples of each light (index arrays, :func:`clipped_lights`) scaled by
    its gain, and the recovery that says so (fit_points, patches: what the gains were fitted to)."""
    radiance = cloud.radiance.copy()
    for samples, gain in zip(lights, gains):
        radiance[samples] *= np.float32(gain)  # the same rounding whether the gain was fitted or read back
    found = [RecoveredLight(cloud.positions[i].mean(axis=0), i, float(g)) for i, g in zip(lights, gains)]
    for light in found:
        log.info("clipped light at %s (%d samples): gain %.2f", np.round(light.centre, 2), light.samples, light.gain)
    return (PointCloud(cloud.positions, cloud.normals, radiance.astype(np.float32), cloud.confidence, cloud.clipped),
            LightRecovery(found, fit_points, patches))


def cached_recovery(cloud: PointCloud, cache: Path, settings: RecoverySettings = RecoverySettings(),
                    seed: int = 0) -> tuple[PointCloud, LightRecovery]:
    """:func:`recover_clipped_lights`, its gains kept in the JSON file ``cache`` (beside the
    reconstruction: the fit takes seconds) under a hash of the cloud, the settings
    and the seed; a cache for another cloud or settings, or one that cannot be read, is fitted
    again and rewritten (a folder that cannot be written to only logs a warning)."""
    digest = cloud.digest()
    digest.update(repr((settings, seed)).encode())
    key = digest.hexdigest()
    try:
        stored = json.loads(Path(cache).read_text())
        if stored.get("key") == key:
            lights = clipped_lights(cloud, settings.link, settings.least_samples)
            if len(lights) == len(stored["gains"]):
                return apply_gains(cloud, lights, stored["gains"], stored["fit_points"], stored["patches"])
    except (OSError, ValueError, KeyError, TypeError):
        pass  # no cache yet, or not one of ours: fit
    recovered, recovery = recover_clipped_lights(cloud, settings, seed)
    try:
        Path(cache).write_text(json.dumps({"key": key, "gains": [light.gain for light in recovery.lights],
                                           **recovery.to_json()}, indent=1))
    except OSError as error:
        log.warning("could not keep the clipped lights' gains in %s: %s", cache, error)
    return recovered, recovery
