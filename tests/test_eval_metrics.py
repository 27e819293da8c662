import numpy as np
import pytest

from arlight.eval.augmentation_metrics import convergence_errors, difference_errors
from arlight.eval.bench_nei_render import time_to_error
from arlight.world.groundtruth import AugmentationTruth
from arlight.world.renderer import Render


def noisy_truth(sigma: float, seed: int = 0) -> tuple[AugmentationTruth, np.ndarray]:
    """A soft square shadow of depth 0.5 on a background of 1, its path-traced truth with
    Gaussian noise of standard error ``sigma`` per pixel."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:64, 0:64]
    clean = -0.5 * np.exp(-(((x - 32) / 10.0) ** 2 + ((y - 32) / 10.0) ** 2))[..., None].repeat(3, axis=2)
    noise = np.full(clean.shape, sigma)
    background = np.ones(clean.shape)
    truth = AugmentationTruth(Render(background, noise, None), Render(background + clean, noise, None),
                              np.zeros((64, 64)), clean + rng.normal(0, sigma, clean.shape), noise, background)
    return truth, clean


def test_noise_corrected_difference_error_sees_through_the_truths_noise():
    truth, clean = noisy_truth(0.1)
    perfect = difference_errors(clean, truth)
    assert perfect["delta_rel_rmse"] > 0.06  # the noisy truth makes a perfect answer look wrong
    assert perfect["delta_rel_rmse_noise_corrected"] < 0.04
    half = difference_errors(0.5 * clean, truth)
    assert abs(half["delta_rel_rmse_noise_corrected"] - 0.5) < 0.05  # half the shadow: 50 % error


def test_the_objects_own_pixels_do_not_count_as_a_change_of_its_surroundings():
    """A bright object beside its shadow: a renderer whose difference image holds only the shadow
    (the NEI augmenter's) and one that also holds the object (a path tracer's) both get the
    shadow's error, with no ring of the blurred object around it."""
    truth, shadow = noisy_truth(0.0)
    mask = np.zeros((64, 64))
    mask[10:20, 10:20] = 1.0
    bright = np.where(mask[..., None] > 0, 3.0, 0.0)
    full = np.where(mask[..., None] > 0, bright, shadow)  # L_{r+v} - L_r of object and shadow
    truth = AugmentationTruth(truth.without, truth.with_object, mask, full, truth.delta_noise * 0 + 1e-6,
                              truth.augmented_ldr)
    shadow_only = np.where(mask[..., None] > 0, 0.0, shadow)
    for ours in (shadow_only, full):
        assert difference_errors(ours, truth)["delta_rel_rmse"] < 1e-6
    assert not (truth.changed_region() & (mask > 0)).any()
    half = difference_errors(0.5 * shadow_only, truth)["delta_rel_rmse"]
    assert abs(half - 0.5) < 0.01


def test_convergence_error_measures_a_render_against_its_own_limit():
    """Against its limit a render's error is its own deviation, whatever the truth's noise: zero
    for the limit itself; a shadow 10 % deeper is 1/11 off a limit 10 % deeper still."""
    truth, clean = noisy_truth(0.1)
    truth.mask[40:50, 40:50] = 1.0
    augmented = np.ones(clean.shape)
    same = convergence_errors(clean, augmented, clean, augmented, truth)
    assert same["delta_rel_rmse"] < 1e-12 and same["object_rel_rmse"] < 1e-12
    deeper = convergence_errors(1.1 * clean, augmented, 1.21 * clean, 1.25 * augmented, truth)
    assert np.isclose(deeper["delta_rel_rmse"], 0.11 / 1.21, rtol=1e-6)
    assert np.isclose(deeper["object_rel_rmse"], 0.2, rtol=1e-6)


