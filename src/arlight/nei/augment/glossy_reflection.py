"""The real surfaces' glossy reflection (beyond the thesis's Lambertian eq. 7.6 to 7.8), with the
k_s per surface that :mod:`arlight.nei.lights.surface_gloss` fits to the capture: a point seen from the
view direction v reflects L_d + k_s S(r), S(r) the mean radiance in the cone of ``aperture``
steradians about the mirror direction r (k_s here is per pixel: the fit's value times its
Fresnel curve at the pixel's view).

- Material estimation takes k_s S out of the observed radiance before it divides by the
  irradiance (:func:`~arlight.nei.lights.surface_gloss.mirror_radiance`): the reflection of a bright window is not albedo.
- The differential background adds k_s times what the object changes in that cone
  (:func:`glossy_difference`): rays drawn uniformly in the cone, each traced as the diffuse
  candidates are (:class:`~arlight.nei.augment.differential_background.DifferentialPlan`), so that the
  virtual object shows in a glossy table top, in front of the room it hides there.
"""

from __future__ import annotations

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.nei.augment.differential_background import DifferentialPlan
from arlight.nei.lights.surface_gloss import mirror_directions


def mirror_lobe(mirror, aperture: float, samples: int):
    """A ``lobe`` for :meth:`DifferentialPlan.draw`: directions uniform in the cone of
    ``aperture`` sr about the unit ``mirror`` directions (mi.Vector3f, one per lane), each a cone
    of aperture / samples sr."""
    frame = mi.Frame3f(mirror)
    cos_cutoff = 1.0 - aperture / (2.0 * np.pi)

    def lobe(rng):
        local = mi.warp.square_to_uniform_cone(mi.Point2f(rng.next_float32(), rng.next_float32()), cos_cutoff)
        return frame.to_world(local), dr.full(mi.Float, aperture / samples, dr.width(mirror))

    return lobe


def glossy_difference(positions: np.ndarray, normals: np.ndarray, views: np.ndarray, specular: np.ndarray,
                      volume, environment, samples: int, aperture: float, seed: int = 0, offset: float = 0.01,
                      lights=None) -> np.ndarray:
    """What the object changes in the glossy reflection of P surface points (positions, unit
    normals, unit ``views`` towards the eye ``(P, 3)``; k_s ``specular`` ``(P,)``): k_s times the
    mean over ``samples`` rays uniform in the mirror cone of (1 - alpha)(L_v - L_r), ``(P, 3)``.
    ``environment`` is the whole room, lights included (the object hides their reflection too);
    ``lights`` light the object's bounce as in the diffuse differential."""
    if len(positions) == 0:
        return np.zeros((0, 3))
    mirror = device_arrays.vectors(mirror_directions(views, normals))
    plan = DifferentialPlan.draw(positions, normals, volume, samples, samples, seed, offset,
                                 lobe=mirror_lobe(mirror, aperture, samples))
    reflectance = np.repeat(np.asarray(specular, np.float64)[:, None], 3, axis=1)
    return plan.trace(reflectance, volume, environment, seed + 1, environment, lights)
