"""Splitting the radiance atlas into direct and indirect light (thesis 5.2.2, figure 5.7).

Per colour channel, the threshold is found from a histogram of the texels' radiant intensity:
accumulating from the brightest bin down until the fraction ``tau`` of the total is reached.
Texels above the threshold go to the direct atlas (light sources and strong indirect light),
the rest to the indirect atlas. Per channel, so that a source in a monochrome region counts.
"""

from __future__ import annotations

import numpy as np

from arlight.dnfi.atlas import RadianceAtlas

BINS = 4096


def intensity_threshold(intensity: np.ndarray, tau: float, bins: int = BINS) -> float:
    """The radiant intensity above which the brightest texels hold at least ``tau`` of the total.

    intensity: (T,) non-negative values of one channel. The histogram has ``bins`` logarithmic
    bins spanning the positive values; the threshold is the lower edge of the bin where the
    running sum from the top first reaches ``tau``. Returns +inf if the channel is all zero.
    """
    if not 0.0 < tau <= 1.0:
        raise ValueError(f"tau must be in (0, 1], got {tau}")
    values = np.asarray(intensity, np.float64).ravel()
    positive = values[values > 0]
    if len(positive) == 0:
        return float("inf")
    low, high = positive.min(), positive.max()
    if low == high:
        return float(low)
    log_low, log_high = np.log(low), np.log(high) + 1e-9
    scale = bins / (log_high - log_low)
    # uniform bins in log intensity, counted with bincount (np.histogram's weighted path is several
    # times slower on the atlas's million texels)
    index = np.minimum(((np.log(positive) - log_low) * scale).astype(np.int64), bins - 1)
    sums = np.bincount(index, weights=positive, minlength=bins)
    edges = np.exp(log_low + np.arange(bins + 1) / scale)
    from_top = np.cumsum(sums[::-1])
    index = int(np.searchsorted(from_top, tau * positive.sum() * (1 - 1e-12)))
    return float(edges[bins - 1 - min(index, bins - 1)])


def split_atlas(atlas: RadianceAtlas, tau: float = 0.9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Direct and indirect radiance (R, R, 3) each, and the per-channel intensity thresholds (3,)."""
    intensity = atlas.intensity()
    thresholds = np.array([intensity_threshold(intensity[..., c][atlas.valid], tau) for c in range(3)])
    direct_mask = intensity >= thresholds[None, None, :]
    direct = np.where(direct_mask, atlas.radiance, 0.0).astype(np.float32)
    return direct, (atlas.radiance - direct).astype(np.float32), thresholds
