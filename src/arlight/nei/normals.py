"""Normal estimation from sparse or dense depth (thesis section 7.3, figures 7.4 and 7.5).

Every depth sample spans a disk of ``radius`` pixels; a sample's neighbourhood is the list of up
to ``k`` samples whose disks cover it, nearest first (found with a k-d tree). Samples farther than ``max_depth_gap`` (0.1 m) in depth from
the nearest sample are discarded. The plane through the neighbourhood's mean is fitted by the
normal equations for the three cases n_z = 1, n_y = 1, n_x = 1, solved by Cramer's rule, keeping
the case with the largest determinant; fewer than three samples or a determinant that is small
against the spread give no normal. The view ray through the sample's pixel meets the plane at
the refined depth. Dense depth is the special case of one sample per pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from arlight.core.cameras import PinholeCamera


@dataclass(frozen=True)
class NormalSettings:
    """radius: disk radius in pixels (device specific: sparse Tango-like depth at 320x240 wants
    about 10 with k = 30; dense depth sampled every 2nd pixel about 4.5 with k = 16); k: list length; max_depth_gap: metres; min_condition: the
    smallest accepted determinant relative to the cube of the neighbourhood's spread."""

    radius: float = 6.0
    k: int = 16
    max_depth_gap: float = 0.1
    min_condition: float = 1e-3


@dataclass
class NormalResult:
    """normals: (N, 3) unit camera-space normals facing the camera (NaN where none was found);
    depth: (N,) refined depth in metres (the input depth where no normal was found);
    neighbours: (N,) number of samples used (k-hat); valid: (N,) bool."""

    normals: np.ndarray
    depth: np.ndarray
    neighbours: np.ndarray
    valid: np.ndarray


def neighbour_lists(positions: np.ndarray, settings: NormalSettings) -> tuple[np.ndarray, np.ndarray]:
    """Per sample, the ids of up to k samples whose disks of ``radius`` pixels cover it, nearest
    first: ((N, k) int, (N, k) bool present). positions: (N, 2) image coordinates.

    The disks' overlap lists are found with SciPy's k-d tree (a k-nearest query bounded by the
    radius), which gives the same neighbourhoods as rasterising the disks, sorted by distance.
    """
    positions = np.asarray(positions, np.float64)
    tree = cKDTree(positions)
    k = min(settings.k, len(positions))
    _, ids = tree.query(positions, k=k, distance_upper_bound=settings.radius, workers=-1)
    ids = np.asarray(ids).reshape(len(positions), k)
    present = ids < len(positions)
    if k < settings.k:
        pad = settings.k - k
        ids = np.pad(ids, ((0, 0), (0, pad)), constant_values=len(positions))
        present = np.pad(present, ((0, 0), (0, pad)))
    return np.where(present, ids, 0), present


def fit_planes(points: np.ndarray, mask: np.ndarray, min_condition: float) -> tuple[np.ndarray, np.ndarray,
                                                                                    np.ndarray]:
    """Planes through masked neighbourhoods. points: (N, k, 3); mask: (N, k) bool.

    Returns (unit normals (N, 3), centroids (N, 3), valid (N,)).
    """
    count = mask.sum(axis=1)
    weights = mask.astype(np.float64)
    safe = np.maximum(count, 1)[:, None]
    centroid = (points * weights[..., None]).sum(axis=1) / safe
    d = (points - centroid[:, None, :]) * weights[..., None]
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    xx, xy, xz = (x * x).sum(1), (x * y).sum(1), (x * z).sum(1)
    yy, yz, zz = (y * y).sum(1), (y * z).sum(1), (z * z).sum(1)
    det_x, det_y, det_z = yy * zz - yz * yz, xx * zz - xz * xz, xx * yy - xy * xy
    normal_x = np.stack([det_x, xz * yz - xy * zz, xy * yz - xz * yy], axis=1)  # n_x = 1 (Cramer)
    normal_y = np.stack([xz * yz - xy * zz, det_y, xy * xz - yz * xx], axis=1)  # n_y = 1
    normal_z = np.stack([xy * yz - xz * yy, xy * xz - yz * xx, det_z], axis=1)  # n_z = 1
    dets = np.stack([det_x, det_y, det_z], axis=1)
    best = np.argmax(dets, axis=1)
    normal = np.choose(best[:, None], [normal_x, normal_y, normal_z])
    largest = dets[np.arange(len(dets)), best]
    spread = (xx + yy + zz) / 2
    valid = (count >= 3) & (largest > min_condition * spread * spread) & (largest > 0)
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    return normal / np.where(length > 0, length, 1.0), centroid, valid


def estimate_normals(camera: PinholeCamera, samples: np.ndarray, settings: NormalSettings = NormalSettings(),
                     neighbours: tuple[np.ndarray, np.ndarray] | None = None) -> NormalResult:
    """Normals and refined depth at depth samples (N, 3) rows (x pixel, y pixel, depth metres).

    neighbours: precomputed :func:`neighbour_lists` (to time the two stages apart), else computed here.
    """
    samples = np.asarray(samples, np.float64)
    depth = samples[:, 2]
    rays = camera.unproject(samples[:, :2])
    rays = rays / rays[:, 2:3]  # z = 1
    points = rays * depth[:, None]
    if neighbours is None:
        neighbours = neighbour_lists(samples[:, :2], settings)
    lists, present = neighbours
    present = present.copy()
    reference = depth[lists[:, 0]]  # the nearest listed sample (the centre itself when present)
    present &= np.abs(depth[lists] - reference[:, None]) <= settings.max_depth_gap
    normals, centroid, valid = fit_planes(points[lists], present, settings.min_condition)
    facing = np.sum(normals * rays, axis=1) > 0
    normals[facing] *= -1.0
    # refine: the ray t * ray (z = t) meets the plane n . (p - c) = 0 at t = n . c / n . ray
    denominator = np.sum(normals * rays, axis=1)
    refined = np.where(np.abs(denominator) > 1e-6, np.sum(normals * centroid, axis=1) / np.where(
        np.abs(denominator) > 1e-6, denominator, 1.0), depth)
    plausible = valid & (np.abs(refined - depth) <= settings.max_depth_gap)
    normals[~valid] = np.nan
    return NormalResult(normals.astype(np.float32), np.where(plausible, refined, depth).astype(np.float32),
                        present.sum(axis=1).astype(np.int32), valid)
