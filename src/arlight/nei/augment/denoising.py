"""Denoising the virtual object's pixels with Intel Open Image Denoise (its ``RT`` filter, through
``pyoidn``, on the CPU), guided by the object's albedo and normals, as real-time path tracers do
against the grain of few samples a pixel.

Only the object's own pixels change. The filter sees them in context: a box around the object
(a margin wider), the camera frame outside the object, so that the object's silhouette is an
edge between two images rather than between the object and black.
"""

from __future__ import annotations

import numpy as np
import pyoidn

MARGIN = 16
"""Pixels of context around the object's box that the filter sees."""


def denoise_object(radiance: np.ndarray, coverage: np.ndarray, background: np.ndarray, albedo: np.ndarray,
                   normals: np.ndarray) -> np.ndarray:
    """The object's radiance with its Monte Carlo noise filtered out.

    Args:
        radiance: (H, W, 3) float, the object's shaded radiance (linear, reference space; HDR).
        coverage: (H, W) float in [0, 1], the object's pixel coverage (0 off the object).
        background: (H, W, 3) float, the camera frame in the same space (the context).
        albedo: (H, W, 3) float in [0, 1], the object's albedo at its pixels (the guide).
        normals: (H, W, 3) float, unit normals of the visible surfaces (the guide).

    Returns:
        (H, W, 3) float32: ``radiance`` with the object's pixels denoised.
    """
    out = np.array(radiance, np.float32)
    on_object = coverage > 0
    if not on_object.any():
        return out
    rows, columns = np.flatnonzero(on_object.any(axis=1)), np.flatnonzero(on_object.any(axis=0))
    h, w = coverage.shape
    box = (slice(max(rows[0] - MARGIN, 0), min(rows[-1] + MARGIN + 1, h)),
           slice(max(columns[0] - MARGIN, 0), min(columns[-1] + MARGIN + 1, w)))
    mask = on_object[box][..., None]
    colour = np.where(mask, out[box], np.maximum(np.asarray(background, np.float32)[box], 0.0))
    guide_albedo = np.where(mask, np.clip(albedo[box], 0.0, 1.0), np.clip(colour, 0.0, 1.0)).astype(np.float32)
    guide_normals = np.clip(np.nan_to_num(np.asarray(normals, np.float32)[box]), -1.0, 1.0)
    filtered = pyoidn.denoise(np.ascontiguousarray(colour, np.float32), np.ascontiguousarray(guide_albedo),
                              np.ascontiguousarray(guide_normals), hdr=True, quality="high")
    out[box] = np.where(mask, filtered, out[box])
    return out
