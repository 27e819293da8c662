"""Recovering clipped lights against Mitsuba: the radiance of the Cornell room's surfaces, path
traced at sample points, clipped as a camera would clip it; the fitted gains must give back the
lights' true brightness."""

import numpy as np
import pytest

from arlight.core import device_arrays
from arlight.core.backend import mitsuba
from arlight.core.colour import luminance
from arlight.core.pointcloud_io import PointCloud
from arlight.nei.lights.clipped_lights import (
    RecoverySettings,
    clipped_lights,
    colour_groups,
    fit_gains,
    hemisphere_lattice,
    light_patches,
    recover_clipped_lights,
)
from arlight.world.builtin_scenes import builtin_scene
from arlight.world.renderer import RealityRenderer

CLIP = 2.5
"""The luminance the simulated camera saturates at: the ceiling light (15) clips 6x, the window (about 3) a little."""


def cornell_radiance(density: float = 1500.0, spp: int = 32, seed: int = 1) -> tuple[PointCloud, np.ndarray]:
    """Samples on every surface of the Cornell room (``density`` per m^2, normals into the room)
    with their outgoing radiance, path traced by Mitsuba at ``spp``; returns the cloud as a camera
    clipping at luminance CLIP records it (clipped samples scaled down to CLIP, marked) and the
    true radiance (N, 3)."""
    mi = mitsuba()
    scene, base = builtin_scene("cornell")
    world = RealityRenderer(scene, base, use_cache=False).mitsuba_scene("real")
    rng = np.random.default_rng(seed)
    positions, normals = [], []
    for shape in sorted(world.shapes(), key=lambda shape: shape.id()):  # their order varies from run to run
        count = int(shape.surface_area()[0] * density)
        sample = shape.sample_position(0.0, mi.Point2f(mi.Float(rng.random(count)), mi.Float(rng.random(count))))
        p = device_arrays.host(sample.p)
        positions.append(p)
        normals.append(np.broadcast_to(device_arrays.host(sample.n), p.shape))
    p, n = np.concatenate(positions), np.concatenate(normals)
    n = n * np.where(np.einsum("ij,ij->i", n, np.array([1.5, 1.25, 1.5]) - p) < 0, -1.0, 1.0)[:, None]
    repeat = np.repeat(np.arange(len(p)), spp)
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, len(repeat))
    ray = device_arrays.rays(p[repeat] + n[repeat] * 0.01, -n[repeat])
    radiance, _, _ = mi.load_dict({"type": "path", "max_depth": 8}).sample(world, sampler, ray)
    truth = device_arrays.host(radiance).reshape(len(p), spp, 3).mean(axis=1)
    lum = luminance(truth)
    clipped = lum > CLIP
    captured = np.where(clipped[:, None], truth * (CLIP / np.maximum(lum, 1e-12))[:, None], truth)
    cloud = PointCloud(p.astype(np.float32), n.astype(np.float32), captured.astype(np.float32),
                       np.ones(len(p), np.float32), clipped)
    return cloud, truth


@pytest.fixture(scope="module")
def cornell():
    return cornell_radiance()


def test_recovered_gains_give_back_the_lights_true_brightness(cornell):
    cloud, truth = cornell
    recovered, recovery = recover_clipped_lights(cloud)
    assert len(recovery.lights) == 2  # the ceiling light and the window
    for light in recovery.lights:
        true_gain = luminance(truth[light.indices]).sum() / luminance(cloud.radiance[light.indices]).sum()
        # the ceiling light 4.9 (true 6.0; 4.7 with the fit's seed 1, and 5.2 to 5.6 over five
        # sample sets before the colour groups), the window 1.0 (true 1.2); as captured, 1
        assert light.gain == pytest.approx(true_gain, rel=0.25), light.centre
        assert np.allclose(recovered.radiance[light.indices], cloud.radiance[light.indices] * light.gain, rtol=1e-5)
    ceiling = max(recovery.lights, key=lambda light: light.centre[1])
    assert ceiling.gain > 4.0  # captured at a sixth of its radiance
    others = np.setdiff1d(np.arange(len(cloud)), np.concatenate([light.indices for light in recovery.lights]))
    assert np.array_equal(recovered.radiance[others], cloud.radiance[others])
    assert np.array_equal(recovered.clipped, cloud.clipped)  # still lower bounds as far as the capture knows


