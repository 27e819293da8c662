"""The real surfaces' gloss: the fit against synthetic observations of known k_s, the mirror
geometry, the glossy differential against the solid angle of a sphere, and the cache."""

from types import SimpleNamespace

import numpy as np
import pytest

from arlight.core.pointcloud_io import PointCloud
from arlight.nei.lights.coat import DIELECTRIC_F0, fresnel_shape
from arlight.nei.lights.surface_gloss import (
    GlossObservations,
    GlossSettings,
    SurfaceGloss,
    cell_keys,
    fit_gloss,
    mirror_directions,
)
from test_nei_rendering import black_sphere_over_floor, sphere_mesh


def synthetic_observations(k_glossy: float, fresnel: bool, seed: int = 0):
    """Two 1 m x 1 m floor patches seen in 20 frames: the one at x in [0, 1] with k_s
    ``k_glossy`` (times the Fresnel shape where ``fresnel``), the one at x in [2, 3] matte. Each
    frame sees every cell with 1 to 3 pixels, from its own view cosine and through its own
    mirror radiance S (a smooth function of the cell and the frame's view), with a 1 % exposure
    error shared by the frame's pixels, 2 % noise per pixel and 1 % of outliers 1.6x too bright."""
    rng = np.random.default_rng(seed)
    cell = 0.03
    centres = np.array([(x, 0.0, z) for x0 in (0.0, 2.0) for x in np.arange(x0, x0 + 1.0, cell) + cell / 2
                        for z in np.arange(0.0, 1.0, cell) + cell / 2])
    diffuse = rng.uniform(0.02, 0.1, len(centres))
    glossy = centres[:, 0] < 1.5
    parts = []
    for frame in range(20):
        repeats = rng.integers(1, 4, len(centres))
        which = np.repeat(np.arange(len(centres)), repeats)
        at = centres[which] + rng.uniform(-0.45, 0.45, (len(which), 3)) * [cell, 0, cell]
        facing = np.full(len(which), rng.uniform(0.3, 0.95))
        phase = rng.uniform(0, 2 * np.pi)
        mirror = 0.05 + 0.5 * np.sin(phase + 3.0 * at[:, 0] + 2.0 * at[:, 2]) ** 2
        gain = 1.0 + rng.normal(0.0, 0.01)
        k = np.where(glossy[which], k_glossy, 0.0) * (fresnel_shape(facing) if fresnel else 1.0)
        lum = (diffuse[which] * gain + k * mirror) * (1.0 + rng.normal(0.0, 0.02, len(which)))
        lum[rng.random(len(which)) < 0.01] *= 1.6
        normals = np.tile([0.0, 1.0, 0.0], (len(which), 1))
        parts.append((np.full(len(which), frame), at, lum, mirror, facing, normals))
    frame, at, lum, mirror, facing, normals = (np.concatenate(c) for c in zip(*parts))
    return GlossObservations(frame, cell_keys(at, cell), lum, mirror, facing, at, normals), centres, glossy


@pytest.mark.parametrize("fresnel", [False, True])
def test_the_fit_finds_the_glossy_patch_and_leaves_the_matte_one_matte(fresnel):
    k_true = 0.03
    observations, centres, glossy = synthetic_observations(k_true, fresnel)
    gloss = fit_gloss(observations, GlossSettings(fresnel=fresnel))
    k = gloss.at(centres, np.ones(len(centres)))  # at normal incidence
    assert (k[glossy] > 0).mean() > 0.9
    assert np.median(k[glossy][k[glossy] > 0]) == pytest.approx(k_true, rel=0.1)
    # a few false alarms, where the noise lines up over a neighbourhood, and faint ones
    assert (k[~glossy] > 0).mean() < 0.05
    assert k[~glossy].mean() < 0.01 * k_true
    # read back where nothing was fitted: matte
    assert gloss.at(np.array([[10.0, 10.0, 10.0]]), np.ones(1))[0] == 0.0
    if fresnel:  # grazing views reflect more, and the curve needs them
        shiny = centres[np.flatnonzero(k > 0)[:1]]
        np.testing.assert_allclose(gloss.at(shiny, np.zeros(1)), gloss.at(shiny, np.ones(1)) / DIELECTRIC_F0)
        assert gloss.at(shiny, np.zeros(1))[0] > 0.5
        with pytest.raises(ValueError, match="view cosines"):
            gloss.at(shiny)


