"""Colour compensation against known synthetic transforms."""

import numpy as np

from arlight.core.colour import linear_to_gamma
from arlight.nei.acquisition.compensation import (
    ColourCompensator,
    CompensationSettings,
    approximation,
    linear_estimate,
    pair_weights,
)
from arlight.nei.acquisition.pair_selection import Pair, hue_saturation_distance, select_pairs

TRUE = np.array([[1.30, 0.05, 0.00], [0.02, 1.10, 0.03], [0.00, 0.04, 0.85]])


def test_weights_follow_equation_7_1():
    d = np.array([0.0, 0.25, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(pair_weights(d, 2.0), [1.0, 0.5625, 0.25, 0.0, 0.0])
    np.testing.assert_allclose(pair_weights(d, 8.0), (1 - np.minimum(d, 1)) ** 8)


def test_estimates_recover_known_transforms(rng):
    u = rng.uniform(0.02, 0.8, (5000, 3))
    r = u @ TRUE.T
    w = np.ones(len(u))
    np.testing.assert_allclose(linear_estimate(u, r, w, np.eye(3), regularisation=0.0), TRUE, atol=1e-9)
    diagonal = np.diag([1.4, 0.9, 0.7])
    np.testing.assert_allclose(approximation(u, u @ diagonal, w), diagonal, atol=1e-12)
    regularised = linear_estimate(u, r, w, approximation(u, r, w), regularisation=5e-2)
    assert np.abs(regularised - TRUE).max() < 0.05  # pulled slightly towards A_t, still close


def test_hue_distance_wraps_around_red():
    a, b = np.array([[0.98, 0.5, 0.5]]), np.array([[0.02, 0.5, 0.5]])
    np.testing.assert_allclose(hue_saturation_distance(a, b), [0.04], atol=1e-12)


def synthetic_frame(rng, transform, size=(120, 160)):
    """A textured reference (HDR, reference space) and the input a camera with ``transform^-1`` makes."""
    h, w = size
    blocks = rng.uniform(0.05, 0.6, (h // 8 + 1, w // 8 + 1, 3))
    reference = np.repeat(np.repeat(blocks, 8, 0), 8, 1)[:h, :w].astype(np.float32)
    linear_input = reference @ np.linalg.inv(transform).T
    return np.clip(linear_to_gamma(linear_input), 0, 1).astype(np.float32), reference


def test_compensator_recovers_the_transform_and_counts_rejections(rng):
    ldr, reference = synthetic_frame(rng, TRUE)
    has_reference = np.ones(ldr.shape[:2], bool)
    has_reference[:10] = False
    ldr[-10:] = 1.0  # over-exposed rows
    compensator = ColourCompensator(CompensationSettings(regularisation=1e-5))
    first = compensator.update(0, ldr, reference, has_reference)
    assert first.status == "ok" and np.array_equal(first.C, np.eye(3))  # C_0 = I
    result = compensator.update(1, ldr, reference, has_reference)
    assert result.status == "ok" and result.pairs > 2000
    counts = result.counts
    assert counts["no_reference"] == 10 * 160 and counts["saturated"] == 10 * 160
    assert counts["gradient"] > 0  # block edges
    colours = reference[20:100:7, ::7].reshape(-1, 3) @ np.linalg.inv(TRUE).T
    error = np.linalg.norm(colours @ result.C.T - colours @ TRUE.T, axis=1) / np.linalg.norm(colours @ TRUE.T, axis=1)
    assert np.median(error) < 0.005  # only quantisation and blending at block edges remain
    np.testing.assert_allclose(result.C @ result.C_inverse, np.eye(3), atol=1e-9)
    regularised = ColourCompensator()  # the default gamma pulls C towards the diagonal A_t
    regularised.update(0, ldr, reference, has_reference)
    pulled = regularised.update(1, ldr, reference, has_reference)
    assert np.abs(pulled.C - TRUE).max() > np.abs(result.C - TRUE).max()
    assert np.abs(pulled.C - TRUE).max() < 0.1


def test_few_pairs_fall_back_to_the_approximation(rng):
    ldr, reference = synthetic_frame(rng, np.diag([1.2, 1.0, 0.8]), size=(40, 40))
    compensator = ColourCompensator(CompensationSettings())
    compensator.update(0, ldr, reference, np.ones((40, 40), bool))
    result = compensator.update(1, ldr, reference, np.ones((40, 40), bool))
    assert result.status == "approximated" and result.pairs < 2000
    np.testing.assert_allclose(np.diag(result.C), [1.2, 1.0, 0.8], rtol=0.02)
    assert np.count_nonzero(result.C - np.diag(np.diag(result.C))) == 0


def test_selection_rejects_wrong_colours():
    ldr = np.full((20, 20, 3), linear_to_gamma(np.float32(0.3)), np.float32)
    reference = np.full((20, 20, 3), 0.3, np.float32)
    reference[5, 5] = [0.3, 0.05, 0.05]  # a red reference where the input is grey
    selection = select_pairs(ldr, reference, np.ones((20, 20), bool), np.eye(3))
    assert selection.outcome[5, 5] in (Pair.GRADIENT, Pair.HUE_SATURATION)
    assert selection.outcome[15, 15] == Pair.ACCEPTED
    assert len(selection.u) == (selection.outcome == Pair.ACCEPTED).sum()


def test_blurring_the_input_like_the_reference_removes_the_texture_bias(rng):
    """A finely textured wall, its reference low-pass (as the splatted point cloud is): the sharp
    input gives a biased transform, the input blurred like the reference the true one."""
    import cv2

    from arlight.core.colour import gamma_to_linear
    from arlight.nei.acquisition.pipeline import selection_input

    h, w = 120, 160
    texture = rng.uniform(0.05, 0.6, (h // 2, w // 2, 3))
    radiance = cv2.resize(texture, (w, h), interpolation=cv2.INTER_NEAREST).astype(np.float32)
    reference = cv2.blur(radiance, (5, 5))  # the reference space is the radiance itself (C = I at frame 0)
    change = np.diag([0.8, 0.95, 1.15])  # this frame's exposure and white balance
    ldr = np.clip(linear_to_gamma(radiance @ np.linalg.inv(change).T), 0, 1).astype(np.float32)
    errors = {}
    for blur in (1, 5):
        compensator = ColourCompensator()
        compensator.start_from(np.eye(3))
        small = selection_input(ldr, gamma_to_linear(ldr), (w, h), blur, 2.2)
        result = compensator.update(1, small, reference, np.ones((h, w), bool))
        errors[blur] = np.abs(result.C - change).max()
    assert errors[5] < 0.01 < errors[1]