def test_time_to_equal_error_follows_a_power_law_curve_exactly():
    """A path tracer whose error falls as spp^-1/2 at 100 ms a sample: log-log interpolation is
    exact for it; better than its first sample costs that sample, beyond its last is out of reach."""
    curve = [{"spp": spp, "ms": 100.0 * spp, "delta_rel_rmse": 0.8 / np.sqrt(spp)} for spp in (1, 2, 4, 8)]
    assert np.isclose(time_to_error(curve, 0.8 / np.sqrt(3.0)), 300.0)
    assert np.isclose(time_to_error(curve, 0.8 / np.sqrt(8.0)), 800.0)
    assert time_to_error(curve, 0.9) == 100.0
    assert time_to_error(curve, 0.1) == np.inf


def test_lambertian_world_takes_off_only_the_glossy_coats():
    from arlight.eval.bench_nei_render import lambertian_world
    from arlight.world.builtin_scenes import builtin_scene

    scene, _ = builtin_scene("office")
    assert scene.materials["table_top"].glossy  # the office has a glossy table top to take off
    matte = lambertian_world(scene)
    assert not any(material.glossy for material in matte.materials.values())
    assert scene.materials["table_top"].glossy  # the scene itself is left as it was
    for name, material in scene.materials.items():
        assert matte.materials[name].albedo == material.albedo
        assert matte.materials[name].texture == material.texture
    assert matte.shapes == scene.shapes


def test_mitsubas_curve_takes_more_seeds_where_it_takes_fewer_samples():
    """Each point of Mitsuba's equal-time curve renders every frame with at least ``repeats``
    seeds, and with enough of them to sum ``samples`` samples per pixel, no seed twice; its
    error is the mean over them (a stub path tracer: the true shadow plus noise of 1/sqrt(spp))."""
    from arlight.eval.bench_nei_render import MITSUBA_SPP, mitsuba_equal_time

    truth, clean = noisy_truth(0.0)
    calls = []

    class StubRenderer:
        def difference(self, camera, pose, settings):
            calls.append((pose, settings.spp, settings.seed))
            noise = np.random.default_rng(settings.seed).normal(0.0, 0.2 / np.sqrt(settings.spp), clean.shape)
            return clean + noise, None

    curve = mitsuba_equal_time(StubRenderer(), None, {1: "a", 2: "b"}, {1: truth, 2: truth}, repeats=3, samples=32)
    assert [point["spp"] for point in curve] == list(MITSUBA_SPP)
    for point in curve:
        seeds = max(3, -(-32 // point["spp"]))
        timed = [c for c in calls if c[1] == point["spp"]][1:]  # the first call at each spp is the untimed warm-up
        assert len(timed) == 2 * seeds and len(point["delta_rel_rmse_per_seed"]) == seeds
        assert len({c[2] for c in timed}) == seeds and {c[0] for c in timed} == {"a", "b"}
        assert np.isclose(point["delta_rel_rmse"], np.mean(point["delta_rel_rmse_per_seed"]))
    assert curve[0]["delta_rel_rmse"] > 1.5 * curve[2]["delta_rel_rmse"]  # 4x the samples, half the noise


def test_the_best_gain_floor_is_zero_for_a_pure_exposure_change_and_below_the_raw_ratio():
    """Two views of one synthetic frame whose second copy is 1.5x brighter in linear terms: the raw
    inconsistency is log 1.5 everywhere, and one gain removes all of it."""
    from dataclasses import replace

    from arlight.core.colour import gamma_to_linear, linear_to_gamma
    from arlight.eval.compensation_metrics import best_gain_log_ratio, reprojected_log_ratio
    from capture_fixtures import synthetic_frames

    frame = synthetic_frames(1)[0]
    frame = replace(frame, colour_ldr=np.clip(frame.colour_ldr * 0.5 + 0.2, 0, 1).astype(np.float32))
    brighter = replace(frame, colour_ldr=linear_to_gamma(gamma_to_linear(frame.colour_ldr) * 1.5).astype(np.float32))
    raw = reprojected_log_ratio(frame, brighter, np.eye(3), np.eye(3), blur_px=0, stride=1)
    assert raw == pytest.approx(np.log(1.5), rel=0.02)
    assert best_gain_log_ratio(frame, brighter, blur_px=0, stride=1) < 0.02 * raw
