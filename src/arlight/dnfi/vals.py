"""Virtual area lights from the direct atlas (thesis 5.2.3, figure 5.8).

Importance samples of the direct atlas's intensity (2D inverse CDF at Hammersley points, so
that a static atlas gives the same samples every frame) are clustered by k-means with a
normal-weighted distance |p - c|^2 + lambda (1 - n . n_c), warm-started from the previous
frame's centres for temporal coherence. Every direct texel is then assigned to its nearest
centre and each cluster integrates to a VAL: intensity I = sum L dA, area A = sum dA, normal
= normalised sum N dA, at the cluster's centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core.colour import luminance
from arlight.core.sampling import ImageDistribution, hammersley
from arlight.core.timing import StepTimer
from arlight.dnfi.atlas import RadianceAtlas
from arlight.dnfi.light_model import LightModel


@dataclass(frozen=True)
class ValSettings:
    """clusters: M (8 to 64 in the thesis); samples: importance samples; iterations: k-means
    rounds per update (warm-started from the previous centres); cold_iterations: rounds of the
    first clustering; normal_weight: lambda in m^2 (how far two samples may be apart before a normal
    difference of 90 degrees matters as much)."""

    clusters: int = 16
    samples: int = 4096
    iterations: int = 20
    cold_iterations: int = 200
    normal_weight: float = 0.25**2


def clustering_features(positions: np.ndarray, normals: np.ndarray, normal_weight: float) -> np.ndarray:
    """(N, 6) features whose squared distance is |dp|^2 + (lambda / 2) |dn|^2, which for unit
    normals equals the thesis's normal-weighted |dp|^2 + lambda (1 - n . n_c)."""
    return np.concatenate([positions, np.sqrt(normal_weight / 2.0) * normals], axis=1)


def nearest_centre(features: np.ndarray, centres: np.ndarray, chunk: int = 1 << 16) -> np.ndarray:
    """Index of the nearest centre (M, D) for each feature (N, D), by brute force in chunks
    (M is small: a distance matrix beats a k-d tree here)."""
    features = np.asarray(features, np.float32)
    centres = np.asarray(centres, np.float32)
    norms = np.sum(centres * centres, axis=1)
    out = np.empty(len(features), np.int64)
    for start in range(0, len(features), chunk):
        block = features[start:start + chunk]
        out[start:start + chunk] = np.argmin(norms[None, :] - 2.0 * block @ centres.T, axis=1)
    return out


def kmeans(features: np.ndarray, start: np.ndarray, iterations: int) -> np.ndarray:
    """Lloyd's iterations from ``start`` centres (M, D); empty clusters keep their centre."""
    centres = start.copy()
    for _ in range(iterations):
        label = nearest_centre(features, centres)
        sums = np.stack([np.bincount(label, weights=features[:, d], minlength=len(centres))
                         for d in range(features.shape[1])], axis=1)
        counts = np.bincount(label, minlength=len(centres))
        filled = counts > 0
        centres[filled] = sums[filled] / counts[filled, None]
    return centres