def test_frames_whose_error_follows_the_mirror_radiance_do_not_make_a_surface_glossy():
    """Three of the 20 frames brighter where their mirror radiance is higher (an error their
    pixels share, as a frame's compensation error is) fake a slope in every cell they see; the
    standard error clustered by frame counts them as the three observations they are, and the
    matte patch stays matte (a standard error that counts each cell and frame as independent
    made 31 % of it glossy)."""
    observations, centres, glossy = synthetic_observations(0.03, False, seed=3)
    biased = observations.frame < 3
    observations.luminance[biased] += 0.02 * (observations.mirror[biased] - 0.3)
    k = fit_gloss(observations, GlossSettings(fresnel=False)).at(centres, np.ones(len(centres)))
    assert (k[~glossy] > 0).mean() < 0.05
    assert k[~glossy].mean() < 0.01 * 0.03


def test_no_observations_give_matte_surfaces():
    empty = GlossObservations(*(np.zeros(0, np.int64),) * 2, *(np.zeros(0),) * 3, *(np.zeros((0, 3)),) * 2)
    gloss = fit_gloss(empty)
    assert gloss.to_json()["cells"] == 0
    np.testing.assert_array_equal(gloss.at(np.zeros((3, 3)), np.ones(3)), 0.0)


def test_fresnel_shape_is_one_at_normal_incidence_and_one_over_f0_at_grazing():
    np.testing.assert_allclose(fresnel_shape(np.array([1.0, 0.0])), [1.0, 1.0 / DIELECTRIC_F0])
    # Schlick's curve for IOR 1.5, F0 = ((1.5 - 1) / (1.5 + 1))^2 = 0.04
    c = np.array([0.2, 0.5, 0.8])
    np.testing.assert_allclose(fresnel_shape(c) * 0.04, 0.04 + 0.96 * (1 - c) ** 5)


