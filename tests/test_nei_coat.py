"""A glossy surface's coat lets each direction's light through to its diffuse layer by 1 - F(cos):
material estimation and the differential background against the analytic cosine-weighted mean of
that curve and a brute-force integral over the directions a sphere blocks."""

import numpy as np
import pytest

from arlight.core.materials import ObjectMaterial
from arlight.nei.augment.differential_background import DifferentialPlan
from arlight.nei.augment.material_estimation import estimate_reflectance
from arlight.nei.environment.impostor_tracing import ImpostorTracer
from arlight.nei.lights.coat import DIELECTRIC_F0
from arlight.nei.lights.sampled_lights import DeviceLights, LightShadowPlan, light_irradiance
from arlight.nei.lights.surface_gloss import SurfaceGloss, cell_keys
from arlight.nei.object.virtual_object import VirtualObject
from test_nei_rendering import furnace, sphere_mesh, split_furnace

# the cosine-weighted mean of 1 - F over the hemisphere: 2 int_0^1 (1 - F(mu)) mu dmu, with
# int_0^1 (1 - mu)^5 mu dmu = B(2, 6) = 1 / 42
MEAN_TRANSMISSION = 1.0 - DIELECTRIC_F0 - (1.0 - DIELECTRIC_F0) / 21.0


def transmission(mu: np.ndarray) -> np.ndarray:
    return 1.0 - DIELECTRIC_F0 - (1.0 - DIELECTRIC_F0) * (1.0 - mu) ** 5


def floor_points(count: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    positions = np.column_stack([rng.uniform(0.5, 3.5, count), np.zeros(count), rng.uniform(0.5, 4.5, count)])
    return positions, np.tile([0.0, 1.0, 0.0], (count, 1))


def test_a_coated_surface_in_a_white_furnace_takes_the_mean_transmission_of_its_light():
    """Radiance 2 everywhere: under a full coat a point's diffuse layer receives 2 x 0.914 (1 - 4 %
    - 96 % / 21), under half a coat 2 x 0.957, so the albedo of a surface seen with 2 rho is rho
    over that; the cones alone, and the cones into the room dimmed to 1/4 with shadow rays to the
    lights for the rest, alike (the same points and seeds for each coat)."""
    _, impostor, _ = furnace(2.0)
    positions, normals = floor_points(256)
    seen = np.full((len(positions), 3), 0.8)
    lights, _, hidden, _ = split_furnace()
    device_lights = DeviceLights(lights)

    def albedo(share: float, split: bool) -> float:
        coat = np.full(len(positions), share)
        if not split:
            return estimate_reflectance(positions, normals, seen, ImpostorTracer(impostor), 256, coat=coat).mean()
        direct = light_irradiance(positions, normals, device_lights, hidden, 256, seed=3, coat=coat)
        return estimate_reflectance(positions, normals, seen / 2.0, hidden, 256, lights=direct, coat=coat).mean()

    for split in (False, True):
        bare = albedo(0.0, split)
        assert bare == pytest.approx(0.4, rel=0.02 if split else 0.005)  # the lights' areas are estimates
        for share in (1.0, 0.5):
            through = 1.0 - share * (1.0 - MEAN_TRANSMISSION)
            assert albedo(share, split) / bare == pytest.approx(1.0 / through, rel=0.003)


def test_a_coat_is_the_share_of_a_dielectrics_reflectance_that_the_gloss_reflects():
    """k_s at normal incidence over F0: 0.02 is half a coat, 0.08 more than a full one (1), matte
    cells and cells nothing was fitted to none."""
    cell = 0.03
    centres = (np.arange(4)[:, None] + 0.5) * cell * np.array([[1.0, 0.0, 0.0]])
    keys = cell_keys(centres[:3], cell)
    order = np.argsort(keys)
    gloss = SurfaceGloss(cell, 0.07, keys[order], np.float32([0.0, 0.02, 0.08])[order], 4, True)
    specular, coat = gloss.at_and_coat(centres, np.ones(len(centres)))
    np.testing.assert_allclose(coat, [0.0, 0.02 / DIELECTRIC_F0, 1.0, 0.0], rtol=1e-6)
    np.testing.assert_allclose(specular, gloss.at(centres, np.ones(len(centres))))


def blocked_transmission_share(origin: np.ndarray, centre: np.ndarray, radius: float, count: int = 2_000_000) -> float:
    """Brute force over uniform directions of the upper hemisphere: the integral of (1 - F) cos
    over those that meet the sphere, over the integral of cos over them."""
    rng = np.random.default_rng(1)
    w = rng.normal(size=(count, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    w[:, 1] = np.abs(w[:, 1])
    along = w @ (centre - origin)
    closest = np.sum((centre - origin) ** 2) - along**2
    blocked = (along > 0) & (closest < radius**2)
    mu = w[blocked, 1]
    return float(np.sum(transmission(mu) * mu) / np.sum(mu))


def test_a_coated_floor_loses_less_of_a_low_spheres_light_by_the_coats_transmission_at_its_angles():
    """A black sphere low beside a floor point blocks light arriving at 60 to 88 degrees, where the
    coat lets through 0.9 down to 0.5: its shadow on a coated floor is the uncoated one times the
    brute-force mean of 1 - F over the blocked directions (cos-weighted), half as much less under
    half a coat, by the cones and by the shadow rays to the lights of the split furnace."""
    radius, offset = 0.15, 0.01
    floor_point = np.array([2.0, 0.0, 2.5])
    centre = floor_point + [0.6, 0.17, 0.0]
    # a VirtualObject stands on its position: the sphere's lowest point
    obj = VirtualObject(sphere_mesh(radius), centre - [0.0, radius, 0.0],
                        material=ObjectMaterial("lambert", (0.0, 0.0, 0.0)), volume_resolution=(48, 48, 48))
    expected = blocked_transmission_share(floor_point + [0.0, offset, 0.0], centre, radius)
    assert expected < 0.85  # a figure the coat changes clearly
    count = 8192
    positions, normals = np.tile(floor_point, (count, 1)), np.tile([0.0, 1.0, 0.0], (count, 1))
    rho = np.full((count, 3), 0.5)
    lights, full, hidden, _ = split_furnace()
    device_lights = DeviceLights(lights)
    plan = DifferentialPlan.draw(positions, normals, obj.volume, 64, 64, seed=5, offset=offset)
    shadow = LightShadowPlan.draw(positions, normals, device_lights, obj.volume, 64, seed=7, offset=offset)
    bare_cones = plan.trace(rho, obj.volume, full, seed=6, hidden=hidden)[:, 0].mean()
    bare_rays = shadow.trace(rho, device_lights, obj.volume, hidden)[:, 0].mean()
    assert bare_cones < 0 and bare_rays < 0
    for share in (1.0, 0.5):
        coat = np.full(count, share)
        cones = plan.trace(rho, obj.volume, full, seed=6, hidden=hidden, coat=coat)[:, 0]
        rays = shadow.trace(rho, device_lights, obj.volume, hidden, coat=coat)[:, 0]
        # the same rays with and without the coat: the ratio is free of the estimates' noise
        ratio = 1.0 - share * (1.0 - expected)
        assert cones.mean() / bare_cones == pytest.approx(ratio, rel=0.02)
        assert rays.mean() / bare_rays == pytest.approx(ratio, rel=0.02)
