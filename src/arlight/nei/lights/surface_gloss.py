"""The gloss of the real surfaces, fitted to how their colour changes with the view over a capture
(beyond the thesis, whose eq. 7.6 to 7.8 take every real surface as Lambertian, so that a virtual
object never shows in a glossy table top).

Model: a surface point seen from the direction v sends

    L(v) = L_d + k_s S(r),

L_d the same towards every view (the Lambertian part), r the mirror direction of v about the
normal and S(r) the mean radiance the environment sends into a cone of ``aperture`` steradians
about r; k_s is grey (a dielectric's coat). Over the frames of a capture, compensated into
reference space against the reconstruction as the augmentation does, each surface cell of
``cell`` metres gathers its observations of luminance L and S; within a cell L_d is one value, so
k_s is the slope of L on S: cov(L, S) / var(S). One cell holds too few views to tell, so the
covariance sums are pooled over the cells within ``radius`` whose normals agree; a cell keeps its
k_s where a t-test of that slope, clustered by frame, rejects 0 (:func:`fit_gloss`), and is
matte (0) elsewhere. With ``fresnel`` S is weighted by the coat's Fresnel curve
(:func:`fresnel_shape`) and k_s is its value at normal incidence.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import scipy.sparse
from scipy.spatial import cKDTree

from arlight.capture.frame import Capture, FrameError
from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.cameras import pixel_grid
from arlight.core.colour import luminance
from arlight.core.pointcloud_io import PointCloud
from arlight.nei.acquisition.pipeline import AcquisitionPipeline, AcquisitionSettings, clipped_near
from arlight.nei.environment.cone_tracing import VoxelConeTracer
from arlight.nei.environment.scene_volume import SceneVolume
from arlight.nei.environment.surface_sampling import below_horizon
from arlight.nei.lights.coat import DIELECTRIC_F0, fresnel_shape

log = logging.getLogger(__name__)

_KEY_BITS = 21
_KEY_OFFSET = 1 << (_KEY_BITS - 1)


@dataclass(frozen=True)
class GlossSettings:
    """cell: the edge (m) of the cells k_s is fitted per; radius: metres over which the cells'
    regressions are pooled; normal_agreement: the least cosine between the normals of pooled
    cells; aperture: the solid angle (sr) of the mirror cone S averages over; frames: at most this
    many of the capture's frames, evenly spaced; least_views: the least frames a cell, and a
    pooled neighbourhood, must be seen in; tolerance, max_specular: how far an observation may be
    from its cell's median and still count (:func:`plausible`), max_specular also the largest
    k_s; false_alarm: the level of the t-test a cell's slope must pass to be glossy;
    volume_resolution: voxels along the room's longest side of the VCT volume S is looked up in;
    offset: metres the cones start off the surface; fresnel: S weighted by the coat's Fresnel
    curve (:func:`fresnel_shape`), k_s then its value at normal incidence."""

    cell: float = 0.03
    radius: float = 0.15
    normal_agreement: float = 0.9
    aperture: float = 0.07
    frames: int = 60
    least_views: int = 3
    tolerance: float = 0.15
    max_specular: float = 0.2
    false_alarm: float = 1e-3
    volume_resolution: int = 256
    offset: float = 0.01
    fresnel: bool = True


def cell_keys(positions: np.ndarray, cell: float) -> np.ndarray:
    """One int64 per point of ``positions`` (N, 3), metres: its cell of edge ``cell``."""
    index = np.floor(np.asarray(positions, np.float64) / cell).astype(np.int64) + _KEY_OFFSET
    return (index[:, 0] << (2 * _KEY_BITS)) | (index[:, 1] << _KEY_BITS) | index[:, 2]


def mirror_directions(views: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Unit directions (N, 3) towards which ``views`` (N, 3), unit, from the surface to the eye,
    mirror about the unit ``normals`` (N, 3)."""
    return 2.0 * np.einsum("ij,ij->i", views, normals)[:, None] * normals - views


