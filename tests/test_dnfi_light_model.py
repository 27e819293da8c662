"""The LightModel, its codec (property-based) and the VAL extraction on synthetic atlases."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arlight.core import sh
from arlight.core.colour import luminance
from arlight.dnfi.codec import (
    HEADER,
    LightModelError,
    decode,
    encode,
    encoded_size,
    octahedral_decode,
    octahedral_encode,
)
from arlight.dnfi.light_model import LightModel
from arlight.dnfi.server.atlas import RadianceAtlas
from arlight.dnfi.server.split import intensity_threshold, split_atlas
from arlight.dnfi.server.vals import ValSettings, clustering_features, extract_vals


def random_model(rng, vals=16, objects=2):
    normals = rng.normal(size=(vals, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return LightModel(rng.normal(size=(vals, 3)), normals, rng.uniform(0, 10, (vals, 3)), rng.uniform(0, 1, vals),
                      rng.normal(size=(objects, 9, 3)), sequence=42, timestamp=12.5)


def test_round_trip_and_size(rng):
    model = random_model(rng)
    data = encode(model)
    assert len(data) == encoded_size(16, 2) == 32 + 16 * 32 + 2 * 108
    back = decode(data)
    np.testing.assert_array_equal(back.positions, model.positions)
    np.testing.assert_array_equal(back.intensity, model.intensity)
    np.testing.assert_array_equal(back.sh, model.sh)
    cosine = np.sum(back.normals.astype(np.float64) * model.normals, axis=1)
    assert np.degrees(np.arccos(np.clip(cosine, -1, 1))).max() < 0.03
    assert (back.sequence, back.timestamp) == (42, 12.5)


def test_octahedral_normals_are_accurate_everywhere(rng):
    normals = rng.normal(size=(20000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    normals[:6] = np.vstack([np.eye(3), -np.eye(3)])
    decoded = octahedral_decode(octahedral_encode(normals))
    angles = np.degrees(np.arccos(np.clip(np.sum(decoded * normals, axis=1), -1, 1)))
    assert angles.max() < 0.03  # 16-bit octahedral code, decoded to float32


@settings(max_examples=60, deadline=None)
@given(vals=st.integers(0, 40), objects=st.integers(0, 4), seed=st.integers(0, 2**31))
def test_any_model_round_trips(vals, objects, seed):
    model = random_model(np.random.default_rng(seed), vals, objects)
    back = decode(encode(model))
    assert back.count == vals and back.sh.shape == (objects, 9, 3)
    np.testing.assert_array_equal(back.area, model.area)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=2000))
def test_random_bytes_raise_only_light_model_errors(data):
    try:
        decode(data)
    except LightModelError:
        pass


@settings(max_examples=300, deadline=None)
@given(position=st.integers(0, 32 + 4 * 32 + 108 - 1), bit=st.integers(0, 7))
def test_any_flipped_bit_is_detected(position, bit):
    data = bytearray(encode(random_model(np.random.default_rng(1), 4, 1)))
    data[position] ^= 1 << bit
    with pytest.raises(LightModelError):
        decode(bytes(data))


def test_truncations_and_forged_counts_are_rejected_before_allocating():
    data = encode(random_model(np.random.default_rng(2), 3, 1))
    for cut in (0, 10, 31, 32, 100, len(data) - 1):
        with pytest.raises(LightModelError):
            decode(data[:cut])
    forged = bytearray(data)
    HEADER.pack_into(forged, 0, b"ARLM", 1, 0, 0, 0.0, 60000, 65535, 0xFFFFFFFF, 0)
    with pytest.raises(LightModelError, match="exceed the limits"):
        decode(bytes(forged))
    with pytest.raises(LightModelError, match="magic"):
        decode(b"XXXX" + data[4:])


def test_main_light_and_api_layouts(rng):
    model = random_model(rng, 5, 1)
    model.positions[:] = [[0, 2, 0], [3, 3, 3], [0, -5, 0], [1, 1, 1], [-4, 0, 0]]
    model.normals[:] = [[0, -1, 0], [0, -1, 0], [0, 1, 0], [0, -1, 0], [1, 0, 0]]
    model.intensity[:] = [[10, 10, 10], [1, 1, 1], [1, 1, 1], [0.1, 0.1, 0.1], [1, 1, 1]]
    direction, irradiance = model.main_light(np.zeros(3))
    np.testing.assert_allclose(direction, [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(irradiance, np.pi * 10 / (np.pi * 4 + model.area[0]), rtol=1e-5)
    np.testing.assert_array_equal(model.webxr_sh(0), sh.to_webxr(model.sh[0]))
    np.testing.assert_array_equal(model.arkit_sh(0), sh.to_arkit(model.sh[0]))


def test_val_irradiance_is_the_disk_form_factor():
    # a disk of area A facing down at height h above a point: E = pi I / (pi h^2 + A) at normal incidence
    model = LightModel([[0, 2, 0]], [[0, -1, 0]], [[5, 5, 5]], [0.5])
    e = model.irradiance(np.zeros((1, 3)), np.array([[0, 1.0, 0]]))
    np.testing.assert_allclose(e, np.pi * 5 / (np.pi * 4 + 0.5), rtol=1e-6)
    # a uniform disk of radiance L and radius R: exact E = pi L R^2 / (h^2 + R^2); I = L pi R^2
    radius, radiance = 0.4, 3.0
    disk = LightModel([[0, 2, 0]], [[0, -1, 0]], [[radiance * np.pi * radius**2] * 3], [np.pi * radius**2])
    exact = np.pi * radiance * radius**2 / (4 + radius**2)
    np.testing.assert_allclose(disk.irradiance(np.zeros((1, 3)), np.array([[0, 1.0, 0]])), exact, rtol=1e-6)


def floor_atlas(resolution=64, size=4.0):
    """A square floor of ``size`` metres as a 64^2 atlas, dim grey, with two bright patches."""
    c = (np.arange(resolution) + 0.5) / resolution * size - size / 2
    z, x = np.meshgrid(c, c, indexing="ij")
    position = np.stack([x, np.zeros_like(x), z], -1).astype(np.float32)
    normal = np.broadcast_to([0, 1, 0], position.shape).astype(np.float32).copy()
    area = np.full(x.shape, (size / resolution) ** 2, np.float32)
    radiance = np.full(x.shape + (3,), 0.05, np.float32)
    radiance[10:14, 10:14] = [40, 40, 40]  # patch around (-1.25, -1.25)
    radiance[40:46, 50:54] = [0, 0, 30]  # a blue patch (monochrome): only the blue channel is bright
    return RadianceAtlas.from_images(position, normal, area, radiance)


def patch(atlas, rows, columns):
    """Indices into the atlas's texel lists of an image region."""
    image = np.zeros((atlas.resolution, atlas.resolution), bool)
    image[rows, columns] = True
    return np.flatnonzero(image.ravel()[atlas.texels])