def initial_centres(features: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """k-means++ seeding (deterministic by seed)."""
    rng = np.random.default_rng(seed)
    centres = [features[rng.integers(len(features))]]
    distance = np.sum((features - centres[0]) ** 2, axis=1)
    for _ in range(1, count):
        probabilities = distance / distance.sum() if distance.sum() > 0 else None
        centres.append(features[rng.choice(len(features), p=probabilities)])
        distance = np.minimum(distance, np.sum((features - centres[-1]) ** 2, axis=1))
    return np.stack(centres)


class TexelFeatures:
    """The features of every surface texel of a static atlas, on the device, for assigning all
    texels to their nearest VAL centre in one kernel per frame (the centres are data, so the
    kernel is compiled once)."""

    def __init__(self, atlas: RadianceAtlas, normal_weight: float) -> None:
        from arlight.core.backend import mitsuba

        mi = mitsuba()
        self.flat = np.flatnonzero(atlas.valid.ravel())
        features = clustering_features(atlas.position.reshape(-1, 3)[self.flat], atlas.normal.reshape(-1, 3)[self.flat],
                             normal_weight).astype(np.float32)
        self._columns = [mi.Float(features[:, d]) for d in range(features.shape[1])]
        self.normals = atlas.normal.reshape(-1, 3)[self.flat].astype(np.float64)

    def nearest(self, centres: np.ndarray) -> np.ndarray:
        """Label (K,) of the nearest centre for each surface texel (in ``flat`` order)."""
        import drjit as dr

        from arlight.core.backend import mitsuba

        mi = mitsuba()
        data = mi.Float(np.asarray(centres, np.float32).ravel())
        dims = len(self._columns)
        best = dr.full(mi.Float, np.inf, dr.width(self._columns[0]))
        label = dr.zeros(mi.UInt32, dr.width(self._columns[0]))
        for j in range(len(centres)):
            distance = mi.Float(0.0)
            for d, column in enumerate(self._columns):
                difference = column - dr.gather(mi.Float, data, mi.UInt32(j * dims + d))
                distance += difference * difference
            closer = distance < best
            best = dr.select(closer, distance, best)
            label = dr.select(closer, j, label)
        return np.asarray(label).astype(np.int64)


def extract_vals(atlas: RadianceAtlas, direct: np.ndarray, settings: ValSettings = ValSettings(),
                 previous: np.ndarray | None = None, timer: StepTimer | None = None,
                 features: TexelFeatures | None = None) -> tuple[LightModel, np.ndarray]:
    """VALs of the direct radiance (R, R, 3); returns the model (no SH yet) and the centres in
    feature space (M, 6), to pass as ``previous`` next frame. ``timer`` gets the steps
    ``sampling``, ``kmeans`` and ``integrate_clusters``; ``features`` (of the same atlas
    geometry) moves the texel assignment onto the device."""
    timer = timer or StepTimer()
    with timer.step("sampling"):
        intensity = atlas.intensity(direct)
        weight = luminance(intensity) * atlas.valid
        if weight.sum() <= 0:
            return LightModel(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)), np.zeros((0, 6))
        size = weight.shape
        points = ImageDistribution(weight).sample(hammersley(settings.samples))
        rows = np.clip(points[:, 1].astype(int), 0, size[0] - 1)
        columns = np.clip(points[:, 0].astype(int), 0, size[1] - 1)
        sample_features = clustering_features(atlas.position[rows, columns], atlas.normal[rows, columns],
                                    settings.normal_weight)
    with timer.step("kmeans"):
        clusters = min(settings.clusters, len(np.unique(rows * size[1] + columns)))
        warm = previous is not None and len(previous) == clusters
        start = previous if warm else initial_centres(sample_features, clusters)
        # a cold start runs to convergence, so that later frames only follow changes in the light
        centres = kmeans(sample_features, start, settings.iterations if warm else settings.cold_iterations)
    with timer.step("integrate_clusters"):
        if features is not None:
            return _integrate_on_device(atlas, intensity, weight > 0, centres, features), centres
        return _integrate(atlas, intensity, weight > 0, centres, settings), centres


def _sums(label: np.ndarray, m: int, area: np.ndarray, intensity: np.ndarray, normals: np.ndarray,
          centres: np.ndarray) -> LightModel:
    """Per-cluster sums of intensity, area and area-weighted normal for labelled texels."""
    def per_cluster(values: np.ndarray) -> np.ndarray:
        return np.stack([np.bincount(label, weights=values[:, c], minlength=m) for c in range(3)], axis=1)

    total_intensity = per_cluster(intensity)
    total_area = np.bincount(label, weights=area, minlength=m)
    normal = per_cluster(normals * area[:, None])
    used = total_area > 0
    normal = normal[used] / np.maximum(np.linalg.norm(normal[used], axis=1, keepdims=True), 1e-12)
    return LightModel(centres[used, :3], normal, total_intensity[used], total_area[used])


def _integrate_on_device(atlas: RadianceAtlas, intensity: np.ndarray, lit: np.ndarray, centres: np.ndarray,
                         features: TexelFeatures) -> LightModel:
    """:func:`_integrate` with the labels of all surface texels from the device (unlit texels
    carry zero weight)."""
    label = features.nearest(centres)
    area = (atlas.area * lit).reshape(-1)[features.flat].astype(np.float64)
    return _sums(label, len(centres), area, intensity.reshape(-1, 3)[features.flat].astype(np.float64),
                 features.normals, centres)


def _integrate(atlas: RadianceAtlas, intensity: np.ndarray, lit: np.ndarray, centres: np.ndarray,
               settings: ValSettings) -> LightModel:
    """Assign every lit texel to its nearest centre and sum intensity, area and normal per cluster."""
    label = nearest_centre(clustering_features(atlas.position[lit], atlas.normal[lit], settings.normal_weight), centres)
    return _sums(label, len(centres), atlas.area[lit].astype(np.float64), intensity[lit].astype(np.float64),
                 atlas.normal[lit].astype(np.float64), centres)
