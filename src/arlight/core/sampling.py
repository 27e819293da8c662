"""Sample sequences and warps, NumPy, in a local frame whose z axis is the surface normal.

Each warp ``sample_*(u)`` maps uniform points ``u`` of shape ``(N, 2)`` in [0, 1)^2 to unit
directions ``(N, 3)`` and has a matching ``pdf_*`` in solid-angle measure (1/sr).
"""

from __future__ import annotations

import numpy as np
from scipy.stats import qmc


def radical_inverse_base2(indices: np.ndarray) -> np.ndarray:
    """Van der Corput radical inverse in base 2 of non-negative integers ``(N,)`` -> ``(N,)`` in [0, 1)."""
    bits = np.asarray(indices, np.uint64).copy()
    result = np.zeros(bits.shape, np.float64)
    scale = 0.5
    while np.any(bits):
        result += (bits & np.uint64(1)) * scale
        bits >>= np.uint64(1)
        scale *= 0.5
    return result


def hammersley(count: int) -> np.ndarray:
    """The 2D Hammersley point set of ``count`` points: ``(count, 2)`` float64 in [0, 1)^2."""
    indices = np.arange(count)
    return np.stack([indices / count, radical_inverse_base2(indices)], axis=1)


def halton(count: int, dimensions: int = 2, skip: int = 0) -> np.ndarray:
    """Unscrambled Halton sequence (bases 2, 3, 5, ...) from SciPy: ``(count, dimensions)`` float64."""
    sampler = qmc.Halton(d=dimensions, scramble=False)
    if skip:
        sampler.fast_forward(skip)
    return sampler.random(count)


