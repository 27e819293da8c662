"""Differential composition of a camera image with two simulations (thesis eq. 4.4, figure 4.7).

Inside the virtual object's mask the pixel shows the simulation with the object, L_{r+v};
everywhere else the camera image plus the difference the object makes,
L_f = L_c + (L_{r+v} - L_r), or, in Debevec's ratio form, L_f = L_c * L_{r+v} / L_r.
"""

from __future__ import annotations

from typing import Literal

import numpy as np


def compose_difference(camera: np.ndarray, object_radiance: np.ndarray, delta: np.ndarray,
                       coverage: np.ndarray) -> np.ndarray:
    """L_f = m L_{r+v} + (1 - m)(L_c + delta) for images ``(H, W, 3)`` and coverage m ``(H, W)``
    in [0, 1]: the difference form of eq. 4.4 when the difference delta = L_{r+v} - L_r is
    estimated directly (thesis eq. 7.8). Clamped at 0. Returns float32."""
    m = np.clip(np.asarray(coverage, np.float32), 0.0, 1.0)[..., None]
    result = m * np.asarray(object_radiance, np.float32) + (1.0 - m) * (np.asarray(camera, np.float32) + delta)
    return np.maximum(result, 0.0).astype(np.float32)


def differential_compose(
    camera: np.ndarray,
    with_object: np.ndarray,
    without_object: np.ndarray,
    mask: np.ndarray,
    mode: Literal["difference", "ratio"] = "difference",
    epsilon: float = 1e-6,
) -> np.ndarray:
    """Augmented image ``(H, W, 3)`` float32 from linear images of the same shape.

    camera: L_c, the (colour-compensated) camera image. with_object / without_object: L_{r+v}
    and L_r. mask: ``(H, W)`` coverage of the virtual object in [0, 1] (fractional at
    anti-aliased edges: the two cases are blended). In ``ratio`` mode, pixels where
    L_r < epsilon keep the camera value. The result is clamped at 0 (noise in L_r can push
    L_c + delta below zero).
    """
    camera, with_object, without_object = (np.asarray(a, np.float32) for a in (camera, with_object, without_object))
    if not (camera.shape == with_object.shape == without_object.shape):
        raise ValueError(
            f"image shapes differ: camera {camera.shape}, with object {with_object.shape}, "
            f"without object {without_object.shape}"
        )
    coverage = np.clip(np.asarray(mask, np.float32), 0.0, 1.0)
    if coverage.shape != camera.shape[:2]:
        raise ValueError(f"mask is {coverage.shape}, images are {camera.shape[:2]}")
    if mode == "difference":
        return compose_difference(camera, with_object, with_object - without_object, coverage)
    if mode == "ratio":
        safe = without_object >= epsilon
        background = np.where(safe, camera * with_object / np.where(safe, without_object, 1.0), camera)
        return compose_difference(background, with_object, np.zeros_like(background), coverage)
    raise ValueError(f"unknown composition mode {mode!r}: use 'difference' or 'ratio'")
