"""Selecting pixel pairs for colour compensation (thesis section 7.2.1, figure 7.3).

Pairs of the current input image u (the camera's LDR values) and the reference image r (the
point cloud splatted into the current view, in reference space) are rejected, in this order,
when the input is clipped or the reference, mapped into the input's colours, is near
saturation (see :func:`select_pairs`), when the reference has no data, when either image
has a strong gradient there, when the hue-saturation distance is large (coarse filter), and
when, after applying last frame's transform C_{t-1} and this frame's change of exposure, the
full HSV distance is large (fine filter).
Hue is circular: distances wrap it (the thesis uses the plain Euclidean distance on hue in [0, 1]).

Unlike the thesis, the coarse filter and the weights of eq. 7.1 compare the reference with the
input *after* C_{t-1}, not with the raw input: a white-balance change shifts the raw hues of
some colours more than others, and weighting pairs by that shift biased the estimate per
channel; the bias then compounded through the reference. And the fine filter first scales the predicted
values by the median ratio of reference to predicted value among the pairs the coarse filter
left: compared after C_{t-1} alone, a frame whose exposure rose by a third more than the
threshold only kept pairs whose noise happened to cancel the change, the estimate stayed near
C_{t-1}, and over a scan of the whole room (exposure changing severalfold) it drifted far.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import cv2
import numpy as np

from arlight.core.colour import channel_extremes, gamma_to_linear, rgb_to_hsv


class Pair(IntEnum):
    """Per-pixel outcome of the selection (the colour code of figure 7.3)."""

    ACCEPTED = 0
    SATURATED = 1
    NO_REFERENCE = 2
    GRADIENT = 3
    HUE_SATURATION = 4
    HSV = 5


@dataclass(frozen=True)
class SelectionSettings:
    """Thresholds. Saturation limits are on the encoded input in [0, 1]; gradients are relative
    (:func:`relative_gradient`); distances are in HSV of linear colours (hue, saturation in [0, 1],
    value relative to the reference's)."""

    dark: float = 0.03
    bright: float = 0.97
    gradient: float = 0.2
    hue_saturation: float = 0.25
    hsv: float = 0.2
    gamma: float = 2.2


def _hsv(linear: np.ndarray) -> np.ndarray:
    """HSV of linear colours (value may exceed 1 for HDR reference colours)."""
    return rgb_to_hsv(np.maximum(linear, 0.0))


def hue_saturation_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance in the hue-saturation plane of HSV colours (..., 3), hue wrapped."""
    dh = np.abs(a[..., 0] - b[..., 0])
    dh = np.minimum(dh, 1.0 - dh)
    return np.sqrt(dh * dh + (a[..., 1] - b[..., 1]) ** 2)


def hsv_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """HSV distance of colours (..., 3): hue (wrapped) and saturation as above, and the value
    difference relative to the larger value, so that HDR reference colours compare alike."""
    dv = (a[..., 2] - b[..., 2]) / np.maximum(np.maximum(a[..., 2], b[..., 2]), 1e-6)
    return np.sqrt(hue_saturation_distance(a, b) ** 2 + dv * dv)


def relative_gradient(luminance: np.ndarray) -> np.ndarray:
    """Sobel gradient magnitude of linear luminance (H, W) relative to its local 3x3 mean.

    Relative and linear, it treats brighter and darker noise alike: a gradient measured on
    gamma-encoded values rejects dark outliers more often than bright ones, and that selection
    bias compounds from frame to frame through the reference image.
    """
    gx = cv2.Sobel(luminance, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(luminance, cv2.CV_32F, 0, 1, ksize=3)
    mean = cv2.blur(luminance, (3, 3))
    return np.sqrt(gx * gx + gy * gy) / 8.0 / np.maximum(mean, 1e-6)  # a unit relative step gives 0.5


@dataclass
class PairSelection:
    """outcome: (H, W) uint8 of :class:`Pair`; u, r: (n, 3) linear input and reference colours of
    the accepted pairs; hs_distance: (n,) hue-saturation distance of C_{t-1} u to r (eq. 7.1)."""

    outcome: np.ndarray
    u: np.ndarray
    r: np.ndarray
    hs_distance: np.ndarray

    def counts(self) -> dict[str, int]:
        """Pixels per outcome, by name."""
        values = np.bincount(self.outcome.ravel(), minlength=len(Pair))
        return {pair.name.lower(): int(values[pair]) for pair in Pair}


def select_pairs(input_ldr: np.ndarray, reference: np.ndarray, has_reference: np.ndarray,
                 previous: np.ndarray, settings: SelectionSettings = SelectionSettings()) -> PairSelection:
    """Select pairs between the input (H, W, 3) LDR image and the linear reference (H, W, 3).

    has_reference: (H, W) bool, pixels the splatted point cloud really covered (not hole-filled).
    previous: C_{t-1}, 3x3, mapping linearised input to reference space.
    """
    encoded = np.asarray(input_ldr, np.float32)
    linear = gamma_to_linear(encoded, settings.gamma)
    reference = np.asarray(reference, np.float32)
    outcome = np.full(encoded.shape[:2], Pair.ACCEPTED, np.uint8)

    def reject(mask: np.ndarray, reason: Pair) -> None:
        outcome[(outcome == Pair.ACCEPTED) & mask] = reason

    # Saturation: the input's clipped values are wrong, and so is a pair whose reference, mapped
    # into the input's colours by C_{t-1}^-1, is near either end. Testing the noisy input itself
    # against the thresholds would truncate its noise at the bright end, bias the input dark and
    # the estimate bright, and that bias would compound from frame to frame.
    expected = np.maximum(reference @ np.linalg.inv(np.asarray(previous, np.float32)).T, 0.0)
    expected_encoded = np.where(has_reference[..., None], expected, 0.5) ** (1.0 / settings.gamma)
    input_low, input_high = channel_extremes(encoded)
    expected_low, expected_high = channel_extremes(expected_encoded)
    reject((input_low <= 0.5 / 255) | (input_high >= 254.5 / 255) | (expected_low <= settings.dark)
           | (expected_high >= settings.bright), Pair.SATURATED)
    reject(~has_reference, Pair.NO_REFERENCE)
    weights = np.array([0.2126, 0.7152, 0.0722], np.float32)
    reject((relative_gradient(linear @ weights) > settings.gradient)
           | (relative_gradient(reference @ weights) > settings.gradient), Pair.GRADIENT)
    hsv_r = _hsv(reference)
    hsv_predicted = _hsv(linear @ np.asarray(previous, np.float32).T)
    hs = hue_saturation_distance(hsv_predicted, hsv_r)
    reject(hs > settings.hue_saturation, Pair.HUE_SATURATION)
    # the fine filter compares values after this frame's exposure change, the median value ratio
    # of the pairs left (hue and saturation do not depend on exposure, value does)
    left = outcome == Pair.ACCEPTED
    if left.any():
        ratio = hsv_r[..., 2] / np.maximum(hsv_predicted[..., 2], 1e-6)
        exposure = float(np.median(np.compress(left.ravel(), ratio.ravel())))
        hsv_predicted[..., 2] *= exposure
    reject(hsv_distance(hsv_predicted, hsv_r) > settings.hsv, Pair.HSV)
    accepted = (outcome == Pair.ACCEPTED).ravel()  # np.compress: faster than a boolean index

    def kept(image: np.ndarray) -> np.ndarray:
        return np.compress(accepted, image.reshape(len(accepted), -1), axis=0).reshape(-1, *image.shape[2:])

    return PairSelection(outcome, kept(linear), kept(reference), kept(hs))
