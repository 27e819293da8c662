"""Materials of virtual objects: which BRDF of :mod:`arlight.core.shading_model` and its
parameters, as both frameworks use them (NEI's object shading, the DNFI client's materials)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

MaterialKind = Literal["lambert", "phong", "metal", "glass"]
MATERIAL_KINDS: tuple[str, ...] = get_args(MaterialKind)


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
