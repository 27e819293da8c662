import numpy as np
import pytest

from arlight.core import cubemap, sh
from arlight.core.sampling import sample_uniform_sphere


def gauss_sphere_quadrature(n_theta=8, n_phi=16):
    """Gauss-Legendre in cos(theta) times uniform phi: exact for polynomials of degree < 2 n_theta."""
    nodes, weights = np.polynomial.legendre.leggauss(n_theta)
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    z, p = np.meshgrid(nodes, phi, indexing="ij")
    w = np.repeat(weights, n_phi) * (2 * np.pi / n_phi)
    s = np.sqrt(1 - z.ravel() ** 2)
    return np.stack([s * np.cos(p.ravel()), s * np.sin(p.ravel()), z.ravel()], 1), w


def test_basis_is_orthonormal():
    directions, weights = gauss_sphere_quadrature()
    y = sh.basis(directions)
    np.testing.assert_allclose((y * weights[:, None]).T @ y, np.eye(9), atol=1e-12)


def test_constant_projects_to_known_l00():
    directions, weights = gauss_sphere_quadrature()
    coefficients = sh.project_samples(directions, np.full((len(directions), 3), 2.0), weights)
    np.testing.assert_allclose(coefficients[0], 2.0 * np.sqrt(4 * np.pi), rtol=1e-6)
    np.testing.assert_allclose(coefficients[1:], 0.0, atol=1e-6)


def test_projection_then_evaluation_of_a_band_limited_function_is_exact(rng):
    truth = rng.normal(size=(9, 3))
    directions, weights = gauss_sphere_quadrature()
    projected = sh.project_samples(directions, sh.evaluate(truth, directions), weights)
    np.testing.assert_allclose(projected, truth, atol=1e-5)
    probe = sample_uniform_sphere(rng.uniform(size=(100, 2)))
    np.testing.assert_allclose(sh.evaluate(projected, probe), sh.evaluate(truth, probe), atol=1e-5)


def test_cube_map_projection_matches_analytic_coefficients(rng):
    truth = rng.normal(size=(9, 3))
    resolution = 32
    faces = sh.evaluate(truth, cubemap.texel_directions(resolution).reshape(-1, 3)).reshape(6, 32, 32, 3)
    np.testing.assert_allclose(sh.project_cubemap(faces), truth, atol=2e-3)
    np.testing.assert_allclose(sh.projection_weights(resolution) @ faces.reshape(-1, 3), sh.project_cubemap(faces),
                               atol=1e-5)


def test_irradiance_matches_brute_force_cosine_integral(rng):
    radiance = rng.normal(size=(9, 3))
    radiance[0] += 5.0
    irradiance = sh.irradiance_from_radiance(radiance)
    directions, weights = gauss_sphere_quadrature(64, 128)
    values = sh.evaluate(radiance, directions)
    normals = sample_uniform_sphere(rng.uniform(size=(10, 2)))
    for normal in normals:
        cosine = np.clip(directions @ normal, 0, None)
        brute = (values * (cosine * weights)[:, None]).sum(0)
        np.testing.assert_allclose(sh.evaluate(irradiance, normal[None])[0], brute, rtol=2e-3, atol=2e-3)
    # a constant radiance L gives irradiance pi L everywhere
    constant = np.zeros((9, 3))
    constant[0] = 1.5 * np.sqrt(4 * np.pi)
    np.testing.assert_allclose(sh.evaluate(sh.irradiance_from_radiance(constant), normals), np.pi * 1.5, rtol=1e-5)


def test_webxr_and_arkit_layouts():
    coefficients = np.arange(27, dtype=np.float32).reshape(9, 3)
    webxr = sh.to_webxr(coefficients)
    assert webxr[:6].tolist() == [0, 1, 2, 3, 4, 5]  # r, g, b of L00, then of L1-1
    arkit = sh.to_arkit(coefficients)
    assert arkit[:3].tolist() == [0, 3, 6] and arkit[9] == 1 and arkit[18] == 2  # red plane, green, blue
    np.testing.assert_array_equal(sh.from_webxr(webxr), coefficients)
    np.testing.assert_array_equal(sh.from_arkit(arkit), coefficients)
    with pytest.raises(ValueError):
        sh.to_webxr(np.zeros((4, 3)))
