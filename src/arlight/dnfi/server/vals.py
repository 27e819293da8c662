"""Virtual area lights from the direct atlas (thesis 5.2.3, figure 5.8).

Importance samples of the direct atlas's luminous intensity are clustered by k-means with a
normal-weighted distance |p - c|^2 + lambda (1 - n . n_c), warm-started from the previous
frame's centres for temporal coherence. Every direct texel is then assigned to its nearest
centre and each cluster integrates to a VAL: intensity I = sum L dA, area A = sum dA, normal
= normalised sum N dA, at the cluster's luminous centroid.

The samples are drawn by randomised rounding against a fixed dither: texel t is taken
floor(S w_t / W + u_t) times, u_t uniform and fixed per texel. That is importance sampling
(each texel's expected count is S w_t / W, the totals S within a few), and it is stable: camera
noise that moves w_t a little changes the count of the few texels whose u_t it crosses, where an
inverse CDF would shift every later sample along the CDF. Sampling and integration run on the
device over the atlas's texel lists; only the samples and the per-cluster sums come back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.colour import LUMINANCE_WEIGHTS
from arlight.core.timing import StepTimer
from arlight.dnfi.light_model import LightModel
from arlight.dnfi.server.atlas import RadianceAtlas


@dataclass(frozen=True)
class ValSettings:
    """clusters: M (8 to 64 in the thesis); samples: importance samples; iterations: k-means
    rounds per update (warm-started from the previous centres); keep: the previous centres stay
    unless the new ones lower the k-means objective on this frame's samples by more than this
    share (under static light, noise in the samples otherwise tips Lloyd's iterations from one
    nearly equal partition into another and lights jump by decimetres); cold_iterations and
    cold_starts: rounds and k-means++ seedings of the first clustering (the best is kept);
    normal_weight: lambda in m^2 (how far two samples may be apart before a normal difference of
    90 degrees matters as much)."""

    clusters: int = 16
    samples: int = 4096
    iterations: int = 20
    cold_iterations: int = 200
    normal_weight: float = 0.25**2
    keep: float = 0.02
    cold_starts: int = 8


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


def kmeans(features: np.ndarray, start: np.ndarray, iterations: int, weights: np.ndarray | None = None) -> np.ndarray:
    """Lloyd's iterations from ``start`` centres (M, D) on features (N, D) with optional sample
    weights (N,); empty clusters keep their centre. Stops early once no assignment changes."""
    centres = np.array(start, np.float64)
    features = np.asarray(features, np.float64)
    weights = np.ones(len(features)) if weights is None else np.asarray(weights, np.float64)
    weighted = np.concatenate([features * weights[:, None], weights[:, None]], axis=1)
    label = None
    for _ in range(iterations):
        new_label = nearest_centre(features, centres)
        if label is not None and np.array_equal(new_label, label):
            break
        label = new_label
        one_hot = np.zeros((len(features), len(centres)))
        one_hot[np.arange(len(features)), label] = 1.0
        sums = one_hot.T @ weighted  # (M, D + 1): weighted feature sums and weights
        filled = sums[:, -1] > 0
        centres[filled] = sums[filled, :-1] / sums[filled, -1:]
    return centres


def clustering_cost(features: np.ndarray, centres: np.ndarray, weights: np.ndarray) -> float:
    """The k-means objective: the weighted sum of squared feature distances to the nearest centre."""
    nearest = centres[nearest_centre(features, centres)]
    return float(np.sum(weights * np.sum((features - nearest) ** 2, axis=1)))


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


SUMS = 11  # per cluster: intensity (3), area, area-weighted normal (3), luminance-weighted position (3), luminance


class ValExtractor:
    """VAL extraction for one static atlas geometry: the texels' clustering features and dither
    live on the device, so each update is a sampling kernel, k-means on the few thousand samples
    (host), and one assignment-and-sum kernel (the centres are data, so it compiles once)."""

    def __init__(self, atlas: RadianceAtlas, settings: ValSettings = ValSettings(), seed: int = 0) -> None:
        self.settings = settings
        self.features = clustering_features(atlas.position.astype(np.float64), atlas.normal.astype(np.float64),
                                            settings.normal_weight)
        self._columns = [device_arrays.floats(self.features[:, d]) for d in range(self.features.shape[1])]
        self._position = self._columns[:3]  # the features begin with the positions
        self._normal = [device_arrays.floats(atlas.normal[:, d]) for d in range(3)]
        self._area = device_arrays.floats(atlas.area)
        self._dither = device_arrays.floats(np.random.default_rng(seed).random(atlas.count))

    def extract(self, intensity, previous: np.ndarray | None = None,
                timer: StepTimer | None = None) -> tuple[LightModel, np.ndarray]:
        """VALs of the direct intensity (mi.Color3f, one lane per texel, W/sr); returns the model
        (no SH yet) and the centres in feature space (M, 6), to pass as ``previous`` next frame.
        ``timer`` gets the steps ``sampling``, ``kmeans`` and ``integrate_clusters``."""
        timer, s = timer or StepTimer(), self.settings
        with timer.step("sampling"):
            weight = sum(float(k) * intensity[c] for c, k in enumerate(LUMINANCE_WEIGHTS))
            total = dr.sum(weight)
            count = dr.floor(weight * (s.samples / dr.maximum(total, 1e-30)) + self._dither)
            taken = dr.compress((count > 0) & (weight > 0))
            texels = np.asarray(taken, np.int64)
            counts = np.asarray(dr.gather(mi.Float, count, taken), np.float64)
        if len(texels) == 0:
            return LightModel(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)), np.zeros((0, 6))
        with timer.step("kmeans"):
            samples = self.features[texels]
            clusters = min(s.clusters, len(texels))
            warm = previous is not None and len(previous) == clusters
            if warm:
                centres = kmeans(samples, previous, s.iterations, counts)
                if clustering_cost(samples, centres, counts) > (1.0 - s.keep) * clustering_cost(samples, previous,
                                                                                                counts):
                    centres = np.asarray(previous, np.float64)  # hardly better: the lights stay where they were
            else:  # the best of several seedings, each run to convergence: later frames only follow the light
                runs = [kmeans(samples, initial_centres(samples, clusters, seed), s.cold_iterations, counts)
                        for seed in range(s.cold_starts)]
                centres = min(runs, key=lambda c: clustering_cost(samples, c, counts))
        with timer.step("integrate_clusters"):
            sums = self._cluster_sums(intensity, weight, centres)
        return self._lights(sums), centres

    def _cluster_sums(self, intensity, weight, centres: np.ndarray) -> np.ndarray:
        """(M, SUMS) sums over the lit texels nearest to each centre."""
        data = mi.Float(np.asarray(centres, np.float32).ravel())
        dims = len(self._columns)
        best = dr.full(mi.Float, np.inf, dr.width(self._area))
        label = dr.zeros(mi.UInt32, dr.width(self._area))
        for j in range(len(centres)):
            distance = mi.Float(0.0)
            for d, column in enumerate(self._columns):
                difference = column - dr.gather(mi.Float, data, mi.UInt32(j * dims + d))
                distance += difference * difference
            closer = distance < best
            best = dr.select(closer, distance, best)
            label = dr.select(closer, j, label)
        lit = weight > 0
        values = [intensity[0], intensity[1], intensity[2], self._area,
                  *[n * self._area for n in self._normal], *[p * weight for p in self._position], weight]
        return device_arrays.exact_sums(values, label, lit, len(centres))  # the same in any order

    @staticmethod
    def _lights(sums: np.ndarray) -> LightModel:
        used = sums[:, 3] > 0
        sums = sums[used]
        normal = sums[:, 4:7] / np.maximum(np.linalg.norm(sums[:, 4:7], axis=1, keepdims=True), 1e-12)
        position = sums[:, 7:10] / np.maximum(sums[:, 10:11], 1e-30)
        return LightModel(position, normal, sums[:, :3], sums[:, 3])


def extract_vals(atlas: RadianceAtlas, direct: np.ndarray, settings: ValSettings = ValSettings(),
                 previous: np.ndarray | None = None, timer: StepTimer | None = None) -> tuple[LightModel, np.ndarray]:
    """Virtual area lights of the direct radiance of the atlas (thesis 5.2.3, figure 5.8).

    Args:
        atlas: the radiance atlas (K texels).
        direct: (K, 3) float32, the direct part of the texels' radiance (:func:`split_atlas`).
        settings: sample count, clusters, iterations and the normal weight of the distance.
        previous: (M, 3) the last update's cluster centres, to warm-start from (None: seeded anew).
        timer: where the steps are timed.

    Returns:
        A LightModel holding the VALs (no SH yet), and the (M, 3) centres for the next update.
    """
    intensity = atlas.intensity(direct)
    return ValExtractor(atlas, settings).extract(mi.Color3f(*[device_arrays.floats(intensity[:, c])
                                                                     for c in range(3)]), previous, timer)