def test_split_reaches_tau_per_channel():
    atlas = floor_atlas()
    intensity = atlas.intensity()
    direct, indirect, thresholds = split_atlas(atlas, tau=0.9)
    np.testing.assert_allclose(direct + indirect, atlas.radiance)
    for c in range(3):
        fraction = atlas.intensity(direct)[:, c].sum() / intensity[:, c].sum()
        assert fraction >= 0.9 - 1e-9
    blue = patch(atlas, slice(40, 46), slice(50, 54))
    assert (direct[blue, 2] == 30).all() and (direct[blue, :2] == 0).all()
    values = np.random.default_rng(0).exponential(size=10000)
    t = intensity_threshold(values, 0.75)
    assert values[values >= t].sum() >= 0.75 * values.sum()
    assert values[values >= t * 1.01].sum() < 0.75 * values.sum()  # no far lower threshold would do


def test_vals_conserve_intensity_and_sit_on_the_sources():
    atlas = floor_atlas()
    direct, _, _ = split_atlas(atlas, tau=0.7)  # the two patches only
    model, centres = extract_vals(atlas, direct, ValSettings(clusters=2))
    np.testing.assert_allclose(model.intensity.sum(0), atlas.intensity(direct).astype(np.float64).sum(0), rtol=1e-6)
    expected = [atlas.position[patch(atlas, slice(10, 14), slice(10, 14))].mean(0),
                atlas.position[patch(atlas, slice(40, 46), slice(50, 54))].mean(0)]
    for point in expected:
        assert np.min(np.linalg.norm(model.positions - point, axis=1)) < 0.05
    np.testing.assert_allclose(model.normals, [[0, 1, 0]] * 2, atol=1e-6)
    again, again_centres = extract_vals(atlas, direct, ValSettings(clusters=2), previous=centres)
    np.testing.assert_array_equal(again.positions, model.positions)  # static light: no jitter


def test_vals_approximate_the_texel_sum_and_follow_a_moving_light():
    atlas = floor_atlas()
    direct, _, _ = split_atlas(atlas, tau=0.7)  # the two patches only
    model, centres = extract_vals(atlas, direct, ValSettings(clusters=16))
    texels = LightModel(atlas.position, atlas.normal, atlas.intensity(direct), atlas.area)  # every texel a VAL
    probes = np.array([[0.0, 2.0, 0.0], [1.0, 1.5, -1.0], [-1.0, 1.0, 1.0]])
    down = np.tile([0, -1.0, 0], (3, 1))
    np.testing.assert_allclose(model.irradiance(probes, down), texels.irradiance(probes, down), rtol=0.03)
    moved = floor_atlas()
    moved.radiance[patch(moved, slice(10, 14), slice(10, 14))] = 0.05
    moved.radiance[patch(moved, slice(12, 16), slice(12, 16))] = 40  # the white source moves by two texels (12.5 cm)
    direct, _, _ = split_atlas(moved, tau=0.7)
    followed, _ = extract_vals(moved, direct, ValSettings(clusters=16), previous=centres)
    bright = followed.intensity.sum(1) > 0.5 * followed.intensity.sum(1).max()
    centre = np.average(followed.positions[bright], axis=0, weights=followed.intensity[bright].sum(1))
    np.testing.assert_allclose(centre, moved.position[patch(moved, slice(12, 16), slice(12, 16))].mean(0), atol=0.05)


