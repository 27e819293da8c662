"""The Dr.Jit shading model (arlight.core.shading_model) against the NumPy reference BRDFs
(tests/reference_brdf.py), and the reference itself against quadrature and Mitsuba's Fresnel."""

import numpy as np
import pytest

import reference_brdf as brdf
from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.materials import ObjectMaterial
from arlight.core.shading_model import DeviceBRDF, conductor_fresnel, dielectric_fresnel, material_table


def hemisphere_quadrature(n_theta=400, n_phi=400):
    """Midpoint rule in (cos theta, phi) over the upper hemisphere: directions and solid angles."""
    cos_theta = (np.arange(n_theta) + 0.5) / n_theta
    phi = (np.arange(n_phi) + 0.5) / n_phi * 2 * np.pi
    c, p = np.meshgrid(cos_theta, phi, indexing="ij")
    s = np.sqrt(1 - c**2)
    directions = np.stack([s * np.cos(p), s * np.sin(p), c], -1).reshape(-1, 3)
    return directions, np.full(len(directions), 2 * np.pi / (n_theta * n_phi))


def outgoing(theta):
    return np.array([[np.sin(theta), 0.0, np.cos(theta)]])


MATERIALS = [
    brdf.Lambert((0.8, 0.5, 0.2)),
    brdf.BlinnPhong(specular=(0.3, 0.3, 0.3), exponent=20.0, diffuse=(0.4, 0.2, 0.1)),
    brdf.BlinnPhong(specular=0.9, exponent=60.0),
    brdf.Metal(exponent=40.0),
]


@pytest.mark.parametrize("material", MATERIALS, ids=lambda m: type(m).__name__)
@pytest.mark.parametrize("theta_o", [0.2, 1.0])
def test_importance_sampled_albedo_equals_quadrature(rng, material, theta_o):
    wo1 = outgoing(theta_o)
    directions, solid_angles = hemisphere_quadrature()
    wo = np.repeat(wo1, len(directions), 0)
    reference = (material.eval(directions, wo) * (directions[:, 2] * solid_angles)[:, None]).sum(0)

    n = 400_000
    wo = np.repeat(wo1, n, 0)
    wi, pdf = material.sample(rng.uniform(size=(n, 2)), wo)
    np.testing.assert_allclose(pdf, material.pdf(wi, wo), rtol=1e-10)
    ok = pdf > 0
    weights = np.zeros((n, 3))
    weights[ok] = material.eval(wi[ok], wo[ok]) * wi[ok, 2:3] / pdf[ok, None]
    estimate, error = weights.mean(0), weights.std(0) / np.sqrt(n)
    np.testing.assert_allclose(estimate, reference, atol=4 * error.max() + 2e-3 * reference.max())


@pytest.mark.parametrize("material", MATERIALS, ids=lambda m: type(m).__name__)
def test_pdf_mass_above_the_horizon_equals_the_sampled_fraction(rng, material):
    wo1 = outgoing(0.9)
    directions, solid_angles = hemisphere_quadrature()
    mass = (material.pdf(directions, np.repeat(wo1, len(directions), 0)) * solid_angles).sum()
    n = 200_000
    wi, _ = material.sample(rng.uniform(size=(n, 2)), np.repeat(wo1, n, 0))
    assert mass <= 1 + 1e-3
    np.testing.assert_allclose(mass, np.mean(wi[:, 2] > 0), atol=5e-3)


def test_lambert_albedo_is_analytic():
    wo = np.repeat(outgoing(0.5), 1000, 0)
    material = brdf.Lambert((0.8, 0.5, 0.2))
    wi, pdf = material.sample(np.random.default_rng(0).uniform(size=(1000, 2)), wo)
    np.testing.assert_allclose(material.eval(wi, wo) * wi[:, 2:] / pdf[:, None], [[0.8, 0.5, 0.2]] * 1000, rtol=1e-12)


def test_rescaled_schlick_is_exact_at_the_ends_and_close_to_mitsubas_conductor_fresnel():
    eta, k = np.array([0.17, 0.42, 1.37]), np.array([3.2, 2.4, 1.8])  # gold
    cos_theta = np.linspace(0.02, 1.0, 50)
    ours = brdf.rescaled_schlick_fresnel(cos_theta, eta, k)
    exact = np.stack([np.asarray(mi.fresnel_conductor(mi.Float(cos_theta), mi.Complex2f(float(e), float(kk))))
                      for e, kk in zip(eta, k)], axis=1)
    np.testing.assert_allclose(ours[-1], exact[-1], rtol=1e-5)  # normal incidence
    np.testing.assert_allclose(brdf.rescaled_schlick_fresnel(np.array([0.0]), eta, k), 1.0)
    assert np.abs(ours - exact).max() < 0.03  # measured 0.02 for gold