def test_a_cloud_the_camera_did_not_clip_comes_back_as_it_is(cornell):
    cloud, _ = cornell
    unclipped = PointCloud(cloud.positions, cloud.normals, cloud.radiance, cloud.confidence,
                           np.zeros(len(cloud), bool))
    same, recovery = recover_clipped_lights(unclipped)
    assert same is unclipped and recovery.lights == []


def test_clipped_samples_group_into_lights_by_distance():
    positions = np.concatenate([np.random.default_rng(0).uniform(0, 0.2, (150, 3)),
                                np.random.default_rng(1).uniform(0, 0.2, (120, 3)) + 2.0,
                                np.random.default_rng(2).uniform(0, 0.2, (5, 3)) + 4.0])
    clipped = np.ones(len(positions), bool)
    cloud = PointCloud(positions.astype(np.float32), np.tile([0, 1, 0], (len(positions), 1)).astype(np.float32),
                       np.ones((len(positions), 3), np.float32), np.ones(len(positions), np.float32), clipped)
    lights = clipped_lights(cloud, link=0.1, least_samples=100)
    assert [len(light) for light in lights] == [150, 120]  # the 5 samples are too few to be a light
    assert set(lights[0]) == set(range(150))


def test_hemisphere_lattice_is_cosine_distributed():
    directions = hemisphere_lattice(4096)
    assert np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    assert directions[:, 2].min() > 0
    # cos(theta) / pi: E[cos theta] = 2/3, E[cos^2 theta] = 1/2, and no preferred azimuth
    assert directions[:, 2].mean() == pytest.approx(2.0 / 3.0, abs=1e-3)
    assert (directions[:, 2] ** 2).mean() == pytest.approx(0.5, abs=1e-3)
    assert np.abs(directions[:, :2].mean(axis=0)).max() < 1e-2


def test_gains_come_back_from_shading_and_a_light_the_shading_ignores_keeps_1():
    """Synthetic shading with a known truth: 300 patches of 24 points, each patch its own albedo
    with 10 % texture, lit by the rest of the room and by light 0 at 3x its captured radiance;
    light 1 reaches the points at a thousandth of that, so nothing can tell its gain."""
    rng = np.random.default_rng(4)
    patch = np.repeat(np.arange(300), 24)
    rest = rng.uniform(0.2, 1.0, len(patch))
    lights = np.stack([rng.uniform(0.0, 1.0, len(patch)) ** 2, rng.uniform(0.0, 1e-3, len(patch))], axis=1)
    albedo = rng.uniform(0.2, 0.8, 300)[patch] * rng.lognormal(0.0, 0.1, len(patch))
    observed = albedo * (rest + lights @ np.array([3.0, 5.0]))
    gains = fit_gains(observed, rest, lights, patch, RecoverySettings())
    assert gains[0] == pytest.approx(3.0, rel=0.1)
    assert gains[1] == 1.0


def test_patches_of_one_colour_tell_a_gain_that_flatness_within_patches_cannot():
    """300 patches of 24 points in 6 materials (5 % texture), each patch lit evenly (no falloff
    within it) by the rest of the room and by light 0 at 3x its captured radiance, in shares that
    change from patch to patch: within each patch every gain is as flat as any other, so alone the
    fit keeps 1; with the materials as groups the gain comes back."""
    rng = np.random.default_rng(5)
    patch = np.repeat(np.arange(300), 24)
    material = rng.integers(0, 6, 300)
    rest = rng.uniform(0.2, 1.0, 300)[patch]
    lights = rng.uniform(0.0, 1.0, (300, 1))[patch]
    observed = rng.uniform(0.2, 0.8, 6)[material][patch] * rng.lognormal(0.0, 0.05, len(patch)) * (
        rest + 3.0 * lights[:, 0])
    assert fit_gains(observed, rest, lights, patch, RecoverySettings())[0] == 1.0
    assert fit_gains(observed, rest, lights, patch, RecoverySettings(), material)[0] == pytest.approx(3.0, rel=0.05)


