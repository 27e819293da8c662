"""Real spherical harmonics, bands l = 0..2 (9 coefficients), orthonormal on the unit sphere.

Order: (0,0), (1,-1), (1,0), (1,1), (2,-2), (2,-1), (2,0), (2,1), (2,2), as functions of the
world-space unit direction (x, y, z) with the standard polar axis z (Sloan, "Stupid SH tricks").
Coefficient sets are ``(9, 3)`` float32 (coefficient x RGB). A set is either *radiance*
(projection of L) or *irradiance* (after :func:`irradiance_from_radiance`, the cosine convolution
of Ramamoorthi and Hanrahan 2001); the functions say which they expect.
"""

from __future__ import annotations

import numpy as np

from arlight.core import cubemap

COUNT = 9

#: Zonal coefficients of the clamped cosine, A_l for l = 0, 1, 2 (Ramamoorthi and Hanrahan 2001).
COSINE_LOBE = np.array([np.pi, 2.0 * np.pi / 3.0, np.pi / 4.0])
_BAND = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])


def basis(directions: np.ndarray) -> np.ndarray:
    """The 9 basis functions at unit directions ``(N, 3)`` -> ``(N, 9)`` float64."""
    d = np.asarray(directions, np.float64)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    return np.stack(
        [
            np.full_like(x, 0.282094791773878),
            0.488602511902920 * y,
            0.488602511902920 * z,
            0.488602511902920 * x,
            1.092548430592079 * x * y,
            1.092548430592079 * y * z,
            0.315391565252520 * (3.0 * z * z - 1.0),
            1.092548430592079 * x * z,
            0.546274215296040 * (x * x - y * y),
        ],
        axis=1,
    )


def project_samples(directions: np.ndarray, values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Quadrature projection: sum_i w_i f(d_i) Y(d_i).

    directions: (N, 3) unit; values: (N, C); weights: (N,) steradians (the quadrature's solid
    angles, or 4 pi / N for uniform random samples). Returns ``(9, C)`` float32.
    """
    values = np.asarray(values, np.float64)
    if values.ndim == 1:
        values = values[:, None]
    weighted = values * np.asarray(weights, np.float64)[:, None]
    return (basis(directions).T @ weighted).astype(np.float32)


def project_cubemap(faces: np.ndarray) -> np.ndarray:
    """Project a cube map ``(6, R, R, C)`` (faces in :mod:`arlight.core.cubemap` order) -> ``(9, C)``.

    Each texel contributes with its exact solid angle (thesis eq. 5.9's precomputed weights).
    """
    faces = np.asarray(faces)
    resolution = faces.shape[1]
    directions = cubemap.texel_directions(resolution).reshape(-1, 3)
    weights = cubemap.texel_solid_angles(resolution).reshape(-1)
    return project_samples(directions, faces.reshape(len(directions), -1), weights)


def projection_weights(resolution: int) -> np.ndarray:
    """Precomputed per-texel weights Y_k(d) * solid angle for a cube map: ``(9, 6 * R * R)`` float32.

    ``projection_weights(R) @ faces.reshape(-1, C)`` equals :func:`project_cubemap` (thesis eq. 5.9).
    """
    directions = cubemap.texel_directions(resolution).reshape(-1, 3)
    weights = cubemap.texel_solid_angles(resolution).reshape(-1)
    return (basis(directions) * weights[:, None]).T.astype(np.float32)


def evaluate(coefficients: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Reconstruct the function at unit directions: ``(9, C)``, ``(N, 3)`` -> ``(N, C)`` float32."""
    return (basis(directions) @ np.asarray(coefficients, np.float64)).astype(np.float32)


def irradiance_from_radiance(radiance: np.ndarray) -> np.ndarray:
    """Cosine convolution: radiance SH ``(9, C)`` -> irradiance SH ``(9, C)``.

    Evaluating the result at a normal n gives E(n) = integral of L(w) max(0, n . w) dw, W/m^2 for
    radiance in W/(sr m^2). Exact for band-limited radiance.
    """
    return (np.asarray(radiance, np.float64) * COSINE_LOBE[_BAND][:, None]).astype(np.float32)


def to_webxr(coefficients: np.ndarray) -> np.ndarray:
    """WebXR / ARCore layout: 27 floats, RGB interleaved per coefficient, ``(27,)`` float32.

    Both APIs use a right-handed, y-up world as arlight does, so no rotation is applied. The set
    is passed through as it is: radiance or irradiance, as the caller produced it.
    """
    return _checked(coefficients).reshape(-1).copy()


def from_webxr(floats: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_webxr`: ``(27,)`` -> ``(9, 3)`` float32."""
    return np.asarray(floats, np.float32).reshape(COUNT, 3).copy()


def to_arkit(coefficients: np.ndarray) -> np.ndarray:
    """ARKit layout: three planes of 9 (all red, then green, then blue), ``(27,)`` float32."""
    return _checked(coefficients).T.reshape(-1).copy()


def from_arkit(floats: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_arkit`: ``(27,)`` -> ``(9, 3)`` float32."""
    return np.asarray(floats, np.float32).reshape(3, COUNT).T.copy()


def _checked(coefficients: np.ndarray) -> np.ndarray:
    coefficients = np.asarray(coefficients, np.float32)
    if coefficients.shape != (COUNT, 3):
        raise ValueError(f"expected SH coefficients of shape (9, 3), got {coefficients.shape}")
    return coefficients