DEVICE_MATERIALS = [ObjectMaterial("lambert", (0.8, 0.5, 0.2)),
                    ObjectMaterial("phong", (0.4, 0.2, 0.1), specular=0.3, exponent=20.0),
                    ObjectMaterial("phong", (0.0, 0.0, 0.0), specular=0.9, exponent=60.0),
                    ObjectMaterial("metal", exponent=40.0),
                    ObjectMaterial("glass", exponent=30.0)]


def random_pairs(rng, n=4096):
    """Unit direction pairs, wo above the surface, wi anywhere (some below)."""
    wi = rng.normal(size=(n, 3))
    wo = rng.normal(size=(n, 3))
    wo[:, 2] = np.abs(wo[:, 2]) + 0.05
    return wi / np.linalg.norm(wi, axis=1, keepdims=True), wo / np.linalg.norm(wo, axis=1, keepdims=True)


@pytest.mark.parametrize("material", DEVICE_MATERIALS, ids=lambda m: f"{m.kind}-{m.exponent:g}")
def test_device_brdf_evaluates_samples_and_weighs_as_the_reference(rng, material):
    reference, device = brdf.reference_brdf(material), DeviceBRDF.of(material)
    wi, wo = random_pairs(rng)
    f = device_arrays.host(device.eval(device_arrays.vectors(wi), device_arrays.vectors(wo)))
    np.testing.assert_allclose(f, reference.eval(wi, wo), rtol=2e-4, atol=1e-6)
    pdf = device_arrays.host(device.pdf(device_arrays.vectors(wi), device_arrays.vectors(wo)))
    np.testing.assert_allclose(pdf, reference.pdf(wi, wo), rtol=2e-4, atol=1e-6)
    u = rng.uniform(size=(len(wo), 2))
    sampled, sampled_pdf = device.sample(mi.Point2f(*[mi.Float(u[:, c].astype(np.float32)) for c in range(2)]),
                                         device_arrays.vectors(wo))
    expected, expected_pdf = reference.sample(u.astype(np.float32).astype(np.float64), wo)
    # float32 against float64: a reflection grazing the horizon may land on its other side
    clear = np.abs(expected[:, 2]) > 0.02
    assert clear.mean() > 0.95
    np.testing.assert_allclose(device_arrays.host(sampled)[clear], expected[clear], atol=1e-3)
    np.testing.assert_allclose(device_arrays.host(sampled_pdf)[clear], expected_pdf[clear], rtol=5e-3, atol=1e-4)


def test_world_evaluation_equals_the_local_frame_and_the_table_gathers_each_lanes_material(rng):
    wi, wo = random_pairs(rng, 512)
    wi[:, 2] = np.abs(wi[:, 2])  # eval_world leaves the hemisphere test to its caller
    normal = mi.Vector3f(0.0, 0.0, 1.0)
    frame = mi.Frame3f(dr.normalize(mi.Vector3f(0.3, -0.5, 0.8)))
    table = device_arrays.floats(material_table(DEVICE_MATERIALS).ravel())
    index = mi.UInt32(np.arange(len(wi)) % len(DEVICE_MATERIALS))
    gathered = DeviceBRDF.gathered(table, index)
    rotated = [frame.to_world(device_arrays.vectors(v)) for v in (wi, wo)]
    world = device_arrays.host(gathered.eval_world(*rotated, frame.n + 0.0 * normal))
    for k, material in enumerate(DEVICE_MATERIALS):
        rows = np.arange(len(wi)) % len(DEVICE_MATERIALS) == k
        np.testing.assert_allclose(world[rows], brdf.reference_brdf(material).eval(wi[rows], wo[rows]), rtol=1e-3,
                                   atol=1e-5)


def test_fresnel_terms_match_mitsuba_and_the_reference():
    cos_theta = np.linspace(0.02, 1.0, 50)
    eta, k = np.array([0.17, 0.42, 1.37]), np.array([3.2, 2.4, 1.8])
    ours = device_arrays.host(conductor_fresnel(mi.Float(cos_theta), mi.Color3f(*eta.tolist()), mi.Color3f(*k.tolist())))
    np.testing.assert_allclose(ours, brdf.rescaled_schlick_fresnel(cos_theta, eta, k), rtol=1e-5)
    exact = np.asarray(mi.fresnel(mi.Float(cos_theta), 1.5)[0])
    schlick = np.asarray(dielectric_fresnel(mi.Float(cos_theta), 1.5))
    np.testing.assert_allclose(schlick[-1], exact[-1], rtol=1e-5)  # F0 = 0.04 at normal incidence
    assert np.abs(schlick - exact).max() < 0.04  # Schlick's approximation error for glass
