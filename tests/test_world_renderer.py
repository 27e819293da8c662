"""The reality renderer against analytic truth: irradiance from a square light, depth and normals of a box room."""

import numpy as np
import pytest

from arlight.core import disk_cache
from arlight.core.cameras import PinholeCamera, camera_rays, pixel_grid
from arlight.core.pose import look_at
from arlight.world.fisheye_rig import fisheye_camera
from arlight.world.renderer import RealityRenderer, RenderSettings
from world_fixtures import BASE, ROOM, box_room


def corner_form_factor(x, y, h):
    """Point-to-parallel-rectangle form factor, point below one corner of an x-by-y rectangle at height h."""
    a, b = x / h, y / h
    return (a / np.sqrt(1 + a * a) * np.arctan(b / np.sqrt(1 + a * a))
            + b / np.sqrt(1 + b * b) * np.arctan(a / np.sqrt(1 + b * b))) / (2 * np.pi)


def test_diffuse_patch_under_a_square_light_matches_the_form_factor(monkeypatch):
    monkeypatch.setenv("ARLIGHT_CACHE", "off")
    side, height, radiance, albedo = 0.5, 1.0, 10.0, 0.5
    scene = box_room(emitters=[{"name": "light", "kind": "area", "center": (1.5, height, 1.5),
                                "size": (side, side), "normal": (0, -1, 0), "radiance": radiance}])
    # only the floor and the light: drop the walls so nothing else reflects
    scene = scene.model_copy(update={"shapes": [s for s in scene.shapes if s.name == "floor"]})
    camera = PinholeCamera(8, 8, 800.0, 800.0, 3.5, 3.5)  # about 0.6 degrees: a 5 mm patch at 0.5 m
    pose = look_at([1.5, 0.5, 1.5], [1.5, 0.0, 1.5], up=(0, 0, -1))
    result = RealityRenderer(scene, BASE, use_cache=False).render(camera, pose, RenderSettings(spp=512, max_depth=3))
    expected = albedo * radiance * 4 * corner_form_factor(side / 2, side / 2, height)
    measured = result.radiance.mean(axis=(0, 1))
    error = np.sqrt((result.noise**2).sum(axis=(0, 1))) / 64
    np.testing.assert_allclose(measured, expected, atol=4 * error.max() + 1e-4 * expected)
    assert error.max() < 0.01 * expected  # the test has the power to see a 1 % error


def analytic_box_hits(origins, directions):
    """Exit distance and inward normal of rays from inside the room's box."""
    bounds = np.array(ROOM)
    t_axes = np.where(directions > 0, (bounds - origins) / np.where(directions > 0, directions, 1),
                      np.where(directions < 0, -origins / np.where(directions < 0, directions, 1), np.inf))
    axis = np.argmin(t_axes, axis=1)
    t = t_axes[np.arange(len(t_axes)), axis]
    normal = np.zeros_like(directions)
    normal[np.arange(len(axis)), axis] = -np.sign(directions[np.arange(len(axis)), axis])
    return t, normal


@pytest.mark.parametrize("kind", ["pinhole", "fisheye", "scaramuzza"])
def test_gbuffer_depth_and_normals_agree_with_the_geometry(kind):
    scene = box_room()
    renderer = RealityRenderer(scene, BASE, use_cache=False)
    camera = {"pinhole": PinholeCamera(40, 30, 30.0, 30.0, 19.5, 14.5), "fisheye": fisheye_camera(32),
              "scaramuzza": fisheye_camera(32, "scaramuzza")}[kind]
    pose = look_at([1.1, 1.3, 1.9], [2.2, 0.4, 0.3])
    g = renderer.gbuffer(camera, pose)
    origins, directions, valid = camera_rays(camera, pose, pixel_grid(camera.width, camera.height))
    t, normal = analytic_box_hits(origins, directions)
    forward = pose[:3, 2]
    hit = g.hit.ravel()
    assert np.array_equal(hit, valid)
    np.testing.assert_allclose(g.depth.ravel()[hit], (t * (directions @ forward))[hit], rtol=1e-4, atol=1e-4)
    assert np.all(np.sum(g.normal.reshape(-1, 3)[hit] * normal[hit], axis=1) > 0.9999)
    np.testing.assert_allclose(g.position.reshape(-1, 3)[hit], (origins + t[:, None] * directions)[hit], atol=1e-4)
    np.testing.assert_allclose(g.albedo.reshape(-1, 3)[hit], 0.5, atol=1e-6)