def test_colour_groups_follow_the_chromaticity_not_the_brightness():
    rng = np.random.default_rng(6)
    kind = np.repeat(np.arange(3), 40)
    colours = np.array([[0.6, 0.2, 0.1], [0.2, 0.5, 0.2], [0.5, 0.5, 0.5]])[kind] * rng.uniform(0.05, 2.0, (120, 1))
    group = colour_groups(colours, 3, np.random.default_rng(0))
    assert len(np.unique(group)) == 3
    for k in range(3):  # each colour one group, whatever its brightness
        assert len(np.unique(group[kind == k])) == 1
    assert colour_groups(colours, 0, np.random.default_rng(0)) is None


def test_light_patches_keep_the_lights_power_and_where_it_is():
    """A 1 x 0.5 m ceiling light of 5000 samples, brighter at one end: merged into about 50
    patches, the summed radiance x area is the samples' own, and the power's centre stays put."""
    rng = np.random.default_rng(2)
    positions = np.column_stack([rng.uniform(0, 1, 5000), np.full(5000, 2.5), rng.uniform(0, 0.5, 5000)])
    radiance = np.repeat((1.0 + 4.0 * positions[:, :1]), 3, axis=1)
    cloud = PointCloud(positions.astype(np.float32), np.tile([0, -1, 0], (5000, 1)).astype(np.float32),
                       radiance.astype(np.float32), np.ones(5000, np.float32), np.ones(5000, bool))
    area = np.full(5000, 0.5 / 5000)
    where, normal, power = light_patches(cloud, np.arange(5000), area, 50)
    assert 30 <= len(where) <= 120
    np.testing.assert_allclose(power.sum(axis=0), (radiance * area[:, None]).sum(axis=0), rtol=1e-6)
    np.testing.assert_allclose(normal, np.tile([0, -1, 0], (len(normal), 1)), atol=1e-6)
    centre = (where * power[:, :1]).sum(axis=0) / power[:, 0].sum()
    expected = (positions * (radiance[:, :1] * area[:, None])).sum(axis=0) / (radiance[:, 0] * area).sum()
    np.testing.assert_allclose(centre, expected, atol=2e-3)


def test_the_gains_are_fitted_once_per_cloud_and_kept(cornell, tmp_path, monkeypatch):
    from arlight.nei.lights import clipped_lights as module

    cloud, _ = cornell
    cache = tmp_path / "recovered_lights.json"
    first, recovery = module.cached_recovery(cloud, cache)
    assert cache.is_file()

    def refit(*args, **kwargs):
        raise AssertionError("fitted again although the cache holds this cloud's gains")

    with monkeypatch.context() as patched:
        patched.setattr(module, "recover_clipped_lights", refit)
        again, kept = module.cached_recovery(cloud, cache)
    np.testing.assert_array_equal(again.radiance, first.radiance)
    assert [light.gain for light in kept.lights] == [light.gain for light in recovery.lights]
    # another cloud (one sample brighter) or a cache that is not JSON: fitted again
    brighter = cloud.radiance.copy()
    brighter[0] *= 2.0
    other = PointCloud(cloud.positions, cloud.normals, brighter, cloud.confidence, cloud.clipped)
    calls = []
    monkeypatch.setattr(module, "recover_clipped_lights", lambda c, s, seed: calls.append(1) or (c, module.LightRecovery()))
    module.cached_recovery(other, cache)
    cache.write_text("not json")
    module.cached_recovery(cloud, cache)
    assert len(calls) == 2
