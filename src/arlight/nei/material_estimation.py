"""Material estimation of real surfaces (thesis eq. 7.6, section 7.5): the environment is taken as
Lambertian, so a surface seen with radiance L(x) has reflectance rho = pi L(x) / E(x), E the
irradiance. With cosine-distributed samples the Monte Carlo estimate is L(x) / mean(L(x, w_i)).
"""

from __future__ import annotations

import numpy as np

from arlight.core import device_arrays
from arlight.nei.environment_query import EnvironmentQuery
from arlight.nei.surface_sampling import surface_cones


def estimate_reflectance(positions: np.ndarray, normals: np.ndarray, observed: np.ndarray,
                         environment: EnvironmentQuery, samples: int, seed: int = 0,
                         offset: float = 0.01) -> np.ndarray:
    """Reflectance ``(P, 3)`` in [0, 1] of P surface points (positions, unit normals ``(P, 3)``,
    metres) seen with radiance ``observed`` ``(P, 3)`` (reference space), from ``samples`` cones
    each; rays start ``offset`` metres off the surface. Clipped to [0, 1]: saturated camera pixels
    and unmeasured light sources make the raw ratio overshoot (thesis section 7.6.5)."""
    count = len(positions)
    if count == 0:
        return np.zeros((0, 3))
    cones = surface_cones(positions, normals, samples, seed, offset, environment.horizon)
    incoming = environment.query(*cones).radiance
    mean = device_arrays.block_means(incoming, samples)
    return np.clip(np.asarray(observed, np.float64) / np.maximum(mean, 1e-6), 0.0, 1.0)
