"""Colour transfer functions, HSV and luminance on ``(..., 3)`` float arrays.

The sRGB transfer functions come from colour-science, the pure power law from NumPy; values
are linear RGB (Rec. 709 / sRGB primaries) unless a name says ``srgb`` or ``gamma``.
"""

from __future__ import annotations

import os

# colour-science warns at import that Matplotlib is absent; arlight does not plot through it.
os.environ.setdefault("COLOUR_SCIENCE__FILTER_USAGE_WARNINGS", "True")

import colour  # noqa: E402
import cv2  # noqa: E402
import numpy as np  # noqa: E402

#: Rec. 709 luminance weights: the Y row of the sRGB-to-XYZ matrix, shape (3,).
LUMINANCE_WEIGHTS = np.asarray(colour.models.RGB_COLOURSPACE_sRGB.matrix_RGB_to_XYZ[1], dtype=np.float64)


def srgb_to_linear(values: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB decoding: encoded values in [0, 1] -> linear, same shape, float32."""
    return np.asarray(colour.cctf_decoding(np.asarray(values, np.float64), function="sRGB"), np.float32)


def linear_to_srgb(values: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB encoding: linear values -> encoded, same shape, float32 (not clipped)."""
    return np.asarray(colour.cctf_encoding(np.asarray(values, np.float64), function="sRGB"), np.float32)


def gamma_to_linear(values: np.ndarray, gamma: float = 2.2) -> np.ndarray:
    """Pure power-law decoding ``v ** gamma`` (negative inputs clamp to 0), float32. NumPy's
    float32 power: colour-science's ``gamma_function`` works in float64 and is several times
    slower, and a few of these run every frame."""
    return np.power(np.maximum(np.asarray(values, np.float32), np.float32(0.0)), np.float32(gamma))


def linear_to_gamma(values: np.ndarray, gamma: float = 2.2) -> np.ndarray:
    """Pure power-law encoding ``v ** (1 / gamma)`` (negative inputs clamp to 0), float32."""
    return gamma_to_linear(values, 1.0 / gamma)


def channel_extremes(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smallest and largest channel of each colour: ``(..., 3)`` -> two ``(...)`` arrays. Taken
    channel by channel: NumPy's min and max over a last axis of length 3 are about 20 times
    slower on a frame."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return np.minimum(np.minimum(r, g), b), np.maximum(np.maximum(r, g), b)


def rgb_to_hsv(rgb: np.ndarray) -> np.ndarray:
    """RGB (non-negative; values above 1 allowed) -> HSV with hue and saturation in [0, 1] and
    value = max(R, G, B); ``(..., 3)`` float32. OpenCV's float conversion (hue in degrees) is
    about 20 times faster than colour-science's on a frame."""
    rgb = np.ascontiguousarray(rgb, np.float32)
    hsv = cv2.cvtColor(rgb.reshape(-1, 1, 3), cv2.COLOR_RGB2HSV).reshape(rgb.shape)
    hsv[..., 0] /= 360.0
    return hsv


def hsv_to_rgb(hsv: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rgb_to_hsv`; ``(..., 3)`` float32."""
    return np.asarray(colour.HSV_to_RGB(np.asarray(hsv, np.float64)), np.float32)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Relative luminance Y of linear Rec. 709 RGB: ``(..., 3)`` -> ``(...)`` float32."""
    return np.asarray(np.asarray(rgb, np.float64) @ LUMINANCE_WEIGHTS, np.float32)
