"""Joint bilateral upsampling (Kopf et al. 2007) of values computed on a regular pixel lattice,
guided by the full-resolution G-buffer's depth and normals.

At a high resolution the differential background and the material estimation run on every
``stride``-th pixel of each row and column only; each other pixel takes the weighted mean of the
four lattice pixels around it, weights ``w_bilinear * w_depth * w_normal``, so that a value never
crosses from one surface to another: ``w_depth = exp(-(dz / (DEPTH_SIGMA z))^2)`` and
``w_normal = max(0, n . n')^NORMAL_POWER``. A pixel none of whose neighbours is on its surface
takes 0 (no change).
"""

from __future__ import annotations

import numpy as np

DEPTH_SIGMA = 0.02
"""Relative depth difference at which a neighbour's weight falls to 1/e."""
NORMAL_POWER = 8.0
"""Exponent of the normals' cosine in a neighbour's weight."""


def lattice_mask(height: int, width: int, stride: int) -> np.ndarray:
    """(H W,) bool: the pixels of the lattice, every ``stride``-th of each row and column."""
    mask = np.zeros((height, width), bool)
    mask[::stride, ::stride] = True
    return mask.ravel()


def joint_upsample(values: np.ndarray, computed: np.ndarray, depth: np.ndarray, normals: np.ndarray,
                   stride: int) -> np.ndarray:
    """Fill every pixel from the lattice pixels around it.

    Args:
        values: (H W, C) float, valid at the ``computed`` pixels (others are ignored).
        computed: (H W,) bool, the lattice pixels that hold a value (a subset of
            :func:`lattice_mask`'s).
        depth: (H, W) float, camera depth of each pixel (0 or inf: no surface).
        normals: (H W, 3) float, unit normals.
        stride: the lattice's spacing in pixels.

    Returns:
        (H W, C) float64: the computed values where they are, the upsampled ones elsewhere.
    """
    h, w = depth.shape
    exact = np.asarray(values, np.float64).reshape(h * w, -1)
    computed = np.asarray(computed, bool).reshape(h, w)
    if stride == 1:
        return np.where(computed.reshape(-1, 1), exact, 0.0)
    values = exact.astype(np.float32).reshape(h, w, -1)
    normals = np.asarray(normals, np.float32).reshape(h, w, 3)
    depth = np.nan_to_num(np.asarray(depth, np.float32), nan=0.0, posinf=0.0, neginf=0.0)

    def lattice(image, fill):
        """The lattice pixels of ``image``, one more row and column of ``fill`` at the far edges."""
        part = image[::stride, ::stride]
        padded = np.full((part.shape[0] + 1, part.shape[1] + 1, *part.shape[2:]), fill, part.dtype)
        padded[:part.shape[0], :part.shape[1]] = part
        return padded

    lattice_values, lattice_computed = lattice(values, 0.0), lattice(computed, False)
    lattice_depth, lattice_normals = lattice(depth, 0.0), lattice(normals, 0.0)
    out = np.zeros_like(values)
    # pixels at one offset (a, b) within their lattice cell share their neighbours' offsets and
    # bilinear weights: each offset is a handful of whole-array operations
    for a in range(stride):
        for b in range(stride):
            z, n = depth[a::stride, b::stride], normals[a::stride, b::stride]
            rows, columns = z.shape
            total = np.zeros((rows, columns, values.shape[2]), np.float32)
            weight_sum = np.zeros((rows, columns), np.float32)
            for dy in (0, 1):
                for dx in (0, 1):
                    window = (slice(dy, dy + rows), slice(dx, dx + columns))
                    bilinear = ((a / stride) if dy else 1.0 - a / stride) * ((b / stride) if dx else 1.0 - b / stride)
                    relative = (lattice_depth[window] - z) / (np.maximum(np.abs(z), 1e-6) * DEPTH_SIGMA)
                    facing = np.maximum(np.einsum("ijk,ijk->ij", n, lattice_normals[window]), 0.0) ** NORMAL_POWER
                    weight = np.where(lattice_computed[window], (bilinear + 1e-6) * np.exp(-relative * relative) * facing,
                                      0.0).astype(np.float32)
                    total += weight[..., None] * lattice_values[window]
                    weight_sum += weight
            out[a::stride, b::stride] = np.where(weight_sum[..., None] > 0,
                                                 total / np.maximum(weight_sum, 1e-30)[..., None], 0.0)
    return np.where(computed.reshape(-1, 1), exact, out.reshape(h * w, -1))


def upsampled_change(change: np.ndarray, lanes: np.ndarray, surfaces: np.ndarray, depth: np.ndarray,
                     normals: np.ndarray, stride: int) -> np.ndarray:
    """A change computed at lattice pixels, upsampled over the whole image (:func:`joint_upsample`
    on the box around the lattice pixels it is not zero at, a cell wider; zero elsewhere).

    Args:
        change: (L, C) the values at the lattice pixels ``lanes`` (L,) (row-major indices).
        lanes: which pixels ``change`` belongs to.
        surfaces: (H W,) bool, the pixels the change applies to (real surfaces); 0 elsewhere.
        depth: (H, W) the G-buffer's depth.
        normals: (H W, 3) unit normals.
        stride: the lattice's spacing.

    Returns:
        (H W, C) float64.
    """
    h, w = depth.shape
    out = np.zeros((h * w, change.shape[1]))
    nonzero = lanes[np.any(change != 0, axis=1)]
    if len(nonzero) == 0:
        return out
    rows, columns = nonzero // w, nonzero % w
    top, left = max(rows.min() - stride, 0) // stride * stride, max(columns.min() - stride, 0) // stride * stride
    bottom, right = min(rows.max() + stride + 1, h), min(columns.max() + stride + 1, w)
    values = np.zeros((h * w, change.shape[1]))
    values[lanes] = change
    computed = np.zeros(h * w, bool)
    computed[lanes] = True
    box = (slice(top, bottom), slice(left, right))
    crop = [a.reshape(h, w, -1)[box] for a in (values, computed, normals)]
    filled = joint_upsample(crop[0].reshape(-1, change.shape[1]), crop[1].ravel(), depth[box],
                            crop[2].reshape(-1, 3), stride)
    out.reshape(h, w, -1)[box] = filled.reshape(bottom - top, right - left, -1)
    return np.where(surfaces[:, None], out, 0.0)
