"""The dielectric coat of a glossy real surface (IOR 1.5): how much it reflects towards a view, and
how much of the light arriving from a direction it lets through to the diffuse layer below it.
:mod:`arlight.nei.surface_gloss` fits its k_s along :func:`fresnel_shape`; material estimation
and the differential background weight a coated point's incident light by
:func:`coat_transmission`.
"""

from __future__ import annotations

import numpy as np

from arlight.core import device_arrays

DIELECTRIC_F0 = 0.04
"""Reflectance at normal incidence of the dielectric coat whose Fresnel curve k_s follows (IOR 1.5)."""


def fresnel_shape(facing: np.ndarray) -> np.ndarray:
    """How a dielectric's reflectance grows towards grazing views, relative to normal incidence:
    Schlick's F(cos) / F0 with F0 = DIELECTRIC_F0, for the cosines ``facing`` (N,) between the view
    and the normal. 1 at normal incidence, 1 / F0 at grazing."""
    c = np.clip(np.asarray(facing, np.float64), 0.0, 1.0)
    return 1.0 + (1.0 / DIELECTRIC_F0 - 1.0) * (1.0 - c) ** 5


def coat_transmission(coated, cosine):
    """The share of light arriving at ``cosine`` (mi.Float, to the normal) that a coat lets through
    to the diffuse layer below it, 1 - F(cos) (Schlick, F0 = DIELECTRIC_F0), where ``coated``
    (mi.Float, 0 or 1 per lane) and 1 elsewhere: 0.96 at normal incidence, 0.84 at 70 degrees, 0.59
    at 80. A coated surface's diffuse light is the sum of what arrives, each direction weighted so
    (as Mitsuba's plastic and roughplastic, of which the office's table top is made, weight it)."""
    import drjit as dr

    fresnel = DIELECTRIC_F0 + (1.0 - DIELECTRIC_F0) * dr.power(1.0 - dr.clip(cosine, 0.0, 1.0), 5)
    return 1.0 - coated * fresnel


def coat_weights(coated: np.ndarray | None, count: int):
    """``coated`` ``(count,)`` bool (None: no point is) as the device's 0 / 1 per point that
    :func:`coat_transmission` takes (mi.Float)."""
    return device_arrays.floats(np.zeros(count, np.float32) if coated is None else np.asarray(coated, np.float32))