def test_glossy_surfaces_are_flagged():
    camera, pose = PinholeCamera(8, 8, 10.0, 10.0, 3.5, 3.5), look_at([1.5, 1.0, 1.5], [1.5, 0.0, 1.5], (0, 0, -1))
    matte = RealityRenderer(box_room(), BASE, use_cache=False).gbuffer(camera, pose)
    scene = box_room(extra_shapes=[{"name": "tile", "kind": "rectangle", "material": "shiny",
                                    "center": (1.5, 0.001, 1.5), "size": (3.0, 3.0), "normal": (0, 1, 0)}])
    shiny = RealityRenderer(scene, BASE, use_cache=False).gbuffer(camera, pose)
    assert shiny.glossy.all() and not matte.glossy.any()


def test_renders_are_deterministic_by_seed_and_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("ARLIGHT_CACHE", str(tmp_path))
    scene = box_room(emitters=[{"name": "light", "kind": "area", "center": (1.5, 2.49, 1.5), "size": (0.5, 0.5),
                                "normal": (0, -1, 0), "radiance": 5.0}])
    camera = PinholeCamera(12, 9, 10.0, 10.0, 5.5, 4.0)
    pose = look_at([1.5, 1.2, 2.5], [1.5, 1.0, 0.0])
    renderer = RealityRenderer(scene, BASE)
    first = renderer.render(camera, pose, RenderSettings(spp=8, seed=3))
    assert len(list(tmp_path.glob("*.npz"))) == 1
    fresh = RealityRenderer(scene, BASE, use_cache=False).render(camera, pose, RenderSettings(spp=8, seed=3))
    np.testing.assert_array_equal(fresh.radiance, first.radiance)  # same seed, same image
    again = RealityRenderer(scene, BASE).render(camera, pose, RenderSettings(spp=8, seed=3))
    np.testing.assert_array_equal(again.radiance, first.radiance)
    other = RealityRenderer(scene, BASE, use_cache=False).render(camera, pose, RenderSettings(spp=8, seed=4))
    assert not np.array_equal(other.radiance, first.radiance)
    renderer.render(camera, pose, RenderSettings(spp=8, seed=4))
    assert len(list(tmp_path.glob("*.npz"))) == 2
    assert disk_cache.cache_dir() == tmp_path


def test_an_object_that_changes_nothing_gives_a_zero_difference(monkeypatch):
    """L_r and L_{r+v} see the same rays and seeds; an object outside the closed room changes no
    path, so with several lights (whose order decides which one a random number picks) every
    sample, and so the difference, must be equal."""
    monkeypatch.setenv("ARLIGHT_CACHE", "off")
    lights = [{"name": f"light{k}", "kind": "area", "center": (0.8 + 0.7 * k, 2.49, 1.5), "size": (0.3, 0.3),
               "normal": (0, -1, 0), "radiance": 5.0 + k} for k in range(3)]
    scene = box_room(emitters=lights, virtual=[{"name": "outside", "mesh": "builtin:object", "material": "white",
                                                 "position": (9.0, 0.0, 1.5), "scale": 0.3}])
    renderer = RealityRenderer(scene, BASE, use_cache=False)
    camera = PinholeCamera(48, 32, 40.0, 40.0, 23.5, 15.5)
    pose = look_at(np.array([1.5, 1.2, 2.8]), np.array([1.5, 0.8, 0.0]))
    without, with_object, delta, noise = renderer.render_difference(camera, pose, RenderSettings(spp=4, seed=3))
    assert without.radiance.mean() > 0.01
    np.testing.assert_array_equal(delta, 0.0)
    np.testing.assert_array_equal(renderer.difference(camera, pose, RenderSettings(spp=4, seed=3))[0], 0.0)
    np.testing.assert_array_equal(with_object.radiance, without.radiance)
