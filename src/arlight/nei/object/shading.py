"""Shading the virtual object (thesis section 7.4.3): the rendering equation at each of the
object's pixels by BRDF importance sampling, every sample a cone (solid angle 1 / (N pdf)) into
the environment. With self-shadows, each cone also marches the object's own volume; what it
blocks is dark (``visibility``) or, with a secondary bounce (``bounce``), lit by one diffuse
bounce of the environment off the object where the cone met it.

Beyond the thesis, the bright lights :mod:`arlight.nei.lights.sampled_lights` takes out of the cloud can
be sampled apart here too (:class:`SampledLights`): the cones then read the environment without
them, and shadow rays to lights drawn by power, through the object's own volume and past the real
surfaces, add the rest, as the differential background does (wide cones blur the lights into
the surfaces around them).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.sampling import stratified_uniforms
from arlight.core.shading_model import DeviceBRDF
from arlight.nei.environment.query import EnvironmentQuery, cone_solid_angle
from arlight.nei.lights.sampled_lights import SampledLights
from arlight.nei.object.bounce import diffuse_bounce
from arlight.nei.object.virtual_object import PrimaryHits, VirtualObject

SelfShadow = Literal["none", "visibility", "bounce"]


def shade_object(obj: VirtualObject, hits: PrimaryHits, environment: EnvironmentQuery, samples: int,
                 self_shadow: SelfShadow = "visibility", seed: int = 0,
                 lights: SampledLights | None = None, light_samples: int = 0) -> np.ndarray:
    """The rendering equation at each object pixel by BRDF importance sampling (thesis section
    7.4.3): L_o = 1/N sum f(w_i, w_o) cos(theta_i) L(w_i) / pdf(w_i), each sample a cone of solid
    angle 1 / (N pdf) into the environment (Colbert and Krivanek 2007's filtered importance
    sampling). The BRDF (:class:`~arlight.core.shading_model.DeviceBRDF`) is sampled stratified per
    pixel (:func:`~arlight.core.sampling.stratified_uniforms`) in each pixel's local frame.

    Args:
        obj: the virtual object (its material and voxel volume).
        hits: the M pixels where the camera sees the object.
        environment: the captured environment (EM, DIT or VCT).
        samples: BRDF samples N per pixel.
        self_shadow: ``none``; ``visibility``, each cone also marches the object's own volume
            and what it blocks is dark; ``bounce``, what it blocks is lit by one diffuse bounce of
            the whole ``environment`` off the object.
        seed: seed of the pixels' random streams.
        lights: the lights sampled apart; the cones then read ``lights.unlit`` and the lights
            come by shadow rays (:func:`light_reflected`).
        light_samples: shadow rays per pixel to them, at least ``samples``.

    Returns:
        (M, 3) float64: outgoing radiance towards the camera, reference space.
    """
    count = len(hits.position)
    if count == 0:
        return np.zeros((0, 3))

    rng = np.random.default_rng(seed)
    pixels = _ObjectPixels(hits, samples, obj.volume.voxel)
    brdf = DeviceBRDF.of(obj.material)
    u = device_arrays.floats(stratified_uniforms(count, samples, rng).astype(np.float32).ravel())
    lane = dr.arange(mi.UInt32, count * samples)
    wi, pdf = brdf.sample(mi.Point2f(dr.gather(mi.Float, u, 2 * lane), dr.gather(mi.Float, u, 2 * lane + 1)),
                          pixels.wo)
    usable = (pdf > 0) & (wi.z > 0)
    safe_pdf = dr.select(usable, pdf, 1.0)
    weight = dr.select(usable, brdf.eval(wi, pixels.wo) * wi.z / safe_pdf, 0.0)
    w = dr.normalize(pixels.frame.to_world(wi))
    cone = cone_solid_angle(safe_pdf, samples)
    incoming = (environment if lights is None else lights.unlit).query(pixels.origins, w, cone).radiance
    if self_shadow != "none":
        blocked = obj.volume.march(pixels.origins, w, cone, start=obj.volume.voxel)
        incoming = incoming * blocked.transmittance
        if self_shadow == "bounce":
            incoming = incoming + (1.0 - blocked.transmittance) * diffuse_bounce(blocked, environment, obj.volume.voxel, seed + 1)
    radiance = device_arrays.block_means(incoming * weight, samples)
    if lights is not None and lights.lights.count:
        light_pixels = pixels if light_samples <= samples else _ObjectPixels(hits, light_samples, obj.volume.voxel)
        radiance = radiance + light_reflected(obj, light_pixels, lights, self_shadow != "none", seed + 2)
    return radiance


class _ObjectPixels:
    """The M object pixels of ``hits``, each repeated for its ``samples`` lanes (M samples lanes
    in all, a pixel's lanes consecutive): ``normal`` (mi.Vector3f), ``frame`` (mi.Frame3f about
    it), ``origins`` (mi.Point3f, ``offset`` metres off the surface) and ``wo``, the direction
    to the camera in the frame (mi.Vector3f, at least 1e-4 above the surface)."""

    def __init__(self, hits: PrimaryHits, samples: int, offset: float) -> None:
        self.samples = samples
        normal = device_arrays.vectors(hits.normal)
        wo = mi.Frame3f(normal).to_local(device_arrays.vectors(hits.to_camera))
        pixel = dr.arange(mi.UInt32, len(hits.position) * samples) // samples
        wo = device_arrays.take(mi.Vector3f(wo.x, wo.y, dr.maximum(wo.z, 1e-4)), pixel)
        self.wo = wo
        self.normal = device_arrays.take(normal, pixel)
        self.frame = mi.Frame3f(self.normal)
        self.origins = device_arrays.take(device_arrays.points(hits.position), pixel) + self.normal * offset


def light_reflected(obj: VirtualObject, pixels: _ObjectPixels, lights: SampledLights, self_shadow: bool,
                    seed: int) -> np.ndarray:
    """What the lights sampled apart add to the outgoing radiance ``(M, 3)`` of the M object
    ``pixels``: per pixel, the mean over its lanes of one light each drawn by power of
    BRDF x cos x radiance x area / probability x cos' / d^2, where the ray to the light leaves the
    object (with ``self_shadow``; its transmittance through the volume) and no real surface hides
    the light."""
    voxel = obj.volume.voxel
    light = lights.arriving(pixels.origins, pixels.normal, seed, obj.volume if self_shadow else None, voxel)
    received, wi = light.received, pixels.frame.to_local(light.direction)
    brdf = DeviceBRDF.of(obj.material).eval(wi, pixels.wo)
    return device_arrays.block_means(received * brdf, pixels.samples)
