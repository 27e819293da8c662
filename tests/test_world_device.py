"""The simulated mobile device: exact inversion, the true colour transform, auto exposure, depth."""

import numpy as np

from arlight.core.cameras import PinholeCamera
from arlight.world.mobile_device import DeviceSettings, FrameState, MobileDevice, true_colour_transform

CAMERA = PinholeCamera(40, 30, 35.0, 35.0, 19.5, 14.5)


def radiance_image(rng, scale=1.0):
    return (np.exp(rng.normal(-1.5, 0.8, (30, 40, 3))) * scale).astype(np.float32)


def test_true_state_inverts_the_pipeline_up_to_quantisation_and_clipping(rng):
    settings = DeviceSettings(contrast=0.3, vignetting=0.4, shot_noise=0.0, read_noise=0.0)
    device = MobileDevice(CAMERA, settings)
    radiance = radiance_image(rng)
    ldr, state = device.capture_colour(radiance)
    recovered = device.to_radiance(ldr, state)
    unclipped = (ldr > 1 / 255) & (ldr < 254 / 255)
    assert unclipped.mean() > 0.8
    # half a code value of error in the encoded domain, mapped through the local slope of the decoder
    signal = radiance * state.gains() * device.vignette
    slope = np.abs(device.decode(np.clip(ldr + 0.5 / 255, 0, 1)) - device.decode(np.clip(ldr - 0.5 / 255, 0, 1)))
    bound = slope / (state.gains() * device.vignette) + 1e-6
    assert np.all(np.abs(recovered - radiance)[unclipped] <= bound[unclipped])
    assert np.all(signal[ldr >= 1.0] >= 254.5 / 255 - 1e-3) or not (ldr >= 1.0).any()


def test_true_colour_transform_maps_one_frames_values_to_anothers(rng):
    device = MobileDevice(CAMERA, DeviceSettings(shot_noise=0.0, read_noise=0.0, vignetting=0.0, wb_drift=0.05))
    radiance = radiance_image(rng)
    first, state_first = device.capture_colour(radiance)
    second, state_second = device.capture_colour(radiance * [1.6, 1.3, 0.8])  # the scene got warmer and brighter
    transform = true_colour_transform(state_first, state_second)
    linear_first, linear_second = device.decode(first), device.decode(second)
    ok = (first > 0.05) & (first < 0.95) & (second > 0.05) & (second < 0.95)
    predicted = linear_first @ transform.T * [1.6, 1.3, 0.8]
    assert np.median(np.abs(predicted - linear_second)[ok] / linear_second[ok]) < 0.01


def test_auto_exposure_darkens_towards_a_bright_view_with_lag(rng):
    device = MobileDevice(CAMERA, DeviceSettings(exposure_lag=0.35))
    dim = radiance_image(rng)
    states = [device.capture_colour(dim)[1] for _ in range(3)]
    bright = [device.capture_colour(dim * 8)[1] for _ in range(12)]
    assert abs(states[-1].exposure / states[0].exposure - 1) < 1e-6
    exposures = [s.exposure for s in bright]
    assert all(b < a for a, b in zip(exposures, exposures[1:]))  # smooth, monotonic swing
    assert exposures[0] > states[0].exposure / 8  # lags behind the jump
    # each frame closes 35 % of the remaining gap in log exposure
    np.testing.assert_allclose(np.log(np.array(exposures) / (states[0].exposure / 8)),
                               np.log(8) * 0.65 ** np.arange(1, 13), rtol=1e-6)


def test_sensor_noise_is_unbiased_and_grows_with_signal(rng):
    settings = DeviceSettings(shot_noise=2e-3, read_noise=2e-3, vignetting=0.0, gamma=1.0)
    device = MobileDevice(CAMERA, settings)
    state = FrameState(1.0, np.ones(3))
    dark, bright = np.full((30, 40, 3), 0.05, np.float32), np.full((30, 40, 3), 0.6, np.float32)
    shots_dark = np.stack([device.capture_colour(dark, state)[0] for _ in range(20)])
    shots_bright = np.stack([device.capture_colour(bright, state)[0] for _ in range(20)])
    assert abs(shots_bright.mean() - 0.6) < 0.003 and abs(shots_dark.mean() - 0.05) < 0.003
    np.testing.assert_allclose(shots_bright.std(), np.sqrt(2e-3 * 0.6 + 4e-6), rtol=0.1)
    assert shots_bright.std() > 2 * shots_dark.std()


def test_sparse_depth_has_tango_like_counts_and_dropouts(rng):
    device = MobileDevice(PinholeCamera(320, 240, 250.0, 250.0, 159.5, 119.5), DeviceSettings(depth="sparse"))
    depth = np.full((240, 320), 2.0, np.float32)
    depth[:, :20] = 0.0  # nothing hit (a window)
    albedo = np.full((240, 320, 3), 0.5, np.float32)
    albedo[:, 300:] = 0.01  # black
    glossy = np.zeros((240, 320), bool)
    glossy[:40] = True
    counts = []
    for _ in range(10):
        samples = device.sparse_depth(depth, albedo, glossy)
        counts.append(len(samples))
        x, y, z = samples.T
        assert not np.any(x < 19.5)  # nothing hit: no samples
        grey = ((x > 20.5) & (x < 299.5) & (y > 40.5)).sum() / (279 * 199)
        black, shiny = (x > 300.5).sum() / (19 * 240), ((y < 39.5) & (x < 299.5)).sum() / (280 * 40)
        assert black < 0.2 * grey and shiny < 0.15 * grey  # dark and glossy surfaces mostly drop out
        np.testing.assert_allclose(z.mean(), 2.0, atol=0.01)
        np.testing.assert_allclose(z.std(), 0.0012 * 4 + 0.001, rtol=0.15)
    assert 3000 * 0.7 <= min(counts) and max(counts) <= 14000
    assert [device.is_depth_frame(i) for i in range(6)] == [True, False, False, False, False, True]