def mirror_radiance(positions: np.ndarray, normals: np.ndarray, views: np.ndarray, environment, aperture: float,
                    offset: float = 0.01) -> np.ndarray:
    """S ``(P, 3)`` (reference space): the mean radiance ``environment`` sends to P surface points
    (positions, unit normals, unit ``views`` towards the eye, ``(P, 3)``) in the cone of
    ``aperture`` sr about their mirror directions (narrowed at the horizon where the environment
    asks for it): what the fit regresses on (:class:`GlossObserver`) and what rendering takes out
    of a glossy pixel."""
    if len(positions) == 0:
        return np.zeros((0, 3))
    n = device_arrays.vectors(normals)
    w = device_arrays.vectors(mirror_directions(views, normals))
    cone = dr.full(mi.Float, aperture, len(positions))
    if environment.horizon is not None:
        cone = below_horizon(n, w, cone, environment.horizon)
    return device_arrays.host(environment.query(device_arrays.points(positions) + n * offset, w, cone).radiance)


@dataclass
class SurfaceGloss:
    """k_s per surface cell: keys (C,) int64 sorted (:func:`cell_keys` of edge ``cell`` metres),
    specular (C,) float32 in [0, 1] (0: matte); aperture: the mirror cone's solid angle (sr) the
    k_s were fitted with (render with the same); frames: how many frames they were fitted to;
    fresnel: k_s is at normal incidence and grows towards grazing views (:func:`fresnel_shape`);
    skipped: frames that could not be read."""

    cell: float
    aperture: float
    keys: np.ndarray
    specular: np.ndarray
    frames: int = 0
    fresnel: bool = False
    skipped: int = 0

    def at(self, positions: np.ndarray, facing: np.ndarray | None = None) -> np.ndarray:
        """k_s (P,) at points ``positions`` (P, 3), metres, seen from views at the cosines
        ``facing`` (P,) to their normals (needed where :attr:`fresnel`; the product with the
        curve at most 1); 0 in cells nothing was fitted to."""
        return self._towards(self._fitted(positions), facing)

    def at_and_coat(self, positions: np.ndarray, facing: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`at`, and the share of a full dielectric coat (IOR 1.5) at the same points, from
        one lookup: k_s at normal incidence over
        DIELECTRIC_F0, at most 1 (:func:`arlight.nei.lights.coat.coat_transmission`; a faint false
        alarm on a matte floor has a faint coat), 0 in matte cells. (P,) each."""
        fitted = self._fitted(positions)
        return self._towards(fitted, facing), np.minimum(fitted / DIELECTRIC_F0, 1.0)

    def _towards(self, fitted: np.ndarray, facing: np.ndarray | None) -> np.ndarray:
        """The cells' k_s ``fitted`` (P,) towards views at the cosines ``facing`` (P,)."""
        if not self.fresnel:
            return fitted
        if facing is None:
            raise ValueError("this gloss follows the Fresnel curve: SurfaceGloss.at needs the view cosines (facing)")
        return np.minimum(fitted * fresnel_shape(facing), 1.0)  # never more than all the light in the cone

    @cached_property
    def _glossy(self) -> tuple[np.ndarray, np.ndarray]:
        """The keys (G,) and k_s (G,) of the glossy cells alone (usually few: a search among them
        is faster, and a matte cell gives 0 as a missing one does)."""
        glossy = self.specular > 0
        return self.keys[glossy], self.specular[glossy]

    def _fitted(self, positions: np.ndarray) -> np.ndarray:
        """The fitted k_s (P,) float64 of the cells of ``positions`` (P, 3); 0 where none was."""
        keys, specular = self._glossy
        if len(keys) == 0 or len(positions) == 0:
            return np.zeros(len(positions))
        wanted = cell_keys(positions, self.cell)
        slot = np.minimum(np.searchsorted(keys, wanted), len(keys) - 1)
        return np.where(keys[slot] == wanted, specular[slot], 0.0).astype(np.float64)

    def to_json(self) -> dict:
        """What was fitted: frames used and skipped, cells, glossy cells, their median and 90th
        percentile of k_s, the aperture."""
        glossy = self.specular[self.specular > 0]
        return {"frames": self.frames, "skipped_frames": self.skipped, "cells": int(len(self.keys)),
                "glossy_cells": int(len(glossy)),
                "median_specular": float(np.median(glossy)) if len(glossy) else 0.0,
                "p90_specular": float(np.percentile(glossy, 90)) if len(glossy) else 0.0,
                "aperture_sr": self.aperture}


@dataclass
class GlossObservations:
    """What the frames showed, one row per observation: frame (N,) int64 its frame's index, keys
    (N,) int64 cells, luminance and mirror (N,) the pixel's luminance L and S (reference space),
    facing (N,) the cosine between the view and the normal, positions and normals (N, 3)."""

    frame: np.ndarray
    keys: np.ndarray
    luminance: np.ndarray
    mirror: np.ndarray
    facing: np.ndarray
    positions: np.ndarray
    normals: np.ndarray


def fit_gloss(observations: GlossObservations, settings: GlossSettings = GlossSettings(),
              frames: int = 0) -> SurfaceGloss:
    """k_s per cell from ``observations`` (see the module's docstring): one observation per cell
    and frame (the mean of its pixels); outliers dropped (:func:`plausible`); the slope of L on S
    about each cell's means, pooled over the cells within ``radius`` whose normals agree; its
    standard error clustered by frame (a frame's pixels share its compensation's error: counted
    as independent, they make matte surfaces look glossy), and the slope kept where a t-test
    with the frames as its degrees of freedom says it is not 0 at ``false_alarm``."""
    s = settings
    if len(observations.keys) == 0:  # no frame could be compensated: nothing is known to be glossy
        return SurfaceGloss(s.cell, s.aperture, np.zeros(0, np.int64), np.zeros(0, np.float32), frames, s.fresnel)
    keys, cell = np.unique(observations.keys, return_inverse=True)
    cell = cell.ravel()
    count = len(keys)
    frame_ids, frame = np.unique(observations.frame, return_inverse=True)
    units, unit = np.unique(cell.astype(np.int64) * len(frame_ids) + frame.ravel(), return_inverse=True)
    unit = unit.ravel()
    pixels = np.bincount(unit).astype(np.float64)
    lum = np.bincount(unit, observations.luminance) / pixels
    regressor = observations.mirror * fresnel_shape(observations.facing) if s.fresnel else observations.mirror
    mirror = np.bincount(unit, regressor) / pixels
    unit_cell, unit_frame = units // len(frame_ids), units % len(frame_ids)
    inlier = plausible(unit_cell, lum, mirror, count, s)
    unit_cell, unit_frame, lum, mirror = unit_cell[inlier], unit_frame[inlier], lum[inlier], mirror[inlier]
    views = np.bincount(unit_cell, minlength=count).astype(np.float64)
    mean_l = np.bincount(unit_cell, lum, minlength=count) / np.maximum(views, 1.0)
    mean_s = np.bincount(unit_cell, mirror, minlength=count) / np.maximum(views, 1.0)
    used = views[unit_cell] >= s.least_views
    d_l = np.where(used, lum - mean_l[unit_cell], 0.0)
    d_s = np.where(used, mirror - mean_s[unit_cell], 0.0)

    def per_cell(values: np.ndarray) -> np.ndarray:
        return np.bincount(cell, values, minlength=count)

    centre = np.stack([per_cell(observations.positions[:, k]) for k in range(3)], axis=1) / np.bincount(cell)[:, None]
    normal = np.stack([per_cell(observations.normals[:, k]) for k in range(3)], axis=1)
    shape = (count, len(frame_ids))
    cross = scipy.sparse.csr_matrix((d_s * d_l, (unit_cell, unit_frame)), shape=shape)
    spread = scipy.sparse.csr_matrix((d_s * d_s, (unit_cell, unit_frame)), shape=shape)
    slope, glossy = pooled_slope(centre, normal, cross, spread, s)
    specular = np.where(glossy, np.clip(slope, 0.0, s.max_specular), 0.0).astype(np.float32)
    return SurfaceGloss(s.cell, s.aperture, keys, specular, frames, s.fresnel)


def pooled_slope(centre: np.ndarray, normal: np.ndarray, cross, spread,
                 settings: GlossSettings) -> tuple[np.ndarray, np.ndarray]:
    """The slope of L on S of C cells (centres (C, 3), normals (C, 3), any length), pooled over the
    cells within ``settings.radius`` whose normals agree, from each cell's sums per frame of the
    deviations' products (cross: d_s d_l, spread: d_s^2; sparse (C, F)); and whether it passes
    the t-test clustered by frame at ``settings.false_alarm``. (C,) float and bool."""
    from scipy.stats import t as student_t

    s = settings
    normal = normal / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    pool = neighbourhoods(centre, normal, s.radius, s.normal_agreement)
    cross, spread = (pool @ cross).toarray(), (pool @ spread).toarray()
    sxy, sxx = cross.sum(axis=1), spread.sum(axis=1)
    slope = np.where(sxx > 0, sxy / np.maximum(sxx, 1e-30), 0.0)
    clusters = (spread > 0).sum(axis=1)
    score = cross - slope[:, None] * spread  # per frame: sum of d_s times the residual
    error = np.sqrt((score**2).sum(axis=1) * clusters / np.maximum(clusters - 1, 1)) / np.maximum(sxx, 1e-30)
    critical = student_t.ppf(1.0 - s.false_alarm, np.maximum(clusters - 1, 1))
    return slope, (clusters >= s.least_views) & (sxx > 0) & (slope > critical * error)


def plausible(cell: np.ndarray, lum: np.ndarray, mirror: np.ndarray, cells: int, settings: GlossSettings) -> np.ndarray:
    """Which observations (cell (N,) int, luminance L and mirror S (N,)) a gloss could explain:
    L within ``tolerance`` of its cell's median L, plus ``max_specular`` times how far S is from
    its cell's median S. The rest saw something else there (a misregistered edge, an occluder),
    and one such view alone can make a matte cell look as glossy as a mirror. (N,) bool."""
    median_l, median_s = group_median(cell, lum, cells), group_median(cell, mirror, cells)
    return np.abs(lum - median_l[cell]) <= settings.tolerance * median_l[cell] + settings.max_specular * np.abs(
        mirror - median_s[cell])


def group_median(group: np.ndarray, values: np.ndarray, groups: int) -> np.ndarray:
    """The median (groups,) of ``values`` (N,) per ``group`` (N,) int in [0, groups); 0 where empty."""
    order = np.lexsort((values, group))
    sorted_group, sorted_values = group[order], values[order]
    start = np.searchsorted(sorted_group, np.arange(groups))
    end = np.searchsorted(sorted_group, np.arange(groups), side="right")
    median = np.zeros(groups)
    some = end > start
    low, high = (start + end - 1) // 2, (start + end) // 2
    median[some] = 0.5 * (sorted_values[low[some]] + sorted_values[high[some]])
    return median


def neighbourhoods(centre: np.ndarray, normal: np.ndarray, radius: float, agreement: float):
    """(C, C) sparse 0/1: cell i pools cell j (itself included) within ``radius`` metres of its
    ``centre`` (C, 3) whose unit ``normal`` (C, 3) agrees with its own to the cosine ``agreement``."""
    pairs = cKDTree(centre).query_pairs(radius, output_type="ndarray")
    pairs = pairs[np.einsum("ij,ij->i", normal[pairs[:, 0]], normal[pairs[:, 1]]) >= agreement]
    itself = np.arange(len(centre))
    rows = np.concatenate([pairs[:, 0], pairs[:, 1], itself])
    columns = np.concatenate([pairs[:, 1], pairs[:, 0], itself])
    return scipy.sparse.csr_matrix((np.ones(len(rows)), (rows, columns)), shape=(len(centre),) * 2)


class GlossObserver:
    """Gathers :class:`GlossObservations` from the frames of a capture of the scene ``cloud``
    (reference space), compensated against it as the augmentation does."""

    def __init__(self, cloud: PointCloud, camera, acquisition: AcquisitionSettings = AcquisitionSettings(),
                 settings: GlossSettings = GlossSettings()) -> None:
        self.settings = settings
        self.pipeline = AcquisitionPipeline.against(cloud, camera, acquisition)
        self.tracer = VoxelConeTracer(SceneVolume.build(cloud, settings.volume_resolution))
        gcamera = self.pipeline.gcamera
        self._rays = gcamera.unproject(pixel_grid(gcamera.width, gcamera.height))
        self.parts: list[tuple[np.ndarray, ...]] = []

    def add(self, frame) -> int:
        """Observe one frame; returns how many pixels it added (0 where its compensation failed)."""
        s = self.settings
        compensation, gbuffer, _, _, corrected = self.pipeline.compensate(frame)
        if compensation.status != "ok":
            return 0
        gsize = self.pipeline.settings.gbuffer
        usable = (gbuffer.depth.ravel() > 0) & gbuffer.coverage.ravel() & ~clipped_near(frame.colour_ldr, 3,
                                                                                           gsize).ravel()
        pick = np.flatnonzero(usable)
        if len(pick) == 0:
            return 0
        positions, normals, views = (a[pick] for a in gbuffer.surface(frame.world_from_camera, self._rays))
        seen = mirror_radiance(positions, normals, views, self.tracer, s.aperture, s.offset)
        self.parts.append((np.full(len(pick), frame.index, np.int64), cell_keys(positions, s.cell),
                           luminance(corrected.reshape(-1, 3)[pick]), luminance(seen),
                           np.einsum("ij,ij->i", views, normals), positions, normals))
        return len(pick)

    def observations(self) -> GlossObservations:
        """Everything :meth:`add` gathered."""
        if not self.parts:
            return GlossObservations(np.zeros(0, np.int64), np.zeros(0, np.int64), *(np.zeros(0),) * 3,
                                     *(np.zeros((0, 3)),) * 2)
        return GlossObservations(*(np.concatenate(column) for column in zip(*self.parts)))


def spaced_sources(capture: Capture, count: int) -> list:
    """At most ``count`` of the capture's frame sources, evenly spaced over it."""
    if len(capture.sources) <= count:
        return list(capture.sources)
    return [capture.sources[i] for i in np.unique(np.linspace(0, len(capture.sources) - 1, count).round().astype(int))]


def surface_gloss(cloud: PointCloud, capture: Capture, acquisition: AcquisitionSettings = AcquisitionSettings(),
                  settings: GlossSettings = GlossSettings(),
                  on_frame: Callable[[], None] | None = None) -> SurfaceGloss:
    """Fit the gloss of the scene ``cloud`` (reference space, its clipped lights best recovered:
    S must hold their brightness) to up to ``settings.frames`` frames of ``capture``
    (``on_frame`` is called for each, e.g. to advance a progress bar). A frame that cannot be
    read is skipped and counted in the log."""
    observer = GlossObserver(cloud, capture.camera, acquisition, settings)
    used, skipped = 0, []
    for source in spaced_sources(capture, settings.frames):
        if on_frame is not None:
            on_frame()
        try:
            frame = source.load()
        except FrameError as error:
            skipped.append(source.index)
            log.warning("gloss fit: skipping frame %d: %s", source.index, error)
            continue
        used += observer.add(frame) > 0
    if skipped:
        log.warning("gloss fit: %d frames could not be read: %s", len(skipped), skipped)
    gloss = dataclasses.replace(fit_gloss(observer.observations(), settings, used), skipped=len(skipped))
    log.info("surface gloss from %d frames: %s", used, gloss.to_json())
    return gloss


def cached_gloss(cloud: PointCloud, capture: Capture, cache: Path,
                 acquisition: AcquisitionSettings = AcquisitionSettings(),
                 settings: GlossSettings = GlossSettings(),
                 on_frame: Callable[[], None] | None = None) -> SurfaceGloss:
    """:func:`surface_gloss`, kept in the NumPy archive ``cache`` under a hash of the cloud, the
    frames' files and the settings; a cache for anything else, or one that cannot be read, is
    fitted again and rewritten (a folder that cannot be written to only logs a warning)."""
    digest = cloud.digest()
    digest.update(repr([str(source.colour_path) for source in spaced_sources(capture, settings.frames)]).encode())
    digest.update(json.dumps([asdict(settings), repr(acquisition)], sort_keys=True, default=str).encode())
    key = digest.hexdigest()
    try:
        with np.load(cache, allow_pickle=False) as stored:
            if str(stored["key"]) == key:
                return SurfaceGloss(float(stored["cell"]), float(stored["aperture"]), stored["keys"].astype(np.int64),
                                    stored["specular"].astype(np.float32), int(stored["frames"]), bool(stored["fresnel"]),
                                    int(stored["skipped"]))
    except (OSError, ValueError, KeyError):
        pass  # no cache yet, or not one of ours: fit
    gloss = surface_gloss(cloud, capture, acquisition, settings, on_frame)
    try:
        with open(cache, "wb") as out:
            np.savez(out, key=key, cell=gloss.cell, aperture=gloss.aperture, keys=gloss.keys,
                     specular=gloss.specular, frames=gloss.frames, fresnel=gloss.fresnel, skipped=gloss.skipped)
    except OSError as error:
        log.warning("could not keep the surfaces' gloss in %s: %s", cache, error)
    return gloss