def test_non_finite_and_negative_values_are_rejected_even_with_a_valid_checksum(rng):
    for field, value in (("positions", np.nan), ("intensity", np.inf), ("area", -1.0), ("sh", np.nan)):
        model = random_model(rng, 3, 1)
        getattr(model, field).flat[1] = value
        with pytest.raises(LightModelError, match="non-finite|negative"):
            decode(encode(model))
    assert decode(encode(random_model(rng, 3, 1))).count == 3  # the normals' int16 words are not floats


def test_vals_equal_the_clusters_of_their_texels_by_brute_force():
    atlas = floor_atlas()
    direct, _, _ = split_atlas(atlas, tau=0.95)
    model, centres = extract_vals(atlas, direct, ValSettings(clusters=8))
    intensity = atlas.intensity(direct).astype(np.float64)
    lit = luminance(intensity) > 0
    features = clustering_features(atlas.position, atlas.normal, ValSettings().normal_weight)[lit]
    label = np.argmin(((features[:, None, :] - centres[None]) ** 2).sum(2), axis=1)  # every texel against every centre
    used = np.unique(label)
    assert model.count == len(used)
    for k, j in enumerate(used):
        mine = label == j
        weight = luminance(intensity[lit][mine]).astype(np.float64)
        np.testing.assert_allclose(model.intensity[k], intensity[lit][mine].sum(0), rtol=1e-4)
        np.testing.assert_allclose(model.area[k], atlas.area[lit][mine].sum(), rtol=1e-4)
        np.testing.assert_allclose(model.positions[k], np.average(atlas.position[lit][mine], axis=0, weights=weight),
                                   atol=1e-4)


def test_sampling_is_stable_under_noise(rng):
    """Camera noise that changes every texel's light by 1 % moves the VALs by far less than a texel."""
    atlas = floor_atlas()
    atlas.radiance[patch(atlas, slice(5, 30), slice(5, 30))] = 40  # a large source: its samples are spread out
    direct, _, _ = split_atlas(atlas, tau=0.7)
    model, centres = extract_vals(atlas, direct, ValSettings(clusters=4))
    noisy = direct * (1 + 0.01 * rng.standard_normal(direct.shape)).astype(np.float32)
    again, _ = extract_vals(atlas, noisy, ValSettings(clusters=4), previous=centres)
    texel = 4.0 / 64
    assert np.linalg.norm(again.positions - model.positions, axis=1).max() < 0.05 * texel


def test_device_thresholds_equal_the_host_histogram(rng):
    from arlight.core import device_arrays
    from arlight.core.backend import mitsuba
    from arlight.dnfi.server.split import device_thresholds

    intensity = rng.lognormal(-8, 2, (50_000, 3)).astype(np.float32) * (rng.random((50_000, 3)) > 0.1)
    on_device = device_thresholds(mitsuba().Color3f(*[device_arrays.floats(intensity[:, c]) for c in range(3)]), 0.8)
    # float32 atomics on the device, float64 on the host: at most one 0.4 % bin apart
    np.testing.assert_allclose(on_device, [intensity_threshold(intensity[:, c], 0.8) for c in range(3)], rtol=0.005)


def test_visibility_removes_exactly_the_hidden_vals(rng):
    model = LightModel(rng.uniform(1, 2, (2, 3)), np.tile([0, -1.0, 0], (2, 1)), rng.uniform(size=(2, 3)),
                       rng.uniform(0.01, 0.1, 2))
    first_only = LightModel(model.positions[:1], model.normals[:1], model.intensity[:1], model.area[:1])
    points, normals = rng.uniform(0, 0.5, (5, 3)), np.tile([0, 1.0, 0], (5, 1))
    np.testing.assert_allclose(model.irradiance(points, normals, np.tile([1.0, 0.0], (5, 1))),
                               first_only.irradiance(points, normals), rtol=1e-6)


def test_vals_hold_still_over_a_wide_uniform_source_under_noise(rng):
    """A lit floor has many nearly equal partitions into clusters; frame-to-frame noise must not
    tip the warm-started k-means from one into another (thesis: temporal coherence)."""
    atlas = floor_atlas()
    atlas.radiance[:] = 10.0  # the whole floor is one wide source
    direct, _, _ = split_atlas(atlas, tau=0.98)
    model, centres = extract_vals(atlas, direct, ValSettings(clusters=16))
    texel = 4.0 / 64
    for _ in range(6):
        noisy = direct * (1 + 0.2 * rng.standard_normal(direct.shape)).clip(0.2).astype(np.float32)
        again, centres = extract_vals(atlas, noisy, ValSettings(clusters=16), previous=centres)
        assert again.count == model.count
        assert np.linalg.norm(again.positions - model.positions, axis=1).max() < 0.5 * texel
