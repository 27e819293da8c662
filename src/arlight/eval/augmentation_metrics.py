"""Errors of an augmented frame against the synthetic world's ground truth (thesis section 7.6).

Our images are in the capture's reference space (frame 0's linearised colours); the simulated
device made them from radiance with frame 0's gains (exposure times white balance), so
dividing by those gains brings them into the truth's radiance units.

The path-traced truth of a difference image stays noisy (at a few hundred spp its standard
error can be about as large as the difference itself), so difference images are compared after the
same Gaussian blur as :meth:`AugmentationTruth.changed_region` uses, which keeps a shadow's
shape and removes most of that noise, and a second figure also takes the truth's remaining
variance out of the squared error (``*_noise_corrected``).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from arlight.core.colour import luminance
from arlight.world.groundtruth import AugmentationTruth

BLUR_PX = 2.0


def relative_rmse(estimate: np.ndarray, truth: np.ndarray, region: np.ndarray) -> float:
    """RMSE of ``estimate`` against ``truth`` (H, W, 3) over ``region`` (H, W) bool, relative to
    the RMS of the truth there; NaN for an empty region."""
    if not region.any():
        return float("nan")
    error = np.sqrt(np.mean((estimate[region] - truth[region]) ** 2))
    return float(error / max(np.sqrt(np.mean(truth[region] ** 2)), 1e-12))


def _blur(image: np.ndarray, sigma: float) -> np.ndarray:
    return np.stack([ndimage.gaussian_filter(image[..., c], sigma) for c in range(image.shape[-1])], axis=-1)


def clearly_changed(truth: AugmentationTruth, blur_px: float = BLUR_PX) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The region (H, W) bool where the truth's difference image changes clearly: its
    :meth:`AugmentationTruth.changed_region`, where the blurred true difference off the object is
    also above three standard errors; with that blurred difference and its variance (H, W, 3)."""
    reference = _blur(truth.surroundings_delta(truth.delta), blur_px)
    # sum of squared weights of a Gaussian of std s is a Gaussian of std s / sqrt(2), over 4 pi s^2
    variance = _blur(truth.surroundings_delta(truth.delta_noise**2), blur_px / np.sqrt(2.0)) / (4.0 * np.pi * blur_px**2)
    # where the blurred truth is not clearly above its own noise, choosing pixels by it would
    # pick the ones whose noise happens to be large, and bias every figure upwards
    region = truth.changed_region(blur_px=blur_px) & (np.abs(luminance(reference)) > 3.0 * np.sqrt(
        luminance(variance)))
    return region, reference, variance


def difference_errors(delta: np.ndarray, truth: AugmentationTruth, blur_px: float = BLUR_PX) -> dict:
    """Errors of a difference image ``delta`` (H, W, 3, the truth's radiance units) off the true
    object (its pixels zeroed in both images before the blur) in the region the true difference
    changes clearly (above three standard errors of the blurred truth, and
    :meth:`AugmentationTruth.changed_region`): ``delta_rel_rmse`` of the blurred images, and
    ``delta_rel_rmse_noise_corrected`` with the blurred truth's variance (the Gaussian's squared
    weights applied to the truth's per-pixel variance) taken out of the squared error and of the
    truth's power."""
    # off the object only, for both (a renderer's difference may or may not include the object)
    ours = _blur(truth.surroundings_delta(delta), blur_px)
    region, reference, variance = clearly_changed(truth, blur_px)
    if not region.any():
        return {"delta_rel_rmse": float("nan"), "delta_rel_rmse_noise_corrected": float("nan"), "changed_pixels": 0}
    noise = float(np.mean(variance[region]))
    error = max(float(np.mean((ours[region] - reference[region]) ** 2)) - noise, 0.0)
    power = max(float(np.mean(reference[region] ** 2)) - noise, 1e-12)
    return {"delta_rel_rmse": relative_rmse(ours, reference, region),
            "delta_rel_rmse_noise_corrected": float(np.sqrt(error / power)), "changed_pixels": int(region.sum())}


def augmentation_errors(delta_reference: np.ndarray, augmented_reference: np.ndarray, truth: AugmentationTruth,
                        reference_gains: np.ndarray) -> dict:
    """:func:`difference_errors` of our difference image and ``object_rel_rmse``, the augmented
    image inside the true object mask. Inputs (H, W, 3) in reference space; gains (3,)."""
    scale = 1.0 / np.asarray(reference_gains, np.float64)
    inside = truth.mask > 0.5
    return {**difference_errors(delta_reference * scale, truth),
            "object_rel_rmse": relative_rmse(augmented_reference * scale, truth.with_object.radiance, inside),
            "object_pixels": int(inside.sum())}


def convergence_errors(delta: np.ndarray, augmented: np.ndarray, limit_delta: np.ndarray,
                       limit_augmented: np.ndarray, truth: AugmentationTruth, blur_px: float = BLUR_PX) -> dict:
    """How far a render is from its own limit (the same renderer's picture after many more
    passes), in the object and its shadow: ``delta_rel_rmse``, the difference image against the
    limit's, blurred alike, over the region the true difference changes clearly
    (:func:`clearly_changed`); ``object_rel_rmse``, the augmented image against the limit's
    inside the true object mask. Inputs (H, W, 3), one space for all (the gains cancel)."""
    region, _, _ = clearly_changed(truth, blur_px)
    ours, limit = (_blur(truth.surroundings_delta(d), blur_px) for d in (delta, limit_delta))
    return {"delta_rel_rmse": relative_rmse(ours, limit, region),
            "object_rel_rmse": relative_rmse(augmented, limit_augmented, truth.mask > 0.5)}
