"""Errors of an augmented frame against the synthetic world's ground truth (thesis section 7.6).

Our images are in the capture's reference space (frame 0's linearised colours); the simulated
device made them from radiance with frame 0's gains (exposure times white balance), so
dividing by those gains brings them into the truth's radiance units.
"""

from __future__ import annotations

import numpy as np

from arlight.world.groundtruth import AugmentationTruth


def relative_rmse(estimate: np.ndarray, truth: np.ndarray, region: np.ndarray) -> float:
    """RMSE of ``estimate`` against ``truth`` (H, W, 3) over ``region`` (H, W) bool, relative to
    the RMS of the truth there; NaN for an empty region."""
    if not region.any():
        return float("nan")
    error = np.sqrt(np.mean((estimate[region] - truth[region]) ** 2))
    return float(error / max(np.sqrt(np.mean(truth[region] ** 2)), 1e-12))


def augmentation_errors(delta_reference: np.ndarray, augmented_reference: np.ndarray, truth: AugmentationTruth,
                        reference_gains: np.ndarray) -> dict:
    """``delta_rel_rmse``: the difference image in the region where the true difference changes
    the background (:meth:`AugmentationTruth.changed_region`); ``object_rel_rmse``: the augmented
    image inside the true object mask. Inputs (H, W, 3) in reference space; gains (3,)."""
    scale = 1.0 / np.asarray(reference_gains, np.float64)
    region = truth.changed_region()
    inside = truth.mask > 0.5
    return {"delta_rel_rmse": relative_rmse(delta_reference * scale, truth.delta, region),
            "object_rel_rmse": relative_rmse(augmented_reference * scale, truth.with_object.radiance, inside),
            "changed_pixels": int(region.sum()), "object_pixels": int(inside.sum())}