def test_mirror_directions_keep_the_angle_to_the_normal():
    rng = np.random.default_rng(0)
    normals = rng.normal(size=(100, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    views = rng.normal(size=(100, 3))
    views /= np.linalg.norm(views, axis=1, keepdims=True)
    mirror = mirror_directions(views, normals)
    np.testing.assert_allclose(np.linalg.norm(mirror, axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", mirror, normals), np.einsum("ij,ij->i", views, normals))
    # the view, its mirror and the normal lie in one plane
    np.testing.assert_allclose(np.einsum("ij,ij->i", np.cross(views, mirror), normals), 0.0, atol=1e-12)


def test_a_black_sphere_in_the_mirror_cone_hides_its_solid_angle_of_the_reflection():
    """A floor of k_s 0.05 in the white furnace (radiance 1), seen so that its mirror cone of 0.3
    sr points at a black sphere of angular radius asin(r / d): the reflection loses k_s times the
    sphere's share of the cone, 2 pi (1 - cos) / 0.3."""
    from arlight.core.materials import ObjectMaterial
    from arlight.nei.augment.glossy_reflection import glossy_difference
    from arlight.nei.environment.impostor_tracing import ImpostorTracer
    from arlight.nei.object.virtual_object import VirtualObject

    offset, radius, distance, aperture, k_s = 0.01, 0.1, 0.5, 0.3, 0.05
    impostor, _, floor_point = black_sphere_over_floor(0.5, 0.2)
    tilt = np.radians(40.0)
    axis = np.array([np.sin(tilt), np.cos(tilt), 0.0])
    origin = floor_point + [0.0, offset, 0.0]
    obj = VirtualObject(sphere_mesh(radius), origin + distance * axis - [0, radius, 0],
                        material=ObjectMaterial("lambert", (0.0, 0.0, 0.0)), volume_resolution=(48, 48, 48))
    count = 4096
    positions = np.tile(floor_point, (count, 1))
    normals = np.tile([0.0, 1.0, 0.0], (count, 1))
    views = np.tile(axis * [-1.0, 1.0, 1.0], (count, 1))  # mirrored about the normal: the axis
    delta = glossy_difference(positions, normals, views, np.full(count, k_s), obj.volume, ImpostorTracer(impostor),
                              4, aperture, seed=3, offset=offset)
    hidden = 2 * np.pi * (1 - np.sqrt(1 - (radius / distance) ** 2)) / aperture
    assert delta[:, 0].mean() == pytest.approx(-k_s * hidden, rel=0.05)
    # a surface seen from the other side of the normal reflects away from the sphere: no change
    away = glossy_difference(positions, normals, np.tile(axis, (count, 1)), np.full(count, k_s), obj.volume,
                             ImpostorTracer(impostor), 4, aperture, seed=3, offset=offset)
    assert np.abs(away).max() == 0.0


def test_a_frame_that_cannot_be_read_is_skipped_and_counted(tmp_path):
    from arlight.capture import open_capture
    from arlight.capture.arlight_format import write_arlight
    from arlight.nei.lights.surface_gloss import surface_gloss
    from capture_fixtures import synthetic_frames

    frames = synthetic_frames(4)
    write_arlight(tmp_path / "cap", frames)
    (tmp_path / "cap" / "colour" / "000002.png").write_bytes(b"")
    rng = np.random.default_rng(0)
    positions = np.column_stack([rng.uniform(-1, 1, (2000, 2)), np.full(2000, 1.0)]).astype(np.float32)
    cloud = PointCloud(positions, np.tile(np.float32([0, 0, -1]), (2000, 1)), np.full((2000, 3), 0.3, np.float32),
                       np.ones(2000, np.float32))
    fitted = surface_gloss(cloud, open_capture(tmp_path / "cap")).to_json()
    assert fitted["skipped_frames"] == 1 and fitted["frames"] <= 3


def test_the_gloss_is_fitted_once_per_cloud_and_frames_and_kept(tmp_path, monkeypatch):
    from arlight.nei.lights import surface_gloss as module

    rng = np.random.default_rng(0)
    cloud = PointCloud(rng.uniform(size=(50, 3)).astype(np.float32), np.tile(np.float32([0, 1, 0]), (50, 1)),
                       rng.uniform(size=(50, 3)).astype(np.float32), np.ones(50, np.float32))
    capture = SimpleNamespace(sources=[SimpleNamespace(colour_path=tmp_path / f"{i}.png") for i in range(4)])
    fitted = SurfaceGloss(0.03, 0.07, np.array([1, 5, 9], np.int64), np.float32([0.0, 0.02, 0.04]), 4, True, 1)
    calls = []
    monkeypatch.setattr(module, "surface_gloss", lambda *args, **kwargs: calls.append(1) or fitted)
    cache = tmp_path / "surface_gloss.npz"
    module.cached_gloss(cloud, capture, cache)
    again = module.cached_gloss(cloud, capture, cache)
    assert len(calls) == 1
    np.testing.assert_array_equal(again.keys, fitted.keys)
    np.testing.assert_array_equal(again.specular, fitted.specular)
    assert (again.aperture, again.frames, again.fresnel, again.skipped) == (0.07, 4, True, 1)
    # other frames, another cloud, or a file that is not an archive: fitted again
    module.cached_gloss(cloud, SimpleNamespace(sources=capture.sources[:3]), cache)
    brighter = PointCloud(cloud.positions, cloud.normals, cloud.radiance * 2, cloud.confidence)
    module.cached_gloss(brighter, capture, cache)
    cache.write_bytes(b"not an archive")
    module.cached_gloss(cloud, capture, cache)
    assert len(calls) == 4
