"""Materials of virtual objects: the BRDFs of :mod:`arlight.core.brdf` with their parameters, as
both frameworks use them (NEI's object shading, the DNFI client's non-diffuse materials)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from arlight.core import brdf

MaterialKind = Literal["lambert", "phong", "metal", "glass"]


@dataclass(frozen=True)
class ObjectMaterial:
    """kind: ``lambert`` (albedo), ``phong`` (normalised Blinn-Phong: albedo is the diffuse part,
    ``specular`` the glossy one, ``exponent`` its sharpness) or ``metal`` (gold by default:
    complex index ``eta`` + i ``k`` per RGB channel, rescaled Schlick Fresnel) or ``glass`` (the
    DNFI client's image-space approximation, thesis eq. 5.12: refractive index ``ior``,
    Beer-Lambert ``absorption`` per metre and RGB channel, VAL highlights of ``exponent``)."""

    kind: MaterialKind = "lambert"
    albedo: tuple[float, float, float] = (0.7, 0.7, 0.7)
    specular: float = 0.2
    exponent: float = 64.0
    eta: tuple[float, float, float] = (0.17, 0.42, 1.37)
    k: tuple[float, float, float] = (3.2, 2.4, 1.8)
    ior: float = 1.5
    absorption: tuple[float, float, float] = (0.6, 0.3, 0.2)

    def brdf(self):
        if self.kind == "lambert":
            return brdf.Lambert(self.albedo)
        if self.kind == "phong":
            return brdf.BlinnPhong(specular=self.specular, exponent=self.exponent, diffuse=self.albedo)
        if self.kind == "metal":
            return brdf.Metal(self.eta, self.k, self.exponent)
        if self.kind == "glass":
            raise ValueError("glass is an image-space effect of the DNFI client, not a BRDF to sample")
        raise ValueError(f"unknown material {self.kind!r}: use lambert, phong, metal or glass")

    @property
    def bounce_albedo(self) -> np.ndarray:
        """The colour a diffuse stand-in reflects in secondary bounces (section 7.4.4: the object
        is taken as diffuse there): the albedo, or a metal's reflectance at normal incidence."""
        if self.kind == "metal":
            return brdf.rescaled_schlick_fresnel(np.ones(1), self.eta, self.k)[0]
        if self.kind == "glass":
            return np.zeros(3)
        return np.asarray(self.albedo, np.float64) + (self.specular if self.kind == "phong" else 0.0)


