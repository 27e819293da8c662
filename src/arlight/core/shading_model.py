"""The one shading model of virtual objects, in Dr.Jit: the BRDFs both frameworks render with
(NEI's object shading samples and evaluates it, the DNFI client evaluates it at each VAL), and
the Fresnel terms the DNFI client's glass uses.

Three BRDFs, chosen per lane by ``kind``:

- ``LAMBERT``: f = rho / pi;
- ``PHONG``: diffuse plus normalised Blinn-Phong specular (Hoffman et al. 2010; thesis eq. 2.17),
  f = rho / pi + k_s (n + 8) / (8 pi) cos^n(theta_h);
- ``METAL``: f = F(cos theta_ih) (n + 8) / (8 pi) cos^n(theta_h), F the rescaled Schlick
  Fresnel term of a conductor with complex index eta + i k (Lazanyi and Szirmay-Kalos 2005).

Directions are unit vectors pointing away from the surface. :meth:`DeviceBRDF.eval`,
:meth:`~DeviceBRDF.sample` and :meth:`~DeviceBRDF.pdf` work in the local shading frame (z the
normal, Mitsuba's ``Frame3f``); :meth:`DeviceBRDF.eval_world` takes world vectors and the
normal. Sampling picks the diffuse or the specular lobe in proportion to their luminance: the
diffuse lobe by Malley's method (cos theta = sqrt(1 - u_x)), the specular lobe's half vector as
cos theta_h = (1 - u_x)^(1 / (n + 1)), reflected about it. ``tests/reference_brdf.py`` is the
independent NumPy version the tests check this one against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arlight.core import device_arrays
from arlight.core.backend import dr, mi
from arlight.core.materials import ObjectMaterial

LAMBERT, PHONG, METAL = 0, 1, 2
TABLE_COLUMNS = 12
"""Columns of :func:`material_table`: kind, diffuse albedo (3), specular, exponent, eta (3), k (3)."""


def blinn_phong_distribution(cos_h, exponent):
    """The normalised Blinn-Phong term (n + 8) / (8 pi) cos^n(theta_h) (mi.Float; 0 below the
    surface). cos_h: mi.Float, the half vector's cosine to the normal."""
    return (exponent + 8.0) / (8.0 * dr.pi) * dr.power(dr.maximum(cos_h, 0.0), exponent)


def conductor_fresnel(cos_theta, eta, k):
    """Rescaled Schlick Fresnel reflectance of a conductor (mi.Color3f): ((eta - 1)^2 +
    4 eta (1 - cos)^5 + k^2) / ((eta + 1)^2 + k^2), exact at normal and grazing incidence.

    Args:
        cos_theta: mi.Float, cosine of the incident direction to the half vector.
        eta, k: mi.Color3f, real and imaginary refractive index per RGB channel.
    """
    c = dr.clip(cos_theta, 0.0, 1.0)
    return ((eta - 1.0) ** 2 + 4.0 * eta * (1.0 - c) ** 5 + k**2) / ((eta + 1.0) ** 2 + k**2)


def dielectric_fresnel(cos_theta, ior: float):
    """Schlick's Fresnel reflectance of a dielectric of index ``ior`` in air (mi.Float):
    F0 + (1 - F0)(1 - cos)^5, F0 = ((ior - 1) / (ior + 1))^2. cos_theta: mi.Float."""
    f0 = ((ior - 1.0) / (ior + 1.0)) ** 2
    return f0 + (1.0 - f0) * (1.0 - dr.clip(cos_theta, 0.0, 1.0)) ** 5


def material_table(materials: list[ObjectMaterial]) -> np.ndarray:
    """Per object, the row :meth:`DeviceBRDF.gathered` reads: (K, TABLE_COLUMNS) float32.
    Glass is its VAL highlights only: a specular lobe of weight 1 with no diffuse layer."""
    table = np.zeros((max(len(materials), 1), TABLE_COLUMNS), np.float32)
    for row, m in enumerate(materials):
        if m.kind == "glass":
            table[row] = (PHONG, 0.0, 0.0, 0.0, 1.0, m.exponent, *m.eta, *m.k)
        else:
            kind = {"lambert": LAMBERT, "phong": PHONG, "metal": METAL}[m.kind]
            table[row] = (kind, *m.albedo, m.specular, m.exponent, *m.eta, *m.k)
    return table


