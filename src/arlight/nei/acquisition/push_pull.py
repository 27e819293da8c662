"""Push-pull hole filling (Marroquim et al. 2007, as the thesis's G-buffer uses it)."""

from __future__ import annotations

import cv2
import numpy as np

GROUP = 4
"""Channels per OpenCV call: its area and linear resizing take at most 4 at sizes that are not
exact halvings. The channels stay in contiguous groups through the pyramid: slicing and
concatenating them at every level took more than half of the time."""


def _resize(image: np.ndarray, size: tuple[int, int], interpolation: int) -> np.ndarray:
    """cv2.resize of an (H, W) or (H, W, C <= GROUP) image to ``size`` (W', H'), keeping its rank."""
    return cv2.resize(image, size, interpolation=interpolation).reshape(size[1], size[0], *image.shape[2:])


def push_pull(values: np.ndarray, weights: np.ndarray, levels: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Fill holes of ``values`` (H, W, C) where ``weights`` (H, W) is 0 from coarser levels.

    Pull: each coarser level holds the weighted mean of 2x2 blocks (OpenCV's area resampling of
    the weighted values and of the weights). Push: from the coarsest level down, every pixel is
    blended with the upsampled coarser level by its missing weight. Returns the filled values
    (H, W, C) float32 and the filled weights (H, W) (0 only where the whole image was empty).
    """
    values = np.asarray(values, np.float32)
    weights = np.clip(np.asarray(weights, np.float32), 0.0, 1.0)
    pulled, scales = [weights], []  # the weights of each level, and what turns block means into its values
    for _ in range(levels):
        h, wd = pulled[-1].shape
        if h < 2 or wd < 2:
            break
        block_w = _resize(pulled[-1], ((wd + 1) // 2, (h + 1) // 2), cv2.INTER_AREA)
        clipped = np.minimum(block_w * 4.0, 1.0)  # a 2x2 block with one measured pixel counts as measured
        scales.append((clipped / np.maximum(block_w, 1e-12))[..., None])
        pulled.append(clipped)
    filled = [_fill(np.ascontiguousarray(values[..., i:i + GROUP]) * weights[..., None], pulled, scales)
              for i in range(0, values.shape[2], GROUP)]
    filled_w = pulled[-1]
    for w in reversed(pulled[:-1]):
        filled_w = np.maximum(w, _resize(filled_w, (w.shape[1], w.shape[0]), cv2.INTER_NEAREST))
    return np.concatenate(filled, axis=2), filled_w


def _fill(sums: np.ndarray, pulled: list[np.ndarray], scales: list[np.ndarray]) -> np.ndarray:
    """Push-pull of one channel group's weighted values ``sums`` (H, W, C <= GROUP) over the
    weights ``pulled`` of every level and their ``scales``."""
    pyramid = [sums]
    for w, scale in zip(pulled[1:], scales):
        pyramid.append(_resize(pyramid[-1], (w.shape[1], w.shape[0]), cv2.INTER_AREA) * scale)
    filled = pyramid[-1] / np.maximum(pulled[-1][..., None], 1e-12)
    for level_sums, w in zip(reversed(pyramid[:-1]), reversed(pulled[:-1])):
        up = _resize(filled, (w.shape[1], w.shape[0]), cv2.INTER_LINEAR)
        # the level's own mean (sums / w) weighted by w is its sums
        filled = level_sums + up * (1.0 - w)[..., None]
    return filled
