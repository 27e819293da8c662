"""Push-pull hole filling (Marroquim et al. 2007, as the thesis's G-buffer uses it)."""

from __future__ import annotations

import cv2
import numpy as np


def _resize(image: np.ndarray, size: tuple[int, int], interpolation: int) -> np.ndarray:
    """cv2.resize for any channel count (OpenCV's area and linear modes take at most 4)."""
    if image.ndim == 2:
        return cv2.resize(image, size, interpolation=interpolation)
    chunks = [cv2.resize(np.ascontiguousarray(image[..., i:i + 4]), size, interpolation=interpolation)
              for i in range(0, image.shape[2], 4)]
    return np.concatenate([c.reshape(size[1], size[0], -1) for c in chunks], axis=2)


def push_pull(values: np.ndarray, weights: np.ndarray, levels: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Fill holes of ``values`` (H, W, C) where ``weights`` (H, W) is 0 from coarser levels.

    Pull: each coarser level holds the weighted mean of 2x2 blocks (OpenCV's area resampling of
    the weighted values and of the weights). Push: from the coarsest level down, every pixel is
    blended with the upsampled coarser level by its missing weight. Returns the filled values
    (H, W, C) float32 and the filled weights (H, W) (0 only where the whole image was empty).
    """
    values = np.asarray(values, np.float32)
    weights = np.clip(np.asarray(weights, np.float32), 0.0, 1.0)
    pyramid = [(values * weights[..., None], weights)]
    for _ in range(levels):
        sums, w = pyramid[-1]
        h, wd = w.shape
        if h < 2 or wd < 2:
            break
        size = ((wd + 1) // 2, (h + 1) // 2)
        block_sums = _resize(sums, size, cv2.INTER_AREA)
        block_w = cv2.resize(w, size, interpolation=cv2.INTER_AREA)
        clipped = np.minimum(block_w * 4.0, 1.0)  # a 2x2 block with one measured pixel counts as measured
        pyramid.append((block_sums * (clipped / np.maximum(block_w, 1e-12))[..., None], clipped))
    sums, w = pyramid[-1]
    filled = sums / np.maximum(w[..., None], 1e-12)
    filled_w = w
    for sums, w in reversed(pyramid[:-1]):
        h, wd = w.shape
        up = _resize(filled, (wd, h), cv2.INTER_LINEAR)
        up_w = cv2.resize(filled_w, (wd, h), interpolation=cv2.INTER_NEAREST)
        # the level's own mean (sums / w) weighted by w is its sums
        filled = sums + up * (1.0 - w)[..., None]
        filled_w = np.maximum(w, up_w)
    return filled, filled_w