def stratified_uniforms(count: int, samples: int, rng: np.random.Generator) -> np.ndarray:
    """``samples`` points in [0, 1)^2 for each of ``count`` points: ``(count * samples, 2)``, each
    point's consecutive. A jittered grid where ``samples`` is a square (one point in each cell of
    its side x side grid), a Latin hypercube otherwise (one in each row and each column of the
    samples x samples grid, rows and columns paired at random). Independent from point to point,
    so a point's mean stays unbiased, with less variance than as many independent points for
    a smooth integrand."""
    jitter = rng.random((count, samples, 2))
    side = int(round(np.sqrt(samples)))
    if side * side == samples:
        cells = np.arange(samples)
        strata = np.stack([cells // side, cells % side], axis=1).astype(np.float64)
        return ((strata[None] + jitter) / side).reshape(-1, 2)
    strata = rng.random((count, samples, 2)).argsort(axis=1)  # a random permutation per point and axis
    return ((strata + jitter) / samples).reshape(-1, 2)


def orthonormal_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent and bitangent ``(N, 3)`` each, completing unit normals ``(N, 3)`` to a right-handed frame.

    Duff et al. 2017, "Building an orthonormal basis, revisited" (no branches, no singularity).
    """
    n = np.asarray(normals, np.float64)
    sign = np.where(n[:, 2] >= 0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    tangent = np.stack([1.0 + sign * n[:, 0] ** 2 * a, sign * b, -sign * n[:, 0]], axis=1)
    bitangent = np.stack([b, sign + n[:, 1] ** 2 * a, -n[:, 1]], axis=1)
    return tangent, bitangent


def to_world(local: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Local directions ``(N, 3)`` (z along the normal) -> world directions around ``normals`` ``(N, 3)``."""
    tangent, bitangent = orthonormal_basis(normals)
    local = np.asarray(local, np.float64)
    return local[:, :1] * tangent + local[:, 1:2] * bitangent + local[:, 2:3] * np.asarray(normals, np.float64)


def _spherical(cos_theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    sin_theta = np.sqrt(np.clip(1.0 - cos_theta * cos_theta, 0.0, None))
    return np.stack([sin_theta * np.cos(phi), sin_theta * np.sin(phi), cos_theta], axis=1)


def sample_uniform_sphere(u: np.ndarray) -> np.ndarray:
    """Uniform directions on the sphere; pdf 1 / (4 pi)."""
    u = np.asarray(u, np.float64)
    return _spherical(1.0 - 2.0 * u[:, 0], 2.0 * np.pi * u[:, 1])


def sample_cosine_hemisphere(u: np.ndarray) -> np.ndarray:
    """Cosine-weighted directions on the upper hemisphere (Malley's method); pdf cos(theta) / pi."""
    u = np.asarray(u, np.float64)
    return _spherical(np.sqrt(1.0 - u[:, 0]), 2.0 * np.pi * u[:, 1])


class ImageDistribution:
    """Piecewise-constant 2D distribution over an image, sampled by inverse CDFs (marginal rows,
    conditional columns), as used to importance-sample a radiance atlas or an environment map.

    weights: ``(H, W)`` non-negative. Samples are continuous image coordinates (x, y) in
    [0, W) x [0, H); :meth:`pdf` is with respect to pixel area (integrates to 1 over the image).
    """

    def __init__(self, weights: np.ndarray) -> None:
        weights = np.asarray(weights, np.float64)
        if weights.ndim != 2 or np.any(weights < 0) or not np.all(np.isfinite(weights)):
            raise ValueError("ImageDistribution needs a finite, non-negative (H, W) weight image")
        total = weights.sum()
        if total <= 0:
            raise ValueError("ImageDistribution: all weights are zero")
        self.height, self.width = weights.shape
        self._density = weights / total
        row_sums = self._density.sum(axis=1)
        self._row_cdf = np.concatenate([[0.0], np.cumsum(row_sums)])
        with np.errstate(invalid="ignore", divide="ignore"):
            conditional = np.where(row_sums[:, None] > 0, self._density / row_sums[:, None], 0.0)
        self._column_cdf = np.concatenate([np.zeros((self.height, 1)), np.cumsum(conditional, axis=1)], axis=1)

    @staticmethod
    def _invert(cdf: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Continuous inverse of piecewise-linear CDFs ``cdf`` (..., K + 1) at ``u``: values in [0, K)."""
        index = np.clip(np.searchsorted(cdf, u, side="right") - 1, 0, len(cdf) - 2)
        low, high = cdf[index], cdf[index + 1]
        fraction = np.where(high > low, (u - low) / np.where(high > low, high - low, 1.0), 0.5)
        return index + np.clip(fraction, 0.0, np.nextafter(1.0, 0.0))

    def sample(self, u: np.ndarray) -> np.ndarray:
        """Uniform ``u`` ``(N, 2)`` -> image coordinates ``(N, 2)`` (x, y), float64."""
        u = np.asarray(u, np.float64)
        y = self._invert(self._row_cdf, u[:, 1] * self._row_cdf[-1])
        rows = np.minimum(y.astype(np.int64), self.height - 1)
        # every row's conditional CDF lies in [0, 1]: offset row r by r and all rows form one
        # increasing sequence, so one searchsorted inverts them all
        stacked = (self._column_cdf + np.arange(self.height)[:, None]).ravel()
        target = rows + u[:, 0] * self._column_cdf[rows, -1]
        flat = np.clip(np.searchsorted(stacked, target, side="right") - 1, 0, len(stacked) - 2)
        column = flat - rows * (self.width + 1)
        column = np.clip(column, 0, self.width - 1)
        low = self._column_cdf[rows, column]
        high = self._column_cdf[rows, column + 1]
        fraction = np.where(high > low, (target - rows - low) / np.where(high > low, high - low, 1.0), 0.5)
        x = column + np.clip(fraction, 0.0, np.nextafter(1.0, 0.0))
        return np.stack([x, y], axis=1)

    def pdf(self, coordinates: np.ndarray) -> np.ndarray:
        """Density at image coordinates ``(N, 2)``, per unit pixel area: ``(N,)``."""
        coordinates = np.asarray(coordinates, np.float64)
        x = np.clip(coordinates[:, 0].astype(np.int64), 0, self.width - 1)
        y = np.clip(coordinates[:, 1].astype(np.int64), 0, self.height - 1)
        return self._density[y, x]
