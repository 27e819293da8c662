"""Shading the virtual object (thesis section 7.4.3): the rendering equation at each of the
object's pixels by BRDF importance sampling, every sample a cone (solid angle 1 / (N pdf)) into
the environment. With self-shadows, each cone also marches the object's own volume; what it
blocks is dark (``visibility``) or, with a secondary bounce (``bounce``), lit by one diffuse
bounce of the environment off the object where the cone met it.

Beyond the thesis, the bright lights :mod:`arlight.nei.light_sources` takes out of the cloud can
be sampled apart here too (:class:`SampledLights`): the cones then read the environment without
them, and shadow rays to lights drawn by power, through the object's own volume and past the real
surfaces, add the rest, as the differential background does. VCT's wide cones had blurred the
lights into the ceiling and walls around them: its Bunny came out 0.73 to 0.82 as bright as the
truth's on the office, DIT's 0.77 to 0.85.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from arlight.core import device_arrays, sampling
from arlight.nei.environment_query import EnvironmentQuery, cone_solid_angle
from arlight.nei.light_sources import SampledLights
from arlight.nei.virtual_object import PrimaryHits, VirtualObject

SelfShadow = Literal["none", "visibility", "bounce"]


def shade_object(obj: VirtualObject, hits: PrimaryHits, environment: EnvironmentQuery, samples: int,
                 self_shadow: SelfShadow = "visibility", seed: int = 0,
                 lights: SampledLights | None = None) -> np.ndarray:
    """Outgoing radiance ``(M, 3)`` towards the camera of the M object pixels in ``hits``, from
    ``samples`` BRDF samples each; with ``lights``, the cones read ``lights.unlit`` and the lights
    come by as many shadow rays (:func:`light_reflected`; 4 of them a pixel left the office's
    Bunny at 23.1 % error, 16 at 18.1 %, in the same time); a secondary bounce still sees the
    whole ``environment``."""
    count = len(hits.position)
    if count == 0:
        return np.zeros((0, 3))
    rng = np.random.default_rng(seed)
    normal = np.repeat(hits.normal, samples, axis=0)
    wo = sampling.to_local(np.repeat(hits.to_camera, samples, axis=0), normal)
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
    incoming = (environment if lights is None else lights.unlit).query(origins, w, cone).radiance
    if self_shadow != "none":
        blocked = obj.volume.march(origins, w, cone, start=voxel)
        incoming = incoming * blocked.transmittance
        if self_shadow == "bounce":
            incoming = incoming + (1.0 - blocked.transmittance) * blocked.bounce(environment, voxel, seed + 1)
    radiance = device_arrays.block_means(incoming * device_arrays.vectors(weight), samples)
    if lights is not None and lights.lights.count:
        radiance = radiance + light_reflected(obj, hits, lights, samples, self_shadow != "none", seed + 2)
    return radiance


def light_reflected(obj: VirtualObject, hits: PrimaryHits, lights: SampledLights, samples: int, self_shadow: bool,
                    seed: int) -> np.ndarray:
    """What the lights sampled apart add to the outgoing radiance ``(M, 3)`` of the M object
    pixels in ``hits``: per pixel, the mean over ``samples`` lights drawn by power of
    BRDF x cos x radiance x area / probability x cos' / d^2, where the ray to the light leaves the
    object (with ``self_shadow``; its transmittance through the volume) and no real surface hides
    the light."""
    count, k = len(hits.position), samples
    normal = np.repeat(hits.normal, k, axis=0)
    voxel = obj.volume.voxel
    n = device_arrays.vectors(normal)
    origins = device_arrays.points(np.repeat(hits.position, k, axis=0) + normal * voxel)
    w, received = lights.arriving(origins, n, seed, obj.volume if self_shadow else None, voxel)
    wi = sampling.to_local(device_arrays.host(w), normal)
    wo = sampling.to_local(np.repeat(hits.to_camera, k, axis=0), normal)
    wo[:, 2] = np.maximum(wo[:, 2], 1e-4)
    brdf = np.where((wi[:, 2] > 0)[:, None], obj.material.brdf().eval(np.where(wi[:, 2:3] > 0, wi, [0.0, 0.0, 1.0]), wo),
                    0.0)
    return (device_arrays.host(received) * brdf).reshape(count, k, 3).mean(axis=1)
