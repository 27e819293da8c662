"""Error measures of colour compensation: against simulator truth, and photometric consistency
of real frames reprojected through depth and pose."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from arlight.capture.frame import Frame
from arlight.core.cameras import backproject_depth
from arlight.core.colour import gamma_to_linear, luminance
from arlight.core.pose import invert, transform_points


def relative_transform_error(estimate: np.ndarray, truth: np.ndarray, colours: np.ndarray) -> float:
    """Median over colours (N, 3) of |C u - T u| / |T u| for an estimated and a true 3x3 transform."""
    target = colours @ np.asarray(truth).T
    return float(np.median(np.linalg.norm(colours @ np.asarray(estimate).T - target, axis=1)
                           / np.maximum(np.linalg.norm(target, axis=1), 1e-9)))


def reprojected_log_ratio(first: Frame, second: Frame, transform_first: np.ndarray, transform_second: np.ndarray,
                          gamma: float = 2.2, stride: int = 4, blur_px: float = 4.0) -> float:
    """Mean |log(Y_1 / Y_2)| of luminance over pixels of ``second`` seen in ``first`` (see
    :func:`reprojected_log_differences`); NaN if no pixel overlaps."""
    differences = reprojected_log_differences(first, second, transform_first, transform_second, gamma, stride, blur_px)
    return float(np.mean(np.abs(differences))) if len(differences) else float("nan")


def best_gain_log_ratio(first: Frame, second: Frame, gamma: float = 2.2, stride: int = 4, blur_px: float = 4.0) -> float:
    """The floor of :func:`reprojected_log_ratio` for any global exposure compensation of the raw
    pair: mean |d - median d| of the log differences d, the best one luminance gain between the two
    frames can do (the median minimises the mean absolute deviation). What is left is what no
    global gain explains: misregistered colour and depth, view-dependent gloss, vignetting, JPEG."""
    differences = reprojected_log_differences(first, second, np.eye(3), np.eye(3), gamma, stride, blur_px)
    return float(np.mean(np.abs(differences - np.median(differences)))) if len(differences) else float("nan")


def reprojected_log_differences(first: Frame, second: Frame, transform_first: np.ndarray,
                                transform_second: np.ndarray, gamma: float = 2.2, stride: int = 4,
                                blur_px: float = 4.0) -> np.ndarray:
    """log(Y_1 / Y_2) of luminance at the pixels of ``second`` seen in ``first``: (M,) float.

    Each frame's linearised colours are mapped by its transform (identity for raw frames).
    Pixels of ``second`` are lifted with its depth, projected into ``first`` and compared with
    the nearest pixel there; dark or saturated pixels and pixels whose depth disagrees with
    ``first``'s (occlusion) by more than 5 % are left out. Both images are first blurred by a
    Gaussian of ``blur_px`` pixels, so that the few pixels of colour-depth misregistration of a
    real RGB-D camera weigh less than its exposure and white balance. Empty if no pixel overlaps.
    """
    if blur_px > 0:
        first = replace(first, colour_ldr=cv2.GaussianBlur(first.colour_ldr, (0, 0), blur_px))
        second = replace(second, colour_ldr=cv2.GaussianBlur(second.colour_ldr, (0, 0), blur_px))
    camera = second.camera
    points = backproject_depth(camera, second.depth)[::stride, ::stride].reshape(-1, 3)
    colours = second.colour_ldr[::stride, ::stride].reshape(-1, 3)
    valid = np.isfinite(points[:, 2])
    world = transform_points(second.world_from_camera, points[valid].astype(np.float64))
    in_first = transform_points(invert(first.world_from_camera), world)
    pixels, front = first.camera.project(in_first)
    column, row = np.round(pixels[:, 0]).astype(int), np.round(pixels[:, 1]).astype(int)
    inside = front & (column >= 0) & (column < first.camera.width) & (row >= 0) & (row < first.camera.height)
    c1 = np.zeros((inside.sum(), 3), np.float32)
    c1[:] = first.colour_ldr[row[inside], column[inside]]
    c2 = colours[valid][inside]
    depth_first = first.depth[row[inside], column[inside]]
    agree = np.abs(depth_first - in_first[inside, 2]) < 0.05 * in_first[inside, 2]
    usable = agree & (c1.min(1) > 0.03) & (c1.max(1) < 0.97) & (c2.min(1) > 0.03) & (c2.max(1) < 0.97)
    if not usable.any():
        return np.zeros(0)
    y1 = luminance(gamma_to_linear(c1[usable], gamma) @ np.asarray(transform_first, np.float32).T)
    y2 = luminance(gamma_to_linear(c2[usable], gamma) @ np.asarray(transform_second, np.float32).T)
    keep = (y1 > 0) & (y2 > 0)
    return np.log(y1[keep] / y2[keep])
