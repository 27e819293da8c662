"""Shading the virtual object (thesis section 7.4.3): the rendering equation at each of the
object's pixels by BRDF importance sampling, every sample a cone (solid angle 1 / (N pdf)) into
the environment. With self-shadows, each cone also marches the object's own volume; what it
blocks is dark (``visibility``) or, with a secondary bounce (``bounce``), lit by one diffuse
bounce of the environment off the object where the cone met it.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from arlight.core import device_arrays, sampling
from arlight.nei.environment_query import EnvironmentQuery, cone_solid_angle
from arlight.nei.virtual_object import PrimaryHits, VirtualObject

SelfShadow = Literal["none", "visibility", "bounce"]


def shade_object(obj: VirtualObject, hits: PrimaryHits, environment: EnvironmentQuery, samples: int,
                 self_shadow: SelfShadow = "visibility", seed: int = 0) -> np.ndarray:
    """Outgoing radiance ``(M, 3)`` towards the camera of the M object pixels in ``hits``."""
    count = len(hits.position)
    if count == 0:
        return np.zeros((0, 3))
    rng = np.random.default_rng(seed)
    normal = np.repeat(hits.normal, samples, axis=0)
    tangent, bitangent = sampling.orthonormal_basis(normal)
    view = np.repeat(hits.to_camera, samples, axis=0)
    wo = np.stack([np.sum(view * tangent, 1), np.sum(view * bitangent, 1), np.sum(view * normal, 1)], axis=1)
    wo[:, 2] = np.maximum(wo[:, 2], 1e-4)
    reflectance = obj.material.brdf()
    wi, pdf = reflectance.sample(rng.random((count * samples, 2)), wo)
    usable = (pdf > 0) & (wi[:, 2] > 0)
    weight = np.where(usable[:, None], reflectance.eval(wi, wo) * wi[:, 2:3] / np.where(usable, pdf, 1.0)[:, None],
                      0.0)
    directions = sampling.to_world(wi, normal)
    voxel = obj.volume.voxel
    origins = device_arrays.points(np.repeat(hits.position, samples, axis=0) + normal * voxel)
    w = device_arrays.vectors(directions / np.linalg.norm(directions, axis=1, keepdims=True))
    cone = cone_solid_angle(device_arrays.floats(np.where(usable, pdf, 1.0)), samples)
    incoming = environment.query(origins, w, cone).radiance
    if self_shadow != "none":
        blocked = obj.volume.march(origins, w, cone, start=voxel)
        incoming = incoming * blocked.transmittance
        if self_shadow == "bounce":
            incoming = incoming + (1.0 - blocked.transmittance) * blocked.bounce(environment, voxel, seed + 1)
    return device_arrays.block_means(incoming * device_arrays.vectors(weight), samples)
