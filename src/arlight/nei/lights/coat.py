"""The dielectric coat of a glossy real surface (IOR 1.5): how much it reflects towards a view, and
how much of the light arriving from a direction it lets through to the diffuse layer below it.
:mod:`arlight.nei.lights.surface_gloss` fits its k_s along :func:`fresnel_shape`; material estimation
and the differential background weight the light arriving at a coated point by
:func:`coat_transmission`.
"""

from __future__ import annotations

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr

DIELECTRIC_F0 = 0.04
"""Reflectance at normal incidence of the dielectric coat whose Fresnel curve k_s follows (IOR 1.5)."""


def fresnel_shape(facing: np.ndarray) -> np.ndarray:
    """How a dielectric's reflectance grows towards grazing views, relative to normal incidence:
    Schlick's F(cos) / F0 with F0 = DIELECTRIC_F0, for the cosines ``facing`` (N,) between the view
    and the normal. 1 at normal incidence, 1 / F0 at grazing."""
    c = np.clip(np.asarray(facing, np.float64), 0.0, 1.0)
    return 1.0 + (1.0 / DIELECTRIC_F0 - 1.0) * (1.0 - c) ** 5


def coat_transmission(coat, cosine):
    """The share of light arriving at ``cosine`` (mi.Float, to the normal) that a coat lets through
    to the diffuse layer below it: 1 - coat F(cos) (Schlick, F0 = DIELECTRIC_F0), ``coat`` (mi.Float
    per lane, in [0, 1]) the coat's share of a full dielectric interface. A full coat lets 0.96
    through at normal incidence, 0.84 at 70 degrees and 0.59 at 80 (as Mitsuba's plastic and
    roughplastic, of which the office's table top is made, do); a surface reflecting k_s F into
    its gloss keeps the rest for its diffuse layer, so its coat is k_s / F0 at most 1
    (:meth:`arlight.nei.lights.surface_gloss.SurfaceGloss.at_and_coat`)."""
    fresnel = DIELECTRIC_F0 + (1.0 - DIELECTRIC_F0) * dr.power(1.0 - dr.clip(cosine, 0.0, 1.0), 5)
    return 1.0 - coat * fresnel


def coat_weights(coat: np.ndarray | None, count: int):
    """``coat`` ``(count,)`` in [0, 1] (None: no point has one) on the device, as
    :func:`coat_transmission` takes it (mi.Float)."""
    return device_arrays.floats(np.zeros(count, np.float32) if coat is None else np.asarray(coat, np.float32))
