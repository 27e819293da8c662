"""Splitting the radiance atlas into direct and indirect light (thesis 5.2.2, figure 5.7).

Per colour channel, the threshold is found from a histogram of the texels' radiant intensity:
accumulating from the brightest bin down until the fraction ``tau`` of the total is reached.
Texels above the threshold go to the direct atlas (light sources and strong indirect light),
the rest to the indirect atlas. Per channel, so that a source in a monochrome region counts.

The histogram's bins are the high bits of the float32 value itself (sign, exponent and the top
7 mantissa bits): logarithmic bins 2^-8 = 0.4 % wide, from the smallest float to the largest,
so it needs no pass to find the range first and the device builds it with one scatter.
"""

from __future__ import annotations

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.dnfi.server.atlas import RadianceAtlas

SHIFT = 15  # float32 bits dropped: 2^(32 - 15) bins
BINS = 1 << (32 - SHIFT)


def bins_of(values: np.ndarray) -> np.ndarray:
    """Histogram bin (int64) of non-negative float32 values."""
    return (np.ascontiguousarray(values, np.float32).view(np.uint32) >> SHIFT).astype(np.int64)


def threshold_from_histogram(sums: np.ndarray, tau: float) -> float:
    """The lower edge of the bin where the running sum of ``sums`` (BINS,) (the intensity in each
    bin) from the top first reaches ``tau`` of the total; +inf when the total is zero."""
    if not 0.0 < tau <= 1.0:
        raise ValueError(f"tau must be in (0, 1], got {tau}")
    from_top = np.cumsum(np.asarray(sums, np.float64)[::-1])
    if from_top[-1] <= 0:
        return float("inf")
    index = min(int(np.searchsorted(from_top, tau * from_top[-1] * (1 - 1e-12))), BINS - 1)
    return float(np.uint32((BINS - 1 - index) << SHIFT).view(np.float32))


def intensity_threshold(intensity: np.ndarray, tau: float) -> float:
    """The radiant intensity above which the brightest texels hold at least ``tau`` of the total.

    intensity: (T,) non-negative values of one channel. Returns +inf if the channel is all zero.
    """
    values = np.asarray(intensity, np.float32).ravel()
    positive = values[values > 0]
    return threshold_from_histogram(np.bincount(bins_of(positive), weights=positive, minlength=BINS), tau)


def device_thresholds(intensity, tau: float) -> np.ndarray:
    """:func:`intensity_threshold` of each channel of a device colour (mi.Color3f, one lane per
    texel): (3,) float. The three histograms are one scatter each (exact sums: the same in any
    order); only they come back."""
    histograms = np.stack([device_arrays.exact_sums((intensity[c],), dr.reinterpret_array(mi.UInt32, intensity[c])
                                                    >> SHIFT, intensity[c] > 0, BINS)[:, 0] for c in range(3)])
    return np.array([threshold_from_histogram(histograms[c], tau) for c in range(3)])


def split_atlas(atlas: RadianceAtlas, tau: float = 0.9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Split the atlas's radiance into direct and indirect light (thesis 5.2.2, figure 5.7).

    Args:
        atlas: the radiance atlas (K texels).
        tau: the share of the summed radiant intensity, per channel, that falls below the
            threshold (the indirect part).

    Returns:
        direct, indirect: (K, 3) float32, radiance (they sum to the atlas's); thresholds: (3,),
        the per-channel radiant intensity (W/sr) at which a texel counts as direct.
    """
    intensity = atlas.intensity()
    thresholds = np.array([intensity_threshold(intensity[:, c], tau) for c in range(3)])
    direct = np.where(intensity >= thresholds[None, :], atlas.radiance, 0.0).astype(np.float32)
    return direct, (atlas.radiance - direct).astype(np.float32), thresholds
