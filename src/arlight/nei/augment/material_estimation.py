"""Material estimation of real surfaces (thesis eq. 7.6, section 7.5): the environment is taken as
Lambertian, so a surface seen with radiance L(x) has reflectance rho = pi L(x) / E(x), E the
irradiance. With cosine-distributed samples the Monte Carlo estimate is L(x) / mean(L(x, w_i)).
"""

from __future__ import annotations

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.lanes import lane_rng
from arlight.nei.environment.query import EnvironmentQuery
from arlight.nei.environment.surface_sampling import surface_cone
from arlight.nei.lights.coat import coat_transmission, coat_weights


def estimate_reflectance(positions: np.ndarray, normals: np.ndarray, observed: np.ndarray,
                         environment: EnvironmentQuery, samples: int, seed: int = 0,
                         offset: float = 0.01, lights: np.ndarray | None = None,
                         coat: np.ndarray | None = None) -> np.ndarray:
    """Reflectance ``(P, 3)`` in [0, 1] of P surface points (positions, unit normals ``(P, 3)``,
    metres) seen with radiance ``observed`` ``(P, 3)`` (reference space), from ``samples`` cones
    each; rays start ``offset`` metres off the surface. Clipped to [0, 1]: saturated camera pixels
    and unmeasured light sources make the raw ratio overshoot (thesis section 7.6.5). lights:
    ``(P, 3)`` what lights sampled apart add to the cones' mean radiance (E / pi; see
    :func:`arlight.nei.lights.sampled_lights.light_irradiance`), the environment then holding the rest.
    coat: ``(P,)`` in [0, 1], the share of a dielectric coat on each point (None: none;
    :meth:`arlight.nei.lights.surface_gloss.SurfaceGloss.at_and_coat`), whose cones count as much as it lets
    through to the diffuse layer (:func:`arlight.nei.lights.coat.coat_transmission`); ``lights``
    must be weighted so as well.

    One lane per point loops over its cones and sums what they see (a lane per cone gathered
    its point's position and normal, and the sums came back through a reduction)."""
    count = len(positions)
    if count == 0:
        return np.zeros((0, 3))
    n = device_arrays.vectors(normals)
    origins = device_arrays.points(positions) + n * offset
    coat = coat_weights(coat, count)

    def body(k, total, rng):
        directions, solid_angle = surface_cone(n, rng, samples, environment.horizon)
        through = coat_transmission(coat, dr.dot(n, directions))
        return k + 1, total + through * environment.query(origins, directions, solid_angle).radiance, rng

    _, total, _ = dr.while_loop((mi.UInt32(0), dr.zeros(mi.Color3f, count), lane_rng(count, seed)),
                                lambda k, total, rng: k < samples, body, labels=("k", "total", "rng"),
                                label="material estimation")
    mean = device_arrays.host(total) / samples + (0.0 if lights is None else lights)
    return np.clip(np.asarray(observed, np.float64) / np.maximum(mean, 1e-6), 0.0, 1.0)