@dataclass
class DeviceBRDF:
    """A BRDF's parameters as Dr.Jit arrays, one value per lane or one for all.

    Attributes:
        kind: mi.UInt32, ``LAMBERT``, ``PHONG`` or ``METAL``.
        diffuse: mi.Color3f, the diffuse albedo rho in [0, 1] (unused by ``METAL``).
        specular: mi.Float, the Blinn-Phong lobe's weight k_s (``PHONG``).
        exponent: mi.Float, the lobe's exponent n >= 0 (``PHONG``, ``METAL``).
        eta, k: mi.Color3f, the conductor's complex index (``METAL``).
    """

    kind: object
    diffuse: object
    specular: object
    exponent: object
    eta: object
    k: object

    @classmethod
    def of(cls, material: ObjectMaterial) -> "DeviceBRDF":
        """The BRDF of ``material`` (glass: its highlights' lobe, as :func:`material_table`)."""
        return cls.from_row(material_table([material])[0])

    @classmethod
    def from_row(cls, row: np.ndarray) -> "DeviceBRDF":
        """The BRDF of one row of :func:`material_table`, as width-1 values."""
        r = [float(v) for v in row]
        return cls(mi.UInt32(int(r[0])), mi.Color3f(*r[1:4]), mi.Float(r[4]), mi.Float(r[5]),
                   mi.Color3f(*r[6:9]), mi.Color3f(*r[9:12]))

    @classmethod
    def gathered(cls, table, index) -> "DeviceBRDF":
        """Each lane's BRDF from the flat :func:`material_table` ``table`` (mi.Float) at row
        ``index`` (mi.UInt32 or mi.Int32)."""
        m = [dr.gather(mi.Float, table, index * TABLE_COLUMNS + c) for c in range(TABLE_COLUMNS)]
        return cls(mi.UInt32(m[0]), mi.Color3f(m[1], m[2], m[3]), m[4], m[5], mi.Color3f(m[6], m[7], m[8]),
                   mi.Color3f(m[9], m[10], m[11]))

    def _value(self, cos_h, cos_ih):
        """f from the half vector's cosines to the normal and to wi (mi.Color3f)."""
        lobe = blinn_phong_distribution(cos_h, self.exponent)
        diffuse = self.diffuse * dr.inv_pi
        metal = conductor_fresnel(cos_ih, self.eta, self.k) * lobe
        return dr.select(self.kind == METAL, metal,
                         dr.select(self.kind == PHONG, diffuse + self.specular * lobe, diffuse))

    def eval_world(self, wi, wo, normal):
        """f(wi, wo) (mi.Color3f, 1/sr, without the cosine) for world directions (mi.Vector3f)
        about unit ``normal``; the caller tests that both lie above the surface."""
        h = dr.normalize(wi + wo)
        return self._value(dr.dot(normal, h), dr.dot(wi, h))

    def eval(self, wi, wo):
        """f(wi, wo) (mi.Color3f) for local directions (mi.Vector3f, z the normal); 0 unless both
        lie above the surface."""
        h = _half_vector(wi, wo)
        return dr.select((wi.z > 0) & (wo.z > 0), self._value(h.z, dr.dot(wi, h)), 0.0)

    def _diffuse_probability(self):
        """The share of samples drawn from the diffuse lobe (mi.Float): luminance(rho) /
        (luminance(rho) + k_s) for ``PHONG``, 1 for ``LAMBERT``, 0 for ``METAL``."""
        kd = mi.luminance(self.diffuse)
        phong = dr.select(kd + self.specular > 0, kd / dr.maximum(kd + self.specular, 1e-30), 1.0)
        return dr.select(self.kind == METAL, 0.0, dr.select(self.kind == PHONG, phong, 1.0))

    def sample(self, u, wo):
        """Draw wi for local ``wo`` (mi.Vector3f) from uniform ``u`` (mi.Point2f in [0, 1)^2):
        (wi mi.Vector3f, pdf mi.Float in 1/sr)."""
        p = self._diffuse_probability()
        diffuse = u.x < p
        ux = dr.select(diffuse, u.x / dr.maximum(p, 1e-12), (u.x - p) / dr.maximum(1.0 - p, 1e-12))
        phi = 2.0 * dr.pi * u.y
        cosine = _spherical(dr.sqrt(dr.maximum(1.0 - ux, 0.0)), phi)
        h = _spherical(dr.power(dr.maximum(1.0 - ux, 0.0), dr.rcp(self.exponent + 1.0)), phi)
        wi = dr.select(diffuse, cosine, 2.0 * dr.dot(wo, h) * h - wo)
        return wi, self.pdf(wi, wo)

    def pdf(self, wi, wo):
        """The solid-angle density of :meth:`sample` at local ``wi`` given ``wo`` (mi.Float)."""
        p = self._diffuse_probability()
        h = _half_vector(wi, wo)
        cos_oh = dr.maximum(dr.abs(dr.dot(wo, h)), 1e-12)
        lobe = (self.exponent + 1.0) / (2.0 * dr.pi) * dr.power(dr.maximum(h.z, 0.0), self.exponent) / (4.0 * cos_oh)
        return p * dr.maximum(wi.z, 0.0) * dr.inv_pi + (1.0 - p) * dr.select(wi.z > 0, lobe, 0.0)


def _half_vector(wi, wo):
    h = wi + wo
    return h * dr.rcp(dr.maximum(dr.norm(h), 1e-12))


def _spherical(cos_theta, phi):
    sin_theta = dr.safe_sqrt(1.0 - cos_theta * cos_theta)
    return mi.Vector3f(sin_theta * dr.cos(phi), sin_theta * dr.sin(phi), cos_theta)


def bounce_albedo(material: ObjectMaterial) -> np.ndarray:
    """The colour a diffuse stand-in of ``material`` reflects in secondary bounces (thesis section
    7.4.4 takes the object as diffuse there): (3,) float64, the albedo (plus a Phong lobe's
    weight), a metal's reflectance at normal incidence, or black for glass."""
    if material.kind == "metal":
        value = conductor_fresnel(mi.Float(1.0), mi.Color3f(*material.eta), mi.Color3f(*material.k))
        return device_arrays.host(value, np.float64).reshape(3)
    if material.kind == "glass":
        return np.zeros(3)
    return np.asarray(material.albedo, np.float64) + (material.specular if material.kind == "phong" else 0.0)
